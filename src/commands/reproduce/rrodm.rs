//! RRODM: the thesis's chapter 4 and §5.4 runs, the saddle study and the solve times.

use super::{Context, Section, bench_file, csv_rows};
use crate::commands::{RrodmResult, describe_certificate};
use crate::error::Result;
use std::fmt::Write as _;
use std::time::Instant;

/// A stationary point that is not a minimum (issue 10): REDIESTRO without DCI, Newton from the
/// kinematic (RROKM) guess alone on the default solve's grid; its certificate, the second
/// variation along the direction that lowers P, and P along it (`rrodm/saddle_perturbation.*`).
fn saddle(
    ctx: &Context,
    (_, _, sc, best): &(&str, f64, crate::scenario::Scenario, crate::commands::RrodmResult),
) -> Result<Saddle> {
    use crate::report::plot::{Series, Stroke, line_plot};
    use crate::resolve::rrodm::{RrodmOptions, SeedKind, kinematic_guess};
    let o = crate::commands::rrodm_options(sc, Some(0.0))?;
    let guess = kinematic_guess(&sc.robot, &sc.path, &best.q0, &o.weights, SeedKind::Rrokm, &best.run.times, 10)?;
    let refine_substeps = o.refine_substeps;
    let o = RrodmOptions { segments: best.run.times.len() - 1, refine_substeps: 0, escape_saddles: false, ..o };
    let guesses = [("kinematic (rrokm)".to_string(), guess)];
    let r = crate::commands::solve_rrodm_with(sc, o.clone(), ctx.evaluator()?, None, &guesses)?;
    // The same solve with the escape from saddles that every solve has by default.
    let escaped = crate::commands::solve_rrodm_with(
        sc,
        RrodmOptions { escape_saddles: true, refine_substeps, ..o },
        ctx.evaluator()?,
        None,
        &guesses,
    )?;
    let mut study = Saddle {
        objective: r.metrics.objective,
        certificate: describe_certificate(&r),
        default_objective: best.metrics.objective,
        default_certificate: describe_certificate(best),
        curve: None,
    };
    let Some(d) = &r.curvature else {
        return Ok(study);
    };
    let p = r.problem(sc);
    let n = sc.robot.dof();
    let size = d.dy.iter().map(|y| y.rows(0, n).amax()).fold(0.0, f64::max);
    let p0 = p.perturbed_objective(d, 0.0)?;
    let amplitudes: Vec<f64> = (-8..=8).map(|k| 3e-3 * k as f64 / 8.0).collect();
    let mut rises = Vec::new();
    let mut csv = crate::report::CsvWriter::create(
        &ctx.dir.file("rrodm/saddle_perturbation.csv")?,
        &["max_abs_dq_rad", "eps", "p_minus_p0", "predicted_half_eps2_d2p"].map(String::from),
    )?;
    for &a in &amplitudes {
        let eps = a / size;
        let rise = p.perturbed_objective(d, eps)? - p0;
        csv.row(&[a, eps, rise, 0.5 * eps * eps * d.second_variation])?;
        rises.push(rise);
    }
    csv.flush()?;
    line_plot(
        &ctx.dir.file("rrodm/saddle_perturbation.png")?,
        "REDIESTRO (Q = 0) saddle: P along the direction of least second variation",
        "max |εδq| (rad)",
        "(P(ε) − P(0)) × 10⁶",
        &[
            Series::new(
                "P(q + εδq), torques by inverse dynamics",
                amplitudes.clone(),
                rises.iter().map(|r| r * 1e6).collect(),
                0,
            ),
            Series::new(
                "½ε²δ²P (second variation)",
                amplitudes.clone(),
                amplitudes.iter().map(|a| 0.5e6 * (a / size).powi(2) * d.second_variation).collect(),
                1,
            )
            .stroke(Stroke::Dashed),
        ],
        false,
    )?;
    let (lo, hi) = (rises[0], rises[rises.len() - 1]);
    let eps = amplitudes[amplitudes.len() - 1] / size;
    let second = (lo + hi) / (eps * eps);
    study.curve = Some(SaddleCurve {
        second_variation: d.second_variation,
        rise_plus: hi,
        rise_minus: lo,
        amplitude: amplitudes[amplitudes.len() - 1],
        second_difference: second,
        escaped_guess: escaped.run.guess.clone(),
        escaped_objective: escaped.metrics.objective,
        escaped_certificate: describe_certificate(&escaped),
        escaped_seconds: escaped.seconds_total,
    });
    Ok(study)
}

/// The saddle study: the solve from the kinematic guess alone, and the default solve's result.
struct Saddle {
    objective: f64,
    certificate: String,
    default_objective: f64,
    default_certificate: String,
    /// P along the direction of negative second variation and the escape, where there is one.
    curve: Option<SaddleCurve>,
}

/// P along the direction of least second variation at the saddle, and the escape from it.
struct SaddleCurve {
    second_variation: f64,
    rise_plus: f64,
    rise_minus: f64,
    amplitude: f64,
    second_difference: f64,
    escaped_guess: String,
    escaped_objective: f64,
    escaped_certificate: String,
    escaped_seconds: f64,
}

impl Saddle {
    fn render(&self) -> String {
        let head = format!(
            "**A stationary point that is not a minimum.** REDIESTRO without DCI, Newton from the kinematic (RROKM) \
             guess alone: P = {:.4}, {} (the default solve: P = {:.4}, {}).",
            self.objective, self.certificate, self.default_objective, self.default_certificate
        );
        let Some(c) = &self.curve else {
            return format!("{head}\n\n");
        };
        let (hi, lo) = (c.rise_plus, c.rise_minus);
        format!(
            "{head} The least eigenvalue of the accessory problem's quadratic form (`solver::negative_curvature`, a \
             second algorithm beside the Jacobi test) is δ²P = {:.4} there. Along its direction the motion q + εδq, \
             its torques by inverse dynamics, has P(ε) − P(0) = {:.3e} and P(−ε) − P(0) = {:.3e} at max |εδq| = {} rad \
             ({}), and a second difference (P(ε) + P(−ε) − 2P(0))/ε² = {:.4} against δ²P = {:.4}. \
             Data: `rrodm/saddle_perturbation.csv`.\n\n![](rrodm/saddle_perturbation.png)\n\n\
             **Leaving the saddle.** Every solve that ends on such a point leaves it (`resolve::rrodm::escape_saddle`): \
             the motion moved by ±{} rad along this direction starts the direct method, and Newton solves from its \
             result. Here: {}, P = {:.4}, {} ({:.1} s for the whole solve, the saddle's included). It is a minimum \
             with a lower P than the saddle's, not necessarily the lowest: the default solve's is P = {:.4}.\n\n",
            c.second_variation,
            hi,
            lo,
            c.amplitude,
            if lo < 0.0 && hi < 0.0 { "P is lower for either sign" } else { "P is not lower for both signs" },
            c.second_difference,
            c.second_variation,
            crate::resolve::rrodm::ESCAPE_STEP,
            c.escaped_guess,
            c.escaped_objective,
            c.escaped_certificate,
            c.escaped_seconds,
            self.default_objective
        )
    }
}

/// One weighting solved from the default guess and by continuation from the other's solution.
struct Basin {
    name: &'static str,
    q_scale: f64,
    direct: (f64, String),
    crossed: std::result::Result<(f64, String), String>,
}

/// The RRODM runs of both robots with and without DCI, the saddle study and the solve times.
struct Rrodm {
    basins: Vec<Basin>,
    runs: Vec<(&'static str, f64, RrodmResult)>,
    saddle: Saddle,
    solve_times: SolveTimes,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    use crate::report::plot::{Series, Stroke, line_plot};
    let fig = |name: &str| ctx.dir.file(format!("rrodm/{name}.png"));
    let mut runs = Vec::new();
    // Each weighting from the default guess, then each also by continuation from the other's
    // solution: the lower P is kept (a certified minimum before one with a conjugate point), so
    // that with and without DCI are compared on one family of motions (issue: the thesis's claim).
    let mut basins = Vec::new();
    for name in ["planar-rrodm", "rediestro-rrodm"] {
        let sc = crate::scenario::builtin_scenario(name).expect("built-in");
        let mut pair = Vec::new();
        for qs in [1.0, 0.0] {
            pair.push(crate::commands::solve_rrodm(
                &sc,
                crate::commands::rrodm_options(&sc, Some(qs))?,
                ctx.evaluator()?,
            )?);
        }
        for (i, qs) in [1.0, 0.0].into_iter().enumerate() {
            let other = &pair[1 - i];
            let crossed = crate::commands::continue_from(&sc, other, crate::commands::rrodm_options(&sc, Some(qs))?);
            let direct = &pair[i];
            basins.push(Basin {
                name,
                q_scale: qs,
                direct: (direct.metrics.objective, describe_certificate(direct)),
                crossed: match &crossed {
                    Ok(c) => Ok((c.metrics.objective, describe_certificate(c))),
                    Err(e) => Err(e.to_string()),
                },
            });
            if let Ok(c) = crossed {
                let certified = |r: &crate::commands::RrodmResult| {
                    matches!(r.certificate, crate::solver::Certificate::LocalMinimum { .. })
                };
                // The direct solve stays unless the continued one is certified where it is not,
                // or as certified and lower beyond rounding.
                let lower =
                    c.metrics.objective < direct.metrics.objective - 1e-9 * (1.0 + direct.metrics.objective.abs());
                let better = (certified(&c), lower) > (certified(direct), false);
                if better {
                    pair[i] = c;
                }
            }
        }
        for (qs, r) in [1.0, 0.0].into_iter().zip(pair) {
            let d = ctx
                .dir
                .file(format!("rrodm/runs/{name}_q{}/x", if qs == 0.0 { "0" } else { "0.01" }))?
                .parent()
                .expect("dir")
                .to_path_buf();
            crate::commands::write_rrodm(&sc, &r, &d)?;
            runs.push((name, qs, sc.clone(), r));
        }
    }
    let get = |name: &str, qs: f64| runs.iter().find(|r| r.0 == name && r.1 == qs).expect("run");
    let saddle = saddle(ctx, get("rediestro-rrodm", 0.0))?;
    let solve_times = solve_times()?;
    let t_of = |r: &crate::commands::RrodmResult| r.samples.iter().map(|x| x.t).collect::<Vec<f64>>();
    // Planar (Fig 4.2–4.12): copies of the run plots under the thesis's names, and the comparisons.
    for (qs, tag) in [(1.0, "with"), (0.0, "without")] {
        let (_, _, _, _) = get("planar-rrodm", qs);
        let dir = if qs == 0.0 { "q0" } else { "q0.01" };
        let base = ctx.dir.path().join(format!("rrodm/runs/planar-rrodm_{dir}"));
        let names: &[(&str, &str)] = if qs == 1.0 {
            &[
                ("configurations", "fig4_2_configurations"),
                ("tracking_error", "fig4_3_tracking_error"),
                ("dci", "fig4_4_dci"),
                ("torques", "fig4_5_torques"),
                ("cond_m", "fig4_9_cond_m_with_dci"),
                ("perturbation", "fig4_11_relative_error_with_dci"),
            ]
        } else {
            &[
                ("configurations", "fig4_6_configurations_without_dci"),
                ("tracking_error", "fig4_7_tracking_error_without_dci"),
                ("torques", "fig4_8_torques_without_dci"),
                ("cond_m", "fig4_10_cond_m_without_dci"),
                ("perturbation", "fig4_12_relative_error_without_dci"),
            ]
        };
        for (from, to) in names {
            std::fs::copy(base.join(format!("{from}.png")), fig(to)?)
                .map_err(|e| crate::Error::io(base.join(from), e))?;
        }
        let _ = tag;
    }
    let cond_fig = |name: &str, file: &str, title: &str| -> Result<()> {
        let (a, b) = (&get(name, 1.0).3, &get(name, 0.0).3);
        line_plot(
            &fig(file)?,
            title,
            "t (s)",
            "cond(M)",
            &[
                Series::new("with DCI (Q = 0.01 I)", t_of(a), a.samples.iter().map(|x| x.cond_m).collect(), 0),
                Series::new("without DCI (Q = 0)", t_of(b), b.samples.iter().map(|x| x.cond_m).collect(), 1)
                    .stroke(Stroke::Dashed),
            ],
            false,
        )
    };
    cond_fig(
        "planar-rrodm",
        "fig4_9_10_cond_m_with_and_without_dci",
        "Fig 4.9–4.10: cond(M) along planar-rrodm, with and without DCI",
    )?;
    cond_fig(
        "rediestro-rrodm",
        "fig5_11_cond_m_with_and_without_dci",
        "Fig 5.11/5.12: cond(M) of REDIESTRO, with (—) and without (---) DCI",
    )?;
    // REDIESTRO (Fig 5.7–5.11).
    let base = ctx.dir.path().join("rrodm/runs/rediestro-rrodm_q0.01");
    for (from, to) in [
        ("joints", "fig5_7_joints"),
        ("tracking_error", "fig5_8_tracking_error"),
        ("torques", "fig5_9_10_torques"),
        ("dci", "fig5_10_dci"),
    ] {
        std::fs::copy(base.join(format!("{from}.png")), fig(to)?).map_err(|e| crate::Error::io(base.join(from), e))?;
    }

    let runs = runs.into_iter().map(|(name, qs, _, r)| (name, qs, r)).collect();
    Ok(Box::new(Rrodm { basins, runs, saddle, solve_times }))
}

impl Section for Rrodm {
    fn render(&self) -> String {
        let mut s = self.solve_times.render();
        let get = |name: &str, qs: f64| &self.runs.iter().find(|r| r.0 == name && r.1 == qs).expect("run").2;
        s += "Every run writes `trajectory.csv` (SPEC §7 columns plus the task error), `summary.json` (weights, Newton \
          iterations, residual history, damping factors, continuation steps, times, P and its parts) and plots under \
          `rrodm/runs/`. The conditions solved are those of SPEC §5 (the thesis's (4.52) doubles the M⁻¹R⁻¹M⁻ᵀλ₂ \
          term and (5.14) holds M constant between samples; neither erratum is used). The guess comes from a direct \
          method (iLQR on the discretized P from the kinematic motion's torques, on every second RK4 step until \
          Newton is first tried); multiple shooting runs on the \
          scenario's grid (30 segments, RK4 with 10 steps each) or the finer one the eigenvalues along the direct \
          method's motion ask for (table), a Newton matrix from the linearized sensitivities (RK4 on the variational \
          equation over pairs of RK4 steps with ∂f/∂z at the step points, at the step points and midpoints where \
          its steps fail; the exact derivative of the discrete map is what the \
          tests' plain Newton checks), damped Newton that keeps its matrix for the next step while full steps \
          contract the correction fast (θ ≤ 0.2, a simplified-Newton step), banded LU factored once per matrix; \
          the refinement to a finer integrator by the chord method (the coarse matrix, fine residuals); the Jacobi \
          test on the solve's own grid.\n\n";
        s += "| thesis | dexplore |\n|---|---|\n";
        s += "| Fig 4.2 configurations, 4.3 tracking error, 4.4 DCI, 4.5 torques (Q = 0.01) | ![](rrodm/fig4_2_configurations.png) ![](rrodm/fig4_3_tracking_error.png) ![](rrodm/fig4_4_dci.png) ![](rrodm/fig4_5_torques.png) |\n";
        s += "| Fig 4.6–4.8 without DCI (Q = 0) | ![](rrodm/fig4_6_configurations_without_dci.png) ![](rrodm/fig4_7_tracking_error_without_dci.png) ![](rrodm/fig4_8_torques_without_dci.png) |\n";
        s += "| Fig 4.9, 4.10 cond(M) with and without DCI | ![](rrodm/fig4_9_10_cond_m_with_and_without_dci.png) |\n";
        s += "| Fig 4.11, 4.12 relative errors, δτ̃ = (0.001, 0.001, 0.0001)∘τ̃ | ![](rrodm/fig4_11_relative_error_with_dci.png) ![](rrodm/fig4_12_relative_error_without_dci.png) |\n";
        s += "| Fig 5.7 joints, 5.8 tracking error, 5.9–5.10 torques, 5.10 DCI (Q = 0.01) | ![](rrodm/fig5_7_joints.png) ![](rrodm/fig5_8_tracking_error.png) ![](rrodm/fig5_9_10_torques.png) ![](rrodm/fig5_10_dci.png) |\n";
        s +=
            "| Fig 5.11 (5.12) cond(M) with and without DCI | ![](rrodm/fig5_11_cond_m_with_and_without_dci.png) |\n\n";
        s += "Every solve is checked by the Jacobi test of the second variation (backward integration of the \
          linearized Hamiltonian system from (I; φ_yy) at t_f; no conjugate point on [t₀, t_f] with \
          H_ττ = R ≻ 0 ⇒ strict local minimum). Each weighting is solved from the default guess and by \
          continuation from the other weighting's solution; the run kept below is the certified one with the \
          lower P (the wall time of a continued run includes the solve it was continued from).\n\n\
          | run | P from the default guess (certificate) | P by continuation from the other weighting (certificate) |\n|---|---|---|\n";
        for b in &self.basins {
            let q = if b.q_scale == 0.0 { "0" } else { "0.01 I" };
            match &b.crossed {
                Ok((p, c)) => {
                    writeln!(s, "| {}, Q = {q} | {:.4} ({}) | {p:.4} ({c}) |", b.name, b.direct.0, b.direct.1)
                }
                Err(e) => {
                    writeln!(
                        s,
                        "| {}, Q = {q} | {:.4} ({}) | continuation failed: {e} |",
                        b.name, b.direct.0, b.direct.1
                    )
                }
            }
            .ok();
        }
        s += "\n";
        s += &self.saddle.render();
        s += "| run | iLQR + Newton iterations (all, simplified steps included) | grid (segments × RK4 steps) | continuation | last residuals (scaled) | wall time, all attempts | P | track RMS | final error | mean / max cond(M) |\n|---|---|---|---|---|---|---|---|---|---|\n";
        for (name, qs, r) in &self.runs {
            let rep = &r.run.solution.report;
            let mut tail: Vec<String> =
                r.run.coarse_report.residuals.iter().rev().take(4).rev().map(|x| format!("{x:.1e}")).collect();
            if let Some((k, it, _)) = r.run.refinement {
                tail.push(format!(
                "(refined to {k} RK4 steps per segment, chord method: {it} more with {} new Newton matrices: {:.1e})",
                rep.matrices,
                rep.residuals.last().copied().unwrap_or(f64::NAN)
            ));
            }
            let cont = if r.run.continuation.is_empty() {
                "no".to_string()
            } else {
                r.run.continuation.iter().map(|(c, i)| format!("{c}: {i}")).collect::<Vec<_>>().join(" → ")
            };
            writeln!(
            s,
            "| {name}, Q = {} | {} + {} | {} × {} | {cont} | {} | {:.2} s | {:.4} | {:.2e} m | {:.2e} m | {:.2} / {:.2} |",
            if *qs == 0.0 { "0" } else { "0.01 I" },
            r.run.descent_iterations,
            r.run.total_iterations,
            r.run.times.len() - 1,
            r.run.substeps,
            tail.join(" → "),
            r.seconds_total,
            r.metrics.objective,
            r.metrics.track_rms,
            r.metrics.final_error,
            r.metrics.cond_m_mean,
            r.metrics.cond_m_max
        )
        .ok();
        }
        let (a, b) = (&get("planar-rrodm", 1.0).metrics, &get("planar-rrodm", 0.0).metrics);
        let (c, d) = (&get("rediestro-rrodm", 1.0).metrics, &get("rediestro-rrodm", 0.0).metrics);
        s += "\n| claim | measured |\n|---|---|\n";
        writeln!(s, "| cond(M) along planar-rrodm is lower with Q = 0.01 than with Q = 0 (Fig 4.9–4.10) | mean {:.3} vs {:.3}, max {:.3} vs {:.3} — {} |", a.cond_m_mean, b.cond_m_mean, a.cond_m_max, b.cond_m_max, if a.cond_m_mean < b.cond_m_mean && a.cond_m_max < b.cond_m_max { "holds (more mildly than the thesis's figures suggest, as SPEC §5 notes)" } else { "FAILS" }).ok();
        writeln!(
        s,
        "| the conditioning of M(q) is better with DCI on REDIESTRO (Fig 5.12) | mean {:.1} vs {:.1}, max {:.1} vs {:.1}: {} With Q = 0.01 the DCI term is {:.3} of P = {:.2} (torque {:.2}, tracking {:.2}, terminal {:.2}) |",
        c.cond_m_mean,
        d.cond_m_mean,
        c.cond_m_max,
        d.cond_m_max,
        if c.cond_m_mean < d.cond_m_mean && c.cond_m_max < d.cond_m_max {
            format!("holds ({:.2} % lower in the mean).", 100.0 * (d.cond_m_mean - c.cond_m_mean) / d.cond_m_mean)
        } else {
            format!("does not hold (mean {:+.2} %).", 100.0 * (c.cond_m_mean - d.cond_m_mean) / d.cond_m_mean)
        },
        c.dci_term,
        c.objective,
        c.torque_term,
        c.tracking_term,
        c.terminal_term
    )
    .ok();
        writeln!(s, "| RRODM tracks with a small error that is the weights' compromise (Fig 4.3, 5.8) | planar: RMS {:.2e} m, final {:.2e} m; REDIESTRO: RMS {:.2e} m, final {:.2e} m |", a.track_rms, a.final_error, c.track_rms, c.final_error).ok();
        s += "\nOptimality is checked in `tests/rrodm.rs`: the returned τ(t), simulated forward by an independent RK4 at 40 \
          steps per output interval, reproduces q(t) to 1e-6 rad, and smooth random perturbations ε·δτ raise P by \
          O(ε²) ((P(ε) − P(0))/ε² stays bounded and positive as ε goes from 3e-3 to 3e-4, each joint's δτ on the scale of its own torque); \
          the same checks, with ε from 3e-5 to 3e-6 and the motion within 1e-5 rad, pass for the Panda (line, pose and position task; circle, pose and position task with a joint-rate weight V), the KUKA iiwa 14 (line, pose task) and the Kinova Gen3 (line, pose task; position task with V) from `tests/data`. The right-hand side, the boundary \
          conditions and their Jacobians are checked against central differences of H and φ.\n";
        s
    }
}

/// Issue 9's figure: the whole default solve of each built-in RRODM run (start configuration,
/// seed, every attempt, refinement, certificate; no files), timed here on one thread (median
/// of three), beside the previous figures (`benches/rrodm_baseline.csv`), and where the time
/// of one REDIESTRO solve goes (`benches/profile_rrodm.csv`, from perf).
fn solve_times() -> Result<SolveTimes> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| crate::error::Error::invalid("thread pool", e.to_string()))?;
    let baseline = csv_rows(&bench_file("rrodm_baseline.csv")).unwrap_or_default();
    let mut rows = Vec::new();
    for (name, qs, label, target) in [
        ("planar-rrodm", 1.0, "planar-rrodm", 0.05),
        ("planar-rrodm", 0.0, "planar-rrodm q0", 0.1),
        ("rediestro-rrodm", 1.0, "rediestro-rrodm", 1.0),
        ("rediestro-rrodm", 0.0, "rediestro-rrodm q0", 1.0),
    ] {
        let sc = crate::scenario::builtin_scenario(name).expect("built-in");
        let o = crate::commands::rrodm_options(&sc, Some(qs))?;
        let mut t = Vec::new();
        for _ in 0..3 {
            let start = Instant::now();
            pool.install(|| crate::commands::solve_rrodm(&sc, o.clone(), &crate::batch::CpuEvaluator::new()))?;
            t.push(start.elapsed().as_secs_f64());
        }
        t.sort_by(f64::total_cmp);
        let before = baseline.iter().find(|r| r[0] == label).and_then(|r| r[1].parse::<f64>().ok());
        rows.push(TimedSolve { label, previous: before, seconds: [t[0], t[1], t[2]], target });
    }
    Ok(SolveTimes { rows, profile: csv_rows(&bench_file("profile_rrodm.csv")) })
}

/// Issue 9's table: the timed solves beside the previous figures, and the committed profile.
struct SolveTimes {
    rows: Vec<TimedSolve>,
    /// The rows of `benches/profile_rrodm.csv` (none where it is missing).
    profile: Option<Vec<Vec<String>>>,
}

/// One run timed three times.
struct TimedSolve {
    label: &'static str,
    /// Criterion's figure from `benches/rrodm_baseline.csv`.
    previous: Option<f64>,
    /// Fastest, median, slowest (s).
    seconds: [f64; 3],
    /// Issue 9's target (s).
    target: f64,
}

impl SolveTimes {
    fn render(&self) -> String {
        let mut s = String::from(
            "\n### Solve time\n\nOne thread, the whole default solve from the scenario to the certified, refined motion \
         (every attempt and continuation step included, no files written), median of three in this run with the \
         fastest and slowest beside it (this machine's speed moves by up to 2× from minute to minute); the previous \
         figures are criterion's (`cargo bench --bench rrodm`) as read from `benches/rrodm_baseline.csv`.\n\n\
         | run | previous | this run (min–max) | ratio | target (issue 9) |\n|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let (label, before, target, now) = (r.label, r.previous, r.target, r.seconds[1]);
            let t = r.seconds;
            writeln!(
                s,
                "| {label} | {} | {:.3} s ({:.3}–{:.3}) | {} | ≤ {target} s: {} |",
                before.map_or("—".into(), |b| format!("{b:.3} s")),
                now,
                t[0],
                t[2],
                before.map_or("—".into(), |b| format!("{:.1}× faster", b / now)),
                if now <= target { "met" } else { "not met" }
            )
            .ok();
        }
        match &self.profile {
            Some(rows) => {
                let value = |label: &str, table: &str, cat: &str| {
                    rows.iter()
                        .find(|r| r.len() == 4 && r[0] == label && r[1] == table && r[2] == cat)
                        .and_then(|r| r[3].parse::<f64>().ok())
                };
                // One column per profiled commit, in the file's order (labels `<when>_<commit>`).
                let mut labels: Vec<&String> = Vec::new();
                for r in rows.iter().filter(|r| r.len() == 4) {
                    if !labels.contains(&&r[0]) {
                        labels.push(&r[0]);
                    }
                }
                let commit = |l: &str| l.rsplit('_').next().unwrap_or(l).to_string();
                let secs = |l: &str| value(l, "seconds", "total").map_or("?".into(), |x| format!("{x:.2} s"));
                writeln!(
                s,
                "\nWhere the time of one `dexplore rrodm --scenario rediestro-rrodm` goes (one thread, perf samples \
                 attributed by call stack with `benches/profile.py`, read from `benches/profile_rrodm.csv`), at {} \
                 (the last is this solver). Shares of each run's own time.\n",
                labels
                    .iter()
                    .map(|l| format!("commit {} ({} wall)", commit(l), secs(l)))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
            .ok();
                for table in ["phase", "kind", "search"] {
                    let mut cats: Vec<&String> = Vec::new();
                    for r in rows.iter().filter(|r| r.len() == 4 && r[1] == table) {
                        if !cats.contains(&&r[2]) {
                            cats.push(&r[2]);
                        }
                    }
                    let heads: Vec<String> = labels.iter().map(|l| commit(l)).collect();
                    writeln!(s, "| {table} | {} |\n|---|{}", heads.join(" | "), "---|".repeat(heads.len())).ok();
                    for c in cats {
                        let f = |l: &str| value(l, table, c).map_or("—".into(), |x| format!("{:.1} %", 100.0 * x));
                        writeln!(s, "| {c} | {} |", labels.iter().map(|l| f(l)).collect::<Vec<_>>().join(" | ")).ok();
                    }
                    s.push('\n');
                }
            }
            None => s += "\n(`benches/profile_rrodm.csv` is missing: no profile table.)\n",
        }
        s
    }
}
