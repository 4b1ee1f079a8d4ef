#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod allocator;
pub mod batch;
pub mod commands;
pub mod dynamics;
pub mod error;
pub mod explore;
pub mod input;
pub mod kinematics;
pub mod linalg;
pub mod measures;
pub mod report;
pub mod resolve;
pub mod robot;
pub mod scenario;
pub mod solver;
pub mod spatial;
pub mod trajectory;
pub mod util;

pub use error::{Error, Result};
pub use robot::Robot;
