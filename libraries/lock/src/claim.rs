//! An agent's conservative view of where a neighbour may be.

use swarmbridge_protocol::lock::Setpoint;

/// What an agent knows a neighbour may occupy (DESIGN §5): its setpoint and, while the outcome of
/// an attempt the agent granted is unknown, the setpoint that attempt proposed as well.
///
/// The safety crate has the same shape over `nalgebra` vectors; the agent maps one to the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Claim<S = Setpoint> {
    /// The neighbour's setpoint as last heard.
    pub setpoint: S,
    /// A setpoint the neighbour proposed in an attempt this agent granted, whose outcome it has
    /// not heard: the neighbour may be at either.
    pub pending: Option<S>,
}

impl<S: Copy> Claim<S> {
    /// A neighbour known to be at `setpoint`, with nothing pending.
    pub fn settled(setpoint: S) -> Self {
        Self {
            setpoint,
            pending: None,
        }
    }

    /// Every setpoint the neighbour may be at.
    pub fn setpoints(&self) -> impl Iterator<Item = S> + use<S> {
        std::iter::once(self.setpoint).chain(self.pending)
    }
}
