//! Batch evaluation throughput (`dexplore bench`) and the Python binding's.

use super::{Context, Section, bench_file};
use crate::commands::{BenchRow, bench, bench_table};
use crate::error::Result;
use crate::report::write_json;
use std::fmt::Write as _;

/// This run's benchmark table and the last run of the Python benchmark (read from its file).
struct Throughput {
    rows: Vec<BenchRow>,
    python: std::result::Result<PythonBench, String>,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    let rows = bench(1 << 17, 2.0)?;
    write_json(&ctx.dir.file("bench/bench.json")?, &rows)?;
    let path = bench_file("python_measures.json");
    let python = std::fs::read_to_string(&path)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str::<PythonBench>(&t).map_err(|e| e.to_string()));
    Ok(Box::new(Throughput { rows, python }))
}

impl Section for Throughput {
    fn render(&self) -> String {
        let rows = &self.rows;
        let mut s = String::from(
            "`dexplore bench` in this run (`bench/bench.json`); the quantities that `cargo bench --bench batch` measures with criterion, whose runs give their own figures.\n\n",
        );
        s += &bench_table(rows);
        s += "\nFLOP/config counts additions, multiplications, divisions and square roots (a fused multiply–add as 2) \
          of the algorithm each row ran: for the SIMD kernel (`cpu1`, `cpu`) from the Jacobi sweeps and rotations \
          it counted on this batch (`batch::Work`; the vector sine and cosine not counted); for the reference, \
          whose algorithm is the cyclic Jacobi with the two-sided update, and for the GPU kernel, whose Jacobi \
          loops are the SIMD kernel's with every pair of every sweep rotated, with 5 sweeps assumed for the \
          singular values and 5 for the eigenvalues of M (`commands::flops_per_config`, \
          `gpu_flops_per_config`; the GPU kernel is compiled for the robot, and the compiler folds the \
          robot's zeros and ones into its arithmetic, so it runs fewer). Each row runs its batches back to back in \
          blocks of at least 0.2 s, as a map streams them, and a robot's rows take turns, one block each, \
          so that the ratios between them compare the same moments. The measured peak is the FLOP/s of \
          12 independent FMA chains on the widest vectors (`batch::fma_peak`), run right after each of the row's \
          blocks, each slice as long as the block before it, so that both see the machine at the same \
          moments: on the SIMD kernel's own threads for its rows, on as many fresh threads for the others. The nominal peak assumes two FMA units per core at the vector width \
          of the CPU's widest ISA, at the clock /proc/cpuinfo states; the measured one is what the cores do \
          (a core may run its widest FMAs on narrower pipes, or at another clock). lavapipe runs on the same \
          cores as the CPU path; on the fallback adapter both peaks are the f32 peaks of those cores.\n";
        let ratios: Vec<String> = rows
            .iter()
            .filter(|r| r.backend == "cpu1")
            .filter_map(|r| {
                let (measured, nominal) = (r.measured_peak?, r.nominal_peak?);
                Some(format!(
                    "{:.1} GFLOP/s beside {}'s row, {:.2}× the nominal {:.1}",
                    measured / 1e9,
                    r.robot,
                    measured / nominal,
                    nominal / 1e9
                ))
            })
            .collect();
        if !ratios.is_empty() {
            s += &format!("\nIn this run the FMA chains on one thread reached {}.\n", ratios.join("; "));
        }
        s += &python_bench(&self.python);
        s
    }
}

/// The last run of `benches/python_measures.py` (the JSON it writes).
#[derive(serde::Deserialize)]
struct PythonBench {
    date: String,
    machine: String,
    configurations: usize,
    python_seconds: f64,
    rust_seconds: f64,
    python_over_rust: f64,
    python_us_per_config: f64,
    pinocchio_us_per_config: Option<f64>,
    pinocchio_configurations: Option<usize>,
    pinocchio_version: Option<String>,
}

/// Batch measures through Python against the Rust API and Pinocchio (issue 15), read from
/// `benches/python_measures.json` (not re-run here: it needs the Python package).
fn python_bench(read: &std::result::Result<PythonBench, String>) -> String {
    let b = match read {
        Ok(b) => b,
        Err(why) => {
            return format!(
                "\n**Through Python**: no usable `benches/python_measures.json` ({why}): run `python \
                 benches/python_measures.py`.\n"
            );
        }
    };
    let mut s = format!(
        "\n**Through Python** (`benches/python_measures.json`, written by `benches/python_measures.py` on {}, {}; \
         not re-run here). The full measure set with every matrix (position, rotation, both Jacobians, singular \
         values, M1–M4, M, cond(M), DCI, g) of {} REDIESTRO configurations on one thread, median of interleaved \
         runs: `Robot.measures` (numpy in and out) {:.3} s, the Rust API (`commands::measures_batch`, timed inside \
         Rust on the same batch) {:.3} s: Python / Rust = {:.3} ({} the issue's 1.10). That is {:.2} µs per \
         configuration",
        b.date,
        b.machine,
        b.configurations,
        b.python_seconds,
        b.rust_seconds,
        b.python_over_rust,
        if b.python_over_rust <= 1.10 { "within" } else { "above" },
        b.python_us_per_config,
    );
    match (b.pinocchio_us_per_config, b.pinocchio_configurations, &b.pinocchio_version) {
        (Some(us), Some(k), Some(v)) => writeln!(
            s,
            "; Pinocchio {v}'s per-configuration loop from Python (forward kinematics, frame Jacobian, CRBA and \
             gravity only, none of the measures) takes {us:.2} µs per configuration over {k} of them."
        ),
        _ => writeln!(s, " (Pinocchio was not installed for that run)."),
    }
    .ok();
    s
}
