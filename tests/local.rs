//! The chapter-2 local methods: tracking to their stated tolerances, and DLS through a
//! singularity where the pseudoinverse's joint rates blow up.

mod common;

use common::data;
use dexplore::batch::CpuEvaluator;
use dexplore::commands::{motion_rows, run_local};
use dexplore::measures::Measure;
use dexplore::resolve::local::{LocalMethod, LocalOptions};
use dexplore::scenario::{Initial, builtin_scenario, load_scenario};

/// The tolerances the README states: exact methods (with drift correction K = 50/s) track to
/// 1e-8 m; fixed DLS (ω = 1e-3) to 1e-3 m and the adaptive dampings to 1e-2 m away from
/// singularities.
fn tolerance(m: &LocalMethod) -> f64 {
    match m {
        LocalMethod::Dls { .. } => 1e-3,
        m if m.damped() => 1e-2,
        _ => 1e-8,
    }
}

#[test]
fn every_method_tracks_line_b_and_the_rediestro_line() {
    for name in ["planar-rrokm-line-b", "rediestro-rrokm-line"] {
        let mut s = builtin_scenario(name).unwrap();
        if name.starts_with("rediestro") {
            s.initial = Initial::Given(s.robot.home.clone().unwrap());
        }
        for m in LocalMethod::NAMES {
            let method = LocalMethod::by_name(m).unwrap();
            if m == "deb" && s.robot.dof() != s.robot.task_dim() + 1 {
                continue;
            }
            let motion =
                run_local(&s, &LocalOptions { method: method.clone(), ..Default::default() }, &CpuEvaluator::new())
                    .unwrap();
            let worst = motion_rows(&s.robot, &s, &motion).error.iter().copied().fold(0.0, f64::max);
            assert!(worst <= tolerance(&method), "{name} {m}: tracking error {worst:e} > {:e}", tolerance(&method));
        }
    }
}

#[test]
fn gradient_projection_raises_its_measure_over_the_pseudoinverse() {
    // The homogeneous term k(I − J⁺J)∇h must move the arm toward larger h (here M1).
    let s = builtin_scenario("planar-rrokm-line-b").unwrap();
    let ev = CpuEvaluator::new();
    let pinv = run_local(&s, &LocalOptions { method: LocalMethod::Pinv, ..Default::default() }, &ev).unwrap();
    let gp = run_local(
        &s,
        &LocalOptions {
            method: LocalMethod::GradientProjection { measure: Measure::M1, gain: 5.0 },
            ..Default::default()
        },
        &ev,
    )
    .unwrap();
    let (a, b) = (motion_rows(&s.robot, &s, &pinv), motion_rows(&s.robot, &s, &gp));
    let mean =
        |r: &dexplore::commands::MotionRows| r.measures.iter().map(|k| k.m1).sum::<f64>() / r.measures.len() as f64;
    assert!(mean(&b) > mean(&a), "gradient projection M1 {} not above pinv {}", mean(&b), mean(&a));
}

#[test]
fn dls_stays_bounded_through_a_singularity_where_the_pseudoinverse_does_not() {
    let s = load_scenario(data("planar2_through_origin.toml").to_str().unwrap()).unwrap();
    let ev = CpuEvaluator::new();
    let rate = |m: LocalMethod| {
        let motion = run_local(&s, &LocalOptions { method: m, ..Default::default() }, &ev);
        motion.map(|m| m.qd.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max))
    };
    let dls = rate(LocalMethod::Dls { damping: 1e-3 }).unwrap();
    assert!(dls < 10.0, "DLS joint rate {dls} rad/s");
    // The pseudoinverse either fails at the singularity or needs joint rates orders above DLS.
    match rate(LocalMethod::Pinv) {
        Ok(p) => assert!(p > 100.0 * dls, "pseudoinverse joint rate {p} vs DLS {dls}"),
        Err(e) => assert!(e.to_string().contains("singular"), "{e}"),
    }
    for m in ["nakamura", "kelmar", "chan"] {
        let r = rate(LocalMethod::by_name(m).unwrap()).unwrap();
        assert!(r < 200.0, "{m}: joint rate {r}");
    }
}
