#![doc = include_str!("../README.md")]

pub mod batch;
pub mod commands;
pub mod dynamics;
pub mod error;
pub mod explore;
pub mod kinematics;
pub mod linalg;
pub mod measures;
pub mod report;
pub mod robot;
pub mod spatial;
pub mod util;

pub use error::{Error, Result};
pub use robot::Robot;
