//! Generic numerical solvers; they know nothing of robots.

pub mod banded;
pub mod ode;
pub mod shooting;
pub mod sqp;
pub mod variation;

pub use ode::{Jacobian, Rhs, Segment, rk4};
pub use shooting::{
    Boundary, Damping, ShootingOptions, ShootingReport, ShootingSolution, refine_chord, scaled_residual, shoot,
};
pub use sqp::{Nlp, NlpPoint, SqpOptions, SqpReport, sqp};
pub use variation::{Certificate, CurvatureDirection, conjugate_point_test, negative_curvature};
