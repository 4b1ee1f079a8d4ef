//! Every WGSL shader parses and validates with naga, in both precisions, without a GPU.

use dexplore::batch::{Precision, shader_source};

fn validate(name: &str, src: &str, caps: naga::valid::Capabilities) {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn every_shader_file_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("wgsl") {
            let src = std::fs::read_to_string(&path).unwrap();
            validate(&path.display().to_string(), &src, naga::valid::Capabilities::empty());
            count += 1;
        }
    }
    assert!(count >= 1, "no shaders found in {}", dir.display());
}

#[test]
fn measures_kernel_validates_in_f64() {
    validate("measures.wgsl (f64)", &shader_source(Precision::F64), naga::valid::Capabilities::FLOAT64);
    validate("measures.wgsl (f32)", &shader_source(Precision::F32), naga::valid::Capabilities::empty());
}
