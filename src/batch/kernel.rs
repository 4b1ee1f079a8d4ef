//! The CPU batch kernel: the full measure set of `W` configurations at once, one configuration
//! per SIMD lane ([`Lanes`]), without allocation.
//!
//! The same generic code runs one configuration (`W = 1`) and a lane group; the entry point
//! [`evaluate_into`] picks the widest instruction set the CPU has at run time (AVX-512: 8 lanes,
//! AVX2 + FMA: 8 on two registers, else 2) and pads a batch whose length is not a multiple of the
//! lanes it evaluates at once with copies of its last configuration. On AVX-512 and AVX2 the
//! common robot shapes (3 joints in the plane; 6 or 7 joints, the full pose) have the kernel
//! made for their sizes at compile time ([`evaluate_shapes`]). It computes what the f64
//! reference does —
//! [`crate::kinematics::forward`], [`crate::kinematics::measure_jacobian`],
//! [`crate::measures::KinematicMeasures`], [`crate::dynamics::mass_matrix_at`],
//! [`crate::measures::dci`], [`crate::measures::condition_number_spd`] — by the same algorithms
//! (one-sided Jacobi on the rows of J, Jacobi on M, the same convergence tests), with changes that
//! only round differently: fused multiply–adds, a vector sine and cosine, the mass matrix from the
//! joint twists (Mᵢⱼ = ωᵢ·n + vᵢ·f of the composite's momentum), the round-robin order of the
//! Jacobi pairs ([`Rounds`]), the symmetric update of M (a_pp − t·a_pq, a_qq + t·a_pq and one
//! rotation of the other n − 2 entries of rows p and q, in the upper triangle only, instead of two
//! full rotations of both triangles) and t, c, s from one division, by a chain of operations
//! made short for the CPU's latency ([`Rotation::new`]). A lane whose rotations have converged
//! is rotated by the identity (t = 0) while the others go on, so every lane ends where it would
//! alone. Several lane groups at a time ([`groups_side_by_side`]) have their singular values and
//! their eigenvalue problems solved in one loop each, one group's rotations filling the others'
//! wait for their square roots and division; the singular values make all of a round's
//! rotations before turning any rows ([`singular_values`]). tests/batch.rs holds the kernel to
//! the reference at 1e-12 (10⁵ configurations of three robots, 2·10⁴ of four more, at and next to
//! singularities inside lane groups).

use super::lanes::{CBRT_MAX, CBRT_MIN, Lanes, V3, add, by3, cross, dot, scale, sub};
use super::{Eval, Outputs};
use crate::robot::{JointKind, MAX_DOF, Robot, Task};
use std::mem::MaybeUninit;

/// A rotation matrix by columns.
type Rot<const W: usize> = [V3<W>; 3];

/// The robot's constants in the layout the kernel reads.
pub(crate) struct Plan {
    n: usize,
    task: Task,
    /// 1/L, the pose Jacobian's normalization of its linear rows.
    inv_l: f64,
    revolute: [bool; MAX_DOF],
    base_rot: [[f64; 3]; 3],
    base_pos: [f64; 3],
    /// Joint j's fixed transform to the next frame: rotation by columns, translation.
    next_rot: [[[f64; 3]; 3]; MAX_DOF],
    next_pos: [[f64; 3]; MAX_DOF],
    mass: [f64; MAX_DOF],
    /// Σ_{i ≥ j} mᵢ: the composite mass of links j…n.
    composite_mass: [f64; MAX_DOF],
    /// Centre of mass and inertia about it, in the joint's moving frame.
    com: [[f64; 3]; MAX_DOF],
    inertia: [[[f64; 3]; 3]; MAX_DOF],
    /// Jacobi orders: over the rows of J (min(m, n)) and over the n joints.
    svd_rounds: Rounds,
    eig_rounds: Rounds,
}

impl Plan {
    /// The plan of a validated robot (at most [`MAX_DOF`] joints).
    pub(crate) fn new(robot: &Robot) -> Plan {
        let n = robot.dof();
        assert!(n <= MAX_DOF, "a validated robot has at most {MAX_DOF} joints");
        let cols = |m: &nalgebra::Matrix3<f64>| [0, 1, 2].map(|c| [m[(0, c)], m[(1, c)], m[(2, c)]]);
        let mut p = Plan {
            n,
            task: robot.task,
            inv_l: 1.0 / robot.length_scale(),
            revolute: [false; MAX_DOF],
            base_rot: cols(&robot.base.rot),
            base_pos: robot.base.pos.into(),
            next_rot: [[[0.0; 3]; 3]; MAX_DOF],
            next_pos: [[0.0; 3]; MAX_DOF],
            mass: [0.0; MAX_DOF],
            composite_mass: [0.0; MAX_DOF],
            com: [[0.0; 3]; MAX_DOF],
            inertia: [[[0.0; 3]; 3]; MAX_DOF],
            svd_rounds: Rounds::new(robot.task_dim().min(n)),
            eig_rounds: Rounds::new(n),
        };
        for (j, joint) in robot.joints.iter().enumerate() {
            p.revolute[j] = joint.kind == JointKind::Revolute;
            p.next_rot[j] = cols(&joint.next.rot);
            p.next_pos[j] = joint.next.pos.into();
            p.mass[j] = joint.inertial.mass;
            p.com[j] = joint.inertial.com.into();
            p.inertia[j] = cols(&joint.inertial.inertia);
        }
        let mut total = 0.0;
        for j in (0..n).rev() {
            total += p.mass[j];
            p.composite_mass[j] = total;
        }
        p
    }

    /// Rows of the task Jacobian.
    fn task_rows(&self) -> usize {
        self.task.dim()
    }
}

/// What the kernel did, counted lane by lane (a padded lane counts as a configuration): the
/// Jacobi sweeps and rotations that vary with the configuration, from which
/// [`Work::flops_per_config`] counts the arithmetic.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// Lanes evaluated.
    pub lanes: u64,
    /// One-sided Jacobi sweeps over the rows of J, the last (rotation-free) one included.
    pub svd_sweeps: u64,
    /// Rotations of rows of J (pairs whose lane rotated).
    pub svd_rotations: u64,
    /// Jacobi sweeps over M, the last (rotation-free) one included.
    pub eig_sweeps: u64,
    /// Rotations of M.
    pub eig_rotations: u64,
}

impl Work {
    /// Floating-point operations per configuration of the full measure set as this kernel runs
    /// it (add, multiply, divide, square root each 1, a fused multiply–add 2), from the sweep and
    /// rotation counts; the vector sine and cosine are not counted (they stand in for a library
    /// call), nor the comparisons and blends.
    pub fn flops_per_config(&self, robot: &Robot) -> f64 {
        let per = |x: u64| x as f64 / self.lanes.max(1) as f64;
        let n = robot.dof() as f64;
        let m = robot.task_dim() as f64;
        let (k, len) = (m.min(n), m.max(n));
        let revolute: Vec<bool> = robot.joints.iter().map(|j| j.kind == JointKind::Revolute).collect();
        let nr = revolute.iter().filter(|&&r| r).count() as f64;
        let pose = if robot.task == Task::Pose { 3.0 * n } else { 0.0 };
        // FK: R·Rz(q) 18 or p + z·q 6, the fixed transform 63; J: z × (p − o) 12, the pose's 1/L.
        let fk = 18.0 * nr + 6.0 * (n - nr) + 63.0 * n;
        let jac = 12.0 * nr + pose;
        // SVD: per sweep the k squared norms and, per pair, γ (each a dot product, 2·len + 1)
        // and the skip test (6); per rotation 19 for d and (t, c, s), 6 per entry of the two
        // rows, 4 for the norms; then k norms and their √, M1–M4.
        let pairs = k * (k - 1.0) / 2.0;
        let dot = 2.0 * len + 1.0;
        let svd = per(self.svd_sweeps) * (k * dot + pairs * (dot + 6.0))
            + per(self.svd_rotations) * (6.0 * len + 23.0)
            + k * (dot + 1.0)
            + 4.0 * k
            + 4.0;
        // CRBA: per link 171 (world centre of mass and inertia, the composite, its momentum),
        // 9 for a revolute twist, and per pair i ≤ j 11 (ωᵢ·n + vᵢ·f) or 5 (prismatic i).
        let pairs_ij: f64 =
            (0..revolute.len()).map(|i| if revolute[i] { 11.0 } else { 5.0 } * (revolute.len() - i) as f64).sum();
        let crba = 171.0 * n + 9.0 * nr + pairs_ij;
        let dci = n * n + 4.0 * n + 2.0;
        // Eigenvalues: per sweep and pair the skip test (6); per rotation 19 for d and (t, c, s),
        // 6 for each of the n − 2 other rows, 4 for the diagonal; cond = λmax/λmin.
        let epairs = n * (n - 1.0) / 2.0;
        let eig = per(self.eig_sweeps) * epairs * 6.0 + per(self.eig_rotations) * (6.0 * (n - 2.0) + 23.0) + 1.0;
        fk + jac + svd + crba + dci + eig
    }
}

/// [`Work`]'s counts lane by lane, in vector registers (a count per lane, summed once per batch).
#[derive(Clone, Copy)]
struct Tally<const W: usize, const ON: bool> {
    svd_sweeps: Count<W>,
    svd_rotations: Count<W>,
    eig_sweeps: Count<W>,
    eig_rotations: Count<W>,
}

impl<const W: usize, const ON: bool> Default for Tally<W, ON> {
    fn default() -> Self {
        let z = Count([0; W]);
        Tally { svd_sweeps: z, svd_rotations: z, eig_sweeps: z, eig_rotations: z }
    }
}

impl<const W: usize, const ON: bool> Tally<W, ON> {
    /// One more in the lanes where `m` holds (nothing at all unless counting is `ON`).
    #[inline(always)]
    fn add(count: &mut Count<W>, m: super::lanes::Mask<W>) {
        if ON {
            count.add(m);
        }
    }

    /// The counts of `lanes` evaluated lanes.
    fn total(&self, lanes: u64) -> Work {
        Work {
            lanes,
            svd_sweeps: self.svd_sweeps.sum(),
            svd_rotations: self.svd_rotations.sum(),
            eig_sweeps: self.eig_sweeps.sum(),
            eig_rotations: self.eig_rotations.sum(),
        }
    }
}

/// One counter per lane.
#[derive(Clone, Copy)]
struct Count<const W: usize>([u64; W]);

impl<const W: usize> Count<W> {
    /// One more in the lanes where `m` holds.
    #[inline(always)]
    fn add(&mut self, m: super::lanes::Mask<W>) {
        let bits = m.bits();
        for i in 0..W {
            self.0[i] += bits[i] & 1;
        }
    }

    fn sum(&self) -> u64 {
        self.0.iter().sum()
    }
}

/// Evaluates `qs` (whole configurations of `plan.n` joints, row by row) into `out`, one record
/// per configuration, on the widest lanes this CPU has. Every record of `out` is written once
/// (`out` may be uninitialized memory: no pass fills it first); `None`, with nothing written,
/// where a value of `qs` is not finite. That test runs in the kernel's instruction set, in the
/// same call: as a pass of its own, compiled for the baseline (SSE2) outside it, it took 2.5 %
/// of planar3's samples (perf, the kernel's example, one thread).
pub(crate) fn evaluate_into<const ON: bool>(
    plan: &Plan,
    qs: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
) -> Option<Work> {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { evaluate_avx512::<ON>(plan, qs, outputs, out) };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { evaluate_avx2::<ON>(plan, qs, outputs, out) };
        }
    }
    evaluate_lanes::<2, 2, ON, 0, 0>(plan, qs, outputs, out)
}

/// The instruction set and lane count (configurations a group) the CPU backend uses on this CPU
/// (for the benchmark).
pub fn lane_set() -> (&'static str, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            return ("AVX-512", 8);
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return ("AVX2+FMA", 8);
        }
    }
    ("portable", 2)
}

/// AVX-512: 8 lanes, one register each, 2 groups side by side (3 joints in the plane too). In
/// one process on an AVX-512 EPYC (Zen 5, 2 vCPUs; batches of 4096 REDIESTRO or 32 768 planar3
/// configurations on one thread alternating with this kernel, the median of 60 (planar3: 30) pair
/// ratios), 4 groups side by side (planar3 4) took 1.00× the time (planar3 1.12×), 3 (planar3 6)
/// 1.04× (1.27×) and 16 lanes on two registers with 2 groups (planar3 3) 0.99× (1.33×), each with
/// the same output bits as this shape; the AVX2 kernel ([`evaluate_avx2`]) on the same CPU took
/// 1.16× (1.53×; 80 and 40 pairs).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn evaluate_avx512<const ON: bool>(
    plan: &Plan,
    qs: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
) -> Option<Work> {
    evaluate_shapes::<8, 2, 2, ON>(plan, qs, outputs, out)
}

/// AVX2: 8 lanes on two registers, 4 groups side by side (6 for 3 joints in the plane). Each
/// operation of a group is two independent instructions, and the loop and index work is shared
/// by twice the lanes: in one process on an AVX2 EPYC (paired 0.2–0.3 s slices, one thread, same
/// output bits), planar3 and REDIESTRO took 0.77× and 0.79× the time of 4 lanes with 2 groups
/// side by side (0.85× and 0.80× for 8 lanes with 2; 16 lanes were slower than 4 on planar3).
/// With the shapes made at compile time, planar3's fastest minimum batch time (alternating runs)
/// was 0.93× with 6 groups what it was with 4 (8 groups: 1.0×); REDIESTRO's was 1.03× with 6.
/// Against 8 lanes and 4 groups, the median of 4–5 runs' fastest batches of REDIESTRO (40 a
/// run, the kernels alternating) was 1.36× with 4 lanes and 8 groups, 1.02× with 16 lanes and 2
/// groups (1.10× with 3), 1.01× with the rows of M and J padded off their 1 KiB stride, and 1.01×
/// with every round and pair of the eigenvalue sweep unrolled, its indices constants (the crate
/// then took 28 minutes to compile instead of 3). In one process (batches of the two shapes
/// alternating), 3 groups (4 for planar3) took 1.004–1.011× the time of 4 (planar3 1.02–1.05×
/// that of 6), 5 groups (8) 1.02× (1.03×).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn evaluate_avx2<const ON: bool>(
    plan: &Plan,
    qs: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
) -> Option<Work> {
    evaluate_shapes::<8, 4, 6, ON>(plan, qs, outputs, out)
}

/// [`evaluate_lanes`] made at compile time for the robot's joint count and task rows where they
/// are common ones (3 joints in the plane: planar3; 6 or 7 joints, the full pose: industrial
/// arms, REDIESTRO, the Panda), so that every loop over joints, rows and Jacobi pairs has a
/// constant count; the same code reads them from the plan for any other robot. `S3` groups go
/// side by side for 3 joints in the plane, whose eigenvalue rounds are one rotation each (a
/// chain that more groups fill), `S` for the others.
#[inline(always)]
fn evaluate_shapes<const W: usize, const S: usize, const S3: usize, const ON: bool>(
    plan: &Plan,
    qs: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
) -> Option<Work> {
    match (plan.n, plan.task_rows()) {
        (3, 2) => evaluate_lanes::<W, S3, ON, 3, 2>(plan, qs, outputs, out),
        (6, 6) => evaluate_lanes::<W, S, ON, 6, 6>(plan, qs, outputs, out),
        (7, 6) => evaluate_lanes::<W, S, ON, 7, 6>(plan, qs, outputs, out),
        _ => evaluate_lanes::<W, S, ON, 0, 0>(plan, qs, outputs, out),
    }
}

/// The most lanes a group may have.
const MAX_LANES: usize = 48;

/// [`evaluate_into`] on `S` groups of `W` lanes side by side, whatever the CPU (the tests run
/// every shape the entry points use through it), for a robot of `N` joints and `M` task rows
/// (`N = 0`: the plan's, whatever they are).
#[inline(always)]
fn evaluate_lanes<const W: usize, const S: usize, const ON: bool, const N: usize, const M: usize>(
    plan: &Plan,
    qs: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
) -> Option<Work> {
    if !super::cpu::all_finite(qs) {
        return None;
    }
    let dims = if N > 0 {
        assert_eq!((plan.n, plan.task_rows()), (N, M), "a kernel made for {N} joints and {M} task rows");
        Dims { n: N, m: M, svd: &const { Rounds::new(if M < N { M } else { N }) }, eig: &const { Rounds::new(N) } }
    } else {
        Dims { n: plan.n, m: plan.task_rows(), svd: &plan.svd_rounds, eig: &plan.eig_rounds }
    };
    #[cfg(target_arch = "x86_64")]
    assert!(W < 4 || is_x86_feature_detected!("avx"), "groups of {W} lanes need AVX (their masks are tested with it)");
    let n = dims.n;
    debug_assert_eq!(qs.len(), n * out.len());
    let lanes = W * S;
    let mut groups = qs.chunks_exact(n * lanes);
    let mut outs = out.chunks_exact_mut(lanes);
    let mut scratch = Scratch::<W, S, ON>::new();
    for (q, o) in (&mut groups).zip(&mut outs) {
        groups_side_by_side::<W, S, ON>(plan, dims, q, outputs, o, &mut scratch);
    }
    let (rest, rest_out) = (groups.remainder(), outs.into_remainder());
    if !rest.is_empty() {
        // Pad the last groups with copies of their last configuration.
        assert!(lanes <= MAX_LANES, "at most {MAX_LANES} lanes");
        let mut q = [0.0; MAX_DOF * MAX_LANES];
        let q = &mut q[..n * lanes];
        for (l, row) in q.chunks_exact_mut(n).enumerate() {
            let src = l.min(rest_out.len() - 1);
            row.copy_from_slice(&rest[src * n..(src + 1) * n]);
        }
        let mut o = [MaybeUninit::uninit(); MAX_LANES];
        groups_side_by_side::<W, S, ON>(plan, dims, q, outputs, &mut o[..lanes], &mut scratch);
        rest_out.copy_from_slice(&o[..rest_out.len()]);
    }
    Some(scratch.work.total((W * S) as u64 * (out.len().div_ceil(W * S)) as u64))
}

/// The sizes the kernel loops over: the joints n, the task rows m and the Jacobi orders over
/// min(m, n) and n. Constants where [`evaluate_shapes`] made the kernel for them, so that the
/// loops over them have constant counts.
#[derive(Clone, Copy)]
struct Dims<'a> {
    n: usize,
    m: usize,
    svd: &'a Rounds,
    eig: &'a Rounds,
}

impl Dims<'_> {
    /// What one-sided Jacobi rotates: k = min(m, n) rows of J or Jᵀ, each max(m, n) long.
    fn rotated(&self) -> (usize, usize) {
        (self.m.min(self.n), self.m.max(self.n))
    }
}

/// The records of `qs` by [`evaluate_into`] on one thread, with its counts (`None` where a
/// value is not finite).
pub(crate) fn evaluate_vec<const ON: bool>(plan: &Plan, qs: &[f64], outputs: Outputs) -> Option<(Vec<Eval>, Work)> {
    let count = qs.len() / plan.n.max(1);
    let mut out = Vec::with_capacity(count);
    let work = evaluate_into::<ON>(plan, qs, outputs, &mut out.spare_capacity_mut()[..count])?;
    // SAFETY: evaluate_into wrote every one of the `count` records.
    unsafe { out.set_len(count) };
    Some((out, work))
}

/// The kernel's working arrays, made once per batch and reused by every lane group (each group
/// writes every entry it reads), so that nothing is allocated or cleared per configuration.
/// Aligned to a cache line, with every field a whole number of lane groups, so that no vector
/// load straddles two lines (unaligned, REDIESTRO took 1.67 µs a configuration instead of 1.46 in
/// interleaved runs).
#[repr(C, align(64))]
struct Scratch<const W: usize, const S: usize, const ON: bool> {
    q: [Lanes<W>; MAX_DOF],
    frames: Frames<W>,
    /// Columns of the task Jacobian.
    columns: [[Lanes<W>; 6]; MAX_DOF],
    /// The rows (or columns) that one-sided Jacobi rotates, of the groups side by side.
    rows: [Rows<W>; S],
    /// Each joint's unit twist (ω, v).
    twist: [[V3<W>; 2]; MAX_DOF],
    /// The mass matrices of the groups side by side.
    mass: [Sym<W>; S],
    work: Tally<W, ON>,
}

impl<const W: usize, const S: usize, const ON: bool> Scratch<W, S, ON> {
    #[inline(always)]
    fn new() -> Self {
        let z = Lanes::zero();
        Scratch {
            q: [z; MAX_DOF],
            frames: Frames { rot: [[[z; 3]; 3]; MAX_DOF], origin: [[z; 3]; MAX_DOF], tool_pos: [z; 3] },
            columns: [[z; 6]; MAX_DOF],
            rows: [[[z; MAX_DOF]; 6]; S],
            twist: [[[z; 3]; 2]; MAX_DOF],
            mass: [[[z; MAX_DOF]; MAX_DOF]; S],
            work: Tally::default(),
        }
    }
}

/// A symmetric matrix of lanes; the kernel writes and reads its upper triangle (i ≤ j) only.
type Sym<const W: usize> = [[Lanes<W>; MAX_DOF]; MAX_DOF];

/// The measures of `S` groups of `W` configurations side by side (`q`: S·W rows of n joints) into
/// `out` (S·W records, each written once). The singular values of their Jacobians and the
/// eigenvalues of their mass matrices each run in one loop ([`singular_values`],
/// [`eigenvalue_ranges`]), so that one group's rotations fill the others' wait for their square
/// roots and division (a round's rotations wait for the round before: on planar3, whose 3 × 3 M
/// has one pair a round, they are a chain). The kinematics and the CRBA run group by group.
#[inline(always)]
fn groups_side_by_side<const W: usize, const S: usize, const ON: bool>(
    plan: &Plan,
    dims: Dims,
    q: &[f64],
    outputs: Outputs,
    out: &mut [MaybeUninit<Eval>],
    s: &mut Scratch<W, S, ON>,
) {
    let n = dims.n;
    let nan = Lanes::splat(f64::NAN);
    let (mut tool, mut m, mut dcis) = ([[nan; 3]; S], [[nan; 4]; S], [nan; S]);
    for g in 0..S {
        let q = &q[g * W * n..(g + 1) * W * n];
        for (j, v) in s.q[..n].iter_mut().enumerate() {
            for l in 0..W {
                v.0[l] = q[l * n + j];
            }
        }
        s.frames.forward(plan, n, &s.q);
        tool[g] = s.frames.tool_pos;
        if outputs.kinematic {
            jacobian_rows(plan, dims, &s.frames, &mut s.columns, &mut s.rows[g]);
        }
        if outputs.dynamic {
            mass_matrix(plan, n, &s.frames, &mut s.twist, &mut s.mass[g]);
            dcis[g] = dci(&s.mass[g], n);
        }
    }
    if outputs.kinematic {
        let (k, len) = dims.rotated();
        let sv = singular_values(&mut s.rows, k, len, dims.svd, &mut s.work);
        for (m, sv) in m.iter_mut().zip(&sv) {
            *m = kinematic_measures(&sv[..k]);
        }
    }
    let mut cond = [nan; S];
    if outputs.dynamic {
        let ranges = eigenvalue_ranges(&mut s.mass, n, dims.eig, &mut s.work);
        for (c, (lo, hi)) in cond.iter_mut().zip(ranges) {
            *c = lo.gt(Lanes::zero()).select(hi / lo, Lanes::splat(f64::INFINITY));
        }
    }
    for (g, out) in out.chunks_exact_mut(W).enumerate() {
        let (tool, m) = (&tool[g], &m[g]);
        for (l, e) in out.iter_mut().enumerate() {
            e.write(Eval {
                position: [tool[0].0[l], tool[1].0[l], tool[2].0[l]],
                m: [m[0].0[l], m[1].0[l], m[2].0[l], m[3].0[l]],
                dci: dcis[g].0[l],
                cond_m: cond[g].0[l],
            });
        }
    }
}

/// Forward kinematics (2.1) of a lane group: each joint's axis z and origin o, the twist of a
/// unit joint rate (ω, v at the base origin), the tool position.
struct Frames<const W: usize> {
    rot: [Rot<W>; MAX_DOF],
    origin: [V3<W>; MAX_DOF],
    tool_pos: V3<W>,
}

impl<const W: usize> Frames<W> {
    #[inline(always)]
    fn forward(&mut self, plan: &Plan, n: usize, q: &[Lanes<W>; MAX_DOF]) {
        let mut rot: Rot<W> = by3!(|c| by3!(|a| Lanes::splat(plan.base_rot[c][a])));
        let mut pos = by3!(|a| Lanes::splat(plan.base_pos[a]));
        for j in 0..n {
            if plan.revolute[j] {
                // R·Rz(q): the first two columns turn by q.
                let (s, c) = q[j].sin_cos();
                let (x, y) = (rot[0], rot[1]);
                rot[0] = by3!(|a| y[a].mul_add(s, x[a] * c));
                rot[1] = by3!(|a| (-x[a]).mul_add(s, y[a] * c));
            } else {
                pos = add(&pos, &scale(&rot[2], q[j]));
            }
            self.rot[j] = rot;
            self.origin[j] = pos;
            // Compose with the fixed transform to the next frame.
            let (nr, np) = (&plan.next_rot[j], &plan.next_pos[j]);
            pos = add(&rotate(&rot, np), &pos);
            rot = by3!(|c| rotate(&rot, &nr[c]));
        }
        self.tool_pos = pos;
    }
}

/// R·v for a constant v.
#[inline(always)]
fn rotate<const W: usize>(r: &Rot<W>, v: &[f64; 3]) -> V3<W> {
    by3!(|a| r[2][a].mul_add(Lanes::splat(v[2]), r[1][a].mul_add(Lanes::splat(v[1]), r[0][a] * v[0])))
}

/// The k = min(m, n) rows that one-sided Jacobi rotates, each max(m, n) long.
type Rows<const W: usize> = [[Lanes<W>; MAX_DOF]; 6];

/// The task Jacobian (5.1) of a lane group into `a`, as the k = min(m, n) rows that one-sided
/// Jacobi rotates: its m rows (m ≤ n), or its n columns.
#[inline(always)]
fn jacobian_rows<const W: usize>(
    plan: &Plan,
    dims: Dims,
    f: &Frames<W>,
    col: &mut [[Lanes<W>; 6]; MAX_DOF],
    a: &mut Rows<W>,
) {
    let (n, m) = (dims.n, dims.m);
    // Columns: (z × (p − o), z) revolute, (z, 0) prismatic.
    for j in 0..n {
        let z = f.rot[j][2];
        let lin = if plan.revolute[j] { cross(&z, &sub(&f.tool_pos, &f.origin[j])) } else { z };
        match plan.task {
            Task::Planar => col[j][..2].copy_from_slice(&lin[..2]),
            Task::Position => col[j][..3].copy_from_slice(&lin),
            Task::Pose => {
                col[j][..3].copy_from_slice(&scale(&lin, Lanes::splat(plan.inv_l)));
                col[j][3..].copy_from_slice(&if plan.revolute[j] { z } else { [Lanes::zero(); 3] });
            }
        }
    }
    let (k, len) = dims.rotated();
    for i in 0..k {
        for x in 0..len {
            a[i][x] = if m <= n { col[x][i] } else { col[i][x] };
        }
    }
}

/// M1–M4 (3.7, 3.9–3.11) of the task Jacobian from its k singular values `sv`.
#[inline(always)]
fn kinematic_measures<const W: usize>(sv: &[Lanes<W>]) -> [Lanes<W>; 4] {
    let k = sv.len();
    let (mut smax, mut smin, mut prod, mut sum2) = (sv[0], sv[0], sv[0], sv[0] * sv[0]);
    for s in &sv[1..k] {
        smax = smax.max(*s);
        smin = smin.min(*s);
        prod = prod * *s;
        sum2 = s.mul_add(*s, sum2);
    }
    let zero = Lanes::zero();
    let m2 = smin.gt(zero).select(smax / smin, Lanes::splat(f64::INFINITY));
    // Kim–Khosla (3.10): (Π σᵢ)^(2/k) / (Σ σᵢ²/k); the power by vector operations where k
    // allows (1, 2, 4 exact; 3 and 6 by the vector cube root), else per lane, and through
    // logarithms where Π σᵢ would underflow or leave the cube root's range. The library's cube
    // root per lane took 2.2 % of REDIESTRO's samples on the AVX-512 EPYC (perf, the kernel's
    // example on one thread).
    let geo = match k {
        1 => prod * prod,
        2 => prod,
        3 => {
            let c = prod.cbrt();
            c * c
        }
        4 => prod.sqrt(),
        6 => prod.cbrt(),
        _ => zero,
    };
    let flat = smin.le(zero).or(sum2.le(zero));
    let in_range = Lanes::splat(CBRT_MIN).le(prod).and(prod.le(Lanes::splat(CBRT_MAX)));
    let vector = matches!(k, 1 | 2 | 3 | 4 | 6);
    if vector && !flat.or(in_range).not().any() {
        // Every lane is flat (M3 = 0) or has its power by vector operations: the lane loop's
        // arithmetic, a lane group at a time.
        return [prod, m2, flat.select(zero, geo / (sum2 / k as f64)), smin];
    }
    let mut m3 = zero;
    for l in 0..W {
        let (p, s2, lo) = (prod.0[l], sum2.0[l], smin.0[l]);
        m3.0[l] = if lo <= 0.0 || s2 <= 0.0 {
            0.0
        } else if (CBRT_MIN..=CBRT_MAX).contains(&p) {
            let g = if vector { geo.0[l] } else { p.powf(2.0 / k as f64) };
            g / (s2 / k as f64)
        } else {
            let logs: f64 = sv.iter().map(|s| s.0[l].ln()).sum();
            (2.0 / k as f64 * logs).exp() / (s2 / k as f64)
        };
    }
    [prod, m2, m3, smin]
}

/// Σ a[x]·b[x] over the first `len` entries, the even and the odd x in two sums: half the
/// latency of one chain of fused multiply–adds, which the rotation that needs it waits for.
#[inline(always)]
fn row_dot<const W: usize>(a: &[Lanes<W>; MAX_DOF], b: &[Lanes<W>; MAX_DOF], len: usize) -> Lanes<W> {
    let (mut even, mut odd) = (Lanes::zero(), Lanes::zero());
    let mut x = 0;
    while x + 1 < len {
        even = a[x].mul_add(b[x], even);
        odd = a[x + 1].mul_add(b[x + 1], odd);
        x += 2;
    }
    if x < len {
        even = a[x].mul_add(b[x], even);
    }
    even + odd
}

/// The pairs of one parallel Jacobi sweep over k indices, by the round-robin (circle) method:
/// k − 1 rounds (k even; k rounds for odd k) of disjoint pairs, each pair once. The rotations of
/// a round touch disjoint rows, so their tangents are computed side by side — instructions the
/// CPU overlaps, where the cyclic order (0,1), (0,2), … waits for each rotation in turn.
pub(crate) struct Rounds {
    /// Round r is `pairs[r][..width]`.
    pairs: [[(usize, usize); MAX_DOF / 2]; MAX_DOF],
    count: usize,
    /// Pairs a round: ⌊k/2⌋ (for odd k, one index of each round waits).
    width: usize,
}

impl Rounds {
    /// The rounds over `k` ≤ [`MAX_DOF`] indices; a `const fn`, so that a kernel made for a
    /// joint count at compile time reads its pairs as constants.
    pub(crate) const fn new(k: usize) -> Rounds {
        let big = k + k % 2;
        // The circle: index 0 fixed, the others (ring) turning one place a round.
        let mut ring = [0; MAX_DOF];
        let mut i = 0;
        while i + 1 < big {
            ring[i] = i + 1;
            i += 1;
        }
        let mut r = Rounds { pairs: [[(0, 0); MAX_DOF / 2]; MAX_DOF], count: 0, width: k / 2 };
        while r.count + 1 < big {
            let mut w = 0;
            let mut i = 0;
            while i < big / 2 {
                let a = if i == 0 { 0 } else { ring[i - 1] };
                let b = ring[big - 2 - i];
                if a < k && b < k {
                    r.pairs[r.count][w] = if a < b { (a, b) } else { (b, a) };
                    w += 1;
                }
                i += 1;
            }
            assert!(w == k / 2, "every round has ⌊k/2⌋ pairs");
            let last = ring[big - 2];
            let mut j = big - 2;
            while j > 0 {
                ring[j] = ring[j - 1];
                j -= 1;
            }
            ring[0] = last;
            r.count += 1;
        }
        r
    }

    /// The rounds in order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = &[(usize, usize)]> {
        self.pairs[..self.count].iter().map(|r| &r[..self.width])
    }
}

/// Whether the rotation of the pair (p, q) is skipped: its coupling g (γ of the rows' Gram
/// matrix, or a_pq) against the diagonal a (α or |a_pp|) and b (β or |a_qq|). Either test leaves
/// each of the final diagonal entries (σ², λ) within a few rounding errors of its limit:
/// - the classic one, g² ≤ `rel2`·ab: the pair is orthogonal to working precision;
/// - the second-order one, g² ≤ ε·min(a, b)·|b − a| with ε = 2⁻⁵³: the rotation would move a and
///   b by t·g, |t·g| ≤ g²/|b − a| ≤ ε·min(a, b), less than half a rounding of either. What the
///   pairs left unrotated change at the end is Σ_q g_pq²/(a_p − a_q) in each entry, at most
///   (k − 1)·ε of it: relative accuracy, the smallest σ and λ included. It ends the sweeps one
///   sweep earlier where the diagonal is well separated (|g| ≈ √ε·√(ab) suffices there, where
///   the classic test waits for the next sweep's |g| ≈ ε·√(ab)).
#[inline(always)]
fn negligible<const W: usize>(g: Lanes<W>, a: Lanes<W>, b: Lanes<W>, rel2: f64) -> super::lanes::Mask<W> {
    let g2 = g * g;
    // A NaN anywhere fails both tests: the rotation runs and the NaN reaches the result.
    g2.le(a * b * rel2).or(g2.le(a.min_ordered(b) * (b - a).abs() * (f64::EPSILON * 0.5)))
}

/// A plane rotation: tangent t, cosine c, sine s, and what it annihilates. The other pairs of
/// its round touch other rows, so their rotations are made from values it does not change and
/// could overlap its application — yet on the AVX2 EPYC they hardly do where each is applied as
/// soon as it is made (below: each cycle added to one rotation's chain shows in the time); one
/// more √ a rotation of M, off the chain, took the dynamic measures 1.036× the time, about half
/// of what its time on the divider would add if the divider were the limit. So the singular
/// values make a round's rotations before they turn any rows ([`singular_values`]). The
/// eigenvalues still apply each at once: the same order took the dynamic measures 1.10× the
/// time (planar3 1.04×), and applying each rotation of either loop only after the next is made
/// took the full set 1.04× (planar3 1.06×).
///
/// Its two square roots and one division cost 2 × 16.5 + 8.7 FMA slots on the AVX2 EPYC
/// (`vsqrtpd`, `vdivpd` on 4 lanes; they run beside the FMA pipes, not on them), and a second
/// pair of square roots and a division made beside them took 1.60× the time (the median of
/// alternating runs' fastest batches). Yet a rotation without square roots was not faster.
/// Measured in one process (two copies of the kernel, batches of REDIESTRO's 1024
/// configurations alternating ABBA, the median ratio of 100 pairs; repeated runs agreed within
/// 1–3 %): the Cayley form c = (D² − N²)/(D² + N²), s = 2ND/(D² + N²), with N/D a (2, 2) Padé
/// approximant of tan(θ/4) (one division, the same rotation counts, results within 2e-14)
/// took 1.033× the time; 0.974× with it in the singular values alone but 1.058× on planar3,
/// 1.013× in the eigenvalues alone, 1.051× with the (1, 1) approximant. Making the round's
/// rotations (in that form) before applying any took 1.27×.
///
/// What does limit it is the latency of each rotation's chain, from the late input γ (or a_pq)
/// through both roots and the division to the turned entries: two `vaddpd` of −0 on d and γ
/// (6 cycles more, same bits) took REDIESTRO 1.03× the time. So the chain is short here: γ
/// enters the first root through one fused multiply–add (the halves), the second root's
/// argument is one fused multiply–add after the first root (r·|d| + 2ρ, not e² + h² after e),
/// and t, c, s are each one product after the division (h·u, e·e, h·e made while it runs).
/// Against the form before (h = 2γ·sgn d, √(e² + h²), t = (h/(e·u))·u), in one process as
/// above: REDIESTRO 0.94–0.95× the time, planar3 0.97× (0.94–0.97× with the halves left out,
/// the same bits); blending the identity into the skipping lanes' inputs, before the chain,
/// instead of its outputs took 1.04×, and a second division (1/e beside the second root)
/// 1.02×.
///
/// On the AVX-512 EPYC (Zen 5) the chain shows in the profile (perf's cpu-clock samples of
/// `examples/batch_kernel` on REDIESTRO, one thread; the VM gives no hardware counters): 87 %
/// of the samples fall in [`evaluate_avx512`] and about 22 % of them on the instruction right
/// after a `vsqrtpd` (14 %) or a `vdivpd` (7.5 %) of this chain, retirement waiting on them
/// (by inlined function: [`row_dot`] about 28 %, this constructor 26 %, [`rotate_sym`] 10 %,
/// [`turn_rows`] 9 %). Valgrind counts 8100 instructions a configuration on the AVX2 path (its
/// CPUID hides AVX-512); an estimated 5100 on AVX-512 at the measured rate would be 1.9 a cycle. Yet shortening the chain by more arithmetic
/// did not pay there (batches alternating in one process, the median pair ratio, one thread):
/// the second root and the division by `vrsqrt14pd` and `vrcp14pd`, each with one
/// fourth-order correction (results within 1e-14), took REDIESTRO 1.10× the time (planar3
/// 1.09×), the first root that way too 1.20× (1.17×); every rotation made and blended with the
/// identity, without the early out where every lane skips, 1.135× (1.143×).
///
/// Nor did leaving out the roots where the rotation is small: on the AVX2 EPYC (Zen 3), the lanes
/// with |γ/d| < 10⁻³ taking t = q − q³ + 2q⁵ and c = 1 − t²/2 + 3t⁴/8 (q = γ/d: one division,
/// exact to rounding; the other lanes the roots, and both blended where a group mixes them, so
/// that a lane's bits do not depend on its neighbours) left the sweep and rotation counts as
/// they were and took REDIESTRO 0.94× its share of the FMA peak (27.2–27.5 % against
/// 28.1–29.7 %, five alternating 1 s runs of the kernel's example, one thread), planar3 0.96×.
/// And the roots of only the register half (4 lanes on AVX2) that has rotating lanes would save
/// little: of REDIESTRO's rotations made there (50 million counted), 7.1 % had a half whose 4
/// lanes all skip, and 12 % of the lanes of a made rotation skip.
#[derive(Clone, Copy)]
struct Rotation<const W: usize> {
    t: Lanes<W>,
    cs: CosSin<W>,
    g: Lanes<W>,
}

/// A plane rotation's cosine and sine: what turns the entries of its two rows.
#[derive(Clone, Copy)]
struct CosSin<const W: usize> {
    c: Lanes<W>,
    s: Lanes<W>,
}

impl<const W: usize> Rotation<W> {
    /// The rotation that annihilates g against the difference d (β − α or a_qq − a_pp), the
    /// identity in the lanes that `skip` (no blend where none does); none where every lane skips.
    #[inline(always)]
    fn new(d: Lanes<W>, g: Lanes<W>, skip: super::lanes::Mask<W>) -> Option<Self> {
        let skipping = skip.lanes_set();
        if skipping == super::lanes::Mask::<W>::FULL {
            return None;
        }
        // In halves, so that the late input γ enters the first root through one fused
        // multiply–add: with h = sgn(d)·γ, ρ = d²/4 + γ², r = √ρ, e = |d|/2 + r and
        // u = √(e² + h²) = √(r·|d| + 2ρ): the tangent t = h/e (the smaller root of
        // t² + (d/γ)·t − 1 = 0, sgn 0 = +1), c = 1/√(1 + t²) = e/u, s = c·t = h/u — one division
        // for all three, 1/(e·u). Every product waiting for that division is made before it.
        let h = d.lt_zero().select(-g, g);
        let half = d * 0.5;
        let rho = g.mul_add(g, half * half);
        let r = rho.sqrt();
        let e = half.abs() + r;
        let u = r.mul_add(d.abs(), rho + rho).sqrt();
        let inv = Lanes::splat(1.0) / (e * u);
        let (t, c, s) = (h * u * inv, e * e * inv, h * e * inv);
        if skipping == 0 {
            return Some(Rotation { t, cs: CosSin { c, s }, g });
        }
        let (one, zero) = (Lanes::splat(1.0), Lanes::zero());
        Some(Rotation { t: skip.select(zero, t), cs: CosSin { c: skip.select(one, c), s: skip.select(zero, s) }, g })
    }
}

impl<const W: usize> CosSin<W> {
    /// The pair (x, y) turned: (c·x − s·y, s·x + c·y).
    #[inline(always)]
    fn turn(&self, x: Lanes<W>, y: Lanes<W>) -> (Lanes<W>, Lanes<W>) {
        (self.c.mul_add(x, -(self.s * y)), self.s.mul_add(x, self.c * y))
    }
}

/// Singular values of the `k` rows of each of `rows` (each row `len` long) by one-sided Jacobi
/// rotations (Hestenes), the algorithm of [`crate::linalg::singular_values`] in round-robin
/// order with the skip test [`negligible`], the groups side by side: each round of one, then the
/// same round of the next. Where a round has more than one pair, all of its rotations (every
/// group's) are made before any turns its rows, so that their chains from γ through the roots
/// and the division overlap. In one process on the AVX2 EPYC (against the kernel before: batches
/// of REDIESTRO's 1024 configurations alternating ABBA, the median of 200 pair ratios, the same
/// bits), the kinematic measures alone (FK, J, singular values) took 0.90× the time and the full
/// set 0.96× in the faster half of the pairs; in the slower half, where the shared machine ran at
/// about 2/3 of its speed, 0.92× and 1.00–1.01×. planar3, with one pair a round, turns each as it
/// is made (the same order took its kinematic measures 1.06×). On the AVX-512 EPYC (Zen 5)
/// turning each rotation as it is made took REDIESTRO 1.00× the time (the same bits). A group
/// stops after its first sweep without rotations, as it would alone. `rows` are overwritten.
///
/// Fewer sweeps by preconditioning do not pay for themselves here: in a NumPy model of this loop
/// (its order and skip test, which reproduces the kernel's 5.29 sweeps and 56.4 rotations a
/// configuration on Pinocchio's Jacobians of random REDIESTRO configurations), a QR
/// factorization with column pivoting first left 4.50 sweeps and 45 rotations, about one
/// sweep's arithmetic saved for about one sweep's arithmetic spent on the QR.
///
/// Nor did one pass over a round's rows that turns them and sums the next round's γ (and, at a
/// sweep's end, the squared norms) in row_dot's order, each row loaded once instead of twice:
/// the same bits, and on the AVX-512 EPYC REDIESTRO took 1.05× the time (the median of 30
/// alternating 0.4 s runs of the kernel's example, one thread; 0.67–1.69×).
#[inline(always)]
fn singular_values<const W: usize, const S: usize, const ON: bool>(
    rows: &mut [Rows<W>; S],
    k: usize,
    len: usize,
    rounds: &Rounds,
    work: &mut Tally<W, ON>,
) -> [[Lanes<W>; 6]; S] {
    let zero = Lanes::<W>::zero();
    let mut norms = [[zero; 6]; S];
    // Groups still sweeping; lanes that have not yet had a sweep without rotations.
    let mut active = [true; S];
    let mut running = [super::lanes::Mask::all(true); S];
    // A round's rotations, and whether each was made (not skipped in every lane).
    let mut turns = [[CosSin { c: zero, s: zero }; MAX_DOF / 2]; S];
    let mut made = [[false; MAX_DOF / 2]; S];
    for _sweep in 0..60 {
        for g in (0..S).filter(|&g| active[g]) {
            for i in 0..k {
                norms[g][i] = row_dot(&rows[g][i], &rows[g][i], len);
            }
            Tally::<W, ON>::add(&mut work.svd_sweeps, running[g]);
        }
        let mut turned = [super::lanes::Mask::all(false); S];
        let mut rotated = [false; S];
        for round in rounds.iter() {
            // With more than one pair a round, the round's rotations of every group are all
            // made before any turns its rows (the pairs are disjoint, so none reads what
            // another turns), so that their chains overlap; one pair is turned as it is made.
            let later = round.len() > 1;
            for g in (0..S).filter(|&g| active[g]) {
                for (i, &(p, q)) in round.iter().enumerate() {
                    let (alpha, beta) = (norms[g][p], norms[g][q]);
                    let gamma = row_dot(&rows[g][p], &rows[g][q], len);
                    let skip = negligible(gamma, alpha, beta, 1e-30);
                    Tally::<W, ON>::add(&mut work.svd_rotations, skip.not());
                    if ON {
                        turned[g] = turned[g].or(skip.not());
                    }
                    made[g][i] = false;
                    let Some(r) = Rotation::new(beta - alpha, gamma, skip) else {
                        continue;
                    };
                    rotated[g] = true;
                    norms[g][p] = (-r.t).mul_add(r.g, alpha);
                    norms[g][q] = r.t.mul_add(r.g, beta);
                    if later {
                        (turns[g][i], made[g][i]) = (r.cs, true);
                    } else {
                        turn_rows(&mut rows[g], len, p, q, &r.cs);
                    }
                }
            }
            if later {
                for g in (0..S).filter(|&g| active[g]) {
                    for (i, &(p, q)) in round.iter().enumerate() {
                        if made[g][i] {
                            turn_rows(&mut rows[g], len, p, q, &turns[g][i]);
                        }
                    }
                }
            }
        }
        for g in 0..S {
            if ON {
                running[g] = running[g].and(turned[g]);
            }
            active[g] &= rotated[g];
        }
        if !active.iter().any(|&a| a) {
            break;
        }
    }
    let mut sv = [[zero; 6]; S];
    for (sv, a) in sv.iter_mut().zip(rows.iter()) {
        for i in 0..k {
            sv[i] = row_dot(&a[i], &a[i], len).sqrt();
        }
    }
    sv
}

/// Rows p < q of `a` (each `len` long) turned by `r`.
#[inline(always)]
fn turn_rows<const W: usize>(a: &mut Rows<W>, len: usize, p: usize, q: usize, r: &CosSin<W>) {
    let (lo, hi) = a.split_at_mut(q);
    for (x, y) in lo[p][..len].iter_mut().zip(hi[0][..len].iter_mut()) {
        (*x, *y) = r.turn(*x, *y);
    }
}

/// The mass matrix by the composite-rigid-body algorithm, as [`crate::dynamics::mass_matrix_with`]:
/// for each joint j from the tip, the momentum (f, n about the base origin) of the composite of
/// links j…n moving with joint j's unit twist (ω_j, v_j), projected on every joint i ≤ j:
/// Mᵢⱼ = ωᵢ·n + vᵢ·f, with (ω, v) = (z, o × z) revolute and (0, z) prismatic. Only the upper
/// triangle (i ≤ j) is written: the DCI and the eigenvalues read nothing else.
#[inline(always)]
fn mass_matrix<const W: usize>(
    plan: &Plan,
    n: usize,
    fr: &Frames<W>,
    twist: &mut [[V3<W>; 2]; MAX_DOF],
    m: &mut Sym<W>,
) {
    let zero = Lanes::<W>::zero();
    for j in 0..n {
        let z = fr.rot[j][2];
        twist[j] = if plan.revolute[j] { [z, cross(&fr.origin[j], &z)] } else { [[zero; 3], z] };
    }
    // Composite first moment h = Σ m c and inertia about the base origin (xx, yy, zz, xy, xz, yz).
    let mut h = [zero; 3];
    let mut io = [zero; 6];
    for j in (0..n).rev() {
        let r = &fr.rot[j];
        let mass = plan.mass[j];
        let c = add(&rotate(r, &plan.com[j]), &fr.origin[j]);
        h = add(&h, &scale(&c, Lanes::splat(mass)));
        // R·I·Rᵀ, upper triangle, plus the parallel-axis term m(|c|² 1 − c cᵀ).
        let ri: Rot<W> = by3!(|col| rotate(r, &plan.inertia[j][col]));
        let mc = scale(&c, Lanes::splat(mass));
        let c2 = dot(&c, &c) * mass;
        io[0] = io[0] + world(&ri, r, 0, 0) + (c2 - mc[0] * c[0]);
        io[1] = io[1] + world(&ri, r, 1, 1) + (c2 - mc[1] * c[1]);
        io[2] = io[2] + world(&ri, r, 2, 2) + (c2 - mc[2] * c[2]);
        io[3] = io[3] + world(&ri, r, 0, 1) - mc[0] * c[1];
        io[4] = io[4] + world(&ri, r, 0, 2) - mc[0] * c[2];
        io[5] = io[5] + world(&ri, r, 1, 2) - mc[1] * c[2];
        let [w, v] = twist[j];
        let f = add(&scale(&v, Lanes::splat(plan.composite_mass[j])), &cross(&w, &h));
        let iw = [
            io[4].mul_add(w[2], io[3].mul_add(w[1], io[0] * w[0])),
            io[5].mul_add(w[2], io[1].mul_add(w[1], io[3] * w[0])),
            io[2].mul_add(w[2], io[5].mul_add(w[1], io[4] * w[0])),
        ];
        let nm = add(&iw, &cross(&h, &v));
        for i in 0..=j {
            let [wi, vi] = &twist[i];
            let mij = if plan.revolute[i] { dot(wi, &nm) + dot(vi, &f) } else { dot(vi, &f) };
            m[i][j] = mij;
        }
    }
}

/// Entry (a, b) of (R·I)·Rᵀ from R·I and R.
#[inline(always)]
fn world<const W: usize>(ri: &Rot<W>, r: &Rot<W>, a: usize, b: usize) -> Lanes<W> {
    ri[2][a].mul_add(r[2][b], ri[1][a].mul_add(r[1][b], ri[0][a] * r[0][b]))
}

/// The DCI with Q = I (4.9–4.12): ½ Σ_{i≤j} Eᵢⱼ², E = M − (tr M / n) I.
#[inline(always)]
fn dci<const W: usize>(m: &Sym<W>, n: usize) -> Lanes<W> {
    let mut tr = Lanes::zero();
    for i in 0..n {
        tr = tr + m[i][i];
    }
    let eps = tr / n as f64;
    let mut s = Lanes::zero();
    for i in 0..n {
        let e = m[i][i] - eps;
        s = e.mul_add(e, s);
        for j in i + 1..n {
            s = m[i][j].mul_add(m[i][j], s);
        }
    }
    s * 0.5
}

/// The smallest and largest eigenvalue of each symmetric matrix of `ms` (its upper triangle,
/// i ≤ j) by cyclic Jacobi rotations, the algorithm of [`crate::linalg::symmetric_eigenvalues`]
/// in round-robin order with the skip test [`negligible`], the matrices side by side: each round
/// of one, then the same round of the next. A matrix stops after its first sweep without
/// rotations, as it would alone; its lanes that converged earlier take identity rotations. The
/// upper triangles are overwritten.
///
/// Each rotation is applied as soon as it is made: on the AVX-512 EPYC (Zen 5), making all of
/// a round's rotations first (then applying them, as [`singular_values`] does) took REDIESTRO
/// 1.41× the time and planar3 1.61× (the same bits; batches alternating in one process, the
/// median pair ratio). In the NumPy model of [`singular_values`]' doc, one-sided Jacobi on the
/// pivoted Cholesky factor of M took 4.98 sweeps and 70 rotations against these two-sided
/// rotations' 5.41 and 80.7, each rotation dearer (two rows of n turned and a dot product,
/// against the n − 2 pairs of entries here).
#[inline(always)]
fn eigenvalue_ranges<const W: usize, const S: usize, const ON: bool>(
    ms: &mut [Sym<W>; S],
    n: usize,
    rounds: &Rounds,
    work: &mut Tally<W, ON>,
) -> [(Lanes<W>, Lanes<W>); S] {
    // Matrices still sweeping; lanes that have not yet had a sweep without rotations.
    let mut active = [true; S];
    let mut running = [super::lanes::Mask::all(true); S];
    for _sweep in 0..60 {
        let mut turned = [super::lanes::Mask::all(false); S];
        let mut rotated = [false; S];
        for round in rounds.iter() {
            for g in (0..S).filter(|&g| active[g]) {
                let m = &mut ms[g];
                for &(p, q) in round {
                    let (app, aqq, apq) = (m[p][p], m[q][q], m[p][q]);
                    let skip = negligible(apq, app.abs(), aqq.abs(), 1e-32);
                    Tally::<W, ON>::add(&mut work.eig_rotations, skip.not());
                    if ON {
                        turned[g] = turned[g].or(skip.not());
                    }
                    if let Some(r) = Rotation::new(aqq - app, apq, skip) {
                        rotated[g] = true;
                        rotate_sym(m, n, p, q, &r);
                    }
                }
            }
        }
        for g in 0..S {
            if ON && active[g] {
                Tally::<W, ON>::add(&mut work.eig_sweeps, running[g]);
                running[g] = running[g].and(turned[g]);
            }
            active[g] &= rotated[g];
        }
        if !active.iter().any(|&a| a) {
            break;
        }
    }
    // A loop, not `std::array::from_fn`: that closure was not inlined, and ran on SSE2 outside
    // the kernel's instruction set (1.8 % of planar3's samples, perf, the kernel's example).
    let mut ranges = [(Lanes::zero(), Lanes::zero()); S];
    for (range, m) in ranges.iter_mut().zip(ms.iter()) {
        let (mut lo, mut hi) = (m[0][0], m[0][0]);
        for i in 1..n {
            lo = lo.min(m[i][i]);
            hi = hi.max(m[i][i]);
        }
        *range = (lo, hi);
    }
    ranges
}

/// One Jacobi rotation of the upper triangle of `m` in the plane (p, q), p < q: the diagonal
/// a_pp − t·a_pq, a_qq + t·a_pq, a_pq zero (unchanged in the lanes that skip, t = 0 there), and
/// the n − 2 other entries of rows p and q turned.
#[inline(always)]
fn rotate_sym<const W: usize>(m: &mut Sym<W>, n: usize, p: usize, q: usize, r: &Rotation<W>) {
    let (app, aqq, apq) = (m[p][p], m[q][q], m[p][q]);
    // (m_kp, m_kq) for k ∉ {p, q}, where the upper triangle holds them.
    for k in 0..p {
        (m[k][p], m[k][q]) = r.cs.turn(m[k][p], m[k][q]);
    }
    for k in p + 1..q {
        (m[p][k], m[k][q]) = r.cs.turn(m[p][k], m[k][q]);
    }
    for k in q + 1..n {
        (m[p][k], m[q][k]) = r.cs.turn(m[p][k], m[q][k]);
    }
    m[p][p] = (-r.t).mul_add(apq, app);
    m[q][q] = r.t.mul_add(apq, aqq);
    m[p][q] = r.t.eq(Lanes::zero()).select(apq, Lanes::zero());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{planar3, rediestro};
    use crate::util::SplitMix64;

    /// The kernel on `S` groups of `W` lanes, made for the robot's shape (`FIXED`, through
    /// [`evaluate_shapes`]) or reading it from the plan.
    fn run<const W: usize, const S: usize, const FIXED: bool>(robot: &Robot, qs: &[f64]) -> (Vec<Eval>, Work) {
        let count = qs.len() / robot.dof();
        let mut out = Vec::with_capacity(count);
        let (plan, o) = (Plan::new(robot), &mut out.spare_capacity_mut()[..count]);
        let work = if FIXED {
            evaluate_shapes::<W, S, S, true>(&plan, qs, Outputs::ALL, o)
        } else {
            evaluate_lanes::<W, S, true, 0, 0>(&plan, qs, Outputs::ALL, o)
        }
        .expect("finite configurations");
        // SAFETY: the kernel wrote every record.
        unsafe { out.set_len(count) };
        (out, work)
    }

    /// Every shape (lanes × groups side by side, the robot's sizes read from the plan or made
    /// at compile time) gives every configuration the same bits as one lane does: the lanes
    /// never mix, a converged lane's identity rotations change nothing, and the constant sizes
    /// change no rounding; and the same counts of sweeps and rotations. The batches hold exactly
    /// singular configurations at every lane position and end in a partial group.
    #[test]
    fn every_lane_shape_gives_the_same_bits() {
        let mut rng = SplitMix64::new(11);
        // Three shapes that evaluate_shapes makes at compile time: 3 joints in the plane, 7 and 6
        // joints for the pose (REDIESTRO's first six).
        let mut six = rediestro();
        six.joints.truncate(6);
        (six.name, six.home) = ("rediestro6".into(), None);
        for robot in [planar3(), rediestro(), six] {
            let n = robot.dof();
            assert!(matches!((n, robot.task_dim()), (3, 2) | (7, 6) | (6, 6)));
            let ranges = robot.joint_ranges();
            let mut qs = Vec::new();
            for i in 0..96 + 3 {
                let singular = i % 9 == 0 && robot.name == "planar3";
                for [lo, hi] in &ranges {
                    qs.push(if singular { 0.0 } else { rng.range(*lo, *hi) });
                }
            }
            let (one, alone) = run::<1, 1, false>(&robot, &qs);
            // Sweeps and rotations are counted lane by lane: on 96 configurations (whole groups
            // at every shape) each shape counts what the configurations do alone.
            let whole = &qs[..96 * n];
            let alone96 = run::<1, 1, false>(&robot, whole).1;
            assert!(alone.svd_rotations > 0 && alone.eig_rotations > 0);
            for (w, work) in [
                ("2 × 2", run::<2, 2, false>(&robot, whole).1),
                ("4 × 2", run::<4, 2, false>(&robot, whole).1),
                ("8 × 2", run::<8, 2, false>(&robot, whole).1),
                ("8 × 4", run::<8, 4, false>(&robot, whole).1),
                ("8 × 2 made for the shape", run::<8, 2, true>(&robot, whole).1),
                ("8 × 4 made for the shape", run::<8, 4, true>(&robot, whole).1),
                ("8 × 6 made for the shape", run::<8, 6, true>(&robot, whole).1),
            ] {
                assert_eq!(work, alone96, "{}: counts on {w} lanes × groups", robot.name);
            }
            for (name, (other, _)) in [
                ("2 × 2", run::<2, 2, false>(&robot, &qs)),
                ("4 × 2", run::<4, 2, false>(&robot, &qs)),
                ("8 × 2", run::<8, 2, false>(&robot, &qs)),
                ("8 × 4", run::<8, 4, false>(&robot, &qs)),
                ("8 × 2 made for the shape", run::<8, 2, true>(&robot, &qs)),
                ("8 × 4 made for the shape", run::<8, 4, true>(&robot, &qs)),
                ("8 × 6 made for the shape", run::<8, 6, true>(&robot, &qs)),
            ] {
                for (i, (a, b)) in one.iter().zip(&other).enumerate() {
                    let bits = |e: &Eval| {
                        e.position
                            .iter()
                            .chain(&e.m)
                            .chain([&e.dci, &e.cond_m])
                            .map(|x| x.to_bits())
                            .collect::<Vec<_>>()
                    };
                    assert_eq!(
                        bits(a),
                        bits(b),
                        "{}: configuration {i} ({:?}) on {name} lanes × groups",
                        robot.name,
                        &qs[i * n..(i + 1) * n]
                    );
                }
            }
            if robot.name == "planar3" {
                assert!(one[0].m[1] == f64::INFINITY && one[0].m[0] == 0.0 && one[0].m[2] == 0.0 && one[0].m[3] == 0.0);
            }
        }
    }
}
