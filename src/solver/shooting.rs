//! Multiple shooting with Newton's method for two-point boundary-value problems
//! z' = f(t, z), r₀(z(t₀)) = 0, r_f(z(t_f)) = 0 — the method of IMSL's BVPMS that the thesis
//! used (§4.3). Segments are integrated by RK4 with sensitivities ([`Jacobian`]); the almost
//! block diagonal Newton system is solved by banded LU with partial pivoting (no condensing, which
//! is unstable for the exponentially dichotomous state–costate systems of optimal control).

use super::banded::{BandLu, BandMatrix};
use super::ode::{Jacobian, Rhs, Segment, rk4};
use crate::error::{Error, Result, Solver, Stop};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::time::Instant;

/// The boundary conditions of a TPBVP.
pub trait Boundary: Sync {
    /// r₀(z₀) and ∂r₀/∂z₀ (m₀ rows).
    fn initial(&self, z0: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)>;
    /// r_f(z_f) and ∂r_f/∂z_f (dim − m₀ rows).
    fn terminal(&self, zf: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)>;
}

/// Options of [`shoot`].
#[derive(Clone, Debug)]
pub struct ShootingOptions {
    /// RK4 steps per segment.
    pub substeps: usize,
    /// Newton iteration limit.
    pub max_iterations: usize,
    /// Convergence: scaled residual max |Fᵢ| / (1 + |zᵢ|) below this.
    pub tolerance: f64,
    /// Smallest damping factor tried before giving up.
    pub min_damping: f64,
    /// How a damped step is accepted.
    pub damping: Damping,
    /// The Newton matrix is kept for the next iteration (a simplified-Newton step, without new
    /// sensitivities) when the full step just taken contracted the correction at least this
    /// much, θ = ‖J⁻¹F(s + Δ)‖/‖Δ‖ ≤ this; 0 builds it at every iteration (plain Newton, whose
    /// quadratic rate tests the Jacobian).
    pub reuse_contraction: f64,
    /// The segments' sensitivities in the Newton matrix. [`Jacobian::Linearized`] takes half the
    /// right-hand-side Jacobians of [`Jacobian::Exact`], and Newton converges at the rate of its
    /// relative error from the exact matrix (the integrator's O(h⁴)): planar-rrodm's solve
    /// 848.0e6 → 794.9e6 instructions (callgrind, one thread), the same iterations.
    /// [`Jacobian::Pairs`] (the default) halves them again, and where its matrix gives no
    /// accepted step, Newton builds a `Linearized` one: planar-rrodm 539.4e6 → 495.4e6, its
    /// Q = 0 run 400.8e6 → 367.0e6, rediestro-rrodm 4.480e9 → 4.211e9, its Q = 0 run
    /// 3.618e9 → 3.444e9, the same iterations on all four built-in runs.
    /// [`Jacobian::Exact`] makes plain Newton quadratic, the test of the derivatives.
    pub jacobian: Jacobian,
}

/// The acceptance test of a damped Newton step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Damping {
    /// Deuflhard's natural monotonicity test: ‖J⁻¹F(s + αΔ)‖ ≤ (1 − α/4)‖Δ‖ (affine invariant).
    Natural,
    /// Armijo decrease of the residual norm ‖F‖₂.
    Residual,
}

impl Default for ShootingOptions {
    fn default() -> Self {
        Self {
            substeps: 10,
            max_iterations: 60,
            tolerance: 1e-10,
            min_damping: 1.0 / 4096.0,
            damping: Damping::Natural,
            reuse_contraction: 0.2,
            jacobian: Jacobian::Pairs,
        }
    }
}

/// What the Newton iteration did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ShootingReport {
    /// Newton iterations.
    pub iterations: usize,
    /// Scaled residual before each iteration and at the end.
    pub residuals: Vec<f64>,
    /// Damping factor of each step.
    pub damping: Vec<f64>,
    /// Newton matrices built and factored: one per iteration for plain Newton, fewer where
    /// simplified steps keep one, none for [`refine_chord`] given the coarse solve's.
    pub matrices: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// A converged solution: node values, the fine trajectory (every RK4 step) and the report.
#[derive(Clone, Debug)]
pub struct ShootingSolution {
    /// z at the nodes.
    pub nodes: Vec<DVector<f64>>,
    /// (t, z) at every RK4 step of every segment.
    pub trajectory: Vec<(f64, DVector<f64>)>,
    /// Report.
    pub report: ShootingReport,
    /// The factored Newton matrix last used (built at the returned nodes or at an iterate just
    /// before them), for a simplified-Newton refinement ([`refine_chord`]); none after one.
    pub newton: Option<BandLu>,
}

struct Eval {
    residual: DVector<f64>,
    scaled: f64,
    segments: Vec<Segment>,
    r0: (DVector<f64>, DMatrix<f64>),
    rf: (DVector<f64>, DMatrix<f64>),
}

fn evaluate(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    s: &[DVector<f64>],
    substeps: usize,
    jac: Option<Jacobian>,
    record: bool,
) -> Result<Eval> {
    let k = times.len() - 1;
    let segments: Vec<Segment> = (0..k)
        .into_par_iter()
        .map(|i| rk4(rhs, times[i], times[i + 1], &s[i], substeps, jac, record))
        .collect::<Result<_>>()?;
    let n = rhs.dim();
    let r0 = bc.initial(&s[0])?;
    let rf = bc.terminal(&s[k])?;
    let mut residual = DVector::zeros(n * (k + 1));
    let mut weighted = DVector::zeros(n * (k + 1));
    let m0 = r0.0.len();
    for i in 0..m0 {
        residual[i] = r0.0[i];
        weighted[i] = r0.0[i] / (1.0 + s[0].amax());
    }
    for (i, seg) in segments.iter().enumerate() {
        let d = &seg.end - &s[i + 1];
        for j in 0..n {
            residual[m0 + n * i + j] = d[j];
            weighted[m0 + n * i + j] = d[j] / (1.0 + s[i + 1][j].abs());
        }
    }
    for i in 0..rf.0.len() {
        residual[m0 + n * k + i] = rf.0[i];
        weighted[m0 + n * k + i] = rf.0[i] / (1.0 + s[k].amax());
    }
    // max |Fᵢ| / (1 + |zᵢ|).
    let scaled = if weighted.iter().all(|x| x.is_finite()) { weighted.amax() } else { f64::INFINITY };
    Ok(Eval { residual, scaled, segments, r0, rf })
}

/// The scaled residual max |Fᵢ|/(1 + |zᵢ|) of the multiple-shooting equations at the nodes `s`
/// (the measure [`shoot`]'s convergence test uses), from one integration without sensitivities;
/// +∞ where the integration fails.
pub fn scaled_residual(rhs: &dyn Rhs, bc: &dyn Boundary, times: &[f64], s: &[DVector<f64>], substeps: usize) -> f64 {
    evaluate(rhs, bc, times, s, substeps, None, false).map_or(f64::INFINITY, |e| e.scaled)
}

/// Solves the TPBVP by damped Newton on the multiple-shooting equations from the node guess `s`
/// (one state per node time). Fails with [`Error::NotConverged`] and the residual reached.
pub fn shoot(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    guess: Vec<DVector<f64>>,
    opts: &ShootingOptions,
) -> Result<ShootingSolution> {
    let start = Instant::now();
    let n = rhs.dim();
    let k = times.len().saturating_sub(1);
    if k == 0 || guess.len() != k + 1 {
        return Err(Error::invalid(
            "shooting nodes",
            format!("need at least 2 nodes with a guess at each (got {} times, {} guesses)", times.len(), guess.len()),
        ));
    }
    let mut s = guess;
    // A guess whose integration fails (e.g. a motion that blows up to NaN, where the mass
    // matrix is no longer positive definite) is a solver failure from that guess, said as such.
    // The sensitivities of the next Newton matrix: `Pairs` falls back to `Linearized` where its
    // steps fail.
    let mut jacobian = opts.jacobian;
    let mut ev =
        evaluate(rhs, bc, times, &s, opts.substeps, Some(jacobian), false).map_err(|e| Error::NotConverged {
            solver: Solver::MultipleShooting,
            why: Stop::Diverged,
            iterations: 0,
            residual: f64::INFINITY,
            tolerance: opts.tolerance,
            context: format!(" (the initial guess cannot be integrated: {e})"),
        })?;
    let mut report =
        ShootingReport { iterations: 0, residuals: vec![ev.scaled], damping: Vec::new(), matrices: 0, seconds: 0.0 };
    let fail = |report: &ShootingReport, why: Stop| Error::NotConverged {
        solver: Solver::MultipleShooting,
        why,
        iterations: report.iterations,
        residual: *report.residuals.last().unwrap_or(&f64::NAN),
        tolerance: opts.tolerance,
        context: format!(
            " (residuals {}; damping {})",
            history(&report.residuals.iter().map(|r| format!("{r:.1e}")).collect::<Vec<_>>()),
            history(&report.damping.iter().map(|a| format!("{a:.2e}")).collect::<Vec<_>>())
        ),
    };
    if !ev.scaled.is_finite() {
        return Err(fail(&report, Stop::Diverged));
    }
    // The factored Newton matrix and whether it was built at the current nodes (else it is kept
    // from an earlier iterate: a simplified-Newton step).
    let mut matrix: Option<(BandLu, bool)> = None;
    let mut last: Option<BandLu> = None;
    while ev.scaled > opts.tolerance {
        if report.iterations >= opts.max_iterations {
            return Err(fail(&report, Stop::IterationLimit));
        }
        if matrix.is_none() {
            if ev.segments.iter().any(|g| g.sensitivity.is_none()) {
                ev = evaluate(rhs, bc, times, &s, opts.substeps, Some(jacobian), false)?;
            }
            let lu = newton_matrix(&ev, n, k).factor().map_err(|_| fail(&report, Stop::SingularMatrix))?;
            report.matrices += 1;
            matrix = Some((lu, true));
        }
        let (lu, current) = matrix.as_ref().expect("a Newton matrix");
        let rhs_vec: Vec<f64> = ev.residual.iter().map(|x| -x).collect();
        let delta = lu.solve(&rhs_vec);
        let previous = report.damping.last().copied().unwrap_or(1.0);
        let accepted = damped_step(rhs, bc, times, &s, (&delta, lu), &ev, previous, opts);
        let Some((trial, e, alpha, theta)) = accepted else {
            if !current || jacobian == Jacobian::Pairs {
                // A kept matrix may be too far from the nodes, and one from `Pairs` too coarse:
                // build a new one (from `Linearized`) and try again.
                if *current {
                    jacobian = Jacobian::Linearized;
                    ev.segments.iter_mut().for_each(|g| g.sensitivity = None);
                }
                matrix = None;
                continue;
            }
            report.seconds = start.elapsed().as_secs_f64();
            return Err(fail(&report, Stop::Stalled));
        };
        s = trial;
        ev = e;
        report.iterations += 1;
        report.residuals.push(ev.scaled);
        report.damping.push(alpha);
        // Keep the matrix for the next step only where a full step contracted fast.
        matrix = match matrix.take() {
            Some((lu, _)) if alpha == 1.0 && theta <= opts.reuse_contraction => Some((lu, false)),
            m => {
                last = m.map(|m| m.0);
                None
            }
        };
    }
    let trajectory = trajectory(rhs, bc, times, &s, opts.substeps, ev)?;
    report.seconds = start.elapsed().as_secs_f64();
    Ok(ShootingSolution { nodes: s, trajectory, report, newton: matrix.map(|m| m.0).or(last) })
}

/// Newton's damped step from the nodes `s` along the correction Δ (`delta`, from the factored
/// Newton matrix `lu`) at the evaluation `ev` there: from twice the previous damping factor down,
/// halving, the first α that passes:
/// - Residual: the Armijo test on ‖F‖₂;
/// - Natural: Deuflhard's affine-invariant ‖J⁻¹F(s + αΔ)‖ ≤ (1 − α/4)‖Δ‖.
///
/// The trial nodes, their evaluation (recorded, no sensitivities), α and the contraction
/// θ = ‖J⁻¹F(s + αΔ)‖/‖Δ‖; none where α falls below `opts.min_damping`.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn damped_step(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    s: &[DVector<f64>],
    (delta, lu): (&[f64], &BandLu),
    ev: &Eval,
    previous: f64,
    opts: &ShootingOptions,
) -> Option<(Vec<DVector<f64>>, Eval, f64, f64)> {
    let n = rhs.dim();
    let dnorm = delta.iter().map(|x| x * x).sum::<f64>().sqrt();
    let merit = |e: &Eval| e.residual.norm();
    let f0 = merit(ev);
    let mut alpha = (2.0 * previous).min(1.0);
    loop {
        let trial: Vec<DVector<f64>> = s
            .iter()
            .enumerate()
            .map(|(i, si)| si + DVector::from_column_slice(&delta[n * i..n * (i + 1)]) * alpha)
            .collect();
        if let Ok(e) = evaluate(rhs, bc, times, &trial, opts.substeps, None, true) {
            // The simplified-Newton correction at the trial, ‖J⁻¹F(s + αΔ)‖.
            let bar = lu.solve(&e.residual.iter().map(|x| -x).collect::<Vec<_>>());
            let bar = bar.iter().map(|x| x * x).sum::<f64>().sqrt();
            let ok = e.scaled.is_finite()
                && (e.scaled <= opts.tolerance
                    || match opts.damping {
                        Damping::Natural => bar <= (1.0 - alpha / 4.0) * dnorm,
                        Damping::Residual => merit(&e) <= (1.0 - 1e-4 * alpha) * f0,
                    });
            if ok {
                return Some((trial, e, alpha, bar / dnorm));
            }
        }
        alpha *= 0.5;
        if alpha < opts.min_damping {
            return None;
        }
    }
}

/// The Newton matrix of the multiple-shooting equations at an evaluation with sensitivities:
/// rows [r₀; continuity 0..k−1; r_f], columns [s₀ … s_k].
fn newton_matrix(ev: &Eval, n: usize, k: usize) -> BandMatrix {
    let m0 = ev.r0.0.len();
    let (kl, ku) = (n + m0, 2 * n);
    let mut a = BandMatrix::zeros(n * (k + 1), kl, ku);
    for i in 0..m0 {
        for j in 0..n {
            a.set(i, j, ev.r0.1[(i, j)]);
        }
    }
    for (seg_i, seg) in ev.segments.iter().enumerate() {
        let g = seg.sensitivity.as_ref().expect("sensitivity");
        for r in 0..n {
            let row = m0 + n * seg_i + r;
            for c in 0..n {
                a.set(row, n * seg_i + c, g[(r, c)]);
            }
            a.set(row, n * (seg_i + 1) + r, -1.0);
        }
    }
    for i in 0..ev.rf.0.len() {
        for j in 0..n {
            a.set(m0 + n * k + i, n * k + j, ev.rf.1[(i, j)]);
        }
    }
    a
}

/// (t, z) at every RK4 step of every segment from the nodes `s`: the samples of `at`, the
/// evaluation at `s`, where it recorded them (the accepted trial steps do), else integrated again.
fn trajectory(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    s: &[DVector<f64>],
    substeps: usize,
    at: Eval,
) -> Result<Vec<(f64, DVector<f64>)>> {
    let fine = if at.segments.iter().all(|g| !g.samples.is_empty()) {
        at
    } else {
        evaluate(rhs, bc, times, s, substeps, None, true)?
    };
    let mut trajectory = Vec::new();
    for (i, seg) in fine.segments.into_iter().enumerate() {
        let skip = if i == 0 { 0 } else { 1 };
        trajectory.extend(seg.samples.into_iter().skip(skip));
    }
    Ok(trajectory)
}

/// An iteration history for an error message: all of it when short, else the first four and
/// the last three entries around the count of those left out.
fn history(v: &[String]) -> String {
    if v.len() <= 8 {
        v.join(" ")
    } else {
        format!("{} … ({} more) … {}", v[..4].join(" "), v.len() - 7, v[v.len() - 3..].join(" "))
    }
}

/// The solution with a finer integrator (`opts.substeps` RK4 steps per segment) from nodes
/// `s` that solve the equations of a coarser one (`coarse_substeps`), by the chord method
/// (simplified Newton): the Newton matrix of the coarse integrator at `s`, factored once, with
/// the residual of the fine one. Each iteration then costs one integration without
/// sensitivities; the iteration contracts at the rate ‖A_c⁻¹(A_f − A_c)‖, the relative error
/// of the coarse sensitivities, so a few iterations reach the same convergence test as
/// [`shoot`]. Where an iteration fails to halve the correction, Newton with the fine
/// sensitivities ([`shoot`]) continues from the nodes reached. `matrix`: the coarse solve's
/// ([`ShootingSolution::newton`]), else built here.
pub fn refine_chord(
    rhs: &dyn Rhs,
    bc: &dyn Boundary,
    times: &[f64],
    s: Vec<DVector<f64>>,
    matrix: Option<&BandLu>,
    opts: &ShootingOptions,
    coarse_substeps: usize,
) -> Result<ShootingSolution> {
    let start = Instant::now();
    let n = rhs.dim();
    let k = times.len().saturating_sub(1);
    if k == 0 || s.len() != k + 1 {
        return Err(Error::invalid("shooting nodes", "need at least 2 nodes with a value at each"));
    }
    let built;
    let lu = match matrix {
        Some(lu) => lu,
        None => {
            built = newton_matrix(&evaluate(rhs, bc, times, &s, coarse_substeps, Some(opts.jacobian), false)?, n, k)
                .factor()?;
            &built
        }
    };
    let mut s = s;
    let mut ev = evaluate(rhs, bc, times, &s, opts.substeps, None, true)?;
    let matrices = usize::from(matrix.is_none());
    let mut report =
        ShootingReport { iterations: 0, residuals: vec![ev.scaled], damping: Vec::new(), matrices, seconds: 0.0 };
    let mut last_step = f64::INFINITY;
    while ev.scaled > opts.tolerance {
        let delta = lu.solve(&ev.residual.iter().map(|x| -x).collect::<Vec<_>>());
        let step = delta.iter().map(|x| x * x).sum::<f64>().sqrt();
        let trial: Vec<DVector<f64>> =
            (0..=k).map(|i| &s[i] + DVector::from_column_slice(&delta[n * i..n * (i + 1)])).collect();
        let next = evaluate(rhs, bc, times, &trial, opts.substeps, None, true).ok().filter(|e| e.scaled < ev.scaled);
        let contracting = step.is_finite() && step <= 0.5 * last_step;
        match next {
            Some(e) if contracting && report.iterations < opts.max_iterations => {
                s = trial;
                ev = e;
                last_step = step;
                report.iterations += 1;
                report.residuals.push(ev.scaled);
                report.damping.push(1.0);
            }
            _ => {
                let mut newton = shoot(rhs, bc, times, s, opts)?;
                let r = &mut newton.report;
                r.iterations += report.iterations;
                r.matrices += report.matrices;
                report.residuals.extend(r.residuals.drain(1..));
                r.residuals = report.residuals;
                report.damping.append(&mut r.damping);
                r.damping = report.damping;
                r.seconds = start.elapsed().as_secs_f64();
                return Ok(newton);
            }
        }
    }
    let trajectory = trajectory(rhs, bc, times, &s, opts.substeps, ev)?;
    report.seconds = start.elapsed().as_secs_f64();
    Ok(ShootingSolution { nodes: s, trajectory, report, newton: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The linear BVP y'' = 400 y, y(0) = 1, y'(1) = 0, with solution y = cosh(20(1 − t))/cosh(20):
    /// growing and decaying modes e^{±20t}, the case multiple shooting exists for.
    struct Hyper;
    impl Rhs for Hyper {
        fn dim(&self) -> usize {
            2
        }
        fn f(&self, _t: f64, z: &DVector<f64>) -> Result<DVector<f64>> {
            Ok(DVector::from_vec(vec![z[1], 400.0 * z[0]]))
        }
        fn f_jac(&self, t: f64, z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((self.f(t, z)?, DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 400.0, 0.0])))
        }
    }
    struct Bc;
    impl Boundary for Bc {
        fn initial(&self, z0: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![z0[0] - 1.0]), DMatrix::from_row_slice(1, 2, &[1.0, 0.0])))
        }
        fn terminal(&self, zf: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![zf[1]]), DMatrix::from_row_slice(1, 2, &[0.0, 1.0])))
        }
    }

    /// z' = 0 with z₀(t₀) = 1 and z₀(t_f) = 1: z₁ is any constant, so the Newton matrix has a
    /// kernel (z₁ the same at every node) and is exactly singular.
    struct Constant;
    impl Rhs for Constant {
        fn dim(&self) -> usize {
            2
        }
        fn f(&self, _t: f64, _z: &DVector<f64>) -> Result<DVector<f64>> {
            Ok(DVector::zeros(2))
        }
        fn f_jac(&self, _t: f64, _z: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::zeros(2), DMatrix::zeros(2, 2)))
        }
    }
    struct BothEnds;
    impl Boundary for BothEnds {
        fn initial(&self, z0: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![z0[0] - 1.0]), DMatrix::from_row_slice(1, 2, &[1.0, 0.0])))
        }
        fn terminal(&self, zf: &DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>)> {
            Ok((DVector::from_vec(vec![zf[0] - 1.0]), DMatrix::from_row_slice(1, 2, &[1.0, 0.0])))
        }
    }

    #[test]
    fn a_failure_says_why_newton_stopped() {
        let times: Vec<f64> = (0..=4).map(|i| i as f64 / 4.0).collect();
        let zero = || vec![DVector::zeros(2); 5];
        // No iterations allowed: the limit, at the guess's residual |y(0) − 1| / (1 + 0) = 1.
        let o = ShootingOptions { max_iterations: 0, ..Default::default() };
        match shoot(&Hyper, &Bc, &times, zero(), &o) {
            Err(Error::NotConverged { solver, why, iterations, residual, .. }) => {
                assert_eq!((solver, why, iterations), (Solver::MultipleShooting, Stop::IterationLimit, 0));
                assert_eq!(residual, 1.0);
            }
            other => panic!("{other:?}"),
        }
        match shoot(&Constant, &BothEnds, &times, zero(), &ShootingOptions::default()) {
            Err(Error::NotConverged { why, .. }) => assert_eq!(why, Stop::SingularMatrix),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn shooting_solves_a_stiff_linear_bvp() {
        // ω = 20 over t ∈ [0, 1]: e^20 growth defeats single shooting; 20 segments do not.
        let times: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
        let guess = vec![DVector::zeros(2); 21];
        let sol = shoot(&Hyper, &Bc, &times, guess, &ShootingOptions { substeps: 40, ..Default::default() }).unwrap();
        assert!(sol.report.iterations <= 2, "a linear problem converges in one Newton step: {:?}", sol.report);
        for (t, z) in &sol.trajectory {
            let y = (20.0 * (1.0 - t)).cosh() / 20.0f64.cosh();
            assert!((z[0] - y).abs() < 1e-5 * (1.0 + y), "t = {t}: {} vs {y}", z[0]);
        }
    }

    #[test]
    fn the_chord_refinement_reaches_the_fine_integrators_solution() {
        // Coarse (4 RK4 steps per segment), then the chord method to 40 steps: the nodes of a
        // direct Newton solve with 40 steps, and the closed form.
        let times: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
        let coarse = ShootingOptions { substeps: 4, ..Default::default() };
        let fine = ShootingOptions { substeps: 40, ..Default::default() };
        let c = shoot(&Hyper, &Bc, &times, vec![DVector::zeros(2); 21], &coarse).unwrap();
        let r = refine_chord(&Hyper, &Bc, &times, c.nodes.clone(), c.newton.as_ref(), &fine, 4).unwrap();
        let d = shoot(&Hyper, &Bc, &times, vec![DVector::zeros(2); 21], &fine).unwrap();
        assert_eq!(r.report.matrices, 0, "the coarse matrix reused: {:?}", r.report);
        assert!(r.report.iterations >= 1 && r.report.iterations <= 6, "{:?}", r.report);
        let gap = r.nodes.iter().zip(&d.nodes).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
        let moved = r.nodes.iter().zip(&c.nodes).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
        assert!(gap < 1e-9 && moved > 1e-6, "chord vs Newton {gap:e}, moved {moved:e}");
        for (t, z) in &r.trajectory {
            let y = (20.0 * (1.0 - t)).cosh() / 20.0f64.cosh();
            assert!((z[0] - y).abs() < 1e-5 * (1.0 + y), "t = {t}: {} vs {y}", z[0]);
        }
    }
}
