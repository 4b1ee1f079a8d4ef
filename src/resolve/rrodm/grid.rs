//! The multiple-shooting grid: node times and RK4 steps, chosen from the eigenvalues of the
//! state–costate system along a guess.

use super::RrodmProblem;
use crate::error::{Error, Result};
use crate::solver::Rhs;
use nalgebra::DVector;

/// The multiple-shooting grid chosen by [`adapted_grid`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grid {
    /// Segments.
    pub segments: usize,
    /// RK4 steps per segment.
    pub substeps: usize,
    /// The largest real part of an eigenvalue of ∂f/∂z along the guess (1/s): the rate of the
    /// fastest growing mode of the state–costate system.
    pub growth_rate: f64,
    /// The largest eigenvalue modulus (1/s), which sets the RK4 step.
    pub spectral_radius: f64,
    /// RK4 steps per segment of the refinement (see [`RrodmOptions::refine_substeps`](super::RrodmOptions::refine_substeps)).
    pub refine_substeps: usize,
}

/// The largest growth e^{(max Re λ)·h} of a mode over one segment that [`adapted_grid`] allows.
pub const MAX_SEGMENT_GROWTH_EXPONENT: f64 = 6.0;
/// The largest |λ|·h over one RK4 step that [`adapted_grid`] allows.
pub const MAX_STEP_EXPONENT: f64 = 0.6;
/// The largest |λ|·h over one RK4 step of the refinement: ten times finer, which brings the
/// motion within ~1e-6 rad of its continuous dynamics (measured on REDIESTRO, |λ| ≈ 55/s, where
/// 30 steps per 1/30 s segment, |λ|h = 0.06, do).
pub const MAX_REFINE_STEP_EXPONENT: f64 = 0.06;
/// The most segments [`adapted_grid`] chooses before calling the problem too stiff.
pub const MAX_SEGMENTS: usize = 400;

/// The classic multiple-shooting rule (Stoer & Bulirsch §7.3.5; Bock & Plitt 1984): segments
/// short enough that no mode of the linearized state–costate system grows by more than
/// e^6 ≈ 400 over one (so the Newton matrix stays well conditioned and its linear model
/// holds), and RK4 steps with |λ|h ≤ 0.6 for every eigenvalue λ of ∂f/∂z (well inside RK4's
/// stability region, accurate to ~1e-4 per step on the fastest mode), refined after convergence
/// to |λ|h ≤ 0.06 (see [`MAX_REFINE_STEP_EXPONENT`]). The eigenvalues are those
/// of ∂f/∂z at the node guesses. Never coarser than the scenario's grid. A problem whose fastest
/// mode needs more than [`MAX_SEGMENTS`] segments is too stiff: the error names R, the weight
/// that sets the costates' gain on the accelerations (−M⁻¹R⁻¹M⁻¹), and the factor by which
/// raising it would bring the grid within the limit (the rate scales as R^(−1/4)).
pub fn adapted_grid(
    problem: &RrodmProblem,
    times: &[f64],
    nodes: &[DVector<f64>],
    segments: usize,
    substeps: usize,
) -> Result<Grid> {
    let duration = times[times.len() - 1] - times[0];
    let (mut growth, mut radius) = (0.0f64, 0.0f64);
    for (t, z) in times.iter().zip(nodes) {
        let (_, j) = problem.f_jac(*t, z)?;
        for e in j.complex_eigenvalues().iter() {
            growth = growth.max(e.re);
            radius = radius.max(e.norm());
        }
    }
    // A motion with modes beyond 1e6/s is a guess gone astray, not a property of the weights.
    if !(growth.is_finite() && radius.is_finite() && radius < 1e6) {
        return Err(Error::invalid(
            "multiple-shooting grid",
            format!("the guess is unusable (∂f/∂z has an eigenvalue of modulus {radius:e}/s)"),
        ));
    }
    let need = (growth * duration / MAX_SEGMENT_GROWTH_EXPONENT).ceil() as usize;
    if need > MAX_SEGMENTS {
        let factor = (need as f64 / MAX_SEGMENTS as f64).powi(4);
        return Err(Error::TooStiff {
            growth_rate: growth,
            segments_needed: need,
            max_segments: MAX_SEGMENTS,
            r_factor: factor,
        });
    }
    let segments = segments.max(need);
    let h = duration / segments as f64;
    let substeps = substeps.max((radius * h / MAX_STEP_EXPONENT).ceil() as usize);
    let refine_substeps = (radius * h / MAX_REFINE_STEP_EXPONENT).ceil() as usize;
    Ok(Grid { segments, substeps, growth_rate: growth, spectral_radius: radius, refine_substeps })
}

/// The uniform grid of `intervals` intervals over [0, t_f]: the shooting nodes (an interval a
/// segment) and the RK4 steps (`segments × substeps` intervals) of every solve.
pub fn grid_times(duration: f64, intervals: usize) -> Vec<f64> {
    (0..=intervals).map(|i| duration * i as f64 / intervals as f64).collect()
}
