//! The part of the measures kernel that the host writes for one robot and output set
//! (`shaders/measures.wgsl` calls it): the robot's values as the array `robot` with a constant
//! initializer, which the compiler folds into the arithmetic (a zero of a joint's fixed rotation
//! removes its products) — a `var<private>`, since as a WGSL `const` array lavapipe took 19 s to
//! compile the kernel of a random 7-joint arm (0.17 s this way); the constants `DOF`, `ROWS`, `TASK` and `FLAGS`; the loops
//! over the joints — forward kinematics, the task Jacobian, the CRBA mass matrix, the DCI — as
//! calls of their hand-written bodies (`shaders/common.wgsl`, `measures.wgsl`) with literal joint
//! indices; and the two Jacobi loops — the singular values of the task Jacobian and the
//! eigenvalues of M — with every matrix entry a named value.
//!
//! A shader compiler keeps a per-invocation array in registers only where every index into it is
//! a constant. Loops over a robot's joints and over the pairs (p, q) of the Jacobi sweeps index
//! their arrays by run-time values, which lavapipe compiles to per-invocation scratch memory (and
//! a hardware GPU to local memory); written out for the shape, they are straight-line code on
//! registers. The pairs come in the round-robin order of the CPU kernel ([`Rounds`]), so that the
//! rotations of a round, which touch disjoint rows, are independent instructions.

use super::Outputs;
use super::kernel::Rounds;
use crate::robot::{Robot, Task};
use std::fmt::Write;

/// The shape of what one measures pipeline is compiled for.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Shape {
    /// Number of joints n.
    pub dof: usize,
    /// The task: the rows m of the Jacobian the measures use (2 planar, 3 position, 6 pose).
    pub task: Task,
    /// Which measures are computed.
    pub outputs: Outputs,
}

impl Shape {
    pub(crate) fn new(robot: &Robot, outputs: Outputs) -> Shape {
        Shape { dof: robot.dof(), task: robot.task, outputs }
    }
}

/// The WGSL that completes `measures.wgsl` for a shape and the robot's values (`pack_robot`'s
/// layout), each written so that it reads back as the same f64 (and rounds to the nearest f32).
pub(crate) fn specialization(shape: Shape, robot: &[f64]) -> String {
    let (n, m) = (shape.dof, shape.task.dim());
    let task = match shape.task {
        Task::Planar => 0,
        Task::Position => 1,
        Task::Pose => 2,
    };
    let flags = shape.outputs.kinematic as u32 | (shape.outputs.dynamic as u32) << 1;
    let values: Vec<String> = robot.iter().map(|v| format!("{v:e}")).collect();
    let mut s = format!(
        "// Written by src/batch/wgsl.rs for n = {n}, m = {m}.\n\
         var<private> robot: array<real, {0}> = array<real, {0}>({1});\n\
         const DOF: u32 = {n}u;\nconst ROWS: u32 = {m}u;\nconst TASK: u32 = {task}u;\nconst FLAGS: u32 = {flags}u;\n\n",
        values.len(),
        values.join(", ")
    );
    joint_loops(&mut s, n);
    singular_values_squared(&mut s, m, n);
    cond_spd(&mut s, n);
    s
}

/// `kinematics(cfg)`: the joint values of configuration `cfg` into `qv` and the forward
/// kinematics, returning the tool point; `task_jacobian(tool)`; `mass_matrix()`, the CRBA from
/// the last joint to the first; `dci()`, the DCI with Q = I (4.9), ½ Σ over the upper triangle
/// of (M − (tr M / n) I)².
fn joint_loops(s: &mut String, n: usize) {
    s.push_str("fn kinematics(cfg: u32) -> vec3<real> {\n");
    for i in 0..n {
        let _ = writeln!(s, "    qv[{i}] = qs[cfg * DOF + {i}u];");
    }
    s.push_str("    forward_start();\n");
    for i in 0..n {
        let _ = writeln!(s, "    forward_step({i}u);");
    }
    s.push_str("    return tool_org;\n}\n\nfn task_jacobian(tool: vec3<real>) {\n");
    for i in 0..n {
        let _ = writeln!(s, "    jacobian_into({i}u, tool);");
    }
    s.push_str("}\n\nfn mass_matrix() {\n    crba_start();\n");
    for j in (0..n).rev() {
        let _ = writeln!(s, "    crba_step({j}u);");
        for i in 0..=j {
            let _ = writeln!(s, "    crba_entry({i}u, {j}u);");
        }
    }
    let trace: Vec<String> = (0..n).map(|i| format!("mass[{i}][{i}]")).collect();
    let _ = writeln!(
        s,
        "}}\n\nfn dci() -> real {{\n    let eps = ({}) / {n}.0;\n    var mu: real = 0.0;",
        trace.join(" + ")
    );
    for i in 0..n {
        let _ = writeln!(s, "    mu += 0.5 * (mass[{i}][{i}] - eps) * (mass[{i}][{i}] - eps);");
        for k in i + 1..n {
            let _ = writeln!(s, "    mu += 0.5 * mass[{i}][{k}] * mass[{i}][{k}];");
        }
    }
    s.push_str("    return mu;\n}\n\n");
}

/// `fn singular_values_squared() -> array<real, 6>`: one-sided Jacobi (Hestenes) rotations of
/// the m rows of `jac` (each n long) until a sweep skips every pair (`negligible`, the skip test
/// of the CPU kernel); the squared row norms are σᵢ², the rest 0.
fn singular_values_squared(s: &mut String, m: usize, n: usize) {
    let j = |r: usize, k: usize| format!("j{r}_{k}");
    let row_dot =
        |a: usize, b: usize| (0..n).map(|k| format!("{} * {}", j(a, k), j(b, k))).collect::<Vec<_>>().join(" + ");
    s.push_str("fn singular_values_squared() -> array<real, 6> {\n");
    for r in 0..m {
        for k in 0..n {
            let _ = writeln!(s, "    var {} = jac[{r}][{k}];", j(r, k));
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    for r in 0..m {
        let _ = writeln!(s, "        var norm{r} = {};", row_dot(r, r));
    }
    s.push_str("        var rotated = false;\n");
    for round in Rounds::new(m).iter() {
        for &(p, q) in round {
            let _ = writeln!(s, "        {{\n            let g = {};", row_dot(p, q));
            let _ = writeln!(s, "            let skip = negligible(g, norm{p}, norm{q});");
            s.push_str("            rotated = rotated || !skip;\n");
            let _ = writeln!(s, "            let r = rotation(norm{q} - norm{p}, g, skip);");
            for k in 0..n {
                turn(s, &j(p, k), &j(q, k));
            }
            let _ = writeln!(s, "            norm{p} -= r.x * g;\n            norm{q} += r.x * g;\n        }}");
        }
    }
    s.push_str("        if (!rotated) { break; }\n    }\n");
    let norms: Vec<String> = (0..6).map(|r| if r < m { row_dot(r, r) } else { "0.0".into() }).collect();
    let _ = writeln!(s, "    return array<real, 6>(\n        {});\n}}\n", norms.join(",\n        "));
}

/// `fn cond_spd() -> real`: λmax/λmin of `mass` (upper triangle) by Jacobi rotations until every
/// pair is `negligible` at the start of a sweep (the skip test of the CPU kernel); +∞ (INFINITE)
/// where the smallest eigenvalue is not positive.
fn cond_spd(s: &mut String, n: usize) {
    let a = |i: usize, k: usize| format!("a{}_{}", i.min(k), i.max(k));
    s.push_str("fn cond_spd() -> real {\n");
    for i in 0..n {
        for k in i..n {
            let _ = writeln!(s, "    var {} = mass[{i}][{k}];", a(i, k));
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    let tests: Vec<String> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |k| (i, k)))
        .map(|(i, k)| format!("negligible({}, abs({}), abs({}))", a(i, k), a(i, i), a(k, k)))
        .collect();
    let _ =
        writeln!(s, "        if ({}) {{ break; }}", if tests.is_empty() { "true".into() } else { tests.join(" && ") });
    for round in Rounds::new(n).iter() {
        for &(p, q) in round {
            let (pp, qq, pq) = (a(p, p), a(q, q), a(p, q));
            let _ = writeln!(s, "        {{\n            let g = {pq};");
            let _ = writeln!(s, "            let skip = negligible(g, abs({pp}), abs({qq}));");
            let _ = writeln!(s, "            let r = rotation({qq} - {pp}, g, skip);");
            for k in (0..n).filter(|&k| k != p && k != q) {
                turn(s, &a(k, p), &a(k, q));
            }
            let _ = writeln!(s, "            {pp} -= r.x * g;\n            {qq} += r.x * g;");
            let _ = writeln!(s, "            {pq} = select(0.0, g, skip);\n        }}");
        }
    }
    s.push_str("    }\n");
    let _ = writeln!(s, "    var lo = {0};\n    var hi = {0};", a(0, 0));
    for i in 1..n {
        let _ = writeln!(s, "    lo = min(lo, {0});\n    hi = max(hi, {0});", a(i, i));
    }
    s.push_str("    if (lo <= 0.0) { return INFINITE; }\n    return hi / lo;\n}\n");
}

/// The pair (x, y) turned by the rotation `r` in place.
fn turn(s: &mut String, x: &str, y: &str) {
    let _ = writeln!(s, "            {{ let v = turn(r, {x}, {y}); {x} = v.x; {y} = v.y; }}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pair_is_rotated_once_a_sweep() {
        let r = crate::robot::rediestro();
        let s = specialization(Shape::new(&r, Outputs::ALL), &[0.0; 184]);
        // 15 pairs of the 6 rows of J, 21 pairs of the 7 joints.
        assert_eq!(s.matches("let r = rotation(").count(), 15 + 21);
        for (p, q) in [(0, 5), (2, 3)] {
            assert_eq!(s.matches(&format!("let r = rotation(norm{q} - norm{p}")).count(), 1);
        }
        for (p, q) in [(0, 6), (3, 4)] {
            assert_eq!(s.matches(&format!("let g = a{p}_{q};")).count(), 1);
        }
    }
}
