//! What one run of the swarm is, read by every process alike: the experiment file
//! ([`Experiment`]: the task, the policy, how the run is driven, the lock's leases), the learning
//! configuration with every schedule that follows from it, and the layout of a training's run
//! directory ([`RunDir`]).
//!
//! Pure configuration and arithmetic: it reads and writes TOML files, nothing else.

pub mod curriculum;
pub mod demonstrations;
pub mod experiment;
pub mod learning;
pub mod run_dir;
pub mod schedule;
mod seed;

pub use curriculum::{Curriculum, CurriculumConfig, CurriculumError, CurriculumState};
pub use demonstrations::Demonstrations;
pub use experiment::{
    Clock, Experiment, ExperimentError, LockTimes, PolicyKind, RunConfig, SESSION_EPISODES,
};
pub use learning::{LearningConfig, Mixing, OutOfRange, TimeLimit};
pub use run_dir::RunDir;
