//! The swarmbridge launcher as a library: the subcommands of the `swarmbridge` binary and what
//! they share, usable from end-to-end tests and other tools: the swarm supervisor ([`swarm`]),
//! running a swarm to its end and summarising it ([`runs`]), training in a run directory
//! ([`training`]), evaluating a checkpoint ([`evaluation`]), and the paper's claims ([`claims`])
//! in a grid's report ([`grid_report`]). A command uses these, never another command.

pub mod claims;
pub mod commands;
pub mod evaluation;
pub mod grid_report;
pub mod runs;
pub mod swarm;
pub mod training;

/// A refused input (flags out of range, a file that is not what it should be): one error line
/// and exit code 2, like a bad experiment file.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);
