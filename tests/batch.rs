//! The batch evaluator: one suite run against both backends (closed forms, SPEC values,
//! singularities, streaming), and GPU (f32) against CPU (f64) on 10⁵ random configurations.

mod common;

use common::gpu::gpu;
use common::*;
use dexplore::batch::{CpuEvaluator, Eval, Evaluator, GpuEvaluator, Outputs};
use dexplore::robot::{DhConvention, DhRow, Inertial, JointKind, Task, from_dh, planar3, rediestro};
use dexplore::spatial::Frame;
use dexplore::util::SplitMix64;
use nalgebra::{Matrix3, Vector3};

/// Relative error, with a floor for values that are zero.
fn rel(a: f64, b: f64) -> f64 {
    if a == b { 0.0 } else { (a - b).abs() / b.abs().max(1e-300) }
}

fn random_configs(robot: &dexplore::Robot, count: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    (0..count).flat_map(|_| random_state(robot, &mut rng).0).collect()
}

/// planar3 against the thesis's closed forms (3.14), (3.17)–(3.18), (3.21)–(3.25).
fn planar3_matches_closed_forms(ev: &dyn Evaluator) {
    let r = planar3();
    let qs = random_configs(&r, 10_000, 41);
    let out = ev.evaluate(&r, &qs, Outputs::KINEMATIC).unwrap();
    for (q, e) in qs.chunks(3).zip(&out) {
        let (c1, s1) = (q[0].cos(), q[0].sin());
        let (c12, s12) = ((q[0] + q[1]).cos(), (q[0] + q[1]).sin());
        let (c123, s123) = ((q[0] + q[1] + q[2]).cos(), (q[0] + q[1] + q[2]).sin());
        assert!((e.position[0] - (c1 + c12 + c123)).abs() < 1e-5);
        assert!((e.position[1] - (s1 + s12 + s123)).abs() < 1e-5);
        let (s2, s3, s23) = (q[1].sin(), q[2].sin(), (q[1] + q[2]).sin());
        let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
        let t = 6.0 + 2.0 * c2 + 2.0 * c23 + 4.0 * c3;
        let d = (s2 + s23).powi(2) + (s23 + s3).powi(2) + s3 * s3;
        let disc = (t * t - 4.0 * d).max(0.0).sqrt();
        let (l1, l2) = ((t + disc) / 2.0, (t - disc) / 2.0);
        let cond = (l1 / l2).sqrt();
        if cond > 1e3 {
            continue;
        }
        let tol = 1e-5 * cond;
        assert!(rel(e.m[0], d.sqrt()) < tol, "M1 {} vs {}", e.m[0], d.sqrt());
        assert!(rel(e.m[1], cond) < tol, "M2 {} vs {cond}", e.m[1]);
        assert!(rel(e.m[2], d.sqrt() / (t / 2.0)) < tol, "M3 (3.18)");
        assert!(rel(e.m[3], l2.sqrt()) < tol, "M4");
    }
}

/// planar3's DCI and cond(M) against the corrected closed form (4.56) of M.
fn planar3_dynamic_measures_match_4_56(ev: &dyn Evaluator) {
    let r = planar3();
    let qs = random_configs(&r, 10_000, 42);
    let out = ev.evaluate(&r, &qs, Outputs::ALL).unwrap();
    for (q, e) in qs.chunks(3).zip(&out) {
        let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
        let m13 = 10.0 + 10.0 * c23 + 10.0 * c3;
        let m = Matrix3::new(
            60.0 + 40.0 * c2 + 20.0 * c23 + 20.0 * c3,
            30.0 + 20.0 * c2 + 10.0 * c23 + 20.0 * c3,
            m13,
            30.0 + 20.0 * c2 + 10.0 * c23 + 20.0 * c3,
            30.0 + 20.0 * c3,
            10.0 + 10.0 * c3,
            m13,
            10.0 + 10.0 * c3,
            10.0,
        );
        let ev3 = m.symmetric_eigen().eigenvalues;
        let cond = ev3.max() / ev3.min();
        let eps = m.trace() / 3.0;
        let mut dci = 0.0;
        for i in 0..3 {
            for j in i..3 {
                let x = if i == j { m[(i, j)] - eps } else { m[(i, j)] };
                dci += 0.5 * x * x;
            }
        }
        if cond > 1e3 {
            continue;
        }
        assert!(rel(e.cond_m, cond) < 1e-5 * cond, "cond M {} vs {cond}", e.cond_m);
        assert!(rel(e.dci, dci) < 1e-5 * cond, "DCI {} vs {dci}", e.dci);
    }
}

/// REDIESTRO at home: SPEC §1.
fn rediestro_home_matches_spec(ev: &dyn Evaluator) {
    let r = rediestro();
    let out = ev.evaluate(&r, &r.home.clone().unwrap(), Outputs::ALL).unwrap();
    let e = out[0];
    for (k, v) in [0.0618, 0.2314, 0.1747].iter().enumerate() {
        assert!((e.position[k] - v).abs() < 1e-4);
    }
    assert!((e.m[1] - 1.0002).abs() < 2e-4, "cond J_N {}", e.m[1]);
    assert!((e.m[2] - 1.0).abs() < 1e-6, "M3 {}", e.m[2]);
    assert!((e.m[3] - (7.0f64 / 3.0).sqrt()).abs() < 1e-3);
    assert!((e.cond_m - 873.15).abs() < 0.05 * 873.15 * 1e-2, "cond M {}", e.cond_m);
}

/// At a singular configuration M2 is +∞ and M1, M3, M4 vanish, never NaN.
fn singularity_gives_defined_values(ev: &dyn Evaluator) {
    let r = planar3();
    let out = ev.evaluate(&r, &[0.0, 0.0, 0.0, 0.3, 0.0, 0.0], Outputs::ALL).unwrap();
    // q = 0: the Jacobian's first row is exactly zero, so σ₂ = 0 exactly and M2 = +∞.
    assert_eq!(out[0].m[1], f64::INFINITY);
    assert_eq!(out[0].m[2], 0.0);
    for e in &out {
        // Outstretched (q₂ = q₃ = 0): rounding may leave σ₂ ~ 1e-17 instead of 0.
        assert!(e.m[1] > 1e5, "M2 {}", e.m[1]);
        assert!(e.m[0].abs() < 1e-5 && e.m[2].abs() < 1e-5 && e.m[3].abs() < 1e-5, "{:?}", e.m);
        assert!(e.m.iter().all(|x| !x.is_nan()));
        assert!(e.dci.is_finite() && e.cond_m.is_finite());
    }
}

/// Bad batches are refused with a clear error.
fn bad_batches_are_refused(ev: &dyn Evaluator) {
    let mut long = random_dh_arm(17, 3);
    long.name = "random17".into();
    let err = ev.evaluate(&long, &[0.0; 17], Outputs::ALL).unwrap_err().to_string();
    assert!(err.contains("17 joints"), "{err}");
    let mut none = planar3();
    none.joints.clear();
    assert!(ev.evaluate(&none, &[], Outputs::ALL).is_err());
    let r = planar3();
    assert!(ev.evaluate(&r, &[0.0, 1.0], Outputs::ALL).is_err());
    let err = ev.evaluate(&r, &[0.0, f64::NAN, 1.0], Outputs::ALL).unwrap_err().to_string();
    assert!(err.contains("configuration 1 joint 2 is NaN"), "{err}");
    // Deep inside a long batch (the evaluators test the values piece by piece, in parallel), and
    // the evaluator is whole afterwards.
    let mut qs = random_configs(&r, 10_000, 46);
    qs[7_776 * 3 + 2] = f64::NEG_INFINITY;
    let err = ev.evaluate(&r, &qs, Outputs::ALL).unwrap_err().to_string();
    assert!(err.contains("configuration 7777 joint 3 is -inf"), "{err}");
    qs[7_776 * 3 + 2] = 0.5;
    let after = ev.evaluate(&r, &qs, Outputs::ALL).unwrap();
    let again = ev.evaluate(&r, &qs[7_776 * 3..7_777 * 3], Outputs::ALL).unwrap();
    assert_eq!(after.len(), 10_000);
    assert_eq!(after[7_776].position, again[0].position);
    let want = dexplore::batch::reference(&r, &qs[7_776 * 3..7_777 * 3], Outputs::ALL);
    assert!(amax((0..3).map(|i| after[7_776].position[i] - want.position[i])) < 1e-5, "{:?}", after[7_776].position);
}

macro_rules! backend_suite {
    ($name:ident, $ev:expr) => {
        mod $name {
            use super::*;
            fn ev() -> Option<&'static dyn Evaluator> {
                $ev
            }
            #[test]
            fn planar3_closed_forms() {
                if let Some(e) = ev() {
                    planar3_matches_closed_forms(e)
                }
            }
            #[test]
            fn planar3_mass_matrix_closed_form() {
                if let Some(e) = ev() {
                    planar3_dynamic_measures_match_4_56(e)
                }
            }
            #[test]
            fn rediestro_home() {
                if let Some(e) = ev() {
                    rediestro_home_matches_spec(e)
                }
            }
            #[test]
            fn singularity() {
                if let Some(e) = ev() {
                    singularity_gives_defined_values(e)
                }
            }
            #[test]
            fn bad_batches() {
                if let Some(e) = ev() {
                    bad_batches_are_refused(e)
                }
            }
        }
    };
}

static CPU: std::sync::LazyLock<CpuEvaluator> = std::sync::LazyLock::new(CpuEvaluator::new);
backend_suite!(cpu, Some(&*CPU as &dyn Evaluator));
// One thread runs its chunks on the calling thread, not on the pool: its own path.
static CPU1: std::sync::LazyLock<CpuEvaluator> =
    std::sync::LazyLock::new(|| CpuEvaluator::with_threads(1).expect("a one-thread pool"));
backend_suite!(cpu1, Some(&*CPU1 as &dyn Evaluator));
backend_suite!(gpu_f32, gpu().map(|g| g as &dyn Evaluator));

/// A random 16-joint arm (the kernel's maximum) with prismatic joints, for GPU/CPU agreement.
fn random_dh_arm(n: usize, seed: u64) -> dexplore::Robot {
    let mut rng = SplitMix64::new(seed);
    let rows: Vec<DhRow> = (0..n)
        .map(|i| {
            let (a, b, c) = (rng.range(0.01, 0.05), rng.range(0.01, 0.05), rng.range(0.01, 0.05));
            DhRow {
                kind: if i % 5 == 2 { JointKind::Prismatic } else { JointKind::Revolute },
                a: rng.range(0.0, 0.3),
                d: rng.range(-0.2, 0.2),
                alpha: rng.range(-3.0, 3.0),
                theta: rng.range(-1.0, 1.0),
                inertial: Inertial {
                    mass: rng.range(0.5, 3.0),
                    com: Vector3::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)),
                    inertia: Matrix3::from_diagonal(&Vector3::new(b + c, a + c, a + b)),
                },
                limits: if i % 5 == 2 { Some([-0.3, 0.3]) } else { None },
            }
        })
        .collect();
    let mut r = from_dh("random16", DhConvention::Standard, &rows, Frame::identity());
    r.task = Task::Pose;
    r.characteristic_length = Some(0.5);
    r
}

/// Worst relative error divided by cond, per decade of cond, for each measure.
struct Worst {
    names: [&'static str; 6],
    by_decade: [[f64; 6]; 3],
    count: [usize; 3],
}

#[test]
fn gpu_f32_agrees_with_cpu_f64_on_random_configurations() {
    let Some(g) = gpu() else { return };
    let cpu = CpuEvaluator::new();
    for (robot, count) in
        [(planar3(), 100_001), (rediestro(), 100_000), (random_arm(), 100_000), (random_dh_arm(16, 5), 20_000)]
    {
        let qs = random_configs(&robot, count, 43);
        let a = cpu.evaluate(&robot, &qs, Outputs::ALL).unwrap();
        let b = g.evaluate(&robot, &qs, Outputs::ALL).unwrap();
        assert_eq!(a.len(), b.len());
        let mut w = Worst { names: ["m1", "m2", "m3", "m4", "dci", "cond_m"], by_decade: [[0.0; 6]; 3], count: [0; 3] };
        let mut worst_position = 0.0f64;
        let mut compared = [0usize; 2];
        for (x, y) in a.iter().zip(&b) {
            worst_position = worst_position.max(amax((0..3).map(|i| x.position[i] - y.position[i])));
            let cj = x.m[1];
            if cj < 1e3 {
                let d = cj.log10().floor().clamp(0.0, 2.0) as usize;
                w.count[d] += 1;
                compared[0] += 1;
                for k in 0..4 {
                    let e = rel(y.m[k], x.m[k]) / cj;
                    w.by_decade[d][k] = w.by_decade[d][k].max(e);
                    assert!(e <= 1e-5, "{}: {} GPU {} CPU {} (cond J {cj})", robot.name, w.names[k], y.m[k], x.m[k]);
                }
            }
            let cm = x.cond_m;
            if cm < 1e3 {
                let d = cm.log10().floor().clamp(0.0, 2.0) as usize;
                compared[1] += 1;
                for (k, (gv, cv)) in [(4, (y.dci, x.dci)), (5, (y.cond_m, x.cond_m))] {
                    let e = rel(gv, cv) / cm;
                    w.by_decade[d][k] = w.by_decade[d][k].max(e);
                    assert!(e <= 1e-5, "{}: {} GPU {gv} CPU {cv} (cond M {cm})", robot.name, w.names[k]);
                }
            }
        }
        eprintln!(
            "{} ({} configurations, {} with cond J < 1e3, {} with cond M < 1e3): worst |relative error| / cond, by decade of cond; worst position error {worst_position:.1e} m",
            robot.name, count, compared[0], compared[1]
        );
        eprintln!("  decade      {}", w.names.map(|n| format!("{n:>9}")).join(""));
        for d in 0..3 {
            let cells: Vec<String> = w.by_decade[d].iter().map(|v| format!("{v:>9.1e}")).collect();
            eprintln!("  [1e{d}, 1e{}) {}", d + 1, cells.join(""));
        }
        assert!(worst_position < 1e-4 * (1.0 + robot.reach_bound()), "position error {worst_position}");
        assert!(compared[0] > count / 4, "too few well-conditioned samples to test");
    }
}

#[test]
fn gpu_streams_batches_larger_than_one_chunk() {
    let Some(_) = gpu() else { return };
    // A separate evaluator with a 1000-configuration chunk limit: 10 500 configurations need 11 chunks.
    let small = GpuEvaluator::new(dexplore::batch::Precision::F32).unwrap().with_max_chunk(1000);
    assert_eq!(small.chunk_size(7), 1000);
    let r = rediestro();
    let qs = random_configs(&r, 10_500, 44);
    let a = CpuEvaluator::new().evaluate(&r, &qs, Outputs::ALL).unwrap();
    let b: Vec<Eval> = small.evaluate(&r, &qs, Outputs::ALL).unwrap();
    // The read-back copy a hardware GPU takes, where lavapipe's output is mapped directly.
    let copied = GpuEvaluator::new(dexplore::batch::Precision::F32).unwrap().with_max_chunk(1000).with_read_back_copy();
    let c: Vec<Eval> = copied.evaluate(&r, &qs, Outputs::ALL).unwrap();
    assert_eq!((b.len(), c.len()), (10_500, 10_500));
    for (x, y) in a.iter().zip(&b).chain(a.iter().zip(&c)) {
        assert!(amax((0..3).map(|i| x.position[i] - y.position[i])) < 1e-5, "chunk boundaries must not shift results");
        if x.m[1] < 1e3 {
            assert!(rel(y.m[2], x.m[2]) < 1e-5 * x.m[1]);
        }
        if x.cond_m < 1e3 {
            assert!(rel(y.cond_m, x.cond_m) < 1e-5 * x.cond_m);
        }
    }
}

#[test]
fn f64_kernel_matches_cpu_to_rounding_where_the_adapter_supports_it() {
    let Some(g) = gpu() else { return };
    let g64 = match GpuEvaluator::new(dexplore::batch::Precision::F64) {
        Ok(g64) => g64,
        // Only an adapter without SHADER_F64 skips; a kernel the adapter rejects fails.
        Err(dexplore::Error::NoAdapter { reason }) => {
            eprintln!("!!!!!!!! {}: {reason}: f64 kernel not tested !!!!!!!!", g.adapter());
            return;
        }
        Err(e) => panic!("the f64 kernel on {}: {e}", g.adapter()),
    };
    // REDIESTRO one configuration an invocation, planar3 four (counts that leave the last
    // invocation's later slots past the batch).
    for (r, count) in [(rediestro(), 5_000), (planar3(), 5_001), (planar3(), 3)] {
        let qs = random_configs(&r, count, 45);
        let a = CpuEvaluator::new().evaluate(&r, &qs, Outputs::ALL).unwrap();
        let b = g64.evaluate(&r, &qs, Outputs::ALL).unwrap();
        assert_eq!(b.len(), count);
        for (x, y) in a.iter().zip(&b) {
            for k in 0..4 {
                assert!(rel(y.m[k], x.m[k]) < 1e-11 * x.m[1].min(1e4), "{}: {k}: {} vs {}", r.name, y.m[k], x.m[k]);
            }
            assert!(rel(y.cond_m, x.cond_m) < 1e-11 * x.cond_m, "{}: cond M {} vs {}", r.name, y.cond_m, x.cond_m);
        }
    }
}

/// The CPU kernel (SIMD lanes, fused multiply–add, the symmetric Jacobi update) against the
/// core's f64 reference one configuration at a time (`batch::reference`: the kinematics, CRBA
/// and measures the solvers use), on 10⁵ random configurations of three robots and fewer on
/// eight more: the 16-joint arm with prismatic joints, 7- and 6-joint pose arms with a prismatic
/// joint (shapes the kernel is made for at compile time, as planar3's and REDIESTRO's), and the
/// 5-, 4-, 3-, 2- and 1-joint pose arms, whose Jacobians are taller than wide (k = 3 and 6 take
/// the vector cube root, k = 5 the library's power). Exactly singular and
/// nearly singular configurations sit at every lane position of planar3's batch, and no batch
/// length is a multiple of a lane count. The bound is 1e-12 of each quantity's scale: σ_max
/// for the singular values (so 1e-12·cond J relative for M1–M4: the accuracy of σ_min itself),
/// ‖M‖ for the DCI and cond M.
#[test]
fn cpu_kernel_matches_the_f64_reference_to_1e_12() {
    let cpu = CpuEvaluator::new();
    let short = |n: usize, seed: u64| {
        let mut r = random_dh_arm(n, seed);
        r.name = format!("random{n}-pose");
        r
    };
    for (robot, count) in [
        (planar3(), 100_003),
        (rediestro(), 100_003),
        (random_arm(), 100_003),
        (random_dh_arm(16, 5), 20_003),
        (short(7, 13), 20_003),
        (short(6, 12), 20_003),
        (short(5, 15), 20_003),
        (short(4, 9), 20_003),
        (short(3, 14), 20_003),
        (short(2, 10), 20_003),
        (short(1, 11), 20_003),
    ] {
        let n = robot.dof();
        let mut qs = random_configs(&robot, count, 46);
        if robot.name == "planar3" {
            // Group g holds, at lane g (of 8), q = 0 (σ₂ = 0 exactly); the next lane is 1e-9 off it.
            for g in 0..8 {
                qs[(9 * g) * n..(9 * g + 1) * n].copy_from_slice(&[0.0, 0.0, 0.0]);
                qs[(9 * g + 1) * n..(9 * g + 2) * n].copy_from_slice(&[0.3, 1e-9, 0.0]);
            }
        }
        let got = cpu.evaluate(&robot, &qs, Outputs::ALL).unwrap();
        let mut worst = [0.0f64; 4];
        for (i, (q, e)) in qs.chunks(n).zip(&got).enumerate() {
            let r = dexplore::batch::reference(&robot, q, Outputs::ALL);
            let what = || format!("{} configuration {i} {q:?}:\n kernel    {e:?}\n reference {r:?}", robot.name);
            assert!(e.m.iter().chain([&e.dci, &e.cond_m]).all(|x| !x.is_nan()), "NaN: {}", what());
            let p = amax((0..3).map(|k| e.position[k] - r.position[k])) / (1.0 + robot.reach_bound());
            if r.m[1] == f64::INFINITY {
                assert!(e.m[1] == f64::INFINITY && e.m[0] == 0.0 && e.m[2] == 0.0 && e.m[3] == 0.0, "{}", what());
            }
            // σ_max = M4·M2 where finite; at a singularity M1, M3, M4 are compared absolutely.
            let smax = if r.m[1].is_finite() { r.m[3] * r.m[1] } else { 1.0 };
            let cond_j = if r.m[1].is_finite() { r.m[1] } else { 1.0 };
            let sv = (rel(e.m[0], r.m[0]).min((e.m[0] - r.m[0]).abs()) / cond_j)
                .max(if r.m[1].is_finite() { rel(e.m[1], r.m[1]) / cond_j } else { 0.0 })
                .max(rel(e.m[2], r.m[2]).min((e.m[2] - r.m[2]).abs()) / cond_j)
                .max((e.m[3] - r.m[3]).abs() / smax);
            let dci = rel(e.dci, r.dci);
            let cm = rel(e.cond_m, r.cond_m) / r.cond_m;
            for (w, x) in worst.iter_mut().zip([p, sv, dci, cm]) {
                *w = w.max(x);
            }
            assert!(p <= 1e-12 && sv <= 1e-12 && dci <= 1e-12 && cm <= 1e-12, "{}", what());
        }
        eprintln!(
            "{} ({count}): worst position {:.1e}, singular values {:.1e}, DCI {:.1e}, cond M {:.1e} (of 1e-12)",
            robot.name, worst[0], worst[1], worst[2], worst[3]
        );
    }
}
