//! Rigid-body dynamics M(q)q̈ + C(q, q̇)q̇ + g(q) = τ (4.1): Newton–Euler inverse dynamics (RNEA),
//! the composite-rigid-body mass matrix (CRBA), forward dynamics and exact derivatives by dual
//! numbers through the same recursion.

use crate::error::Result;
use crate::kinematics::{Chain, forward, motion};
use crate::linalg::Cholesky;
use crate::robot::{JointKind, Robot};
use crate::spatial::{Real, lift};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use num_dual::Dual64;

/// Link inertial data in base coordinates for one configuration.
#[derive(Clone, Debug)]
pub struct WorldInertia<T: Real> {
    mass: T,
    com: Vector3<T>,
    /// Inertia about the centre of mass, base axes.
    inertia: Matrix3<T>,
}

/// Every link's mass properties in base coordinates: computed once per configuration and shared
/// by the recursions that need them ([`inverse_dynamics_with`], [`mass_matrix_with`]).
pub fn world_inertias<T: Real>(robot: &Robot, chain: &Chain<T>) -> Vec<WorldInertia<T>> {
    robot
        .joints
        .iter()
        .zip(&chain.joint)
        .map(|(j, f)| {
            let i: Matrix3<T> = j.inertial.inertia.map(lift);
            WorldInertia {
                mass: lift(j.inertial.mass),
                com: f.apply(&j.inertial.com.map(lift)),
                inertia: f.rot * i * f.rot.transpose(),
            }
        })
        .collect()
}

/// [`world_inertias`] of [`chain_along`](crate::kinematics::chain_along)`(robot, chain, k)` (q
/// seeded on joint k), from the f64 ones: links before k do not move; joint k carries the later
/// ones rigidly, so their centres of mass move as points, ∂c/∂q_k = z_k × (c − o_k) (revolute)
/// or z_k (prismatic), and their inertias as ∂I/∂q_k = \[z_k\]× I − I \[z_k\]× (revolute) or 0.
pub fn world_inertias_along(
    robot: &Robot,
    chain: &Chain<f64>,
    bodies: &[WorldInertia<f64>],
    k: usize,
) -> Vec<WorldInertia<Dual64>> {
    let z = chain.joint[k].rot.column(2).into_owned();
    let o = chain.joint[k].pos;
    let revolute = robot.joints[k].kind == JointKind::Revolute;
    let zx = z.cross_matrix();
    bodies
        .iter()
        .enumerate()
        .map(|(j, b)| {
            let (dc, di) = if j < k {
                (Vector3::zeros(), Matrix3::zeros())
            } else if revolute {
                (z.cross(&(b.com - o)), zx * b.inertia - b.inertia * zx)
            } else {
                (z, Matrix3::zeros())
            };
            WorldInertia {
                mass: Dual64::from(b.mass),
                com: Vector3::from_fn(|a, _| Dual64::new(b.com[a], dc[a])),
                inertia: Matrix3::from_fn(|a, c| Dual64::new(b.inertia[(a, c)], di[(a, c)])),
            }
        })
        .collect()
}

/// Inverse dynamics τ = M(q)q̈ + C(q, q̇)q̇ + g(q) by the recursive Newton–Euler algorithm
/// (§5.4), with gravity when `with_gravity`.
pub fn inverse_dynamics<T: Real>(robot: &Robot, q: &[T], qd: &[T], qdd: &[T], with_gravity: bool) -> DVector<T> {
    let chain = forward(robot, q);
    inverse_dynamics_at(robot, &chain, qd, qdd, with_gravity)
}

/// [`inverse_dynamics`] for a configuration whose frames are already known.
pub fn inverse_dynamics_at<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    qd: &[T],
    qdd: &[T],
    with_gravity: bool,
) -> DVector<T> {
    inverse_dynamics_with(robot, chain, &world_inertias(robot, chain), qd, qdd, with_gravity)
}

/// [`inverse_dynamics`] with the frames and the links' world inertias already known.
pub fn inverse_dynamics_with<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    bodies: &[WorldInertia<T>],
    qd: &[T],
    qdd: &[T],
    with_gravity: bool,
) -> DVector<T> {
    let n = robot.dof();
    let g: Vector3<T> = if with_gravity { robot.gravity.map(lift) } else { Vector3::zeros() };
    // A base accelerating at −g is equivalent to gravity acting on every link.
    let m = motion(robot, chain, qd, qdd, -g);
    let mut tau = DVector::zeros(n);
    let (mut f, mut nn) = (Vector3::zeros(), Vector3::zeros());
    for i in (0..n).rev() {
        let b = &bodies[i];
        let o = chain.joint[i].pos;
        let c = b.com - o;
        let (w, dw) = (m[i].omega, m[i].alpha);
        let ac = m[i].accel + dw.cross(&c) + w.cross(&w.cross(&c));
        let fi = ac * b.mass;
        // Moment about this joint's origin; f, nn hold the wrench the next link exerts at its origin.
        let next_o = if i + 1 < n { chain.joint[i + 1].pos } else { o };
        nn = b.inertia * dw + w.cross(&(b.inertia * w)) + c.cross(&fi) + nn + (next_o - o).cross(&f);
        f = fi + f;
        let z = chain.joint[i].rot.column(2).into_owned();
        tau[i] = match robot.joints[i].kind {
            JointKind::Revolute => z.dot(&nn),
            JointKind::Prismatic => z.dot(&f),
        };
    }
    tau
}

/// The mass matrix M(q) by the composite-rigid-body algorithm: the momentum of links j…n when
/// joint j alone accelerates at unit rate, projected on every joint i ≤ j.
pub fn mass_matrix<T: Real>(robot: &Robot, q: &[T]) -> DMatrix<T> {
    mass_matrix_at(robot, &forward(robot, q))
}

/// [`mass_matrix`] for a configuration whose frames are already known.
pub fn mass_matrix_at<T: Real>(robot: &Robot, chain: &Chain<T>) -> DMatrix<T> {
    mass_matrix_with(robot, chain, &world_inertias(robot, chain))
}

/// [`mass_matrix`] with the frames and the links' world inertias already known.
pub fn mass_matrix_with<T: Real>(robot: &Robot, chain: &Chain<T>, bodies: &[WorldInertia<T>]) -> DMatrix<T> {
    let n = robot.dof();
    let mut m = DMatrix::zeros(n, n);
    // Composite of links j…n about the base origin: mass, first moment h = Σ m c, inertia I_O.
    let (mut mass, mut h, mut io) = (T::zero(), Vector3::zeros(), Matrix3::zeros());
    for j in (0..n).rev() {
        let b = &bodies[j];
        mass += b.mass;
        h += b.com * b.mass;
        io += b.inertia + (Matrix3::identity() * b.com.norm_squared() - b.com * b.com.transpose()) * b.mass;
        let zj = chain.joint[j].rot.column(2).into_owned();
        let oj = chain.joint[j].pos;
        // Spatial velocity of the composite: ω and the velocity of the body point at the origin.
        let (w, v) = match robot.joints[j].kind {
            JointKind::Revolute => (zj, oj.cross(&zj)),
            JointKind::Prismatic => (Vector3::zeros(), zj),
        };
        let lin = v * mass + w.cross(&h);
        let ang = io * w + h.cross(&v);
        for i in 0..=j {
            let zi = chain.joint[i].rot.column(2).into_owned();
            let mij = match robot.joints[i].kind {
                JointKind::Revolute => zi.dot(&(ang - chain.joint[i].pos.cross(&lin))),
                JointKind::Prismatic => zi.dot(&lin),
            };
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        }
    }
    m
}

/// The bias vector b(q, q̇) = C(q, q̇)q̇ + g(q).
pub fn bias<T: Real>(robot: &Robot, q: &[T], qd: &[T]) -> DVector<T> {
    inverse_dynamics(robot, q, qd, &vec![T::zero(); robot.dof()], true)
}

/// The gravity torques g(q).
pub fn gravity<T: Real>(robot: &Robot, q: &[T]) -> DVector<T> {
    let z = vec![T::zero(); robot.dof()];
    inverse_dynamics(robot, q, &z, &z, true)
}

/// Forward dynamics q̈ = M⁻¹(τ − C q̇ − g) (4.61), by Cholesky.
pub fn forward_dynamics<T: Real>(robot: &Robot, q: &[T], qd: &[T], tau: &[T]) -> Result<DVector<T>> {
    let chain = forward(robot, q);
    let m = mass_matrix_at(robot, &chain);
    let b = inverse_dynamics_at(robot, &chain, qd, &vec![T::zero(); robot.dof()], true);
    let rhs = DVector::from_column_slice(tau) - b;
    Ok(Cholesky::new(&m, "mass matrix")?.solve(&rhs))
}

/// Seeds a dual vector: x + ε·e_k.
pub(crate) fn seeded(x: &[f64], k: usize) -> Vec<Dual64> {
    x.iter().enumerate().map(|(i, &v)| Dual64::new(v, if i == k { 1.0 } else { 0.0 })).collect()
}

/// Exact partial derivatives of inverse dynamics: (∂ID/∂q, ∂ID/∂q̇) at (q, q̇, q̈), with gravity.
pub fn inverse_dynamics_derivatives(robot: &Robot, q: &[f64], qd: &[f64], qdd: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let chain = forward(robot, q);
    inverse_dynamics_derivatives_with(robot, &chain, &world_inertias(robot, &chain), qd, qdd)
}

/// [`inverse_dynamics_derivatives`] with the frames and world inertias known: row l of both is
/// the [`power_gradient`] with ν = e_l, whose velocity field is U_i = S_l for i ≥ l and 0 below,
/// so the ν-free parts of the sweep (V, A, the net wrenches) are shared by all n rows: O(n²)
/// spatial products in f64, no dual numbers.
pub fn inverse_dynamics_derivatives_with(
    robot: &Robot,
    chain: &Chain<f64>,
    bodies: &[WorldInertia<f64>],
    qd: &[f64],
    qdd: &[f64],
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = robot.dof();
    let zero: Spatial<f64> = (Vector3::zeros(), Vector3::zeros());
    let g: Vector3<f64> = robot.gravity;
    // Forward sweep, per joint: S_i, V_i, I_iV_i, c_V, c_A, c_V × V_{i−1} and the net wrench
    // F_i, summed below into ΣF over links ≥ i.
    struct Link {
        s: Spatial<f64>,
        vel: Spatial<f64>,
        mom: Spatial<f64>,
        c_v: Spatial<f64>,
        c_a: Spatial<f64>,
        c_vv: Spatial<f64>,
        fc: Spatial<f64>,
    }
    let (mut v, mut a) = (zero, (Vector3::zeros(), -g));
    let mut links: Vec<Link> = Vec::with_capacity(n);
    for i in 0..n {
        let s = joint_axis(robot, chain, i);
        let c_v = cross_motion(&s, &v);
        let (c_a, c_vv) = (cross_motion(&s, &a), cross_motion(&c_v, &v));
        let sv = (s.0 * qd[i], s.1 * qd[i]);
        let cvel = cross_motion(&v, &sv);
        v = add(&v, &sv);
        a = (a.0 + s.0 * qdd[i] + cvel.0, a.1 + s.1 * qdd[i] + cvel.1);
        let h = bodies[i].apply(&v);
        let fc = add(&bodies[i].apply(&a), &cross_force(&v, &h));
        links.push(Link { s, vel: v, mom: h, c_v, c_a, c_vv, fc });
    }
    for k in (0..n.saturating_sub(1)).rev() {
        links[k].fc = add(&links[k].fc, &links[k + 1].fc);
    }
    let (mut dq, mut dqd) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    for l in 0..n {
        let u = &links[l].s;
        // Backward sums over links i ≥ max(k, l) of I_iU and of the W-term.
        let (mut pc, mut wc) = (zero, zero);
        for k in (0..n).rev() {
            let lk = &links[k];
            if k >= l {
                let b = &bodies[k];
                let iu = b.apply(u);
                let kk = cross_force(u, &lk.mom);
                let nn = b.apply(&cross_motion(&lk.vel, u));
                let gg = cross_force(&lk.vel, &iu);
                pc = add(&pc, &iu);
                wc = (wc.0 + kk.0 + nn.0 - gg.0, wc.1 + kk.1 + nn.1 - gg.1);
            }
            // c_U = S_k × U_{k−1}: U_{k−1} = S_l for k > l.
            let c_u = if k > l { cross_motion(&lk.s, u) } else { zero };
            dq[(l, k)] = pair(&lk.c_v, &wc) + pair(&lk.c_vv, &pc) - pair(&c_u, &lk.fc) - pair(&lk.c_a, &pc);
            dqd[(l, k)] = -pair(&lk.s, &wc) - 2.0 * pair(&lk.c_v, &pc);
        }
    }
    (dq, dqd)
}

/// ∂M/∂q_k for every k, exact.
pub fn mass_matrix_derivatives(robot: &Robot, q: &[f64]) -> Vec<DMatrix<f64>> {
    let chain = forward(robot, q);
    mass_matrix_derivatives_with(robot, &chain, &world_inertias(robot, &chain))
}

/// A composite rigid body in base coordinates: mass, first moment h = Σ m c and inertia about
/// the base origin.
#[derive(Clone, Copy, Debug)]
struct Composite<T: Real> {
    mass: T,
    h: Vector3<T>,
    io: Matrix3<T>,
}

impl<T: Real> Composite<T> {
    fn add(&self, b: &WorldInertia<T>) -> Self {
        let io = Matrix3::identity() * b.com.norm_squared() - b.com * b.com.transpose();
        Self { mass: self.mass + b.mass, h: self.h + b.com * b.mass, io: self.io + b.inertia + io * b.mass }
    }

    /// The spatial momentum of a motion (ω; v_O): (I_O ω + h × v_O; m v_O + ω × h).
    fn apply(&self, v: &Spatial<T>) -> Spatial<T> {
        (self.io * v.0 + self.h.cross(&v.1), v.1 * self.mass + v.0.cross(&self.h))
    }
}

/// The joint's motion axis in base coordinates: (z; o × z) revolute, (0; z) prismatic.
fn joint_axis<T: Real>(robot: &Robot, chain: &Chain<T>, i: usize) -> Spatial<T> {
    let f = &chain.joint[i];
    let z = f.rot.column(2).into_owned();
    match robot.joints[i].kind {
        JointKind::Revolute => (z, f.pos.cross(&z)),
        JointKind::Prismatic => (Vector3::zeros(), z),
    }
}

/// What both closed forms of ∂M/∂q start from: the joint axes S_j, the composites I^c_j of links
/// j…n (and an empty one past the last) and the momenta F_j = I^c_j S_j of links j…n when joint
/// j alone moves at unit rate.
struct Composites<T: Real> {
    axes: Vec<Spatial<T>>,
    composite: Vec<Composite<T>>,
    momenta: Vec<Spatial<T>>,
}

fn composites<T: Real>(robot: &Robot, chain: &Chain<T>, bodies: &[WorldInertia<T>]) -> Composites<T> {
    let n = robot.dof();
    let axes: Vec<Spatial<T>> = (0..n).map(|i| joint_axis(robot, chain, i)).collect();
    let mut composite = vec![Composite { mass: T::zero(), h: Vector3::zeros(), io: Matrix3::zeros() }; n + 1];
    for j in (0..n).rev() {
        composite[j] = composite[j + 1].add(&bodies[j]);
    }
    let momenta = (0..n).map(|j| composite[j].apply(&axes[j])).collect();
    Composites { axes, composite, momenta }
}

/// ∂M/∂q_k for every k in closed form, from M_ij = ⟨S_i, I^c_j S_j⟩ (i ≤ j, I^c_j the composite
/// of links j…n, S the joint axes): turning joint k moves links k…n rigidly, carrying S_j (j ≥ k)
/// as S_k × S_j, the momenta as S_k ×* and I^c_k as S_k ×* I^c_k − I^c_k S_k ×, so
/// ∂M_ij/∂q_k = 0 for k ≤ i, ⟨S_i, S_k ×* I^c_j S_j⟩ for i < k ≤ j, and
/// ⟨S_i, S_k ×* I^c_k S_j − I^c_k (S_k × S_j)⟩ for j < k. O(n³) spatial products, no dual
/// numbers; generic, so dual numbers through it give second derivatives.
pub fn mass_matrix_derivatives_with<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    bodies: &[WorldInertia<T>],
) -> Vec<DMatrix<T>> {
    let n = robot.dof();
    let Composites { axes, composite, momenta } = composites(robot, chain, bodies);
    let mut dm = vec![DMatrix::zeros(n, n); n];
    for (k, d) in dm.iter_mut().enumerate() {
        let sk = &axes[k];
        for j in k..n {
            let f = cross_force(sk, &momenta[j]);
            for i in 0..k {
                let v = pair(&axes[i], &f);
                d[(i, j)] = v;
                d[(j, i)] = v;
            }
        }
        for j in 0..k {
            let f = cross_force(sk, &composite[k].apply(&axes[j]));
            let g = composite[k].apply(&cross_motion(sk, &axes[j]));
            let f = (f.0 - g.0, f.1 - g.1);
            for i in 0..=j {
                let v = pair(&axes[i], &f);
                d[(i, j)] = v;
                d[(j, i)] = v;
            }
        }
    }
    dm
}

/// Σ_{i≤j} C_ij ∂M_ij/∂q_k for every k (C's upper triangle read), the sums of
/// [`mass_matrix_derivatives_with`]'s closed form taken inside it: with U_kj = Σ_{i<k} C_ij S_i
/// (built up as k grows) and V_j = Σ_{i≤j} C_ij S_i, the k-th sum is
/// Σ_{j≥k} ⟨U_kj, S_k ×* I^c_j S_j⟩ + Σ_{j<k} ⟨V_j, S_k ×* I^c_k S_j − I^c_k (S_k × S_j)⟩:
/// O(n²) spatial products instead of O(n³). Generic, so dual numbers through it differentiate it.
pub fn mass_matrix_derivatives_contracted<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    bodies: &[WorldInertia<T>],
    c: &DMatrix<T>,
) -> Vec<T> {
    let n = robot.dof();
    let zero: Spatial<T> = (Vector3::zeros(), Vector3::zeros());
    let Composites { axes, composite, momenta } = composites(robot, chain, bodies);
    let scaled = |s: &Spatial<T>, x: T| (s.0 * x, s.1 * x);
    // V_j = Σ_{i≤j} C_ij S_i; U_j = Σ_{i<k} C_ij S_i for the current k.
    let v: Vec<Spatial<T>> =
        (0..n).map(|j| (0..=j).fold(zero, |acc, i| add(&acc, &scaled(&axes[i], c[(i, j)])))).collect();
    let mut u = vec![zero; n];
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let sk = &axes[k];
        let mut g = T::zero();
        for j in k..n {
            g += pair(&u[j], &cross_force(sk, &momenta[j]));
        }
        for j in 0..k {
            let f = cross_force(sk, &composite[k].apply(&axes[j]));
            let h = composite[k].apply(&cross_motion(sk, &axes[j]));
            g += pair(&v[j], &(f.0 - h.0, f.1 - h.1));
        }
        out.push(g);
        for j in k..n {
            u[j] = add(&u[j], &scaled(sk, c[(k, j)]));
        }
    }
    out
}

/// The q̇-derivatives of inverse dynamics from ∂M/∂q (`dm`, [`mass_matrix_derivatives`]): ID's
/// velocity part C(q, q̇)q̇ is the quadratic form of the Christoffel symbols
/// Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk), so ∂ID_i/∂q̇_l = (∂_l M q̇)_i + Ṁ_il − (∂_i M q̇)_l
/// with Ṁ = Σ_j q̇_j ∂_j M, and the Hessian of ψ = νᵀID over q̇ (constant in q̇) is
/// ∂²ψ/∂q̇_j∂q̇_k = (∂_k M ν)_j + (∂_j M ν)_k − Σ_i ν_i (∂_i M)_jk, i.e. ∂ID/∂q̇ = 2C (the
/// [`coriolis_matrix`]) and ∂²ψ/∂q̇_j∂q̇_k = 2 Σ_i ν_i Γ_ijk. O(n³) products in f64, where dual
/// numbers through [`power_gradient`] cost n recursions. Returns (∂ID/∂q̇, ∂²ψ/∂q̇²).
pub fn velocity_derivatives(dm: &[DMatrix<f64>], qd: &[f64], nu: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = qd.len();
    let id_dv = coriolis_matrix_from(dm, qd) * 2.0;
    let psi_vv = DMatrix::from_fn(n, n, |j, k| (0..n).map(|i| 2.0 * christoffel(dm, i, j, k) * nu[i]).sum());
    (id_dv, psi_vv)
}

/// The Christoffel symbol of the first kind Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk), from ∂M/∂q.
fn christoffel(dm: &[DMatrix<f64>], i: usize, j: usize, k: usize) -> f64 {
    0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)])
}

/// [`coriolis_matrix`] from ∂M/∂q (`dm`): C_ij = Σ_k Γ_ijk q̇_k.
fn coriolis_matrix_from(dm: &[DMatrix<f64>], qd: &[f64]) -> DMatrix<f64> {
    let n = qd.len();
    DMatrix::from_fn(n, n, |i, j| (0..n).map(|k| christoffel(dm, i, j, k) * qd[k]).sum())
}

/// The Coriolis/centrifugal matrix from the Christoffel symbols of M,
/// C_ij = Σ_k ½(∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k, the factorization with Ṁ − 2C skew.
pub fn coriolis_matrix(robot: &Robot, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    coriolis_matrix_from(&mass_matrix_derivatives(robot, q), qd)
}

/// A spatial vector at the base origin: (angular part; linear part). Motion vectors are
/// (ω; v_O), the velocity of the body point at the origin; force vectors are (n_O; f).
type Spatial<T> = (Vector3<T>, Vector3<T>);

#[inline]
fn cross_motion<T: Real>(a: &Spatial<T>, b: &Spatial<T>) -> Spatial<T> {
    (a.0.cross(&b.0), a.0.cross(&b.1) + a.1.cross(&b.0))
}

#[inline]
fn cross_force<T: Real>(a: &Spatial<T>, f: &Spatial<T>) -> Spatial<T> {
    (a.0.cross(&f.0) + a.1.cross(&f.1), a.0.cross(&f.1))
}

#[inline]
fn pair<T: Real>(m: &Spatial<T>, f: &Spatial<T>) -> T {
    m.0.dot(&f.0) + m.1.dot(&f.1)
}

#[inline]
fn add<T: Real>(a: &Spatial<T>, b: &Spatial<T>) -> Spatial<T> {
    (a.0 + b.0, a.1 + b.1)
}

impl<T: Real> WorldInertia<T> {
    /// The spatial momentum I·V of a motion (ω; v_O): (I_c ω + c × p; p), p = m(v_O + ω × c).
    #[inline]
    fn apply(&self, v: &Spatial<T>) -> Spatial<T> {
        let p = (v.1 + v.0.cross(&self.com)) * self.mass;
        (self.inertia * v.0 + self.com.cross(&p), p)
    }
}

/// Inverse dynamics and the gradient of its power along ν, from one forward and one backward
/// sweep: ψ(q, q̇) = νᵀ ID(q, q̇, q̈) at fixed q̈ and ν, the scalar whose gradient
/// ([∂ID/∂q]ᵀν, [∂ID/∂q̇]ᵀν) is the costate equations' dynamic term (SPEC §5).
#[derive(Clone, Debug)]
pub struct PowerGradient<T: Real> {
    /// τ = ID(q, q̇, q̈) with gravity (4.1).
    pub tau: DVector<T>,
    /// M(q) ν.
    pub m_nu: DVector<T>,
    /// ∂ψ/∂q = [∂ID/∂q]ᵀ ν.
    pub dq: DVector<T>,
    /// ∂ψ/∂q̇ = [∂ID/∂q̇]ᵀ ν.
    pub dqd: DVector<T>,
}

/// [`PowerGradient`] in base coordinates. With U_i = Σ_{j≤i} S_j ν_j the velocity that ν gives
/// link i and F_i = I_i A_i + V_i ×* I_i V_i its net wrench, ψ = Σ_i ⟨U_i, F_i⟩. Turning joint k
/// moves links k…n rigidly, which leaves each pairing unchanged, so only the parts of V, A, U
/// that stay with link k − 1 contribute: with c_X = S_k × X_{k−1},
/// ∂ψ/∂q_k = −⟨c_U, ΣF⟩ − ⟨c_A, ΣIU⟩ + ⟨c_V × V_{k−1}, ΣIU⟩ + ⟨c_V, W_k⟩ and
/// ∂ψ/∂q̇_k = −⟨S_k, W_k⟩ − 2⟨c_V, ΣIU⟩, sums over links i ≥ k and
/// W_k = Σ (U_i ×* I_iV_i + I_i(V_i × U_i) − V_i ×* I_iU_i). O(n), no per-column recursion.
pub fn power_gradient<T: Real>(
    robot: &Robot,
    chain: &Chain<T>,
    bodies: &[WorldInertia<T>],
    qd: &[T],
    qdd: &[T],
    nu: &[T],
) -> PowerGradient<T> {
    let n = robot.dof();
    let zero: Spatial<T> = (Vector3::zeros(), Vector3::zeros());
    let g: Vector3<T> = robot.gravity.map(lift);
    // Per joint: its axis, the parent quantities (V, A, U of link k − 1) and the per-link terms
    // (F, IU, W-term of link i).
    let mut links = Vec::with_capacity(n);
    let (mut v, mut a, mut u): (Spatial<T>, Spatial<T>, Spatial<T>) = (zero, (Vector3::zeros(), -g), zero);
    for i in 0..n {
        let f = &chain.joint[i];
        let z = f.rot.column(2).into_owned();
        let s: Spatial<T> = match robot.joints[i].kind {
            JointKind::Revolute => (z, f.pos.cross(&z)),
            JointKind::Prismatic => (Vector3::zeros(), z),
        };
        let parent = (v, a, u);
        let sv = (s.0 * qd[i], s.1 * qd[i]);
        let cv = cross_motion(&v, &sv);
        v = add(&v, &sv);
        a = (a.0 + s.0 * qdd[i] + cv.0, a.1 + s.1 * qdd[i] + cv.1);
        u = (u.0 + s.0 * nu[i], u.1 + s.1 * nu[i]);
        let b = &bodies[i];
        let h = b.apply(&v);
        let ia = b.apply(&a);
        let fnet = add(&ia, &cross_force(&v, &h));
        let iu = b.apply(&u);
        let k = cross_force(&u, &h);
        let nn = b.apply(&cross_motion(&v, &u));
        let gg = cross_force(&v, &iu);
        let w = (k.0 + nn.0 - gg.0, k.1 + nn.1 - gg.1);
        links.push((s, parent, (fnet, iu, w)));
    }
    let mut out = PowerGradient {
        tau: DVector::zeros(n),
        m_nu: DVector::zeros(n),
        dq: DVector::zeros(n),
        dqd: DVector::zeros(n),
    };
    let (mut fc, mut pc, mut wc) = (zero, zero, zero);
    let two = lift::<T>(2.0);
    for k in (0..n).rev() {
        let (s, (vp, ap, up), terms) = &links[k];
        fc = add(&fc, &terms.0);
        pc = add(&pc, &terms.1);
        wc = add(&wc, &terms.2);
        let c_v = cross_motion(s, vp);
        let c_a = cross_motion(s, ap);
        let c_u = cross_motion(s, up);
        out.tau[k] = pair(s, &fc);
        out.m_nu[k] = pair(s, &pc);
        out.dq[k] = pair(&c_v, &wc) + pair(&cross_motion(&c_v, vp), &pc) - pair(&c_u, &fc) - pair(&c_a, &pc);
        out.dqd[k] = -pair(s, &wc) - two * pair(&c_v, &pc);
    }
    out
}
