//! `dexplore seeding-study`: the benefit of GPU seeds for RRODM, measured on a fixed set of
//! REDIESTRO problems (lines from home to home + d, d uniform in a 0.3 m ball, orientation fixed).

use crate::batch::rollout::RolloutScorer;
use crate::batch::{CpuEvaluator, Evaluator};
use crate::error::Result;
use crate::explore::seed::RrodmSeedOptions;
use crate::kinematics::forward;
use crate::report::plot::scatter;
use crate::report::{CsvWriter, Output, StagedDir, write_json};
use crate::scenario::{Initial, Scenario, builtin_scenario};
use crate::trajectory::TaskPath;
use crate::util::SplitMix64;
use nalgebra::Vector3;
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

/// The study's `summary.json`, written from this type (medians are `None` where no problem
/// converged).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeedingSummary {
    /// Problems solved.
    pub problems: usize,
    /// The seed that drew them.
    pub seed: u64,
    /// What scored the rollouts.
    pub scorer: String,
    /// Fraction converged from the default guess.
    pub default_convergence_rate: f64,
    /// Fraction converged from GPU seeds.
    pub seeded_convergence_rate: f64,
    /// Median seconds, default guess.
    pub default_median_seconds: Option<f64>,
    /// Median seconds, GPU seeds.
    pub seeded_median_seconds: Option<f64>,
    /// Median Newton iterations of the converged, default guess.
    pub default_median_iterations: Option<f64>,
    /// Median Newton iterations of the converged, GPU seeds.
    pub seeded_median_iterations: Option<f64>,
    /// Problems where both converged.
    pub both_converged: usize,
    /// Of those, where the seeded P is lower (by more than 1e-6).
    pub seeded_lower_p: usize,
    /// Of those, where the default P is lower.
    pub default_lower_p: usize,
}

/// Runs the study into `out`: problems.csv, results.csv, summary.json, solve_times.png.
pub fn seeding_study(count: usize, seed: u64, scorer: &dyn RolloutScorer, out: &Output) -> Result<SeedingSummary> {
    if count == 0 {
        return Err(crate::Error::invalid("--problems", "must be at least 1"));
    }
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
        let seeded = super::solve_rrodm_with(&s, o.clone(), &ev as &dyn Evaluator, Some((scorer, &so)), &[]);
        let ss = StudyOutcome {
            converged: seeded.is_ok(),
            seconds: t.elapsed().as_secs_f64(),
            iterations: seeded.as_ref().map_or(0, |r| r.run.total_iterations),
            objective: seeded.as_ref().map_or(f64::NAN, |r| r.metrics.objective),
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
    let median = |mut v: Vec<f64>| -> Option<f64> {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    };
    let rate = |f: &dyn Fn(&(StudyOutcome, StudyOutcome)) -> bool| {
        rows.iter().filter(|r| f(r)).count() as f64 / rows.len() as f64
    };
    let both = |f: &dyn Fn(&(StudyOutcome, StudyOutcome)) -> bool| {
        rows.iter().filter(|r| r.0.converged && r.1.converged && f(r)).count()
    };
    let summary = SeedingSummary {
        problems: problems.len(),
        seed,
        scorer: scorer.describe(),
        default_convergence_rate: rate(&|r| r.0.converged),
        seeded_convergence_rate: rate(&|r| r.1.converged),
        default_median_seconds: median(rows.iter().map(|r| r.0.seconds).collect()),
        seeded_median_seconds: median(rows.iter().map(|r| r.1.seconds).collect()),
        default_median_iterations: median(
            rows.iter().filter(|r| r.0.converged).map(|r| r.0.iterations as f64).collect(),
        ),
        seeded_median_iterations: median(
            rows.iter().filter(|r| r.1.converged).map(|r| r.1.iterations as f64).collect(),
        ),
        both_converged: both(&|_| true),
        seeded_lower_p: both(&|r| r.1.objective < r.0.objective - 1e-6),
        default_lower_p: both(&|r| r.0.objective < r.1.objective - 1e-6),
    };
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

#[cfg(test)]
mod tests {
    use super::SeedingSummary;

    #[test]
    fn the_committed_study_reads_back_into_its_type_and_writes_the_same_file() {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/studies/seeding/summary.json")).unwrap();
        let s: SeedingSummary = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_value(&s).unwrap(), serde_json::from_str::<serde_json::Value>(&text).unwrap());
        assert!(s.both_converged <= s.problems && s.seeded_lower_p + s.default_lower_p <= s.both_converged);
    }
}
