use dexplore::resolve::rrodm::*;
use dexplore::solver::ShootingOptions;
use dexplore::trajectory::TaskPath;
use nalgebra::Vector3;
fn main() {
    let robot = dexplore::robot::planar3();
    let q0: Vec<f64> = [-35.0f64, 135.0, -135.0].iter().map(|d| d.to_radians()).collect();
    let c = dexplore::kinematics::forward(&robot, &q0);
    let path = TaskPath::line(c.tool.pos, Vector3::new(1.8, 0.1, 0.0), c.tool.rot, 1.0);
    for qs in [0.01, 0.0] {
        let opts = RrodmOptions {
            weights: Weights::scalar(3, 2, qs, 1.0 / 500.0, 1e4, 1e3, 1e3),
            segments: 30,
            shooting: ShootingOptions::default(),
            seed: SeedKind::Pinv,
            continuation: if qs == 0.0 { vec![0.01, 0.003, 0.001] } else { vec![] },
        };
        match rrodm(&robot, &path, &q0, &[0.0; 3], &opts) {
            Ok(r) => println!(
                "Q={qs}: {} iterations {:?} residuals {:?} continuation {:?} {:.2}s",
                r.total_iterations,
                r.solution.report.damping,
                r.solution.report.residuals,
                r.continuation,
                r.solution.report.seconds
            ),
            Err(e) => println!("Q={qs}: {e}"),
        }
    }
}
