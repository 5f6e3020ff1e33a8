//! Training: each decision becomes a transition for the learner once its reward arrives.

use swarmbridge_protocol::learning::Transition;
use swarmbridge_protocol::swarm::ArenaEvent;
use swarmbridge_task::action::Action;
use swarmbridge_task::observation::LocalGraph;

use super::{ArenaAgent, Outbox, Step};

/// A decision whose reward is not known yet: it arrives with the next decision step's event.
#[derive(Debug)]
pub(super) struct Acted {
    pub(super) step: Step,
    pub(super) graph: LocalGraph,
    pub(super) action: Action,
    pub(super) weights_version: u64,
    pub(super) demonstrated: bool,
}

impl ArenaAgent {
    /// The last decision's reward arrived: hand it to the learner with its observation. Only a
    /// decision followed by the very next step of its episode (or by the episode's end) makes a
    /// transition; after a gap (the world released this agent meanwhile) the reward is another
    /// step's, so the decision is discarded.
    pub(super) fn close_transition(&mut self, event: &ArenaEvent, out: &mut Outbox) {
        let Some(acted) = self.acted.take() else {
            return;
        };
        let next_step = event.episode == acted.step.episode
            && event.decision_step == acted.step.decision_step + 1;
        let ended = event.episode_ended && event.episode == acted.step.episode + 1;
        if !(next_step || ended) {
            tracing::debug!(
                arena = self.arena,
                "decision without its reward; not a transition"
            );
            return;
        }
        let mask = acted
            .graph
            .mask()
            .iter()
            .enumerate()
            .fold(0u64, |m, (k, &on)| m | (u64::from(on) << k));
        out.transitions.push(Transition {
            arena: self.arena,
            episode: acted.step.episode,
            decision_step: acted.step.decision_step,
            nodes: acted.graph.nodes().to_vec(),
            edges: acted.graph.edges().to_vec(),
            mask,
            action: acted.action.index() as u8,
            reward: event.reward as f32,
            last: ended,
            weights_version: acted.weights_version,
            demonstrated: acted.demonstrated,
        });
    }
}
