//! RRODM: the optimality conditions against finite differences of H and φ, Newton convergence
//! on the built-in runs, optimality of the returned torques by an independent simulation, the
//! thesis's claim on cond(M), and bad input.

mod common;

use common::*;
use dexplore::batch::CpuEvaluator;
use dexplore::commands::{RrodmResult, rrodm_options, solve_rrodm};
use dexplore::dynamics::{forward_dynamics, inverse_dynamics, mass_matrix};
use dexplore::kinematics::forward;
use dexplore::measures::{DciWeights, dci};
use dexplore::resolve::rrodm::{RrodmProblem, Weights};
use dexplore::resolve::task::task_error;
use dexplore::scenario::{Scenario, builtin_scenario};
use dexplore::solver::{Boundary, Rhs};
use dexplore::trajectory::TaskPath;
use dexplore::util::SplitMix64;
use nalgebra::{DVector, Vector3};
use std::sync::OnceLock;

/// H(y, λ, τ) = L + λ₁ᵀq̇ + λ₂ᵀM⁻¹(τ − b), L = μ + ½τᵀRτ + ½eᵀSe + ½q̇ᵀVq̇, from the core's
/// dynamics and measures.
fn hamiltonian(p: &RrodmProblem, t: f64, z: &[f64], tau: &[f64]) -> f64 {
    let n = p.robot.dof();
    let (q, v, l1, l2) = (&z[..n], &z[n..2 * n], &z[2 * n..3 * n], &z[3 * n..]);
    let m = mass_matrix(p.robot, q);
    let mu = dci(&m, &DciWeights(Some(p.weights.q.clone())));
    let e = task_error(p.robot, &forward(p.robot, q), &p.path.at(t));
    let l = mu
        + 0.5 * tau.iter().zip(&p.weights.r).map(|(a, r)| r * a * a).sum::<f64>()
        + 0.5 * e.iter().zip(&p.weights.s).map(|(a, s)| s * a * a).sum::<f64>()
        + 0.5 * v.iter().zip(&p.weights.v).map(|(a, w)| w * a * a).sum::<f64>();
    let qdd = forward_dynamics(p.robot, q, v, tau).unwrap();
    l + l1.iter().zip(v).map(|(a, b)| a * b).sum::<f64>() + l2.iter().zip(qdd.iter()).map(|(a, b)| a * b).sum::<f64>()
}

fn problems() -> Vec<(dexplore::Robot, TaskPath)> {
    let mut v = Vec::new();
    for robot in [dexplore::robot::planar3(), dexplore::robot::rediestro(), random_arm()] {
        let q0 = robot.home.clone().unwrap_or(vec![0.3; robot.dof()]);
        let c = forward(&robot, &q0);
        let path = TaskPath {
            position: dexplore::trajectory::PositionPath::Line {
                from: c.tool.pos,
                to: c.tool.pos + Vector3::new(0.2, -0.1, 0.15),
            },
            orientation: TaskPath::turn(c.tool.rot, Vector3::new(0.3, 1.0, -0.2), 0.4),
            duration: 1.0,
        };
        v.push((robot, path));
    }
    v
}

#[test]
fn right_hand_side_is_the_symplectic_gradient_of_h_at_the_optimal_torque() {
    let mut rng = SplitMix64::new(61);
    for (robot, path) in problems() {
        let (n, m) = (robot.dof(), robot.task_dim());
        let w = Weights {
            q: (0..n * (n + 1) / 2).map(|_| rng.range(0.0, 0.1)).collect(),
            r: (0..n).map(|_| rng.range(0.01, 0.1)).collect(),
            s: (0..m).map(|_| rng.range(10.0, 100.0)).collect(),
            w1: vec![10.0; m],
            w2: vec![5.0; m],
            v: (0..n).map(|_| rng.range(0.0, 0.5)).collect(),
        };
        let p = RrodmProblem::new(&robot, &path, w, &vec![0.0; n], &vec![0.0; n]);
        for _ in 0..5 {
            let (q, v, _) = random_state(&robot, &mut rng);
            let mut z: Vec<f64> = q.clone();
            z.extend(&v);
            z.extend((0..2 * n).map(|_| rng.normal()));
            let t = rng.uniform();
            let f = p.f(t, &DVector::from_column_slice(&z)).unwrap();
            let tau = p.torque(&z).unwrap();
            let h = 1e-6;
            // ∂H/∂τ = 0 at τ* (4.50).
            for k in 0..n {
                let d = (hamiltonian(&p, t, &z, &bump(&tau, k, h)) - hamiltonian(&p, t, &z, &bump(&tau, k, -h)))
                    / (2.0 * h);
                assert!(
                    d.abs() < 1e-5 * (1.0 + tau.iter().map(|x| x.abs()).fold(0.0, f64::max)),
                    "{}: ∂H/∂τ{k} = {d}",
                    robot.name
                );
            }
            // ẏ = ∂H/∂λ and λ̇ = −∂H/∂y, partials at fixed τ.
            let scale = 1.0 + f.amax();
            for k in 0..4 * n {
                let d = (hamiltonian(&p, t, &bump(&z, k, h), &tau) - hamiltonian(&p, t, &bump(&z, k, -h), &tau))
                    / (2.0 * h);
                let want = if k < 2 * n { -f[2 * n + k] } else { f[k - 2 * n] };
                assert!((d - want).abs() < 1e-6 * scale, "{}: component {k}: FD {d} vs rhs {want}", robot.name);
            }
            // The Jacobian the Newton iteration uses, against central differences of f.
            let (_, a) = p.f_jac(t, &DVector::from_column_slice(&z)).unwrap();
            for k in 0..4 * n {
                let fd = (p.f(t, &DVector::from_column_slice(&bump(&z, k, h))).unwrap()
                    - p.f(t, &DVector::from_column_slice(&bump(&z, k, -h))).unwrap())
                    / (2.0 * h);
                assert!((a.column(k) - &fd).amax() < 1e-5 * scale, "{}: Jacobian column {k}", robot.name);
            }
        }
    }
}

#[test]
fn terminal_conditions_are_the_gradient_of_phi() {
    let mut rng = SplitMix64::new(62);
    for (robot, path) in problems() {
        let (n, m) = (robot.dof(), robot.task_dim());
        let weights = Weights::scalar(n, m, 0.0, 1.0, 1.0, 300.0, 70.0);
        let p = RrodmProblem::new(&robot, &path, weights, &vec![0.0; n], &vec![0.0; n]);
        for _ in 0..5 {
            let (q, v, _) = random_state(&robot, &mut rng);
            let mut z = q.clone();
            z.extend(&v);
            z.extend(vec![0.0; 2 * n]);
            let (r, j) = p.terminal(&DVector::from_column_slice(&z)).unwrap();
            let h = 1e-6;
            let y: Vec<f64> = z[..2 * n].to_vec();
            let phi = |y: &[f64]| p.terminal_cost(&y[..n], &y[n..]);
            for k in 0..2 * n {
                let d = (phi(&bump(&y, k, h)) - phi(&bump(&y, k, -h))) / (2.0 * h);
                // λ = 0 here, so the residual is −∇φ.
                assert!((r[k] + d).abs() < 1e-6 * (1.0 + d.abs()), "{}: ∂φ/∂y{k}: {} vs {d}", robot.name, -r[k]);
            }
            // Its Jacobian against differences of the residual.
            for k in 0..2 * n {
                let rp = p.terminal(&DVector::from_column_slice(&bump(&z, k, h))).unwrap().0;
                let rm = p.terminal(&DVector::from_column_slice(&bump(&z, k, -h))).unwrap().0;
                let fd = (rp - rm) / (2.0 * h);
                assert!(
                    (j.column(k) - &fd).amax() < 1e-5 * (1.0 + fd.amax()),
                    "{}: terminal Jacobian column {k}",
                    robot.name
                );
            }
        }
    }
}

/// The four built-in runs, solved once.
fn runs() -> &'static Vec<(String, f64, Scenario, RrodmResult)> {
    static RUNS: OnceLock<Vec<(String, f64, Scenario, RrodmResult)>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let mut v = Vec::new();
        for name in ["planar-rrodm", "rediestro-rrodm"] {
            for qs in [1.0, 0.0] {
                let s = builtin_scenario(name).unwrap();
                let o = rrodm_options(&s, Some(qs)).unwrap();
                let r = solve_rrodm(&s, o, &CpuEvaluator::new()).unwrap();
                v.push((name.to_string(), qs, s, r));
            }
        }
        v
    })
}

#[test]
fn newton_converges_quadratically_on_all_four_builtin_runs() {
    let mut rng = SplitMix64::new(67);
    for (name, qs, s, r) in runs() {
        // The returned nodes solve the shooting equations: defects and boundary residuals from a
        // fresh integration (not the solver's own last residual).
        let problem = r.problem(s);
        let (times, nodes) = (&r.run.times, &r.run.solution.nodes);
        let substeps = r.run.refinement.map_or(r.run.substeps, |(k, _, _)| k);
        let mut fresh =
            problem.initial(&nodes[0]).unwrap().0.amax().max(problem.terminal(nodes.last().unwrap()).unwrap().0.amax());
        for i in 0..nodes.len() - 1 {
            let end =
                dexplore::solver::rk4(&problem, times[i], times[i + 1], &nodes[i], substeps, None, false).unwrap().end;
            let scaled = (&end - &nodes[i + 1]).zip_map(&nodes[i + 1], |d, z| d.abs() / (1.0 + z.abs())).max();
            fresh = fresh.max(scaled);
        }
        assert!(fresh <= 1e-9, "{name} Q×{qs}: fresh residual {fresh:e}");
        // The default solve keeps a Newton matrix while steps contract fast, and builds it from
        // the linearized sensitivities, so its rate is not the test of the Jacobian. Plain Newton
        // (a new exact matrix every iteration) on the solve's grid, from that grid's own solution
        // z* moved by ε·d (d fixed, random), must take a full first step whose residual scales
        // as ε² while the initial one scales as ε: only an exact Jacobian of the right-hand side
        // and boundary conditions gives that.
        let o = rrodm_options(s, Some(*qs)).unwrap();
        let plain = dexplore::solver::ShootingOptions {
            substeps: r.run.substeps,
            reuse_contraction: 0.0,
            jacobian: dexplore::solver::Jacobian::Exact,
            ..o.shooting
        };
        let star = dexplore::solver::shoot(&problem, &problem, times, nodes.clone(), &plain).unwrap().nodes;
        let dir: Vec<DVector<f64>> = star.iter().map(|z| z.map(|x| (1.0 + x.abs()) * rng.normal())).collect();
        let first = |eps: f64| {
            let start: Vec<DVector<f64>> = star.iter().zip(&dir).map(|(z, d)| z + d * eps).collect();
            let sol = dexplore::solver::shoot(&problem, &problem, times, start, &plain).unwrap();
            assert_eq!(sol.report.matrices, sol.report.iterations, "{name}: one matrix per iteration");
            assert!(sol.report.residuals.len() >= 2 && sol.report.damping[0] == 1.0, "{name}: {:?}", sol.report);
            (sol.report.residuals[0], sol.report.residuals[1])
        };
        let ((a0, a1), (b0, b1)) = (first(1e-5), first(1e-6));
        eprintln!("{name} Q×{qs}: ε = 1e-5: {a0:.3e} → {a1:.3e}; ε = 1e-6: {b0:.3e} → {b1:.3e}");
        assert!((9.0..11.0).contains(&(a0 / b0)), "{name} Q×{qs}: initial residuals {a0:e}, {b0:e} not ∝ ε");
        assert!((80.0..125.0).contains(&(a1 / b1)), "{name} Q×{qs}: first-step residuals {a1:e}, {b1:e} not ∝ ε²");
    }
}

/// Degree-5 Lagrange interpolation of uniform samples (the six nearest), O(h⁶) accurate.
fn spline(t: &[f64], y: &[f64]) -> impl Fn(f64) -> f64 + use<> {
    let (t, y) = (t.to_vec(), y.to_vec());
    let h = t[1] - t[0];
    move |s: f64| {
        let k = t.len();
        let i = ((s - t[0]) / h).floor() as isize;
        let lo = (i - 2).clamp(0, k as isize - 6) as usize;
        (lo..lo + 6)
            .map(|j| {
                let l: f64 = (lo..lo + 6).filter(|&m| m != j).map(|m| (s - t[m]) / (t[j] - t[m])).product();
                l * y[j]
            })
            .sum()
    }
}

/// Simulates M q̈ + b = τ(t) + ε δτ(t) with classical RK4 at 40 steps per output interval and
/// accumulates P = φ + ∫L dt (an integrator independent of the solver's shooting segments).
fn simulate(s: &Scenario, r: &RrodmResult, eps: f64, dtau: &dyn Fn(f64) -> Vec<f64>) -> (Vec<Vec<f64>>, f64) {
    let robot = &s.robot;
    let n = robot.dof();
    let t: Vec<f64> = r.samples.iter().map(|x| x.t).collect();
    let splines: Vec<_> = (0..n).map(|i| spline(&t, &r.samples.iter().map(|x| x.tau[i]).collect::<Vec<_>>())).collect();
    let tau = |time: f64| -> Vec<f64> { (0..n).map(|i| splines[i](time) + eps * dtau(time)[i]).collect() };
    let p = r.problem(s);
    let f = |time: f64, y: &[f64]| -> Vec<f64> {
        let qdd = forward_dynamics(robot, &y[..n], &y[n..2 * n], &tau(time)).unwrap();
        let mut d = y[n..2 * n].to_vec();
        d.extend(qdd.iter());
        d.push(p.running_cost(time, &y[..n], &y[n..2 * n], &tau(time)));
        d
    };
    let mut y: Vec<f64> = r.q0.clone();
    y.extend(vec![0.0; n]);
    y.push(0.0);
    let mut out = vec![y[..n].to_vec()];
    let sub = 40;
    for w in t.windows(2) {
        let h = (w[1] - w[0]) / sub as f64;
        for k in 0..sub {
            let t0 = w[0] + h * k as f64;
            let k1 = f(t0, &y);
            let y2: Vec<f64> = y.iter().zip(&k1).map(|(a, b)| a + h / 2.0 * b).collect();
            let k2 = f(t0 + h / 2.0, &y2);
            let y3: Vec<f64> = y.iter().zip(&k2).map(|(a, b)| a + h / 2.0 * b).collect();
            let k3 = f(t0 + h / 2.0, &y3);
            let y4: Vec<f64> = y.iter().zip(&k3).map(|(a, b)| a + h * b).collect();
            let k4 = f(t0 + h, &y4);
            for i in 0..y.len() {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out.push(y[..n].to_vec());
    }
    let cost = y[2 * n] + p.terminal_cost(&y[..n], &y[n..2 * n]);
    (out, cost)
}

#[test]
fn returned_torques_reproduce_the_motion_and_are_optimal() {
    for (name, qs, s, r) in runs() {
        if name == "rediestro-rrodm" && *qs != 0.0 {
            continue; // one REDIESTRO run keeps the test short; both planar runs are checked
        }
        check_optimal(name, *qs, s, r, [3e-3, 1e-3, 3e-4]);
    }
}

/// A REDIESTRO line on which Newton fails from the kinematic guess (directly and with
/// continuation in Q; continuation in S solved it before the direct method): the direct method's
/// guess solves it, and the result passes the same independent checks of optimality.
#[test]
fn the_direct_method_solves_a_line_the_kinematic_guess_cannot() {
    let mut s = builtin_scenario("rediestro-rrodm").unwrap();
    let start = s.path.at(0.0);
    s.path = TaskPath::line(start.p, nalgebra::Vector3::new(0.2382, 0.1739, 0.2380), start.r, 1.0);
    let o = rrodm_options(&s, None).unwrap();
    let r = solve_rrodm(&s, o, &CpuEvaluator::new()).unwrap();
    assert!(r.run.guess.starts_with("direct"), "expected the direct method's guess, got {}", r.run.guess);
    check_optimal("rediestro line", 1.0, &s, &r, [3e-3, 1e-3, 3e-4]);
}

#[test]
fn a_line_whose_rrokm_guess_folds_is_solved_from_the_pseudoinverse_guess() {
    // Problem 19 of studies/seeding: the M3-optimal self-motion folds along this line, the RROKM
    // motion jumps and its guess cannot be integrated.
    let mut s = builtin_scenario("rediestro-rrodm").unwrap();
    let start = s.path.at(0.0);
    s.path = TaskPath::line(start.p, nalgebra::Vector3::new(-0.181865, 0.168498, 0.018073), start.r, 1.0);
    let o = rrodm_options(&s, None).unwrap();
    let r = solve_rrodm(&s, o, &CpuEvaluator::new()).unwrap();
    eprintln!(
        "P = {:.6}, {}, grid {:?}, refinement {:?}, max |q̇| {:.3}",
        r.metrics.objective, r.run.guess, r.run.grid, r.run.refinement, r.metrics.qdot_max
    );
    assert!(r.run.guess.contains("pinv"), "expected the pseudoinverse guess, got {}", r.run.guess);
    // This motion is far stiffer to torque perturbations than the others ((P(ε) − P(0))/ε² of
    // 3e8 to 4e10): at ε = 1e-3 P already grows tenfold, so the quadratic regime is probed
    // 100 times lower. The direct method's tracked start reaches a lower minimum than its
    // open-loop start did (P = 31.18 in 24 iterations against 50.82 in 319, measured), with
    // joints at up to 12 rad/s (4.8 before): the refined RK4 motion and the independent
    // integrator's differ by 1.3e-6 rad there, so the motion is held to 3e-6.
    check_optimal_within("rediestro line (pinv guess)", 1.0, &s, &r, [3e-5, 1e-5, 3e-6], 3e-6);
}

/// The returned torques, simulated by an independent integrator, reproduce the motion and P, and
/// smooth perturbations of them raise P by O(ε²).
fn check_optimal(name: &str, qs: f64, s: &Scenario, r: &RrodmResult, eps: [f64; 3]) {
    check_optimal_within(name, qs, s, r, eps, 1e-6)
}

/// [`check_optimal`] with the largest joint-angle difference allowed between the returned motion
/// and its independent re-simulation.
fn check_optimal_within(name: &str, qs: f64, s: &Scenario, r: &RrodmResult, eps: [f64; 3], motion_tol: f64) {
    {
        let n = s.robot.dof();
        let zero = |_t: f64| vec![0.0; n];
        let (q, p0) = simulate(s, r, 0.0, &zero);
        let worst =
            q.iter().zip(&r.samples).map(|(a, b)| amax(a.iter().zip(&b.q).map(|(x, y)| x - y))).fold(0.0, f64::max);
        assert!(worst <= motion_tol, "{name} Q×{qs}: the simulated torques miss the returned motion by {worst} rad");
        assert!(
            (p0 - r.metrics.objective).abs() <= 1e-5 * (1.0 + p0.abs()),
            "{name}: P {p0} vs reported {}",
            r.metrics.objective
        );
        // Smooth random perturbations raise P by O(ε²): (P(ε) − P(0))/ε² stays bounded and positive.
        let mut rng = SplitMix64::new(63);
        for _ in 0..3 {
            let coef: Vec<[f64; 3]> = (0..n).map(|_| [rng.normal(), rng.normal(), rng.normal()]).collect();
            // Each joint perturbed on the scale of its own torque.
            let mag: Vec<f64> =
                (0..n).map(|i| r.samples.iter().map(|x| x.tau[i].abs()).fold(0.0, f64::max).max(1e-3)).collect();
            let dtau = move |t: f64| -> Vec<f64> {
                coef.iter()
                    .zip(&mag)
                    .map(|(c, m)| m * (c[0] * (std::f64::consts::PI * t).sin() + c[1] * (3.0 * t).cos() + c[2] * t * t))
                    .collect()
            };
            let ratios: Vec<f64> = eps.iter().map(|&e| (simulate(s, r, e, &dtau).1 - p0) / (e * e)).collect();
            eprintln!("{name}: ratios {ratios:?}");
            assert!(ratios.iter().all(|x| *x > 0.0), "{name}: P decreased: {ratios:?}");
            let (big, small) = (ratios[0], ratios[2]);
            assert!(
                small < 3.0 * big && small > big / 3.0,
                "{name} Q×{qs}: (P(ε) − P(0))/ε² not bounded as ε shrinks: {ratios:?}"
            );
        }
    }
}

#[test]
fn cond_m_is_lower_with_the_dci_than_without_on_planar_rrodm() {
    let with = &runs().iter().find(|r| r.0 == "planar-rrodm" && r.1 == 1.0).unwrap().3.metrics;
    let without = &runs().iter().find(|r| r.0 == "planar-rrodm" && r.1 == 0.0).unwrap().3.metrics;
    assert!(with.cond_m_mean < without.cond_m_mean, "mean cond(M): {} vs {}", with.cond_m_mean, without.cond_m_mean);
    assert!(with.cond_m_max < without.cond_m_max, "max cond(M): {} vs {}", with.cond_m_max, without.cond_m_max);
}

#[test]
fn the_dci_weight_changes_the_objective_in_the_expected_direction() {
    // Each run is optimal for its own weights: evaluated under Q = 0.01, the Q = 0.01 solution is
    // at least as good as the Q = 0 one (up to the integrator's accuracy).
    let (_, _, s, with) = runs().iter().find(|r| r.0 == "planar-rrodm" && r.1 == 1.0).unwrap();
    let (_, _, _, without) = runs().iter().find(|r| r.0 == "planar-rrodm" && r.1 == 0.0).unwrap();
    let p = RrodmProblem::new(&s.robot, &s.path, with.options.weights.clone(), &with.q0, &[0.0; 3]);
    let m = p.metrics(&without.samples);
    assert!(with.metrics.objective <= m.objective + 1e-6, "{} vs {}", with.metrics.objective, m.objective);
    let _ = inverse_dynamics(&s.robot, &[0.0; 3], &[0.0; 3], &[0.0; 3], false);
}

#[test]
fn the_certificate_tells_the_saddle_from_the_minimum() {
    use dexplore::commands::solve_rrodm_with;
    use dexplore::resolve::rrodm::{SeedKind, kinematic_guess};
    use dexplore::solver::Certificate;
    for (name, qs, _, r) in runs() {
        eprintln!("{name} Q×{qs}: P = {:.4}, {:?}", r.metrics.objective, r.certificate);
        // Every default solve is a certified minimum (check_optimal confirms some with perturbations).
        assert!(matches!(r.certificate, Certificate::LocalMinimum { .. }), "{name} Q×{qs}: {:?}", r.certificate);
    }
    // REDIESTRO without DCI, Newton from the kinematic (RROKM) guess alone: it converges to a
    // stationary point whose second variation has a conjugate point, with a P far above the
    // default solve's certified minimum for the same weights (so it is not the best motion,
    // independently of the Jacobi test).
    let (_, _, s, best) = runs().iter().find(|r| r.0 == "rediestro-rrodm" && r.1 == 0.0).unwrap();
    let o = rrodm_options(s, Some(0.0)).unwrap();
    let q0 = best.q0.clone();
    let guess = kinematic_guess(&s.robot, &s.path, &q0, &o.weights, SeedKind::Rrokm, &best.run.times, 10).unwrap();
    let o = dexplore::resolve::rrodm::RrodmOptions {
        segments: best.run.times.len() - 1,
        refine_substeps: 0,
        escape_saddles: false,
        ..o
    };
    let saddle =
        solve_rrodm_with(s, o.clone(), &CpuEvaluator::new(), None, &[("kinematic (rrokm)".into(), guess.clone())])
            .unwrap();
    eprintln!("from the kinematic guess: P = {:.4}, {:?}", saddle.metrics.objective, saddle.certificate);
    assert!(matches!(saddle.certificate, Certificate::ConjugatePoint { .. }), "{:?}", saddle.certificate);
    // The test runs on the solve's own grid; four times finer RK4 steps find the same
    // conjugate point (within a segment) and the same minimum margins.
    let finer = |r: &RrodmResult| {
        let p = r.problem(s);
        dexplore::solver::conjugate_point_test(&p, &p, &r.run.times, &r.run.solution.nodes, 4 * r.run.substeps, None)
            .unwrap()
    };
    let segment = best.run.times[1] - best.run.times[0];
    match (saddle.certificate, finer(&saddle)) {
        (Certificate::ConjugatePoint { t: a, .. }, Certificate::ConjugatePoint { t: b, .. }) => {
            assert!((a - b).abs() <= segment, "conjugate point at {a} on the solve's grid, {b} on a finer one")
        }
        (c, f) => panic!("{c:?} on the solve's grid, {f:?} on a finer one"),
    }
    match (best.certificate, finer(best)) {
        (Certificate::LocalMinimum { margin: a }, Certificate::LocalMinimum { margin: b }) => {
            assert!((a - b).abs() <= 1e-3 * a, "margins {a} and {b}")
        }
        (c, f) => panic!("{c:?} on the solve's grid, {f:?} on a finer one"),
    }
    assert!(
        best.metrics.objective < saddle.metrics.objective - 1.0,
        "{} vs {}",
        best.metrics.objective,
        saddle.metrics.objective
    );
    // A second algorithm: the least eigenvalue of the accessory problem's quadratic form is
    // negative at the saddle and positive at the minimum, and along the saddle's direction of
    // negative curvature the motion q + εδq, its torques by inverse dynamics, has a lower P for
    // either sign of ε, with the predicted second difference.
    let curvature = |s: &Scenario, r: &RrodmResult| {
        let p = r.problem(s);
        dexplore::solver::negative_curvature(&p, &p, &r.run.times, &r.run.solution.nodes, 2 * r.run.substeps).unwrap()
    };
    for (name, qs, s, r) in runs() {
        assert!(r.curvature.is_none(), "{name} Q×{qs}: a direction is computed only at a conjugate point");
        let d = curvature(s, r);
        eprintln!("{name} Q×{qs}: least second variation {:e}", d.second_variation);
        assert!(d.second_variation > 0.0, "{name} Q×{qs}: certified, yet δ²P = {}", d.second_variation);
    }
    // The solve computed the saddle's direction (its certificate found a conjugate point).
    let at_saddle = saddle.curvature.as_ref().expect("the saddle's direction of negative curvature");
    eprintln!("least second variation at the saddle: {:e}", at_saddle.second_variation);
    assert!(at_saddle.second_variation < 0.0, "saddle: {}", at_saddle.second_variation);
    let p = saddle.problem(s);
    let n = s.robot.dof();
    let size = at_saddle.dy.iter().map(|d| d.rows(0, n).amax()).fold(0.0, f64::max);
    let cost = |eps: f64| p.perturbed_objective(at_saddle, eps).unwrap();
    let p0 = cost(0.0);
    // At ε = 0 the inverse-dynamics evaluation on the direction's grid is the solve's own P on
    // its grid (a different quadrature of the same motion).
    assert!(
        (p0 - saddle.metrics.objective).abs() <= 1e-6 * p0,
        "P(0) {p0} vs the solve's {}",
        saddle.metrics.objective
    );
    for rad in [3e-3, 1e-3, 3e-4] {
        let eps = rad / size;
        let (plus, minus) = (cost(eps), cost(-eps));
        let second = (plus + minus - 2.0 * p0) / (eps * eps);
        eprintln!(
            "|εδq| ≤ {rad} rad: P(ε) − P(0) = {:e}, P(−ε) − P(0) = {:e}, second difference {second:e}",
            plus - p0,
            minus - p0
        );
        assert!(plus < p0 && minus < p0, "|εδq| = {rad}: P {plus}, {minus} vs {p0}");
        assert!(
            (second - at_saddle.second_variation).abs() <= 0.01 * at_saddle.second_variation.abs(),
            "|εδq| = {rad}: second difference {second} vs δ²P {}",
            at_saddle.second_variation
        );
    }
    // The same solve with the escape (the default): it leaves the saddle along that direction and
    // returns a certified minimum with a lower P, re-simulated and compared with the default
    // solve's as every solution here is.
    let escaped = solve_rrodm_with(
        s,
        // With the default refinement, so that the independent re-simulation holds to 1e-6 rad.
        dexplore::resolve::rrodm::RrodmOptions {
            escape_saddles: true,
            refine_substeps: rrodm_options(s, Some(0.0)).unwrap().refine_substeps,
            ..o
        },
        &CpuEvaluator::new(),
        None,
        &[("kinematic (rrokm)".into(), guess)],
    )
    .unwrap();
    eprintln!(
        "escaped: P = {:.4}, {:?} ({}); the default solve: P = {:.4}",
        escaped.metrics.objective, escaped.certificate, escaped.run.guess, best.metrics.objective
    );
    assert!(matches!(escaped.certificate, Certificate::LocalMinimum { .. }), "{:?}", escaped.certificate);
    assert!(escaped.run.guess.starts_with("escape from the saddle"), "{}", escaped.run.guess);
    assert!(escaped.metrics.objective < saddle.metrics.objective - 1.0, "{}", escaped.metrics.objective);
    let p = escaped.problem(s);
    let d = dexplore::solver::negative_curvature(&p, &p, &escaped.run.times, &escaped.run.solution.nodes, 20).unwrap();
    assert!(d.second_variation > 0.0, "escaped, yet δ²P = {}", d.second_variation);
    check_optimal("rediestro escaped from the saddle", 0.0, s, &escaped, [3e-3, 1e-3, 3e-4]);
}

/// Arms nobody tuned for (issue 10): the Panda (line, pose and position task; circle, pose and
/// position task with a joint-rate weight), the KUKA LBR iiwa 14 (line, pose task) and the Kinova
/// Gen3 (line, pose task; position task with a joint-rate weight), vendored public URDFs, REDIESTRO's weights: a certified minimum,
/// the torques re-simulated by an independent integrator, and O(ε²) perturbations.
/// One test per arm and task, so that the test harness runs them side by side.
fn converges_on(file: &str) {
    use dexplore::solver::Certificate;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let s = dexplore::scenario::load_scenario(dir.join(file).to_str().unwrap()).unwrap();
    let o = rrodm_options(&s, None).unwrap();
    let r = solve_rrodm(&s, o, &CpuEvaluator::new()).unwrap_or_else(|e| panic!("{file}: {e}"));
    eprintln!(
        "{file}: P = {:.4} in {:.1} s, {} ({:?}), grid {:?}",
        r.metrics.objective, r.seconds_total, r.run.guess, r.certificate, r.run.grid
    );
    assert!(matches!(r.certificate, Certificate::LocalMinimum { .. }), "{file}: {:?}", r.certificate);
    // The pose circle's joint-rate weight keeps the joints near the Panda's ratings (2.175
    // to 2.61 rad/s in its URDF; 2.4 rad/s measured); without it the optimum spins joints 1
    // and 3 at 45-54 rad/s. (The position circle's turns the wrist at up to 10 rad/s.)
    if file.contains("circle_pose") {
        assert!(r.metrics.qdot_max < 3.0, "{file}: a joint at {} rad/s", r.metrics.qdot_max);
    }
    // The second algorithm agrees: the accessory problem's form is positive definite.
    let p = r.problem(&s);
    let clock = std::time::Instant::now();
    let d =
        dexplore::solver::negative_curvature(&p, &p, &r.run.times, &r.run.solution.nodes, 2 * r.run.substeps).unwrap();
    eprintln!("{file}: least second variation {:e} ({:.1} s)", d.second_variation, clock.elapsed().as_secs_f64());
    assert!(d.second_variation > 0.0, "{file}: certified, yet δ²P = {}", d.second_variation);
    // Light wrists: P grows tenfold already at ε = 1e-3, so the quadratic regime is probed
    // lower. The motion within 1e-5 rad of the re-simulation: the Panda's position-task
    // optimum spins the flange joint at up to 5 rad/s, and its refined RK4 motion differs
    // from the independent integrator's by 2.6e-6 rad (measured; the built-ins by < 1e-6).
    // The position-task motions with a joint-rate weight turn the wrist at 10-12 rad/s, and P
    // is so sensitive there that higher orders still dominate at ε = 3e-5 (measured on the
    // Panda's circle with V = 0.1 diag M(q₀): ratios 2.8e12, 7.2e11, 1.3e11 from 3e-5 to
    // 3e-6), so their quadratic regime is probed 30 times lower again.
    let eps = if r.options.weights.v.iter().any(|v| *v > 0.0) && file.contains("position") {
        [1e-6, 3e-7, 1e-7]
    } else {
        [3e-5, 1e-5, 3e-6]
    };
    check_optimal_within(file, 1.0, &s, &r, eps, 1e-5);
}

#[test]
fn rrodm_converges_on_the_panda_line_pose_task() {
    converges_on("panda/line_pose.toml");
}

#[test]
fn rrodm_converges_on_the_iiwa14_line_pose_task() {
    converges_on("iiwa14/line_pose.toml");
}

#[test]
fn rrodm_converges_on_the_panda_line_position_task() {
    converges_on("panda/line_position.toml");
}

#[test]
fn rrodm_converges_on_the_kinova_gen3_line_pose_task() {
    converges_on("kinova_gen3/line_pose.toml");
}

#[test]
fn rrodm_converges_on_the_panda_circle_pose_task() {
    converges_on("panda/circle_pose.toml");
}

#[test]
fn rrodm_converges_on_the_panda_circle_position_task() {
    converges_on("panda/circle_position.toml");
}

#[test]
fn rrodm_converges_on_the_kinova_gen3_line_position_task() {
    converges_on("kinova_gen3/line_position.toml");
}
