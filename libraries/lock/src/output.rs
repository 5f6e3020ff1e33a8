//! What the lock asks its driver to do, and why an attempt ended or could not start.

use swarmbridge_protocol::lock::{AgentId, AttemptId, LockMessage, Setpoint};
use thiserror::Error;

/// One thing the driver must do after a call into [`crate::LockAgent`], in order.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Output<S = Setpoint> {
    /// Send `message` to neighbour `to`.
    Send {
        /// The receiving neighbour.
        to: AgentId,
        /// The message.
        message: LockMessage<S>,
    },
    /// Every neighbour granted: run Algorithm 1 on the proposed setpoint against these setpoints
    /// (frozen while the grants are valid), then call [`crate::LockAgent::resolve`].
    Check {
        /// The attempt to resolve.
        attempt: AttemptId,
        /// Each requested neighbour with the setpoint it granted, by id.
        grants: Vec<(AgentId, S)>,
    },
    /// The attempt committed: the agent's setpoint is now `setpoint`.
    Committed {
        /// The attempt.
        attempt: AttemptId,
        /// The new setpoint.
        setpoint: S,
    },
    /// The attempt ended without changing the setpoint.
    Aborted {
        /// The attempt.
        attempt: AttemptId,
        /// Why.
        reason: AbortReason,
    },
}

/// Why an attempt ended without a commit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AbortReason {
    /// A neighbour mid-attempt with an older priority refused; retry once its attempt is over
    /// ([`crate::LockAgent::may_begin`] says when).
    Denied {
        /// The neighbour that refused.
        by: AgentId,
    },
    /// An older attempt of a neighbour asked this agent for a grant: the younger attempt gives way
    /// so that the older can proceed (no wait-for cycle can form).
    Preempted {
        /// The neighbour whose attempt won.
        by: AgentId,
    },
    /// The grants' validity ran out before the attempt could commit.
    Timeout,
    /// A neighbour whose grant was still missing vanished (liveliness).
    NeighbourLost {
        /// The vanished neighbour.
        id: AgentId,
    },
    /// Algorithm 1 said no (the driver resolved with `commit = false`).
    Blocked,
}

/// Why [`crate::LockAgent::begin`] started no attempt; nothing was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Error)]
pub enum BeginError {
    /// An attempt is still live (if its validity has passed, call `tick` first).
    #[error("an attempt is still live")]
    AttemptLive,
    /// This agent has granted a lock that is still live, so its setpoint is frozen.
    #[error("the setpoint is frozen by a granted lock")]
    Frozen,
    /// A neighbour denied the last attempt for its own older one, which is not over yet.
    #[error("yielding to the older attempt of agent {to}")]
    Yielding {
        /// The neighbour yielded to.
        to: AgentId,
    },
    /// The attempt counter is exhausted; make a new `LockAgent` (e.g. per episode).
    #[error("attempt counter exhausted")]
    AttemptsExhausted,
}
