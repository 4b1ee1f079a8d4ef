//! Exploration built on the batch evaluator and its rollout scorer: workspace dexterity maps,
//! seeding, weight sweeps.

pub mod map;
pub mod seed;
pub mod sweep;
