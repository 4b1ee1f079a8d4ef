//! Redundancy resolution along a path: the chapter-2 local methods, RROKM and RRODM.

pub mod direct;
pub mod local;
pub mod rrodm;
pub mod rrokm;
pub mod task;
