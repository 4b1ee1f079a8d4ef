//! A waypoint CSV (`path.file`): an error or a path whose every point is finite. The first byte
//! chooses a planar or a spatial task.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&choice, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let Ok((times, points)) = dexplore::scenario::parse_waypoints(text, choice % 2 == 0) else { return };
    let fixed = dexplore::trajectory::OrientationPath::Fixed(nalgebra::Matrix3::identity());
    if let Ok(path) = dexplore::trajectory::TaskPath::waypoints(times, points, fixed) {
        for k in 0..=8 {
            let target = path.at(path.duration * k as f64 / 8.0);
            assert!(target.p.iter().chain(target.v.iter()).chain(target.a.iter()).all(|x| x.is_finite()), "{target:?}");
        }
    }
});
