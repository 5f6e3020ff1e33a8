//! The shared Q-network (DESIGN §7) and its double-DQN loss, on libtorch through tch.
//!
//! Every agent runs the same network on its own one-hop [`LocalGraph`]: a node encoder, two
//! GATv2-style attention layers with edge features over the star of the agent and what it hears,
//! an LSTM over the agent's own history, and a dueling head over the [`ACTIONS`] actions.
//!
//! Two callers drive it, and they must agree to the last bit of float error:
//! - the agent process calls [`QNet::act`] once per decision step for all its arenas, keeping a
//!   [`RecurrentState`] per arena as plain data;
//! - the learner replays stored sequences through [`QNet::forward`] and trains with a
//!   [`Trainer`] ([`double_dqn_loss`] over burn-in + train + n-step windows, or [`qmix_loss`]
//!   with a [`Mixer`] of the agents' values that only the learner has).
//!
//! Padding slots of an observation never influence the output: their contents are zeroed on
//! entry and the attention never reaches them. Weights cross processes as bytes in tch's
//! VarStore stream format ([`QNet::to_bytes`]), and loading refuses anything that is not exactly
//! this network's set of tensors.
//!
//! [`LocalGraph`]: swarmbridge_task::LocalGraph

mod adam;
pub mod checkpoint;
mod config;
mod error;
mod gat;
mod graph;
mod init;
mod loss;
mod mixer;
mod net;
mod trainer;
mod weights;

pub use adam::Adam;
pub use config::{ConfigError, QNetConfig, RecurrentState};
pub use error::QNetError;
pub use graph::GraphBatch;
pub use loss::{DqnParams, SequenceBatch, double_dqn_loss, qmix_loss};
pub use mixer::{Mixer, MixerConfig, joint_state};
pub use net::{QNet, greedy};
pub use trainer::{GRAD_CLIP_NORM, TrainStats, Trainer};

/// Actions per agent: the task's 3×3 velocity commands.
pub const ACTIONS: usize = swarmbridge_task::ACTIONS;
