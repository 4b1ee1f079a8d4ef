use dexplore::batch::*;
use dexplore::util::SplitMix64;
fn main() {
    for robot in [dexplore::robot::planar3(), dexplore::robot::rediestro()] {
        let n = robot.dof();
        let mut rng = SplitMix64::new(1);
        let count = 200000;
        let qs: Vec<f64> = (0..count * n).map(|_| rng.range(-3.14, 3.14)).collect();
        let cpu = CpuEvaluator::new();
        let t = std::time::Instant::now();
        let a = cpu.evaluate(&robot, &qs, Outputs::ALL).unwrap();
        let tc = t.elapsed().as_secs_f64();
        for prec in [Precision::F32, Precision::F64] {
            let gpu = GpuEvaluator::new(prec).unwrap();
            let t = std::time::Instant::now();
            let b = gpu.evaluate(&robot, &qs, Outputs::ALL).unwrap();
            let tg = t.elapsed().as_secs_f64();
            let mut worst = [0.0f64; 7];
            for (x, y) in a.iter().zip(&b) {
                let cj = x.m[1];
                if cj > 1e3 {
                    continue;
                }
                for k in 0..4 {
                    worst[k] = worst[k].max(((x.m[k] - y.m[k]) / x.m[k]).abs() / cj);
                }
                worst[4] = worst[4].max(((x.dci - y.dci) / x.dci).abs() / x.cond_m);
                worst[5] = worst[5].max(((x.cond_m - y.cond_m) / x.cond_m).abs() / x.cond_m);
                worst[6] = worst[6].max((0..3).map(|i| (x.position[i] - y.position[i]).abs()).fold(0.0, f64::max));
            }
            println!(
                "{} {}: cpu {:.0}/s gpu {:.0}/s  worst rel/cond {:?}",
                robot.name,
                prec.name(),
                count as f64 / tc,
                count as f64 / tg,
                worst
            );
        }
    }
}
