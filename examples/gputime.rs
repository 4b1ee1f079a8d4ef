use dexplore::batch::*;
use dexplore::util::SplitMix64;
fn main() {
    let gpu = GpuEvaluator::new(Precision::F32).unwrap();
    let cpu = CpuEvaluator::new();
    for robot in [dexplore::robot::rediestro()] {
        let n = robot.dof();
        let mut rng = SplitMix64::new(1);
        let count = 1 << 17;
        let qs: Vec<f64> = (0..count * n).map(|_| rng.range(-3.14, 3.14)).collect();
        for (name, o) in [
            ("none", Outputs { kinematic: false, dynamic: false }),
            ("kin", Outputs::KINEMATIC),
            ("dyn", Outputs { kinematic: false, dynamic: true }),
            ("all", Outputs::ALL),
        ] {
            let s = gpu.kernel_seconds(&robot, &qs, o, 4).unwrap();
            let t = std::time::Instant::now();
            for _ in 0..2 {
                cpu.evaluate(&robot, &qs, o).unwrap();
            }
            let c = t.elapsed().as_secs_f64() / 2.0;
            println!(
                "{} {name}: gpu {:.3e} cpu {:.3e} configs/s  ratio {:.2}",
                robot.name,
                count as f64 / s,
                count as f64 / c,
                c / s
            );
        }
    }
}
