//! A batch evaluator alone in a loop, for profilers and A/B runs:
//! `cargo run --release --example batch_kernel -- planar3|rediestro SECONDS [cpu|gpu]`.
//! - `cpu` (the default): the CPU kernel on one thread, 32 768 configurations a batch; prints
//!   the FMA peak measured after the run and the kernel's share of it, then nanoseconds per
//!   configuration, the kernel's counted work and a hash of every output bit.
//! - `gpu`: the GPU evaluator (f32, the first adapter: a hardware GPU, else lavapipe), batches
//!   of 131 072 as `dexplore bench` runs them; prints configurations per second with the
//!   transfers and the decoding, then the kernel alone.
//!
//! `OUTPUTS=none|kin|dyn` leaves out parts of the measure set (the FLOP count stays the full
//! set's). In `cpu` mode, `THREADS` (default 1) sets the kernel's threads (the FMA peak is then
//! measured on the same threads) and `COUNT` the configurations a batch (default 32 768; `dexplore
//! bench` runs 131 072).

use dexplore::batch::{CpuEvaluator, Evaluator, GpuEvaluator, Outputs, Precision, kernel_work};
use dexplore::robot::{Robot, planar3, rediestro};
use dexplore::util::SplitMix64;
use std::time::Instant;

#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn main() {
    dexplore::allocator::keep_freed_memory(); // as the binary does
    let args: Vec<String> = std::env::args().collect();
    let robot = if args.get(1).map(String::as_str) == Some("rediestro") { rediestro() } else { planar3() };
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let outputs = match std::env::var("OUTPUTS").as_deref() {
        Ok("none") => Outputs { kinematic: false, dynamic: false },
        Ok("kin") => Outputs::KINEMATIC,
        Ok("dyn") => Outputs { kinematic: false, dynamic: true },
        _ => Outputs::ALL,
    };
    if args.get(3).map(String::as_str) == Some("gpu") {
        gpu_loop(&robot, seconds, outputs);
        return;
    }
    let count: usize = std::env::var("COUNT").ok().and_then(|s| s.parse().ok()).unwrap_or(1 << 15);
    let qs = configs(&robot, count);
    let work = kernel_work(&robot, &qs).expect("a valid batch");
    let threads: usize = std::env::var("THREADS").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let cpu = CpuEvaluator::with_threads(threads).expect("a thread pool");
    let first = cpu.evaluate(&robot, &qs, outputs).expect("a valid batch");
    // FNV-1a over every output bit, to compare two builds' results.
    let bits = first.iter().flat_map(|e| e.position.iter().chain(&e.m).chain([&e.dci, &e.cond_m]).map(|x| x.to_bits()));
    let hash = bits.fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ b).wrapping_mul(0x100_0000_01b3));
    let t = Instant::now();
    let mut done = 0usize;
    while t.elapsed().as_secs_f64() < seconds {
        done += cpu.evaluate(&robot, &qs, outputs).expect("a valid batch").len();
    }
    let ns = t.elapsed().as_secs_f64() * 1e9 / done as f64;
    let peak = cpu.fma_peak(false, 0.5);
    let flops = work.flops_per_config(&robot);
    println!(
        "FMA peak: {threads} thread(s) {:.2} GFLOP/s; kernel {:.2} GFLOP/s = {:.1} %",
        peak / 1e9,
        flops / ns,
        100.0 * flops / ns / (peak / 1e9)
    );
    let per = |x: u64| x as f64 / work.lanes as f64;
    println!(
        "{} {ns:.1} ns/config, {flops:.0} FLOP/config, svd sweeps {:.2} rotations {:.2}, eig sweeps {:.2} rotations {:.2}, output bits {hash:016x}",
        robot.name,
        per(work.svd_sweeps),
        per(work.svd_rotations),
        per(work.eig_sweeps),
        per(work.eig_rotations)
    );
}

/// `count` configurations uniform in the joint ranges (the same every run).
fn configs(robot: &Robot, count: usize) -> Vec<f64> {
    let mut rng = SplitMix64::new(7);
    let ranges = robot.joint_ranges();
    (0..count).flat_map(|_| ranges.iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect::<Vec<_>>()).collect()
}

/// The GPU evaluator's batches back to back for `seconds`, then its kernel alone.
fn gpu_loop(robot: &Robot, seconds: f64, outputs: Outputs) {
    let count = 1 << 17;
    let qs = configs(robot, count);
    let gpu = GpuEvaluator::new(Precision::F32).unwrap_or_else(|e| {
        eprintln!("batch_kernel gpu: {e}");
        std::process::exit(1)
    });
    gpu.evaluate(robot, &qs, outputs).expect("a valid batch"); // warm up (shader compilation)
    let t = Instant::now();
    let mut done = 0;
    while t.elapsed().as_secs_f64() < seconds {
        done += gpu.evaluate(robot, &qs, outputs).expect("a valid batch").len();
    }
    let rate = done as f64 / t.elapsed().as_secs_f64();
    let once = gpu.kernel_seconds(robot, &qs, outputs, 20).expect("a valid batch");
    let kernel = count.min(gpu.chunk_size(robot.dof())) as f64 / once;
    println!("{} {}: {rate:.3e} configurations/s, kernel alone {kernel:.3e} /s", robot.name, gpu.adapter());
}
