//! Weight-space exploration: the Pareto front around the thesis's weights.

use super::{Context, Section};
use crate::commands::{FRONT, SweepPoint, SweepSummary};
use crate::error::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The grids of the sweep section: around each robot's thesis weights (multiplier 1 at the
/// centre), and the smaller grids timed in every mode.
const SWEEPS: [(&str, &str, &str, &str); 2] = [
    ("planar3", "planar-rrodm", "q=0.1:10:5;r=0.1:10:5;s=0.1:10:5", "r=0.1,1,10;s=0.1,1,10"),
    // Issue 9's 125-point grid (its target: ≤ 2 min on 2 threads).
    ("rediestro", "rediestro-rrodm", "q=0.1:10:5;r=0.1:10:5;s=0.1:10:5", "r=0.5,1,2"),
];

fn run_sweep(
    ctx: &Context,
    scenario: &str,
    grid: &str,
    continuation: bool,
    scorer: Option<&dyn crate::batch::rollout::RolloutScorer>,
    rel: &str,
) -> Result<(PathBuf, crate::commands::SweepSummary)> {
    let cfg = crate::commands::SweepConfig {
        scenario: crate::scenario::builtin_scenario(scenario).expect("built-in"),
        grid: crate::explore::sweep::Grid::parse(grid)?,
        shard: (0, 1),
        resume: false,
        continuation,
        gpu_seeds: scorer.is_some(),
    };
    let d = ctx.dir.file(format!("{rel}/x"))?.parent().expect("dir").to_path_buf();
    let summary = crate::commands::sweep(&cfg, scorer, &d)?;
    Ok((d, summary))
}

/// Where the thesis's weights (every multiplier 1) sit among a sweep's points.
enum Placement {
    /// The grid does not hold them.
    Absent,
    /// No certified minimum there (the point's id).
    NotCertified(usize),
    /// A certified minimum: the points that dominate it, how many are certified, and per
    /// objective its value, rank and the front's best point.
    Placed { id: usize, dominating: Vec<usize>, certified: usize, objectives: Vec<(f64, usize, SweepPoint)> },
}

/// The thesis's weights among the points of the sweep in `d` (its points.csv and pareto.csv).
fn placement(d: &Path, summary: &SweepSummary) -> Result<Placement> {
    let (_, rows) = crate::commands::read_points(&d.join("points.csv"))?;
    let (_, front) = crate::commands::read_points(&d.join("pareto.csv"))?;
    // Certified minima only, as on the front.
    let ok: Vec<&SweepPoint> = rows.iter().filter(|r| r.certified()).collect();
    let Some(id) = summary.thesis_point else {
        return Ok(Placement::Absent);
    };
    let Some(t) = ok.iter().find(|r| r.id == id) else {
        return Ok(Placement::NotCertified(id));
    };
    let dominating = ok
        .iter()
        .filter(|r| crate::explore::sweep::dominates(&r.objectives(), &t.objectives()))
        .map(|r| r.id)
        .collect();
    let objectives = (0..FRONT.len())
        .filter_map(|i| {
            let v = t.objectives()[i];
            let rank = 1 + ok.iter().filter(|r| r.objectives()[i] < v).count();
            let best = front.iter().min_by(|a, b| a.objectives()[i].total_cmp(&b.objectives()[i]))?;
            Some((v, rank, best.clone()))
        })
        .collect();
    Ok(Placement::Placed { id, dominating, certified: ok.len(), objectives })
}

impl Placement {
    fn render(&self, s: &mut String) {
        let (id, dominating, certified, objectives) = match self {
            Placement::Absent => {
                writeln!(s, "The grid does not hold the thesis's weights.").ok();
                return;
            }
            Placement::NotCertified(id) => {
                writeln!(s, "RRODM gave no certified minimum at the thesis's weights (point {id}).").ok();
                return;
            }
            Placement::Placed { id, dominating, certified, objectives } => (id, dominating, certified, objectives),
        };
        if dominating.is_empty() {
            writeln!(
                s,
                "**The thesis's weights (point {id}) are on the front**: no other certified point is at least as \
                 good in tracking RMS, ∫τᵀτ and mean cond(M) and better in one."
            )
            .ok();
        } else {
            writeln!(
                s,
                "**The thesis's weights (point {id}) are dominated** by {} point(s) ({}): each tracks, spends torque \
                 and conditions M at least as well, and better in one.",
                dominating.len(),
                dominating.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ")
            )
            .ok();
        }
        writeln!(
            s,
            "\n| objective | thesis weights | rank among {certified} certified | best on the front | at (q, r, s) × |"
        )
        .ok();
        writeln!(s, "|---|---|---|---|---|").ok();
        for (i, (v, rank, b)) in objectives.iter().enumerate() {
            writeln!(
                s,
                "| {} | {:.4e} | {rank} | {:.4e} | ({}, {}, {}) |",
                FRONT[i],
                v,
                b.objectives()[i],
                fmt_mult(b.multipliers[0]),
                fmt_mult(b.multipliers[1]),
                fmt_mult(b.multipliers[2])
            )
            .ok();
        }
    }
}

fn fmt_mult(x: f64) -> String {
    format!("{}", (x * 1000.0).round() / 1000.0)
}

/// One sweep around a robot's thesis weights: its summary, wall time and the thesis's place.
struct Front {
    tag: &'static str,
    scenario: &'static str,
    grid: &'static str,
    summary: SweepSummary,
    seconds: f64,
    placement: Placement,
}

/// The sweeps around the thesis's weights, the timed grids, and the committed seeding study.
struct Sweeps {
    fronts: Vec<Front>,
    /// (robot, grid, guesses, summary, seconds) of the timed small grids (the fronts' own sweeps
    /// are the table's first rows).
    timed: Vec<(&'static str, &'static str, &'static str, SweepSummary, f64)>,
    threads: usize,
    scorer: String,
    seeding: super::seeding::Seeding,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    let mut fronts = Vec::new();
    let mut timed = Vec::new();
    for (tag, scenario, grid, _) in SWEEPS {
        let t = Instant::now();
        let (d, summary) = run_sweep(ctx, scenario, grid, true, None, &format!("sweep/{tag}"))?;
        let seconds = t.elapsed().as_secs_f64();
        let placement = placement(&d, &summary)?;
        fronts.push(Front { tag, scenario, grid, summary, seconds, placement });
    }
    let (scorer, why) = crate::batch::rollout_scorer(ctx.backend)?;
    (ctx.say)(&format!("rollouts: {why}"));
    for (tag, scenario, _, small) in SWEEPS {
        for (mode, cont, seeds) in [("neighbours", true, false), ("none", false, false), ("GPU seeds", false, true)] {
            let rel = format!("sweep/throughput/{tag}_{}", mode.replace(' ', "_").to_lowercase());
            let t = Instant::now();
            let sc = if seeds { Some(scorer.as_ref()) } else { None };
            let (_, sum) = run_sweep(ctx, scenario, small, cont, sc, &rel)?;
            timed.push((tag, small, mode, sum, t.elapsed().as_secs_f64()));
        }
    }
    Ok(Box::new(Sweeps {
        fronts,
        timed,
        threads: rayon::current_num_threads(),
        scorer: scorer.describe(),
        seeding: super::seeding::read(),
    }))
}

impl Section for Sweeps {
    fn render(&self) -> String {
        let mut s = String::new();
        writeln!(
            s,
            "The thesis chose Q, R, S by trial runs. Here each robot's RRODM scenario is solved on a grid of scalar \
             multiples of its Q (DCI), R (torque) and S (tracking), W₁ and W₂ kept, the thesis's own weights at the \
             centre. Each point is solved by the default RRODM solve (the direct method's guess on the adapted grid, \
             then Newton), and from its parent's solution in a tree rooted at the thesis's weights (weight steps \
             halved where Newton fails): that one's minimum where the default solve fails, or where it is certified \
             and its P lower by more than 0.1 % (P is not convex, and the two can be different minima); every \
             solution gets the Jacobi test, and the Pareto front is \
             taken over the certified minima in tracking RMS, ∫τᵀτ dt and mean cond(M). `dexplore sweep` writes the \
             same files for any grid.\n"
        )
        .ok();
        for f in &self.fronts {
            let (tag, scenario, grid, sum) = (f.tag, f.scenario, f.grid, &f.summary);
            writeln!(
                s,
                "### {tag} (`{scenario}`, grid `{grid}`)\n\n{} points, {} converged, {} of them certified minima \
                 (the front is taken over those), {} on the front, in {:.1} s. \
                 Files: `sweep/{tag}/points.csv`, `pareto.csv`, `summary.json`.\n\n\
                 ![front](sweep/{tag}/pareto_track_rms_torque_sq.png)\n",
                sum.points, sum.converged, sum.certified, sum.front, f.seconds
            )
            .ok();
            f.placement.render(&mut s);
            writeln!(s).ok();
        }
        let study = match &self.seeding {
            Ok(v) => format!("on {} REDIESTRO problems", v.problems),
            Err(_) => "on REDIESTRO problems".into(),
        };
        writeln!(
            s,
            "### Sweep throughput on this machine ({} threads)\n\n\
             Guesses: `neighbours` (the default) solves each point by the default solve (the direct method's guess, \
             then Newton; the older chain where that fails) and from a solved neighbour by continuation in the \
             weights (the lower certified minimum kept; the neighbour's alone where the default solve fails); \
             `none` without the neighbours; `GPU seeds` also from the best GPU rollouts \
             (scorer: {}) where the default solve fails, before the neighbours. The seeding study \
             below (run before the direct method existed) compares the guesses {study}.\n\n\
             | robot | grid | guesses | points | converged | seconds | points/s |\n|---|---|---|---|---|---|---|",
            self.threads, self.scorer
        )
        .ok();
        let fronts = self.fronts.iter().map(|f| (f.tag, f.grid, "neighbours", &f.summary, f.seconds));
        let timed = self.timed.iter().map(|(tag, grid, mode, sum, secs)| (*tag, *grid, *mode, sum, *secs));
        for (tag, grid, mode, sum, secs) in fronts.chain(timed) {
            writeln!(
                s,
                "| {tag} | `{grid}` | {mode} | {} | {} | {secs:.1} | {:.2} |",
                sum.points,
                sum.converged,
                sum.points as f64 / secs.max(1e-9)
            )
            .ok();
        }
        super::seeding::render(&self.seeding, &mut s);
        s
    }
}
