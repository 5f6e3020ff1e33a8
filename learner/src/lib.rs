//! The learner process of swarmbridge (DESIGN §6, §7): it gathers every agent's transitions over
//! Zenoh, trains the shared Q-network by independent Q-learning (double DQN, n-step returns,
//! target network) on sequences replayed with burn-in, pushes the weights back, and checkpoints.
//!
//! [`replay`], [`schedule`] and [`streams`] are pure; [`node`] wires them and the Q-network to Zenoh and the
//! run directory.

pub mod batch;
pub mod node;
pub mod replay;
pub mod schedule;
pub mod streams;
