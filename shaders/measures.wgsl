// Batch evaluation of the dexterity measures, one configuration per invocation (after
// common.wgsl): the task Jacobian the measures use (2 × n, 3 × n or the normalized 6 × n J_N),
// its singular values by one-sided Jacobi rotations of its rows (no J·Jᵀ: that would square the
// conditioning), M1–M4 (3.7, 3.9–3.11), the CRBA mass matrix, the DCI with Q = I (4.9) and
// cond(M) by cyclic Jacobi. The robot's parameters come in a buffer, so one pipeline serves every
// robot with up to MAX_DOF joints.

const OUT_STRIDE: u32 = 10u;
const FLAG_KINEMATIC: u32 = 1u;
const FLAG_DYNAMIC: u32 = 2u;
// Written for +∞ (cond of a singular matrix); the host turns it back into +∞.
const INFINITE: real = -1.0;

struct Params {
    n: u32,
    task: u32,      // 0 planar (x, y), 1 position, 2 pose
    count: u32,     // configurations in this dispatch
    flags: u32,     // FLAG_KINEMATIC | FLAG_DYNAMIC
    _pad0: u32,
    _pad3: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(2) var<storage, read> qs: array<real>;
// Per configuration: position (3), M1, M2, M3, M4, DCI, cond(M), padding.
@group(0) @binding(3) var<storage, read_write> out: array<real>;

var<private> jac: array<array<real, 16>, 6>;

// The task Jacobian into `jac`; returns its number of rows m.
fn jacobian(n: u32, tool: vec3<real>) -> u32 {
    let inv_l = robot[12u];
    for (var i = 0u; i < n; i++) {
        let col = jacobian_column(i, tool);
        var lin = col[0];
        let ang = col[1];
        if (params.task == 2u) {
            lin = lin * inv_l;
        }
        jac[0][i] = lin.x;
        jac[1][i] = lin.y;
        jac[2][i] = lin.z;
        jac[3][i] = ang.x;
        jac[4][i] = ang.y;
        jac[5][i] = ang.z;
    }
    if (params.task == 0u) { return 2u; }
    if (params.task == 1u) { return 3u; }
    return 6u;
}

// Singular values of the m × n Jacobian: one-sided Jacobi (Hestenes) rotations of its rows until
// they are mutually orthogonal; the row norms are the singular values.
fn row_dot(a: u32, b: u32, n: u32) -> real {
    var s: real = 0.0;
    for (var k = 0u; k < n; k++) {
        s += jac[a][k] * jac[b][k];
    }
    return s;
}

fn orthogonalize_rows(m: u32, n: u32) {
    var norms: array<real, 6>;
    for (var sweep = 0u; sweep < 40u; sweep++) {
        // Squared row norms, recomputed each sweep and updated exactly by each rotation.
        for (var p = 0u; p < m; p++) {
            norms[p] = row_dot(p, p, n);
        }
        var rotated = false;
        for (var p = 0u; p < m; p++) {
            for (var q = p + 1u; q < m; q++) {
                let alpha = norms[p];
                let beta = norms[q];
                let gamma = row_dot(p, q, n);
                if (abs(gamma) <= TOL * sqrt(alpha * beta) || gamma == 0.0) {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                var t: real = 1.0;
                if (zeta != 0.0) {
                    t = sign(zeta) / (abs(zeta) + sqrt(1.0 + zeta * zeta));
                }
                let c = 1.0 / sqrt(1.0 + t * t);
                let s = c * t;
                for (var k = 0u; k < n; k++) {
                    let x = jac[p][k];
                    let y = jac[q][k];
                    jac[p][k] = c * x - s * y;
                    jac[q][k] = s * x + c * y;
                }
                norms[p] = alpha - t * gamma;
                norms[q] = beta + t * gamma;
            }
        }
        if (!rotated) {
            break;
        }
    }
}

// x^(1/m) for x > 0: an f32 estimate refined by Newton steps in `real`.
fn root(x: real, m: u32) -> real {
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

// DCI with Q = I: ½ Σ over the upper triangle of (M − (tr M / n) I)².
fn dci(n: u32) -> real {
    var tr: real = 0.0;
    for (var i = 0u; i < n; i++) {
        tr += mass[i][i];
    }
    let eps = tr / real(n);
    var mu: real = 0.0;
    for (var i = 0u; i < n; i++) {
        let d = mass[i][i] - eps;
        mu += 0.5 * d * d;
        for (var j = i + 1u; j < n; j++) {
            mu += 0.5 * mass[i][j] * mass[i][j];
        }
    }
    return mu;
}

// λmax/λmin of `mass` by cyclic Jacobi rotations (destroys `mass`).
fn cond_spd(n: u32) -> real {
    for (var sweep = 0u; sweep < 40u; sweep++) {
        var off: real = 0.0;
        var diag: real = 0.0;
        for (var i = 0u; i < n; i++) {
            diag += mass[i][i] * mass[i][i];
            for (var j = i + 1u; j < n; j++) {
                off += mass[i][j] * mass[i][j];
            }
        }
        if (off <= TOL * TOL * diag) {
            break;
        }
        for (var p = 0u; p < n; p++) {
            for (var q = p + 1u; q < n; q++) {
                let apq = mass[p][q];
                if (abs(apq) <= TOL * sqrt(abs(mass[p][p] * mass[q][q]))) {
                    continue;
                }
                let theta = (mass[q][q] - mass[p][p]) / (2.0 * apq);
                var t: real = 1.0;
                if (theta != 0.0) {
                    t = sign(theta) / (abs(theta) + sqrt(theta * theta + 1.0));
                }
                let c = 1.0 / sqrt(t * t + 1.0);
                let s = t * c;
                for (var k = 0u; k < n; k++) {
                    let mkp = mass[k][p];
                    let mkq = mass[k][q];
                    mass[k][p] = c * mkp - s * mkq;
                    mass[k][q] = s * mkp + c * mkq;
                }
                for (var k = 0u; k < n; k++) {
                    let mpk = mass[p][k];
                    let mqk = mass[q][k];
                    mass[p][k] = c * mpk - s * mqk;
                    mass[q][k] = s * mpk + c * mqk;
                }
            }
        }
    }
    var lo = mass[0][0];
    var hi = mass[0][0];
    for (var i = 1u; i < n; i++) {
        lo = min(lo, mass[i][i]);
        hi = max(hi, mass[i][i]);
    }
    if (lo <= 0.0) {
        return INFINITE;
    }
    return hi / lo;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let cfg = gid.x;
    if (cfg >= params.count) {
        return;
    }
    let n = min(params.n, MAX_DOF);
    for (var i = 0u; i < n; i++) {
        qv[i] = qs[cfg * n + i];
    }
    let tool = forward(n);
    let o = cfg * OUT_STRIDE;
    out[o] = tool.x;
    out[o + 1u] = tool.y;
    out[o + 2u] = tool.z;
    out[o + 9u] = 0.0;
    if ((params.flags & FLAG_KINEMATIC) != 0u) {
        let m = jacobian(n, tool);
        orthogonalize_rows(m, n);
        var smax: real = 0.0;
        var smin: real = 0.0;
        var prod: real = 1.0;
        var sumsq: real = 0.0;
        for (var i = 0u; i < m; i++) {
            let s2 = row_dot(i, i, n);
            let s = sqrt(s2);
            if (i == 0u || s > smax) { smax = s; }
            if (i == 0u || s < smin) { smin = s; }
            prod *= s;
            sumsq += s2;
        }
        out[o + 3u] = prod;
        out[o + 6u] = smin;
        if (smin > 0.0) {
            out[o + 4u] = smax / smin;
            // M3 = (Π σᵢ²)^(1/m) / mean σ², computed as the m-th root of Π (σᵢ² / mean σ²).
            let mean = sumsq / real(m);
            var scaled: real = 1.0;
            for (var i = 0u; i < m; i++) {
                scaled *= row_dot(i, i, n) / mean;
            }
            out[o + 5u] = root(scaled, m);
        } else {
            out[o + 4u] = INFINITE;
            out[o + 5u] = 0.0;
        }
    }
    if ((params.flags & FLAG_DYNAMIC) != 0u) {
        crba(n);
        out[o + 7u] = dci(n);
        out[o + 8u] = cond_spd(n);
    }
}
