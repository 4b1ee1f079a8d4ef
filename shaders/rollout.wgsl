// Candidate motions for seeding RRODM, one candidate per invocation (after common.wgsl): the
// velocity-level resolution of src/explore/rollout.rs integrated by explicit Euler, with torques
// from the Newton–Euler recursion and the RRODM score P̃ = φ + ∫(μ + ½τᵀRτ + ½eᵀSe) dt, in two
// passes (motions, then the dynamics at every grid point of every motion in parallel).
// f32 only: the orientation error is the rotation's skew part, so no transcendental functions
// beyond those of common.wgsl are needed, but the pipeline is built for f32.

const OUT_STRIDE: u32 = 8u;

struct RolloutParams {
    n: u32,
    task: u32,     // 0 planar, 1 position, 2 pose
    steps: u32,    // K: the grid has K + 1 points
    count: u32,    // candidates in this dispatch
    basis: u32,    // B sine functions
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: RolloutParams;
// The robot (layout in common.wgsl).
@group(0) @binding(1) var<storage, read> robot: array<real>;
// h, feedback gain, L, reference gain K_r; R (n), S (m), W₁ (m), W₂ (m), Q (n(n+1)/2), q₀ (n);
// then for each grid point: p_d (3), ṗ_d (3), R_d (9, row-major), ω_d (3), q_ref (n).
@group(0) @binding(2) var<storage, read> setup: array<real>;
// Per candidate: B·n null-space coefficients, then B·m task-offset coefficients.
@group(0) @binding(3) var<storage, read> coefs: array<real>;
// Per candidate: failure flag (−1), padding (2), ∫½eᵀSe, φ, padding (3).
@group(0) @binding(4) var<storage, read_write> out: array<real>;
// Per candidate: q and q̇ at every grid point (2n(K + 1) reals), written by the first pass and
// read by the second.
@group(0) @binding(5) var<storage, read_write> history: array<real>;
// Per candidate and grid point: μ and ½τᵀRτ (second pass).
@group(0) @binding(6) var<storage, read_write> costs: array<real>;

var<private> jt: array<array<real, 16>, 6>;
var<private> err: array<real, 6>;
var<private> chol: array<array<real, 6>, 6>;
var<private> qd_now: array<real, 16>;
var<private> q_now: array<real, 16>;
var<private> qdd: array<real, 16>;
var<private> tau: array<real, 16>;
var<private> om: array<vec3<real>, 16>;
var<private> al: array<vec3<real>, 16>;
var<private> ac: array<vec3<real>, 16>;

fn task_dim() -> u32 {
    if (params.task == 0u) { return 2u; }
    if (params.task == 1u) { return 3u; }
    return 6u;
}

fn at_r(n: u32) -> u32 { return 4u; }
fn at_s(n: u32) -> u32 { return 4u + n; }
fn at_w1(n: u32, m: u32) -> u32 { return 4u + n + m; }
fn at_w2(n: u32, m: u32) -> u32 { return 4u + n + 2u * m; }
fn at_q(n: u32, m: u32) -> u32 { return 4u + n + 3u * m; }
fn at_q0(n: u32, m: u32) -> u32 { return 4u + n + 3u * m + n * (n + 1u) / 2u; }
fn at_path(n: u32, m: u32, k: u32) -> u32 { return 4u + 2u * n + 3u * m + n * (n + 1u) / 2u + (18u + n) * k; }

fn setup_vec(at: u32) -> vec3<real> {
    return vec3<real>(setup[at], setup[at + 1u], setup[at + 2u]);
}

// Task error (rollout form) into `err` and the task Jacobian [J_v; L·J_ω] into `jt`, at grid
// point k, for the frames computed by forward().
fn error_and_jacobian(n: u32, m: u32, k: u32, tool: vec3<real>) {
    let l = setup[2];
    let pa = at_path(n, m, k);
    let dp = tool - setup_vec(pa);
    err[0] = dp.x;
    err[1] = dp.y;
    if (m >= 3u) {
        err[2] = dp.z;
    }
    if (m == 6u) {
        let rd = mat3x3<real>(
            vec3<real>(setup[pa + 6u], setup[pa + 9u], setup[pa + 12u]),
            vec3<real>(setup[pa + 7u], setup[pa + 10u], setup[pa + 13u]),
            vec3<real>(setup[pa + 8u], setup[pa + 11u], setup[pa + 14u]));
        let e = tool_rot * transpose(rd);
        err[3] = 0.5 * l * (e[1][2] - e[2][1]);
        err[4] = 0.5 * l * (e[2][0] - e[0][2]);
        err[5] = 0.5 * l * (e[0][1] - e[1][0]);
    }
    for (var i = 0u; i < n; i++) {
        let col = jacobian_column(i, tool);
        let lin = col[0];
        let ang = col[1] * l;
        jt[0][i] = lin.x;
        jt[1][i] = lin.y;
        jt[2][i] = lin.z;
        jt[3][i] = ang.x;
        jt[4][i] = ang.y;
        jt[5][i] = ang.z;
    }
}

// The desired task velocity (ṗ_d, L·ω_d) in error coordinates, component i.
fn target_velocity(n: u32, m: u32, k: u32, i: u32) -> real {
    let pa = at_path(n, m, k);
    if (i < 3u) {
        return setup[pa + 3u + i];
    }
    return setup[2] * setup[pa + 15u + i - 3u];
}

// Cholesky of A = J Jᵀ (m × m) into `chol` (lower); false if not positive definite.
fn factor(n: u32, m: u32) -> bool {
    for (var i = 0u; i < m; i++) {
        for (var j = 0u; j <= i; j++) {
            var s: real = 0.0;
            for (var c = 0u; c < n; c++) {
                s += jt[i][c] * jt[j][c];
            }
            for (var p = 0u; p < j; p++) {
                s -= chol[i][p] * chol[j][p];
            }
            if (i == j) {
                if (s <= 0.0) {
                    return false;
                }
                chol[i][i] = sqrt(s);
            } else {
                chol[i][j] = s / chol[j][j];
            }
        }
    }
    return true;
}

// x = A⁻¹ b for b in a 6-vector, with the factor in `chol`.
fn solve6(m: u32, b: array<real, 6>) -> array<real, 6> {
    var x = b;
    for (var i = 0u; i < m; i++) {
        var s = x[i];
        for (var p = 0u; p < i; p++) {
            s -= chol[i][p] * x[p];
        }
        x[i] = s / chol[i][i];
    }
    for (var ii = 0u; ii < m; ii++) {
        let i = m - 1u - ii;
        var s = x[i];
        for (var p = i + 1u; p < m; p++) {
            s -= chol[p][i] * x[p];
        }
        x[i] = s / chol[i][i];
    }
    return x;
}

// Newton–Euler inverse dynamics with gravity at the frames of forward(), joint rates `vel` and
// accelerations `qdd`, into `tau` (see src/dynamics.rs).
fn rnea(n: u32, vel: array<real, 16>) {
    var w = vec3<real>(0.0, 0.0, 0.0);
    var dw = vec3<real>(0.0, 0.0, 0.0);
    var a = -load_vec(13u);
    var o = frame_org[0];
    for (var i = 0u; i < n; i++) {
        let z = frame_rot[i][2];
        let r = frame_org[i] - o;
        var acc = a + cross(dw, r) + cross(w, cross(w, r));
        var wi = w;
        var dwi = dw;
        if (revolute(i)) {
            wi = w + z * vel[i];
            dwi = dw + z * qdd[i] + cross(w, z) * vel[i];
        } else {
            acc = acc + z * qdd[i] + cross(w, z) * (2.0 * vel[i]);
        }
        om[i] = wi;
        al[i] = dwi;
        ac[i] = acc;
        w = wi;
        dw = dwi;
        a = acc;
        o = frame_org[i];
    }
    var f = vec3<real>(0.0, 0.0, 0.0);
    var nn = vec3<real>(0.0, 0.0, 0.0);
    for (var ii = 0u; ii < n; ii++) {
        let i = n - 1u - ii;
        let at = BASE_STRIDE + i * JOINT_STRIDE;
        let r = frame_rot[i];
        let oi = frame_org[i];
        let mi = robot[at + 12u];
        let c = r * load_vec(at + 13u) + oi;
        let il = mat3x3<real>(
            vec3<real>(robot[at + 16u], robot[at + 19u], robot[at + 21u]),
            vec3<real>(robot[at + 19u], robot[at + 17u], robot[at + 20u]),
            vec3<real>(robot[at + 21u], robot[at + 20u], robot[at + 18u]));
        let iw = r * il * transpose(r);
        let cr = c - oi;
        let acc_c = ac[i] + cross(al[i], cr) + cross(om[i], cross(om[i], cr));
        let fi = acc_c * mi;
        var next_o = oi;
        if (i + 1u < n) {
            next_o = frame_org[i + 1u];
        }
        nn = iw * al[i] + cross(om[i], iw * om[i]) + cross(cr, fi) + nn + cross(next_o - oi, f);
        f = fi + f;
        let z = r[2];
        if (revolute(i)) {
            tau[i] = dot(z, nn);
        } else {
            tau[i] = dot(z, f);
        }
    }
}

// The running cost μ + ½τᵀRτ at `qv` with rates `vel` (qdd already set); returns (μ, torque).
fn dynamics_cost(n: u32, m: u32, vel: array<real, 16>) -> vec2<real> {
    forward(n);
    crba(n);
    rnea(n, vel);
    var tr_sum: real = 0.0;
    for (var i = 0u; i < n; i++) {
        tr_sum += 0.5 * setup[at_r(n) + i] * tau[i] * tau[i];
    }
    var trace: real = 0.0;
    for (var i = 0u; i < n; i++) {
        trace += mass[i][i];
    }
    let eps = trace / real(n);
    var mu: real = 0.0;
    var kq = at_q(n, m);
    for (var i = 0u; i < n; i++) {
        for (var j = i; j < n; j++) {
            var e = mass[i][j];
            if (i == j) {
                e = e - eps;
            }
            mu += 0.5 * setup[kq] * e * e;
            kq += 1u;
        }
    }
    return vec2<real>(mu, tr_sum);
}

// First pass, one invocation per candidate: the motion, the tracking cost and φ.
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let cand = gid.x;
    if (cand >= params.count) {
        return;
    }
    let n = min(params.n, MAX_DOF);
    let m = task_dim();
    let steps = params.steps;
    let nb = params.basis;
    let h = setup[0];
    let gain = setup[1];
    let tf = h * real(steps);
    let cbase = cand * nb * (n + m);
    let hbase = cand * 2u * n * (steps + 1u);
    for (var i = 0u; i < n; i++) {
        q_now[i] = setup[at_q0(n, m) + i];
    }
    var sum_ts: real = 0.0;
    var phi: real = 0.0;
    var failed = false;
    for (var k = 0u; k <= steps; k++) {
        // The velocity law at q_k.
        for (var i = 0u; i < n; i++) {
            qv[i] = q_now[i];
        }
        let tool = forward(n);
        error_and_jacobian(n, m, k, tool);
        var ts: real = 0.0;
        for (var i = 0u; i < m; i++) {
            ts += 0.5 * setup[at_s(n) + i] * err[i] * err[i];
        }
        var v: array<real, 6>;
        var ju: array<real, 6>;
        var u: array<real, 16>;
        let t = h * real(k);
        for (var i = 0u; i < n; i++) {
            u[i] = 0.0;
        }
        for (var i = 0u; i < m; i++) {
            var dx: real = 0.0;
            var ddx: real = 0.0;
            for (var b = 0u; b < nb; b++) {
                let wb = real(b + 1u) * 3.14159265358979323846 / tf;
                let sc = sincos(wb * t);
                let d = coefs[cbase + nb * n + b * m + i];
                dx += d * sc.x;
                ddx += d * wb * sc.y;
            }
            v[i] = target_velocity(n, m, k, i) + ddx - gain * (err[i] - dx);
        }
        for (var b = 0u; b < nb; b++) {
            let wb = real(b + 1u) * 3.14159265358979323846 / tf;
            let s = sincos(wb * t).x;
            for (var i = 0u; i < n; i++) {
                u[i] += coefs[cbase + b * n + i] * s;
            }
        }
        let kr = setup[3];
        if (kr != 0.0) {
            let pr = at_path(n, m, k) + 18u;
            for (var i = 0u; i < n; i++) {
                u[i] += kr * (setup[pr + i] - q_now[i]);
            }
        }
        for (var i = 0u; i < m; i++) {
            var s: real = 0.0;
            for (var c = 0u; c < n; c++) {
                s += jt[i][c] * u[c];
            }
            ju[i] = s;
        }
        if (!factor(n, m)) {
            failed = true;
            break;
        }
        let y = solve6(m, v);
        let w = solve6(m, ju);
        for (var c = 0u; c < n; c++) {
            var s = u[c];
            for (var i = 0u; i < m; i++) {
                s += jt[i][c] * (y[i] - w[i]);
            }
            qd_now[c] = s;
        }
        if (k == steps) {
            // Terminal cost with ė = J q̇ − ẋ_d.
            for (var i = 0u; i < m; i++) {
                var ed: real = -target_velocity(n, m, k, i);
                for (var c = 0u; c < n; c++) {
                    ed += jt[i][c] * qd_now[c];
                }
                phi += 0.5 * (setup[at_w1(n, m) + i] * err[i] * err[i] + setup[at_w2(n, m) + i] * ed * ed);
            }

        }
        let wk = select(1.0, 0.5, k == 0u || k == steps);
        sum_ts += wk * ts;
        let at = hbase + 2u * n * k;
        for (var i = 0u; i < n; i++) {
            history[at + i] = q_now[i];
            history[at + n + i] = qd_now[i];
            if (k < steps) {
                q_now[i] = q_now[i] + h * qd_now[i];
            }
        }
    }
    let o = cand * OUT_STRIDE;
    out[o] = select(0.0, -1.0, failed);
    out[o + 3u] = h * sum_ts;
    out[o + 4u] = phi;
}

// Second pass, one invocation per (candidate, grid point): μ and ½τᵀRτ at that point of the
// stored motion (q̈ by differences of q̇), into `costs`; the host sums them by the trapezoid rule.
@compute @workgroup_size(64)
fn dynamics(@builtin(global_invocation_id) gid: vec3<u32>) {
    let steps = params.steps;
    let cand = gid.x / (steps + 1u);
    let k = gid.x % (steps + 1u);
    if (cand >= params.count) {
        return;
    }
    let n = min(params.n, MAX_DOF);
    let m = task_dim();
    let h = setup[0];
    let at = cand * 2u * n * (steps + 1u) + 2u * n * k;
    var vel: array<real, 16>;
    for (var i = 0u; i < n; i++) {
        qv[i] = history[at + i];
        vel[i] = history[at + n + i];
        if (k == 0u) {
            qdd[i] = (history[at + 3u * n + i] - vel[i]) / h;
        } else if (k == steps) {
            qdd[i] = (vel[i] - history[at - n + i]) / h;
        } else {
            qdd[i] = (history[at + 3u * n + i] - history[at - n + i]) / (2.0 * h);
        }
    }
    let cost = dynamics_cost(n, m, vel);
    costs[2u * gid.x] = cost.x;
    costs[2u * gid.x + 1u] = cost.y;
}
