//! Seeding: screen many candidates with the batch evaluator, refine the best on the CPU.
//!
//! For RROKM, the starting configuration is the best point of the self-motion set of x_d(t₀)
//! for the objective (§3.3 only assumed a local optimum): the self-motion set is sampled (closed
//! form for planar 3R arms, else random configurations projected onto the task), screened on the
//! batch evaluator, and the best few are polished by the per-sample SQP.

use crate::batch::{Evaluator, Outputs};
use crate::error::{Error, Result};
use crate::explore::map::{planar3r_ik, planar3r_lengths};
use crate::measures::Measure;
use crate::resolve::rrokm::{RrokmOptions, solve_sample};
use crate::resolve::task::project;
use crate::robot::Robot;
use crate::trajectory::Target;
use crate::util::SplitMix64;
use rayon::prelude::*;

/// Samples of the self-motion set {q : x(q) = x_d}: for a planar 3R arm, the closed-form IK over
/// `count / 2` tip orientations on each elbow branch; otherwise `count` random configurations
/// projected onto the task by Gauss–Newton, keeping those that converge.
pub fn self_motion_samples(robot: &Robot, target: &Target, count: usize, seed: u64) -> Vec<Vec<f64>> {
    if let Ok(l) = planar3r_lengths(robot) {
        let k = (count / 2).max(1);
        let mut out = Vec::with_capacity(2 * k);
        for i in 0..k {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / k as f64;
            for elbow in [1.0, -1.0] {
                if let Some(q) = planar3r_ik(&l, target.p.x, target.p.y, phi, elbow) {
                    out.push(q.to_vec());
                }
            }
        }
        return out;
    }
    let ranges = robot.joint_ranges();
    let mut rng = SplitMix64::new(seed);
    let starts: Vec<Vec<f64>> =
        (0..count).map(|_| ranges.iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect()).collect();
    starts
        .par_iter()
        .filter_map(|q| {
            let (p, err) = project(robot, q, target, 60, 1e-10);
            (err <= 1e-10).then_some(p)
        })
        .collect()
}

/// How the starting configuration was found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StartReport {
    /// Self-motion samples screened.
    pub screened: usize,
    /// Candidates polished by SQP.
    pub polished: usize,
    /// Best screened objective value.
    pub best_screened: f64,
    /// Objective at the polished start.
    pub value: f64,
    /// Seconds spent.
    pub seconds: f64,
}

/// The best point of the self-motion set of `target` for `measure`: screens `count` samples on
/// `ev`, polishes the `keep` best distinct ones with the SQP and returns the best.
pub fn best_start(
    robot: &Robot,
    target: &Target,
    measure: Measure,
    ev: &dyn Evaluator,
    count: usize,
    keep: usize,
) -> Result<(Vec<f64>, StartReport)> {
    let t = std::time::Instant::now();
    let samples = self_motion_samples(robot, target, count, 17);
    if samples.is_empty() {
        return Err(Error::OutOfReach { sample: 0, t: target.t, distance: f64::NAN });
    }
    let flat: Vec<f64> = samples.iter().flatten().copied().collect();
    let evals = ev.evaluate(robot, &flat, Outputs::KINEMATIC)?;
    let idx = Measure::ALL.iter().position(|m| *m == measure).expect("measure");
    let score = |v: f64| if measure.maximized() { -v } else { v };
    let mut order: Vec<usize> = (0..samples.len()).filter(|&i| evals[i].m[idx].is_finite()).collect();
    order.sort_by(|&a, &b| score(evals[a].m[idx]).total_cmp(&score(evals[b].m[idx])));
    let mut picked: Vec<usize> = Vec::new();
    for &i in &order {
        if picked.len() >= keep {
            break;
        }
        let far = picked.iter().all(|&j| samples[i].iter().zip(&samples[j]).any(|(a, b)| (a - b).abs() > 0.05));
        if far {
            picked.push(i);
        }
    }
    let opts = RrokmOptions { objective: measure, ..Default::default() };
    let polished: Vec<(Vec<f64>, f64)> = picked
        .par_iter()
        .filter_map(|&i| {
            let (q, r) = solve_sample(robot, target, &samples[i], None, &opts, 0).ok()?;
            Some((q, r.f))
        })
        .collect();
    let best_screened = order.first().map_or(f64::NAN, |&i| evals[i].m[idx]);
    // Optima come in families of equal value (the reflection of a planar arm about the line from
    // the base to the target, for one): among the ties, take the lexicographically smallest
    // configuration (angles wrapped to (−π, π]) so that equivalent objectives pick the same start.
    let fbest = polished.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let wrap = |q: &[f64]| {
        q.iter()
            .map(|a| (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI)
            .collect::<Vec<_>>()
    };
    let Some((q, f)) = polished
        .into_iter()
        .filter(|p| p.1 <= fbest + 1e-9 * (1.0 + fbest.abs()))
        .min_by(|a, b| wrap(&a.0).partial_cmp(&wrap(&b.0)).unwrap_or(std::cmp::Ordering::Equal))
    else {
        return Err(Error::NotConverged {
            solver: "SQP (starting configuration)".into(),
            iterations: 0,
            residual: f64::NAN,
            tolerance: opts.sqp.optimality_tol,
            context: format!(" for all {} candidates", picked.len()),
        });
    };
    let value = if measure.maximized() { -f } else { f };
    Ok((
        q,
        StartReport {
            screened: samples.len(),
            polished: picked.len(),
            best_screened,
            value,
            seconds: t.elapsed().as_secs_f64(),
        },
    ))
}
