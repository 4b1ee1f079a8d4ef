//! `dexplore bench`: configurations per second of the full measure set on every backend.

use crate::batch::{
    CpuEvaluator, Evaluator, GpuEvaluator, Outputs, Precision, ReferenceEvaluator, kernel_work, lane_set,
};
use crate::error::Result;
use crate::robot::{JointKind, Robot, planar3, rediestro};
use crate::util::SplitMix64;
use std::time::Instant;

/// One line of the benchmark table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    /// Robot name.
    pub robot: String,
    /// `cpu1-reference` (the f64 reference code, one configuration at a time, one thread), `cpu1`
    /// (the SIMD kernel on one thread), `cpu` (all threads) or `gpu`.
    pub backend: String,
    /// What ran it: CPU model and threads, or the GPU adapter.
    pub adapter: String,
    /// Configurations per second, transfers included.
    pub configs_per_s: f64,
    /// GPU only: configurations per second of the kernel alone (data resident, no read-back).
    pub kernel_configs_per_s: Option<f64>,
    /// Floating-point operations per configuration (operation count of the algorithm, see
    /// [`flops_per_config`]).
    pub flops_per_config: f64,
    /// Achieved FLOP/s as a fraction of the peak of the CPU cores it ran on (`None` for a
    /// hardware GPU, whose peak is not known here).
    pub fraction_of_cpu_peak: Option<f64>,
}

/// Operation count of the full measure set for one configuration as the GPU kernel
/// (shaders/measures.wgsl) runs it (add, multiply, divide, sqrt each 1): cyclic Jacobi with the
/// two-sided update of M, 5 sweeps assumed for the singular values and 5 for the eigenvalues.
/// The CPU kernel's count is measured instead ([`crate::batch::Work::flops_per_config`]).
pub fn flops_per_config(robot: &Robot) -> f64 {
    let n = robot.dof() as f64;
    let m = robot.task_dim() as f64;
    let revolute = robot.joints.iter().filter(|j| j.kind == JointKind::Revolute).count() as f64;
    let fk = revolute * 18.0 + (n - revolute) * 6.0 + n * 63.0;
    let jac = n * 15.0;
    let pairs = m * (m - 1.0) / 2.0;
    let svd = 5.0 * pairs * (6.0 * n + 6.0 * n + 20.0) + m * (2.0 * n + 10.0);
    let crba = n * 155.0 + 15.0 * n * (n + 1.0) / 2.0;
    let dci = 1.5 * n * n;
    let eig = 5.0 * (n * (n - 1.0) / 2.0 * (12.0 * n + 20.0) + 2.0 * n * n);
    fk + jac + svd + crba + dci + eig
}

/// Peak FLOP/s of `threads` cores of this CPU: frequency × vector width × 2 FMA ports × 2,
/// read from /proc/cpuinfo (AVX-512: 8 doubles, AVX2: 4), for `f64` or (twice that) `f32`.
pub fn cpu_peak(threads: usize, f32: bool) -> Option<(f64, String)> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let mhz: f64 = info.lines().find(|l| l.starts_with("cpu MHz"))?.split(':').nth(1)?.trim().parse().ok()?;
    let flags = info.lines().find(|l| l.starts_with("flags"))?.to_string();
    let (lanes, isa) = if flags.contains("avx512f") {
        (8.0, "AVX-512")
    } else if flags.contains("avx2") {
        (4.0, "AVX2")
    } else {
        (2.0, "SSE2")
    };
    let lanes = if f32 { 2.0 * lanes } else { lanes };
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("")
        .trim()
        .to_string();
    let peak = mhz * 1e6 * lanes * 2.0 * 2.0 * threads as f64;
    Some((peak, format!("{model}, {threads} core(s) at {mhz:.0} MHz, {isa}")))
}

fn configs(robot: &Robot, count: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64::new(seed);
    let ranges = robot.joint_ranges();
    (0..count).flat_map(|_| ranges.iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect::<Vec<_>>()).collect()
}

/// Configurations per second of `ev` on `qs`, repeated for at least `seconds`.
fn rate(ev: &dyn Evaluator, robot: &Robot, qs: &[f64], seconds: f64) -> Result<f64> {
    ev.evaluate(robot, &qs[..robot.dof() * 1024.min(qs.len() / robot.dof())], Outputs::ALL)?; // warm up (shader compilation)
    let t = Instant::now();
    let mut done = 0usize;
    while t.elapsed().as_secs_f64() < seconds || done == 0 {
        done += ev.evaluate(robot, qs, Outputs::ALL)?.len();
    }
    Ok(done as f64 / t.elapsed().as_secs_f64())
}

/// Runs the benchmark: planar3 and rediestro on one CPU thread (the kernel and the reference),
/// all threads, and every adapter.
pub fn bench(count: usize, seconds: f64) -> Result<Vec<BenchRow>> {
    if count == 0 {
        return Err(crate::Error::invalid("--configs", "must be at least 1"));
    }
    if !(seconds > 0.0 && seconds.is_finite()) {
        return Err(crate::Error::bad_number("--seconds", seconds, format!("must be positive, got {seconds}")));
    }
    let mut rows = Vec::new();
    let threads = rayon::current_num_threads();
    let gpus: Vec<GpuEvaluator> = GpuEvaluator::all(Precision::F32).into_iter().filter_map(|g| g.ok()).collect();
    for robot in [planar3(), rediestro()] {
        let qs = configs(&robot, count, 7);
        let flops = flops_per_config(&robot);
        let cpu_flops = kernel_work(&robot, &qs)?.flops_per_config(&robot);
        let (isa, lanes) = lane_set();
        let reference = rate(&ReferenceEvaluator, &robot, &qs, seconds)?;
        let peak1 = cpu_peak(1, false);
        rows.push(BenchRow {
            robot: robot.name.clone(),
            backend: "cpu1-reference".into(),
            adapter: format!(
                "{}; f64 reference, one configuration at a time",
                peak1.as_ref().map_or("1 thread".into(), |p| p.1.clone())
            ),
            configs_per_s: reference,
            kernel_configs_per_s: None,
            flops_per_config: flops,
            fraction_of_cpu_peak: peak1.map(|p| reference * flops / p.0),
        });
        for (name, ev) in [("cpu1", CpuEvaluator::with_threads(1)?), ("cpu", CpuEvaluator::with_threads(threads)?)] {
            let t = if name == "cpu1" { 1 } else { threads };
            let r = rate(&ev, &robot, &qs, seconds)?;
            let peak = cpu_peak(t, false);
            rows.push(BenchRow {
                robot: robot.name.clone(),
                backend: name.into(),
                adapter: format!(
                    "{}; kernel {isa}, {lanes} lanes",
                    peak.as_ref().map_or(format!("{t} thread(s)"), |p| p.1.clone())
                ),
                configs_per_s: r,
                kernel_configs_per_s: None,
                flops_per_config: cpu_flops,
                fraction_of_cpu_peak: peak.map(|p| r * cpu_flops / p.0),
            });
        }
        for g in &gpus {
            let r = rate(g, &robot, &qs, seconds)?;
            let reps = ((seconds * r / count as f64).ceil() as usize).max(2);
            let k = count.min(g.chunk_size(robot.dof())) as f64 / g.kernel_seconds(&robot, &qs, Outputs::ALL, reps)?;
            let peak = if g.is_fallback() { cpu_peak(threads, true) } else { None };
            rows.push(BenchRow {
                robot: robot.name.clone(),
                backend: "gpu".into(),
                adapter: g.adapter().to_string(),
                configs_per_s: r,
                kernel_configs_per_s: Some(k),
                flops_per_config: flops,
                fraction_of_cpu_peak: peak.map(|p| r * flops / p.0),
            });
        }
    }
    Ok(rows)
}

/// The benchmark as a Markdown table, with the ratios the issue asks for.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| robot | backend | adapter | configurations/s | kernel only /s | FLOP/config | fraction of CPU peak |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {:.3e} | {} | {:.0} | {} |\n",
            r.robot,
            r.backend,
            r.adapter,
            r.configs_per_s,
            r.kernel_configs_per_s.map_or("–".into(), |k| format!("{k:.3e}")),
            r.flops_per_config,
            r.fraction_of_cpu_peak.map_or("–".into(), |f| format!("{:.2} %", 100.0 * f)),
        );
    }
    s += "\nRatios (same run):\n\n";
    for robot in ["planar3", "rediestro"] {
        let get = |b: &str| rows.iter().find(|r| r.robot == robot && r.backend == b).map(|r| r.configs_per_s);
        if let (Some(one), Some(reference)) = (get("cpu1"), get("cpu1-reference")) {
            s +=
                &format!("- {robot}: the SIMD kernel / the f64 reference, one thread each = {:.2}×\n", one / reference);
        }
        if let (Some(one), Some(all)) = (get("cpu1"), get("cpu")) {
            s += &format!("- {robot}: all CPU threads / one thread = {:.2}×\n", all / one);
            for g in rows.iter().filter(|r| r.robot == robot && r.backend == "gpu") {
                s += &format!(
                    "- {robot}: {} / all CPU threads = {:.2}× (kernel alone {:.2}×)\n",
                    g.adapter,
                    g.configs_per_s / all,
                    g.kernel_configs_per_s.unwrap_or(0.0) / all
                );
            }
        }
    }
    s
}
