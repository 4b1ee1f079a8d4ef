//! RROKM: the thesis's chapter 3 and §5.3 runs.

use super::{Context, Section};
use crate::error::Result;
use std::fmt::Write as _;

/// Runs RROKM on a built-in scenario with an objective and writes it under `runs/`.
fn rrokm_run(
    ctx: &Context,
    scenario: &str,
    objective: crate::measures::Measure,
) -> Result<(crate::scenario::Scenario, crate::commands::Motion, crate::commands::MotionRows)> {
    let s = crate::scenario::builtin_scenario(scenario).expect("built-in scenario");
    let m = crate::commands::run_rrokm(&s, Some(objective), ctx.evaluator()?)?;
    let d =
        ctx.dir.file(format!("rrokm/runs/{}_{}/x", scenario, objective.name()))?.parent().expect("dir").to_path_buf();
    crate::commands::write_motion(&s, &m, &d)?;
    let rows = crate::commands::motion_rows(&s.robot, &s, &m);
    Ok((s, m, rows))
}

/// What the RROKM runs showed: each of the thesis's claims as measured, and the solve times.
struct Rrokm {
    worst_constraint: f64,
    worst_kkt: f64,
    below: bool,
    margin: f64,
    dq_a: f64,
    dq_b: f64,
    equal: f64,
    amplification: f64,
    start_m3: f64,
    dense: f64,
    dense_samples: usize,
    start_cond: (f64, f64),
    cyclic: f64,
    line_cond: (f64, f64),
    seconds: [f64; 4],
    samples: (usize, usize),
    iterations_mean: (f64, f64),
    iterations_max: usize,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    use crate::measures::Measure;
    use crate::report::plot::{Series, Stroke, line_plot, stick_figures};
    let fig = |name: &str| ctx.dir.file(format!("rrokm/{name}.png"));
    let cond = |rows: &crate::commands::MotionRows| rows.measures.iter().map(|k| k.m2).collect::<Vec<f64>>();
    let sticks = |sc: &crate::scenario::Scenario,
                  m: &crate::commands::Motion,
                  path: &std::path::Path,
                  title: &str|
     -> Result<()> {
        let every = (m.q.len() / 20).max(1);
        let arms: Vec<Vec<(f64, f64)>> =
            m.q.iter()
                .step_by(every)
                .map(|q| {
                    let c = crate::kinematics::forward(&sc.robot, q);
                    std::iter::once((0.0, 0.0))
                        .chain(c.joint.iter().skip(1).map(|f| (f.pos.x, f.pos.y)))
                        .chain(std::iter::once((c.tool.pos.x, c.tool.pos.y)))
                        .collect()
                })
                .collect();
        let desired: Vec<(f64, f64)> = m.t.iter().map(|t| sc.path.at(*t)).map(|x| (x.p.x, x.p.y)).collect();
        stick_figures(path, title, &arms, &desired)
    };
    let mut worst_constraint = 0.0f64;
    let mut worst_kkt = 0.0f64;
    let mut track = |rows: &crate::commands::MotionRows, m: &crate::commands::Motion| {
        worst_constraint = worst_constraint.max(rows.error.iter().copied().fold(0.0, f64::max));
        worst_kkt = worst_kkt.max(m.kkt.iter().skip(1).copied().fold(0.0, f64::max));
    };

    // Line a (Fig 3.2–3.3): M3 vs M1, and M2 (same motion as M3 for m = 2).
    let (sa, ma3, ra3) = rrokm_run(ctx, "planar-rrokm-line-a", Measure::M3)?;
    let (_, ma1, ra1) = rrokm_run(ctx, "planar-rrokm-line-a", Measure::M1)?;
    let (_, ma2, ra2) = rrokm_run(ctx, "planar-rrokm-line-a", Measure::M2)?;
    track(&ra3, &ma3);
    track(&ra1, &ma1);
    track(&ra2, &ma2);
    sticks(
        &sa,
        &ma3,
        &fig("fig3_2a_line_a_m3_configurations")?,
        "Fig 3.2(a): RROKM with M3 (KK isotropy), line (0.8, 0) → (2.5, 0)",
    )?;
    let t = ma3.t.clone();
    line_plot(
        &fig("fig3_2b_line_a_m3_measures")?,
        "Fig 3.2(b): M2 = cond(J) and M3 along line a, objective M3",
        "t (s)",
        "measure",
        &[
            Series::new("M2 (cond J)", t.clone(), cond(&ra3), 0),
            Series::new("M3", t.clone(), ra3.measures.iter().map(|k| k.m3).collect(), 1).stroke(Stroke::Dashed),
        ],
        false,
    )?;
    sticks(&sa, &ma1, &fig("fig3_3a_line_a_m1_configurations")?, "Fig 3.3(a): RROKM with M1 (manipulability), line a")?;
    line_plot(
        &fig("fig3_3b_line_a_m1_measures")?,
        "Fig 3.3(b): M2 = cond(J) and M1 along line a, objective M1",
        "t (s)",
        "measure",
        &[
            Series::new("M2 (cond J)", t.clone(), cond(&ra1), 0),
            Series::new("M1", t.clone(), ra1.measures.iter().map(|k| k.m1).collect(), 1).stroke(Stroke::Dashed),
        ],
        false,
    )?;
    let dq_a: f64 =
        ma3.q.iter().zip(&ma2.q).flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max);

    // Line b (Fig 3.4–3.6).
    let (sb, mb3, rb3) = rrokm_run(ctx, "planar-rrokm-line-b", Measure::M3)?;
    let (_, mb1, rb1) = rrokm_run(ctx, "planar-rrokm-line-b", Measure::M1)?;
    let (_, mb2, _) = rrokm_run(ctx, "planar-rrokm-line-b", Measure::M2)?;
    track(&rb3, &mb3);
    track(&rb1, &mb1);
    sticks(
        &sb,
        &mb3,
        &fig("fig3_4a_line_b_m3_configurations")?,
        "Fig 3.4(a): RROKM with M3, line (1, 0.25) → (2, 0.5)",
    )?;
    sticks(&sb, &mb1, &fig("fig3_4b_line_b_m1_configurations")?, "Fig 3.4(b): RROKM with M1, line b")?;
    let (c3, c1) = (cond(&rb3), cond(&rb1));
    line_plot(
        &fig("fig3_5_line_b_cond")?,
        "Fig 3.5: cond(J) along line b — M3 (solid) vs M1 (dashed)",
        "t (s)",
        "cond(J)",
        &[
            Series::new("objective M3", t.clone(), c3.clone(), 0),
            Series::new("objective M1", t.clone(), c1.clone(), 1).stroke(Stroke::Dashed),
        ],
        false,
    )?;
    let below = c3.iter().zip(&c1).all(|(a, b)| a < b);
    let margin = c3.iter().zip(&c1).map(|(a, b)| b - a).fold(f64::INFINITY, f64::min);
    let dq_b: f64 =
        mb3.q.iter().zip(&mb2.q).flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max);
    let pert = |scale: &[f64], m: &crate::commands::Motion| {
        crate::resolve::rrokm::velocity_perturbation(&sb.robot, &sb.path, &m.t, &m.q, scale)
    };
    let (pm3, pm1) = (pert(&[1e-3, 1e-4], &mb3), pert(&[1e-3, 1e-4], &mb1));
    let (pp3, pp1) = (pert(&[1e-3], &mb3), pert(&[1e-3], &mb1));
    let fig36 = |name: &str, title: &str, a: &[(f64, f64, f64)], b: &[(f64, f64, f64)]| -> Result<()> {
        let t: Vec<f64> = a.iter().map(|p| p.0).collect();
        line_plot(
            &fig(name)?,
            title,
            "t (s)",
            "relative error",
            &[
                Series::new("task velocity", t.clone(), a.iter().map(|p| p.1).collect(), 6).stroke(Stroke::Dotted),
                Series::new("joint velocity, M3", t.clone(), a.iter().map(|p| p.2).collect(), 0),
                Series::new("joint velocity, M1", t.clone(), b.iter().map(|p| p.2).collect(), 1).stroke(Stroke::Dashed),
            ],
            true,
        )
    };
    fig36("fig3_6a_perturbation_mixed", "Fig 3.6(a): δẋ = (0.001ẋ₁, 0.0001ẋ₂)", &pm3, &pm1)?;
    fig36("fig3_6b_perturbation_proportional", "Fig 3.6(b): δẋ = 0.001ẋ", &pp3, &pp1)?;
    let equal = pp3.iter().chain(&pp1).map(|p| (p.2 - p.1).abs()).fold(0.0, f64::max);
    let amplification = pm1.iter().zip(&pm3).map(|(a, b)| a.2 / b.2).fold(0.0, f64::max);

    // The start of line b against dense sampling of the self-motion set.
    let target = sb.path.at(0.0);
    let l = [1.0, 1.0, 1.0];
    let mut dense = f64::MIN;
    let mut dense_samples = 0;
    for i in 0..5000 {
        for elbow in [1.0, -1.0] {
            if let Some(q) = crate::explore::map::planar3r_ik(
                &l,
                target.p.x,
                target.p.y,
                2.0 * std::f64::consts::PI * i as f64 / 5000.0,
                elbow,
            ) {
                dense_samples += 1;
                let j = crate::kinematics::measure_jacobian(&sb.robot, &crate::kinematics::forward(&sb.robot, &q));
                dense = dense.max(crate::measures::KinematicMeasures::of(&j).m3);
            }
        }
    }
    let start_m3 = rb3.measures[0].m3;

    // REDIESTRO (Fig 5.1–5.6).
    let (_, ml, rl) = rrokm_run(ctx, "rediestro-rrokm-line", Measure::M3)?;
    let (_, mc, rc) = rrokm_run(ctx, "rediestro-rrokm-circle", Measure::M3)?;
    track(&rl, &ml);
    track(&rc, &mc);
    for (m, rows, a, b, c, what) in [
        (&ml, &rl, "fig5_1_rediestro_line_joints", "fig5_2_rediestro_line_cond", "fig5_3_rediestro_line_m3", "line"),
        (
            &mc,
            &rc,
            "fig5_4_rediestro_circle_joints",
            "fig5_5_rediestro_circle_cond",
            "fig5_6_rediestro_circle_m3",
            "circle",
        ),
    ] {
        let joints: Vec<Series> = (0..7)
            .map(|i| Series::new(format!("q{}", i + 1), m.t.clone(), m.q.iter().map(|q| q[i]).collect(), i))
            .collect();
        let no = if what == "line" { ("5.1", "5.2", "5.3") } else { ("5.4", "5.5", "5.6") };
        line_plot(
            &fig(a)?,
            &format!("Fig {}: REDIESTRO joint trajectories, RROKM (M3), {what}", no.0),
            "t (s)",
            "q (rad)",
            &joints,
            false,
        )?;
        line_plot(
            &fig(b)?,
            &format!("Fig {}: cond(J_N) of REDIESTRO, {what}", no.1),
            "t (s)",
            "cond(J_N)",
            &[Series::new("cond(J_N)", m.t.clone(), cond(rows), 0)],
            false,
        )?;
        line_plot(
            &fig(c)?,
            &format!("Fig {}: KK isotropy M3 of REDIESTRO, {what}", no.2),
            "t (s)",
            "M3",
            &[Series::new("M3", m.t.clone(), rows.measures.iter().map(|k| k.m3).collect(), 0)],
            false,
        )?;
    }
    let cyclic: f64 = mc.q[0].iter().zip(mc.q.last().expect("samples")).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let it_mean = |m: &crate::commands::Motion| {
        m.iterations.iter().skip(1).sum::<usize>() as f64 / (m.iterations.len() - 1) as f64
    };

    let line = cond(&rl);
    Ok(Box::new(Rrokm {
        worst_constraint,
        worst_kkt,
        below,
        margin,
        dq_a,
        dq_b,
        equal,
        amplification,
        start_m3,
        dense,
        dense_samples,
        start_cond: (rl.measures[0].m2, rc.measures[0].m2),
        cyclic,
        line_cond: (line.iter().copied().fold(0.0, f64::max), line.iter().sum::<f64>() / rl.measures.len() as f64),
        seconds: [ma3.seconds, mb3.seconds, ml.seconds, mc.seconds],
        samples: (ml.q.len(), mc.q.len()),
        iterations_mean: (it_mean(&ml), it_mean(&mc)),
        iterations_max: ml.iterations.iter().max().copied().unwrap_or(0),
    }))
}

impl Section for Rrokm {
    fn render(&self) -> String {
        let Rrokm {
            worst_constraint, worst_kkt, below, margin, dq_a, dq_b, equal, amplification, start_m3, dense, ..
        } = *self;
        let mut s = String::new();
        writeln!(s, "Every run writes `trajectory.csv`, `summary.json`, `perturbation.csv` and its own plots under `rrokm/runs/`. The planar arm starts at the best point of the self-motion set of x_d(t₀) (10 000 closed-form IK samples screened on the batch evaluator, the 8 best polished by SQP); REDIESTRO starts at the M3 optimum nearest the printed home configuration (home is printed to 0.01°; the optimum is 1e-4 rad away).\n").ok();
        s += "| thesis | dexplore |\n|---|---|\n";
        s += "| Fig 3.2 (a) configurations, (b) M2 and M3 — objective M3, line a | ![](rrokm/fig3_2a_line_a_m3_configurations.png) ![](rrokm/fig3_2b_line_a_m3_measures.png) |\n";
        s += "| Fig 3.3 (a) configurations, (b) M2 and M1 — objective M1, line a | ![](rrokm/fig3_3a_line_a_m1_configurations.png) ![](rrokm/fig3_3b_line_a_m1_measures.png) |\n";
        s += "| Fig 3.4 (a) M3, (b) M1 — line b | ![](rrokm/fig3_4a_line_b_m3_configurations.png) ![](rrokm/fig3_4b_line_b_m1_configurations.png) |\n";
        s += "| Fig 3.5 cond(J), M3 vs M1 | ![](rrokm/fig3_5_line_b_cond.png) |\n";
        s += "| Fig 3.6 (a) δẋ = (0.001ẋ₁, 0.0001ẋ₂), (b) δẋ = 0.001ẋ | ![](rrokm/fig3_6a_perturbation_mixed.png) ![](rrokm/fig3_6b_perturbation_proportional.png) |\n";
        s += "| Fig 5.1–5.3 REDIESTRO, line: joints, cond(J_N), M3 | ![](rrokm/fig5_1_rediestro_line_joints.png) ![](rrokm/fig5_2_rediestro_line_cond.png) ![](rrokm/fig5_3_rediestro_line_m3.png) |\n";
        s += "| Fig 5.4–5.6 REDIESTRO, circle: joints, cond(J_N), M3 | ![](rrokm/fig5_4_rediestro_circle_joints.png) ![](rrokm/fig5_5_rediestro_circle_cond.png) ![](rrokm/fig5_6_rediestro_circle_m3.png) |\n\n";
        s += "| claim | measured |\n|---|---|\n";
        writeln!(s, "| the end-effector is on the path at every sample (3.13) | max ‖x_d − f(q)‖∞ over all runs = {worst_constraint:.1e} m |").ok();
        writeln!(s, "| every sample is a local optimum | max KKT residual after the start = {worst_kkt:.1e} |").ok();
        writeln!(s, "| cond(J) under M3 is below cond(J) under M1 along all of line b (Fig 3.5) | {} — smallest margin cond_M1 − cond_M3 = {margin:.4} |", if below { "holds" } else { "FAILS" }).ok();
        writeln!(s, "| M2 and M3 give the same motion for the planar arm (M3 = 2κ/(1 + κ²)) | max abs(q_M2 − q_M3) = {dq_a:.1e} rad (line a), {dq_b:.1e} rad (line b) |").ok();
        writeln!(s, "| with δẋ ∝ ẋ the relative errors in task and joint space are equal (3.26–3.31) | max abs(‖δq̇‖/‖q̇‖ − ‖δẋ‖/‖ẋ‖) = {equal:.1e} (both motions) |").ok();
        writeln!(s, "| otherwise the M1 motion amplifies errors more (Fig 3.6 a) | joint relative error of M1 over M3: up to {amplification:.2}× |").ok();
        writeln!(s, "| the start is optimal on the self-motion set | line b: M3 at the start = {start_m3:.9}; best of {} dense samples = {dense:.9} |", self.dense_samples).ok();
        writeln!(
            s,
            "| REDIESTRO starts at cond = 1 (Fig 5.2) | cond(J_N) at the start = {:.6} (line), {:.6} (circle) |",
            self.start_cond.0, self.start_cond.1
        )
        .ok();
        writeln!(
            s,
            "| RROKM generates cyclic motion on the circle (Fig 5.4) | max abs(q(4 s) − q(0)) = {:.1e} rad |",
            self.cyclic
        )
        .ok();
        writeln!(
            s,
            "| cond(J_N) stays low along the REDIESTRO line | max {:.3}, mean {:.3} |",
            self.line_cond.0, self.line_cond.1
        )
        .ok();
        writeln!(
        s,
        "\nSolve times (this run, one core): line a {:.1} ms, line b {:.1} ms, REDIESTRO line {:.1} ms ({} samples, {:.2} SQP iterations per sample, at most {}), REDIESTRO circle {:.1} ms ({} samples, {:.2} iterations per sample). `cargo bench --bench rrokm` measures them with criterion.",
        self.seconds[0] * 1e3,
        self.seconds[1] * 1e3,
        self.seconds[2] * 1e3,
        self.samples.0,
        self.iterations_mean.0,
        self.iterations_max,
        self.seconds[3] * 1e3,
        self.samples.1,
        self.iterations_mean.1
    )
    .ok();
        s
    }
}
