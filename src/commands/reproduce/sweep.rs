//! Weight-space exploration: the Pareto front around the thesis's weights.

use super::Context;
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
fn placement(s: &mut String, d: &Path, summary: &crate::commands::SweepSummary) -> Result<()> {
    let (_, rows) = crate::commands::read_points(&d.join("points.csv"))?;
    let (_, front) = crate::commands::read_points(&d.join("pareto.csv"))?;
    // Certified minima only, as on the front.
    let ok: Vec<_> = rows.iter().filter(|r| r.certified()).collect();
    let Some(id) = summary.thesis_point else {
        writeln!(s, "The grid does not hold the thesis's weights.").ok();
        return Ok(());
    };
    let Some(t) = ok.iter().find(|r| r.id == id) else {
        writeln!(s, "RRODM gave no certified minimum at the thesis's weights (point {id}).").ok();
        return Ok(());
    };
    let dominating: Vec<String> = ok
        .iter()
        .filter(|r| crate::explore::sweep::dominates(&r.objectives(), &t.objectives()))
        .map(|r| r.id.to_string())
        .collect();
    if dominating.is_empty() {
        writeln!(
            s,
            "**The thesis's weights (point {id}) are on the front**: no other certified point is at least as good \
             in tracking RMS, ∫τᵀτ and mean cond(M) and better in one."
        )
        .ok();
    } else {
        writeln!(
            s,
            "**The thesis's weights (point {id}) are dominated** by {} point(s) ({}): each tracks, spends torque and \
             conditions M at least as well, and better in one.",
            dominating.len(),
            dominating.join(", ")
        )
        .ok();
    }
    writeln!(
        s,
        "\n| objective | thesis weights | rank among {} certified | best on the front | at (q, r, s) × |",
        ok.len()
    )
    .ok();
    writeln!(s, "|---|---|---|---|---|").ok();
    for (i, k) in crate::commands::FRONT.iter().enumerate() {
        let v = t.objectives()[i];
        let rank = 1 + ok.iter().filter(|r| r.objectives()[i] < v).count();
        let best = front.iter().min_by(|a, b| a.objectives()[i].total_cmp(&b.objectives()[i]));
        if let Some(b) = best {
            writeln!(
                s,
                "| {k} | {:.4e} | {rank} | {:.4e} | ({}, {}, {}) |",
                v,
                b.objectives()[i],
                fmt_mult(b.multipliers[0]),
                fmt_mult(b.multipliers[1]),
                fmt_mult(b.multipliers[2])
            )
            .ok();
        }
    }
    Ok(())
}

fn fmt_mult(x: f64) -> String {
    format!("{}", (x * 1000.0).round() / 1000.0)
}

pub(super) fn section(ctx: &Context) -> Result<String> {
    let mut s = String::new();
    writeln!(
        s,
        "The thesis chose Q, R, S by trial runs. Here each robot's RRODM scenario is solved on a grid of scalar \
         multiples of its Q (DCI), R (torque) and S (tracking), W₁ and W₂ kept, the thesis's own weights at the \
         centre. Each point is solved by the default RRODM solve (the direct method's guess on the adapted grid, \
         then Newton), and where that fails from its parent's solution in a tree rooted at the thesis's weights \
         (weight steps halved where Newton fails); every solution gets the Jacobi test, and the Pareto front is \
         taken over the certified minima in tracking RMS, ∫τᵀτ dt and mean cond(M). `dexplore sweep` writes the \
         same files for any grid.\n"
    )
    .ok();
    let mut rows = Vec::new();
    for (tag, scenario, grid, _) in SWEEPS {
        let t = Instant::now();
        let (d, sum) = run_sweep(ctx, scenario, grid, true, None, &format!("sweep/{tag}"))?;
        let secs = t.elapsed().as_secs_f64();
        writeln!(
            s,
            "### {tag} (`{scenario}`, grid `{grid}`)\n\n{} points, {} converged, {} of them certified minima \
             (the front is taken over those), {} on the front, in {:.1} s. \
             Files: `sweep/{tag}/points.csv`, `pareto.csv`, `summary.json`.\n\n\
             ![front](sweep/{tag}/pareto_track_rms_torque_sq.png)\n",
            sum.points, sum.converged, sum.certified, sum.front, secs
        )
        .ok();
        placement(&mut s, &d, &sum)?;
        writeln!(s).ok();
        rows.push((tag, grid, "neighbours", sum, secs));
    }
    let (scorer, why) = crate::batch::rollout_scorer(ctx.backend)?;
    eprintln!("rollouts: {why}");
    for (tag, scenario, _, small) in SWEEPS {
        for (mode, cont, seeds) in [("neighbours", true, false), ("none", false, false), ("GPU seeds", false, true)] {
            let rel = format!("sweep/throughput/{tag}_{}", mode.replace(' ', "_").to_lowercase());
            let t = Instant::now();
            let sc = if seeds { Some(scorer.as_ref()) } else { None };
            let (_, sum) = run_sweep(ctx, scenario, small, cont, sc, &rel)?;
            rows.push((tag, small, mode, sum, t.elapsed().as_secs_f64()));
        }
    }
    writeln!(
        s,
        "### Sweep throughput on this machine ({} threads)\n\n\
         Guesses: `neighbours` (the default) solves each point by the default solve (the direct method's guess, \
         then Newton; the older chain where that fails) and, where that fails, from a solved neighbour by \
         continuation in the weights; `none` without the neighbours; `GPU seeds` also from the best GPU rollouts \
         (scorer: {}) where the default solve fails, before the neighbours. The seeding study \
         below (run before the direct method existed) compares the guesses on 50 REDIESTRO problems.\n\n\
         | robot | grid | guesses | points | converged | seconds | points/s |\n|---|---|---|---|---|---|---|",
        rayon::current_num_threads(),
        scorer.describe()
    )
    .ok();
    for (tag, grid, mode, sum, secs) in &rows {
        writeln!(
            s,
            "| {tag} | `{grid}` | {mode} | {} | {} | {secs:.1} | {:.2} |",
            sum.points,
            sum.converged,
            sum.points as f64 / secs.max(1e-9)
        )
        .ok();
    }
    super::seeding::section(&mut s);
    Ok(s)
}
