//! What every accepted robot must satisfy: measures at the middle of its joint ranges without
//! NaN (∞ only where a measure is unbounded: M2 at a singularity, cond(M) of a massless chain).

pub fn robot(robot: &dexplore::robot::Robot) {
    let q: Vec<f64> = robot.joint_ranges().iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
    let r = dexplore::commands::measures(robot, &q, None).expect("measures of an accepted robot");
    for (what, x) in [("m1", r.m1), ("m3", r.m3), ("m4", r.m4), ("dci", r.dci)] {
        assert!(x.is_finite(), "{what} = {x}");
    }
    assert!(!r.m2.is_nan() && !r.cond_m.is_nan(), "m2 {} cond_m {}", r.m2, r.cond_m);
    assert!(r.mass_matrix.iter().flatten().chain(r.jacobian.iter().flatten()).all(|x| x.is_finite()));
}
