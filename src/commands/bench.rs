//! `dexplore bench`: configurations per second of the full measure set on every backend.

use crate::batch::{
    CpuEvaluator, Evaluator, GpuEvaluator, Outputs, Precision, ReferenceEvaluator, fma_peak, kernel_work, lane_set,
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
    /// Floating-point operations per configuration: the operation count of the algorithm the row
    /// ran ([`flops_per_config`], [`gpu_flops_per_config`], the CPU kernel's counted work).
    pub flops_per_config: f64,
    /// The FMA peak of the cores it ran on, FLOP/s, measured between the row's batches
    /// ([`crate::batch::fma_peak`] on the SIMD kernel's own threads, else on as many fresh
    /// threads; f32 for the fallback adapter, whose kernel
    /// runs in f32); `None` for a hardware GPU, whose peak is not known here.
    pub measured_peak: Option<f64>,
    /// The nominal peak of the same cores ([`cpu_peak`]), FLOP/s.
    pub nominal_peak: Option<f64>,
    /// Achieved FLOP/s as a fraction of [`BenchRow::measured_peak`].
    pub fraction_of_measured_peak: Option<f64>,
    /// Achieved FLOP/s as a fraction of [`BenchRow::nominal_peak`].
    pub fraction_of_nominal_peak: Option<f64>,
}

/// Operation count of the full measure set for one configuration as the f64 reference
/// ([`crate::batch::reference`]) runs it (add, multiply, divide, sqrt each 1): cyclic Jacobi with
/// the two-sided update of M, 5 sweeps assumed for the singular values and 5 for the eigenvalues.
/// The CPU kernel's count is measured instead ([`crate::batch::Work::flops_per_config`]).
pub fn flops_per_config(robot: &Robot) -> f64 {
    let (n, m) = (robot.dof() as f64, robot.task_dim() as f64);
    let pairs = m * (m - 1.0) / 2.0;
    let svd = 5.0 * pairs * (6.0 * n + 6.0 * n + 20.0) + m * (2.0 * n + 10.0);
    let eig = 5.0 * (n * (n - 1.0) / 2.0 * (12.0 * n + 20.0) + 2.0 * n * n);
    outside_jacobi(robot) + svd + eig
}

/// Operation count of the full measure set for one configuration as the GPU kernel
/// (shaders/measures.wgsl, src/batch/wgsl.rs) is written: the Jacobi loops as the CPU kernel's
/// (round-robin pairs, 18 operations for a rotation's t, c, s, the symmetric update of M), on all
/// m rows of J, every pair of a sweep rotated (by the identity where it has converged), 5 sweeps
/// assumed for each. The compiler folds the robot's constants (its zeros and ones) into the
/// arithmetic, so the kernel runs fewer.
pub fn gpu_flops_per_config(robot: &Robot) -> f64 {
    let (n, m) = (robot.dof() as f64, robot.task_dim() as f64);
    // Per sweep: m squared norms; per pair γ, the skip test, (t, c, s), 6 per entry of the two
    // rows, 4 for the norms. Then the m norms and M1–M4.
    let svd = 5.0 * (2.0 * m * n + m * (m - 1.0) / 2.0 * (8.0 * n + 25.0)) + m * (2.0 * n + 10.0);
    // Per sweep: the off-diagonal and diagonal sums; per pair the skip test, (t, c, s), 6 for
    // each of the n − 2 other rows, 4 for the diagonal.
    let eig = 5.0 * (n * n + n + n * (n - 1.0) / 2.0 * (6.0 * (n - 2.0) + 25.0));
    outside_jacobi(robot) + svd + eig
}

/// The operations of the GPU kernel and the reference outside the Jacobi loops: forward
/// kinematics, J, the CRBA, the DCI.
fn outside_jacobi(robot: &Robot) -> f64 {
    let n = robot.dof() as f64;
    let revolute = robot.joints.iter().filter(|j| j.kind == JointKind::Revolute).count() as f64;
    let fk = revolute * 18.0 + (n - revolute) * 6.0 + n * 63.0;
    let jac = n * 15.0;
    let crba = n * 155.0 + 15.0 * n * (n + 1.0) / 2.0;
    let dci = 1.5 * n * n;
    fk + jac + crba + dci
}

/// Nominal peak FLOP/s of `threads` cores of this CPU: frequency × vector width × 2 FMA ports ×
/// 2, read from /proc/cpuinfo (AVX-512: 8 doubles, AVX2: 4), for `f64` or (twice that) `f32`.
/// It assumes full-width FMA ports and the stated clock; [`crate::batch::fma_peak`] measures
/// what the cores do.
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

/// The cores a row runs on, for its measured peak: how many threads, f32 or f64, and the CPU
/// evaluator whose own threads run the FMA chains (`None`: as many fresh threads). While fresh
/// threads ran the chains, a pool's threads fell asleep, and on waking for the next batch one
/// of two often did no share of it: planar3's two threads gave 0.91–1.48× one thread's rate at
/// 65 536 configurations a batch (`dexplore bench`, nine runs), 1.89–1.94× with the chains on the
/// pool's own threads (four runs); a batch of 32 768 between 20 ms slices of fresh threads took
/// 2.53 ms on one thread and 2.54 ms on two (median).
#[derive(Clone, Copy)]
struct Cores<'a> {
    threads: usize,
    f32: bool,
    pool: Option<&'a CpuEvaluator>,
}

/// Seconds of batches back to back in a block, each followed by a slice of its row's FMA
/// chains ([`rates`]).
const BLOCK: f64 = 0.2;

/// One backend of a robot's benchmark: its evaluator, the cores of its peak (`None`: a hardware
/// GPU, no peak), and what its blocks have measured so far.
struct Contestant<'a> {
    ev: &'a dyn Evaluator,
    cores: Option<Cores<'a>>,
    done: usize,
    busy: f64,
    peak_flops: f64,
    peak_seconds: f64,
}

impl<'a> Contestant<'a> {
    fn new(ev: &'a dyn Evaluator, cores: Option<Cores<'a>>) -> Self {
        Contestant { ev, cores, done: 0, busy: 0.0, peak_flops: 0.0, peak_seconds: 0.0 }
    }

    /// One block: batches of `qs` back to back for at least [`BLOCK`] (or `seconds`, if less),
    /// then, with `cores`, their FMA chains ([`fma_peak`]) for as long as the block took.
    fn block(&mut self, robot: &Robot, qs: &[f64], seconds: f64) -> Result<()> {
        let t = Instant::now();
        while t.elapsed().as_secs_f64() < BLOCK.min(seconds) {
            self.done += self.ev.evaluate(robot, qs, Outputs::ALL)?.len();
        }
        let dt = t.elapsed().as_secs_f64();
        self.busy += dt;
        if let Some(c) = self.cores {
            let peak = match c.pool {
                Some(ev) => ev.fma_peak(c.f32, dt),
                None => fma_peak(c.threads, c.f32, dt),
            };
            self.peak_flops += peak * dt;
            self.peak_seconds += dt;
        }
        Ok(())
    }

    /// Whether it has yet to run its `seconds` (or any batch at all).
    fn wants_more(&self, seconds: f64) -> bool {
        self.busy < seconds || self.done == 0
    }

    /// Configurations per second and the peaks of its cores.
    fn rate(&self) -> (f64, Option<Peaks>) {
        let peaks = self.cores.map(|c| (self.peak_flops / self.peak_seconds, cpu_peak(c.threads, c.f32).map(|p| p.0)));
        (self.done as f64 / self.busy, peaks)
    }
}

/// Measures every contestant on `qs` for at least `seconds` each, in turns: one block of each,
/// then the next round in the reverse order (so that no contestant always follows the same
/// one), so that the ratios between them compare the same moments of a machine whose speed
/// varies from second to second. On a 2-core VM, planar3's all threads / one thread read
/// 1.45–3.09× in six runs when each ran its 2 s alone (3.09× on 2 cores: a slow moment of the
/// one-thread run), 1.56–1.81× in three runs in turns. The shortfall looks like the VM's: in
/// `examples/batch_kernel` (planar3, batches of 131 072, 2 s runs one after another, three
/// rounds), two threads read 1.44–1.97× one, and two one-thread processes at once took
/// 0.98–1.12× the time of one alone, except in the round of the 1.44×, where one of them took
/// 1.35× (59.0 against 43.8 ns a configuration). Within a contestant, the batches run back to
/// back in its blocks, as a map or a screening streams them, and its peak's chains run
/// right after each of its blocks for as long as the block took, so that the share of the peak
/// compares the same moments too. A batch right after a slice on fresh threads runs slower on
/// threads the chains did not run on (lavapipe's, which likely sleep meanwhile), and in blocks
/// only the first batch of each does: planar3's batch of 131 072 configurations on lavapipe
/// took a median (of 20) of 11.0 and 12.0 ms in two runs with a slice after every batch, 9.8
/// and 10.5 ms back to back.
fn rates(contestants: &mut [Contestant], robot: &Robot, qs: &[f64], seconds: f64) -> Result<()> {
    let warm = &qs[..robot.dof() * 1024.min(qs.len() / robot.dof())];
    for c in contestants.iter() {
        c.ev.evaluate(robot, warm, Outputs::ALL)?; // warm up (shader compilation)
    }
    let n = contestants.len();
    for round in 0.. {
        if !contestants.iter().any(|c| c.wants_more(seconds)) {
            break;
        }
        for i in 0..n {
            let c = &mut contestants[if round % 2 == 0 { i } else { n - 1 - i }];
            if c.wants_more(seconds) {
                c.block(robot, qs, seconds)?;
            }
        }
    }
    Ok(())
}

/// A row's peaks: (measured, nominal) FLOP/s of its cores.
type Peaks = (f64, Option<f64>);

/// A row whose FLOP/s (`rate` × `flops`) is set against the peaks of its cores (`None`: a
/// hardware GPU).
fn row(robot: &Robot, backend: &str, adapter: String, rate: f64, flops: f64, peaks: Option<Peaks>) -> BenchRow {
    BenchRow {
        robot: robot.name.clone(),
        backend: backend.into(),
        adapter,
        configs_per_s: rate,
        kernel_configs_per_s: None,
        flops_per_config: flops,
        measured_peak: peaks.map(|p| p.0),
        nominal_peak: peaks.and_then(|p| p.1),
        fraction_of_measured_peak: peaks.map(|p| rate * flops / p.0),
        fraction_of_nominal_peak: peaks.and_then(|p| p.1).map(|p| rate * flops / p),
    }
}

/// Runs the benchmark: planar3 and rediestro on one CPU thread (the kernel and the reference),
/// all threads, and every adapter; each CPU row with the FMA peak measured between its batches.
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
    let cores = |t: usize| cpu_peak(t, false).map_or(format!("{t} thread(s)"), |p| p.1);
    for robot in [planar3(), rediestro()] {
        let qs = configs(&robot, count, 7);
        let (flops, gpu_flops) = (flops_per_config(&robot), gpu_flops_per_config(&robot));
        let cpu_flops = kernel_work(&robot, &qs)?.flops_per_config(&robot);
        let (isa, lanes) = lane_set();
        let pools = [CpuEvaluator::with_threads(1)?, CpuEvaluator::with_threads(threads)?];
        let lavapipe = Cores { threads, f32: true, pool: None };
        let mut contestants =
            vec![Contestant::new(&ReferenceEvaluator, Some(Cores { threads: 1, f32: false, pool: None }))];
        for (ev, t) in pools.iter().zip([1, threads]) {
            contestants.push(Contestant::new(ev, Some(Cores { threads: t, f32: false, pool: Some(ev) })));
        }
        for g in &gpus {
            contestants.push(Contestant::new(g, g.is_fallback().then_some(lavapipe)));
        }
        rates(&mut contestants, &robot, &qs, seconds)?;
        let (reference, peak) = contestants[0].rate();
        let adapter = format!("{}; f64 reference, one configuration at a time", cores(1));
        rows.push(row(&robot, "cpu1-reference", adapter, reference, flops, peak));
        for (name, c) in ["cpu1", "cpu"].into_iter().zip(&contestants[1..3]) {
            let (r, peak) = c.rate();
            let t = c.cores.map_or(1, |c| c.threads);
            let adapter = format!("{}; kernel {isa}, {lanes} lanes", cores(t));
            rows.push(row(&robot, name, adapter, r, cpu_flops, peak));
        }
        for (g, c) in gpus.iter().zip(&contestants[3..]) {
            let (r, peak) = c.rate();
            let reps = ((seconds * r / count as f64).ceil() as usize).max(2);
            let k = count.min(g.chunk_size(robot.dof())) as f64 / g.kernel_seconds(&robot, &qs, Outputs::ALL, reps)?;
            let mut gpu = row(&robot, "gpu", g.adapter().to_string(), r, gpu_flops, peak);
            gpu.kernel_configs_per_s = Some(k);
            rows.push(gpu);
        }
    }
    Ok(rows)
}

/// The benchmark as a Markdown table, with the ratios the issue asks for.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| robot | backend | adapter | configurations/s | kernel only /s | FLOP/config | FMA peak measured (GFLOP/s) | fraction of measured peak | fraction of nominal peak |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let percent = |f: Option<f64>| f.map_or("–".into(), |f| format!("{:.2} %", 100.0 * f));
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {:.3e} | {} | {:.0} | {} | {} | {} |\n",
            r.robot,
            r.backend,
            r.adapter,
            r.configs_per_s,
            r.kernel_configs_per_s.map_or("–".into(), |k| format!("{k:.3e}")),
            r.flops_per_config,
            r.measured_peak.map_or("–".into(), |p| format!("{:.1}", p / 1e9)),
            percent(r.fraction_of_measured_peak),
            percent(r.fraction_of_nominal_peak),
        );
    }
    s += "\nRatios (same run):\n\n";
    for robot in ["planar3", "rediestro"] {
        let find = |b: &str| rows.iter().find(|r| r.robot == robot && r.backend == b);
        if let (Some(one), Some(reference)) = (find("cpu1"), find("cpu1-reference")) {
            s += &format!(
                "- {robot}: the SIMD kernel / the f64 reference, one thread each = {:.2}×\n",
                one.configs_per_s / reference.configs_per_s
            );
            // The effective FLOP rate: the kernel's rate at the reference's fixed operation count
            // (as FFT benchmarks count 5 N log₂ N whatever the algorithm), the count in which
            // issue 13 set its target; the table's own column counts what the kernel runs.
            let at = |peak: Option<f64>| {
                peak.map_or("–".into(), |p| {
                    format!("{:.2} %", 100.0 * one.configs_per_s * reference.flops_per_config / p)
                })
            };
            s += &format!(
                "- {robot}: the SIMD kernel on one thread at the reference's {:.0} FLOP/config (effective FLOP/s) = {} of the measured peak, {} of the nominal; {:.3} µs a configuration\n",
                reference.flops_per_config,
                at(one.measured_peak),
                at(one.nominal_peak),
                1e6 / one.configs_per_s
            );
        }
        if let (Some(one), Some(all)) = (find("cpu1"), find("cpu")) {
            let chains = match (one.measured_peak, all.measured_peak) {
                (Some(p1), Some(p)) => format!(" (the FMA chains alone: {:.2}×)", p / p1),
                _ => String::new(),
            };
            let (one, all) = (one.configs_per_s, all.configs_per_s);
            s += &format!("- {robot}: all CPU threads / one thread = {:.2}×{chains}\n", all / one);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::{Backend, Eval};
    use std::sync::Mutex;
    use std::time::Duration;

    /// The effective rate: the kernel's configurations/s times the reference's FLOP count
    /// over the peaks (4e6/s × 21 604 / 1e11 = 86.42 %; / 2e11 = 43.21 %), and its time; beside
    /// it, all threads / one (6e6 / 4e6) and their chains' peaks (1.9e11 / 1e11).
    #[test]
    fn the_table_states_the_effective_rate_at_the_reference_count() {
        let r = |backend: &str, rate: f64, flops: f64| {
            row(&rediestro(), backend, "cpu".into(), rate, flops, Some((1e11, Some(2e11))))
        };
        let all = row(&rediestro(), "cpu", "cpu".into(), 6e6, 13000.0, Some((1.9e11, None)));
        let table = bench_table(&[r("cpu1-reference", 1e5, 21604.0), r("cpu1", 4e6, 13000.0), all]);
        assert!(table.contains("one thread each = 40.00×"), "{table}");
        assert!(table.contains("all CPU threads / one thread = 1.50× (the FMA chains alone: 1.90×)"), "{table}");
        assert!(
            table.contains("at the reference's 21604 FLOP/config (effective FLOP/s) = 86.42 % of the measured peak, 43.21 % of the nominal; 0.250 µs a configuration"),
            "{table}"
        );
    }

    /// A backend that takes (at least) a known time a batch and logs its name when it ran one.
    struct Sleeper<'a> {
        name: usize,
        per_batch: Duration,
        log: &'a Mutex<Vec<usize>>,
    }

    impl Evaluator for Sleeper<'_> {
        fn describe(&self) -> String {
            format!("sleeper {}", self.name)
        }

        fn kind(&self) -> Backend {
            Backend::Cpu
        }

        fn evaluate(&self, robot: &Robot, qs: &[f64], _: Outputs) -> Result<Vec<Eval>> {
            std::thread::sleep(self.per_batch);
            self.log.lock().unwrap().push(self.name);
            Ok(vec![Eval::empty(); qs.len() / robot.dof()])
        }
    }

    /// The rates against the known time a batch (a sleep never returns early, so a rate is at
    /// most the nominal one), and the turns: after the warm-up batches, one block of each
    /// contestant, then one of each in the reverse order, until each has run its seconds.
    #[test]
    fn contestants_take_turns_and_their_rates_are_batches_over_time() {
        let robot = planar3();
        let qs = configs(&robot, 10, 1);
        let log = Mutex::new(Vec::new());
        let fast = Sleeper { name: 0, per_batch: Duration::from_millis(20), log: &log };
        let slow = Sleeper { name: 1, per_batch: Duration::from_millis(50), log: &log };
        let mut contestants = vec![Contestant::new(&fast, None), Contestant::new(&slow, None)];
        // 0.35 s: two blocks of about 0.2 s each, unless a block overruns by 0.15 s.
        rates(&mut contestants, &robot, &qs, 0.35).unwrap();
        for (c, ms) in contestants.iter().zip([20.0, 50.0]) {
            let (rate, peaks) = c.rate();
            let nominal = 10.0 / (ms * 1e-3);
            // The lower bound leaves room for a loaded machine's late wake-ups.
            assert!(rate <= nominal && rate > 0.5 * nominal, "{rate} configurations/s, nominal {nominal}");
            assert!(c.busy >= 0.35 && c.done % 10 == 0 && peaks.is_none());
        }
        let mut turns = log.into_inner().unwrap();
        turns.dedup();
        assert_eq!(turns, [0, 1, 0, 1, 0], "warm-up 0, 1; round 0, 1; round 1, 0");
    }
}
