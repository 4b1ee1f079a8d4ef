//! One RRODM solve of a built-in scenario, nothing written: the target for instruction-count
//! profiles of the solver alone (`valgrind --tool=callgrind`, `perf record`), without the plots
//! and files of `dexplore rrodm`. Prints P, the Newton iterations, the certificate and the time.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release --example solve_rrodm -- planar-rrodm [q_scale]`

use dexplore::batch::CpuEvaluator;
use dexplore::commands::{rrodm_options, solve_rrodm};
use dexplore::scenario::builtin_scenario;

/// The allocator the binary uses (src/main.rs), so that the counts are the ones a user gets.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("planar-rrodm", String::as_str);
    let q_scale = args.get(1).map(|s| s.parse::<f64>()).transpose()?;
    let s = builtin_scenario(name).ok_or_else(|| format!("no built-in scenario {name}"))?;
    // Inside the pool, so that its parallel loops run on this thread and a profiler's inclusive
    // costs (callgrind's `--toggle-collect`) follow every call.
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    let r = pool.install(|| solve_rrodm(&s, rrodm_options(&s, q_scale)?, &CpuEvaluator::new()))?;
    println!(
        "{name}: P = {:.15e}, {} Newton iterations, {} iLQR iterations, {}, {:.4} s",
        r.metrics.objective,
        r.run.total_iterations,
        r.run.descent_iterations,
        r.certificate.describe(),
        r.seconds_total
    );
    Ok(())
}
