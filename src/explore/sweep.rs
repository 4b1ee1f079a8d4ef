//! Weight-space exploration (§6.2's "systematic way" to choose Q, R, S, W₁, W₂): a grid of weight
//! multipliers, each point solved by RRODM with continuation from a solved neighbour, streamed to
//! CSV so that a killed sweep resumes and shards merge into the unsharded result.
//!
//! Determinism: point p is solved from the solution of its *parent* — p with its last nonzero
//! grid coordinate decremented — so every point's computation is fixed by the grid alone. A shard
//! owns the points whose first coordinate is ≡ i (mod N) and also solves (without writing) the
//! ancestors it needs; a resumed sweep reloads the solved nodes it saved.

use crate::batch::rollout::RolloutScorer;
use crate::error::{Error, Result};
use crate::explore::seed::{RrodmSeedOptions, rrodm_seeds};
use crate::resolve::rrodm::{
    HALVINGS, RrodmOptions, RrodmProblem, RrodmRun, Seeds, Weights, continue_in_weights, grid_times, rrodm_with,
};
use nalgebra::DVector;

/// The weight blocks a grid dimension can scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Block {
    /// Q (DCI).
    Q,
    /// R (torque).
    R,
    /// S (tracking).
    S,
    /// W₁ (final error).
    W1,
    /// W₂ (final error rate).
    W2,
}

impl Block {
    /// The block's name in grids and CSV columns.
    pub fn name(self) -> &'static str {
        match self {
            Block::Q => "q",
            Block::R => "r",
            Block::S => "s",
            Block::W1 => "w1",
            Block::W2 => "w2",
        }
    }

    fn parse(s: &str) -> Option<Block> {
        [Block::Q, Block::R, Block::S, Block::W1, Block::W2].into_iter().find(|b| b.name() == s)
    }

    /// All five, in column order.
    pub const ALL: [Block; 5] = [Block::Q, Block::R, Block::S, Block::W1, Block::W2];
}

/// One grid dimension: a block (or one diagonal entry of it) and its multipliers.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dimension {
    /// The weight block.
    pub block: Block,
    /// A 0-based diagonal entry, or the whole block.
    pub entry: Option<usize>,
    /// The multipliers, in grid order.
    pub values: Vec<f64>,
}

impl Dimension {
    /// Column name: `w_q`, or `w_r[3]` (1-based) for one entry.
    pub fn column(&self) -> String {
        match self.entry {
            None => format!("w_{}", self.block.name()),
            Some(i) => format!("w_{}[{}]", self.block.name(), i + 1),
        }
    }
}

/// The most points of a weight grid: a million RRODM solves, days on a cluster, and a
/// points.csv of a few hundred MB.
pub const MAX_POINTS: usize = 1_000_000;

/// Bytes of one points.csv row (measured: 270 on REDIESTRO's 125-point sweep, rounded up).
const POINT_ROW_BYTES: f64 = 300.0;

/// A weight grid: the cartesian product of its dimensions.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Grid {
    /// Dimensions, first varying slowest.
    pub dims: Vec<Dimension>,
    /// [`Grid::root`], computed once (it scans every value; [`Grid::parent`] needs it at every step).
    #[serde(skip)]
    root: std::sync::OnceLock<Vec<usize>>,
}

impl PartialEq for Grid {
    /// Two grids are equal when their dimensions are (the cached root follows from them).
    fn eq(&self, other: &Self) -> bool {
        self.dims == other.dims
    }
}

impl Grid {
    /// Parses `key=lo:hi:count` (log-spaced, lo, hi > 0) or `key=v1,v2,…` dimensions separated by
    /// `;`, with key q, r, s, w1, w2 or one diagonal entry such as `r[3]` (1-based).
    pub fn parse(spec: &str) -> Result<Grid> {
        let bad = |why: String| Error::invalid("--grid", why);
        let mut dims: Vec<Dimension> = Vec::new();
        for part in spec.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, range) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("`{part}`: expected key=lo:hi:count or key=v1,v2,…")))?;
            let key = key.trim();
            let (name, entry) = match key.split_once('[') {
                Some((n, rest)) => {
                    let i: usize = rest
                        .strip_suffix(']')
                        .and_then(|x| x.parse().ok())
                        .filter(|i| *i >= 1)
                        .ok_or_else(|| bad(format!("`{key}`: the entry must be a 1-based index, as in r[3]")))?;
                    (n, Some(i - 1))
                }
                None => (key, None),
            };
            let block = Block::parse(name).ok_or_else(|| bad(format!("unknown weight `{name}` (q, r, s, w1, w2)")))?;
            let num = |s: &str| -> Result<f64> {
                let x: f64 = s.trim().parse().map_err(|_| bad(format!("`{s}` in `{part}` is not a number")))?;
                if !x.is_finite() || x < 0.0 {
                    return Err(Error::bad_number(
                        "--grid",
                        x,
                        format!("`{s}` in `{part}`: multipliers must be finite and ≥ 0"),
                    ));
                }
                Ok(x)
            };
            let values: Vec<f64> = if range.contains(':') {
                let f: Vec<&str> = range.split(':').collect();
                if f.len() != 3 {
                    return Err(bad(format!("`{part}`: a range is lo:hi:count")));
                }
                let (lo, hi) = (num(f[0])?, num(f[1])?);
                let count: usize = f[2]
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("`{part}`: count `{}` is not a whole number", f[2])))?;
                if count == 0 {
                    return Err(bad(format!("`{part}`: an empty range (count 0)")));
                }
                if count > MAX_POINTS {
                    return Err(bad(format!("`{part}`: {count} values; a grid has at most {MAX_POINTS} points")));
                }
                if !(lo > 0.0 && hi > 0.0) {
                    return Err(bad(format!(
                        "`{part}`: a log range needs lo, hi > 0 (use a list such as q=0,0.01 for zero)"
                    )));
                }
                if count > 1 && !(hi > lo) {
                    return Err(bad(format!("`{part}`: an empty range (hi must exceed lo)")));
                }
                (0..count)
                    .map(|i| if count == 1 { lo } else { lo * (hi / lo).powf(i as f64 / (count - 1) as f64) })
                    .collect()
            } else {
                range.split(',').map(num).collect::<Result<_>>()?
            };
            if values.is_empty() {
                return Err(bad(format!("`{part}`: an empty range")));
            }
            if dims.iter().any(|d| d.block == block && d.entry == entry) {
                return Err(bad(format!("`{key}` appears twice")));
            }
            dims.push(Dimension { block, entry, values });
        }
        if dims.is_empty() {
            return Err(bad("no dimensions".into()));
        }
        let points = dims.iter().try_fold(1usize, |n, d| n.checked_mul(d.values.len()).filter(|n| *n <= MAX_POINTS));
        if points.is_none() {
            let total: f64 = dims.iter().map(|d| d.values.len() as f64).product();
            return Err(bad(format!(
                "{total:.3e} points; a grid has at most {MAX_POINTS} (shard a larger study into several sweeps): \
                 its points.csv alone would take about {:.1} GiB, and each point's saved nodes another 18 kB on \
                 REDIESTRO",
                total * POINT_ROW_BYTES / (1u64 << 30) as f64
            )));
        }
        Ok(Grid { dims, root: Default::default() })
    }

    /// Number of points (at most [`MAX_POINTS`]).
    pub fn len(&self) -> usize {
        self.dims.iter().map(|d| d.values.len()).product()
    }

    /// True when the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Grid coordinates of point `id` (first dimension slowest).
    pub fn coords(&self, mut id: usize) -> Vec<usize> {
        let mut c = vec![0; self.dims.len()];
        for (k, d) in self.dims.iter().enumerate().rev() {
            c[k] = id % d.values.len();
            id /= d.values.len();
        }
        c
    }

    /// Point id of grid coordinates.
    pub fn id(&self, c: &[usize]) -> usize {
        c.iter().zip(&self.dims).fold(0, |acc, (i, d)| acc * d.values.len() + i)
    }

    /// The root of the continuation tree: in each dimension the value nearest 1 on a log scale
    /// (the scenario's own weights when the grid holds them).
    pub fn root(&self) -> Vec<usize> {
        self.root_coords().to_vec()
    }

    fn root_coords(&self) -> &[usize] {
        self.root.get_or_init(|| {
            self.dims
                .iter()
                .map(|d| {
                    let far = |v: f64| if v > 0.0 { v.ln().abs() } else { f64::INFINITY };
                    (0..d.values.len()).fold(0, |best, i| if far(d.values[i]) < far(d.values[best]) { i } else { best })
                })
                .collect()
        })
    }

    /// The parent of a point in the continuation tree (its last coordinate that differs from the
    /// root's moved one step towards it), or None for the root. A point is solved from its
    /// parent's solution, so every point is reached from the root one grid step at a time.
    pub fn parent(&self, id: usize) -> Option<usize> {
        let mut c = self.coords(id);
        let r = self.root_coords();
        let k = (0..c.len()).rposition(|k| c[k] != r[k])?;
        if c[k] > r[k] {
            c[k] -= 1;
        } else {
            c[k] += 1;
        }
        Some(self.id(&c))
    }

    /// Grid steps from the root.
    pub fn depth(&self, id: usize) -> usize {
        self.coords(id).iter().zip(self.root_coords()).map(|(a, b)| a.abs_diff(*b)).sum()
    }

    /// The shard that owns a point: its first coordinate mod N.
    pub fn owner(&self, id: usize, shards: usize) -> usize {
        self.coords(id)[0] % shards.max(1)
    }

    /// The multiplier of each block at a point (1 where no dimension applies to the whole block),
    /// and the per-entry multipliers.
    pub fn multipliers(&self, id: usize) -> ([f64; 5], Vec<(Block, usize, f64)>) {
        let c = self.coords(id);
        let mut whole = [1.0; 5];
        let mut entries = Vec::new();
        for (d, i) in self.dims.iter().zip(&c) {
            let b = Block::ALL.iter().position(|x| *x == d.block).expect("block");
            match d.entry {
                None => whole[b] = d.values[*i],
                Some(e) => entries.push((d.block, e, d.values[*i])),
            }
        }
        (whole, entries)
    }

    /// The weights at a point: the scenario's weights scaled.
    pub fn weights(&self, base: &Weights, id: usize) -> Result<Weights> {
        let (whole, entries) = self.multipliers(id);
        let mut w = base.scaled(whole[0], whole[1], whole[2], whole[3], whole[4]);
        for (b, e, k) in entries {
            let v = match b {
                Block::Q => &mut w.q,
                Block::R => &mut w.r,
                Block::S => &mut w.s,
                Block::W1 => &mut w.w1,
                Block::W2 => &mut w.w2,
            };
            let len = v.len();
            *v.get_mut(e).ok_or_else(|| {
                Error::invalid("--grid", format!("{}[{}]: the block has {len} entries", b.name(), e + 1))
            })? *= k;
        }
        Ok(w)
    }
}

/// Parses a shard spec `i/N` (0 ≤ i < N).
pub fn parse_shard(text: &str) -> Result<(usize, usize)> {
    text.split_once('/')
        .and_then(|(a, b)| Some((a.trim().parse::<usize>().ok()?, b.trim().parse::<usize>().ok()?)))
        .filter(|(a, b)| *b > 0 && a < b)
        .ok_or_else(|| Error::invalid("--shard", format!("`{text}` is not i/N with 0 ≤ i < N")))
}

/// Which points a shard writes, and the points it must solve: its own with their ancestors,
/// grouped by depth (every point's parent lies in an earlier group), ids ascending in a group.
pub fn shard_plan(grid: &Grid, shard: usize, shards: usize) -> (Vec<usize>, Vec<Vec<usize>>) {
    let owned: Vec<usize> = (0..grid.len()).filter(|&p| grid.owner(p, shards) == shard).collect();
    let mut needed: std::collections::BTreeSet<usize> = std::collections::BTreeSet::new();
    for &p in &owned {
        let mut q = Some(p);
        while let Some(x) = q {
            if !needed.insert(x) {
                break;
            }
            q = grid.parent(x);
        }
    }
    let mut levels: Vec<Vec<usize>> = Vec::new();
    for p in needed {
        let d = grid.depth(p);
        if levels.len() <= d {
            levels.resize(d + 1, Vec::new());
        }
        levels[d].push(p);
    }
    (owned, levels)
}

/// Iteration limit of a continuation step from a neighbour: Newton from a nearby solution
/// converges in a few iterations or not at all, and the step is then halved.
const STEP_ITERATIONS: usize = 30;

/// One grid point's solve (`problem` holds its weights, `opts` its options): the default solve
/// (the direct method's guess on the adapted grid; it solves points continuation cannot: R × 0.1
/// and S × 10 stiffen the problem beyond the scenario's grid). Where it fails: GPU seeds when a
/// scorer is given (first they cost 25× the default solve on REDIESTRO with lavapipe: 59.6 s for
/// 3 points in the report of 2026-12-16, against 2.4 s). And the solved `neighbour` (its weights,
/// nodes and point id), reached by Newton in weight steps: the run where the default solve
/// fails, and in place of its minimum where the neighbour's is a certified one with P lower by
/// more than 0.1 % (`NEIGHBOUR_GAIN`).
pub fn solve_point(
    problem: &RrodmProblem,
    opts: &RrodmOptions,
    scorer: Option<&dyn RolloutScorer>,
    neighbour: Option<(&Weights, &[DVector<f64>], usize)>,
) -> Result<RrodmRun> {
    let (robot, path, q0, qd0) = (problem.robot, problem.path, &problem.q0[..], &problem.qd0[..]);
    let mut run = rrodm_with(robot, path, q0, qd0, opts, &Seeds::NONE);
    if run.is_err()
        && let Some(sc) = scorer
    {
        let so = RrodmSeedOptions { reference: Some(opts.seed), ..Default::default() };
        if let Ok((seeds, _)) = rrodm_seeds(robot, path, q0, &opts.weights, opts.segments, sc, &so) {
            let only = Seeds { guesses: &seeds, accept: 1, fallback: false };
            let seeded = rrodm_with(robot, path, q0, qd0, opts, &only);
            if seeded.is_ok() {
                run = seeded;
            }
        }
    }
    let Some((from, nodes, id)) = neighbour else { return run };
    let times = grid_times(path.duration, opts.segments);
    let mut shooting = opts.shooting.clone();
    shooting.max_iterations = shooting.max_iterations.min(STEP_ITERATIONS);
    let label = format!("neighbour {id}");
    let Ok(mut default) = run else {
        return continue_in_weights(problem, times, &shooting, (from, nodes.to_vec()), HALVINGS, &label);
    };
    // P is not convex: the default solve and the neighbour's minimum carried to these weights can
    // be different minima (measured on REDIESTRO's 125-point sweep: at 17 points this run finds
    // one 2–3× lower, e.g. P = 21.44 against 50.12 at Q × 1, R × 1, S × 0.316, both certified;
    // uncapped continuation finds 20 in 1.3× the time). One Newton run from the neighbour's
    // nodes, at most NEIGHBOUR_ITERATIONS iterations; its minimum is taken where it is certified
    // and lower by more than the grids' quadrature differences (the Jacobi test only runs then).
    shooting.max_iterations = shooting.max_iterations.min(NEIGHBOUR_ITERATIONS);
    let Ok(mut other) =
        continue_in_weights(problem, times, &shooting, (from, nodes.to_vec()), NEIGHBOUR_HALVINGS, &label)
    else {
        return Ok(default);
    };
    let (p_default, p_other) =
        (refined_objective(problem, opts, &mut default)?, refined_objective(problem, opts, &mut other)?);
    let default_certified = is_minimum(default.certify(problem)?);
    if (!default_certified || p_other < p_default * (1.0 - NEIGHBOUR_GAIN)) && is_minimum(other.certify(problem)?) {
        other.tried = default.tried.clone();
        other.tried.push((
            default.guess.clone(),
            format!("converged, P = {p_default:.6}, above the neighbour's {p_other:.6}"),
        ));
        return Ok(other);
    }
    Ok(default)
}

/// Newton iterations of the run from a neighbour beside a converged default solve: from a
/// minimum of the same basin at nearby weights it converges in a few.
const NEIGHBOUR_ITERATIONS: usize = 12;

/// Halvings of a failed weight step in that run.
const NEIGHBOUR_HALVINGS: u32 = 2;

/// How much lower (relative) P from a neighbour must be than the default solve's to replace it:
/// well above the quadrature and grid differences between two solves of one minimum (≈ 1e-5).
const NEIGHBOUR_GAIN: f64 = 1e-3;

/// P of a run after its refinement (done here where it is not yet).
fn refined_objective(problem: &RrodmProblem, opts: &RrodmOptions, run: &mut RrodmRun) -> Result<f64> {
    crate::resolve::rrodm::refine(problem, opts, run)?;
    Ok(problem.metrics(&problem.samples(&run.solution.trajectory)?).objective)
}

fn is_minimum(c: crate::solver::Certificate) -> bool {
    matches!(c, crate::solver::Certificate::LocalMinimum { .. })
}

/// Whether `a` dominates `b` (all objectives minimized): no worse in any, better in one.
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y)
}

/// The non-dominated rows of `objectives` (all minimized; NaN rows never qualify).
pub fn pareto_front(objectives: &[Vec<f64>]) -> Vec<usize> {
    let ok = |v: &Vec<f64>| v.iter().all(|x| x.is_finite());
    (0..objectives.len())
        .filter(|&i| ok(&objectives[i]))
        .filter(|&i| {
            !(0..objectives.len()).any(|j| j != i && ok(&objectives[j]) && dominates(&objectives[j], &objectives[i]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by fuzzing (fuzz/fuzz_targets/grid.rs): with the root recomputed at every step, the
    /// parent chain of a point of a 323 102-value dimension took 10¹⁰ operations. Every step
    /// moves one grid step towards the root, so the chain is as long as the point's depth.
    #[test]
    fn the_parent_chain_of_a_long_dimension_is_walked_in_linear_time() {
        let g = Grid::parse("q=122;r=0.5:2:323102").unwrap();
        let last = g.len() - 1;
        let (mut p, mut steps) = (Some(last), 0);
        while let Some(x) = p {
            p = g.parent(x);
            steps += 1;
        }
        // The root is r = 1, at index 161 550 of 0..323 102 log-spaced from 0.5 to 2.
        assert_eq!(g.root(), vec![0, 161_550]);
        assert_eq!(steps - 1, 323_101 - 161_550);
        assert_eq!(g.depth(last), steps - 1);
    }

    #[test]
    fn grids_parse_and_enumerate() {
        let g = Grid::parse("q=0.01:1:3; r=0.5,2; s[2]=10").unwrap();
        assert_eq!(g.len(), 6);
        assert!((g.dims[0].values[1] - 0.1).abs() < 1e-15);
        for id in 0..6 {
            assert_eq!(g.id(&g.coords(id)), id);
        }
        // Root: the values nearest 1 on a log scale (q = 1; r = 0.5 and 2 tie, the first wins).
        assert_eq!(g.root(), vec![2, 0, 0]);
        assert_eq!(g.parent(g.id(&[2, 0, 0])), None);
        assert_eq!(g.parent(g.id(&[2, 1, 0])), Some(g.id(&[2, 0, 0])));
        assert_eq!(g.parent(g.id(&[0, 1, 0])), Some(g.id(&[0, 0, 0])));
        assert_eq!(g.parent(g.id(&[0, 0, 0])), Some(g.id(&[1, 0, 0])));
        assert_eq!(g.depth(g.id(&[0, 1, 0])), 3);
        for bad in
            ["", "q", "x=1:2:3", "q=1:2", "q=1:2:0", "q=2:1:3", "q=0:1:3", "q=a,b", "q=1;q=2", "r[0]=1:2:2", "q=-1"]
        {
            assert!(Grid::parse(bad).is_err(), "{bad:?} should be refused");
        }
    }

    #[test]
    fn shards_cover_the_grid_once_with_their_ancestors() {
        let g = Grid::parse("q=0.1:1:4; r=0.5:2:3").unwrap();
        let mut all = Vec::new();
        for s in 0..3 {
            let (owned, levels) = shard_plan(&g, s, 3);
            let level = |p: usize| levels.iter().position(|l| l.contains(&p));
            for p in &owned {
                let mut at = level(*p).expect("owned points are solved");
                let mut a = g.parent(*p);
                while let Some(x) = a {
                    let l = level(x).expect("ancestors are solved");
                    assert!(l < at, "a parent is solved before its child");
                    at = l;
                    a = g.parent(x);
                }
            }
            all.extend(owned);
        }
        all.sort();
        assert_eq!(all, (0..g.len()).collect::<Vec<_>>());
    }

    #[test]
    fn pareto_front_is_the_set_of_non_dominated_points() {
        let pts =
            vec![vec![1.0, 5.0], vec![2.0, 2.0], vec![3.0, 3.0], vec![5.0, 1.0], vec![f64::NAN, 0.0], vec![2.0, 2.0]];
        let f = pareto_front(&pts);
        assert_eq!(f, vec![0, 1, 3, 5]);
    }
}
