//! Leaving a stationary point that is not a minimum: along its direction of negative second
//! variation, then the direct method and Newton.

use super::chain::{Candidate, newton_from_descent, shoot_either};
use super::grid::grid_times;
use super::{RrodmOptions, RrodmProblem, RrodmRun};
use crate::error::{Error, Result, Solver, Stop};
use crate::resolve::direct::{descend, nodes};
use crate::solver::{CurvatureDirection, ShootingOptions};

/// The largest joint displacement (rad or m) of the perturbation that leaves a saddle in
/// [`escape_saddle`]: far enough that the direct method starts clearly below the saddle's P,
/// small against any joint's range.
pub const ESCAPE_STEP: f64 = 0.05;

/// An escape from a stationary point that is not a minimum (its Jacobi test found a conjugate
/// point): the motion moved along the direction of negative second variation `d` by ±ε
/// (max |εδq| = [`ESCAPE_STEP`]), lowers P for either sign; its torques by inverse dynamics at the
/// midpoint of every RK4 step of the run's grid start the direct method, which lowers P further
/// (every accepted step does), and Newton solves from its states and costates. Of the two signs,
/// the certified solution with the lower P; an error where neither gives a minimum below `run`.
pub fn escape_saddle(
    problem: &RrodmProblem,
    opts: &RrodmOptions,
    run: &RrodmRun,
    d: &CurvatureDirection,
) -> Result<RrodmRun> {
    let n = problem.n();
    let saddle = problem.metrics(&problem.samples(&run.solution.trajectory)?).objective;
    let size = d.dy.iter().map(|y| y.rows(0, n).amax()).fold(0.0, f64::max);
    if !(size > 0.0 && d.second_variation < 0.0) {
        return Err(Error::invalid("saddle escape", "the direction does not lower P"));
    }
    let (times, substeps) = (&run.times, run.substeps);
    let k = times.len() - 1;
    let steps = k * substeps;
    let fine = grid_times(problem.path.duration, steps);
    let nearest = |t: f64| {
        let j = d.times.partition_point(|x| *x < t).min(d.times.len() - 1);
        if j > 0 && (d.times[j - 1] - t).abs() < (d.times[j] - t).abs() { j - 1 } else { j }
    };
    let shooting = ShootingOptions { substeps, ..opts.shooting.clone() };
    let mut best: Option<Candidate> = None;
    let mut tried = Vec::new();
    let t0 = std::time::Instant::now();
    for sign in [1.0, -1.0] {
        let eps = sign * ESCAPE_STEP / size;
        let label = format!("escape from the saddle (P = {saddle:.4}) along δq × {:+.3}", eps);
        let outcome = (|| {
            let tau = (0..steps)
                .map(|i| Ok(problem.perturbed_point(d, nearest(0.5 * (fine[i] + fine[i + 1])), eps)?.2))
                .collect::<Result<Vec<_>>>()?;
            let descent = descend(problem, &fine, tau, &opts.descent)?;
            let nodes = nodes(&descent, substeps);
            let (solution, _) = newton_from_descent(problem, times, &descent, nodes, substeps, |g| {
                shoot_either(problem, times, g, &shooting)
            })?;
            let guess = format!("{label}, {} iterations of the direct method", descent.iterations);
            let run = RrodmRun {
                descent_iterations: descent.iterations,
                grid: run.grid,
                ..RrodmRun::new(solution, times.clone(), substeps, guess)
            };
            Candidate::of(problem, opts, run)
        })();
        match outcome {
            Ok(c) => {
                tried.push((
                    label,
                    format!(
                        "converged, P = {:.6}{}",
                        c.objective,
                        if c.certified { ", a local minimum" } else { ", not a minimum (conjugate point)" }
                    ),
                ));
                if c.certified && c.objective < saddle && best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            Err(e) => tried.push((label, format!("failed: {e}"))),
        }
    }
    let Some(mut best) = best else {
        return Err(Error::NotConverged {
            solver: Solver::SaddleEscape,
            why: Stop::NoCandidate,
            iterations: 0,
            residual: f64::NAN,
            tolerance: opts.shooting.tolerance,
            context: format!(
                ": no certified minimum below P = {saddle:.4} ({})",
                tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
            ),
        });
    };
    best.run.seed_seconds = t0.elapsed().as_secs_f64();
    best.run.tried = tried;
    Ok(best.run)
}
