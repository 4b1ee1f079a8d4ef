//! `dexplore sweep` and `dexplore merge`: the weight grid, streamed to `points.csv`, resumable,
//! shardable; the Pareto front in `pareto.csv` with plots and a JSON summary.

use crate::batch::rollout::RolloutScorer;
use crate::error::{Error, Result};
use crate::explore::sweep::{Grid, pareto_front, shard_plan, solve_point};
use crate::report::plot::scatter;
use crate::report::{fmt_number, write_json, write_text};
use crate::resolve::rrodm::{RrodmOptions, RrodmProblem};
use crate::scenario::{Initial, Method, Scenario};
use nalgebra::DVector;
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

/// The objectives of a row, all minimized for the Pareto front.
pub const FRONT: [&str; 3] = ["track_rms", "torque_sq", "cond_m_mean"];

/// What `dexplore sweep` was asked for.
pub struct SweepConfig {
    /// The RRODM scenario whose weights are scaled.
    pub scenario: Scenario,
    /// The grid.
    pub grid: Grid,
    /// This shard i of N.
    pub shard: (usize, usize),
    /// Continue a killed sweep in the same folder.
    pub resume: bool,
    /// Continue from solved neighbours (else every point from its seeds).
    pub continuation: bool,
    /// Seed Newton with GPU rollouts where no neighbour solution helps.
    pub gpu_seeds: bool,
}

/// The identity of a sweep, written to `sweep.json`: a folder holds one sweep.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepIdentity {
    /// Scenario name.
    pub scenario: String,
    /// The grid.
    pub grid: Grid,
    /// Continuation from neighbours.
    pub continuation: bool,
    /// GPU seeds.
    pub gpu_seeds: bool,
    /// Shard i.
    pub shard: usize,
    /// Of N shards.
    pub shards: usize,
}

fn header(grid: &Grid) -> Vec<String> {
    let mut h: Vec<String> = ["w_q", "w_r", "w_s", "w_w1", "w_w2"].map(String::from).to_vec();
    h.extend(grid.dims.iter().filter(|d| d.entry.is_some()).map(|d| d.column()));
    h.extend(COLUMNS.map(String::from));
    h
}

/// One row of `points.csv` (and `pareto.csv`): a grid point's weights and what its solve gave,
/// read and written by this type only.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint {
    /// The point's id in the grid.
    pub id: usize,
    /// Multipliers of the whole Q, R, S, W₁, W₂.
    pub multipliers: [f64; 5],
    /// Multipliers of single entries, in the grid's column order (`w_r3`, …).
    pub entries: Vec<f64>,
    /// Whether RRODM converged.
    pub converged: bool,
    /// Newton iterations (0 where it did not converge).
    pub iterations: usize,
    /// Wall time of the point's solve, every attempt included (s).
    pub seconds: f64,
    /// The motion's figures of merit (NaN where it did not converge).
    pub track_rms: f64,
    /// ‖e(t_f)‖ (m).
    pub final_error: f64,
    /// ∫τᵀτ dt.
    pub torque_sq: f64,
    /// ∫μ dt with Q = I.
    pub dci_int: f64,
    /// Mean cond(M).
    pub cond_m_mean: f64,
    /// Max cond(M).
    pub cond_m_max: f64,
    /// P with the point's weights.
    pub objective: f64,
    /// The guess the solution came from ("none" where it did not converge).
    pub guess: String,
    /// The certificate in words ("local minimum", "conjugate point at …"; "none").
    pub certificate: String,
}

/// The `certificate` of a row whose second variation has no conjugate point.
const CERTIFIED: &str = "local minimum";

/// The fixed columns after the multipliers.
const COLUMNS: [&str; 13] = [
    "converged",
    "iterations",
    "seconds",
    "track_rms",
    "final_error",
    "torque_sq",
    "dci_int",
    "cond_m_mean",
    "cond_m_max",
    "id",
    "objective",
    "guess",
    "certificate",
];

impl SweepPoint {
    /// A certified local minimum: the points the front is made of (a saddle of the necessary
    /// conditions is not an optimal trade-off, whatever its objectives).
    pub fn certified(&self) -> bool {
        self.converged && self.certificate == CERTIFIED
    }

    /// The [`FRONT`] objectives of a certified minimum; NaN for any other point.
    pub fn objectives(&self) -> [f64; 3] {
        if self.certified() { [self.track_rms, self.torque_sq, self.cond_m_mean] } else { [f64::NAN; 3] }
    }

    /// The row's fields as written, in the order of the file's header.
    pub fn fields(&self) -> Vec<String> {
        let mut f: Vec<String> = self.multipliers.iter().chain(&self.entries).map(|x| fmt_number(*x)).collect();
        f.extend([self.converged.to_string(), self.iterations.to_string(), fmt_number(self.seconds)]);
        f.extend(
            [self.track_rms, self.final_error, self.torque_sq, self.dci_int, self.cond_m_mean, self.cond_m_max]
                .iter()
                .map(|x| fmt_number(*x)),
        );
        f.extend([self.id.to_string(), fmt_number(self.objective), self.guess.clone(), self.certificate.clone()]);
        f
    }

    /// The row as written, with its newline.
    pub fn line(&self) -> String {
        self.fields().join(",") + "\n"
    }

    /// A row of a file whose header is `head`; the error names the line and the column.
    fn parse(head: &[String], line: &str, at: &str) -> Result<Self> {
        let fields: Vec<&str> = line.split(',').collect();
        let bad = |what: String| Error::invalid(at.to_string(), what);
        if fields.len() != head.len() || head.len() < 5 + COLUMNS.len() {
            return Err(bad(format!("{} fields for {} columns", fields.len(), head.len())));
        }
        let entries = head.len() - 5 - COLUMNS.len();
        let num = |i: usize| -> Result<f64> {
            fields[i].parse().map_err(|_| bad(format!("column {} is `{}`, not a number", head[i], fields[i])))
        };
        let int = |i: usize| -> Result<usize> {
            fields[i].parse().map_err(|_| bad(format!("column {} is `{}`, not a count", head[i], fields[i])))
        };
        let c = 5 + entries;
        let converged = match fields[c] {
            "true" => true,
            "false" => false,
            x => return Err(bad(format!("column converged is `{x}`"))),
        };
        Ok(Self {
            multipliers: [num(0)?, num(1)?, num(2)?, num(3)?, num(4)?],
            entries: (5..c).map(num).collect::<Result<_>>()?,
            converged,
            iterations: int(c + 1)?,
            seconds: num(c + 2)?,
            track_rms: num(c + 3)?,
            final_error: num(c + 4)?,
            torque_sq: num(c + 5)?,
            dci_int: num(c + 6)?,
            cond_m_mean: num(c + 7)?,
            cond_m_max: num(c + 8)?,
            id: int(c + 9)?,
            objective: num(c + 10)?,
            guess: fields[c + 11].to_string(),
            certificate: fields[c + 12].to_string(),
        })
    }
}

/// Reads the complete rows of a points.csv or pareto.csv (a line without its newline is dropped:
/// it was cut by a kill): the header and the points.
pub fn read_points(path: &Path) -> Result<(Vec<String>, Vec<SweepPoint>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines: Vec<&str> = text.split_inclusive('\n').filter(|l| l.ends_with('\n')).map(|l| l.trim_end()).collect();
    if lines.is_empty() {
        return Err(Error::invalid(path.display().to_string(), "no header"));
    }
    let head: Vec<String> = lines.remove(0).split(',').map(String::from).collect();
    let points = lines
        .into_iter()
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| SweepPoint::parse(&head, l, &format!("{} line {}", path.display(), i + 2)))
        .collect::<Result<_>>()?;
    Ok((head, points))
}

fn objectives(rows: &[SweepPoint]) -> Vec<Vec<f64>> {
    rows.iter().map(|r| r.objectives().to_vec()).collect()
}

/// A sweep's (or a merge's) `summary.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SweepSummary {
    /// What was swept.
    pub sweep: SweepIdentity,
    /// Rows of points.csv.
    pub points: usize,
    /// Points where RRODM converged.
    pub converged: usize,
    /// Converged points certified a local minimum (the Jacobi test).
    pub certified: usize,
    /// Converged points with a conjugate point (stationary, not minima).
    pub not_certified: usize,
    /// Points on the Pareto front (certified minima only).
    pub front: usize,
    /// The point with every multiplier 1 (the scenario's own weights), if the grid holds it.
    pub thesis_point: Option<usize>,
    /// Whether that point is on the front.
    pub thesis_on_front: Option<bool>,
    /// Its objectives ([`FRONT`]; NaN, written null, where it is not a certified minimum).
    #[serde(deserialize_with = "crate::report::nullable::option_vec")]
    pub thesis_objectives: Option<Vec<f64>>,
    /// Wall time of the run, or the points' summed solve time for a merged or resumed sweep (s).
    pub seconds: f64,
    /// `points / seconds`.
    pub points_per_second: f64,
}

/// Writes pareto.csv, the front's plots and summary.json for a folder's points.csv.
fn finish(dir: &Path, grid: &Grid, identity: &SweepIdentity, elapsed: f64) -> Result<SweepSummary> {
    let (head, rows) = read_points(&dir.join("points.csv"))?;
    let objs = objectives(&rows);
    let front = pareto_front(&objs);
    let mut text = head.join(",") + "\n";
    for &i in &front {
        text += &rows[i].line();
    }
    write_text(&dir.join("pareto.csv"), &text)?;
    // The thesis's own weights: every multiplier 1.
    let thesis = (0..grid.len()).find(|&p| {
        let (w, e) = grid.multipliers(p);
        w.iter().all(|x| (x - 1.0).abs() < 1e-12) && e.iter().all(|x| (x.2 - 1.0).abs() < 1e-12)
    });
    let thesis_row = thesis.and_then(|id| rows.iter().position(|r| r.id == id));
    let labels = ["tracking RMS (m)", "∫τᵀτ dt (N²·m²·s)", "mean cond(M)"];
    for (a, b, c) in [(0, 1, 2), (0, 2, 1), (1, 2, 0)] {
        let pts: Vec<(f64, f64, f64)> = front.iter().map(|&i| (objs[i][a], objs[i][b], objs[i][c])).collect();
        let marks: Vec<(String, f64, f64)> = thesis_row
            .filter(|&i| objs[i].iter().all(|x| x.is_finite()))
            .map(|i| ("thesis weights".to_string(), objs[i][a], objs[i][b]))
            .into_iter()
            .collect();
        scatter(
            &dir.join(format!("pareto_{}_{}.png", FRONT[a], FRONT[b])),
            &format!("{}: Pareto front, {} vs {}", identity.scenario, FRONT[a], FRONT[b]),
            labels[a],
            labels[b],
            &pts,
            labels[c],
            &marks,
            (true, true),
        )?;
    }
    let converged = rows.iter().filter(|r| r.converged).count();
    let certified = objs.iter().filter(|o| o[0].is_finite()).count();
    // A merged (or resumed) sweep has no wall clock of its own: report the points' summed solve
    // time.
    let elapsed = if elapsed > 0.0 { elapsed } else { rows.iter().map(|r| r.seconds).filter(|s| s.is_finite()).sum() };
    let thesis_on_front = thesis_row.map(|i| front.contains(&i));
    let summary = SweepSummary {
        sweep: identity.clone(),
        points: rows.len(),
        converged,
        certified,
        not_certified: converged - certified,
        front: front.len(),
        thesis_point: thesis,
        thesis_on_front,
        thesis_objectives: thesis_row.map(|i| objs[i].clone()),
        seconds: elapsed,
        points_per_second: rows.len() as f64 / elapsed.max(1e-9),
    };
    write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

fn nodes_path(dir: &Path, id: usize) -> PathBuf {
    dir.join("nodes").join(format!("{id}.json"))
}

fn save_nodes(dir: &Path, id: usize, nodes: &[DVector<f64>]) -> Result<()> {
    let p = nodes_path(dir, id);
    let v: Vec<Vec<f64>> = nodes.iter().map(|z| z.as_slice().to_vec()).collect();
    let tmp = p.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string(&v).map_err(|e| Error::invalid("nodes", e.to_string()))?)
        .map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, &p).map_err(|e| Error::io(&p, e))
}

fn load_nodes(dir: &Path, id: usize) -> Option<Vec<DVector<f64>>> {
    let text = std::fs::read_to_string(nodes_path(dir, id)).ok()?;
    let v: Vec<Vec<f64>> = serde_json::from_str(&text).ok()?;
    Some(v.into_iter().map(DVector::from_vec).collect())
}

/// A checked sweep request ([`check_sweep`]).
pub struct SweepPlan<'a> {
    /// The scenario's RRODM options, whose weights the grid scales.
    pub base: &'a RrodmOptions,
    /// The given initial configuration.
    pub q0: &'a [f64],
    /// The number of points each shard owns.
    pub owned: Vec<usize>,
}

/// The plan of a sweep, after checking the request without solving anything:
/// an RRODM scenario with a given initial configuration, valid weights at every grid point, and
/// a shard i/N with 0 ≤ i < N where every shard owns a point (N at most the number of values of
/// the grid's first dimension, by which points are dealt out).
pub fn check_sweep(cfg: &SweepConfig) -> Result<SweepPlan<'_>> {
    let s = &cfg.scenario;
    let Method::Rrodm(base) = &s.method else {
        return Err(Error::Scenario { name: s.name.clone(), reason: "a sweep needs an RRODM scenario".into() });
    };
    let Initial::Given(q0) = &s.initial else {
        return Err(Error::Scenario {
            name: s.name.clone(),
            reason: "a sweep needs a given initial configuration".into(),
        });
    };
    let (shard, shards) = cfg.shard;
    if shards == 0 || shard >= shards {
        return Err(Error::invalid("--shard", format!("{shard}/{shards}: need 0 ≤ i < N")));
    }
    let grid = &cfg.grid;
    let first = grid.dims.first().map_or(1, |d| d.values.len());
    if shards > first {
        return Err(Error::invalid(
            "--shard",
            format!(
                "{shard}/{shards}: points are dealt to shards by the grid's first dimension, which has {first} \
                 value(s): use at most {first} shards, or put a longer dimension first"
            ),
        ));
    }
    for p in 0..grid.len() {
        grid.weights(&base.weights, p)?.check(s.robot.dof(), s.robot.task_dim())?;
    }
    let mut owned = vec![0; shards];
    for p in 0..grid.len() {
        owned[grid.owner(p, shards)] += 1;
    }
    Ok(SweepPlan { base, q0, owned })
}

/// Runs (or resumes) a sweep into `out`.
pub fn sweep(cfg: &SweepConfig, scorer: Option<&dyn RolloutScorer>, out: &Path) -> Result<SweepSummary> {
    let SweepPlan { base, q0, .. } = check_sweep(cfg)?;
    let s = &cfg.scenario;
    let (shard, shards) = cfg.shard;
    let grid = &cfg.grid;
    let identity = SweepIdentity {
        scenario: s.name.clone(),
        grid: grid.clone(),
        continuation: cfg.continuation,
        gpu_seeds: cfg.gpu_seeds,
        shard,
        shards,
    };
    let id_path = out.join("sweep.json");
    let points = out.join("points.csv");
    if out.exists() {
        let held: Option<SweepIdentity> =
            std::fs::read_to_string(&id_path).ok().and_then(|t| serde_json::from_str(&t).ok());
        match held {
            Some(h) if h != identity => {
                return Err(Error::invalid(
                    "--out",
                    format!(
                        "{} holds another sweep (scenario {}, {} points, shard {}/{})",
                        out.display(),
                        h.scenario,
                        h.grid.len(),
                        h.shard,
                        h.shards
                    ),
                ));
            }
            Some(_) if !cfg.resume => {
                return Err(Error::invalid(
                    "--out",
                    format!("{} holds this sweep already: add --resume to continue it", out.display()),
                ));
            }
            None if std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false) => {
                return Err(Error::invalid("--out", format!("{} is not empty and holds no sweep", out.display())));
            }
            _ => {}
        }
    }
    // sweep.json first (atomically), so that a folder killed at any later moment is one --resume
    // recognizes; the points.csv header and any cut-row repair are atomic too.
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    if !id_path.exists() {
        crate::report::mark_output(out, "sweep")?;
        write_json(&id_path, &identity)?;
    }
    std::fs::create_dir_all(out.join("nodes")).map_err(|e| Error::io(out, e))?;
    let head = header(grid);
    // Completed rows (after a kill: drop a cut last line).
    let mut done: HashMap<usize, bool> = HashMap::new();
    if points.exists() {
        let (h, rows) = read_points(&points)?;
        if h != head {
            return Err(Error::invalid("--out", "points.csv has another header".to_string()));
        }
        for r in &rows {
            done.insert(r.id, r.converged);
        }
        let text = std::fs::read_to_string(&points).map_err(|e| Error::io(&points, e))?;
        let keep = text.rfind('\n').map_or(0, |i| i + 1);
        if keep < text.len() {
            write_text(&points, &text[..keep])?;
        }
    } else {
        write_text(&points, &(head.join(",") + "\n"))?;
    }
    crate::report::note_on_signal(format!(
        "{} keeps the points finished so far: the same command with --resume continues it",
        out.display()
    ));
    let resumed = !done.is_empty();
    let file = std::fs::OpenOptions::new().append(true).open(&points).map_err(|e| Error::io(&points, e))?;
    let (owned, levels) = shard_plan(grid, shard, shards);
    let qd0 = base.initial_velocity.clone().unwrap_or_else(|| vec![0.0; q0.len()]);
    let start = Instant::now();
    let bar = crate::util::progress(owned.len() as u64, &format!("sweep {} ({}/{})", s.name, shard, shards));
    bar.inc(owned.iter().filter(|p| done.contains_key(p)).count() as u64);
    // Level by level from the root: a point's parent is solved in an earlier level, so the
    // points of one level run in parallel and the result does not depend on the order.
    let mut solved: HashMap<usize, Vec<DVector<f64>>> = HashMap::new();
    let file = Mutex::new(file);
    for level in &levels {
        // Per point: its id and solved nodes (None where it did not converge).
        type Solved = Option<(usize, Vec<DVector<f64>>)>;
        let results: Vec<Result<Solved>> = level
            .par_iter()
            .map(|&p| {
                let is_owned = grid.owner(p, shards) == shard;
                if let Some(nodes) = load_nodes(out, p) {
                    if !is_owned || done.contains_key(&p) {
                        return Ok(Some((p, nodes)));
                    }
                } else if is_owned && done.contains_key(&p) {
                    return Ok(None); // a point that did not converge
                }
                let t = Instant::now();
                let mut opts = base.clone();
                opts.weights = grid.weights(&base.weights, p)?;
                // The nearest solved ancestor, for continuation where the default solve fails.
                let mut neighbour = None;
                let mut a = if cfg.continuation { grid.parent(p) } else { None };
                while let Some(x) = a {
                    if let Some(n) = solved.get(&x) {
                        neighbour = Some((grid.weights(&base.weights, x)?, n.as_slice(), x));
                        break;
                    }
                    a = grid.parent(x);
                }
                let problem = RrodmProblem::new(&s.robot, &s.path, opts.weights.clone(), q0, &qd0);
                let seeding = if cfg.gpu_seeds { scorer } else { None };
                let mut run = solve_point(&problem, &opts, seeding, neighbour.as_ref().map(|(w, n, x)| (w, *n, *x)));
                let seconds = t.elapsed().as_secs_f64();
                let (whole, entries) = grid.multipliers(p);
                let mut point = SweepPoint {
                    id: p,
                    multipliers: [whole[0], whole[1], whole[2], whole[3], whole[4]],
                    entries: entries.iter().map(|e| e.2).collect(),
                    converged: false,
                    iterations: 0,
                    seconds,
                    track_rms: f64::NAN,
                    final_error: f64::NAN,
                    torque_sq: f64::NAN,
                    dci_int: f64::NAN,
                    cond_m_mean: f64::NAN,
                    cond_m_max: f64::NAN,
                    objective: f64::NAN,
                    guess: "none".into(),
                    certificate: "none".into(),
                };
                let mut nodes = None;
                if let Ok(r) = &mut run {
                    save_nodes(out, p, &r.solution.nodes)?;
                    // Continue from what a resumed run would read back, so both agree to the bit.
                    nodes = Some(load_nodes(out, p).unwrap_or_else(|| r.solution.nodes.clone()));
                    let problem = RrodmProblem::new(&s.robot, &s.path, opts.weights.clone(), q0, &qd0);
                    let m = problem.metrics(&problem.samples(&r.solution.trajectory)?);
                    let certificate = r.certify(&problem)?;
                    point = SweepPoint {
                        converged: true,
                        iterations: r.total_iterations,
                        track_rms: m.track_rms,
                        final_error: m.final_error,
                        torque_sq: m.torque_sq,
                        dci_int: m.dci_int,
                        cond_m_mean: m.cond_m_mean,
                        cond_m_max: m.cond_m_max,
                        objective: m.objective,
                        guess: r.guess.replace(',', ";"),
                        certificate: certificate.describe(),
                        ..point
                    };
                }
                if is_owned {
                    // One write per row, then flush: a row is complete or absent.
                    let mut f = file.lock().map_err(|_| Error::invalid("points.csv", "writer poisoned"))?;
                    f.write_all(point.line().as_bytes()).map_err(|e| Error::io(&points, e))?;
                    f.flush().map_err(|e| Error::io(&points, e))?;
                    f.sync_data().map_err(|e| Error::io(&points, e))?;
                    bar.inc(1);
                }
                Ok(nodes.map(|n| (p, n)))
            })
            .collect();
        for r in results {
            if let Some((p, n)) = r? {
                solved.insert(p, n);
            }
        }
    }
    bar.finish_and_clear();
    // A resumed sweep's wall clock covers only what this run solved: report the points' summed
    // solve time, as a merge does (a finished sweep resumed solves nothing in 0.4 ms).
    finish(out, grid, &identity, if resumed { 0.0 } else { start.elapsed().as_secs_f64() })
}

/// `dexplore merge`: joins shard folders into one sweep equal to the unsharded run.
pub fn merge(out: &crate::report::Output, shards: &[PathBuf]) -> Result<SweepSummary> {
    if shards.is_empty() {
        return Err(Error::invalid("merge", "no shard folders given"));
    }
    let mut identity: Option<SweepIdentity> = None;
    let mut head: Option<Vec<String>> = None;
    let mut rows: BTreeMap<usize, SweepPoint> = BTreeMap::new();
    let mut seen = vec![false; shards.len()];
    for d in shards {
        let text = std::fs::read_to_string(d.join("sweep.json")).map_err(|e| Error::io(d.join("sweep.json"), e))?;
        let id: SweepIdentity =
            serde_json::from_str(&text).map_err(|e| Error::invalid(d.display().to_string(), e.to_string()))?;
        if let Some(first) = &identity
            && (first.scenario.clone(), first.grid.clone(), first.continuation, first.gpu_seeds, first.shards)
                != (id.scenario.clone(), id.grid.clone(), id.continuation, id.gpu_seeds, id.shards)
        {
            return Err(Error::invalid("merge", format!("{} is a shard of another sweep", d.display())));
        }
        if id.shard >= seen.len().max(id.shards) || seen.get(id.shard).copied().unwrap_or(false) {
            return Err(Error::invalid(
                "merge",
                format!("{}: shard {}/{} given twice or out of range", d.display(), id.shard, id.shards),
            ));
        }
        if let Some(s) = seen.get_mut(id.shard) {
            *s = true;
        }
        let (h, r) = read_points(&d.join("points.csv"))?;
        if head.as_ref().is_some_and(|x| *x != h) {
            return Err(Error::invalid("merge", format!("{}: another header", d.display())));
        }
        head = Some(h);
        let owns = (0..id.grid.len()).filter(|&p| id.grid.owner(p, id.shards) == id.shard).count();
        if r.len() < owns {
            return Err(Error::invalid(
                "merge",
                format!(
                    "{} (shard {}/{}) holds {} of its {} points: finish it first (the same sweep command with --resume)",
                    d.display(),
                    id.shard,
                    id.shards,
                    r.len(),
                    owns
                ),
            ));
        }
        for row in r {
            let pid = row.id;
            if rows.insert(pid, row).is_some() {
                return Err(Error::invalid("merge", format!("point {pid} appears in two shards")));
            }
        }
        identity = Some(id);
    }
    let mut identity = identity.expect("one shard");
    if shards.len() != identity.shards {
        return Err(Error::invalid("merge", format!("{} of {} shards given", shards.len(), identity.shards)));
    }
    if rows.len() != identity.grid.len() {
        return Err(Error::invalid(
            "merge",
            format!("{} of {} points present: finish (or --resume) the shards first", rows.len(), identity.grid.len()),
        ));
    }
    identity.shard = 0;
    identity.shards = 1;
    let head = head.expect("header");
    let out = crate::report::Output { inputs: shards.to_vec(), ..out.clone() };
    let dir = crate::report::StagedDir::new(&out, "merge")?;
    let mut text = head.join(",") + "\n";
    for r in rows.values() {
        text += &r.line();
    }
    std::fs::write(dir.path().join("points.csv"), text).map_err(|e| Error::io(dir.path(), e))?;
    write_json(&dir.path().join("sweep.json"), &identity)?;
    let grid = identity.grid.clone();
    let summary = finish(dir.path(), &grid, &identity, 0.0)?;
    dir.commit()?;
    Ok(summary)
}
