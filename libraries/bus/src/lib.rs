//! The Zenoh shell shared by every swarmbridge process.
//!
//! - [`BusConfig`] ([`config`]): how a process joins the swarm (peer or client mode, endpoints,
//!   transport lease, multicast scouting), from the command-line flags of [`BusArgs`]
//!   ([`args`]), so the same binaries run on one machine or on several hosts;
//! - [`Bus`] ([`bus`]): typed `put` and `subscribe` over the [`swarmbridge_protocol`] codec. A
//!   message that fails to decode is counted, logged with the key it came on (keys name their
//!   sender) and dropped — never a panic, never a silent loss;
//! - [`liveliness`] tokens and watchers, the crash detector of the lock protocol;
//! - [`serve`] ([`process`]): the life of a process around its session, and how a world's or an
//!   agent's runtimes are sized ([`swarm_process_env`]);
//! - [`init_logging`] ([`logging`]).

pub mod args;
pub mod bus;
pub mod config;
pub mod error;
pub mod liveliness;
pub mod logging;
pub mod process;

pub use args::BusArgs;
pub use bus::{Bus, CountSnapshot, Counters, Inbox, KEPT_PUBLISHERS};
pub use config::{Autoconnect, BusConfig, Mode};
pub use error::BusError;
pub use liveliness::Liveliness;
pub use logging::init_logging;
pub use process::{
    JoinError, ProcessArgs, SWARM_ZENOH_RUNTIME, ZENOH_RUNTIME_ENV, free_loopback_port,
    free_loopback_udp_port, serve, swarm_process_env,
};
