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

    /// Configurations an invocation evaluates, their Jacobi loops side by side (PER): two where
    /// every round of both loops is a single pair (m ≤ 3 rows and n ≤ 3 joints), whose rotations
    /// otherwise form one dependent chain of square roots and a division; one where a round's
    /// pairs are already independent instructions. On lavapipe (the AVX-512 EPYC, 256-bit
    /// vectors), planar3's Jacobi loop for M was half its kernel time (4.5 ns a configuration a
    /// sweep); with two slots its kernel alone took 0.73× the time and its batches 0.80×
    /// (`examples/batch_kernel planar3 1 gpu`, medians of 6 alternating runs); a trial with three
    /// gave the same as two, and REDIESTRO with two 1.02× its kernel time (6 runs).
    pub(crate) fn per_invocation(self) -> usize {
        if self.task.dim() <= 3 && self.dof <= 3 { 2 } else { 1 }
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
         const PER: u32 = {per}u;\n\n",
        values.len(),
        values.join(", ")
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
        "    var s2s = array<array<real, 6>, PER>();\n    if ((FLAGS & FLAG_KINEMATIC) != 0u) { s2s = singular_values_squared(); }\n\
         \x20   var cond = array<real, PER>();\n    if ((FLAGS & FLAG_DYNAMIC) != 0u) { cond = cond_spd(); }\n",
    );
    for t in 0..per {
        let _ = writeln!(s, "    if (first + {t}u <= last) {{ record(first + {t}u, {t}u, s2s[{t}], cond[{t}]); }}");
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

/// `fn singular_values_squared() -> array<array<real, 6>, PER>`: one-sided Jacobi (Hestenes)
/// rotations of the m rows (each n long) of every slot's task Jacobian, the slots side by side,
/// until a sweep skips every pair of every slot (`negligible`, the skip test of the CPU kernel);
/// the squared row norms are σᵢ², the rest 0. A slot whose sweep skips every pair is left as it
/// is by the next (its tests see the same values), so each slot's result is what its own loop
/// would give.
fn singular_values_squared(s: &mut String, m: usize, n: usize, per: usize) {
    let j = |r: usize, k: usize, t: usize| format!("j{r}_{k}_{t}");
    let row_dot = |a: usize, b: usize, t: usize| {
        (0..n).map(|k| format!("{} * {}", j(a, k, t), j(b, k, t))).collect::<Vec<_>>().join(" + ")
    };
    s.push_str("fn singular_values_squared() -> array<array<real, 6>, PER> {\n");
    for t in 0..per {
        for r in 0..m {
            for k in 0..n {
                let _ = writeln!(s, "    var {} = held_jac[{t}u][{r}u][{k}u];", j(r, k, t));
            }
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    for t in 0..per {
        for r in 0..m {
            let _ = writeln!(s, "        var norm{r}_{t} = {};", row_dot(r, r, t));
        }
    }
    s.push_str("        var rotated = false;\n");
    for round in Rounds::new(m).iter() {
        for &(p, q) in round {
            for t in 0..per {
                let _ = writeln!(s, "        {{\n            let g = {};", row_dot(p, q, t));
                let _ = writeln!(s, "            let skip = negligible(g, norm{p}_{t}, norm{q}_{t});");
                s.push_str("            rotated = rotated || !skip;\n");
                let _ = writeln!(s, "            let r = rotation(norm{q}_{t} - norm{p}_{t}, g, skip);");
                for k in 0..n {
                    turn(s, &j(p, k, t), &j(q, k, t));
                }
                let _ =
                    writeln!(s, "            norm{p}_{t} -= r.x * g;\n            norm{q}_{t} += r.x * g;\n        }}");
            }
        }
    }
    s.push_str("        if (!rotated) { break; }\n    }\n    return array<array<real, 6>, PER>(\n");
    for t in 0..per {
        let norms: Vec<String> = (0..6).map(|r| if r < m { row_dot(r, r, t) } else { "0.0".into() }).collect();
        let _ = writeln!(s, "        array<real, 6>(\n            {}),", norms.join(",\n            "));
    }
    s.push_str("    );\n}\n\n");
}

/// `fn cond_spd() -> array<real, PER>`: λmax/λmin of every slot's `mass` (upper triangle) by
/// Jacobi rotations, the slots side by side, until every pair of every slot is `negligible` at
/// the start of a sweep (the skip test of the CPU kernel; a slot already there is left as it is,
/// as in `singular_values_squared`); +∞ (INFINITE) where the smallest eigenvalue is not positive.
fn cond_spd(s: &mut String, n: usize, per: usize) {
    let a = |i: usize, k: usize, t: usize| format!("a{}_{}_{t}", i.min(k), i.max(k));
    s.push_str("fn cond_spd() -> array<real, PER> {\n");
    for t in 0..per {
        for i in 0..n {
            for k in i..n {
                let _ = writeln!(s, "    var {} = held_mass[{t}u][{i}u][{k}u];", a(i, k, t));
            }
        }
    }
    s.push_str("    for (var sweep = 0u; sweep < 40u; sweep++) {\n");
    let tests: Vec<String> = (0..per)
        .flat_map(|t| (0..n).flat_map(move |i| (i + 1..n).map(move |k| (i, k, t))))
        .map(|(i, k, t)| format!("negligible({}, abs({}), abs({}))", a(i, k, t), a(i, i, t), a(k, k, t)))
        .collect();
    let _ =
        writeln!(s, "        if ({}) {{ break; }}", if tests.is_empty() { "true".into() } else { tests.join(" && ") });
    for round in Rounds::new(n).iter() {
        for &(p, q) in round {
            for t in 0..per {
                let (pp, qq, pq) = (a(p, p, t), a(q, q, t), a(p, q, t));
                let _ = writeln!(s, "        {{\n            let g = {pq};");
                let _ = writeln!(s, "            let skip = negligible(g, abs({pp}), abs({qq}));");
                let _ = writeln!(s, "            let r = rotation({qq} - {pp}, g, skip);");
                for k in (0..n).filter(|&k| k != p && k != q) {
                    turn(s, &a(k, p, t), &a(k, q, t));
                }
                let _ = writeln!(s, "            {pp} -= r.x * g;\n            {qq} += r.x * g;");
                let _ = writeln!(s, "            {pq} = select(0.0, g, skip);\n        }}");
            }
        }
    }
    s.push_str("    }\n    var cond = array<real, PER>();\n");
    for t in 0..per {
        let _ = writeln!(s, "    {{\n        var lo = {0};\n        var hi = {0};", a(0, 0, t));
        for i in 1..n {
            let _ = writeln!(s, "        lo = min(lo, {0});\n        hi = max(hi, {0});", a(i, i, t));
        }
        let _ = writeln!(s, "        cond[{t}] = select(hi / lo, INFINITE, lo <= 0.0);\n    }}");
    }
    s.push_str("    return cond;\n}\n");
}

/// The pair (x, y) turned by the rotation `r` in place.
fn turn(s: &mut String, x: &str, y: &str) {
    let _ = writeln!(s, "            {{ let v = turn(r, {x}, {y}); {x} = v.x; {y} = v.y; }}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pair_of_every_slot_is_rotated_once_a_sweep() {
        let r = crate::robot::rediestro();
        let s = specialization(Shape::new(&r, Outputs::ALL), &[0.0; 184]);
        // One slot: 15 pairs of the 6 rows of J, 21 pairs of the 7 joints.
        assert!(s.contains("const PER: u32 = 1u;"));
        assert_eq!(s.matches("let r = rotation(").count(), 15 + 21);
        for (p, q) in [(0, 5), (2, 3)] {
            assert_eq!(s.matches(&format!("let r = rotation(norm{q}_0 - norm{p}_0")).count(), 1);
        }
        for (p, q) in [(0, 6), (3, 4)] {
            assert_eq!(s.matches(&format!("let g = a{p}_{q}_0;")).count(), 1);
        }
        // planar3, two slots: the one pair of the 2 rows of J and the 3 pairs of the 3 joints, each
        // once a slot, and a measure and a record for each slot.
        let p3 = crate::robot::planar3();
        let s = specialization(Shape::new(&p3, Outputs::ALL), &[0.0; 88]);
        assert!(s.contains("const PER: u32 = 2u;"));
        assert_eq!(s.matches("let r = rotation(").count(), 2 * (1 + 3));
        for t in 0..2 {
            assert_eq!(s.matches(&format!("let r = rotation(norm1_{t} - norm0_{t}")).count(), 1);
            for (p, q) in [(0, 1), (0, 2), (1, 2)] {
                assert_eq!(s.matches(&format!("let g = a{p}_{q}_{t};")).count(), 1);
            }
            assert_eq!(s.matches(&format!("measure(min(first + {t}u, last), {t}u);")).count(), 1);
            assert_eq!(s.matches(&format!("record(first + {t}u, {t}u,")).count(), 1);
        }
    }
}
