//! The neighbour lock of DESIGN §5 (Assumption 3, peer to peer) as a sans-IO state machine.
//!
//! Before an agent changes its setpoint it runs Algorithm 1 against its one-hop neighbours'
//! setpoints, and those must not change meanwhile. [`LockAgent`] is one agent's side of the
//! protocol that guarantees it: request a grant from every neighbour, check, commit or abort,
//! release. It does no IO and reads no clock: the driver passes in messages, liveliness reports
//! and the time, and carries out the [`Output`]s (sends, and `Check` / `Committed` / `Aborted`
//! events). The wire messages are [`swarmbridge_protocol::lock`]. The protocol, its timing
//! assumptions and why it is safe are in this crate's README.
//!
//! The machine is generic over the setpoint type so that its exhaustive interleaving tests run it
//! on integer toy geometries; agents use the default, [`Setpoint`].

mod agent;
mod attempt;
mod claim;
mod config;
mod lost;
mod output;
mod peers;

pub use agent::LockAgent;
pub use claim::Claim;
pub use config::{ConfigError, LockConfig};
pub use lost::{MustWait, Neighbourhood, may_bypass};
pub use output::{AbortReason, BeginError, Output};
pub use swarmbridge_protocol::lock::{AgentId, AttemptId, LockMessage, Priority, Setpoint};
