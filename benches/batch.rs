//! Configurations per second of the full measure set: one CPU thread (the SIMD kernel, and the
//! f64 reference one configuration at a time), all CPU threads and the GPU adapter, for planar3
//! and REDIESTRO. `dexplore bench` prints the same figures as ratios.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dexplore::batch::{CpuEvaluator, Evaluator, GpuEvaluator, Outputs, Precision, ReferenceEvaluator};
use dexplore::robot::{planar3, rediestro};
use dexplore::util::SplitMix64;

/// The allocator the binary uses (src/main.rs), so that the figures are the ones a user gets.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn configs(robot: &dexplore::Robot, count: usize) -> Vec<f64> {
    let mut rng = SplitMix64::new(7);
    let ranges = robot.joint_ranges();
    (0..count).flat_map(|_| ranges.iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect::<Vec<_>>()).collect()
}

fn batch(c: &mut Criterion) {
    dexplore::allocator::keep_freed_memory(); // as the binary does
    let count = 1 << 15;
    let gpu = GpuEvaluator::new(Precision::F32).ok();
    for robot in [planar3(), rediestro()] {
        let qs = configs(&robot, count);
        let mut g = c.benchmark_group(format!("measures/{}", robot.name));
        g.throughput(Throughput::Elements(count as u64));
        g.sample_size(10);
        let one = CpuEvaluator::with_threads(1).unwrap();
        g.bench_function("cpu1", |b| b.iter(|| one.evaluate(&robot, &qs, Outputs::ALL).unwrap()));
        // The f64 reference one configuration at a time (what the CPU backend ran before the
        // SIMD kernel), for the kernel's speed-up in the same run.
        g.bench_function("cpu1_reference", |b| {
            b.iter(|| ReferenceEvaluator.evaluate(&robot, &qs, Outputs::ALL).unwrap())
        });
        let all = CpuEvaluator::new();
        g.bench_function("cpu", |b| b.iter(|| all.evaluate(&robot, &qs, Outputs::ALL).unwrap()));
        if let Some(gpu) = &gpu {
            gpu.evaluate(&robot, &qs[..robot.dof() * 64], Outputs::ALL).unwrap();
            g.bench_function("gpu", |b| b.iter(|| gpu.evaluate(&robot, &qs, Outputs::ALL).unwrap()));
            g.bench_function("gpu_kernel", |b| b.iter(|| gpu.kernel_seconds(&robot, &qs, Outputs::ALL, 1).unwrap()));
        }
        g.finish();
    }
}

criterion_group!(benches, batch);
criterion_main!(benches);
