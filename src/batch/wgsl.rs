//! The part of the measures kernel that the host writes for one robot and output set
//! (`shaders/measures.wgsl` calls it): the robot's values as the array `robot` with a constant
//! initializer, which the compiler folds into the arithmetic (a zero of a joint's fixed rotation
//! removes its products) — a `var<private>`, since as a WGSL `const` array lavapipe took 19 s to
//! compile the kernel of a random 7-joint arm (0.17 s this way); the constants `DOF`, `ROWS`,
//! `TASK`, `FLAGS` and `PER` ([`Shape::per_invocation`]); the loops over the joints — forward
//! kinematics, the task Jacobian, the CRBA mass matrix, the DCI — as calls of their hand-written
//! bodies (`shaders/common.wgsl`, `measures.wgsl`) with literal joint indices; the loop over an
//! invocation's slots (`slots`); and the two Jacobi loops — the singular values of the task
//! Jacobian and the eigenvalues of M — with every matrix entry of every slot a named value.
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

    /// Configurations an invocation evaluates, their Jacobi loops side by side as the components
    /// of `lanes` (PER): four where every round of both loops is a single pair (m ≤ 3 rows and
    /// n ≤ 3 joints), whose rotations otherwise form one dependent chain of square roots and a
    /// division; one where a round's pairs are already independent instructions. On lavapipe
    /// (the AVX-512 EPYC, 256-bit vectors), planar3's Jacobi loop for M was half its kernel time
    /// (4.5 ns a configuration a sweep, the samples on the instructions after each `vsqrtps`);
    /// the kernel alone with two slots took 0.76× the time of one, with four 0.80× and 0.91× that
    /// of two (medians of 6 alternating runs each), and REDIESTRO with two 1.01× the time of one
    /// (5 runs). Those times are of the kernel's source (`shader_source`) dispatched alone on
    /// batches of 131 072, outside `GpuEvaluator` (a harness not kept in the tree); a sweep's
    /// cost is from the same loop with its sweep count fixed.
    pub(crate) fn per_invocation(self) -> usize {
        if self.task.dim() <= 3 && self.dof <= 3 { 4 } else { 1 }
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
    let per = shape.per_invocation();
    let values: Vec<String> = robot.iter().map(|v| format!("{v:e}")).collect();
    let mut s = format!(
        "// Written by src/batch/wgsl.rs for n = {n}, m = {m}.\n\
         var<private> robot: array<real, {0}> = array<real, {0}>({1});\n\
         const DOF: u32 = {n}u;\nconst ROWS: u32 = {m}u;\nconst TASK: u32 = {task}u;\nconst FLAGS: u32 = {flags}u;\n\
         const PER: u32 = {per}u;\nalias lanes = {lane_type};\nalias flags = {flag_type};\n\n",
        values.len(),
        values.join(", "),
        lane_type = if per == 1 { "real".to_string() } else { format!("vec{per}<real>") },
        flag_type = if per == 1 { "bool".to_string() } else { format!("vec{per}<bool>") },
    );
    joint_loops(&mut s, n);
    slots(&mut s, per);
    singular_values_squared(&mut s, m, n, per);
    cond_spd(&mut s, n, per);
    s
}

/// `slots(first, last)`: configurations `first` … `first + PER − 1` (the last one, `last`, in
/// the slots past it) measured into their slots, the Jacobi loops of all slots, and the records
/// of those up to `last`.
fn slots(s: &mut String, per: usize) {
    s.push_str("fn slots(first: u32, last: u32) {\n");
    for t in 0..per {
        let _ = writeln!(s, "    measure(min(first + {t}u, last), {t}u);");
    }
    s.push_str(
        "    var s2s = array<lanes, 6>();\n    if ((FLAGS & FLAG_KINEMATIC) != 0u) { s2s = singular_values_squared(); }\n\
         \x20   var cond = lanes(0.0);\n    if ((FLAGS & FLAG_DYNAMIC) != 0u) { cond = cond_spd(); }\n",
    );
    for t in 0..per {
        let s2: Vec<String> = (0..6).map(|r| pick(per, &format!("s2s[{r}]"), t)).collect();
        let _ = writeln!(
            s,
            "    if (first + {t}u <= last) {{\n        record(first + {t}u, {t}u, array<real, 6>({}), {});\n    }}",
            s2.join(", "),
            pick(per, "cond", t)
        );
    }
    s.push_str("}\n\n");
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

/// `fn singular_values_squared() -> array<lanes, 6>`: one-sided Jacobi (Hestenes) rotations of
/// the m rows (each n long) of the task Jacobians of the slots (a slot in each component of
/// `lanes`), until a sweep skips every pair of every slot (`negligible`, the skip test of the
/// CPU kernel); the squared row norms are σᵢ², the rest 0. A slot whose sweep skips every pair
/// is left as it is by the next (its tests see the same values), so each slot's result is what
/// its own loop would give.
fn singular_values_squared(s: &mut String, m: usize, n: usize, per: usize) {
    let j = |r: usize, k: usize| format!("j{r}_{k}");
    let row_dot =
        |a: usize, b: usize| (0..n).map(|k| format!("{} * {}", j(a, k), j(b, k))).collect::<Vec<_>>().join(" + ");
    s.push_str("fn singular_values_squared() -> array<lanes, 6> {\n");
    for r in 0..m {
        for k in 0..n {
            let _ = writeln!(s, "    var {} = {};", j(r, k), gather(per, &format!("held_jac[{{}}u][{r}u][{k}u]")));
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    for r in 0..m {
        let _ = writeln!(s, "        var norm{r} = {};", row_dot(r, r));
    }
    s.push_str("        var rotated = flags(false);\n");
    for round in Rounds::new(m).iter() {
        for &(p, q) in round {
            let _ = writeln!(s, "        {{\n            let g = {};", row_dot(p, q));
            let _ = writeln!(s, "            let skip = negligible(g, norm{p}, norm{q});");
            s.push_str("            rotated = rotated | !skip;\n");
            let _ = writeln!(s, "            let r = rotation(norm{q} - norm{p}, g, skip);");
            for k in 0..n {
                turn(s, &j(p, k), &j(q, k));
            }
            let _ = writeln!(s, "            norm{p} -= r.t * g;\n            norm{q} += r.t * g;\n        }}");
        }
    }
    s.push_str("        if (!any(rotated)) { break; }\n    }\n");
    let norms: Vec<String> = (0..6).map(|r| if r < m { row_dot(r, r) } else { "lanes(0.0)".into() }).collect();
    let _ = writeln!(s, "    return array<lanes, 6>(\n        {});\n}}\n", norms.join(",\n        "));
}

/// `fn cond_spd() -> lanes`: λmax/λmin of the slots' `mass` (upper triangle) by Jacobi rotations
/// until every pair of every slot is `negligible` at the start of a sweep (the skip test of the
/// CPU kernel; a slot already there is left as it is, as in `singular_values_squared`); +∞
/// (INFINITE) where the smallest eigenvalue is not positive.
fn cond_spd(s: &mut String, n: usize, per: usize) {
    let a = |i: usize, k: usize| format!("a{}_{}", i.min(k), i.max(k));
    s.push_str("fn cond_spd() -> lanes {\n");
    for i in 0..n {
        for k in i..n {
            let _ = writeln!(s, "    var {} = {};", a(i, k), gather(per, &format!("held_mass[{{}}u][{i}u][{k}u]")));
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    let tests: Vec<String> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |k| (i, k)))
        .map(|(i, k)| format!("negligible({}, abs({}), abs({}))", a(i, k), a(i, i), a(k, k)))
        .collect();
    let _ = writeln!(
        s,
        "        if (all({})) {{ break; }}",
        if tests.is_empty() { "flags(true)".into() } else { tests.join(" & ") }
    );
    for round in Rounds::new(n).iter() {
        for &(p, q) in round {
            let (pp, qq, pq) = (a(p, p), a(q, q), a(p, q));
            let _ = writeln!(s, "        {{\n            let g = {pq};");
            let _ = writeln!(s, "            let skip = negligible(g, abs({pp}), abs({qq}));");
            let _ = writeln!(s, "            let r = rotation({qq} - {pp}, g, skip);");
            for k in (0..n).filter(|&k| k != p && k != q) {
                turn(s, &a(k, p), &a(k, q));
            }
            let _ = writeln!(s, "            {pp} -= r.t * g;\n            {qq} += r.t * g;");
            let _ = writeln!(s, "            {pq} = select(lanes(0.0), g, skip);\n        }}");
        }
    }
    s.push_str("    }\n");
    let _ = writeln!(s, "    var lo = {0};\n    var hi = {0};", a(0, 0));
    for i in 1..n {
        let _ = writeln!(s, "    lo = min(lo, {0});\n    hi = max(hi, {0});", a(i, i));
    }
    s.push_str("    return select(hi / lo, lanes(INFINITE), lo <= lanes(0.0));\n}\n");
}

/// A `lanes` value of the slots' `held` entries (`{}` in `held` stands for the slot).
fn gather(per: usize, held: &str) -> String {
    let parts: Vec<String> = (0..per).map(|t| held.replacen("{}", &t.to_string(), 1)).collect();
    format!("lanes({})", parts.join(", "))
}

/// Slot `t` of a `lanes` value.
fn pick(per: usize, value: &str, t: usize) -> String {
    if per == 1 { value.to_string() } else { format!("{value}[{t}]") }
}

/// The pair (x, y) turned by the rotation `r` in place.
fn turn(s: &mut String, x: &str, y: &str) {
    let _ = writeln!(s, "            {{ let v = turn(r, {x}, {y}); {x} = v[0]; {y} = v[1]; }}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pair_is_rotated_once_a_sweep_for_every_slot() {
        let r = crate::robot::rediestro();
        let s = specialization(Shape::new(&r, Outputs::ALL), &[0.0; 184]);
        // One slot: 15 pairs of the 6 rows of J, 21 pairs of the 7 joints.
        assert!(s.contains("const PER: u32 = 1u;\nalias lanes = real;\nalias flags = bool;"));
        assert_eq!(s.matches("let r = rotation(").count(), 15 + 21);
        for (p, q) in [(0, 5), (2, 3)] {
            assert_eq!(s.matches(&format!("let r = rotation(norm{q} - norm{p}")).count(), 1);
        }
        for (p, q) in [(0, 6), (3, 4)] {
            assert_eq!(s.matches(&format!("let g = a{p}_{q};")).count(), 1);
        }
        assert_eq!(s.matches("var a3_4 = lanes(held_mass[0u][3u][4u]);").count(), 1);
        // planar3, four slots as the components of `lanes`: the one pair of the 2 rows of J and
        // the 3 pairs of the 3 joints, each entry taken from every slot, and a measure and a
        // record for each slot.
        let p3 = crate::robot::planar3();
        let s = specialization(Shape::new(&p3, Outputs::ALL), &[0.0; 88]);
        assert!(s.contains("const PER: u32 = 4u;\nalias lanes = vec4<real>;\nalias flags = vec4<bool>;"));
        assert_eq!(s.matches("let r = rotation(").count(), 1 + 3);
        assert_eq!(s.matches("let r = rotation(norm1 - norm0").count(), 1);
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            assert_eq!(s.matches(&format!("let g = a{p}_{q};")).count(), 1);
            let held = format!(
                "var a{p}_{q} = lanes(held_mass[0u][{p}u][{q}u], held_mass[1u][{p}u][{q}u], held_mass[2u][{p}u][{q}u], held_mass[3u][{p}u][{q}u]);"
            );
            assert_eq!(s.matches(&held).count(), 1);
        }
        for t in 0..4 {
            assert_eq!(s.matches(&format!("measure(min(first + {t}u, last), {t}u);")).count(), 1);
            assert_eq!(s.matches(&format!("record(first + {t}u, {t}u, array<real, 6>(s2s[0][{t}],")).count(), 1);
        }
    }
}
