//! The learner process of swarmbridge (DESIGN §6, §7): it gathers every agent's transitions over
//! Zenoh, trains the shared Q-network by independent Q-learning (double DQN, n-step returns,
//! target network) on sequences replayed with burn-in, pushes the weights back, and checkpoints.
//!
//! [`replay`], [`accounting`], [`pacing`] and [`streams`] are pure, as are the training's
//! schedules (`swarmbridge_experiment::schedule`); [`session`] sets a training up from its
//! experiment and checkpoint; [`node`] wires them and the Q-network to Zenoh and the run
//! directory.

pub mod accounting;
pub mod batch;
pub mod node;
pub mod pacing;
pub mod replay;
pub mod session;
pub mod streams;
