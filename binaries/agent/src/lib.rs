//! The agent process of swarmbridge (DESIGN §6): one per UAV. It chooses moves with its policy,
//! and before changing its setpoint runs the safety filter (Algorithm 1) peer to peer with its
//! one-hop neighbours under the neighbour lock. What it knows of a neighbour comes from that
//! neighbour's own messages; the world gives it only what sensors and radio would.
//!
//! [`core`] is the pure per-arena logic; [`policy`] chooses actions for a batch of arenas;
//! [`node`] wires them to Zenoh.

// Tests compare setpoints passed through unchanged exactly, on purpose.
#![cfg_attr(test, allow(clippy::float_cmp))]

pub mod core;
pub mod node;
pub mod policy;
