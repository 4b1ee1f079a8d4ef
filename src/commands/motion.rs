//! `dexplore rrokm` and `dexplore local`: a scenario's motion as CSV, JSON and PNG.

use crate::batch::Evaluator;
use crate::error::Result;
use crate::explore::seed::{StartReport, best_start};
use crate::kinematics::{forward, measure_jacobian};
use crate::measures::{KinematicMeasures, Measure};
use crate::report::plot::{Series, Stroke, line_plot, stick_figures};
use crate::report::{CsvWriter, Output, StagedDir, write_json};
use crate::resolve::local::{LocalOptions, local};
use crate::resolve::rrokm::{RrokmOptions, rrokm, velocity_perturbation};
use crate::resolve::task::{coordinates, desired_coordinates};
use crate::robot::{Robot, Task};
use crate::scenario::{Initial, Method, Scenario};
use nalgebra::DVector;
use std::path::Path;

/// A resolved motion: joint values at the sample times, with solver figures.
#[derive(Clone, Debug)]
pub struct Motion {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Joint values per sample.
    pub q: Vec<Vec<f64>>,
    /// Method name.
    pub method: String,
    /// Objective (RROKM) or the measure followed (local methods), if any.
    pub objective: Option<Measure>,
    /// RROKM: SQP iterations per sample.
    pub iterations: Vec<usize>,
    /// RROKM: KKT residual per sample.
    pub kkt: Vec<f64>,
    /// Local methods: the joint velocities the method commanded, per sample.
    pub qd: Vec<Vec<f64>>,
    /// How the start was found (optimal starts).
    pub start: Option<StartReport>,
    /// Solve time (s), start search excluded.
    pub seconds: f64,
}

/// The batch evaluator a scenario's start needs: `backend`'s (at `precision`) to screen the
/// self-motion set for an optimal start, with why it is that one (for the caller to show); else
/// the CPU and no reason, as it evaluates nothing of note (a given start is used as it is, a
/// start near a configuration is polished by SQP alone).
pub fn start_evaluator(
    s: &Scenario,
    backend: crate::batch::Backend,
    precision: crate::batch::Precision,
) -> Result<(Box<dyn Evaluator>, Option<String>)> {
    s.check()?;
    if matches!(s.initial, Initial::Optimal) {
        let (ev, why) = crate::batch::evaluator(backend, precision)?;
        Ok((ev, Some(why)))
    } else {
        Ok((Box::new(crate::batch::CpuEvaluator::new()), None))
    }
}

/// The starting configuration of a scenario: given, or the optimum of the self-motion set.
pub fn start_configuration(
    s: &Scenario,
    measure: Measure,
    ev: &dyn Evaluator,
) -> Result<(Vec<f64>, Option<StartReport>)> {
    match &s.initial {
        Initial::Given(q) => Ok((q.clone(), None)),
        Initial::Near(q) => {
            let t = std::time::Instant::now();
            let opts = RrokmOptions { objective: measure, ..Default::default() };
            let (q0, r) = crate::resolve::rrokm::solve_sample(&s.robot, &s.path.at(0.0), q, None, &opts, 0)?;
            let value = if measure.maximized() { -r.f } else { r.f };
            Ok((
                q0,
                Some(StartReport {
                    screened: 0,
                    polished: 1,
                    best_screened: f64::NAN,
                    value,
                    seconds: t.elapsed().as_secs_f64(),
                }),
            ))
        }
        Initial::Optimal => {
            let (q, r) = best_start(&s.robot, &s.path.at(0.0), measure, ev, 10_000, 8)?;
            Ok((q, Some(r)))
        }
    }
}

/// Runs RROKM on a scenario (objective from the scenario unless overridden).
pub fn run_rrokm(s: &Scenario, objective: Option<Measure>, ev: &dyn Evaluator) -> Result<Motion> {
    let opts = match &s.method {
        Method::Rrokm(o) => RrokmOptions { objective: objective.unwrap_or(o.objective), ..o.clone() },
        _ => RrokmOptions { objective: objective.unwrap_or(Measure::M3), ..Default::default() },
    };
    let (q0, start) = start_configuration(s, opts.objective, ev)?;
    let times = s.times();
    let run = rrokm(&s.robot, &s.path, &times, &q0, &opts)?;
    Ok(Motion {
        t: times,
        q: run.samples.iter().map(|x| x.q.clone()).collect(),
        method: "rrokm".into(),
        objective: Some(opts.objective),
        iterations: run.samples.iter().map(|x| x.iterations).collect(),
        kkt: run.samples.iter().map(|x| x.kkt).collect(),
        qd: Vec::new(),
        start,
        seconds: run.seconds,
    })
}

/// Runs a local method on a scenario; an optimal start uses M1 (or the method's measure).
pub fn run_local(s: &Scenario, opts: &LocalOptions, ev: &dyn Evaluator) -> Result<Motion> {
    let measure = match &opts.method {
        crate::resolve::local::LocalMethod::GradientProjection { measure, .. }
        | crate::resolve::local::LocalMethod::DubeyEulerBabcock { measure, .. } => Some(*measure),
        _ => None,
    };
    let (q0, start) = start_configuration(s, measure.unwrap_or(Measure::M1), ev)?;
    let times = s.times();
    let t = std::time::Instant::now();
    let run = local(&s.robot, &s.path, &times, &q0, opts)?;
    Ok(Motion {
        t: times,
        q: run.q,
        method: opts.method.name().into(),
        objective: measure,
        iterations: Vec::new(),
        kkt: Vec::new(),
        qd: run.qd,
        start,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// Per-sample quantities derived from a motion.
#[derive(Clone, Debug)]
pub struct MotionRows {
    /// Task coordinates x(q) (SPEC §7).
    pub x: Vec<DVector<f64>>,
    /// Desired task coordinates.
    pub xdes: Vec<DVector<f64>>,
    /// M1–M4 per sample.
    pub measures: Vec<KinematicMeasures>,
    /// ‖x_d − f(q)‖∞ per sample (m).
    pub error: Vec<f64>,
}

/// Evaluates the task coordinates and measures along a motion.
pub fn motion_rows(robot: &Robot, s: &Scenario, m: &Motion) -> MotionRows {
    let r0 = s.path.reference_orientation();
    let mut rows = MotionRows { x: Vec::new(), xdes: Vec::new(), measures: Vec::new(), error: Vec::new() };
    for (t, q) in m.t.iter().zip(&m.q) {
        let target = s.path.at(*t);
        rows.x.push(coordinates(robot, q, &r0));
        rows.xdes.push(desired_coordinates(robot, &target, &r0));
        rows.measures.push(KinematicMeasures::of(&measure_jacobian(robot, &forward(robot, q))));
        rows.error.push(crate::resolve::task::task_error(robot, &forward(robot, q), &target).amax());
    }
    rows
}

/// The `summary.json` of a kinematic motion (RROKM or a local method). NaN is written null.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct MotionSummary {
    /// Scenario name.
    pub scenario: String,
    /// Robot name.
    pub robot: String,
    /// `rrokm` or the local method's name.
    pub method: String,
    /// The measure optimized (RROKM) or followed, if any.
    pub objective: Option<String>,
    /// Path samples.
    pub samples: usize,
    /// Path duration (s).
    pub duration_s: f64,
    /// Solve time (s), start search excluded.
    pub seconds: f64,
    /// `seconds` per path interval.
    pub seconds_per_sample: f64,
    /// How the start was found (optimal starts).
    pub start: Option<StartReport>,
    /// The first configuration (rad or m).
    pub start_q: Vec<f64>,
    /// SQP iterations over all samples.
    pub iterations_total: usize,
    /// Most SQP iterations at one sample.
    pub iterations_max: Option<usize>,
    /// Mean SQP iterations per sample after the start (NaN for local methods).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub iterations_mean: f64,
    /// KKT residual at the start.
    pub kkt_start: Option<f64>,
    /// Largest KKT residual after the start (NaN for local methods).
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub kkt_max_after_start: f64,
    /// Largest joint rate (rad/s or m/s).
    pub joint_rate_max: f64,
    /// Largest task error along the path (m).
    pub constraint_max: f64,
    /// Largest and mean cond(J) (M2).
    pub cond_j_max: f64,
    /// Mean cond(J).
    pub cond_j_mean: f64,
}

/// Writes trajectory.csv, summary.json and the plots of a motion into `dir`.
pub fn write_motion(s: &Scenario, m: &Motion, dir: &Path) -> Result<MotionSummary> {
    let robot = &s.robot;
    let rows = motion_rows(robot, s, m);
    let (n, dim) = (robot.dof(), robot.task_dim());
    let mut header: Vec<String> = vec!["t".into()];
    header.extend((1..=n).map(|i| format!("q_{i}")));
    header.extend((1..=dim).map(|i| format!("x_{i}")));
    header.extend((1..=dim).map(|i| format!("xdes_{i}")));
    header.extend(["m1", "m2", "m3", "m4", "error"].map(String::from));
    let with_sqp = !m.iterations.is_empty();
    if with_sqp {
        header.extend(["iterations", "kkt"].map(String::from));
    }
    let mut csv = CsvWriter::create(&dir.join("trajectory.csv"), &header)?;
    for k in 0..m.t.len() {
        let mut row = vec![m.t[k]];
        row.extend(&m.q[k]);
        row.extend(rows.x[k].iter());
        row.extend(rows.xdes[k].iter());
        let km = &rows.measures[k];
        row.extend([km.m1, km.m2, km.m3, km.m4, rows.error[k]]);
        if with_sqp {
            row.extend([m.iterations[k] as f64, m.kkt[k]]);
        }
        csv.row(&row)?;
    }
    csv.flush()?;

    let t = &m.t;
    let series = |f: &dyn Fn(&KinematicMeasures) -> f64| rows.measures.iter().map(f).collect::<Vec<f64>>();
    let title = |what: &str| {
        format!("{} ({}{}): {what}", s.name, m.method, m.objective.map_or(String::new(), |o| format!(", {}", o.name())))
    };
    let joints: Vec<Series> =
        (0..n).map(|i| Series::new(format!("q{}", i + 1), t.clone(), m.q.iter().map(|q| q[i]).collect(), i)).collect();
    line_plot(&dir.join("joints.png"), &title("joint trajectories"), "t (s)", "q (rad)", &joints, false)?;
    line_plot(
        &dir.join("cond_j.png"),
        &title("condition number M2 = cond(J)"),
        "t (s)",
        "cond(J)",
        &[Series::new("M2", t.clone(), series(&|k| k.m2), 0)],
        false,
    )?;
    line_plot(
        &dir.join("measures.png"),
        &title("M1, M3, M4"),
        "t (s)",
        "measure",
        &[
            Series::new("M1 manipulability", t.clone(), series(&|k| k.m1), 0),
            Series::new("M3 KK isotropy", t.clone(), series(&|k| k.m3), 1).stroke(Stroke::Dashed),
            Series::new("M4 σ_min", t.clone(), series(&|k| k.m4), 2).stroke(Stroke::Dotted),
        ],
        false,
    )?;
    if robot.task == Task::Planar {
        let every = (m.q.len() / 20).max(1);
        let arms: Vec<Vec<(f64, f64)>> =
            m.q.iter()
                .step_by(every)
                .map(|q| {
                    let c = forward(robot, q);
                    std::iter::once((robot.base.pos.x, robot.base.pos.y))
                        .chain(c.joint.iter().skip(1).map(|f| (f.pos.x, f.pos.y)))
                        .chain(std::iter::once((c.tool.pos.x, c.tool.pos.y)))
                        .collect()
                })
                .collect();
        let desired: Vec<(f64, f64)> = t.iter().map(|t| s.path.at(*t)).map(|x| (x.p.x, x.p.y)).collect();
        stick_figures(&dir.join("configurations.png"), &title("configurations"), &arms, &desired)?;
    }
    let mixed: Vec<f64> = (0..dim).map(|i| if i % 2 == 0 { 1e-3 } else { 1e-4 }).collect();
    let (pa, pb) = (
        velocity_perturbation(robot, &s.path, &m.t, &m.q, &mixed),
        velocity_perturbation(robot, &s.path, &m.t, &m.q, &[1e-3]),
    );
    let mut pcsv = CsvWriter::create(
        &dir.join("perturbation.csv"),
        &["t", "task_rel_mixed", "joint_rel_mixed", "task_rel_proportional", "joint_rel_proportional"]
            .map(String::from),
    )?;
    // (Samples at rest are absent from both: the same times.)
    for (a, b) in pa.iter().zip(&pb) {
        pcsv.row(&[a.0, a.1, a.2, b.1, b.2])?;
    }
    let tp: Vec<f64> = pa.iter().map(|p| p.0).collect();
    pcsv.flush()?;
    line_plot(
        &dir.join("perturbation.png"),
        &title("relative errors under δẋ"),
        "t (s)",
        "relative error",
        &[
            Series::new("task, δẋ mixed", tp.clone(), pa.iter().map(|p| p.1).collect(), 6).stroke(Stroke::Dotted),
            Series::new("joint, δẋ mixed", tp.clone(), pa.iter().map(|p| p.2).collect(), 0),
            Series::new("task, δẋ = 0.001ẋ", tp.clone(), pb.iter().map(|p| p.1).collect(), 4).stroke(Stroke::Dotted),
            Series::new("joint, δẋ = 0.001ẋ", tp.clone(), pb.iter().map(|p| p.2).collect(), 1).stroke(Stroke::Dashed),
        ],
        true,
    )?;
    let later = |v: &[f64]| v.iter().skip(1).copied().fold(0.0, f64::max);
    // Largest joint rate: commanded (local methods) or from the samples (RROKM).
    let rate = if m.qd.is_empty() {
        m.q.windows(2)
            .zip(t.windows(2))
            .map(|(q, t)| q[0].iter().zip(&q[1]).map(|(a, b)| (b - a).abs() / (t[1] - t[0])).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    } else {
        m.qd.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max)
    };
    let summary = MotionSummary {
        scenario: s.name.clone(),
        robot: robot.name.clone(),
        method: m.method.clone(),
        objective: m.objective.map(|o| o.name().to_string()),
        samples: t.len(),
        duration_s: s.path.duration,
        seconds: m.seconds,
        seconds_per_sample: m.seconds / (t.len().max(2) - 1) as f64,
        start: m.start.clone(),
        start_q: m.q[0].clone(),
        iterations_total: m.iterations.iter().sum::<usize>(),
        iterations_max: m.iterations.iter().copied().max(),
        iterations_mean: if with_sqp {
            m.iterations.iter().skip(1).sum::<usize>() as f64 / (t.len() - 1) as f64
        } else {
            f64::NAN
        },
        kkt_start: m.kkt.first().copied(),
        kkt_max_after_start: if with_sqp { later(&m.kkt) } else { f64::NAN },
        joint_rate_max: rate,
        constraint_max: rows.error.iter().copied().fold(0.0, f64::max),
        cond_j_max: rows.measures.iter().map(|k| k.m2).fold(0.0, f64::max),
        cond_j_mean: rows.measures.iter().map(|k| k.m2).sum::<f64>() / t.len() as f64,
    };
    write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// `dexplore rrokm`: runs and writes, atomically.
pub fn rrokm_command(
    s: &Scenario,
    objective: Option<Measure>,
    ev: &dyn Evaluator,
    out: &Output,
) -> Result<MotionSummary> {
    let dir = StagedDir::new(out, "rrokm")?;
    let m = run_rrokm(s, objective, ev)?;
    let summary = write_motion(s, &m, dir.path())?;
    dir.commit()?;
    Ok(summary)
}

/// The local method to run on `s`: `method` by name where given, else the scenario's own (an
/// error where it names none).
pub fn local_options(s: &Scenario, method: Option<&str>) -> Result<LocalOptions> {
    match (&s.method, method) {
        (_, Some(name)) => {
            Ok(LocalOptions { method: crate::resolve::local::LocalMethod::by_name(name)?, ..Default::default() })
        }
        (crate::scenario::Method::Local(o), None) => Ok(o.clone()),
        _ => Err(crate::Error::invalid("--method", "required: the scenario is not a local-method scenario")),
    }
}

/// `dexplore local`: runs and writes, atomically.
pub fn local_command(s: &Scenario, opts: &LocalOptions, ev: &dyn Evaluator, out: &Output) -> Result<MotionSummary> {
    let dir = StagedDir::new(out, "local")?;
    let m = run_local(s, opts, ev)?;
    let summary = write_motion(s, &m, dir.path())?;
    dir.commit()?;
    Ok(summary)
}
