//! Seeing the swarm: what a recording's frames ([`swarmbridge_sim::recording`], the one source of
//! truth of what a frame holds) look like, for Foxglove and on paper.
//!
//! - [`scene`]: a frame resolved into what is drawn, in metres: every UAV's position, setpoint,
//!   target point and the position projection of its invariant set `E_c` inflated by the body
//!   radius; the radio edges and the T1–T2 path; the targets and their waypoints. Both outputs
//!   draw this, so they show the same thing.
//! - [`tally`]: what a frame adds to its episode: coverage so far, interventions, return, and the
//!   filter blocks it reveals.
//! - [`messages`]: the channel set and its messages (Foxglove's well-known schemas, plus one JSON
//!   channel of scalars), a pure function of the above; time stamps are simulated time.
//! - [`Foxglove`]: the one I/O piece, a foxglove context whose channels feed an MCAP file and the
//!   live WebSocket server at once.
//! - [`svg`] and [`strip`]: a row of top-down frames of one episode, to scale (DESIGN's Fig. 3).

// Tests compare values passed through unchanged (a state's x, a target scaled once) exactly.
#![cfg_attr(test, allow(clippy::float_cmp))]

pub mod messages;
pub mod scene;
pub mod sink;
pub mod strip;
pub mod style;
pub mod svg;
pub mod tally;

pub use scene::{Snapshot, View};
pub use sink::Foxglove;
pub use strip::{Panel, StripBuilder, Wanted};
pub use tally::Tally;

/// Why a recording could not be drawn, written or served.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// The recording's UAV model cannot be designed.
    #[error(transparent)]
    Design(#[from] swarmbridge_uav::DesignError),
    /// Foxglove's SDK refused (an MCAP write, the server's bind).
    #[error(transparent)]
    Foxglove(#[from] foxglove::FoxgloveError),
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// What was asked of a recording is not in it.
    #[error("{0}")]
    Missing(String),
}
