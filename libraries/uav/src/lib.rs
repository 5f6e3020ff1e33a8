//! The UAV model of swarmbridge (DESIGN.md §4): a 12-state nonlinear quadrotor, its hover
//! linearization, an LQR tracking controller, the Lyapunov matrix that defines the invariant sets
//! `E_c ⊃ E_s`, and the closed-loop RK4 integrator the world simulates with.
//!
//! Everything here is pure computation: no I/O beyond reading a model file.

// Tests compare exactly computed values (parsed literals, clamped steps) on purpose.
#![cfg_attr(test, allow(clippy::float_cmp))]

mod config;
mod design;
mod dynamics;
mod error;
pub mod linalg;
pub mod state;

pub use config::{ControllerConfig, ModelConfig};
pub use design::{Design, ProjectionEllipse, RICCATI_RESIDUAL_BOUND};
pub use dynamics::Airframe;
pub use error::DesignError;
