//! Exploration built on the batch evaluator: workspace dexterity maps, seeding, weight sweeps.

pub mod map;
pub mod rollout;
pub mod seed;
pub mod sweep;
