//! A URDF robot file (entity expansion and deep nesting included): an error or a robot that
//! passed its own checks, whose measures are finite. The first byte chooses a tip link.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&choice, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let tip = match choice % 4 {
        0 => Some("tool".to_string()),
        1 => Some("link2".to_string()),
        _ => None,
    };
    let opts = dexplore::robot::LoadOptions { tip, task: None };
    if let Ok(robot) = dexplore::robot::parse_robot(text, std::path::Path::new("fuzz.urdf"), &opts) {
        dexplore_fuzz_check::robot(&robot);
    }
});

#[path = "check.rs"]
mod dexplore_fuzz_check;
