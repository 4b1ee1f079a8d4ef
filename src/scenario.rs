//! Scenarios: a robot, a path, samples, an initial configuration and a method. The thesis's
//! experiments are built in (SPEC §6); users write TOML files (see the README).

use crate::error::{Error, Result};
use crate::kinematics::forward;
use crate::measures::Measure;
use crate::resolve::local::{LocalMethod, LocalOptions, Weighting};
use crate::resolve::rrodm::{RrodmOptions, SeedKind, Weights};
use crate::resolve::rrokm::RrokmOptions;
use crate::robot::{LoadOptions, Robot, Task, load, planar3, rediestro};
use crate::solver::{Damping, ShootingOptions};
use crate::trajectory::{OrientationPath, TaskPath};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Where the motion starts.
#[derive(Clone, Debug, PartialEq)]
pub enum Initial {
    /// The best point of the self-motion set of x_d(t₀) for the objective (screened, polished).
    Optimal,
    /// A given configuration, used as is (it must lie on the path).
    Given(Vec<f64>),
    /// The local optimum of the objective on the self-motion set nearest a given configuration
    /// (SQP from it at t₀): the thesis's "initial configuration at a local optimum" (§3.3) for a
    /// configuration, such as REDIESTRO's home, that is printed rounded.
    Near(Vec<f64>),
}

/// How the motion is resolved.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)] // one per scenario: its size does not matter
pub enum Method {
    /// RROKM (§3.2.2).
    Rrokm(RrokmOptions),
    /// A chapter-2 local method.
    Local(LocalOptions),
    /// RRODM (§4.2.2–4.2.3): the optimal-control TPBVP by multiple shooting.
    Rrodm(RrodmOptions),
}

/// A complete experiment.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// The robot.
    pub robot: Robot,
    /// The desired motion.
    pub path: TaskPath,
    /// Number of equally spaced samples over [0, duration] (≥ 2).
    pub samples: usize,
    /// Start.
    pub initial: Initial,
    /// Method.
    pub method: Method,
}

impl Scenario {
    /// The sample times.
    pub fn times(&self) -> Vec<f64> {
        (0..self.samples).map(|k| self.path.duration * k as f64 / (self.samples - 1) as f64).collect()
    }

    /// Checks, before any solve, that every sample's path point is within the reach bound.
    pub fn check(&self) -> Result<()> {
        crate::resolve::rrokm::check_reach(&self.robot, &self.path, &self.times())
    }

    /// Replaces the sample count (`--samples`).
    pub fn with_samples(mut self, samples: usize) -> Result<Self> {
        let (what, least, most) = if matches!(self.method, Method::Rrodm(_)) {
            ("a node count", 3, MAX_NODES)
        } else {
            ("a sample count", 2, MAX_SAMPLES)
        };
        if samples < least || samples > most {
            // What a kinematic run holds per sample, measured: 0.69 kB for REDIESTRO's 7 joints
            // (max RSS of `rrokm --scenario rediestro-rrokm-line` at 10⁴ and 10⁵ samples).
            let memory = if samples > most && !matches!(self.method, Method::Rrodm(_)) {
                let bytes = samples as f64 * 100.0 * self.robot.dof() as f64;
                format!(" (the motion would need about {:.1} GiB of memory)", bytes / (1u64 << 30) as f64)
            } else {
                String::new()
            };
            return Err(Error::Scenario {
                name: self.name,
                reason: format!("{what} of {samples}: need {least} to {most}{memory}"),
            });
        }
        self.samples = samples;
        if let Method::Rrodm(o) = &mut self.method {
            o.segments = samples - 1;
        }
        Ok(self)
    }
}

/// The most samples of a kinematic scenario (RROKM, local methods): about 1.5 GB of motion
/// for a 16-joint arm (≈ 0.1 kB per joint and sample, measured), the size where a run stops
/// being interactive.
pub const MAX_SAMPLES: usize = 1_000_000;
/// The most shooting nodes of an RRODM scenario (the adapted grid's own limit, plus one).
pub const MAX_NODES: usize = crate::resolve::rrodm::MAX_SEGMENTS + 1;
/// The most RK4 steps per interval (`[rrodm] substeps` and `refine_substeps`, `[local] substeps`).
pub const MAX_SUBSTEPS: usize = 10_000;
/// `x` if it is finite, else an error naming the field and the value.
fn finite(what: &str, x: f64) -> Result<f64> {
    if x.is_finite() { Ok(x) } else { Err(Error::bad_number(what, x, format!("{x} is not a finite number"))) }
}

/// Names of the built-in scenarios.
pub fn builtin_scenario_names() -> Vec<&'static str> {
    vec![
        "planar-rrokm-line-a",
        "planar-rrokm-line-b",
        "rediestro-rrokm-line",
        "rediestro-rrokm-circle",
        "planar-rrodm",
        "rediestro-rrodm",
    ]
}

fn planar_line(name: &str, from: [f64; 2], to: [f64; 2]) -> Scenario {
    Scenario {
        name: name.into(),
        robot: planar3(),
        path: TaskPath::line(
            Vector3::new(from[0], from[1], 0.0),
            Vector3::new(to[0], to[1], 0.0),
            Matrix3::identity(),
            1.0,
        ),
        samples: 101,
        initial: Initial::Optimal,
        method: Method::Rrokm(RrokmOptions { objective: Measure::M3, ..Default::default() }),
    }
}

/// A built-in scenario of SPEC §6 by name.
pub fn builtin_scenario(name: &str) -> Option<Scenario> {
    let home_pose = || {
        let r = rediestro();
        let h = r.home.clone().expect("home");
        let c = forward(&r, &h);
        (r, h, c.tool.pos, c.tool.rot)
    };
    Some(match name {
        "planar-rrokm-line-a" => planar_line(name, [0.8, 0.0], [2.5, 0.0]),
        "planar-rrokm-line-b" => planar_line(name, [1.0, 0.25], [2.0, 0.5]),
        "rediestro-rrokm-line" => {
            // From the home point (5.6) itself, so that the home configuration lies on the path.
            let (robot, home, p, r) = home_pose();
            Scenario {
                name: name.into(),
                robot,
                path: TaskPath::line(p, Vector3::new(0.5618, 0.7314, 0.1747), r, 1.0),
                samples: 101,
                initial: Initial::Near(home),
                method: Method::Rrokm(RrokmOptions::default()),
            }
        }
        "rediestro-rrokm-circle" => {
            // (5.8)–(5.9) with the centre 0.25 m from the computed home point (0.04 mm from the
            // printed (0.3118, 0.2314, 0.1747)), so that the circle starts at home.
            let (robot, home, p, r) = home_pose();
            Scenario {
                name: name.into(),
                robot,
                path: TaskPath::thesis_circle(p + Vector3::new(0.25, 0.0, 0.0), 0.25, r, 4.0),
                samples: 201,
                initial: Initial::Near(home),
                method: Method::Rrokm(RrokmOptions::default()),
            }
        }
        "planar-rrodm" => {
            // §4.3: y₁(0) = (−35°, 135°, −135°), y₂(0) = 0, line to (1.8, 0.1); R⁻¹ = 500 I,
            // S = 10⁴ I, Q = 0.01 I, W₁ = W₂ = 1000 I; 30 shooting segments.
            let robot = planar3();
            let q0 = robot.home.clone().expect("home");
            let c = forward(&robot, &q0);
            Scenario {
                name: name.into(),
                path: TaskPath::line(c.tool.pos, Vector3::new(1.8, 0.1, 0.0), c.tool.rot, 1.0),
                samples: 31,
                initial: Initial::Given(q0),
                method: Method::Rrodm(RrodmOptions {
                    weights: Weights::scalar(3, 2, 0.01, 1.0 / 500.0, 1e4, 1e3, 1e3),
                    segments: 30,
                    shooting: ShootingOptions { damping: Damping::Natural, ..Default::default() },
                    seed: SeedKind::Pinv,
                    continuation: vec![0.01, 0.003, 0.001],
                    tracking_continuation: vec![10.0, 100.0],
                    initial_velocity: None,
                    refine_substeps: 0,
                    escape_saddles: true,
                    descent: Default::default(),
                }),
                robot,
            }
        }
        "rediestro-rrodm" => {
            // §5.4: from home at rest along a line to (0.1618, 0.3314, 0.4747), orientation fixed;
            // W₁ = W₂ = 1500 I, R⁻¹ = 50 I, S = 2000 I, Q = 0.01 I; nodes every 1/30 s; gravity on.
            // The direct method from the pseudoinverse motion reaches a certified minimum with
            // P = 24.49; from the RROKM motion another, with P = 63.14 (measured).
            let (robot, home, p, r) = home_pose();
            Scenario {
                name: name.into(),
                robot,
                path: TaskPath::line(p, Vector3::new(0.1618, 0.3314, 0.4747), r, 1.0),
                samples: 31,
                initial: Initial::Given(home),
                method: Method::Rrodm(RrodmOptions {
                    weights: Weights::scalar(7, 6, 0.01, 1.0 / 50.0, 2000.0, 1500.0, 1500.0),
                    segments: 30,
                    shooting: ShootingOptions { damping: Damping::Residual, max_iterations: 120, ..Default::default() },
                    seed: SeedKind::Pinv,
                    continuation: vec![0.01, 0.003, 0.001],
                    tracking_continuation: vec![10.0, 100.0],
                    initial_velocity: None,
                    // RK4 with 10 steps per 1/30 s segment misses the fast wrist modes by ~5e-5 rad;
                    // 30 steps bring the motion within 1e-6 rad of its continuous dynamics.
                    refine_substeps: 30,
                    escape_saddles: true,
                    descent: Default::default(),
                }),
            }
        }
        _ => return None,
    })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    robot: String,
    tip: Option<String>,
    task: Option<String>,
    samples: Option<usize>,
    method: Option<String>,
    path: PathEntry,
    initial: Option<InitialEntry>,
    rrokm: Option<RrokmEntry>,
    local: Option<LocalEntry>,
    rrodm: Option<RrodmEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RrodmEntry {
    q: Option<WeightEntry>,
    r: Option<WeightEntry>,
    s: Option<WeightEntry>,
    w1: Option<WeightEntry>,
    w2: Option<WeightEntry>,
    v: Option<WeightEntry>,
    substeps: Option<usize>,
    max_iterations: Option<usize>,
    seed: Option<String>,
    damping: Option<String>,
    continuation: Option<Vec<f64>>,
    tracking_continuation: Option<Vec<f64>>,
    qdot_rad: Option<Vec<f64>>,
    refine_substeps: Option<usize>,
    direct_iterations: Option<usize>,
}

/// A diagonal weight: a scalar multiple of I or the diagonal itself.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum WeightEntry {
    Scalar(f64),
    Diagonal(Vec<f64>),
}

impl WeightEntry {
    fn diagonal(&self, len: usize) -> Vec<f64> {
        match self {
            WeightEntry::Scalar(x) => vec![*x; len],
            WeightEntry::Diagonal(v) => v.clone(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PathEntry {
    kind: String,
    duration: Option<f64>,
    from: Option<Vec<f64>>,
    to: Option<Vec<f64>>,
    center: Option<Vec<f64>>,
    radius: Option<f64>,
    phase_deg: Option<f64>,
    rate_deg_per_s: Option<f64>,
    file: Option<String>,
    orientation_rpy_deg: Option<[f64; 3]>,
    turn_axis: Option<[f64; 3]>,
    turn_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InitialEntry {
    optimal: Option<bool>,
    polish: Option<bool>,
    home: Option<bool>,
    q_deg: Option<Vec<f64>>,
    q_rad: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RrokmEntry {
    objective: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LocalEntry {
    method: Option<String>,
    measure: Option<String>,
    gain: Option<f64>,
    damping: Option<f64>,
    omega0: Option<f64>,
    w0: Option<f64>,
    zeta: Option<f64>,
    weights: Option<Vec<f64>>,
    feedback: Option<f64>,
    substeps: Option<usize>,
}

fn vec3(v: &[f64], what: &str, task: Task) -> Result<Vector3<f64>> {
    crate::error::check_finite(what, v)?;
    match (v.len(), task) {
        (2, Task::Planar) => Ok(Vector3::new(v[0], v[1], 0.0)),
        (3, Task::Planar) => Err(Error::invalid(what, "a planar task takes 2 coordinates (x, y), got 3")),
        (3, _) => Ok(Vector3::new(v[0], v[1], v[2])),
        (k, _) => Err(Error::invalid(
            what,
            format!("expected {} coordinates, got {k}", if task == Task::Planar { 2 } else { 3 }),
        )),
    }
}

/// The rows `t, x, y[, z]` of a waypoint CSV (`planar`: `t, x, y` only; a first line that does
/// not start with a number is a header): the times and points, or what is wrong and on which line.
pub fn parse_waypoints(text: &str, planar: bool) -> std::result::Result<(Vec<f64>, Vec<Vector3<f64>>), String> {
    let (mut times, mut points) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if i == 0 && fields.first().is_some_and(|s| s.parse::<f64>().is_err()) {
            continue;
        }
        let v: std::result::Result<Vec<f64>, _> = fields.iter().map(|s| s.parse::<f64>()).collect();
        let v = v
            .ok()
            .filter(|v| v.iter().all(|x| x.is_finite()))
            .ok_or_else(|| format!("line {}: not finite numbers", i + 1))?;
        if planar && v.len() > 3 {
            return Err(format!("line {}: a planar task takes t, x, y", i + 1));
        }
        if v.len() < 3 || v.len() > 4 {
            return Err(format!("line {}: expected t, x, y[, z], got {} values", i + 1, v.len()));
        }
        times.push(v[0]);
        points.push(Vector3::new(v[1], v[2], v.get(3).copied().unwrap_or(0.0)));
    }
    Ok((times, points))
}

/// Loads a scenario: a built-in name or a TOML file.
pub fn load_scenario(spec: &str) -> Result<Scenario> {
    if let Some(s) = builtin_scenario(spec) {
        return Ok(s);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(Error::Scenario {
            name: spec.into(),
            reason: format!("not a built-in ({}) and no such file", builtin_scenario_names().join(", ")),
        });
    }
    let text = crate::input::read_input(path, "scenario")?;
    let bad = |reason: String| Error::Scenario { name: path.display().to_string(), reason };
    let file: ScenarioFile = toml::from_str(&text).map_err(|e| bad(crate::robot::one_line(&e.to_string())))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let rel = |p: &str| -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() || p.exists() { p.to_path_buf() } else { dir.join(p) }
    };
    let robot_spec = if crate::robot::builtin(&file.robot).is_some() {
        file.robot.clone()
    } else {
        rel(&file.robot).display().to_string()
    };
    let task = file.task.as_deref().map(Task::parse).transpose()?;
    let robot = load(&robot_spec, &LoadOptions { tip: file.tip.clone(), task })?;
    let deg = std::f64::consts::PI / 180.0;
    let initial = match &file.initial {
        None => Initial::Optimal,
        Some(i) => match (i.optimal, i.home, &i.q_deg, &i.q_rad) {
            (Some(true), None, None, None) => Initial::Optimal,
            (None, Some(true), None, None) => Initial::Given(
                robot.home.clone().ok_or_else(|| bad(format!("robot {} has no home configuration", robot.name)))?,
            ),
            (None, None, Some(q), None) => Initial::Given(
                q.iter()
                    .zip(&robot.joints)
                    .map(|(v, j)| if j.kind == crate::robot::JointKind::Revolute { v * deg } else { *v })
                    .chain(q.iter().skip(robot.dof()).copied())
                    .collect(),
            ),
            (None, None, None, Some(q)) => Initial::Given(q.clone()),
            _ if [&i.q_deg, &i.q_rad].into_iter().flatten().flatten().any(|x| !x.is_finite()) => {
                return Err(bad("[initial] q_deg/q_rad hold a value that is not a finite number".into()));
            }
            _ => return Err(bad("[initial] takes exactly one of optimal = true, home = true, q_deg, q_rad".into())),
        },
    };
    let initial = match (initial, file.initial.as_ref().and_then(|i| i.polish)) {
        (Initial::Given(q), Some(true)) => Initial::Near(q),
        (Initial::Optimal, Some(true)) => return Err(bad("[initial] polish = true needs a configuration".into())),
        (i, _) => i,
    };
    if let Initial::Given(q) | Initial::Near(q) = &initial {
        robot.check_q("[initial]", q)?;
    }
    let start_pose = match &initial {
        Initial::Given(q) | Initial::Near(q) => Some(forward(&robot, q).tool),
        Initial::Optimal => None,
    };
    let p = &file.path;
    let duration = p.duration.unwrap_or(1.0);
    if !(duration > 0.0 && duration <= crate::trajectory::MAX_DURATION) {
        return Err(bad(format!(
            "path.duration must be positive and at most {} s, got {duration}",
            crate::trajectory::MAX_DURATION
        )));
    }
    for (what, x) in [
        ("path.radius", p.radius),
        ("path.phase_deg", p.phase_deg),
        ("path.rate_deg_per_s", p.rate_deg_per_s),
        ("path.turn_deg", p.turn_deg),
    ] {
        if let Some(x) = x {
            finite(what, x)?;
        }
    }
    for (what, v) in [("path.orientation_rpy_deg", p.orientation_rpy_deg), ("path.turn_axis", p.turn_axis)] {
        if let Some(v) = v {
            crate::error::check_finite(what, &v)?;
        }
    }
    if p.turn_axis.is_some_and(|a| Vector3::from(a).norm() == 0.0) {
        return Err(bad("path.turn_axis is the zero vector: give the axis of the turn".into()));
    }
    let orientation = match (p.orientation_rpy_deg, &start_pose) {
        (Some(rpy), _) => crate::spatial::Frame::from_xyz_rpy([0.0; 3], rpy.map(|a| a * deg)).rot,
        (None, Some(f)) => f.rot,
        (None, None) if robot.task == Task::Pose => {
            return Err(bad("a pose task needs path.orientation_rpy_deg or a given [initial] configuration".into()));
        }
        (None, None) => Matrix3::identity(),
    };
    let orient = match (p.turn_axis, p.turn_deg) {
        (Some(axis), Some(angle)) => TaskPath::turn(orientation, Vector3::from(axis), angle * deg),
        (None, None) => OrientationPath::Fixed(orientation),
        _ => return Err(bad("path.turn_axis and path.turn_deg go together".into())),
    };
    let need = |v: &Option<Vec<f64>>, what: &str| -> Result<Vector3<f64>> {
        match v {
            Some(v) => vec3(v, &format!("path.{what}"), robot.task),
            None => Err(bad(format!("path.{what} is missing"))),
        }
    };
    let position = match p.kind.as_str() {
        "line" => {
            let from = match (&p.from, &start_pose) {
                (Some(v), _) => vec3(v, "path.from", robot.task)?,
                (None, Some(f)) => f.pos,
                (None, None) => return Err(bad("path.from is missing (or give an [initial] configuration)".into())),
            };
            TaskPath {
                position: crate::trajectory::PositionPath::Line { from, to: need(&p.to, "to")? },
                orientation: orient,
                duration,
            }
        }
        "circle" => {
            let center = need(&p.center, "center")?;
            let radius = p.radius.ok_or_else(|| bad("path.radius is missing".into()))?;
            if radius <= 0.0 {
                return Err(bad(format!("path.radius must be positive, got {radius}")));
            }
            TaskPath {
                position: crate::trajectory::PositionPath::Circle {
                    center,
                    radius,
                    phase: p.phase_deg.unwrap_or(0.0) * deg,
                    rate: p.rate_deg_per_s.unwrap_or(360.0 / duration) * deg,
                },
                orientation: orient,
                duration,
            }
        }
        "waypoints" => {
            let f = rel(p.file.as_deref().ok_or_else(|| bad("path.file is missing".into()))?);
            let text = crate::input::read_input(&f, "path.file")?;
            let (times, points) = parse_waypoints(&text, robot.task == Task::Planar)
                .map_err(|reason| bad(format!("{}: {reason}", f.display())))?;
            let tp = TaskPath::waypoints(times, points, orient)?;
            if p.duration.is_some() && (tp.duration - duration).abs() > 1e-12 {
                return Err(bad("path.duration does not match the last waypoint time".into()));
            }
            tp
        }
        k => return Err(bad(format!("path.kind `{k}` is not line, circle or waypoints"))),
    };
    let samples = file.samples.unwrap_or(if file.method.as_deref() == Some("rrodm") { 31 } else { 101 });
    let method = match file.method.as_deref().unwrap_or("rrokm") {
        "rrokm" => Method::Rrokm(RrokmOptions {
            objective: file
                .rrokm
                .as_ref()
                .and_then(|r| r.objective.as_deref())
                .map(Measure::parse)
                .transpose()?
                .unwrap_or(Measure::M3),
            ..Default::default()
        }),
        "local" => {
            let l = file.local.as_ref().ok_or_else(|| bad("method = \"local\" needs a [local] table".into()))?;
            Method::Local(local_options(l, robot.dof())?)
        }
        "rrodm" => {
            let r = file.rrodm.as_ref().ok_or_else(|| bad("method = \"rrodm\" needs an [rrodm] table".into()))?;
            let (n, m) = (robot.dof(), robot.task_dim());
            let need = |w: &Option<WeightEntry>, what: &str, len: usize| -> Result<Vec<f64>> {
                w.as_ref().map(|w| w.diagonal(len)).ok_or_else(|| bad(format!("[rrodm] {what} is missing")))
            };
            let weights = Weights {
                q: r.q.as_ref().map_or(vec![0.0; n * (n + 1) / 2], |w| w.diagonal(n * (n + 1) / 2)),
                r: need(&r.r, "r", n)?,
                s: need(&r.s, "s", m)?,
                w1: need(&r.w1, "w1", m)?,
                w2: need(&r.w2, "w2", m)?,
                v: r.v.as_ref().map_or(vec![0.0; n], |w| w.diagonal(n)),
            };
            weights.check(n, m)?;
            // The direct method builds the guess from the kinematic motion's torques, so the
            // smooth pseudoinverse motion is the default (RROKM's can fold, and costs an SQP
            // per sample).
            let seed = match r.seed.as_deref().unwrap_or("pinv") {
                "rrokm" => SeedKind::Rrokm,
                "pinv" => SeedKind::Pinv,
                x => return Err(bad(format!("[rrodm] seed `{x}` is not rrokm or pinv"))),
            };
            let damping = match r.damping.as_deref().unwrap_or("natural") {
                "natural" => Damping::Natural,
                "residual" => Damping::Residual,
                x => return Err(bad(format!("[rrodm] damping `{x}` is not natural or residual"))),
            };
            for (what, v) in [("continuation", &r.continuation), ("tracking_continuation", &r.tracking_continuation)] {
                if let Some(x) = v.iter().flatten().find(|x| !(x.is_finite() && **x > 0.0)) {
                    return Err(bad(format!("[rrodm] {what}: {x} is not a positive multiplier")));
                }
            }
            let substeps = r.substeps.unwrap_or(10);
            for (what, v, least) in [("substeps", Some(substeps), 1), ("refine_substeps", r.refine_substeps, 0)] {
                if let Some(v) = v
                    && !(least..=MAX_SUBSTEPS).contains(&v)
                {
                    return Err(bad(format!(
                        "[rrodm] {what} = {v}: need {least} to {MAX_SUBSTEPS} RK4 steps per segment"
                    )));
                }
            }
            for (what, v, most) in
                [("max_iterations", r.max_iterations, 10_000), ("direct_iterations", r.direct_iterations, 1_000_000)]
            {
                if let Some(v) = v
                    && v > most
                {
                    return Err(bad(format!("[rrodm] {what} = {v}: at most {most}")));
                }
            }
            if let Some(v) = &r.qdot_rad {
                if v.len() != n {
                    return Err(bad(format!("[rrodm] qdot_rad has {} values for {n} joints", v.len())));
                }
                crate::error::check_finite("[rrodm] qdot_rad", v)?;
            }
            Method::Rrodm(RrodmOptions {
                weights,
                segments: samples.saturating_sub(1), // at least 2: checked by with_samples below
                shooting: ShootingOptions {
                    substeps,
                    max_iterations: r.max_iterations.unwrap_or(60),
                    damping,
                    ..Default::default()
                },
                seed,
                continuation: r.continuation.clone().unwrap_or_else(|| vec![0.01, 0.003, 0.001]),
                tracking_continuation: r.tracking_continuation.clone().unwrap_or_else(|| vec![10.0, 100.0]),
                initial_velocity: r.qdot_rad.clone(),
                refine_substeps: r.refine_substeps.unwrap_or(0),
                escape_saddles: true,
                descent: crate::resolve::direct::DescentOptions {
                    max_iterations: r.direct_iterations.unwrap_or(1000),
                    ..Default::default()
                },
            })
        }
        m => return Err(bad(format!("method `{m}` is not rrokm, local or rrodm"))),
    };
    Scenario {
        name: file
            .name
            .unwrap_or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
        robot,
        path: position,
        samples: 2,
        initial,
        method,
    }
    .with_samples(samples)
}

/// The [local] table, every number checked where it is read.
fn local_options(l: &LocalEntry, n: usize) -> Result<LocalOptions> {
    let check = |what: &str, v: Option<f64>, ok: &dyn Fn(f64) -> bool, allowed: &str| -> Result<()> {
        match v {
            Some(x) if !ok(x) => {
                Err(Error::bad_number(format!("[local] {what}"), x, format!("{}: {allowed}", crate::error::show(x))))
            }
            _ => Ok(()),
        }
    };
    let bounded = |x: f64| x.is_finite() && x.abs() <= 1e6;
    check("gain", l.gain, &bounded, "need a finite gain, |k| ≤ 1e6")?;
    check("damping", l.damping, &|x| bounded(x) && x >= 0.0, "need 0 ≤ λ ≤ 1e6")?;
    check("omega0", l.omega0, &|x| bounded(x) && x > 0.0, "need 0 < ω₀ ≤ 1e6")?;
    check("w0", l.w0, &|x| bounded(x) && x > 0.0, "need 0 < w₀ ≤ 1e6")?;
    check("zeta", l.zeta, &|x| bounded(x) && x >= 0.0, "need 0 ≤ ζ ≤ 1e6")?;
    check("feedback", l.feedback, &|x| bounded(x) && x >= 0.0, "need a feedback gain 0 ≤ K ≤ 1e6 (1/s)")?;
    if let Some(k) = l.substeps
        && !(1..=MAX_SUBSTEPS).contains(&k)
    {
        return Err(Error::invalid("[local] substeps", format!("{k}: need 1 to {MAX_SUBSTEPS} steps per sample")));
    }
    if let Some(w) = &l.weights {
        if w.len() != n {
            return Err(Error::invalid("[local] weights", format!("{} values for {n} joints", w.len())));
        }
        if let Some(x) = w.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(Error::bad_number(
                "[local] weights",
                *x,
                format!("{x}: every weight must be positive and finite"),
            ));
        }
    }
    let name = l.method.as_deref().unwrap_or("pinv");
    let mut m = LocalMethod::by_name(name)?;
    let measure = l.measure.as_deref().map(Measure::parse).transpose()?;
    match &mut m {
        LocalMethod::GradientProjection { measure: mm, gain }
        | LocalMethod::DubeyEulerBabcock { measure: mm, gain } => {
            if let Some(x) = measure {
                *mm = x;
            }
            if let Some(g) = l.gain {
                *gain = g;
            }
        }
        LocalMethod::Dls { damping } => {
            if let Some(d) = l.damping {
                *damping = d;
            }
        }
        LocalMethod::NakamuraHanafusa { omega0, w0 } => {
            if let Some(x) = l.omega0 {
                *omega0 = x;
            }
            if let Some(x) = l.w0 {
                *w0 = x;
            }
        }
        LocalMethod::KelmarKhosla { omega0, zeta } => {
            if let Some(x) = l.omega0 {
                *omega0 = x;
            }
            if let Some(x) = l.zeta {
                *zeta = x;
            }
        }
        LocalMethod::ChanLawrence { omega0 } => {
            if let Some(x) = l.omega0 {
                *omega0 = x;
            }
        }
        LocalMethod::WeightedPinv(w) => {
            if let Some(d) = &l.weights {
                *w = Weighting::Diagonal(d.clone());
            }
        }
        LocalMethod::Pinv => {}
    }
    Ok(LocalOptions { method: m, feedback: l.feedback.unwrap_or(50.0), substeps: l.substeps.unwrap_or(10) })
}
