//! RRODM solve time (seed, Newton, refinement) for the thesis's two runs with Q as given, on
//! one core: the figure the thesis called too slow for on-line use.

use criterion::{Criterion, criterion_group, criterion_main};
use dexplore::batch::CpuEvaluator;
use dexplore::commands::{rrodm_options, solve_rrodm};
use dexplore::scenario::builtin_scenario;

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut g = c.benchmark_group("rrodm");
    g.sample_size(10);
    for name in ["planar-rrodm", "rediestro-rrodm"] {
        let s = builtin_scenario(name).unwrap();
        let o = rrodm_options(&s, None).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| pool.install(|| solve_rrodm(&s, o.clone(), &CpuEvaluator::new()).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
