//! Helpers shared by the integration tests: robots, random states, finite differences.
#![allow(dead_code)]

use dexplore::Robot;
use dexplore::robot::{LoadOptions, load, planar3, rediestro};
use dexplore::util::SplitMix64;

pub mod gpu;
use std::path::PathBuf;

/// Path of a fixture in tests/data.
pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

/// The random 7-joint URDF arm (revolute, continuous, prismatic, a fixed link mid-chain) whose
/// reference values Pinocchio computed (tools/pinocchio_reference.py).
pub fn random_arm() -> Robot {
    load(data("random_arm.urdf").to_str().unwrap(), &LoadOptions { tip: Some("tool".into()), task: None }).unwrap()
}

/// The robots every identity is tested on.
pub fn robots() -> Vec<Robot> {
    vec![planar3(), rediestro(), random_arm()]
}

/// A random state: q uniform in the joint ranges, q̇ and q̈ standard normal.
pub fn random_state(robot: &Robot, rng: &mut SplitMix64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = robot.joint_ranges().iter().map(|[lo, hi]| rng.range(*lo, *hi)).collect();
    let qd = (0..robot.dof()).map(|_| rng.normal()).collect();
    let qdd = (0..robot.dof()).map(|_| rng.normal()).collect();
    (q, qd, qdd)
}

/// `x + h·e_k`.
pub fn bump(x: &[f64], k: usize, h: f64) -> Vec<f64> {
    let mut y = x.to_vec();
    y[k] += h;
    y
}

/// `x + h·d`.
pub fn along(x: &[f64], d: &[f64], h: f64) -> Vec<f64> {
    x.iter().zip(d).map(|(a, b)| a + h * b).collect()
}

/// Largest absolute entry of a slice.
pub fn amax(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().fold(0.0, |m: f64, x| m.max(x.abs()))
}
