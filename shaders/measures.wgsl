// Batch evaluation of the dexterity measures, PER configurations per invocation (after
// common.wgsl): the task Jacobian the measures use (2 × n, 3 × n or the normalized 6 × n J_N),
// its singular values by one-sided Jacobi rotations of its rows (no J·Jᵀ: that would square the
// conditioning), M1–M4 (3.7, 3.9–3.11), the CRBA mass matrix, the DCI with Q = I (4.9) and
// cond(M) by Jacobi rotations. The host completes this file for each robot and output set
// (src/batch/wgsl.rs): the robot's values as the constant array `robot` (so that the compiler
// folds them into the arithmetic), the constants DOF (joints, at most MAX_DOF),
// ROWS (rows of the task Jacobian), TASK (0 planar (x, y), 1 position, 2 pose), FLAGS
// (FLAG_KINEMATIC | FLAG_DYNAMIC) and PER (configurations an invocation evaluates: 1, or 4 where
// every Jacobi round is a single pair, so that four configurations' dependent chains of rotations
// interleave) with the types `lanes` and `flags` of the Jacobi loops, and the loops over the
// joints and the slots with literal indices, which keep the per-joint and per-slot arrays in
// registers: `kinematics` (forward_step for each joint), `task_jacobian` (jacobian_into),
// `mass_matrix` (crba_step, crba_entry), `dci`, `slots` (`measure` for each slot, the Jacobi
// loops, `record` for each slot), and the two Jacobi loops `singular_values_squared` and
// `cond_spd` with every matrix entry a named value of type `lanes`.

// Reals per configuration in `out`: three vec4, stored once at the end (with ten scalar stores
// through the kernel, planar3's kernel on lavapipe took 6.6 ms a batch of 131 072, 6.1–6.6
// this way: minimum of 8, in alternating runs).
const OUT_STRIDE: u32 = 12u;
const FLAG_KINEMATIC: u32 = 1u;
const FLAG_DYNAMIC: u32 = 2u;
// Written for +∞ (cond of a singular matrix); the host turns it back into +∞.
const INFINITE: real = -1.0;

struct Params {
    count: u32,     // configurations in this dispatch
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> qs: array<real>;
// Per configuration: position (3), M1, M2, M3, M4, DCI, cond(M), padding (3).
@group(0) @binding(2) var<storage, read_write> out: array<vec4<real>>;

var<private> jac: array<array<real, 16>, 6>;

// Column i of the task Jacobian into `jac` (its first ROWS rows are the task's).
fn jacobian_into(i: u32, tool: vec3<real>) {
    let col = jacobian_column(i, tool);
    var lin = col[0];
    let ang = col[1];
    if (TASK == 2u) {
        lin = lin * robot[12u];
    }
    jac[0][i] = lin.x;
    jac[1][i] = lin.y;
    jac[2][i] = lin.z;
    jac[3][i] = ang.x;
    jac[4][i] = ang.y;
    jac[5][i] = ang.z;
}

// The Jacobi loops work on `lanes` (host-written: `real`, or `vec4<real>` with a slot in each
// component where PER is 4) and `flags` (`bool`, `vec4<bool>`), so that the slots' rotations are
// the same statements, side by side.

// A plane rotation: t = tan θ, c = cos θ, s = sin θ.
struct Rotation {
    t: lanes,
    c: lanes,
    s: lanes,
}

// The plane rotation that annihilates g against the difference d (β − α of two rows, or
// a_qq − a_pp): with h = sgn(d)·2g, e = |d| + √(d² + h²) and u = √(e² + h²), t = h/e, c = e/u,
// s = h/u from one division (as the CPU kernel's Rotation::new); the identity where skip.
fn rotation(d: lanes, g: lanes, skip: flags) -> Rotation {
    let h = select(lanes(2.0), lanes(-2.0), d < lanes(0.0)) * g;
    let e = abs(d) + sqrt(d * d + h * h);
    let u = sqrt(e * e + h * h);
    let inv = lanes(1.0) / (e * u);
    return Rotation(
        select(h * inv * u, lanes(0.0), skip),
        select(e * e * inv, lanes(1.0), skip),
        select(h * inv * e, lanes(0.0), skip));
}

// Whether a Jacobi rotation of the pair with coupling g (γ, or a_pq) against the diagonal a, b
// (α, β, or |a_pp|, |a_qq|) is skipped, as the CPU kernel's `negligible`: the pair orthogonal to
// TOL, or the rotation moving a and b by less than half a rounding (g² ≤ ε/2·min(a, b)·|b − a|,
// its second-order effect). `|`, not `||`: no branch.
fn negligible(g: lanes, a: lanes, b: lanes) -> flags {
    return (g * g <= TOL * TOL * a * b) | (g * g <= HALF_EPS * min(a, b) * abs(b - a));
}

// The pair (x, y) turned by the rotation r: (c·x − s·y, s·x + c·y).
fn turn(r: Rotation, x: lanes, y: lanes) -> array<lanes, 2> {
    return array<lanes, 2>(r.c * x - r.s * y, r.s * x + r.c * y);
}

// x^(1/m) for x > 0: exact operations for m = 1, 2 and 4 (m is the constant ROWS, so the
// branches fold), else an f32 estimate refined by Newton steps in `real`.
fn root(x: real, m: u32) -> real {
    if (m == 1u) { return x; }
    if (m == 2u) { return sqrt(x); }
    if (m == 4u) { return sqrt(sqrt(x)); }
    var y = real(pow(f32(x), 1.0 / f32(m)));
    for (var it = 0u; it < 3u; it++) {
        var ym1: real = 1.0;
        for (var k = 1u; k < m; k++) {
            ym1 *= y;
        }
        y = y - (ym1 * y - x) / (real(m) * ym1);
    }
    return y;
}

// What `measure` leaves in its slot for the Jacobi loops and `record`: the tool point, the task
// Jacobian, the mass matrix and the DCI.
var<private> held_tool: array<vec3<real>, PER>;
var<private> held_jac: array<array<array<real, 16>, 6>, PER>;
var<private> held_mass: array<array<array<real, 16>, 16>, PER>;
var<private> held_dci: array<real, PER>;

// Configuration `cfg` into slot `s` (a literal): everything but the two Jacobi loops.
fn measure(cfg: u32, s: u32) {
    let tool = kinematics(cfg);
    held_tool[s] = tool;
    if ((FLAGS & FLAG_KINEMATIC) != 0u) {
        task_jacobian(tool);
        held_jac[s] = jac;
    }
    if ((FLAGS & FLAG_DYNAMIC) != 0u) {
        mass_matrix();
        held_dci[s] = dci();
        held_mass[s] = mass;
    }
}

// The output record of configuration `cfg`, in slot `s`, from the squared singular values of its
// task Jacobian and cond(M) (zero where not asked for).
fn record(cfg: u32, s: u32, s2s: array<real, 6>, cond_m: real) {
    // M1–M4, DCI, cond(M): zero where not asked for.
    var ms = vec4<real>(0.0);
    var dyn = vec2<real>(0.0);
    if ((FLAGS & FLAG_KINEMATIC) != 0u) {
        let m = ROWS;
        var smax: real = 0.0;
        var smin: real = 0.0;
        var prod: real = 1.0;
        var sumsq: real = 0.0;
        for (var i = 0u; i < m; i++) {
            let s2 = s2s[i];
            let sv = sqrt(s2);
            if (i == 0u || sv > smax) { smax = sv; }
            if (i == 0u || sv < smin) { smin = sv; }
            prod *= sv;
            sumsq += s2;
        }
        ms.x = prod;
        ms.w = smin;
        if (smin > 0.0) {
            ms.y = smax / smin;
            // M3 = (Π σᵢ²)^(1/m) / mean σ², computed as the m-th root of Π (σᵢ² / mean σ²).
            let mean = sumsq / real(m);
            var scaled: real = 1.0;
            for (var i = 0u; i < m; i++) {
                scaled *= s2s[i] / mean;
            }
            ms.z = root(scaled, m);
        } else {
            ms.y = INFINITE;
            ms.z = 0.0;
        }
    }
    if ((FLAGS & FLAG_DYNAMIC) != 0u) {
        dyn = vec2<real>(held_dci[s], cond_m);
    }
    let o = cfg * (OUT_STRIDE / 4u);
    out[o] = vec4<real>(held_tool[s], ms.x);
    out[o + 1u] = vec4<real>(ms.yzw, dyn.x);
    out[o + 2u] = vec4<real>(dyn.y, 0.0, 0.0, 0.0);
}

// PER configurations an invocation, from `first` (`slots`, host-written: `measure` for each
// slot, the Jacobi loops of all slots side by side, `record` for each slot).
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let first = gid.x * PER;
    if (first >= params.count) {
        return;
    }
    slots(first, params.count - 1u);
}
