//! RROKM solve time per scenario (one core): the thesis's four scenarios from their starting
//! configurations; the figure is the time for the whole path (101 or 201 samples).

use criterion::{Criterion, criterion_group, criterion_main};
use dexplore::batch::CpuEvaluator;
use dexplore::commands::start_configuration;
use dexplore::resolve::rrokm::{RrokmOptions, rrokm};
use dexplore::scenario::{Method, builtin_scenario, builtin_scenario_names};

/// The allocator the binary uses (src/main.rs), so that the figures are the ones a user gets.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("rrokm");
    g.sample_size(20);
    for name in builtin_scenario_names() {
        let s = builtin_scenario(name).unwrap();
        let opts = match &s.method {
            Method::Rrokm(o) => o.clone(),
            _ => RrokmOptions::default(),
        };
        let (q0, _) = start_configuration(&s, opts.objective, &CpuEvaluator::new()).unwrap();
        let times = s.times();
        g.bench_function(name, |b| b.iter(|| rrokm(&s.robot, &s.path, &times, &q0, &opts).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
