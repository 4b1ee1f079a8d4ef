//! The jobs behind the command-line verbs; `main.rs` only turns flags into their arguments.

mod bench;
mod map;
mod measures;
mod motion;
mod reproduce;
mod rrodm;
mod study;
mod sweep;

pub use bench::{BenchRow, bench, bench_table, cpu_peak, flops_per_config, gpu_flops_per_config};
pub use map::{HomeVoxel, ISOTROPIC_COND_J, MapConfig, MapDetails, MapSummary, Polish, VoxelBest, map, write_map};
pub use measures::{MeasureBatch, MeasureMatrices, MeasuresReport, measures, measures_batch};
pub use motion::{
    Motion, MotionRows, MotionSummary, local_command, local_options, motion_rows, rrokm_command, run_local, run_rrokm,
    start_configuration, start_evaluator, write_motion,
};
pub use reproduce::{Experiment, reproduce};
pub use rrodm::{
    Attempt, GridSummary, Refinement, RrodmResult, RrodmSummary, Step, continue_from, describe_certificate,
    rrodm_command, rrodm_options, solve_rrodm, solve_rrodm_with, write_rrodm,
};
pub use study::{SeedingSummary, StudyOutcome, StudyProblem, seeding_study, study_problems};
pub use sweep::{
    FRONT, SweepConfig, SweepIdentity, SweepPlan, SweepPoint, SweepSummary, check_sweep, merge, read_points, sweep,
};

use crate::robot::{Robot, builtin, builtin_names};

/// The table printed by `dexplore robots`: name, n, m, task, L.
pub fn robots_table() -> String {
    let mut s = String::from("name        n  m  task      characteristic length\n");
    for name in builtin_names() {
        let r: Robot = builtin(name).expect("built-in");
        s += &format!(
            "{:<10} {:>2} {:>2}  {:<8}  {}\n",
            r.name,
            r.dof(),
            r.task_dim(),
            r.task.name(),
            r.characteristic_length.map_or("-".into(), |l| format!("{l} m"))
        );
    }
    s
}
