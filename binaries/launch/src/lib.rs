//! The swarmbridge launcher as a library: the subcommands of the `swarmbridge` binary and what
//! they share, usable from end-to-end tests and other tools: the swarm supervisor ([`swarm`]),
//! running a swarm to its end and summarising it ([`runs`]), and evaluating a checkpoint
//! ([`evaluation`]). A command uses these, never another command.

pub mod commands;
pub mod evaluation;
pub mod runs;
pub mod swarm;
