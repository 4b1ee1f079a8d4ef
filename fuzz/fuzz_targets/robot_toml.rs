//! A DH-table robot file (TOML): an error or a robot that passed its own checks, whose
//! kinematics and dynamics at a configuration inside its limits are finite.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(robot) = dexplore::robot::parse_robot(text, std::path::Path::new("fuzz.toml"), &Default::default())
    {
        dexplore_fuzz_check::robot(&robot);
    }
});

#[path = "check.rs"]
mod dexplore_fuzz_check;
