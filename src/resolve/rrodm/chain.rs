//! The solve: which guesses, in which order, with which fallbacks, and the refinement and the
//! certificate of every candidate.

use super::continuation::tracking_continuation;
use super::grid::{adapted_grid, grid_times};
use super::guess::{descent_guess, guess_from_motion, kinematic_guess, kinematic_motion, refine_descent};
use super::{Guess, RrodmOptions, RrodmProblem, RrodmRun, SeedKind, Weights};
use crate::error::{Error, Result, Solver, Stop};
use crate::resolve::direct::{self, Descent, DescentOptions, descend, torque_nodes};
use crate::robot::Robot;
use crate::solver::{ShootingOptions, ShootingSolution, shoot};
use crate::trajectory::TaskPath;
use nalgebra::DVector;

/// Solves RRODM: the direct method's guess and Newton, with the fallbacks of the default solve
/// (see `solve_coarse`).
pub fn rrodm(robot: &Robot, path: &TaskPath, q0: &[f64], qd0: &[f64], opts: &RrodmOptions) -> Result<RrodmRun> {
    rrodm_with(robot, path, q0, qd0, opts, &Seeds::NONE)
}

/// The node guesses [`rrodm_with`] tries before its own, and what it does with them.
#[derive(Clone, Copy, Debug)]
pub struct Seeds<'g> {
    /// Labelled and ranked guesses (e.g. a solved neighbour in a weight sweep, or GPU seeds),
    /// tried in order by Newton alone.
    pub guesses: &'g [Guess],
    /// How many of them must converge before the one with the lowest P wins.
    pub accept: usize,
    /// Where none converges: the default solve (true) or an error (false).
    pub fallback: bool,
}

impl Seeds<'_> {
    /// No guesses: the default solve.
    pub const NONE: Seeds<'static> = Seeds { guesses: &[], accept: 1, fallback: true };
}

/// [`rrodm`] from given node guesses first ([`Seeds`]): they are tried in order by Newton alone
/// until `accept` have converged, and the converged solution with the lowest P wins; if none
/// converges, the default solve follows (when `fallback`; else an error).
pub fn rrodm_with(
    robot: &Robot,
    path: &TaskPath,
    q0: &[f64],
    qd0: &[f64],
    opts: &RrodmOptions,
    seeds: &Seeds,
) -> Result<RrodmRun> {
    if opts.segments < 1 {
        return Err(Error::invalid(
            "shooting nodes",
            format!("need at least 2 nodes (1 segment), got {}", opts.segments + 1),
        ));
    }
    let times = grid_times(path.duration, opts.segments);
    let problem = RrodmProblem::new(robot, path, opts.weights.clone(), q0, qd0);
    let mut best: Option<(f64, RrodmRun)> = None;
    let mut tried = Vec::new();
    let guesses = seeds.guesses;
    if !guesses.is_empty() {
        opts.weights.check(robot.dof(), robot.task_dim())?;
    }
    let mut converged = 0;
    for (label, g) in guesses {
        if converged >= seeds.accept.max(1) {
            break;
        }
        match shoot(&problem, &problem, &times, g.clone(), &opts.shooting) {
            Ok(sol) => {
                let p = problem.metrics(&problem.samples(&sol.trajectory)?).objective;
                converged += 1;
                tried.push((label.clone(), format!("converged in {} iterations, P = {p:.6}", sol.report.iterations)));
                if best.as_ref().is_none_or(|b| p < b.0) {
                    best = Some((p, RrodmRun::new(sol, times.clone(), opts.shooting.substeps, label.clone())));
                }
            }
            Err(e) => tried.push((label.clone(), format!("failed: {e}"))),
        }
    }
    if best.is_none() && !guesses.is_empty() && !opts.tracking_continuation.is_empty() {
        // Tighter tracking from the best-ranked guess, then back along the weights.
        match tracking_continuation(&problem, opts, &times, guesses[0].1.clone()) {
            Ok((solution, steps, m)) => {
                let p = problem.metrics(&problem.samples(&solution.trajectory)?).objective;
                let guess = format!("{} with continuation in S from × {m}", guesses[0].0);
                best =
                    Some((p, RrodmRun::new(solution, times.clone(), opts.shooting.substeps, guess).continued(steps)));
            }
            Err(e) => tried.push((format!("{} with continuation in S", guesses[0].0), format!("failed: {e}"))),
        }
    }
    let mut run = match best {
        Some((_, run)) => run,
        None if seeds.fallback => solve_coarse(&problem, opts)?,
        None => {
            return Err(Error::NotConverged {
                solver: Solver::MultipleShooting,
                why: Stop::NoCandidate,
                iterations: 0,
                residual: f64::NAN,
                tolerance: opts.shooting.tolerance,
                context: format!(
                    " ({} guesses: {})",
                    tried.len(),
                    tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
                ),
            });
        }
    };
    tried.append(&mut run.tried);
    run.tried = tried;
    refine(&problem, opts, &mut run)?;
    Ok(run)
}

/// The refinement of a converged run: the chord method ([`refine_chord`](crate::solver::refine_chord),
/// the run's Newton matrix with the finer integrator's residual) from its nodes with
/// `opts.refine_substeps` RK4 steps per segment, or the grid's ([`Grid::refine_substeps`](super::Grid::refine_substeps)) where
/// more, when that exceeds the run's.
pub fn refine(problem: &RrodmProblem, opts: &RrodmOptions, run: &mut RrodmRun) -> Result<()> {
    let target = run.grid.map_or(opts.refine_substeps, |g| g.refine_substeps.max(opts.refine_substeps));
    if target <= run.substeps || run.refinement.is_some() {
        return Ok(());
    }
    let p = problem;
    let o = crate::solver::ShootingOptions { substeps: target, ..opts.shooting.clone() };
    let fine = crate::solver::refine_chord(
        p,
        p,
        &run.times,
        run.solution.nodes.clone(),
        run.solution.newton.as_ref(),
        &o,
        run.substeps,
    )?;
    let change = fine.nodes.iter().zip(&run.solution.nodes).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
    run.total_iterations += fine.report.iterations;
    run.refinement = Some((target, fine.report.iterations, change));
    run.certificate = None;
    let mut report = fine.report.clone();
    report.seconds += run.solution.report.seconds;
    run.solution = crate::solver::ShootingSolution { report, ..fine };
    Ok(())
}

/// A converged run, its certificate and P.
pub(super) struct Candidate {
    pub(super) run: RrodmRun,
    pub(super) certified: bool,
    pub(super) objective: f64,
}

impl Candidate {
    /// The run refined ([`refine`]), then certified at the nodes it returns.
    pub(super) fn of(problem: &RrodmProblem, opts: &RrodmOptions, mut run: RrodmRun) -> Result<Self> {
        refine(problem, opts, &mut run)?;
        let certificate = run.certify(problem)?;
        let certified = matches!(certificate, crate::solver::Certificate::LocalMinimum { .. });
        let objective = problem.metrics(&problem.samples(&run.solution.trajectory)?).objective;
        Ok(Self { run, certified, objective })
    }

    /// Certified before not, then the lower P.
    pub(super) fn better_than(&self, other: &Candidate) -> bool {
        (self.certified, -self.objective) > (other.certified, -other.objective)
    }
}

/// The relative decrease of P per iteration at which the direct method first hands over to
/// Newton, before it goes on to [`DescentOptions::relative_decrease`]:
/// the descent's tail converges linearly (P's decrease shrinks ≈ 0.4× per iteration on
/// planar-rrodm) where Newton converges quadratically. Measured at f61026a (callgrind,
/// instructions of the whole `dexplore rrodm` command, one thread, hand-over at 1e-10 (none) /
/// 1e-6 / 1e-7 / 1e-8):
/// planar-rrodm 2.040 / 1.852 / 1.709 / 1.843 e9 (19 iLQR + 3 Newton iterations without,
/// 11 + 4 at 1e-7), its Q = 0 run 1.485 / 1.382 / 1.401 / 1.401 e9, rediestro-rrodm
/// 10.94 / 11.88 / 10.34 / 10.61 e9, each with the same P and a certified minimum.
pub const HANDOFF_DECREASE: f64 = 1e-7;

/// The descent to [`HANDOFF_DECREASE`] runs on a grid this many times coarser than the
/// shooting's RK4 grid (where its substeps divide), each torque held over that many steps; where
/// the early attempt is not taken, the descent goes on on the full grid from those torques. The
/// guess only has to be in Newton's basin, and the piecewise-constant torques are first-order
/// accurate either way. Measured (callgrind, solve only, one thread; the same P to 1e-12, the
/// same certificates and Newton iterations): planar-rrodm 735.8e6 → 539.4e6 instructions, its
/// Q = 0 run 544.4e6 → 400.8e6, rediestro-rrodm 6.041e9 → 4.480e9, its Q = 0 run
/// 5.116e9 → 3.618e9. At 5 the Q = 0 REDIESTRO run lands on another minimum (P = 53.08, not
/// 23.79).
const DESCENT_COARSENING: usize = 2;

/// Newton iterations of the early attempt at [`HANDOFF_DECREASE`]: from a guess in its basin
/// Newton converges in under 10 (2–4 on the built-in runs); where it does not, the descent goes on.
const HANDOFF_ITERATIONS: usize = 12;

/// How much higher than the descent's discretized P the early attempt's P may be (quadrature and
/// integrator differences are ≈ 1e-5 relative on the built-in grids); above it the attempt is
/// taken to have found another stationary point.
const HANDOFF_OBJECTIVE: f64 = 1e-3;

/// The default solve: the direct method ([`descent_guess`]) from the configured seed's kinematic
/// motion and Newton from its states and discrete costates; where that gives no certified
/// minimum, the same from the other seed's motion; where neither does, the older chain
/// ([`solve_chain`]: Newton from the kinematic guess, continuation in Q, then in S). Of all
/// that converged, the certified solution with the lowest P is returned, else the lowest P.
fn solve_coarse(problem: &RrodmProblem, opts: &RrodmOptions) -> Result<RrodmRun> {
    let (robot, path, q0, qd0) = (problem.robot, problem.path, &problem.q0[..], &problem.qd0[..]);
    let (n, m) = (robot.dof(), robot.task_dim());
    opts.weights.check(n, m)?;
    robot.check_q("initial configuration", q0)?;
    robot.check_q("initial velocity", qd0)?;
    let times = grid_times(path.duration, opts.segments);
    // Weights too stiff for any grid within the limits, told before any solve: the fastest mode
    // along the pseudoinverse guess (the eigenvalues depend on the state far more than on the
    // costates).
    let fine = grid_times(path.duration, opts.segments * opts.shooting.substeps);
    let pinv_motion = kinematic_motion(robot, path, q0, SeedKind::Pinv, &fine)?;
    let kinematic = guess_from_motion(robot, &opts.weights, &pinv_motion, fine[1] - fine[0], opts.shooting.substeps)?;
    if let Err(e) = adapted_grid(problem, &times, &kinematic, opts.segments, opts.shooting.substeps)
        && matches!(e, Error::TooStiff { .. })
    {
        return Err(e);
    }
    let other = if opts.seed == SeedKind::Rrokm { SeedKind::Pinv } else { SeedKind::Rrokm };
    let mut best: Option<Candidate> = None;
    let mut tried = Vec::new();
    let mut spent = 0.0;
    // The closest any attempt came (its final scaled residual) and the fastest mode seen.
    let mut closest = f64::INFINITY;
    let mut rate: Option<f64> = None;
    // The fastest joint of any descent's motion: (joint, rad/s).
    let mut spin: Option<(usize, f64)> = None;
    let mut note = |e: &Error| {
        if let Error::NotConverged { residual, .. } = e
            && residual.is_finite()
        {
            closest = closest.min(*residual);
        }
    };
    for seed in [opts.seed, other] {
        if best.as_ref().is_some_and(|b| b.certified) {
            break;
        }
        let label = format!("direct (iLQR) from the {} motion", format!("{seed:?}").to_lowercase());
        let t = std::time::Instant::now();
        // The pseudoinverse motion is the one the stiffness check above computed.
        let motion = if seed == SeedKind::Pinv {
            Ok(pinv_motion.clone())
        } else {
            kinematic_motion(robot, path, q0, seed, &fine)
        };
        // Newton from a descent's nodes on the grid its motion needs: the certified candidate.
        let finish = |nodes: Vec<DVector<f64>>,
                      d: Descent,
                      shooting: &ShootingOptions,
                      handoff: Option<f64>,
                      rate: &mut Option<f64>|
         -> Result<Candidate> {
            // The grid the problem needs, from the eigenvalues along the descent's motion.
            let grid = adapted_grid(problem, &times, &nodes, opts.segments, opts.shooting.substeps)?;
            *rate = Some(grid.growth_rate);
            let descent = DescentOptions {
                relative_decrease: handoff.unwrap_or(opts.descent.relative_decrease),
                ..opts.descent.clone()
            };
            let (times, nodes, d) = if (grid.segments, grid.substeps) == (opts.segments, opts.shooting.substeps) {
                (times.clone(), nodes, d)
            } else {
                let (nodes, d2) = refine_descent(problem, &d, grid.segments, grid.substeps, &descent)?;
                (
                    grid_times(path.duration, grid.segments),
                    nodes,
                    Descent { iterations: d.iterations + d2.iterations, ..d2 },
                )
            };
            let seconds = t.elapsed().as_secs_f64();
            let shooting = ShootingOptions { substeps: grid.substeps, ..shooting.clone() };
            let (solution, costates) = match handoff {
                // The early attempt: one Newton run from the adjoint costates, its iterations
                // capped (from the torques' it fails as well where these do, measured on the
                // Kinova Gen3's pose line: 12 iterations to a residual of 1.3e2).
                Some(_) => (shoot(problem, problem, &times, nodes, &shooting)?, "adjoint costates"),
                None => newton_from_descent(problem, &times, &d, nodes, shooting.substeps, |g| {
                    shoot_either(problem, &times, g, &shooting)
                })?,
            };
            let every = (shooting.substeps * (times.len() - 1)) / d.torques.len().max(1);
            let on = if every > 1 { format!(", each torque over {every} RK4 steps") } else { String::new() };
            let stop = handoff.map_or(String::new(), |r| format!(" (to a relative decrease of {r:.0e}{on})"));
            let guess = format!("{label}, {} iterations{stop}, {costates}", d.iterations);
            let run = RrodmRun {
                seed_seconds: seconds,
                descent_iterations: d.iterations,
                grid: Some(grid),
                ..RrodmRun::new(solution, times, grid.substeps, guess)
            };
            Candidate::of(problem, opts, run)
        };
        let outcome = motion.and_then(|qs| {
            let handoff = HANDOFF_DECREASE.max(opts.descent.relative_decrease);
            let loose = DescentOptions { relative_decrease: handoff, ..opts.descent.clone() };
            let early_attempt = handoff > opts.descent.relative_decrease;
            let coarse = early_attempt && opts.shooting.substeps.is_multiple_of(DESCENT_COARSENING);
            let (mut nodes, mut d) = if coarse {
                let qc: Vec<Vec<f64>> = qs.iter().step_by(DESCENT_COARSENING).cloned().collect();
                descent_guess(problem, &qc, &times, opts.shooting.substeps / DESCENT_COARSENING, &loose)?
            } else {
                descent_guess(problem, &qs, &times, opts.shooting.substeps, &loose)?
            };
            if early_attempt {
                let early = ShootingOptions {
                    max_iterations: HANDOFF_ITERATIONS.min(opts.shooting.max_iterations),
                    damping: crate::solver::Damping::Natural,
                    ..opts.shooting.clone()
                };
                // Accepted only as a certified minimum no higher than the descent reached: Newton
                // from a less converged motion must not land on another stationary point.
                let outcome = (d.iterations < loose.max_iterations)
                    .then(|| finish(nodes.clone(), d.clone(), &early, Some(handoff), &mut rate));
                match outcome {
                    None => {}
                    Some(Ok(c)) if c.certified && c.objective <= d.objective * (1.0 + HANDOFF_OBJECTIVE) => {
                        return Ok(c);
                    }
                    Some(Ok(c)) => tried.push((
                        c.run.guess.clone(),
                        format!(
                            "not taken: P = {:.6} against the descent's {:.6}{}",
                            c.objective,
                            d.objective,
                            if c.certified { "" } else { ", not a minimum" }
                        ),
                    )),
                    Some(Err(e)) => tried
                        .push((format!("{label} (to a relative decrease of {handoff:.0e})"), format!("failed: {e}"))),
                }
                // The descent goes on from where it stopped, on the shooting's RK4 grid, within
                // the iteration limit left.
                let torques = if coarse {
                    d.torques.iter().flat_map(|u| std::iter::repeat_n(u.clone(), DESCENT_COARSENING)).collect()
                } else {
                    d.torques.clone()
                };
                let rest = DescentOptions {
                    max_iterations: opts.descent.max_iterations.saturating_sub(d.iterations),
                    ..opts.descent.clone()
                };
                let d2 = descend(problem, &fine, torques, &rest)?;
                d = Descent { iterations: d.iterations + d2.iterations, ..d2 };
                nodes = direct::nodes(&d, opts.shooting.substeps);
            }
            for y in &d.states {
                for (j, w) in y.rows(n, n).iter().map(|x| x.abs()).enumerate() {
                    if spin.is_none_or(|(_, most)| w > most) {
                        spin = Some((j, w));
                    }
                }
            }
            finish(nodes, d, &opts.shooting, None, &mut rate)
        });
        spent += t.elapsed().as_secs_f64();
        match outcome {
            Ok(c) => {
                tried.push((
                    c.run.guess.clone(),
                    format!(
                        "converged in {} Newton iterations, P = {:.6}{}",
                        c.run.total_iterations,
                        c.objective,
                        if c.certified { ", a local minimum" } else { ", not a minimum (conjugate point)" }
                    ),
                ));
                if best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            // A grid too fine for the limits along this attempt's motion fails the attempt only:
            // the weights themselves were judged on the kinematic guess above, and a descent
            // whose motion drifts far (an open-loop rollout of a poor seed) can ask for any grid.
            Err(e) => {
                note(&e);
                tried.push((label, format!("failed: {e}")));
            }
        }
    }
    if !best.as_ref().is_some_and(|b| b.certified) {
        let t = std::time::Instant::now();
        let chain = match solve_chain(problem, opts, opts.seed) {
            Err(e @ (Error::NotConverged { .. } | Error::NotPositiveDefinite { .. } | Error::Singular { .. }))
                if opts.seed == SeedKind::Rrokm =>
            {
                solve_chain(problem, opts, SeedKind::Pinv)
                    .map_err(|e2| e2.with_context(format!("; and before that, from the RROKM guess: {e}")))
            }
            other => other,
        };
        spent += t.elapsed().as_secs_f64();
        match chain.and_then(|run| Candidate::of(problem, opts, run)) {
            Ok(c) => {
                tried.push((c.run.guess.clone(), format!("converged, P = {:.6}", c.objective)));
                if best.as_ref().is_none_or(|b| c.better_than(b)) {
                    best = Some(c);
                }
            }
            Err(e) => {
                note(&e);
                tried.push(("kinematic guess with continuation".into(), format!("failed: {e}")));
            }
        }
    }
    match best {
        Some(c) => {
            let mut run = c.run;
            // The whole time of every attempt counts as the guess's.
            run.seed_seconds = spent - run.solution.report.seconds - run.certificate_seconds;
            run.tried = tried;
            Ok(run)
        }
        None => Err(Error::NotConverged {
            solver: Solver::Rrodm,
            why: Stop::NoCandidate,
            iterations: opts.shooting.max_iterations,
            residual: closest,
            tolerance: opts.shooting.tolerance,
            context: format!(
                " after {spent:.1} s in all. To try: more shooting nodes (--samples, now {}), more iterations of \
                 the direct method ([rrodm] direct_iterations, now {}) or of Newton (max_iterations, now {}){}. \
                 Attempts: {}",
                opts.segments + 1,
                opts.descent.max_iterations,
                opts.shooting.max_iterations,
                rate.map_or(String::new(), |g| format!(
                    ", or a larger R (the state–costate system's fastest mode grows at {g:.0}/s, as R^(-1/4))"
                )) + &spin
                    .filter(|&(_, w)| w > SPIN_RATE && opts.weights.v.iter().all(|v| *v == 0.0))
                    .map_or(String::new(), |(j, w)| format!(
                        ", or a joint-rate weight ([rrodm] v, e.g. 0.3 × each joint's diagonal of M(q₀)): the direct \
                         method's motion turns joint {} at {w:.0} rad/s, where the task leaves a light joint free it can spin as a gyroscope",
                        j + 1
                    )),
                tried.iter().map(|(l, o)| format!("{l}: {o}")).collect::<Vec<_>>().join("; ")
            ),
        }),
    }
}

/// Newton (`newton`) from a descent's states with two guesses of the costates: the adjoints
/// (`nodes`, on `times`) and those its torques imply ([`torque_nodes`],
/// λ₂ = −MRτ), the one whose multiple-shooting residual is smaller first, the other where that
/// fails. Short of convergence the two differ by the descent's gradient ∂P/∂τ, and a stiff
/// state–costate system amplifies that: measured on the Kinova Gen3's pose line
/// (tests/data/kinova_gen3/line_pose.toml, 136 segments, growth 812/s), after the full descent
/// Newton from the adjoints fails and from the torques' converges; starting from the smaller
/// residual skips the failed run (the whole solve 82.6 s → 52.0 s, one thread). The solution
/// and which costates it started from.
pub(super) fn newton_from_descent(
    problem: &RrodmProblem,
    times: &[f64],
    descent: &Descent,
    nodes: Vec<DVector<f64>>,
    substeps: usize,
    newton: impl Fn(Vec<DVector<f64>>) -> Result<ShootingSolution>,
) -> Result<(ShootingSolution, &'static str)> {
    let torques = torque_nodes(problem, descent, substeps);
    let residual = |g: &[DVector<f64>]| crate::solver::scaled_residual(problem, problem, times, g, substeps);
    let mut guesses = [(nodes, "adjoint costates"), (torques, "costates from its torques")];
    if residual(&guesses[1].0) < residual(&guesses[0].0) {
        guesses.swap(0, 1);
    }
    let [(first, first_label), (second, second_label)] = guesses;
    match newton(first) {
        Ok(s) => Ok((s, first_label)),
        Err(e @ Error::NotConverged { .. }) => newton(second)
            .map(|s| (s, second_label))
            .map_err(|e2| e2.with_context(format!(" (from the {second_label}); and from the {first_label}: {e}"))),
        Err(e) => Err(e),
    }
}

/// Newton with the natural monotonicity test, and if it stalls, again from the same guess with
/// the residual test (measured: planar-rrodm converges in 17 iterations with the first and 36
/// with the second from its kinematic guess; rediestro-rrodm stalls with the first and
/// converges with the second).
pub(super) fn shoot_either(
    p: &RrodmProblem,
    times: &[f64],
    g: Vec<DVector<f64>>,
    o: &ShootingOptions,
) -> Result<ShootingSolution> {
    match shoot(p, p, times, g.clone(), o) {
        Err(Error::NotConverged { .. }) if o.damping == crate::solver::Damping::Natural => {
            let o = ShootingOptions { damping: crate::solver::Damping::Residual, ..o.clone() };
            shoot(p, p, times, g, &o)
        }
        other => other,
    }
}

/// A joint rate (rad/s) far beyond common arms' ratings (the Panda's: 2.175–2.61 rad/s): a
/// direct method's motion that reaches it spins a joint the task leaves free, and the failure
/// message suggests a joint-rate weight.
const SPIN_RATE: f64 = 10.0;

/// Newton from the kinematic guess of `seed`; if it fails, continuation in Q, then in S.
fn solve_chain(problem: &RrodmProblem, opts: &RrodmOptions, seed: SeedKind) -> Result<RrodmRun> {
    let (robot, path, q0) = (problem.robot, problem.path, &problem.q0[..]);
    let times = grid_times(path.duration, opts.segments);
    let t = std::time::Instant::now();
    let guess = kinematic_guess(robot, path, q0, &opts.weights, seed, &times, opts.shooting.substeps)?;
    let seed_seconds = t.elapsed().as_secs_f64();
    let label = format!("kinematic ({seed:?})").to_lowercase();
    let with = |w: &Weights| problem.with_weights(w.clone());
    let finish = |solution: ShootingSolution, continuation: Vec<(String, usize)>, guess: String| RrodmRun {
        seed_seconds,
        ..RrodmRun::new(solution, times.clone(), opts.shooting.substeps, guess).continued(continuation)
    };
    let shoot = |p: &RrodmProblem, g: Vec<DVector<f64>>| shoot_either(p, &times, g, &opts.shooting);
    let first = match shoot(&with(&opts.weights), guess.clone()) {
        Ok(solution) => return Ok(finish(solution, Vec::new(), label)),
        Err(e) => e,
    };
    let mut failures = Vec::new();
    if !opts.continuation.is_empty() {
        // Continuation in Q: solve with smaller DCI weights first, each solution seeding the next.
        let base = &opts.weights;
        let q_ref = base.q.iter().copied().fold(0.0, f64::max);
        let mut nodes = guess.clone();
        let mut steps = Vec::new();
        let mut ladder: Vec<f64> = opts.continuation.clone();
        ladder.push(f64::NAN); // the target itself
        let mut last = None;
        for c in ladder {
            let w = if c.is_nan() {
                base.clone()
            } else {
                // Q = c·I where the target has Q = 0, else c times the target's Q.
                Weights {
                    q: if q_ref > 0.0 { base.q.iter().map(|x| x * c).collect() } else { vec![c; base.q.len()] },
                    ..base.clone()
                }
            };
            match shoot(&with(&w), nodes.clone()) {
                Ok(sol) => {
                    steps.push((
                        if c.is_nan() { "target".to_string() } else { format!("Q × {c}") },
                        sol.report.iterations,
                    ));
                    nodes = sol.nodes.clone();
                    last = Some(sol);
                }
                Err(e) => {
                    failures.push(format!("continuation in Q at × {c}: {e}"));
                    last = None;
                    break;
                }
            }
        }
        if let Some(sol) = last {
            return Ok(finish(sol, steps, format!("{label} with continuation in Q")));
        }
    }
    if !opts.tracking_continuation.is_empty() {
        match tracking_continuation(problem, opts, &times, guess) {
            Ok((sol, steps, m)) => return Ok(finish(sol, steps, format!("{label} with continuation in S from × {m}"))),
            Err(e) => failures.push(format!("continuation in S: {e}")),
        }
    }
    Err(if failures.is_empty() {
        first
    } else {
        first.with_context(format!(" from the {label} guess; then {}", failures.join("; then ")))
    })
}
