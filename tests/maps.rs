//! Workspace maps against brute force, f64 re-evaluation and the thesis's maximum reach.

mod common;

use common::gpu::gpu;
use dexplore::batch::{CpuEvaluator, Evaluator};
use dexplore::explore::map::*;
use dexplore::kinematics::{forward, measure_jacobian};
use dexplore::measures::KinematicMeasures;
use dexplore::robot::{planar3, rediestro};
use dexplore::util::SplitMix64;
use std::f64::consts::PI;

fn m3(robot: &dexplore::Robot, q: &[f64]) -> f64 {
    KinematicMeasures::of(&measure_jacobian(robot, &forward(robot, q))).m3
}

#[test]
fn planar_map_best_m3_equals_brute_force_over_the_self_motion() {
    let robot = planar3();
    let opts = PlanarMapOptions { cell: 0.05, phi_samples: 720, joint_cell: 0.1 };
    let map = planar_map(&robot, &CpuEvaluator::new(), &opts).unwrap();
    let ws = &map.workspace;
    let best = ws.of(MapMeasure::M3);
    let l = [1.0, 1.0, 1.0];
    let mut rng = SplitMix64::new(51);
    let mut tested = 0;
    while tested < 25 {
        let (i, j) = ((rng.uniform() * ws.nx as f64) as usize, (rng.uniform() * ws.ny as f64) as usize);
        let v = best[j * ws.nx + i];
        let (x, y) = (ws.x0 + i as f64 * ws.dx, ws.y0 + j as f64 * ws.dy);
        if v.is_nan() {
            assert!((x * x + y * y).sqrt() > 3.0 - 1e-9, "reachable cell ({x}, {y}) has no value");
            continue;
        }
        tested += 1;
        // Brute force at the cell itself (not at (r, 0)): 5000 orientations × 2 branches = 10⁴ samples.
        let k = 5000;
        let mut curve = Vec::new();
        for s in 0..k {
            let phi = 2.0 * PI * s as f64 / k as f64;
            let mut bestq = f64::NAN;
            for elbow in [1.0, -1.0] {
                if let Some(q) = planar3r_ik(&l, x, y, phi, elbow) {
                    let p = forward(&robot, &q).tool.pos;
                    assert!((p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9, "IK misses the cell");
                    bestq = if bestq.is_nan() { m3(&robot, &q) } else { bestq.max(m3(&robot, &q)) };
                }
            }
            curve.push(bestq);
        }
        let (arg, brute) = curve
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_nan())
            .fold((0, f64::MIN), |a, (i, v)| if *v > a.1 { (i, *v) } else { a });
        // Resolution: how much M3 varies within one map step (2π/720 = 7 brute steps) of the optimum.
        let w = k / 720 + 1;
        let tol = (0..=2 * w)
            .map(|d| curve[(arg + k - w + d) % k])
            .filter(|v| !v.is_nan())
            .map(|v| (brute - v).abs())
            .fold(0.0, f64::max);
        // Neither sampling is a subset of the other: they agree to the coarser one's resolution.
        assert!(
            (brute - v).abs() <= tol + 1e-12,
            "map {v} vs brute force {brute} (resolution {tol}) at ({x:.2}, {y:.2})"
        );
    }
}

#[test]
fn planar_joint_map_does_not_depend_on_q1() {
    let robot = planar3();
    let opts = PlanarMapOptions { cell: 0.2, phi_samples: 36, joint_cell: 0.2 };
    let map = planar_map(&robot, &CpuEvaluator::new(), &opts).unwrap();
    let jm = &map.joint;
    let mut rng = SplitMix64::new(52);
    for _ in 0..200 {
        let (i, j) = ((rng.uniform() * jm.nx as f64) as usize, (rng.uniform() * jm.ny as f64) as usize);
        let q = [rng.range(-PI, PI), jm.x0 + i as f64 * jm.dx, jm.y0 + j as f64 * jm.dy];
        let v = jm.of(MapMeasure::M3)[j * jm.nx + i];
        assert!((v - m3(&robot, &q)).abs() < 1e-12);
    }
}

fn check_voxel_map(ev: &dyn Evaluator) {
    let robot = rediestro();
    let map = voxel_map(&robot, ev, &VoxelMapOptions { voxel: 0.05, samples: 100_000, seed: 3 }).unwrap();
    assert!(map.voxels.len() > 1000);
    let total: u64 = map.voxels.values().map(|v| v.count).sum();
    assert_eq!(total, 100_000, "every sample lands in exactly one voxel");
    for (idx, v) in &map.voxels {
        let p = forward(&robot, &v.best_m3_q).tool.pos;
        assert_eq!(map.index_of([p.x, p.y, p.z]), *idx, "stored best configuration lies outside its voxel");
        assert!((m3(&robot, &v.best_m3_q) - v.best[2]).abs() < 1e-4, "best_m3 not reproduced");
        // No voxel beyond the maximum reach of Table 5.1 (1488.0 mm): its nearest point is within it.
        let near: f64 = (0..3)
            .map(|d| {
                let (a, b) = (idx[d] as f64 * map.voxel, (idx[d] + 1) as f64 * map.voxel);
                if a > 0.0 {
                    a
                } else if b < 0.0 {
                    -b
                } else {
                    0.0
                }
            })
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        assert!(near <= 1.488 + 1e-9, "voxel {idx:?} beyond the maximum reach");
    }
    assert!(map.max_distance <= 1.4881, "a sample reached {} m", map.max_distance);
}

/// `--polish` on the voxels near home: no voxel gets worse in any measure, every polished best
/// configuration lies in its voxel and reproduces its best M3 in f64, the home voxel reaches
/// cond(J) ≤ 1.1, and no voxel's polished M3 is beaten by dense sampling of its own self-motion
/// neighbourhood (random joint perturbations projected back onto the held point).
#[test]
fn polish_improves_voxels_without_leaving_them() {
    let robot = rediestro();
    let mut map =
        voxel_map(&robot, &CpuEvaluator::new(), &VoxelMapOptions { voxel: 0.05, samples: 200_000, seed: 5 }).unwrap();
    let home = forward(&robot, robot.home.as_ref().unwrap()).tool.pos;
    let hv = map.index_of([home.x, home.y, home.z]);
    map.voxels.retain(|k, _| (0..3).all(|d| (k[d] - hv[d]).abs() <= 2));
    let before = map.clone();
    let report = polish(&robot, &mut map).unwrap();
    assert!(report.improved > 0, "{report:?}");
    for (idx, v) in &map.voxels {
        let b = &before.voxels[idx];
        for (k, m) in MapMeasure::ALL.iter().enumerate() {
            assert!(
                !m.better(b.best[k], v.best[k]),
                "voxel {idx:?} got worse in {}: {} → {}",
                m.name(),
                b.best[k],
                v.best[k]
            );
        }
        let p = forward(&robot, &v.best_m3_q).tool.pos;
        assert_eq!(map.index_of([p.x, p.y, p.z]), *idx, "polished configuration left its voxel");
        assert!((m3(&robot, &v.best_m3_q) - v.best[2]).abs() < 1e-4, "best_m3 not reproduced");
    }
    let cj = map.voxels[&hv].best[1];
    eprintln!("home voxel: cond(J) {} sampled → {} polished ({report:?})", before.voxels[&hv].best[1], cj);
    assert!(cj <= 1.1, "home voxel best cond(J) {cj}");
    // Dense sampling around each polished optimum of the home voxel and its 26 neighbours: no
    // perturbed configuration whose point stays in the voxel beats it (to 1e-9).
    let mut rng = SplitMix64::new(11);
    for (idx, v) in map.voxels.iter().filter(|(k, _)| (0..3).all(|d| (k[d] - hv[d]).abs() <= 1)) {
        let mut tried = 0;
        for _ in 0..2000 {
            let x: Vec<f64> = v.best_m3_q.iter().map(|a| a + 0.02 * rng.normal()).collect();
            let p = forward(&robot, &x).tool.pos;
            if map.index_of([p.x, p.y, p.z]) == *idx {
                tried += 1;
                let f = m3(&robot, &x);
                assert!(f <= v.best[2] + 1e-9, "voxel {idx:?}: a sample beats the polished M3: {f} > {}", v.best[2]);
            }
        }
        assert!(tried > 100, "voxel {idx:?}: only {tried} samples stayed in the voxel");
    }
}

#[test]
fn voxel_map_winners_reproduce_in_f64_on_cpu() {
    check_voxel_map(&CpuEvaluator::new());
}

#[test]
fn voxel_map_winners_reproduce_in_f64_on_gpu() {
    if let Some(g) = gpu() {
        check_voxel_map(g);
    }
}

#[test]
fn bad_map_input_is_refused() {
    let robot = rediestro();
    let ev = CpuEvaluator::new();
    for h in [0.0, -0.05, f64::NAN] {
        let e = voxel_map(&robot, &ev, &VoxelMapOptions { voxel: h, ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("positive"), "{e}");
    }
    let e = voxel_map(&robot, &ev, &VoxelMapOptions { voxel: 1e-5, ..Default::default() }).unwrap_err();
    assert!(matches!(e, dexplore::Error::TooLarge { .. }), "{e}");
    let e = planar_map(&planar3(), &ev, &PlanarMapOptions { cell: 1e-5, ..Default::default() }).unwrap_err();
    assert!(matches!(e, dexplore::Error::TooLarge { .. }), "{e}");
    let e = planar_map(&robot, &ev, &PlanarMapOptions::default()).unwrap_err();
    assert!(e.to_string().contains("planar 3R"), "{e}");
}
