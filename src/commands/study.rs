//! `dexplore seeding-study`: the benefit of GPU seeds for RRODM, measured on a fixed set of
//! REDIESTRO problems (lines from home to home + d, d uniform in a 0.3 m ball, orientation fixed).

use crate::batch::{CpuEvaluator, Evaluator};
use crate::error::Result;
use crate::explore::rollout::RolloutScorer;
use crate::explore::seed::RrodmSeedOptions;
use crate::kinematics::forward;
use crate::report::plot::scatter;
use crate::report::{CsvWriter, Output, StagedDir, write_json};
use crate::scenario::{Initial, Scenario, builtin_scenario};
use crate::trajectory::TaskPath;
use crate::util::SplitMix64;
use nalgebra::Vector3;
use serde_json::json;
use std::time::Instant;

/// One problem of the study.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyProblem {
    /// Index.
    pub id: usize,
    /// End point of the line (m).
    pub target: [f64; 3],
}

/// The problem set: `count` REDIESTRO lines that RROKM can follow, drawn with `seed`.
pub fn study_problems(count: usize, seed: u64) -> Result<Vec<StudyProblem>> {
    let base = builtin_scenario("rediestro-rrodm").expect("built-in");
    let Initial::Given(home) = &base.initial else { unreachable!() };
    let c = forward(&base.robot, home);
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::new();
    let opts = crate::resolve::rrokm::RrokmOptions::default();
    let times: Vec<f64> = (0..=30).map(|k| k as f64 / 30.0).collect();
    while out.len() < count {
        // Uniform in the ball: direction uniform on the sphere, radius ∝ U^(1/3).
        let d = loop {
            let v = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            if v.norm() <= 1.0 && v.norm() > 1e-3 {
                break v;
            }
        };
        let target = c.tool.pos + d * 0.3;
        let path = TaskPath::line(c.tool.pos, target, c.tool.rot, 1.0);
        let ok = crate::resolve::rrokm::solve_sample(&base.robot, &path.at(0.0), home, None, &opts, 0)
            .and_then(|(q, _)| crate::resolve::rrokm::rrokm(&base.robot, &path, &times, &q, &opts))
            .is_ok();
        if ok {
            out.push(StudyProblem { id: out.len(), target: [target.x, target.y, target.z] });
        }
    }
    Ok(out)
}

fn scenario(p: &StudyProblem) -> Scenario {
    let mut s = builtin_scenario("rediestro-rrodm").expect("built-in");
    let Initial::Given(home) = &s.initial else { unreachable!() };
    let c = forward(&s.robot, home);
    s.path = TaskPath::line(c.tool.pos, Vector3::from(p.target), c.tool.rot, 1.0);
    s.name = format!("rediestro-line-{}", p.id);
    s
}

/// Outcome of one arm on one problem.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyOutcome {
    /// Converged.
    pub converged: bool,
    /// Seconds (guess construction and Newton).
    pub seconds: f64,
    /// Newton iterations.
    pub iterations: usize,
    /// P of the solution (NaN when not converged).
    pub objective: f64,
}

/// Runs the study into `out`: problems.csv, results.csv, summary.json, solve_times.png.
pub fn seeding_study(count: usize, seed: u64, scorer: &dyn RolloutScorer, out: &Output) -> Result<serde_json::Value> {
    let dir = StagedDir::new(out, "seeding-study")?;
    let problems = study_problems(count, seed)?;
    let mut pcsv = CsvWriter::create(&dir.path().join("problems.csv"), &["id", "x", "y", "z"].map(String::from))?;
    for p in &problems {
        pcsv.row(&[p.id as f64, p.target[0], p.target[1], p.target[2]])?;
    }
    pcsv.flush()?;
    let ev = CpuEvaluator::new();
    let mut rows = Vec::new();
    let mut csv = CsvWriter::create(
        &dir.path().join("results.csv"),
        &[
            "id",
            "default_converged",
            "default_seconds",
            "default_iterations",
            "default_p",
            "seeded_converged",
            "seeded_seconds",
            "seeded_iterations",
            "seeded_p",
        ]
        .map(String::from),
    )?;
    let bar = crate::util::progress(problems.len() as u64, "seeding study");
    for p in &problems {
        let s = scenario(p);
        let mut o = super::rrodm_options(&s, None)?;
        o.shooting.max_iterations = o.shooting.max_iterations.min(80);
        o.refine_substeps = 0;
        // Default: the kinematic (RROKM) guess, then continuation in Q.
        let t = Instant::now();
        let d = super::solve_rrodm(&s, o.clone(), &ev as &dyn Evaluator);
        let dd = StudyOutcome {
            converged: d.is_ok(),
            seconds: t.elapsed().as_secs_f64(),
            iterations: d.as_ref().map_or(0, |r| r.run.total_iterations),
            objective: d.as_ref().map_or(f64::NAN, |r| r.metrics.objective),
        };
        // Seeded (what `--gpu-seeds` does): GPU rollouts, the best-ranked guesses by Newton, then
        // continuation in S from the best one, then the default guess's chain.
        let t = Instant::now();
        let so = RrodmSeedOptions { reference: Some(o.seed), ..Default::default() };
        let seeded = (|| -> Result<(usize, f64)> {
            let Initial::Given(q0) = &s.initial else { unreachable!() };
            let (g, _) = crate::explore::seed::rrodm_seeds(&s.robot, &s.path, q0, &o.weights, o.segments, scorer, &so)?;
            let qd0 = vec![0.0; q0.len()];
            let seeds = crate::resolve::rrodm::Seeds { guesses: &g, ..crate::resolve::rrodm::Seeds::NONE };
            let run = crate::resolve::rrodm::rrodm_with(&s.robot, &s.path, q0, &qd0, &o, &seeds)?;
            let problem = crate::resolve::rrodm::RrodmProblem::new(&s.robot, &s.path, o.weights.clone(), q0, &qd0);
            let pval = problem.metrics(&problem.samples(&run.solution.trajectory)?).objective;
            Ok((run.total_iterations, pval))
        })();
        let ss = StudyOutcome {
            converged: seeded.is_ok(),
            seconds: t.elapsed().as_secs_f64(),
            iterations: seeded.as_ref().map_or(0, |r| r.0),
            objective: seeded.as_ref().map_or(f64::NAN, |r| r.1),
        };
        csv.row(&[
            p.id as f64,
            dd.converged as u8 as f64,
            dd.seconds,
            dd.iterations as f64,
            dd.objective,
            ss.converged as u8 as f64,
            ss.seconds,
            ss.iterations as f64,
            ss.objective,
        ])?;
        csv.flush()?;
        rows.push((dd, ss));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let median = |mut v: Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
    };
    let rate = |f: &dyn Fn(&(StudyOutcome, StudyOutcome)) -> bool| {
        rows.iter().filter(|r| f(r)).count() as f64 / rows.len() as f64
    };
    let summary = json!({
        "problems": problems.len(),
        "seed": seed,
        "scorer": scorer.describe(),
        "default_convergence_rate": rate(&|r| r.0.converged),
        "seeded_convergence_rate": rate(&|r| r.1.converged),
        "default_median_seconds": median(rows.iter().map(|r| r.0.seconds).collect()),
        "seeded_median_seconds": median(rows.iter().map(|r| r.1.seconds).collect()),
        "default_median_iterations": median(rows.iter().filter(|r| r.0.converged).map(|r| r.0.iterations as f64).collect()),
        "seeded_median_iterations": median(rows.iter().filter(|r| r.1.converged).map(|r| r.1.iterations as f64).collect()),
        "both_converged": rows.iter().filter(|r| r.0.converged && r.1.converged).count(),
        "seeded_lower_p": rows.iter().filter(|r| r.0.converged && r.1.converged && r.1.objective < r.0.objective - 1e-6).count(),
        "default_lower_p": rows.iter().filter(|r| r.0.converged && r.1.converged && r.0.objective < r.1.objective - 1e-6).count(),
    });
    write_json(&dir.path().join("summary.json"), &summary)?;
    let pts: Vec<(f64, f64, f64)> = rows
        .iter()
        .map(|r| {
            (r.0.seconds, r.1.seconds, if r.0.converged { 1.0 } else { 0.0 } + if r.1.converged { 2.0 } else { 0.0 })
        })
        .collect();
    scatter(
        &dir.path().join("solve_times.png"),
        "RRODM on REDIESTRO lines: solve time, default guess vs GPU seeds",
        "default guess (s)",
        "GPU seeds (s)",
        &pts,
        "converged: 1 default, 2 seeded, 3 both",
        &[],
        (true, true),
    )?;
    dir.commit()?;
    Ok(summary)
}
