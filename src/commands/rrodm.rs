//! `dexplore rrodm`: an RRODM scenario solved and written as CSV, JSON and PNG.

use crate::batch::Evaluator;
use crate::error::{Error, Result};
use crate::kinematics::{forward, measure_jacobian};
use crate::measures::{KinematicMeasures, Measure};
use crate::report::plot::{Series, Stroke, line_plot, stick_figures};
use crate::report::{CsvWriter, Output, StagedDir, write_json};
use crate::resolve::rrodm::{RrodmMetrics, RrodmOptions, RrodmProblem, RrodmRun, RrodmSample, Seeds};
use crate::resolve::task::{coordinates, desired_coordinates};
use crate::robot::Task;
use crate::scenario::{Method, Scenario};
use std::path::Path;

/// A solved RRODM scenario.
pub struct RrodmResult {
    /// The options actually used (weights after `--q-scale`).
    pub options: RrodmOptions,
    /// The solver's result.
    pub run: RrodmRun,
    /// The motion on the integrator's grid.
    pub samples: Vec<RrodmSample>,
    /// Objective and figures of merit.
    pub metrics: RrodmMetrics,
    /// Initial configuration.
    pub q0: Vec<f64>,
    /// The GPU seeding, when used.
    pub seeding: Option<crate::explore::seed::RrodmSeedReport>,
    /// The Jacobi test of the second variation at the returned motion: a strict local minimum,
    /// or the conjugate point that makes it a saddle.
    pub certificate: crate::solver::Certificate,
    /// Where the certificate finds a conjugate point: the perturbation that lowers P most and
    /// its second variation δ²P ([`negative_curvature`](crate::solver::negative_curvature);
    /// negative, a second algorithm's confirmation).
    pub curvature: Option<crate::solver::CurvatureDirection>,
    /// Wall-clock seconds a user waits for the whole solve: start configuration, seeds, every
    /// attempt and continuation step (failed ones too) and the refinement.
    pub seconds_total: f64,
}

/// The scenario's RRODM options with the DCI weight multiplied by `q_scale`.
pub fn rrodm_options(s: &Scenario, q_scale: Option<f64>) -> Result<RrodmOptions> {
    let Method::Rrodm(o) = &s.method else {
        return Err(Error::Scenario {
            name: s.name.clone(),
            reason: "not an RRODM scenario (method = \"rrodm\")".into(),
        });
    };
    let mut o = o.clone();
    if let Some(k) = q_scale {
        if !(k.is_finite() && k >= 0.0) {
            return Err(Error::bad_number("--q-scale", k, format!("must be ≥ 0, got {k}")));
        }
        o.weights = o.weights.scaled(k, 1.0, 1.0, 1.0, 1.0);
    }
    o.weights.check(s.robot.dof(), s.robot.task_dim())?;
    Ok(o)
}

/// Solves an RRODM scenario with given options (from the default kinematic guess).
pub fn solve_rrodm(s: &Scenario, options: RrodmOptions, ev: &dyn Evaluator) -> Result<RrodmResult> {
    solve_rrodm_with(s, options, ev, None, &[])
}

/// Solves an RRODM scenario, first from `guesses` and, when a scorer is given, from GPU seeds.
pub fn solve_rrodm_with(
    s: &Scenario,
    options: RrodmOptions,
    ev: &dyn Evaluator,
    seeding: Option<(&dyn crate::batch::rollout::RolloutScorer, &crate::explore::seed::RrodmSeedOptions)>,
    guesses: &[(String, Vec<nalgebra::DVector<f64>>)],
) -> Result<RrodmResult> {
    let start = std::time::Instant::now();
    let (q0, _) = super::start_configuration(s, Measure::M3, ev)?;
    let n = s.robot.dof();
    let qd0 = options.initial_velocity.clone().unwrap_or_else(|| vec![0.0; n]);
    let mut all = guesses.to_vec();
    let mut seed_report = None;
    if let Some((scorer, o)) = seeding {
        let (g, r) =
            crate::explore::seed::rrodm_seeds(&s.robot, &s.path, &q0, &options.weights, options.segments, scorer, o)?;
        all.extend(g);
        seed_report = Some(r);
    }
    let mut run = crate::resolve::rrodm::rrodm_with(
        &s.robot,
        &s.path,
        &q0,
        &qd0,
        &options,
        &Seeds { guesses: &all, ..Seeds::NONE },
    )?;
    if let Some(r) = &seed_report {
        run.seed_seconds += r.seconds;
    }
    let r = finish(s, options, run, q0, qd0, seed_report, start)?;
    escape_if_saddle(s, r, start)
}

/// Where `r` is a saddle (a conjugate point, δ²P < 0 along its direction) and its options ask
/// for it, the minimum [`escape_saddle`](crate::resolve::rrodm::escape_saddle) reaches, with
/// the saddle in its record of attempts and the whole wall time since `start`; else `r`, with
/// a failed escape in its record.
fn escape_if_saddle(s: &Scenario, mut r: RrodmResult, start: std::time::Instant) -> Result<RrodmResult> {
    let Some(d) = r.curvature.as_ref().filter(|d| d.second_variation < 0.0 && r.options.escape_saddles) else {
        return Ok(r);
    };
    let problem = r.problem(s);
    match crate::resolve::rrodm::escape_saddle(&problem, &r.options, &r.run, d) {
        Ok(mut run) => {
            let mut tried = std::mem::take(&mut r.run.tried);
            tried.push((
                "the solve's result".into(),
                format!("P = {:.6}, {} ({})", r.metrics.objective, describe_certificate(&r), r.run.guess),
            ));
            tried.append(&mut run.tried);
            run.tried = tried;
            run.seed_seconds += r.run.seed_seconds;
            let qd0 = problem.qd0.clone();
            finish(s, r.options, run, r.q0, qd0, r.seeding, start)
        }
        Err(e) => {
            r.run.tried.push(("escape from the saddle".into(), format!("failed: {e}")));
            Ok(r)
        }
    }
}

impl RrodmResult {
    /// The TPBVP this result solves (its weights, start and initial velocity) on `s`.
    pub fn problem<'a>(&self, s: &'a Scenario) -> RrodmProblem<'a> {
        let qd0 = self.options.initial_velocity.clone().unwrap_or_else(|| vec![0.0; s.robot.dof()]);
        RrodmProblem::new(&s.robot, &s.path, self.options.weights.clone(), &self.q0, &qd0)
    }
}

/// Samples, metrics and the certificate of a converged run.
fn finish(
    s: &Scenario,
    options: RrodmOptions,
    mut run: RrodmRun,
    q0: Vec<f64>,
    qd0: Vec<f64>,
    seeding: Option<crate::explore::seed::RrodmSeedReport>,
    start: std::time::Instant,
) -> Result<RrodmResult> {
    let problem = RrodmProblem::new(&s.robot, &s.path, options.weights.clone(), &q0, &qd0);
    let samples = problem.samples(&run.solution.trajectory)?;
    let metrics = problem.metrics(&samples);
    // The Jacobi test on the solve's own grid (every mode within |λ|h ≤ 0.6, see
    // `adapted_grid`) at the refined nodes: a sign test that the refinement's finer integrator
    // does not change (tests/rrodm.rs checks both on a minimum and on a saddle), at a quarter of
    // its cost or less.
    let certificate = run.certify(&problem)?;
    let curvature = match certificate {
        crate::solver::Certificate::ConjugatePoint { .. } => {
            let t = std::time::Instant::now();
            let d = crate::solver::negative_curvature(
                &problem,
                &problem,
                &run.times,
                &run.solution.nodes,
                2 * run.substeps,
            )?;
            run.certificate_seconds += t.elapsed().as_secs_f64();
            Some(d)
        }
        crate::solver::Certificate::LocalMinimum { .. } => None,
    };
    let seconds_total = start.elapsed().as_secs_f64();
    Ok(RrodmResult { options, run, samples, metrics, q0, seeding, certificate, curvature, seconds_total })
}

/// The certificate in words, with the second variation along the perturbation that lowers P
/// where there is a conjugate point.
pub fn describe_certificate(r: &RrodmResult) -> String {
    match &r.curvature {
        Some(d) => format!("{}, a perturbation lowers P (δ²P = {:.3})", r.certificate.describe(), d.second_variation),
        None => r.certificate.describe(),
    }
}

/// The solution for `options` reached from another solved run of the same scenario by
/// continuation in the weights ([`continue_in_weights`](crate::resolve::rrodm::continue_in_weights)
/// from its weights and nodes, then [`refine`](crate::resolve::rrodm::refine)): the stationary point in the other's basin,
/// so that two weightings are compared on one family of motions.
pub fn continue_from(s: &Scenario, from: &RrodmResult, options: RrodmOptions) -> Result<RrodmResult> {
    let start = std::time::Instant::now();
    let qd0 = options.initial_velocity.clone().unwrap_or_else(|| vec![0.0; s.robot.dof()]);
    let label = format!("continuation from the solution with Q = {}", from.options.weights.q[0]);
    let target = RrodmProblem::new(&s.robot, &s.path, options.weights.clone(), &from.q0, &qd0);
    let mut run = crate::resolve::rrodm::continue_in_weights(
        &target,
        from.run.times.clone(),
        &options.shooting,
        (&from.options.weights, from.run.solution.nodes.clone()),
        crate::resolve::rrodm::HALVINGS,
        &label,
    )?;
    crate::resolve::rrodm::refine(&target, &options, &mut run)?;
    let mut r = finish(s, options, run, from.q0.clone(), qd0, None, start)?;
    // The user waited for the solve this one continues too.
    r.seconds_total += from.seconds_total;
    Ok(r)
}

/// Writes trajectory.csv, summary.json and the plots of a solved RRODM scenario into `dir`.
pub fn write_rrodm(s: &Scenario, r: &RrodmResult, dir: &Path) -> Result<()> {
    let robot = &s.robot;
    let (n, dim) = (robot.dof(), robot.task_dim());
    let r0 = s.path.reference_orientation();
    let mut header: Vec<String> = vec!["t".into()];
    header.extend((1..=n).map(|i| format!("q_{i}")));
    header.extend((1..=dim).map(|i| format!("x_{i}")));
    header.extend((1..=dim).map(|i| format!("xdes_{i}")));
    header.extend(["m1", "m2", "m3", "m4"].map(String::from));
    header.extend((1..=n).map(|i| format!("qdot_{i}")));
    header.extend((1..=n).map(|i| format!("tau_{i}")));
    header.extend(["dci", "cond_m"].map(String::from));
    header.extend((1..=dim).map(|i| format!("e_{i}")));
    let mut csv = CsvWriter::create(&dir.join("trajectory.csv"), &header)?;
    for x in &r.samples {
        let km = KinematicMeasures::of(&measure_jacobian(robot, &forward(robot, &x.q)));
        let mut row = vec![x.t];
        row.extend(&x.q);
        row.extend(coordinates(robot, &x.q, &r0).iter());
        row.extend(desired_coordinates(robot, &s.path.at(x.t), &r0).iter());
        row.extend([km.m1, km.m2, km.m3, km.m4]);
        row.extend(&x.qd);
        row.extend(&x.tau);
        row.extend([x.dci, x.cond_m]);
        row.extend(&x.error);
        csv.row(&row)?;
    }
    csv.flush()?;

    let t: Vec<f64> = r.samples.iter().map(|x| x.t).collect();
    let q_label = if r.options.weights.q.iter().all(|x| *x == 0.0) {
        "Q = 0".to_string()
    } else {
        format!("Q = {}", r.options.weights.q[0])
    };
    let cert = describe_certificate(r);
    let title = |what: &str| format!("{} ({q_label}; {cert}): {what}", s.name);
    let comp = ["x", "y", "z", "Lθx", "Lθy", "Lθz"];
    let errs: Vec<Series> = (0..dim)
        .map(|i| {
            Series::new(format!("e_{}", comp[i]), t.clone(), r.samples.iter().map(|x| x.error[i]).collect(), i)
                .stroke(if i % 2 == 0 { Stroke::Solid } else { Stroke::Dashed })
        })
        .collect();
    line_plot(
        &dir.join("tracking_error.png"),
        &title("end-effector tracking error"),
        "t (s)",
        "error (m)",
        &errs,
        false,
    )?;
    let taus: Vec<Series> = (0..n)
        .map(|i| Series::new(format!("τ{}", i + 1), t.clone(), r.samples.iter().map(|x| x.tau[i]).collect(), i))
        .collect();
    line_plot(&dir.join("torques.png"), &title("joint torques"), "t (s)", "τ (N·m)", &taus, false)?;
    line_plot(
        &dir.join("dci.png"),
        &title("dynamic conditioning index"),
        "t (s)",
        "DCI",
        &[
            Series::new("DCI (run's Q)", t.clone(), r.samples.iter().map(|x| x.dci).collect(), 0),
            Series::new("DCI (Q = I)", t.clone(), r.samples.iter().map(|x| x.dci_identity).collect(), 1)
                .stroke(Stroke::Dashed),
        ],
        false,
    )?;
    line_plot(
        &dir.join("cond_m.png"),
        &title("condition number of M"),
        "t (s)",
        "cond(M)",
        &[Series::new("cond(M)", t.clone(), r.samples.iter().map(|x| x.cond_m).collect(), 0)],
        false,
    )?;
    let joints: Vec<Series> = (0..n)
        .map(|i| Series::new(format!("q{}", i + 1), t.clone(), r.samples.iter().map(|x| x.q[i]).collect(), i))
        .collect();
    line_plot(&dir.join("joints.png"), &title("joint trajectories"), "t (s)", "q (rad)", &joints, false)?;
    if robot.task == Task::Planar {
        let every = (r.samples.len() / 20).max(1);
        let arms: Vec<Vec<(f64, f64)>> = r
            .samples
            .iter()
            .step_by(every)
            .map(|x| {
                let c = forward(robot, &x.q);
                std::iter::once((robot.base.pos.x, robot.base.pos.y))
                    .chain(c.joint.iter().skip(1).map(|f| (f.pos.x, f.pos.y)))
                    .chain(std::iter::once((c.tool.pos.x, c.tool.pos.y)))
                    .collect()
            })
            .collect();
        let desired: Vec<(f64, f64)> = t.iter().map(|t| s.path.at(*t)).map(|x| (x.p.x, x.p.y)).collect();
        stick_figures(&dir.join("configurations.png"), &title("configurations"), &arms, &desired)?;
    }
    let scale: Vec<f64> = (0..n).map(|i| if i + 1 == n { 1e-4 } else { 1e-3 }).collect();
    let pert = crate::resolve::rrodm::acceleration_perturbation(&s.robot, &r.samples, &scale);
    line_plot(
        &dir.join("perturbation.png"),
        &title("relative errors, δτ̃ = (0.001, …, 0.0001)∘τ̃"),
        "t (s)",
        "relative error",
        &[
            Series::new("‖δτ̃‖/‖τ̃‖", t.clone(), pert.iter().map(|p| p.0).collect(), 6).stroke(Stroke::Dotted),
            Series::new("‖δq̈‖/‖q̈‖", t.clone(), pert.iter().map(|p| p.1).collect(), 0),
        ],
        true,
    )?;
    write_json(&dir.join("summary.json"), &RrodmSummary::of(s, r))
}

/// One guess an RRODM solve tried, and how it ended.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Attempt {
    /// The guess.
    pub guess: String,
    /// Its outcome ("converged in … Newton iterations, P = …", "failed: …").
    pub outcome: String,
}

/// One continuation step: its weights and its Newton iterations.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Step {
    /// The step ("Q × 0.01", "0.500 of the way", "target").
    pub step: String,
    /// Newton iterations.
    pub iterations: usize,
}

/// The multiple-shooting grid of a run ([`Grid`](crate::resolve::rrodm::Grid)) and the rule
/// that chose it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridSummary {
    /// The grid.
    #[serde(flatten)]
    pub grid: crate::resolve::rrodm::Grid,
    /// The rule, in words with its constants.
    pub rule: String,
}

/// The refinement of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Refinement {
    /// RK4 steps per segment.
    pub substeps: usize,
    /// Its iterations.
    pub iterations: usize,
    /// Newton matrices factored in the last solve.
    pub newton_matrices: usize,
    /// How it iterates.
    pub method: String,
    /// The largest change of any node value.
    pub largest_node_change: f64,
}

/// `summary.json` of an RRODM run, written from this type.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RrodmSummary {
    /// Scenario name.
    pub scenario: String,
    /// Robot name.
    pub robot: String,
    /// "rrodm".
    pub method: String,
    /// The weights solved for.
    pub weights: crate::resolve::rrodm::Weights,
    /// Shooting segments.
    pub segments: usize,
    /// RK4 steps per segment of the solve (before refinement).
    pub substeps: usize,
    /// The grid chosen along the direct method's motion, where it ran.
    pub grid: Option<GridSummary>,
    /// The kinematic motion of the default guess.
    pub seed: crate::resolve::rrodm::SeedKind,
    /// The guess the solution came from.
    pub initial_guess: String,
    /// Every guess tried, in order.
    pub guesses_tried: Vec<Attempt>,
    /// The GPU rollout screening, where it ran.
    pub gpu_seeding: Option<crate::explore::seed::RrodmSeedReport>,
    /// Newton iterations of the last solve.
    pub iterations: usize,
    /// Newton iterations over every step.
    pub iterations_total: usize,
    /// Scaled residual after each iteration of the last solve.
    pub residuals: Vec<f64>,
    /// Damping factor of each iteration.
    pub damping: Vec<f64>,
    /// Continuation steps (empty: none).
    pub continuation: Vec<Step>,
    /// Whether any were needed.
    pub needed_continuation: bool,
    /// The refinement, where it ran.
    pub refinement: Option<Refinement>,
    /// The certificate in words.
    pub certificate: String,
    /// RK4 steps per segment of the Jacobi test.
    pub certificate_substeps: usize,
    /// The certificate.
    pub certificate_detail: crate::solver::Certificate,
    /// δ²P along the direction of negative curvature, at a conjugate point.
    pub second_variation: Option<f64>,
    /// The whole wall time of the command's solve (s).
    pub seconds_total: f64,
    /// Newton (s).
    pub seconds_newton: f64,
    /// Guesses, every failed attempt included (s).
    pub seconds_seed: f64,
    /// The certificate (s).
    pub seconds_certificate: f64,
    /// The final scaled residual.
    pub residual: Option<f64>,
    /// Figures of merit.
    pub metrics: RrodmMetrics,
    /// q(t₀).
    pub q0: Vec<f64>,
    /// Trajectory samples.
    pub samples: usize,
}

impl RrodmSummary {
    /// The summary of `r`, solved on `s`.
    pub fn of(s: &Scenario, r: &RrodmResult) -> Self {
        let rep = &r.run.solution.report;
        Self {
            scenario: s.name.clone(),
            robot: s.robot.name.clone(),
            method: "rrodm".into(),
            weights: r.options.weights.clone(),
            segments: r.run.times.len() - 1,
            substeps: r.run.substeps,
            grid: r.run.grid.map(|grid| GridSummary {
                grid,
                rule: format!(
                    "segments with (max Re λ)·h ≤ {} and RK4 steps with |λ|·h ≤ {} (refined to {}) for the eigenvalues λ \
                     of ∂f/∂z along the direct method's motion, never coarser than the scenario's {} × {}",
                    crate::resolve::rrodm::MAX_SEGMENT_GROWTH_EXPONENT,
                    crate::resolve::rrodm::MAX_STEP_EXPONENT,
                    crate::resolve::rrodm::MAX_REFINE_STEP_EXPONENT,
                    r.options.segments,
                    r.options.shooting.substeps
                ),
            }),
            seed: r.options.seed,
            initial_guess: r.run.guess.clone(),
            guesses_tried: r
                .run
                .tried
                .iter()
                .map(|(l, o)| Attempt { guess: l.clone(), outcome: o.clone() })
                .collect(),
            gpu_seeding: r.seeding.clone(),
            iterations: rep.iterations,
            iterations_total: r.run.total_iterations,
            residuals: rep.residuals.clone(),
            damping: rep.damping.clone(),
            continuation: r
                .run
                .continuation
                .iter()
                .map(|(c, it)| Step { step: c.clone(), iterations: *it })
                .collect(),
            needed_continuation: !r.run.continuation.is_empty(),
            refinement: r.run.refinement.map(|(k, it, change)| Refinement {
                substeps: k,
                iterations: it,
                newton_matrices: rep.matrices,
                method: "chord: the coarse grid's Newton matrix, factored once, with the fine integrator's residual \
                         (Newton with fine sensitivities where it does not contract)"
                    .into(),
                largest_node_change: change,
            }),
            certificate: r.certificate.describe(),
            certificate_substeps: r.run.substeps,
            certificate_detail: r.certificate,
            second_variation: r.curvature.as_ref().map(|d| d.second_variation),
            seconds_total: r.seconds_total,
            seconds_newton: rep.seconds,
            seconds_seed: r.run.seed_seconds,
            seconds_certificate: r.run.certificate_seconds,
            residual: rep.residuals.last().copied(),
            metrics: r.metrics.clone(),
            q0: r.q0.clone(),
            samples: r.samples.len(),
        }
    }
}

/// `dexplore rrodm`: solves and writes, atomically; the solve it wrote.
pub fn rrodm_command(
    s: &Scenario,
    q_scale: Option<f64>,
    ev: &dyn Evaluator,
    seeding: Option<&dyn crate::batch::rollout::RolloutScorer>,
    out: &Output,
) -> Result<RrodmResult> {
    let options = rrodm_options(s, q_scale)?;
    let dir = StagedDir::new(out, "rrodm")?;
    let so = crate::explore::seed::RrodmSeedOptions { reference: Some(options.seed), ..Default::default() };
    let r = solve_rrodm_with(s, options, ev, seeding.map(|x| (x, &so)), &[])?;
    write_rrodm(s, &r, dir.path())?;
    dir.commit()?;
    Ok(r)
}
