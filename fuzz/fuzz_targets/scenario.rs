//! A scenario file with the files it refers to: the input is split at NUL bytes into the
//! scenario's TOML, a robot file (written as both robot.toml and robot.urdf) and a waypoint CSV
//! (path.csv), all in a folder of this process; the scenario is loaded from there.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("dexplore-fuzz-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut parts = data.splitn(3, |b| *b == 0);
    let scenario = parts.next().unwrap_or_default();
    let robot = parts.next().unwrap_or_default();
    let csv = parts.next().unwrap_or_default();
    for (name, bytes) in [("scenario.toml", scenario), ("robot.toml", robot), ("robot.urdf", robot), ("path.csv", csv)]
    {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    if let Ok(s) = dexplore::scenario::load_scenario(dir.join("scenario.toml").to_str().unwrap()) {
        let _ = s.check();
        let t = s.path.duration;
        for k in 0..=4 {
            let target = s.path.at(t * k as f64 / 4.0);
            assert!(target.p.iter().chain(target.v.iter()).all(|x| x.is_finite()), "{target:?}");
        }
    }
});
