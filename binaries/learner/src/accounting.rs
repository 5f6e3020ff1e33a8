//! What each agent says it sent against what arrived: nothing is dropped without being counted.

use std::collections::BTreeMap;

use swarmbridge_protocol::learning::TransitionBatch;
use swarmbridge_protocol::lock::AgentId;

/// Per-agent transition accounting: what it says it sent against what arrived.
#[derive(Debug, Default, Clone, Copy)]
struct Sender {
    /// `sent_total` before the first batch this session heard (sent while no learner listened).
    baseline: u64,
    /// The latest `sent_total`.
    latest: u64,
    received: u64,
}

/// The session's counts for the dashboard and the log.
#[derive(Debug, Default)]
pub struct Accounting {
    senders: BTreeMap<AgentId, Sender>,
    /// Received transitions the replay did not store.
    pub refused: u64,
    /// Received transitions marked as demonstrated.
    pub demonstrated: u64,
    /// Newest weights version a received transition was acted with.
    pub acting_version: u64,
}

impl Accounting {
    /// Counts a batch of transitions.
    pub fn record(&mut self, batch: &TransitionBatch) {
        let n = batch.items.len() as u64;
        let s = self.senders.entry(batch.agent).or_insert_with(|| {
            let baseline = batch.sent_total.saturating_sub(n);
            if baseline > 0 {
                tracing::warn!(
                    agent = batch.agent,
                    unheard = baseline,
                    "the first transitions heard from this agent follow others never received"
                );
            }
            Sender {
                baseline,
                ..Sender::default()
            }
        });
        s.latest = s.latest.max(batch.sent_total);
        s.received += n;
        self.demonstrated += batch.items.iter().filter(|t| t.demonstrated).count() as u64;
        if let Some(v) = batch.items.iter().map(|t| t.weights_version).max() {
            self.acting_version = self.acting_version.max(v);
        }
    }
    /// Transitions the agents say they sent this session.
    pub fn sent(&self) -> u64 {
        self.senders.values().map(|s| s.latest - s.baseline).sum()
    }
    /// Transitions received this session.
    pub fn received(&self) -> u64 {
        self.senders.values().map(|s| s.received).sum()
    }
    /// Sent but not received.
    pub fn dropped(&self) -> u64 {
        self.sent().saturating_sub(self.received())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_protocol::learning::Transition;

    fn batch(agent: AgentId, sent_total: u64, items: usize) -> TransitionBatch {
        let t = Transition {
            arena: 0,
            episode: 0,
            decision_step: 0,
            nodes: Vec::new(),
            edges: Vec::new(),
            mask: 0,
            action: 0,
            reward: 0.0,
            last: false,
            weights_version: 3,
            demonstrated: true,
        };
        TransitionBatch {
            agent,
            sent_total,
            items: vec![t; items],
        }
    }

    #[test]
    fn what_was_sent_before_the_learner_listened_is_not_counted_as_dropped() {
        let mut a = Accounting::default();
        a.record(&batch(0, 10, 2));
        a.record(&batch(1, 2, 2));
        // Agent 0's first 8 went out before this session; then 3 of its next 5 are lost.
        a.record(&batch(0, 15, 2));
        assert_eq!((a.sent(), a.received(), a.dropped()), (9, 6, 3));
        assert_eq!((a.demonstrated, a.acting_version), (6, 3));
    }
}
