//! Rollouts for RRODM seeding: the GPU kernel (f32) against its f64 CPU twin, and the twin
//! against the core's local pseudoinverse.

mod common;

use common::gpu::gpu;
use dexplore::batch::rollout::{CpuRollouts, RolloutProblem, RolloutScorer};
use dexplore::resolve::rrodm::Weights;
use dexplore::scenario::{Initial, Method, builtin_scenario};
use dexplore::util::SplitMix64;

fn problem(name: &str) -> RolloutProblem {
    let s = builtin_scenario(name).unwrap();
    let Method::Rrodm(o) = &s.method else { panic!() };
    let Initial::Given(q0) = &s.initial else { panic!() };
    RolloutProblem::new(&s.robot, &s.path, &o.weights, q0, 150, 3).unwrap()
}

fn candidates(p: &RolloutProblem, count: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    let (n, m) = (p.robot.dof(), p.robot.task_dim());
    let mut v = vec![0.0; p.coefficients()]; // the pseudoinverse itself
    for _ in 1..count {
        for _ in 0..p.basis * n {
            v.push(0.5 * rng.normal());
        }
        for _ in 0..p.basis * m {
            v.push(0.01 * rng.normal());
        }
    }
    v
}

#[test]
fn the_zero_candidate_is_the_drift_corrected_pseudoinverse() {
    for name in ["planar-rrodm", "rediestro-rrodm"] {
        let p = problem(name);
        let (score, qs) = p.run(&vec![0.0; p.coefficients()]).unwrap();
        // Against the core's RK4 pseudoinverse along the same grid (the rollout uses Euler).
        let s = builtin_scenario(name).unwrap();
        let times: Vec<f64> = (0..=150).map(|k| k as f64 / 150.0).collect();
        let opts = dexplore::resolve::local::LocalOptions::default();
        let pinv = dexplore::resolve::local::local(&s.robot, &s.path, &times, &p.q0, &opts).unwrap();
        let d =
            qs.iter().zip(&pinv.q).map(|(a, b)| common::amax(a.iter().zip(b).map(|(x, y)| x - y))).fold(0.0, f64::max);
        assert!(d < 2e-2, "{name}: Euler rollout and RK4 pseudoinverse differ by {d} rad");
        assert!(
            (score.objective - (score.dci + score.torque + score.tracking + score.terminal)).abs()
                < 1e-9 * score.objective
        );
        assert!(score.tracking < 1e-3 * score.objective, "{name}: the pseudoinverse tracks: {score:?}");
    }
}

#[test]
fn gpu_rollouts_agree_with_the_cpu_twin() {
    let Some(g) = gpu() else { return };
    for name in ["planar-rrodm", "rediestro-rrodm"] {
        let p = problem(name);
        let c = candidates(&p, 256, 71);
        let a = CpuRollouts.score(&p, &c).unwrap();
        let b = g.score(&p, &c).unwrap();
        let mut worst = 0.0f64;
        let mut worst_part = 0.0f64;
        let mut finite = 0;
        for (x, y) in a.iter().zip(&b) {
            if !x.objective.is_finite() {
                continue;
            }
            finite += 1;
            let e = (x.objective - y.objective).abs() / x.objective.abs();
            worst = worst.max(e);
            // Each part of P̃ as well, relative to P̃.
            for (u, v) in [(x.dci, y.dci), (x.torque, y.torque), (x.tracking, y.tracking), (x.terminal, y.terminal)] {
                worst_part = worst_part.max((u - v).abs() / x.objective.abs());
            }
        }
        eprintln!(
            "{name}: {finite} finite candidates, worst relative difference of P̃ between GPU f32 and CPU f64: {worst:.2e}"
        );
        eprintln!(
            "{name}: worst difference of a part (DCI, torque, tracking, terminal) relative to P̃: {worst_part:.2e}"
        );
        assert!(finite > 200 && worst < 3e-4, "{name}: worst {worst}");
        assert!(worst_part < 3e-4, "{name}: worst part {worst_part}");
        // The ranking the seeding uses: the CPU's best is among the GPU's best few.
        let best = |s: &[dexplore::batch::rollout::RolloutScore]| {
            (0..s.len()).min_by(|&i, &j| s[i].objective.total_cmp(&s[j].objective)).unwrap()
        };
        let ib = best(&a);
        assert!((b[ib].objective - b[best(&b)].objective).abs() <= 1e-3 * b[ib].objective, "{name}: rankings differ");
    }
}

#[test]
fn bad_rollout_batches_are_refused() {
    let p = problem("planar-rrodm");
    assert!(CpuRollouts.score(&p, &[0.0; 5]).is_err());
    assert!(
        RolloutProblem::new(
            &p.robot,
            &builtin_scenario("planar-rrodm").unwrap().path,
            &Weights::scalar(3, 2, 0.0, 1.0, 1.0, 1.0, 1.0),
            &p.q0,
            1,
            3
        )
        .is_err()
    );
}
