//! Wire messages of the neighbour lock (DESIGN §5, Assumption 3, peer to peer).
//!
//! Before an agent changes its setpoint it locks its one-hop neighbours: it sends each a
//! [`LockMessage::Request`]; each answers [`LockMessage::Grant`] (carrying its own setpoint, which
//! it then keeps frozen) or [`LockMessage::Deny`]; the requester ends every attempt with a
//! [`LockMessage::Outcome`], which is also the release. The state machine that sends and acts on
//! these is the `swarmbridge-lock` crate; this module is only the data on the wire.
//!
//! Every message has a fixed size (no collections), so a decoder can bound it before reading it.
//! A decoder must also drop a message whose setpoints are not finite
//! ([`LockMessage::setpoints_are_finite`]): a NaN compares as "far away" in a distance test and
//! would let Algorithm 1 commit against it.
//!
//! The messages are generic over the setpoint type so that the lock's exhaustive tests can run
//! the same protocol on integer toy geometries; on the wire it is always [`Setpoint`].

use serde::{Deserialize, Serialize};

/// Identifies one agent (one UAV process) of a swarm.
pub type AgentId = u16;

/// A horizontal setpoint `[x, y]`, metres, in the arena frame.
pub type Setpoint = [f64; 2];

/// One attempt by one agent to change its setpoint.
///
/// `seq` grows with every attempt the agent makes, so a receiver tells a message about a newer
/// attempt from a stale or duplicated one about an older attempt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct AttemptId {
    /// The agent that makes the attempt (the requester).
    pub agent: AgentId,
    /// The requester's attempt counter.
    pub seq: u32,
}

/// The rank of an attempt when two neighbours contend: the older attempt wins.
///
/// Ordered by `(stamp, agent)`, smaller first, and smaller is older and wins ([`Priority::beats`]).
/// `stamp` is a Lamport timestamp (larger than any stamp the agent has seen), so "older" needs no
/// synchronised clocks. A requester keeps the priority of its first attempt across retries of the
/// same pending update: it ages until nothing it contends with is older, so it cannot starve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Priority {
    /// Lamport timestamp of the pending update's first attempt.
    pub stamp: u64,
    /// The requester; breaks ties between equal stamps.
    pub agent: AgentId,
}

impl Priority {
    /// Whether an attempt of this priority wins against one of `other`: it is older.
    pub fn beats(self, other: Priority) -> bool {
        self < other
    }
}

/// A message of the neighbour lock, from the sender named by the transport.
///
/// `S` is the setpoint type; on the wire it is [`Setpoint`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LockMessage<S = Setpoint> {
    /// Requester → neighbour: "freeze your setpoint and tell me what it is; I want to move".
    Request {
        /// The attempt; its `agent` is the sender.
        attempt: AttemptId,
        /// How the attempt ranks when the neighbour is itself mid-attempt.
        priority: Priority,
        /// The requester's setpoint now.
        current: S,
        /// The setpoint the requester will move to if it commits.
        proposed: S,
    },
    /// Neighbour → requester: the lock is granted; the granter's setpoint stays `setpoint` until it
    /// hears the attempt's outcome or its freeze lease runs out.
    Grant {
        /// The attempt granted.
        attempt: AttemptId,
        /// The granter's setpoint, frozen.
        setpoint: S,
    },
    /// Neighbour → requester: the lock is refused because the neighbour's own attempt `holder`
    /// is older. The requester aborts and retries after `holder` is over.
    Deny {
        /// The attempt refused.
        attempt: AttemptId,
        /// The denier's own live attempt, which outranks `attempt`.
        holder: AttemptId,
    },
    /// Requester → every neighbour it requested: the attempt is over, the lock released.
    Outcome {
        /// The attempt that ended.
        attempt: AttemptId,
        /// Whether the requester moved to its proposed setpoint (for the receiver's bookkeeping;
        /// the lock acts on `setpoint`).
        committed: bool,
        /// The requester's setpoint now.
        setpoint: S,
    },
}

impl LockMessage<Setpoint> {
    /// Whether every setpoint the message carries is finite; a decoder drops it otherwise.
    pub fn setpoints_are_finite(&self) -> bool {
        let finite = |s: &Setpoint| s.iter().all(|v| v.is_finite());
        match self {
            Self::Request {
                current, proposed, ..
            } => finite(current) && finite(proposed),
            Self::Grant { setpoint, .. } | Self::Outcome { setpoint, .. } => finite(setpoint),
            Self::Deny { .. } => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ATTEMPT: AttemptId = AttemptId { agent: 1, seq: 7 };

    #[test]
    fn older_priority_beats_younger_and_ties_go_to_the_smaller_id() {
        let old = Priority { stamp: 3, agent: 9 };
        let young = Priority { stamp: 4, agent: 0 };
        assert!(old.beats(young));
        assert!(!young.beats(old));
        let twin = Priority { stamp: 3, agent: 2 };
        assert!(twin.beats(old));
        assert!(!old.beats(old));
    }

    #[test]
    fn non_finite_setpoints_are_detected() {
        let grant = |setpoint| LockMessage::Grant {
            attempt: ATTEMPT,
            setpoint,
        };
        assert!(grant([1.0, -2.0]).setpoints_are_finite());
        assert!(!grant([f64::NAN, 0.0]).setpoints_are_finite());
        let request = LockMessage::Request {
            attempt: ATTEMPT,
            priority: Priority { stamp: 1, agent: 1 },
            current: [0.0, 0.0],
            proposed: [0.0, f64::INFINITY],
        };
        assert!(!request.setpoints_are_finite());
        assert!(
            LockMessage::Deny {
                attempt: ATTEMPT,
                holder: ATTEMPT
            }
            .setpoints_are_finite()
        );
    }
}
