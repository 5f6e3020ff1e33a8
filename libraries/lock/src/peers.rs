//! The granter's side: what this agent knows of each neighbour, and the freezes it holds for them.

use std::collections::BTreeMap;

use swarmbridge_protocol::lock::{AgentId, AttemptId};

use crate::Claim;

/// What this agent knows of one neighbour.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Peer<S> {
    claim: Claim<S>,
    /// The neighbour's newest attempt heard of, if any.
    newest: Option<Newest>,
}

/// The newest attempt heard of from a neighbour (its request or its outcome). Messages about older
/// attempts are stale: a requester has one live attempt at a time, so a newer one means every
/// older one is over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Newest {
    seq: u32,
    /// This agent granted that attempt and stays frozen until then (µs) unless its outcome
    /// arrives first.
    freeze_until: Option<u64>,
}

/// Every neighbour this agent has heard from, by id.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) struct Peers<S> {
    by_id: BTreeMap<AgentId, Peer<S>>,
}

impl<S: Copy> Peers<S> {
    pub(crate) fn new() -> Self {
        Self {
            by_id: BTreeMap::new(),
        }
    }

    /// Whether `attempt` is newer than anything heard from its agent (else stale or duplicate).
    pub(crate) fn is_new(&self, attempt: AttemptId) -> bool {
        self.newest(attempt.agent)
            .is_none_or(|n| attempt.seq > n.seq)
    }

    /// Whether anything about `attempt` or a later attempt of its agent has been heard.
    pub(crate) fn has_heard(&self, attempt: AttemptId) -> bool {
        self.newest(attempt.agent)
            .is_some_and(|n| n.seq >= attempt.seq)
    }

    /// Grants `attempt` (new, see [`Self::is_new`]): frozen until `freeze_until`, and until then the
    /// requester may be at `current` or at `proposed`.
    pub(crate) fn grant(&mut self, attempt: AttemptId, current: S, proposed: S, freeze_until: u64) {
        let claim = Claim {
            setpoint: current,
            pending: Some(proposed),
        };
        let newest = Newest {
            seq: attempt.seq,
            freeze_until: Some(freeze_until),
        };
        self.by_id.insert(
            attempt.agent,
            Peer {
                claim,
                newest: Some(newest),
            },
        );
    }

    /// Refuses `attempt` (new): without this grant it cannot commit, so its agent stays at
    /// `current`.
    pub(crate) fn deny(&mut self, attempt: AttemptId, current: S) {
        let newest = Newest {
            seq: attempt.seq,
            freeze_until: None,
        };
        self.by_id.insert(
            attempt.agent,
            Peer {
                claim: Claim::settled(current),
                newest: Some(newest),
            },
        );
    }

    /// The outcome of `attempt`: unless stale, releases its freeze (a lapsed one too) and settles
    /// the claim on the agent's `setpoint` now.
    pub(crate) fn conclude(&mut self, attempt: AttemptId, setpoint: S) {
        if self
            .newest(attempt.agent)
            .is_some_and(|n| attempt.seq < n.seq)
        {
            return;
        }
        let newest = Newest {
            seq: attempt.seq,
            freeze_until: None,
        };
        self.by_id.insert(
            attempt.agent,
            Peer {
                claim: Claim::settled(setpoint),
                newest: Some(newest),
            },
        );
    }

    /// `neighbour` granted this agent's live attempt: it is frozen at `setpoint` (and, not being
    /// mid-attempt itself, has nothing pending).
    pub(crate) fn granted_by(&mut self, neighbour: AgentId, setpoint: S) {
        let claim = Claim::settled(setpoint);
        self.by_id
            .entry(neighbour)
            .and_modify(|p| p.claim = claim)
            .or_insert(Peer {
                claim,
                newest: None,
            });
    }

    /// Lets every freeze whose lease has run out by `now_us` lapse. The claim keeps its pending
    /// setpoint: the outcome is still unknown (DESIGN §5).
    pub(crate) fn expire(&mut self, now_us: u64) {
        for newest in self.by_id.values_mut().filter_map(|p| p.newest.as_mut()) {
            if newest.freeze_until.is_some_and(|until| now_us >= until) {
                newest.freeze_until = None;
            }
        }
    }

    /// Every live freeze at `now_us`: the attempt it backs and when its lease runs out.
    pub(crate) fn freezes(&self, now_us: u64) -> impl Iterator<Item = (AttemptId, u64)> + '_ {
        self.by_id.iter().filter_map(move |(&agent, p)| {
            let newest = p.newest?;
            let until = newest.freeze_until.filter(|&until| now_us < until)?;
            Some((
                AttemptId {
                    agent,
                    seq: newest.seq,
                },
                until,
            ))
        })
    }

    /// When the next freeze lease runs out (possibly already past, if not yet expired).
    pub(crate) fn next_deadline(&self) -> Option<u64> {
        self.by_id
            .values()
            .filter_map(|p| p.newest?.freeze_until)
            .min()
    }

    /// The claim on every neighbour heard from.
    pub(crate) fn claims(&self) -> impl Iterator<Item = (AgentId, Claim<S>)> + '_ {
        self.by_id.iter().map(|(&id, p)| (id, p.claim))
    }

    /// The claim on `neighbour`, if heard from.
    pub(crate) fn claim(&self, neighbour: AgentId) -> Option<Claim<S>> {
        self.by_id.get(&neighbour).map(|p| p.claim)
    }

    fn newest(&self, agent: AgentId) -> Option<Newest> {
        self.by_id.get(&agent).and_then(|p| p.newest)
    }
}
