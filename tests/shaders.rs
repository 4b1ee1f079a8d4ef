//! Every WGSL shader parses and validates with naga, in both precisions, without a GPU.

use dexplore::batch::{Precision, rollout_source, shader_source};

fn validate(name: &str, src: &str, caps: naga::valid::Capabilities) {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn every_shader_file_validates_as_the_host_assembles_it() {
    // common.wgsl stands alone; each kernel is compiled after it.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let common = std::fs::read_to_string(dir.join("common.wgsl")).unwrap();
    validate("common.wgsl", &common, naga::valid::Capabilities::empty());
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.extension().and_then(|e| e.to_str()) == Some("wgsl") && name != "common.wgsl" {
            let src = common.clone() + "\n" + &std::fs::read_to_string(&path).unwrap();
            validate(&name, &src, naga::valid::Capabilities::empty());
            count += 1;
        }
    }
    assert!(count >= 2, "kernels missing in {}", dir.display());
}

#[test]
fn kernels_validate_in_the_precisions_the_host_builds() {
    validate("measures (f64)", &shader_source(Precision::F64), naga::valid::Capabilities::FLOAT64);
    validate("measures (f32)", &shader_source(Precision::F32), naga::valid::Capabilities::empty());
    validate("rollout (f32)", &rollout_source(), naga::valid::Capabilities::empty());
}
