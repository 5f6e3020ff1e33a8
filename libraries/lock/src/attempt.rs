//! The requester's side: one live attempt and the grants it has collected.

use swarmbridge_protocol::lock::{AgentId, AttemptId, Priority};

use crate::Output;

/// A live attempt: requests sent, grants being collected or Algorithm 1 running.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct Attempt<S> {
    pub(crate) id: AttemptId,
    pub(crate) priority: Priority,
    pub(crate) proposed: S,
    /// The grants may be committed on strictly before this instant (µs): the validity is counted
    /// from when the requests were sent, which is no later than any granter's freeze began.
    pub(crate) valid_until: u64,
    /// Every neighbour requested, by id, with the setpoint it granted once it has.
    grants: Vec<(AgentId, Option<S>)>,
    /// All grants are in and the driver is running Algorithm 1.
    pub(crate) checking: bool,
}

impl<S: Copy> Attempt<S> {
    /// An attempt about to request `neighbours` (deduplicated here; the requester itself excluded
    /// by the caller).
    pub(crate) fn new(
        id: AttemptId,
        priority: Priority,
        proposed: S,
        valid_until: u64,
        mut neighbours: Vec<AgentId>,
    ) -> Self {
        neighbours.sort_unstable();
        neighbours.dedup();
        let grants = neighbours.into_iter().map(|n| (n, None)).collect();
        Self {
            id,
            priority,
            proposed,
            valid_until,
            grants,
            checking: false,
        }
    }

    /// Every neighbour requested.
    pub(crate) fn neighbours(&self) -> impl Iterator<Item = AgentId> + '_ {
        self.grants.iter().map(|&(n, _)| n)
    }

    /// Whether the attempt still waits for `neighbour`'s grant.
    pub(crate) fn awaits(&self, neighbour: AgentId) -> bool {
        self.grants
            .iter()
            .any(|&(n, g)| n == neighbour && g.is_none())
    }

    /// Records `neighbour`'s grant; false (and nothing recorded) if it was not awaited, so a
    /// duplicate or unsolicited grant changes nothing.
    pub(crate) fn record_grant(&mut self, neighbour: AgentId, setpoint: S) -> bool {
        match self
            .grants
            .iter_mut()
            .find(|(n, g)| *n == neighbour && g.is_none())
        {
            Some((_, g)) => {
                *g = Some(setpoint);
                true
            }
            None => false,
        }
    }

    /// Once every grant is in, moves to checking and returns the `Check` for the driver.
    pub(crate) fn check_if_complete(&mut self) -> Option<Output<S>> {
        let grants: Option<Vec<(AgentId, S)>> = self
            .grants
            .iter()
            .map(|&(n, g)| g.map(|g| (n, g)))
            .collect();
        let grants = grants?;
        self.checking = true;
        Some(Output::Check {
            attempt: self.id,
            grants,
        })
    }
}
