//! The dynamic network bridging task (DESIGN §3): the pure core shared by the world process, the
//! agent process and the in-process reference runner.
//!
//! N UAVs must keep a multi-hop radio path between two moving targets T1 and T2. This crate holds
//! the task's configuration, the radio graph, the targets' motion, the reward, the action
//! encoding, the agents' observations, two reference policies, one arena's simulation state, the
//! independent safety audit, the episode metrics, and a reference runner that applies
//! Algorithm 1 directly.
//!
//! No I/O of its own (it parses TOML text, and reads and writes recordings on the caller's
//! readers and writers), no async: everything is deterministic given its seeds
//! (ChaCha8). Task positions are normalized arena units (1 unit = `arena_scale_m` metres); the
//! UAV model and the safety filter work in metres, and [`TaskConfig::to_metres`] /
//! [`TaskConfig::to_normalized`] convert.

pub mod action;
pub mod arena;
pub mod audit;
pub mod config;
pub mod experiment;
pub mod learning;
pub mod local;
pub mod metrics;
pub mod observation;
pub mod policy;
pub mod radio;
pub mod recording;
pub mod reward;
pub mod targets;

pub use action::{ACTIONS, Action, InvalidAction};
pub use arena::{Arena, DecisionStepEnd, TaskError};
pub use audit::{AuditStep, AuditTotals, Auditor};
pub use config::{
    BandKept, ConfigError, FilterConfig, FilterFeature, IdEncoding, ObservationConfig, TargetFrame,
    TaskConfig,
};
pub use learning::{LearningConfig, Mixing, TimeLimit};
pub use local::{LocalRunner, StepReport};
pub use metrics::{EpisodeMetrics, EpisodeTally, MeanStd, Summary};
pub use observation::{
    LocalGraph, NeighbourView, ObservationError, ObservationInput, ObservationLayout,
};
pub use policy::{DecisionInput, Policy, RandomPolicy, SlotHeuristic};
pub use radio::RadioGraph;
pub use recording::{
    EpisodeAudit, Frame, Header, RecordEvery, RecordingError, RecordingReader, RecordingWriter,
    StepEnd, reaudit,
};
pub use reward::{TeamReward, team_reward};
pub use targets::{Pick, Targets};
