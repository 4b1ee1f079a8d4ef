//! The GPU batch evaluator alone in a loop, for profilers and A/B runs (the counterpart of
//! `batch_kernel`): `cargo run --release --example batch_gpu -- planar3|rediestro SECONDS` runs
//! batches of 131 072 configurations (f32, the first adapter: a hardware GPU, else lavapipe)
//! back to back and prints configurations per second with the transfers and the decoding, then
//! the kernel alone. `OUTPUTS=none|kin|dyn` leaves out parts of the measure set.

use dexplore::batch::{Evaluator, GpuEvaluator, Outputs, Precision};
use dexplore::robot::{planar3, rediestro};
use dexplore::util::SplitMix64;
use std::time::Instant;

#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn main() -> Result<(), dexplore::Error> {
    let args: Vec<String> = std::env::args().collect();
    let robot = if args.get(1).map(String::as_str) == Some("rediestro") { rediestro() } else { planar3() };
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let outputs = match std::env::var("OUTPUTS").as_deref() {
        Ok("none") => Outputs { kinematic: false, dynamic: false },
        Ok("kin") => Outputs::KINEMATIC,
        Ok("dyn") => Outputs { kinematic: false, dynamic: true },
        _ => Outputs::ALL,
    };
    let count = 1 << 17;
    let mut rng = SplitMix64::new(7);
    let ranges = robot.joint_ranges();
    let qs: Vec<f64> =
        (0..count).flat_map(|_| ranges.iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect::<Vec<_>>()).collect();
    let gpu = GpuEvaluator::new(Precision::F32)?;
    gpu.evaluate(&robot, &qs, outputs)?; // warm up (shader compilation)
    let t = Instant::now();
    let mut done = 0;
    while t.elapsed().as_secs_f64() < seconds {
        done += gpu.evaluate(&robot, &qs, outputs)?.len();
    }
    let rate = done as f64 / t.elapsed().as_secs_f64();
    let kernel = count.min(gpu.chunk_size(robot.dof())) as f64 / gpu.kernel_seconds(&robot, &qs, outputs, 20)?;
    println!("{} {}: {rate:.3e} configurations/s, kernel alone {kernel:.3e} /s", robot.name, gpu.adapter());
    Ok(())
}
