//! Workspace dexterity maps: where in the workspace a robot can be dexterous.
//!
//! - [`planar_map`]: for a planar 3R arm, the best value over the self-motion of every (x, y) cell
//!   (tip orientation φ sampled finely, both elbow branches, closed-form inverse kinematics), and
//!   the joint-space map over (q₂, q₃), on which the measures do not depend on q₁.
//! - [`voxel_map`]: for any robot, quasi-random samples of the joint ranges binned into voxels of
//!   the operation-point position: per voxel the count and the best of every measure.

use crate::batch::{Eval, Evaluator, Outputs};
use crate::error::{Error, Result};
use crate::kinematics::forward;
use crate::robot::{JointKind, Robot, Task};
use crate::util::{Halton, progress};
use std::collections::HashMap;
use std::f64::consts::PI;

/// Memory a map may use (bytes); larger grids are refused before any work.
pub const MEMORY_LIMIT: u64 = 4 << 30;

/// A measure whose best value a map records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapMeasure {
    /// Manipulability (3.7), larger is better.
    M1,
    /// cond(J) = M2 (3.9), smaller is better.
    CondJ,
    /// Kim–Khosla isotropy (3.10), larger is better.
    M3,
    /// Smallest singular value (3.11), larger is better.
    M4,
    /// DCI with Q = I (4.9), smaller is better.
    Dci,
    /// cond(M), smaller is better.
    CondM,
}

impl MapMeasure {
    /// Every measure, in column order.
    pub const ALL: [MapMeasure; 6] =
        [MapMeasure::M1, MapMeasure::CondJ, MapMeasure::M3, MapMeasure::M4, MapMeasure::Dci, MapMeasure::CondM];

    /// Column name: `m1`, `cond_j`, `m3`, `m4`, `dci`, `cond_m`.
    pub fn name(self) -> &'static str {
        match self {
            MapMeasure::M1 => "m1",
            MapMeasure::CondJ => "cond_j",
            MapMeasure::M3 => "m3",
            MapMeasure::M4 => "m4",
            MapMeasure::Dci => "dci",
            MapMeasure::CondM => "cond_m",
        }
    }

    /// Parses a name (`m2` is accepted for `cond_j`).
    pub fn parse(s: &str) -> Result<MapMeasure> {
        let s = s.to_ascii_lowercase();
        if s == "m2" {
            return Ok(MapMeasure::CondJ);
        }
        MapMeasure::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            Error::invalid("--measure", format!("`{s}` is not one of m1, m2 (cond_j), m3, m4, dci, cond_m"))
        })
    }

    /// A label for plots.
    pub fn label(self) -> &'static str {
        match self {
            MapMeasure::M1 => "M1 manipulability",
            MapMeasure::CondJ => "cond(J) = M2",
            MapMeasure::M3 => "M3 Kim–Khosla isotropy",
            MapMeasure::M4 => "M4 smallest singular value",
            MapMeasure::Dci => "DCI (Q = I)",
            MapMeasure::CondM => "cond(M)",
        }
    }

    /// The measure's value in an evaluation.
    pub fn value(self, e: &Eval) -> f64 {
        match self {
            MapMeasure::M1 => e.m[0],
            MapMeasure::CondJ => e.m[1],
            MapMeasure::M3 => e.m[2],
            MapMeasure::M4 => e.m[3],
            MapMeasure::Dci => e.dci,
            MapMeasure::CondM => e.cond_m,
        }
    }

    /// True when larger values are better.
    pub fn maximized(self) -> bool {
        matches!(self, MapMeasure::M1 | MapMeasure::M3 | MapMeasure::M4)
    }

    /// True when `a` is better than `b` (NaN is never better; anything beats NaN).
    pub fn better(self, a: f64, b: f64) -> bool {
        if a.is_nan() {
            return false;
        }
        if b.is_nan() {
            return true;
        }
        if self.maximized() { a > b } else { a < b }
    }

    /// True for measures best shown on a logarithmic colour scale.
    pub fn log_scale(self) -> bool {
        matches!(self, MapMeasure::CondJ | MapMeasure::CondM | MapMeasure::Dci)
    }
}

/// Checks a map request before any work: a positive cell size and a grid that fits in
/// [`MEMORY_LIMIT`] (planar maps for planar 3R arms, voxel maps otherwise).
pub fn check_request(robot: &Robot, cell: f64) -> Result<()> {
    check_cell("--cell", cell)?;
    if let Ok(l) = planar3r_lengths(robot) {
        let nx = 2.0 * (l.iter().sum::<f64>() / cell).ceil() + 1.0;
        check_memory("planar map grid", nx * nx * 6.0 * 8.0)
    } else {
        let side = 2.0 * robot.sampled_reach() / cell + 2.0;
        check_memory("voxel grid", side.powi(3) * 64.0)
    }
}

fn check_cell(what: &str, h: f64) -> Result<()> {
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::bad_number(what, h, format!("must be a positive length, got {h}")));
    }
    Ok(())
}

fn check_memory(what: &str, bytes: f64) -> Result<()> {
    if bytes > MEMORY_LIMIT as f64 {
        return Err(Error::TooLarge {
            what: what.into(),
            needed_bytes: bytes.min(u64::MAX as f64) as u64,
            limit_bytes: MEMORY_LIMIT,
        });
    }
    Ok(())
}

/// The link lengths of a planar 3R arm (three revolute joints about parallel z axes, each link a
/// translation along its x axis), or an error saying why the robot is not one.
pub fn planar3r_lengths(robot: &Robot) -> Result<[f64; 3]> {
    let not =
        |why: &str| Error::invalid(format!("planar map of {}", robot.name), format!("needs a planar 3R arm: {why}"));
    if robot.task != Task::Planar || robot.dof() != 3 {
        return Err(not("the robot must have 3 joints and a planar task"));
    }
    if (robot.base.rot - nalgebra::Matrix3::identity()).amax() > 1e-12 || robot.base.pos.norm() > 1e-12 {
        return Err(not("the base frame must be the world frame"));
    }
    let mut l = [0.0; 3];
    for (i, j) in robot.joints.iter().enumerate() {
        let p = j.next.pos;
        if j.kind != JointKind::Revolute
            || (j.next.rot - nalgebra::Matrix3::identity()).amax() > 1e-12
            || p.y.abs() > 1e-12
            || p.z.abs() > 1e-12
        {
            return Err(not("every link must be a revolute joint followed by a translation along x"));
        }
        l[i] = p.x;
    }
    Ok(l)
}

/// Closed-form inverse kinematics of a planar 3R arm: the tip at (x, y) with the last link at
/// angle φ (= q₁ + q₂ + q₃); `elbow` +1 or −1 picks the sign of q₂. `None` if out of reach.
pub fn planar3r_ik(l: &[f64; 3], x: f64, y: f64, phi: f64, elbow: f64) -> Option<[f64; 3]> {
    let (wx, wy) = (x - l[2] * phi.cos(), y - l[2] * phi.sin());
    let c2 = (wx * wx + wy * wy - l[0] * l[0] - l[1] * l[1]) / (2.0 * l[0] * l[1]);
    if !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&c2) {
        return None;
    }
    let q2 = elbow * c2.clamp(-1.0, 1.0).acos();
    let q1 = wy.atan2(wx) - (l[1] * q2.sin()).atan2(l[0] + l[1] * q2.cos());
    Some([q1, q2, phi - q1 - q2])
}

/// Options of [`planar_map`].
#[derive(Clone, Debug)]
pub struct PlanarMapOptions {
    /// Grid spacing in the workspace (m).
    pub cell: f64,
    /// Samples of the tip orientation φ over [0, 2π) per branch.
    pub phi_samples: usize,
    /// Grid spacing of the joint-space map over (q₂, q₃) (rad).
    pub joint_cell: f64,
}

impl Default for PlanarMapOptions {
    fn default() -> Self {
        Self { cell: 0.01, phi_samples: 720, joint_cell: 0.01 }
    }
}

/// A regular 2-D map: cell centres `x0 + i·dx`, `y0 + j·dy`; per measure, values row by row.
#[derive(Clone, Debug)]
pub struct Map2 {
    /// First cell centre (x).
    pub x0: f64,
    /// First cell centre (y).
    pub y0: f64,
    /// Cell size along x.
    pub dx: f64,
    /// Cell size along y.
    pub dy: f64,
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// `values[k][j * nx + i]` is the best of `MapMeasure::ALL[k]` in cell (i, j); NaN: none.
    pub values: Vec<Vec<f64>>,
}

impl Map2 {
    /// The values of one measure.
    pub fn of(&self, m: MapMeasure) -> &[f64] {
        &self.values[MapMeasure::ALL.iter().position(|x| *x == m).expect("measure")]
    }
}

/// The result of [`planar_map`].
#[derive(Clone, Debug)]
pub struct PlanarMap {
    /// Best value over the self-motion of each (x, y) cell.
    pub workspace: Map2,
    /// Measures over (q₂, q₃) with q₁ = 0.
    pub joint: Map2,
    /// Link lengths.
    pub lengths: [f64; 3],
    /// Configurations evaluated.
    pub configurations: u64,
}

/// Updates `best` (one entry per measure) with an evaluation.
fn improve(best: &mut [f64], e: &Eval) {
    for (b, m) in best.iter_mut().zip(MapMeasure::ALL) {
        let v = m.value(e);
        if m.better(v, *b) {
            *b = v;
        }
    }
}

/// The planar workspace and joint-space maps of a planar 3R arm.
///
/// The measures are invariant under q₁ (J rotates rigidly, M does not depend on q₁), so every
/// cell at the same distance from the base has the same best value: the self-motion is evaluated
/// once per distinct cell radius (i² + j²), at (r, 0), and copied to its cells.
pub fn planar_map(robot: &Robot, ev: &dyn Evaluator, opts: &PlanarMapOptions) -> Result<PlanarMap> {
    check_cell("--cell", opts.cell)?;
    check_cell("joint-space cell", opts.joint_cell)?;
    if opts.phi_samples == 0 {
        return Err(Error::invalid("--phi-samples", "must be at least 1"));
    }
    let l = planar3r_lengths(robot)?;
    let reach = l.iter().sum::<f64>();
    let inner = (l[0] - l[1] - l[2]).max(l[1] - l[0] - l[2]).max(l[2] - l[0] - l[1]).max(0.0);
    let h = opts.cell;
    let half = (reach / h).ceil() as i64;
    let nx = (2 * half + 1) as usize;
    let nq = (2.0 * PI / opts.joint_cell).round().max(1.0) as usize;
    check_memory("planar map grid", (nx as f64).powi(2) * 6.0 * 8.0 + (nq as f64).powi(2) * 6.0 * 8.0)?;

    // Distinct squared radii (in cells) of the reachable cells.
    let mut keys: Vec<i64> = Vec::new();
    {
        let mut seen = std::collections::HashSet::new();
        for i in 0..=half {
            for j in 0..=i {
                let k = i * i + j * j;
                let r = (k as f64).sqrt() * h;
                if r <= reach + 1e-12 && r >= inner - 1e-12 && seen.insert(k) {
                    keys.push(k);
                }
            }
        }
        keys.sort_unstable();
    }
    let per_key = 2 * opts.phi_samples;
    let mut best_by_key: HashMap<i64, Vec<f64>> = HashMap::with_capacity(keys.len());
    let bar = progress(keys.len() as u64, "planar map: self-motion of each radius");
    let mut configurations = 0u64;
    let keys_per_batch = (1 << 18) / per_key.max(1) + 1;
    for batch in keys.chunks(keys_per_batch) {
        let mut qs = Vec::with_capacity(batch.len() * per_key * 3);
        let mut owner = Vec::with_capacity(batch.len() * per_key);
        for &k in batch {
            let r = (k as f64).sqrt() * h;
            for s in 0..opts.phi_samples {
                let phi = 2.0 * PI * s as f64 / opts.phi_samples as f64;
                for elbow in [1.0, -1.0] {
                    if let Some(q) = planar3r_ik(&l, r, 0.0, phi, elbow) {
                        qs.extend_from_slice(&q);
                        owner.push(k);
                    }
                }
            }
        }
        let evals = ev.evaluate(robot, &qs, Outputs::ALL)?;
        configurations += evals.len() as u64;
        for (e, k) in evals.iter().zip(&owner) {
            improve(best_by_key.entry(*k).or_insert_with(|| vec![f64::NAN; 6]), e);
        }
        bar.inc(batch.len() as u64);
    }
    bar.finish_and_clear();

    let mut values = vec![vec![f64::NAN; nx * nx]; 6];
    for j in 0..nx {
        for i in 0..nx {
            let (a, b) = (i as i64 - half, j as i64 - half);
            if let Some(best) = best_by_key.get(&(a * a + b * b)) {
                for (k, v) in best.iter().enumerate() {
                    values[k][j * nx + i] = *v;
                }
            }
        }
    }
    let x0 = -(half as f64) * h;
    let workspace = Map2 { x0, y0: x0, dx: h, dy: h, nx, ny: nx, values };

    // Joint space: q₂, q₃ at cell centres over [−π, π).
    let dq = 2.0 * PI / nq as f64;
    let mut qs = Vec::with_capacity(nq * nq * 3);
    for j in 0..nq {
        for i in 0..nq {
            qs.extend_from_slice(&[0.0, -PI + (i as f64 + 0.5) * dq, -PI + (j as f64 + 0.5) * dq]);
        }
    }
    let evals = ev.evaluate(robot, &qs, Outputs::ALL)?;
    configurations += evals.len() as u64;
    let joint = Map2 {
        x0: -PI + dq / 2.0,
        y0: -PI + dq / 2.0,
        dx: dq,
        dy: dq,
        nx: nq,
        ny: nq,
        values: MapMeasure::ALL.iter().map(|m| evals.iter().map(|e| m.value(e)).collect()).collect(),
    };
    Ok(PlanarMap { workspace, joint, lengths: l, configurations })
}

/// Options of [`voxel_map`].
#[derive(Clone, Debug)]
pub struct VoxelMapOptions {
    /// Voxel edge (m).
    pub voxel: f64,
    /// Number of quasi-random configurations.
    pub samples: u64,
    /// Seed of the sequence's random shift.
    pub seed: u64,
}

impl Default for VoxelMapOptions {
    fn default() -> Self {
        Self { voxel: 0.05, samples: 1_000_000, seed: 1 }
    }
}

/// One voxel of a [`VoxelMap`].
#[derive(Clone, Debug, PartialEq)]
pub struct Voxel {
    /// Samples whose operation point fell in the voxel.
    pub count: u64,
    /// Best value of each measure (order of [`MapMeasure::ALL`]), evaluated in f64.
    pub best: [f64; 6],
    /// The configuration with the best M3.
    pub best_m3_q: Vec<f64>,
}

/// A voxel map: voxel (i, j, k) is the cube [i·h, (i+1)·h) × [j·h, (j+1)·h) × [k·h, (k+1)·h).
#[derive(Clone, Debug)]
pub struct VoxelMap {
    /// Voxel edge (m).
    pub voxel: f64,
    /// Reachable voxels by index.
    pub voxels: HashMap<[i32; 3], Voxel>,
    /// Samples evaluated.
    pub samples: u64,
    /// Largest distance of a sampled operation point from the base origin (m).
    pub max_distance: f64,
}

impl VoxelMap {
    /// The voxel containing a point.
    pub fn index_of(&self, p: [f64; 3]) -> [i32; 3] {
        p.map(|x| (x / self.voxel).floor() as i32)
    }

    /// The centre of a voxel.
    pub fn center(&self, idx: [i32; 3]) -> [f64; 3] {
        idx.map(|i| (i as f64 + 0.5) * self.voxel)
    }

    /// Smallest and largest voxel index along each axis.
    pub fn bounds(&self) -> ([i32; 3], [i32; 3]) {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for k in self.voxels.keys() {
            for d in 0..3 {
                lo[d] = lo[d].min(k[d]);
                hi[d] = hi[d].max(k[d]);
            }
        }
        (lo, hi)
    }
}

/// Maps joint-range fractions u ∈ [0, 1)ⁿ to a configuration.
fn configuration(ranges: &[[f64; 2]], u: &[f64], q: &mut [f64]) {
    for ((qi, ui), [lo, hi]) in q.iter_mut().zip(u).zip(ranges) {
        *qi = lo + (hi - lo) * ui;
    }
}

/// Samples `opts.samples` quasi-random configurations (Halton over the joint ranges), evaluates
/// them in chunks on `ev`, bins their operation points into voxels (f64 forward kinematics, so
/// binning is exact) and keeps, per voxel and measure, the best sample; the winners are
/// re-evaluated in f64 on the CPU, so every stored value is the f64 value of a real configuration.
pub fn voxel_map(robot: &Robot, ev: &dyn Evaluator, opts: &VoxelMapOptions) -> Result<VoxelMap> {
    check_request(robot, opts.voxel)?;
    if opts.samples == 0 {
        return Err(Error::invalid("--samples", "must be at least 1"));
    }
    let n = robot.dof();
    let ranges = robot.joint_ranges();
    let halton = Halton::new(n, opts.seed);
    let chunk = 1u64 << 16;
    // Per voxel: count and, per measure, (value, sample index).
    type Acc = (u64, [(f64, u64); 6]);
    let mut acc: HashMap<[i32; 3], Acc> = HashMap::new();
    let bar = progress(opts.samples, "voxel map: sampling");
    let mut max_distance = 0.0f64;
    let inv = 1.0 / opts.voxel;
    let mut u = vec![0.0; n];
    for start in (0..opts.samples).step_by(chunk as usize) {
        let count = chunk.min(opts.samples - start) as usize;
        let mut qs = vec![0.0; count * n];
        for (k, q) in qs.chunks_mut(n).enumerate() {
            halton.point(start + k as u64, &mut u);
            configuration(&ranges, &u, q);
        }
        let evals = ev.evaluate(robot, &qs, Outputs::ALL)?;
        let positions: Vec<[f64; 3]> = if ev.kind() == crate::batch::Backend::Cpu {
            evals.iter().map(|e| e.position).collect()
        } else {
            use rayon::prelude::*;
            qs.par_chunks(n)
                .map(|q| {
                    let p = forward(robot, q).tool.pos;
                    [p.x, p.y, p.z]
                })
                .collect()
        };
        for (k, (e, p)) in evals.iter().zip(&positions).enumerate() {
            let idx = p.map(|x| (x * inv).floor() as i32);
            max_distance = max_distance.max((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt());
            let entry = acc.entry(idx).or_insert((0, [(f64::NAN, 0); 6]));
            entry.0 += 1;
            for (slot, m) in entry.1.iter_mut().zip(MapMeasure::ALL) {
                let v = m.value(e);
                if m.better(v, slot.0) {
                    *slot = (v, start + k as u64);
                }
            }
        }
        bar.inc(count as u64);
    }
    bar.finish_and_clear();

    // Re-evaluate every winner in f64.
    let mut winners: Vec<u64> = acc.values().flat_map(|(_, w)| w.iter().map(|s| s.1)).collect();
    winners.sort_unstable();
    winners.dedup();
    let mut qs = vec![0.0; winners.len() * n];
    for (q, &i) in qs.chunks_mut(n).zip(&winners) {
        halton.point(i, &mut u);
        configuration(&ranges, &u, q);
    }
    let exact = crate::batch::CpuEvaluator::new().evaluate(robot, &qs, Outputs::ALL)?;
    let lookup: HashMap<u64, usize> = winners.iter().enumerate().map(|(k, i)| (*i, k)).collect();
    let voxels = acc
        .into_iter()
        .map(|(idx, (count, w))| {
            let mut best = [f64::NAN; 6];
            for (b, (m, s)) in best.iter_mut().zip(MapMeasure::ALL.iter().zip(&w)) {
                *b = m.value(&exact[lookup[&s.1]]);
            }
            let k = lookup[&w[2].1];
            (idx, Voxel { count, best, best_m3_q: qs[k * n..(k + 1) * n].to_vec() })
        })
        .collect();
    Ok(VoxelMap { voxel: opts.voxel, voxels, samples: opts.samples, max_distance })
}

/// The polish problem of one voxel: max M3(q) over configurations whose operation point p(q)
/// lies in the voxel, written with a slack s ∈ voxel (bounds) and the equality p(q) − s = 0, so
/// that the SQP's bound handling keeps the point inside. Variables x = (q, s).
struct InVoxel<'a> {
    robot: &'a Robot,
    lo: nalgebra::Vector3<f64>,
    hi: nalgebra::Vector3<f64>,
}

impl InVoxel<'_> {
    fn split<'x>(&self, x: &'x nalgebra::DVector<f64>) -> (&'x [f64], nalgebra::Vector3<f64>) {
        let n = self.robot.dof();
        (&x.as_slice()[..n], nalgebra::Vector3::new(x[n], x[n + 1], x[n + 2]))
    }
}

impl crate::solver::Nlp for InVoxel<'_> {
    fn n(&self) -> usize {
        self.robot.dof() + 3
    }

    fn values(&self, x: &nalgebra::DVector<f64>) -> Result<(f64, nalgebra::DVector<f64>)> {
        let (q, s) = self.split(x);
        let chain = forward(self.robot, q);
        let km = crate::measures::KinematicMeasures::of(&crate::kinematics::measure_jacobian(self.robot, &chain));
        let f = -km.get(crate::measures::Measure::M3);
        let d = chain.tool.pos - s;
        Ok((if f.is_finite() { f } else { f64::MAX }, nalgebra::DVector::from_column_slice(d.as_slice())))
    }

    fn point(&self, x: &nalgebra::DVector<f64>) -> Result<crate::solver::NlpPoint> {
        let (q, s) = self.split(x);
        let n = self.robot.dof();
        let z = nalgebra::Vector3::zeros();
        let target = crate::trajectory::Target { t: 0.0, p: s, v: z, a: z, r: forward(self.robot, q).tool.rot, w: z };
        let kp = crate::resolve::task::kinematic_point(self.robot, q, &target);
        let km = crate::measures::KinematicMeasures::of(&kp.j);
        let g = crate::measures::measure_gradient_from(&kp.j, &kp.dj, crate::measures::Measure::M3)?;
        let mut grad = nalgebra::DVector::zeros(n + 3);
        grad.rows_mut(0, n).copy_from(&(-g));
        // The task error's first three rows are the position error p(q) − s.
        let mut jac = nalgebra::DMatrix::zeros(3, n + 3);
        jac.view_mut((0, 0), (3, n)).copy_from(&kp.de.rows(0, 3));
        jac.view_mut((0, n), (3, 3)).copy_from(&(-nalgebra::Matrix3::<f64>::identity()));
        Ok(crate::solver::NlpPoint {
            f: -km.get(crate::measures::Measure::M3),
            grad,
            c: kp.e.rows(0, 3).into_owned(),
            jac,
        })
    }

    fn bounds(&self) -> Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)> {
        let joints = &self.robot.joints;
        let lo = joints.iter().map(|j| j.limits.map_or(f64::NEG_INFINITY, |l| l[0])).chain(self.lo.iter().copied());
        let hi = joints.iter().map(|j| j.limits.map_or(f64::INFINITY, |l| l[1])).chain(self.hi.iter().copied());
        let n = self.n();
        Some((nalgebra::DVector::from_iterator(n, lo), nalgebra::DVector::from_iterator(n, hi)))
    }
}

/// What [`polish`] did.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct PolishReport {
    /// Voxels polished.
    pub voxels: usize,
    /// Voxels whose best M3 improved.
    pub improved: usize,
    /// Voxels whose own sample's SQP did not converge (they may still gain from a neighbour).
    pub failed: usize,
    /// Voxels whose final best started from a neighbour's polished configuration.
    pub from_neighbour: usize,
    /// Passes run (the first from the samples, then neighbour propagation).
    pub passes: usize,
    /// SQP solves in all passes.
    pub solves: usize,
    /// Median relative gain of best M3 over the improved voxels.
    #[serde(deserialize_with = "crate::report::nullable::f64")]
    pub median_gain: f64,
}

/// Neighbour-propagation passes after the first (each only where a neighbour improved).
const POLISH_PASSES: usize = 8;

/// A neighbour's configuration is tried where its best M3 beats the voxel's by this fraction.
const PROPAGATE_GAIN: f64 = 1e-3;

/// SQP ascent of M3 in voxel `k` from `q0` ([`InVoxel`]); `None` where it does not converge.
fn polish_one(robot: &Robot, k: [i32; 3], voxel: f64, q0: &[f64]) -> Option<Vec<f64>> {
    let opts = crate::solver::SqpOptions { max_iterations: 100, optimality_tol: 1e-8, ..Default::default() };
    // The voxel, shrunk by a margin well above the SQP's feasibility tolerance.
    let margin = 1e-7 * voxel;
    let lo = nalgebra::Vector3::from_iterator(k.iter().map(|&i| i as f64 * voxel + margin));
    let hi = nalgebra::Vector3::from_iterator(k.iter().map(|&i| (i + 1) as f64 * voxel - margin));
    let s0 = forward(robot, q0).tool.pos.zip_zip_map(&lo, &hi, |p, l, h| p.clamp(l, h));
    let x0 = nalgebra::DVector::from_iterator(q0.len() + 3, q0.iter().copied().chain(s0.iter().copied()));
    let (x, _) = crate::solver::sqp(&InVoxel { robot, lo, hi }, &x0, None, &opts).ok()?;
    Some(x.as_slice()[..q0.len()].to_vec())
}

/// `--polish`: refines each voxel's best-M3 sample by SQP ascent of M3 over the configurations
/// whose operation point stays in the voxel (`InVoxel`), on all threads. Local ascent from one
/// sample can end on a poor local maximum (on REDIESTRO the home voxel's best sample of 2·10⁵
/// climbs only to cond(J) ≈ 3.6, while most starts reach ≈ 1.0001), so the optima then spread:
/// in each further pass every voxel with a neighbour (of 26) that improved and now beats it starts
/// once more from the best such neighbour's configuration, until no voxel improves. Every measure
/// keeps the better of its sampled best and each polished configuration's f64 value, so no voxel
/// gets worse.
pub fn polish(robot: &Robot, map: &mut VoxelMap) -> Result<PolishReport> {
    use rayon::prelude::*;
    if !matches!(robot.task, Task::Position | Task::Pose) {
        return Err(Error::invalid("--polish", "needs a spatial (position or pose) task"));
    }
    let n = robot.dof();
    let m3 = MapMeasure::ALL.iter().position(|&m| m == MapMeasure::M3).expect("M3");
    let mut keys: Vec<[i32; 3]> = map.voxels.keys().copied().collect();
    keys.sort();
    let slot: HashMap<[i32; 3], usize> = keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    let sampled: Vec<f64> = keys.iter().map(|k| map.voxels[k].best[m3]).collect();
    let mut origin = vec![false; keys.len()];
    let mut starts: Vec<(usize, Vec<f64>)> =
        keys.iter().enumerate().map(|(i, k)| (i, map.voxels[k].best_m3_q.clone())).collect();
    let (mut failed, mut passes, mut solves) = (0, 0, 0);
    let inv = 1.0 / map.voxel;
    while !starts.is_empty() && passes <= POLISH_PASSES {
        let bar = progress(starts.len() as u64, &format!("voxel map: polish, pass {}", passes + 1));
        let polished: Vec<Option<Vec<f64>>> = starts
            .par_iter()
            .map(|(i, q0)| {
                let r = polish_one(robot, keys[*i], map.voxel, q0);
                bar.inc(1);
                r
            })
            .collect();
        bar.finish_and_clear();
        solves += starts.len();
        if passes == 0 {
            failed = polished.iter().filter(|r| r.is_none()).count();
        }
        let ok: Vec<usize> = (0..starts.len()).filter(|&j| polished[j].is_some()).collect();
        let qs: Vec<f64> = ok.iter().flat_map(|&j| polished[j].clone().expect("some")).collect();
        let exact = crate::batch::CpuEvaluator::new().evaluate(robot, &qs, Outputs::ALL)?;
        let mut improved = vec![false; keys.len()];
        for (s, (e, &j)) in exact.iter().zip(&ok).enumerate() {
            let i = starts[j].0;
            // The position is held to the SQP's feasibility tolerance; a point that drifted out
            // of its voxel (on a face) is not used.
            if e.position.map(|x| (x * inv).floor() as i32) != keys[i] {
                continue;
            }
            let v = map.voxels.get_mut(&keys[i]).expect("voxel");
            for (b, m) in v.best.iter_mut().zip(MapMeasure::ALL) {
                let x = m.value(e);
                if m.better(x, *b) {
                    if m == MapMeasure::M3 {
                        improved[i] = x > *b + 1e-9 * b.abs().max(1.0);
                        v.best_m3_q = qs[s * n..(s + 1) * n].to_vec();
                        origin[i] = passes > 0;
                    }
                    *b = x;
                }
            }
        }
        // The next pass: each voxel starts from its best improved neighbour that beats it.
        let best = |i: usize| map.voxels[&keys[i]].best[m3];
        starts = (0..keys.len())
            .filter_map(|i| {
                let k = keys[i];
                let mut top: Option<usize> = None;
                for d in 0..27 {
                    let o = [d / 9 - 1, d / 3 % 3 - 1, d % 3 - 1];
                    let nb = [k[0] + o[0], k[1] + o[1], k[2] + o[2]];
                    if let Some(&u) = slot.get(&nb)
                        && u != i
                        && improved[u]
                        && best(u) > best(i) * (1.0 + PROPAGATE_GAIN)
                        && top.is_none_or(|t| best(u) > best(t))
                    {
                        top = Some(u);
                    }
                }
                top.map(|u| (i, map.voxels[&keys[u]].best_m3_q.clone()))
            })
            .collect();
        passes += 1;
    }
    let mut gains: Vec<f64> = keys
        .iter()
        .zip(&sampled)
        .map(|(k, &b)| (map.voxels[k].best[m3] - b) / b.abs().max(1e-300))
        .filter(|g| *g > 0.0)
        .collect();
    gains.sort_by(f64::total_cmp);
    Ok(PolishReport {
        voxels: keys.len(),
        improved: gains.len(),
        failed,
        from_neighbour: origin.iter().filter(|&&o| o).count(),
        passes,
        solves,
        median_gain: gains.get(gains.len() / 2).copied().unwrap_or(0.0),
    })
}
