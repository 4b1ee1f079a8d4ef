//! RRODM solve time (start configuration, seed, every attempt and continuation step, refinement,
//! certificate) for the thesis's two runs with Q as given and with Q = 0, on one core: the figure
//! the thesis called too slow for on-line use.

use criterion::{Criterion, criterion_group, criterion_main};
use dexplore::batch::CpuEvaluator;
use dexplore::commands::{rrodm_options, solve_rrodm};
use dexplore::scenario::builtin_scenario;

/// The allocator the binary uses (src/main.rs), so that the figures are the ones a user gets.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut g = c.benchmark_group("rrodm");
    g.sample_size(10);
    for (name, q_scale, label) in [
        ("planar-rrodm", 1.0, "planar-rrodm"),
        ("planar-rrodm", 0.0, "planar-rrodm q0"),
        ("rediestro-rrodm", 1.0, "rediestro-rrodm"),
        ("rediestro-rrodm", 0.0, "rediestro-rrodm q0"),
    ] {
        let s = builtin_scenario(name).unwrap();
        let o = rrodm_options(&s, Some(q_scale)).unwrap();
        g.bench_function(label, |b| {
            b.iter(|| pool.install(|| solve_rrodm(&s, o.clone(), &CpuEvaluator::new()).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
