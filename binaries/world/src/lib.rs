//! The world process of swarmbridge (DESIGN §6): it simulates every arena — the nonlinear UAV
//! dynamics under the setpoints agents report, the targets, the radio graph, the reward — and
//! audits safety independently at every integration step. It never decides a setpoint.
//!
//! [`runner`] (one arena in lockstep) and [`liveness`] (which agents it still waits for) are the
//! pure core; [`node`] wires them to Zenoh, and [`recorder`] to the recordings and the live view.

// Tests compare exactly computed values (setpoints passed through unchanged) on purpose.
#![cfg_attr(test, allow(clippy::float_cmp))]

pub mod liveness;
pub mod node;
pub mod recorder;
pub mod runner;
