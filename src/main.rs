//! The `dexplore` command line: parses flags into checked arguments and calls the library.

use anyhow::{Result, bail};
use clap::{Args, Parser, Subcommand};
use dexplore::robot::{LoadOptions, Task, load};
use std::path::PathBuf;
use std::process::ExitCode;

/// mimalloc, asked for plain blocks where the alignment allows ([`dexplore::allocator`]): the
/// solvers allocate many small vectors and matrices; measured with callgrind on
/// `rrodm --scenario planar-rrodm`, mimalloc ran 11 % fewer instructions than the system
/// allocator, and its plain entry point 5 % fewer again than its aligned one.
#[global_allocator]
static ALLOCATOR: dexplore::allocator::Allocator = dexplore::allocator::Allocator;

#[derive(Parser)]
#[command(
    name = "dexplore",
    version,
    about = "Redundancy resolution by kinematic and dynamic conditioning (Shao 1995): RROKM, RRODM, GPU batch evaluation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the built-in robots.
    Robots,
    /// Print every measure of SPEC §2 at one configuration, as JSON.
    Measures {
        #[command(flatten)]
        robot: RobotArgs,
        #[command(flatten)]
        q: JointArgs,
        /// Joint velocities (rad/s, m/s), comma-separated: adds `bias` = C q̇ + g.
        #[arg(long, allow_hyphen_values = true, value_name = "V1,V2,…")]
        qdot_rad: Option<String>,
    },
    /// Workspace dexterity map: planar grid (planar 3R arms) or voxels (any robot).
    Map {
        #[command(flatten)]
        robot: RobotArgs,
        /// Measure shown first: m1, m2 (cond_j), m3, m4, dci, cond_m (all are computed).
        #[arg(long, default_value = "m3")]
        measure: String,
        /// Cell size (m): planar grid spacing (default 0.01) or voxel edge (default 0.05).
        #[arg(long, alias = "voxel", alias = "resolution", allow_hyphen_values = true)]
        cell: Option<f64>,
        /// Voxel maps: number of quasi-random configurations.
        #[arg(long, default_value_t = 1_000_000)]
        samples: u64,
        /// Planar maps: samples of the tip orientation φ per elbow branch.
        #[arg(long, default_value_t = 720)]
        phi_samples: usize,
        /// Seed of the quasi-random sequence.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Voxel maps: refine each voxel's best sample by SQP ascent of M3 within the voxel, then spread optima to neighbours.
        #[arg(long)]
        polish: bool,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
    },
    /// RROKM along a scenario's path (§3.2.2): trajectory.csv, summary.json, plots.
    Rrokm {
        /// Built-in scenario name or a scenario TOML file.
        #[arg(long)]
        scenario: String,
        /// Objective: m1, m2, m3 or m4 (default: the scenario's).
        #[arg(long)]
        objective: Option<String>,
        /// Number of samples (default: the scenario's).
        #[arg(long)]
        samples: Option<usize>,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
    },
    /// RRODM (§4.2): the optimal-control TPBVP by multiple shooting; trajectory.csv, summary.json, plots.
    Rrodm {
        /// Built-in scenario name (planar-rrodm, rediestro-rrodm) or a scenario TOML file.
        #[arg(long)]
        scenario: String,
        /// Multiplies the scenario's Q (0: the thesis's run without DCI).
        #[arg(long, allow_hyphen_values = true)]
        q_scale: Option<f64>,
        /// Number of shooting nodes (default: the scenario's, 31).
        #[arg(long)]
        samples: Option<usize>,
        /// Seed Newton with GPU rollouts (screened candidate motions) before the kinematic guess.
        #[arg(long)]
        gpu_seeds: bool,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
    },
    /// A chapter-2 local method along a scenario's path.
    Local {
        /// Built-in scenario name or a scenario TOML file.
        #[arg(long)]
        scenario: String,
        /// pinv, wpinv, gp, deb, dls, nakamura, kelmar or chan (default: the scenario's [local]).
        #[arg(long)]
        method: Option<String>,
        /// Number of samples (default: the scenario's).
        #[arg(long)]
        samples: Option<usize>,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
    },
    /// Weight-space exploration: RRODM over a grid of weight multipliers, the Pareto front of
    /// tracking, torque and conditioning.
    Sweep {
        /// An RRODM scenario (planar-rrodm, rediestro-rrodm or a file).
        #[arg(long)]
        scenario: String,
        /// Dimensions `key=lo:hi:count` (log-spaced) or `key=v1,v2,…` separated by `;`, key q, r,
        /// s, w1, w2 or one diagonal entry such as r[3]; multipliers of the scenario's weights.
        #[arg(long)]
        grid: String,
        /// Continue a killed sweep in the same folder.
        #[arg(long)]
        resume: bool,
        /// Solve only shard i of N (i/N, 0-based); join the shards with `dexplore merge`.
        #[arg(long, default_value = "0/1")]
        shard: String,
        /// Where a point's default solve fails, Newton from GPU rollouts (before continuation from a neighbour).
        #[arg(long)]
        gpu_seeds: bool,
        /// Solve every point from its seeds, without continuation from neighbours.
        #[arg(long)]
        no_continuation: bool,
        /// Check the scenario, grid and shard, print how many points each shard owns, and exit
        /// without solving or writing anything (what tools/slurm/submit runs before queueing).
        #[arg(long)]
        check: bool,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder (not needed with --check).
        #[arg(long, required_unless_present = "check")]
        out: Option<PathBuf>,
    },
    /// Joins the shard folders of a sweep into one.
    Merge {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
        /// The shard folders.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// The benefit of GPU seeds for RRODM on a fixed, seeded set of REDIESTRO problems.
    SeedingStudy {
        /// Number of problems.
        #[arg(long, default_value_t = 50)]
        problems: usize,
        /// Seed of the problem set.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[command(flatten)]
        batch: BatchArgs,
        /// Output folder.
        #[arg(long, default_value = "studies/seeding")]
        out: PathBuf,
        /// Replace an earlier output of this command in --out (never anything else).
        #[arg(long)]
        force: bool,
    },
    /// Configurations per second of the full measure set on every backend.
    Bench {
        /// Print the table as JSON.
        #[arg(long)]
        json: bool,
        /// Configurations per batch.
        #[arg(long, default_value_t = 1 << 17)]
        configs: usize,
        /// Minimum seconds per measurement.
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
    /// Run every built-in experiment and write results and REPORT.md.
    Reproduce {
        /// Output folder (an earlier reproduce output there is replaced by a full run; anything else is refused).
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Batch backend for the maps: auto, gpu or cpu.
        #[arg(long, default_value = "auto")]
        backend: String,
        /// Run only these experiments (comma-separated names; for development). The folder then
        /// holds those alone, so an earlier output is replaced only with --force.
        #[arg(long, value_delimiter = ',')]
        only: Option<Vec<String>>,
        /// With --only: replace an earlier reproduce output in --out.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Args)]
struct RobotArgs {
    /// Built-in name (see `dexplore robots`) or a file: `.toml` DH table or `.urdf`.
    #[arg(long)]
    robot: String,
    /// URDF only: the link whose origin is the operation point (default: the last link).
    #[arg(long)]
    tip: Option<String>,
    /// Override the task: planar, position or pose.
    #[arg(long)]
    task: Option<String>,
}

/// The output folder of a command: `--out`, `--force`, and the input files given on the command
/// line (a built-in name is no file), which the output may not replace.
fn output(out: &std::path::Path, force: bool, inputs: &[&str]) -> dexplore::report::Output {
    let inputs = inputs.iter().map(PathBuf::from).filter(|p| p.exists()).collect();
    dexplore::report::Output { path: out.to_path_buf(), replace: force, inputs }
}

impl RobotArgs {
    fn load(&self) -> Result<dexplore::Robot> {
        let task = self.task.as_deref().map(Task::parse).transpose()?;
        Ok(load(&self.robot, &LoadOptions { tip: self.tip.clone(), task })?)
    }
}

#[derive(Args)]
struct BatchArgs {
    /// Batch backend: auto (hardware GPU, else CPU), gpu (any adapter, lavapipe included) or cpu.
    #[arg(long, default_value = "auto")]
    backend: String,
    /// GPU precision: f32 or f64 (needs SHADER_F64).
    #[arg(long, default_value = "f32")]
    precision: String,
}

impl BatchArgs {
    /// The evaluator a scenario's start needs (said on stderr where it screens the start).
    fn for_scenario(&self, s: &dexplore::scenario::Scenario) -> Result<Box<dyn dexplore::batch::Evaluator>> {
        let (e, why) = dexplore::commands::start_evaluator(s, self.backend()?, self.precision()?)?;
        if let Some(why) = why {
            eprintln!("batch backend: {} ({why})", e.describe());
        }
        Ok(e)
    }

    fn backend(&self) -> Result<dexplore::batch::Backend> {
        Ok(dexplore::batch::Backend::parse(&self.backend)?)
    }

    fn precision(&self) -> Result<dexplore::batch::Precision> {
        Ok(dexplore::batch::Precision::parse(&self.precision)?)
    }

    fn evaluator(&self) -> Result<Box<dyn dexplore::batch::Evaluator>> {
        let (e, why) = dexplore::batch::evaluator(self.backend()?, self.precision()?)?;
        eprintln!("batch backend: {} ({why})", e.describe());
        Ok(e)
    }

    /// The rollout scorer for `--backend`, said on stderr.
    fn scorer(&self) -> Result<Box<dyn dexplore::batch::rollout::RolloutScorer>> {
        let (scorer, why) = dexplore::batch::rollout_scorer(self.backend()?)?;
        eprintln!("rollouts: {why}");
        Ok(scorer)
    }
}

#[derive(Args)]
struct JointArgs {
    /// Joint values in degrees (prismatic joints in m), comma-separated.
    #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,…", conflicts_with = "q_rad")]
    q_deg: Option<String>,
    /// Joint values in radians (prismatic joints in m), comma-separated.
    #[arg(long, allow_hyphen_values = true, value_name = "Q1,Q2,…")]
    q_rad: Option<String>,
}

impl JointArgs {
    /// The joint vector in SI units, or an error naming what is wrong.
    fn values(&self, robot: &dexplore::Robot) -> Result<Vec<f64>> {
        use dexplore::input::{AngleUnit, joint_values};
        Ok(match (&self.q_deg, &self.q_rad) {
            (Some(t), None) => joint_values(robot, t, "--q-deg", AngleUnit::Degrees)?,
            (None, Some(t)) => joint_values(robot, t, "--q-rad", AngleUnit::Radians)?,
            _ => bail!("give the joint values with --q-deg or --q-rad"),
        })
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Robots => print!("{}", dexplore::commands::robots_table()),
        Command::Measures { robot, q, qdot_rad } => {
            let robot = robot.load()?;
            let qv = q.values(&robot)?;
            let qd = qdot_rad.map(|t| dexplore::input::parse_numbers(&t, "--qdot-rad")).transpose()?;
            let report = dexplore::commands::measures(&robot, &qv, qd.as_deref())?;
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Command::Map { robot, measure, cell, samples, phi_samples, seed, polish, batch, out, force } => {
            let output = output(&out, force, &[&robot.robot]);
            let robot = robot.load()?;
            let cfg = dexplore::commands::MapConfig {
                measure: dexplore::explore::map::MapMeasure::parse(&measure)?,
                cell,
                phi_samples,
                samples,
                seed,
                polish,
            };
            cfg.check(&robot)?;
            let ev = batch.evaluator()?;
            let s = dexplore::commands::map(&robot, ev.as_ref(), &cfg, &output)?;
            eprintln!(
                "{} map of {}: {} cells from {} configurations in {:.1} s → {}",
                s.kind,
                s.robot,
                s.cells,
                s.configurations,
                s.seconds,
                out.display()
            );
        }
        Command::Rrokm { scenario, objective, samples, batch, out, force } => {
            let output = output(&out, force, &[&scenario]);
            let mut s = dexplore::scenario::load_scenario(&scenario)?;
            if let Some(k) = samples {
                s = s.with_samples(k)?;
            }
            let objective = objective.as_deref().map(dexplore::measures::Measure::parse).transpose()?;
            let ev = batch.for_scenario(&s)?;
            let summary = dexplore::commands::rrokm_command(&s, objective, ev.as_ref(), &output)?;
            eprintln!(
                "rrokm {}: {} samples in {:.1} ms ({} SQP iterations), max constraint error {:.1e} m → {}",
                s.name,
                summary.samples,
                summary.seconds * 1e3,
                summary.iterations_total,
                summary.constraint_max,
                out.display()
            );
        }
        Command::Rrodm { scenario, q_scale, samples, gpu_seeds, batch, out, force } => {
            let output = output(&out, force, &[&scenario]);
            let mut s = dexplore::scenario::load_scenario(&scenario)?;
            if let Some(k) = samples {
                s = s.with_samples(k)?;
            }
            dexplore::commands::rrodm_options(&s, q_scale)?;
            let ev = batch.for_scenario(&s)?;
            let scorer = if gpu_seeds { Some(batch.scorer()?) } else { None };
            let r = dexplore::commands::rrodm_command(&s, q_scale, ev.as_ref(), scorer.as_deref(), &output)?;
            eprintln!(
                "rrodm {}: {} Newton iterations (continuation: {}), residual {:.1e}, P = {:.4} in {:.2} s wall (all attempts) → {}",
                s.name,
                r.run.total_iterations,
                !r.run.continuation.is_empty(),
                r.run.solution.report.residuals.last().copied().unwrap_or(f64::NAN),
                r.metrics.objective,
                r.seconds_total,
                out.display()
            );
        }
        Command::Local { scenario, method, samples, batch, out, force } => {
            let output = output(&out, force, &[&scenario]);
            let mut s = dexplore::scenario::load_scenario(&scenario)?;
            if let Some(k) = samples {
                s = s.with_samples(k)?;
            }
            let opts = dexplore::commands::local_options(&s, method.as_deref())?;
            let ev = batch.for_scenario(&s)?;
            let summary = dexplore::commands::local_command(&s, &opts, ev.as_ref(), &output)?;
            eprintln!(
                "local {} ({}): {} samples, max tracking error {:.1e} m → {}",
                s.name,
                opts.method.name(),
                summary.samples,
                summary.constraint_max,
                out.display()
            );
        }
        Command::Sweep { scenario, grid, resume, shard, gpu_seeds, no_continuation, check, batch, out } => {
            let s = dexplore::scenario::load_scenario(&scenario)?;
            let grid = dexplore::explore::sweep::Grid::parse(&grid)?;
            let (i, n) = dexplore::explore::sweep::parse_shard(&shard)?;
            let cfg = dexplore::commands::SweepConfig {
                scenario: s,
                grid,
                shard: (i, n),
                resume,
                continuation: !no_continuation,
                gpu_seeds,
            };
            if check {
                let plan = dexplore::commands::check_sweep(&cfg)?;
                let owned: Vec<String> = plan.owned.iter().map(|k| k.to_string()).collect();
                println!(
                    "sweep {}: {} points in {} shard(s) owning {} points",
                    cfg.scenario.name,
                    cfg.grid.len(),
                    n,
                    owned.join(", ")
                );
                return Ok(());
            }
            let out = out.ok_or_else(|| anyhow::anyhow!("--out: needed unless --check"))?;
            let scorer = if gpu_seeds { Some(batch.scorer()?) } else { None };
            let summary = dexplore::commands::sweep(&cfg, scorer.as_deref(), &out)?;
            eprintln!(
                "sweep: {} points, {} converged, {} on the front, {:.2} points/s → {}",
                summary.points,
                summary.converged,
                summary.front,
                summary.points_per_second,
                out.display()
            );
        }
        Command::Merge { out, force, shards } => {
            let summary = dexplore::commands::merge(&output(&out, force, &[]), &shards)?;
            eprintln!(
                "merged {} shards: {} points, {} on the front → {}",
                shards.len(),
                summary.points,
                summary.front,
                out.display()
            );
        }
        Command::SeedingStudy { problems, seed, batch, out, force } => {
            let scorer = batch.scorer()?;
            let s = dexplore::commands::seeding_study(problems, seed, scorer.as_ref(), &output(&out, force, &[]))?;
            println!("{}", serde_json::to_string_pretty(&s)?);
        }
        Command::Bench { json, configs, seconds } => {
            let rows = dexplore::commands::bench(configs, seconds)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", dexplore::commands::bench_table(&rows));
            }
        }
        Command::Reproduce { out, backend, only, force } => {
            // A full run regenerates its folder: an earlier reproduce output there is replaced
            // (anything else is refused). A partial one (--only) would leave only its own
            // experiments, so it replaces one only with --force.
            let output = dexplore::report::Output { path: out, replace: only.is_none() || force, inputs: Vec::new() };
            let dir = dexplore::commands::reproduce(
                &output,
                dexplore::batch::Backend::parse(&backend)?,
                only.as_deref(),
                &|m| eprintln!("{m}"),
            )?;
            eprintln!("results in {}", dir.display());
        }
    }
    Ok(())
}

/// Vulkan's loader (lavapipe included) prints "error: XDG_RUNTIME_DIR is invalid or not set" on
/// every run where that variable names no folder, which reads like a failure of a run that
/// succeeded: give it a private folder (0700, per user) before any thread starts.
fn quiet_vulkan_loader() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
        return;
    }
    let uid = std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("dexplore-runtime-{uid}"));
    if std::fs::create_dir_all(&dir).is_ok()
        && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
    {
        // SAFETY: called first thing in main, before any other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

fn main() -> ExitCode {
    dexplore::allocator::keep_freed_memory();
    quiet_vulkan_loader();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's message without the usage block.
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("error: bad arguments").trim_start_matches("error: ");
            eprintln!("error: {first} (see --help)");
            return ExitCode::from(2);
        }
    };
    dexplore::report::remove_staging_on_signal();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
