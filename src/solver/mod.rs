//! Generic numerical solvers; they know nothing of robots.

pub mod banded;
pub mod ode;
pub mod shooting;
pub mod sqp;

pub use ode::{Rhs, Segment, rk4};
pub use shooting::{Boundary, Damping, ShootingOptions, ShootingReport, ShootingSolution, shoot};
pub use sqp::{Nlp, NlpPoint, SqpOptions, SqpReport, sqp};
