//! Seeding: screen many candidates with the batch evaluator, refine the best on the CPU.
//!
//! For RROKM, the starting configuration is the best point of the self-motion set of x_d(t₀)
//! for the objective (§3.3 only assumed a local optimum): the self-motion set is sampled (closed
//! form for planar 3R arms, else random configurations projected onto the task), screened on the
//! batch evaluator, and the best few are polished by the per-sample SQP.

use crate::batch::{Evaluator, Outputs};
use crate::error::{Error, Result, Solver, Stop};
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
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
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
        return Err(Error::OutOfReach { sample: 0, t: target.t, miss: crate::error::Miss::NoSample });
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
            solver: Solver::StartConfiguration,
            why: Stop::NoCandidate,
            iterations: 0,
            residual: f64::NAN,
            tolerance: opts.sqp.optimality_tol,
            context: format!(" ({} candidates)", picked.len()),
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

/// Options of [`rrodm_seeds`].
#[derive(Clone, Debug)]
pub struct RrodmSeedOptions {
    /// Candidates per round.
    pub candidates: usize,
    /// Rounds: the first samples around the pseudoinverse, each next one around the elite of
    /// the rounds before (cross-entropy method).
    pub rounds: usize,
    /// Elite size.
    pub elite: usize,
    /// Sine basis functions per candidate.
    pub basis: usize,
    /// Euler steps per shooting segment.
    pub steps_per_segment: usize,
    /// Standard deviation of the null-space coefficients in the first round (rad/s).
    pub null_scale: f64,
    /// Standard deviation of the task-offset coefficients in the first round (m).
    pub offset_scale: f64,
    /// Guesses returned, best first.
    pub keep: usize,
    /// Random seed.
    pub seed: u64,
    /// The kinematic motion the candidates' null space follows (None: none).
    pub reference: Option<crate::resolve::rrodm::SeedKind>,
    /// Null-space gain toward it (1/s).
    pub reference_gain: f64,
}

impl Default for RrodmSeedOptions {
    fn default() -> Self {
        Self {
            candidates: 1024,
            rounds: 2,
            elite: 32,
            basis: 3,
            steps_per_segment: 5,
            null_scale: 0.3,
            offset_scale: 0.01,
            keep: 3,
            seed: 7,
            reference: Some(crate::resolve::rrodm::SeedKind::Rrokm),
            reference_gain: 20.0,
        }
    }
}

/// What the rollout screening did.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RrodmSeedReport {
    /// Candidates scored over all rounds.
    pub scored: usize,
    /// P̃ of the reference motion (all coefficients zero).
    pub reference_score: f64,
    /// P̃ of the best candidate.
    pub best_score: f64,
    /// Seconds (rollouts and guess construction).
    pub seconds: f64,
    /// What scored the rollouts.
    pub scorer: String,
}

/// RRODM initial guesses from GPU rollouts: candidate motions from q₀ are screened by their
/// RRODM score P̃ (see [`crate::batch::rollout`]), and the `keep` best become node guesses
/// (state from the f64 twin's motion, costates as in [`crate::resolve::rrodm::guess_from_motion`]).
pub fn rrodm_seeds(
    robot: &Robot,
    path: &crate::trajectory::TaskPath,
    q0: &[f64],
    weights: &crate::resolve::rrodm::Weights,
    segments: usize,
    scorer: &dyn crate::batch::rollout::RolloutScorer,
    opts: &RrodmSeedOptions,
) -> Result<(Vec<crate::resolve::rrodm::Guess>, RrodmSeedReport)> {
    use crate::batch::rollout::RolloutProblem;
    let t = std::time::Instant::now();
    let steps = segments * opts.steps_per_segment;
    let mut problem = RolloutProblem::new(robot, path, weights, q0, steps, opts.basis)?;
    if let Some(kind) = opts.reference {
        let fine: Vec<f64> = (0..=steps).map(|k| problem.h * k as f64).collect();
        problem.reference = crate::resolve::rrodm::kinematic_motion(robot, path, q0, kind, &fine)?;
        problem.reference_gain = opts.reference_gain;
    }
    let k = problem.coefficients();
    let n = robot.dof();
    let mut rng = SplitMix64::new(opts.seed);
    let scale: Vec<f64> =
        (0..k).map(|i| if i < opts.basis * n { opts.null_scale } else { opts.offset_scale }).collect();
    let (mut mean, mut sd) = (vec![0.0; k], scale.clone());
    let mut pool: Vec<(f64, Vec<f64>)> = Vec::new();
    for round in 0..opts.rounds.max(1) {
        let mut batch: Vec<f64> = Vec::with_capacity(opts.candidates * k);
        for c in 0..opts.candidates {
            for i in 0..k {
                // The first candidate of the first round is the reference motion itself.
                let x = if round == 0 && c == 0 { 0.0 } else { mean[i] + sd[i] * rng.normal() };
                batch.push(x);
            }
        }
        let scores = scorer.score(&problem, &batch)?;
        pool.extend(
            scores
                .iter()
                .zip(batch.chunks(k))
                .filter(|(s, _)| s.objective.is_finite())
                .map(|(s, c)| (s.objective, c.to_vec())),
        );
        pool.sort_by(|a, b| a.0.total_cmp(&b.0));
        if pool.is_empty() {
            return Err(Error::NotConverged {
                solver: Solver::GpuSeeding,
                why: Stop::Diverged,
                context: format!(
                    "every one of the {} rollouts diverged (non-finite P); solve without --gpu-seeds",
                    batch.len() / k.max(1)
                ),
                iterations: 1,
                residual: f64::NAN,
                tolerance: f64::NAN,
            });
        }
        let elite = &pool[..opts.elite.min(pool.len())];
        for i in 0..k {
            let mu = elite.iter().map(|e| e.1[i]).sum::<f64>() / elite.len() as f64;
            let var = elite.iter().map(|e| (e.1[i] - mu).powi(2)).sum::<f64>() / elite.len() as f64;
            mean[i] = mu;
            sd[i] = var.sqrt().max(0.05 * scale[i]);
        }
    }
    let reference_score = problem.run(&vec![0.0; k]).map(|r| r.0.objective).unwrap_or(f64::INFINITY);
    let best_score = pool.first().map_or(f64::INFINITY, |p| p.0);
    // Distinct guesses: coefficient vectors at least 10 % of the first round's scale apart.
    let mut picked: Vec<&(f64, Vec<f64>)> = Vec::new();
    for cand in &pool {
        if picked.len() >= opts.keep {
            break;
        }
        if picked.iter().all(|p| p.1.iter().zip(&cand.1).zip(&scale).any(|((a, b), s)| (a - b).abs() > 0.1 * s)) {
            picked.push(cand);
        }
    }
    let mut guesses = Vec::new();
    for (rank, (score, c)) in picked.into_iter().enumerate() {
        let (_, qs) = problem.run(c)?;
        let g = crate::resolve::rrodm::guess_from_motion(robot, weights, &qs, problem.h, opts.steps_per_segment)?;
        guesses.push((format!("GPU seed {} (P̃ = {score:.4})", rank + 1), g));
    }
    Ok((
        guesses,
        RrodmSeedReport {
            scored: opts.rounds.max(1) * opts.candidates,
            reference_score,
            best_score,
            seconds: t.elapsed().as_secs_f64(),
            scorer: scorer.describe(),
        },
    ))
}
