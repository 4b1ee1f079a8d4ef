//! Generic numerical solvers; they know nothing of robots.

pub mod banded;
pub mod ode;
pub mod shooting;
pub mod sqp;

pub use ode::{Rhs, Segment, rk4};
pub use shooting::{
    Boundary, Certificate, Damping, ShootingOptions, ShootingReport, ShootingSolution, conjugate_point_test,
    refine_chord, shoot,
};
pub use sqp::{Nlp, NlpPoint, SqpOptions, SqpReport, sqp};
