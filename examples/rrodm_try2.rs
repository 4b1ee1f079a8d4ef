use dexplore::resolve::rrodm::*;
use dexplore::solver::ShootingOptions;
use dexplore::trajectory::TaskPath;
use nalgebra::Vector3;
fn main() {
    let robot = dexplore::robot::rediestro();
    let q0 = robot.home.clone().unwrap();
    let c = dexplore::kinematics::forward(&robot, &q0);
    let path = TaskPath::line(c.tool.pos, Vector3::new(0.1618, 0.3314, 0.4747), c.tool.rot, 1.0);
    let sub: usize = std::env::var("SUB").map(|s| s.parse().unwrap()).unwrap_or(10);
    let qs: f64 = std::env::var("QS").map(|s| s.parse().unwrap()).unwrap_or(0.01);
    let opts = RrodmOptions {
        weights: Weights::scalar(7, 6, qs, 1.0 / 50.0, 2000.0, 1500.0, 1500.0),
        segments: 30,
        shooting: ShootingOptions {
            substeps: sub,
            max_iterations: std::env::var("MAXIT").map(|s| s.parse().unwrap()).unwrap_or(40),
            damping: if std::env::var("RES").is_ok() {
                dexplore::solver::Damping::Residual
            } else {
                dexplore::solver::Damping::Natural
            },
            ..Default::default()
        },
        seed: SeedKind::Rrokm,
        continuation: vec![],
    };
    let times: Vec<f64> = (0..=30).map(|i| i as f64 / 30.0).collect();
    let guess = kinematic_guess(&robot, &path, &q0, &opts.weights, SeedKind::Rrokm, &times, sub).unwrap();
    for (i, g) in guess.iter().enumerate().step_by(6) {
        println!(
            "node {i}: |q'|={:.3} |l1|={:.3e} |l2|={:.3e}",
            g.rows(7, 7).amax(),
            g.rows(14, 7).amax(),
            g.rows(21, 7).amax()
        );
    }
    let prob =
        RrodmProblem { robot: &robot, path: &path, weights: opts.weights.clone(), q0: q0.clone(), qd0: vec![0.0; 7] };
    match dexplore::solver::shoot(&prob, &prob, &times, guess, &opts.shooting) {
        Ok(s) => println!("ok {:?} {:?} {:.1}s", s.report.residuals, s.report.damping, s.report.seconds),
        Err(e) => println!("{e}"),
    }
}
