//! A number list of the command line (`--q-deg a,b,c`, `--qdot-rad …`): an error or finite numbers.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(v) = dexplore::input::parse_numbers(text, "--q-deg") {
        assert!(!v.is_empty() && v.iter().all(|x| x.is_finite()));
    }
});
