//! RRODM (§4.2.2–4.2.3, SPEC §5): minimize P = φ + ∫ L dt with φ = ½e_fᵀW₁e_f + ½ė_fᵀW₂ė_f and
//! L = μ(q) + ½τᵀRτ + ½eᵀSe (+ ½q̇ᵀVq̇, an optional joint-rate weight beyond the thesis, zero by
//! default) over the dynamics M q̈ + b = τ. Its necessary conditions (Pontryagin,
//! all partials at fixed τ; the errata of (4.52) and (5.14) corrected) form a 4n-dimensional
//! TPBVP in z = (q, q̇, λ₁, λ₂):
//!
//! - q' = q̇,  q̇' = q̈ = M⁻¹(τ* − b),  τ* = −R⁻¹M⁻¹λ₂ (4.51)
//! - λ₁' = −∇μ − J_eᵀSe + [∂ID/∂q]ᵀν,  ν = M⁻¹λ₂, ID = Mq̈ + b at the current q̈
//! - λ₂' = −λ₁ + [∂b/∂q̇]ᵀν − Vq̇
//! - q(t₀) = q₀, q̇(t₀) = q̇₀;  (λ₁, λ₂)(t_f) = ∇_{(q, q̇)} φ (4.53–4.54)
//!
//! One idea a module: [`problem`] (the weights, the right-hand side with its exact Jacobian, the
//! boundary conditions), [`grid`] (node times and RK4 steps), [`guess`] (kinematic motions and the
//! direct method), [`chain`] (the solve: which guesses, in which order, with which fallbacks),
//! [`continuation`] (in the weights), [`saddle`] (leaving a stationary point that is not a
//! minimum) and [`metrics`] (the motion's samples and figures of merit).

pub mod chain;
pub mod continuation;
pub mod grid;
pub mod guess;
pub mod metrics;
pub mod problem;
pub mod saddle;

pub use chain::{HANDOFF_DECREASE, Seeds, refine, rrodm, rrodm_with};
pub use continuation::{HALVINGS, continue_in_weights, weight_homotopy, weights_between};
pub use grid::{
    Grid, MAX_REFINE_STEP_EXPONENT, MAX_SEGMENT_GROWTH_EXPONENT, MAX_SEGMENTS, MAX_STEP_EXPONENT, adapted_grid,
    grid_times,
};
pub use guess::{descent_guess, guess_from_motion, kinematic_guess, kinematic_motion, refine_descent};
pub use metrics::{RrodmMetrics, RrodmSample, acceleration_perturbation, integrate};
pub use problem::{RrodmProblem, Weights};
pub use saddle::{ESCAPE_STEP, escape_saddle};

use crate::solver::{Certificate, ShootingReport, ShootingSolution};
use nalgebra::DVector;

/// The kinematic motion the default initial guess is built on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeedKind {
    /// The pseudoinverse from q₀ along the path (drift-corrected).
    Pinv,
    /// RROKM (M3) along the path from the M3 optimum nearest q₀.
    Rrokm,
}

/// Options of [`rrodm`].
#[derive(Clone, Debug)]
pub struct RrodmOptions {
    /// The weights.
    pub weights: Weights,
    /// Number of shooting segments K (nodes at K + 1 equally spaced times).
    pub segments: usize,
    /// Newton and integrator settings.
    pub shooting: crate::solver::ShootingOptions,
    /// The kinematic motion of the default guess.
    pub seed: SeedKind,
    /// If Newton fails from the seed, continue in Q from these multipliers of the DCI weight
    /// (each solution seeds the next) down to the requested Q.
    pub continuation: Vec<f64>,
    /// If that fails too, solve with S multiplied by each of these in turn (tighter tracking
    /// brings the optimal motion towards the kinematic guess) and follow the weights back to the
    /// requested S by [`weight_homotopy`].
    pub tracking_continuation: Vec<f64>,
    /// q̇(t₀) (default: at rest).
    pub initial_velocity: Option<Vec<f64>>,
    /// The direct method that builds the first guess.
    pub descent: crate::resolve::direct::DescentOptions,
    /// After convergence, solve again with this many RK4 steps per segment from the converged
    /// nodes (a few Newton iterations) when it exceeds `shooting.substeps`: the accuracy of a fine
    /// integrator for the price of a coarse one's iterations.
    pub refine_substeps: usize,
    /// Where the returned solution is a saddle (a conjugate point), leave it along its direction
    /// of negative curvature ([`escape_saddle`]) and return the minimum reached, if any.
    pub escape_saddles: bool,
}

/// The result of [`rrodm`].
#[derive(Clone, Debug)]
pub struct RrodmRun {
    /// The converged TPBVP solution.
    pub solution: ShootingSolution,
    /// The node times.
    pub times: Vec<f64>,
    /// Continuation steps that were needed: (step, Newton iterations), e.g. ("Q × 0.01", 9) or
    /// ("S × 10", 15), ending with the target's; empty if none.
    pub continuation: Vec<(String, usize)>,
    /// Seconds spent building the seed.
    pub seed_seconds: f64,
    /// Newton iterations over all continuation steps.
    pub total_iterations: usize,
    /// Refinement: (substeps, Newton iterations, largest change of any node value).
    pub refinement: Option<(usize, usize, f64)>,
    /// The Newton report of the coarse solve (before refinement); `solution.report` is the last.
    pub coarse_report: ShootingReport,
    /// Which initial guess the solution came from.
    pub guess: String,
    /// Guesses tried before it (label, outcome).
    pub tried: Vec<(String, String)>,
    /// Iterations of the direct method ([`descend`](crate::resolve::direct::descend)) that built the guess (0: none).
    pub descent_iterations: usize,
    /// RK4 steps per segment of `solution` (before any refinement).
    pub substeps: usize,
    /// The discretization chosen for the problem, when the direct method ran.
    pub grid: Option<Grid>,
    /// The Jacobi test of the second variation at `solution.nodes` on `substeps` RK4 steps per
    /// segment, where it was run (cleared by anything that moves the nodes).
    pub certificate: Option<Certificate>,
    /// Seconds spent on that test.
    pub certificate_seconds: f64,
}

impl RrodmRun {
    /// A run of one Newton solve from `guess` (its label) on `substeps` RK4 steps per segment:
    /// no continuation, refinement, direct method or certificate yet.
    pub fn new(solution: ShootingSolution, times: Vec<f64>, substeps: usize, guess: String) -> Self {
        Self {
            coarse_report: solution.report.clone(),
            total_iterations: solution.report.iterations,
            solution,
            times,
            continuation: Vec::new(),
            seed_seconds: 0.0,
            refinement: None,
            guess,
            tried: Vec::new(),
            descent_iterations: 0,
            substeps,
            grid: None,
            certificate: None,
            certificate_seconds: 0.0,
        }
    }

    /// The Jacobi test of the second variation at the run's nodes on its own RK4 grid
    /// (`substeps` per segment), reading the solution's trajectory where it is on that grid (no
    /// refinement since).
    pub fn jacobi_test(&self, problem: &RrodmProblem) -> crate::error::Result<crate::solver::Certificate> {
        let known = self.refinement.is_none().then_some(&self.solution.trajectory[..]);
        crate::solver::conjugate_point_test(problem, problem, &self.times, &self.solution.nodes, self.substeps, known)
    }

    /// The run's certificate: the one it holds, else the Jacobi test's ([`Self::jacobi_test`]),
    /// kept with its time in `certificate_seconds`.
    pub fn certify(&mut self, problem: &RrodmProblem) -> crate::error::Result<crate::solver::Certificate> {
        if let Some(c) = self.certificate {
            return Ok(c);
        }
        let t = std::time::Instant::now();
        let c = self.jacobi_test(problem)?;
        self.certificate = Some(c);
        self.certificate_seconds = t.elapsed().as_secs_f64();
        Ok(c)
    }

    /// The same run reached by continuation `steps` (label, Newton iterations), which count
    /// towards its iterations.
    pub fn continued(self, steps: Vec<(String, usize)>) -> Self {
        let total_iterations = steps.iter().map(|s| s.1).sum::<usize>().max(self.solution.report.iterations);
        Self { continuation: steps, total_iterations, ..self }
    }
}

/// A labelled node guess for the TPBVP (the nodes z = (y, λ) at the shooting times).
pub type Guess = (String, Vec<DVector<f64>>);
