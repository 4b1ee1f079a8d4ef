// Shared by every kernel: the robot's layout, forward kinematics of the canonical chain
// (src/robot/mod.rs) and the composite-rigid-body mass matrix. The host prepends this file to
// each kernel's source (src/batch/gpu.rs); the `alias real`, TOL and HALF_EPS (half the unit
// roundoff ε) lines are replaced for the f64 pipeline. No transcendental builtin is used on
// `real` values, since Vulkan has no 64-bit sin, cos, log, exp or pow. Both algorithms go joint
// by joint: `forward_step(i)` and `crba_step(j)`, `crba_entry(i, j)` are the bodies; `forward(n)`
// and `crba(n)` run them for a joint count known at run time, and the measures kernel's
// host-written part runs them with literal joint indices, which keeps the per-joint arrays in
// registers.

alias real = f32;
const TOL: real = 2e-7;
const HALF_EPS: real = 5.9604645e-8;

const MAX_DOF: u32 = 16u;
const JOINT_STRIDE: u32 = 24u;
const BASE_STRIDE: u32 = 16u;

// Each kernel declares `robot`, the robot's values (src/batch/gpu.rs, pack_robot): a storage
// buffer (rollout.wgsl) or a constant array the host writes (measures.wgsl). Its layout: base
// rotation (9, row-major), base origin (3), 1 / characteristic length, padding (3), then per
// joint: next rotation (9, row-major), next origin (3), mass, com (3), inertia about the com (xx,
// yy, zz, xy, yz, xz), kind (0 revolute, 1 prismatic), padding.

// Joint values of the configuration being evaluated.
var<private> qv: array<real, 16>;
var<private> frame_rot: array<mat3x3<real>, 16>;
var<private> frame_org: array<vec3<real>, 16>;
var<private> tool_rot: mat3x3<real>;
var<private> tool_org: vec3<real>;
var<private> mass: array<array<real, 16>, 16>;

fn revolute(i: u32) -> bool {
    return robot[BASE_STRIDE + i * JOINT_STRIDE + 22u] == 0.0;
}

// sin and cos by Cody–Waite reduction to |r| ≤ π/4 and Taylor polynomials (error < 1e-16).
fn sincos(x: real) -> vec2<real> {
    let k = round(x * 0.63661977236758134308);
    let r = (x - k * 1.5707963267341256) - k * 6.0771005065061922e-11;
    let r2 = r * r;
    let s = r * (1.0 + r2 * (-1.6666666666666666e-1 + r2 * (8.3333333333333333e-3 + r2 * (-1.9841269841269841e-4
        + r2 * (2.7557319223985891e-6 + r2 * (-2.5052108385441719e-8 + r2 * (1.6059043836821615e-10
        + r2 * (-7.6471637318198165e-13))))))));
    let c = 1.0 + r2 * (-0.5 + r2 * (4.1666666666666667e-2 + r2 * (-1.3888888888888889e-3 + r2 * (2.4801587301587302e-5
        + r2 * (-2.7557319223985891e-7 + r2 * (2.0876756987868099e-9 + r2 * (-1.1470745597729725e-11
        + r2 * 4.7794773323873853e-14)))))));
    let quadrant = i32(k) & 3;
    if (quadrant == 0) { return vec2<real>(s, c); }
    if (quadrant == 1) { return vec2<real>(c, -s); }
    if (quadrant == 2) { return vec2<real>(-s, -c); }
    return vec2<real>(-c, s);
}

fn load_rot(at: u32) -> mat3x3<real> {
    // Row-major in the buffer; WGSL matrices are built from columns.
    return mat3x3<real>(
        vec3<real>(robot[at], robot[at + 3u], robot[at + 6u]),
        vec3<real>(robot[at + 1u], robot[at + 4u], robot[at + 7u]),
        vec3<real>(robot[at + 2u], robot[at + 5u], robot[at + 8u]));
}

fn load_vec(at: u32) -> vec3<real> {
    return vec3<real>(robot[at], robot[at + 1u], robot[at + 2u]);
}

// Forward kinematics from the base: tool_rot/tool_org start at the base frame.
fn forward_start() {
    tool_rot = load_rot(0u);
    tool_org = load_vec(9u);
}

// Joint i of the forward kinematics (after joints 0 … i − 1): its moving frame into
// frame_rot/frame_org[i], and tool_rot/tool_org on to the next joint's fixed frame.
fn forward_step(i: u32) {
    let at = BASE_STRIDE + i * JOINT_STRIDE;
    let q = qv[i];
    var r = tool_rot;
    var p = tool_org;
    if (revolute(i)) {
        let sc = sincos(q);
        r = mat3x3<real>(r[0] * sc.y + r[1] * sc.x, r[1] * sc.y - r[0] * sc.x, r[2]);
    } else {
        p = p + r[2] * q;
    }
    frame_rot[i] = r;
    frame_org[i] = p;
    tool_org = r * load_vec(at + 9u) + p;
    tool_rot = r * load_rot(at);
}

// Forward kinematics of n joints: fills frame_rot/frame_org with the joints' moving frames,
// returns the tool.
fn forward(n: u32) -> vec3<real> {
    forward_start();
    for (var i = 0u; i < n; i++) {
        forward_step(i);
    }
    return tool_org;
}

// Column i of the geometric Jacobian (5.1) at the point `tool`, for the frames of forward():
// (linear, angular); a prismatic joint moves along z and does not turn.
fn jacobian_column(i: u32, tool: vec3<real>) -> array<vec3<real>, 2> {
    let z = frame_rot[i][2];
    if (revolute(i)) {
        return array<vec3<real>, 2>(cross(z, tool - frame_org[i]), z);
    }
    return array<vec3<real>, 2>(z, vec3<real>(0.0, 0.0, 0.0));
}

// Composite-rigid-body mass matrix into `mass` (see src/dynamics.rs, mass_matrix_at), from the
// last joint to the first: crba_step(j), then crba_entry(i, j) for i = 0 … j. The composite of
// links j … n − 1 (mass, first moment, inertia about the origin) and the momentum (linear,
// angular) its motion about joint j gives are carried between the steps.
var<private> composite_mass: real;
var<private> composite_moment: vec3<real>;
var<private> composite_inertia: mat3x3<real>;
var<private> composite_force: vec3<real>;
var<private> composite_torque: vec3<real>;

fn crba_start() {
    composite_mass = 0.0;
    composite_moment = vec3<real>(0.0, 0.0, 0.0);
    composite_inertia = mat3x3<real>(vec3<real>(0.0, 0.0, 0.0), vec3<real>(0.0, 0.0, 0.0), vec3<real>(0.0, 0.0, 0.0));
}

// Link j joins the composite, which then moves about joint j.
fn crba_step(j: u32) {
    let at = BASE_STRIDE + j * JOINT_STRIDE;
    let r = frame_rot[j];
    let mj = robot[at + 12u];
    let c = r * load_vec(at + 13u) + frame_org[j];
    let il = mat3x3<real>(
        vec3<real>(robot[at + 16u], robot[at + 19u], robot[at + 21u]),
        vec3<real>(robot[at + 19u], robot[at + 17u], robot[at + 20u]),
        vec3<real>(robot[at + 21u], robot[at + 20u], robot[at + 18u]));
    let iw = r * il * transpose(r);
    let cc = dot(c, c);
    let shift = mat3x3<real>(
        vec3<real>(cc - c.x * c.x, -c.y * c.x, -c.z * c.x),
        vec3<real>(-c.x * c.y, cc - c.y * c.y, -c.z * c.y),
        vec3<real>(-c.x * c.z, -c.y * c.z, cc - c.z * c.z));
    composite_mass += mj;
    composite_moment += c * mj;
    composite_inertia += iw + shift * mj;
    let h = composite_moment;
    let zj = r[2];
    let oj = frame_org[j];
    var w = zj;
    var v = cross(oj, zj);
    if (robot[at + 22u] != 0.0) {
        w = vec3<real>(0.0, 0.0, 0.0);
        v = zj;
    }
    composite_force = v * composite_mass + cross(w, h);
    composite_torque = composite_inertia * w + cross(h, v);
}

// M_ij = M_ji for i ≤ j: joint i's axis against the momentum of crba_step(j).
fn crba_entry(i: u32, j: u32) {
    let zi = frame_rot[i][2];
    let lin = composite_force;
    var mij = dot(zi, lin);
    if (revolute(i)) {
        mij = dot(zi, composite_torque - cross(frame_org[i], lin));
    }
    mass[i][j] = mij;
    mass[j][i] = mij;
}

// The mass matrix of n joints into `mass`.
fn crba(n: u32) {
    crba_start();
    for (var jj = 0u; jj < n; jj++) {
        let j = n - 1u - jj;
        crba_step(j);
        for (var i = 0u; i <= j; i++) {
            crba_entry(i, j);
        }
    }
}
