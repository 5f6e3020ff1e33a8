//! The dynamic network bridging task (DESIGN §3), the domain every process shares.
//!
//! N UAVs must keep a multi-hop radio path between two moving targets T1 and T2. This crate holds
//! the task's configuration, the radio graph, the targets' motion, the reward, the action
//! encoding, the agents' observations, two reference policies (random, slot heuristic), one
//! arena's simulation state, the independent safety audit and the episode metrics.
//!
//! No I/O, no async: everything is deterministic given its seeds (ChaCha8). Task positions are
//! normalized arena units (1 unit = `arena_scale_m` metres); the UAV model and the safety filter
//! work in metres, and [`TaskConfig::to_metres`] / [`TaskConfig::to_normalized`] convert.

pub mod action;
pub mod arena;
pub mod audit;
pub mod config;
pub mod metrics;
pub mod observation;
pub mod policy;
pub mod radio;
pub mod reward;
pub mod targets;

pub use action::{ACTIONS, Action, InvalidAction};
pub use arena::{Arena, DecisionStepEnd, TaskError};
pub use audit::{AuditStep, AuditTotals, Auditor};
pub use config::{
    BandKept, ConfigError, Extent, FilterConfig, FilterFeature, IdEncoding, ObservationConfig,
    TargetFrame, TaskConfig,
};
pub use metrics::{EpisodeMetrics, EpisodeTally, MeanStd, Summary};
pub use observation::{
    LocalGraph, NeighbourView, ObservationError, ObservationInput, ObservationLayout,
};
pub use policy::{DecisionInput, Policy, RandomPolicy, SlotHeuristic};
pub use radio::RadioGraph;
pub use reward::{TeamReward, team_reward};
pub use targets::{Pick, Targets};
