//! Lost neighbours: which ones an agent may move without, and what it checks instead.

use swarmbridge_protocol::lock::AgentId;
use thiserror::Error;

use crate::LockAgent;

/// Whether agent `me` may move without the grant of neighbour `lost`, which liveliness reports
/// gone, by checking its proposal against its claim on `lost` (the old and any pending setpoint)
/// as a fixed obstacle instead (DESIGN §9, "Lost neighbour").
///
/// Only the lower id bypasses: ids are a total order that both sides agree on without a message.
/// Why that is safe, whether `lost` crashed, is cut off, or liveliness is wrong and it is alive:
/// `lost` never bypasses `me`, so every move of `lost` is a commit on `me`'s grant. `me` grants
/// only while it has no live attempt (it aborts a younger one first), its claim on `lost` then
/// holds both the setpoint `lost` is at and the one it proposed until the outcome is heard, and
/// a freeze lapses only once the attempt it backs can no longer commit. So the claim covers
/// wherever `lost` is or can get to while `me` checks and commits, and whatever `lost` does next
/// is checked against `me`'s new setpoint, which its next grant carries.
///
/// Letting both sides bypass is unsafe: on the two sides of a partition, each told that the other
/// is gone, each checks against the other's old setpoint and both may move into the space between.
/// The lock's exhaustive checker finds that run, and none with this rule.
pub fn may_bypass(me: AgentId, lost: AgentId) -> bool {
    me < lost
}

/// The neighbours of the next attempt: whom it requests, and which lost ones it checks as fixed
/// obstacles instead.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Neighbourhood {
    /// To pass to [`LockAgent::begin`].
    pub requested: Vec<AgentId>,
    /// Lost neighbours bypassed: Algorithm 1 checks the proposal against every setpoint of their
    /// claims ([`LockAgent::claim`], read when it runs) as well as against the grants.
    pub bypassed: Vec<AgentId>,
}

/// A lost neighbour that cannot be bypassed: no attempt can commit without its grant, so the agent
/// waits until it is heard from again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[error("neighbour {id} is lost and may not be bypassed")]
pub struct MustWait {
    /// The first such neighbour.
    pub id: AgentId,
}

impl<S: Copy> LockAgent<S> {
    /// Splits `neighbours` for the next attempt: those not `lost` are requested; a lost one is
    /// bypassed if `rule(self.id(), it)` allows it and this agent holds a claim on it (it has heard
    /// from it); any other lost neighbour means waiting.
    ///
    /// `rule` is [`may_bypass`] in a real driver, or `|_, _| false` for the strict rule (wait while
    /// any neighbour is lost); it is a parameter so that the exhaustive checker can also run an
    /// unsafe rule and show that it is caught.
    pub fn neighbourhood(
        &self,
        neighbours: impl IntoIterator<Item = AgentId>,
        lost: impl Fn(AgentId) -> bool,
        rule: impl Fn(AgentId, AgentId) -> bool,
    ) -> Result<Neighbourhood, MustWait> {
        let mut hood = Neighbourhood::default();
        for id in neighbours.into_iter().filter(|&n| n != self.id()) {
            if !lost(id) {
                hood.requested.push(id);
            } else if rule(self.id(), id) && self.claim(id).is_some() {
                hood.bypassed.push(id);
            } else {
                return Err(MustWait { id });
            }
        }
        Ok(hood)
    }
}
