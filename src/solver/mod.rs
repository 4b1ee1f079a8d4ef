//! Generic numerical solvers; they know nothing of robots.

pub mod sqp;

pub use sqp::{Nlp, NlpPoint, SqpOptions, SqpReport, sqp};
