//! Continuation in the weights: from a solution for some weights to the solution for others, in
//! steps that halve where Newton fails.

use super::{RrodmOptions, RrodmProblem, RrodmRun, Weights};
use crate::error::{Error, Result};
use crate::solver::{ShootingOptions, ShootingSolution, shoot};
use nalgebra::DVector;

/// The most halvings of a continuation step in the weights.
pub const HALVINGS: u32 = 3;

/// A run for `target`'s weights by [`weight_homotopy`] from a solution (`nodes` at `times`) for
/// the weights `from`, a failed step halved up to `halvings` times; `label` names where the nodes
/// came from.
pub fn continue_in_weights(
    target: &RrodmProblem,
    times: Vec<f64>,
    shooting: &ShootingOptions,
    (from, nodes): (&Weights, Vec<DVector<f64>>),
    halvings: u32,
    label: &str,
) -> Result<RrodmRun> {
    let (solution, steps) = weight_homotopy(target, &times, shooting, from, nodes, halvings)?;
    let guess = if steps.len() > 1 { format!("{label} in {} weight steps", steps.len()) } else { label.to_string() };
    Ok(RrodmRun::new(solution, times, shooting.substeps, guess).continued(steps))
}

/// Weights a fraction `t` of the way from `a` to `b`: geometric in every entry (linear where an
/// entry is 0 at either end).
pub fn weights_between(a: &Weights, b: &Weights, t: f64) -> Weights {
    let mix = |x: &[f64], y: &[f64]| -> Vec<f64> {
        x.iter()
            .zip(y)
            .map(|(&u, &v)| if u > 0.0 && v > 0.0 { u.powf(1.0 - t) * v.powf(t) } else { u + t * (v - u) })
            .collect()
    };
    Weights {
        q: mix(&a.q, &b.q),
        r: mix(&a.r, &b.r),
        s: mix(&a.s, &b.s),
        w1: mix(&a.w1, &b.w1),
        w2: mix(&a.w2, &b.w2),
        v: mix(&a.v, &b.v),
    }
}

/// Continuation in the weights: Newton from `nodes`, a solution at weights `from`, to the
/// solution of `target` along [`weights_between`], in one step or, where Newton fails, in steps
/// halved (at most `halvings` times; a step that converges lets the next one double). Returns
/// the solution and the steps taken (fraction of the way, Newton iterations).
pub fn weight_homotopy(
    target: &RrodmProblem,
    times: &[f64],
    shooting: &ShootingOptions,
    from: &Weights,
    nodes: Vec<DVector<f64>>,
    halvings: u32,
) -> Result<(ShootingSolution, Vec<(String, usize)>)> {
    let (mut t, mut h) = (0.0f64, 1.0f64);
    let mut cur = nodes;
    let mut steps = Vec::new();
    let mut last = None;
    while t < 1.0 {
        let next = (t + h).min(1.0);
        let p = if next >= 1.0 {
            target.with_weights(target.weights.clone())
        } else {
            target.with_weights(weights_between(from, &target.weights, next))
        };
        match shoot(&p, &p, times, cur.clone(), shooting) {
            Ok(sol) => {
                steps.push((
                    if next >= 1.0 { "target".to_string() } else { format!("{next:.3} of the way") },
                    sol.report.iterations,
                ));
                cur = sol.nodes.clone();
                last = Some(sol);
                t = next;
                h *= 2.0;
            }
            Err(e) if h <= 0.5f64.powi(halvings as i32) => {
                return Err(e.with_context(format!("; in weight continuation at {next:.3} of the way, step {h}")));
            }
            Err(_) => h /= 2.0,
        }
    }
    Ok((last.ok_or_else(|| Error::invalid("weight continuation", "no step"))?, steps))
}

/// A solve by continuation: the solution, its steps (label, Newton iterations) and the last multiplier.
pub(super) type Continued = (ShootingSolution, Vec<(String, usize)>, f64);

/// Continuation in S from `guess`: Newton at S × m for each m of `opts.tracking_continuation`
/// until one converges, then [`weight_homotopy`] back to `target`'s weights. Returns the
/// solution, the steps and the m that worked.
pub(super) fn tracking_continuation(
    target: &RrodmProblem,
    opts: &RrodmOptions,
    times: &[f64],
    guess: Vec<DVector<f64>>,
) -> Result<Continued> {
    let mut last = Error::invalid("continuation in S", "no multipliers given");
    for &m in &opts.tracking_continuation {
        let w = Weights { s: target.weights.s.iter().map(|x| x * m).collect(), ..target.weights.clone() };
        let p = target.with_weights(w.clone());
        match shoot(&p, &p, times, guess.clone(), &opts.shooting) {
            Ok(sol) => {
                let first = (format!("S × {m}"), sol.report.iterations);
                match weight_homotopy(target, times, &opts.shooting, &w, sol.nodes, HALVINGS) {
                    Ok((sol, mut steps)) => {
                        steps.insert(0, first);
                        return Ok((sol, steps, m));
                    }
                    Err(e) => last = e,
                }
            }
            Err(e) => last = e,
        }
    }
    Err(last)
}
