//! Every WGSL kernel parses and validates with naga as the host assembles it (common.wgsl, the
//! kernel and, for the measures kernel, what the host writes for a robot), in both precisions,
//! without a GPU.

use dexplore::batch::{Outputs, Precision, rollout_source, shader_source};
use dexplore::robot::{Task, planar3, rediestro};

fn validate(name: &str, src: &str, caps: naga::valid::Capabilities) {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
}

#[test]
fn kernels_validate_in_the_precisions_the_host_builds() {
    // Every task and output set, the fewest joints and the most (a planar arm with MAX_DOF joints).
    let mut long = planar3();
    while long.dof() < dexplore::robot::MAX_DOF {
        long.joints.push(long.joints[2].clone());
    }
    for mut robot in [planar3(), rediestro(), long] {
        for task in [Task::Planar, Task::Position, Task::Pose] {
            robot.task = task;
            for outputs in [Outputs::ALL, Outputs::KINEMATIC, Outputs { kinematic: false, dynamic: true }] {
                let name = format!("measures ({} joints, {task:?}, {outputs:?})", robot.dof());
                validate(&name, &shader_source(Precision::F64, &robot, outputs), naga::valid::Capabilities::FLOAT64);
                validate(&name, &shader_source(Precision::F32, &robot, outputs), naga::valid::Capabilities::empty());
            }
        }
    }
    validate("rollout (f32)", &rollout_source(), naga::valid::Capabilities::empty());
    // Every kernel file is one of these two.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    files.sort();
    assert_eq!(files, ["common.wgsl", "measures.wgsl", "rollout.wgsl"], "a kernel this test does not assemble");
}
