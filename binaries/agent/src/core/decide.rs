//! The decision step: statuses exchanged with the neighbours, the one-hop observation, the action.

use swarmbridge_lock::LockAgent;
use swarmbridge_protocol::lock::{AgentId, Setpoint};
use swarmbridge_protocol::swarm::{ArenaEvent, PeerBody};
use swarmbridge_task::action::Action;
use swarmbridge_task::observation::{NeighbourView, ObservationInput};
use swarmbridge_task::policy::DecisionInput;
use swarmbridge_uav::state::horizontal;

use super::transition::Acted;
use super::{ArenaAgent, Outbox, Shared, Step, arr, vec2};

/// A neighbour's status for one decision step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Status {
    pub(super) step: Step,
    pub(super) position: Setpoint,
    pub(super) last_action: Action,
    pub(super) triggered: bool,
}

#[derive(Debug)]
pub(super) struct PendingDecide {
    pub(super) seq: u32,
    pub(super) deadline_us: u64,
}

impl ArenaAgent {
    pub(super) fn on_decide(
        &mut self,
        shared: &Shared,
        now_us: u64,
        event: &ArenaEvent,
        out: &mut Outbox,
    ) {
        self.close_transition(event, out);
        if event.episode != self.episode || event.episode_ended || event.decision_step == 0 {
            self.start_episode(shared, event);
        } else {
            self.blocked_by_last = self.blocked_by;
            self.triggered_last = self.triggered;
        }
        self.blocked_by = 0;
        self.triggered = false;
        self.decision_step = event.decision_step;
        // A track attempt cannot span a decision step: the world has moved on; nor can a decision.
        self.track = None;
        self.awaiting_action = None;
        let position = horizontal(&self.state);
        let neighbours: Vec<AgentId> = self.neighbour_ids().collect();
        for n in neighbours {
            out.peer(
                n,
                self.arena,
                self.episode,
                PeerBody::Status {
                    episode: self.episode,
                    decision_step: self.decision_step,
                    position: arr(position),
                    setpoint: arr(self.setpoint),
                    last_action: self.last_action.index() as u8,
                    triggered: self.triggered_last,
                },
            );
        }
        let current = self.step();
        self.statuses.retain(|_, s| s.step >= current);
        self.decide = Some(PendingDecide {
            seq: event.seq,
            deadline_us: now_us + shared.status_wait_us,
        });
        self.try_complete_decide(shared, now_us);
    }

    fn start_episode(&mut self, shared: &Shared, event: &ArenaEvent) {
        self.episode = event.episode;
        self.setpoint = vec2(event.setpoint);
        self.target_point = self.setpoint;
        self.last_action = Action::STAY;
        self.blocked_by_last = 0;
        self.triggered_last = false;
        // A fresh lock per episode: no grant or freeze survives a reset of the arena.
        self.lock = LockAgent::new(shared.id, shared.lock, event.setpoint)
            .unwrap_or_else(|_| unreachable!("lock config validated by the experiment"));
    }

    /// A neighbour's status arrived.
    pub(super) fn on_status(
        &mut self,
        shared: &Shared,
        now_us: u64,
        from: AgentId,
        status: Status,
    ) {
        self.statuses.insert(from, status);
        self.try_complete_decide(shared, now_us);
    }

    pub(super) fn try_complete_decide(&mut self, shared: &Shared, now_us: u64) {
        let Some(pending) = &self.decide else { return };
        let current = self.step();
        let heard = |n: &AgentId| self.statuses.get(n).is_some_and(|s| s.step == current);
        let lost = |n: &AgentId| self.lost & (1 << n) != 0;
        if now_us < pending.deadline_us && !self.neighbour_ids().all(|n| heard(&n) || lost(&n)) {
            return;
        }
        let seq = pending.seq;
        self.decide = None;
        let task = &shared.task;
        let views: Vec<NeighbourView> = self
            .neighbour_ids()
            .filter(|n| heard(n))
            .filter_map(|n| self.statuses.get(&n).map(|s| (n, s)))
            .map(|(n, s)| NeighbourView {
                id: usize::from(n),
                position: task.to_normalized(vec2(s.position)),
                last_action: s.last_action,
                blocked_me: self.blocked_by_last & (1 << n) != 0,
                triggered: s.triggered,
            })
            .collect();
        let targets = self.targets.map(|t| task.to_normalized(vec2(t)));
        let input = ObservationInput {
            agent: usize::from(shared.id),
            position: task.to_normalized(horizontal(&self.state)),
            last_action: self.last_action,
            triggered: self.triggered_last,
            neighbours: &views,
            targets,
        };
        if let Err(error) = shared.layout.fill(&input, &mut self.graph) {
            tracing::warn!(arena = self.arena, %error, "observation refused; acting on padding");
        }
        self.awaiting_action = Some(seq);
    }

    /// What the policy needs to choose this arena's action, when a decision waits for one.
    pub fn decision<'a>(&'a self, shared: &Shared) -> Option<DecisionInput<'a>> {
        self.awaiting_action?;
        let task = &shared.task;
        Some(DecisionInput {
            agent: usize::from(shared.id),
            agents: task.agents,
            setpoint: task.to_normalized(self.setpoint),
            action_delta: task.action_delta,
            targets: self.targets.map(|t| task.to_normalized(vec2(t))),
            observation: &self.graph,
        })
    }

    /// Completes the waiting decision with `action`, chosen by a policy acting with weights
    /// `weights_version` (0 for a non-learned policy), `demonstrated` if it was a demonstrator's.
    /// Does nothing if no decision waits.
    pub fn act(
        &mut self,
        shared: &Shared,
        action: Action,
        weights_version: u64,
        demonstrated: bool,
        out: &mut Outbox,
    ) {
        let Some(seq) = self.awaiting_action.take() else {
            return;
        };
        let task = &shared.task;
        let setpoint_n = task.to_normalized(self.setpoint);
        if shared.record_transitions {
            self.acted = Some(Acted {
                step: self.step(),
                graph: self.graph.clone(),
                action,
                weights_version,
                demonstrated,
            });
        }
        self.weights_version = weights_version;
        self.last_action = action;
        self.target_point = task.to_metres(action.target_point(setpoint_n, task.action_delta));
        out.world
            .push(self.reply(seq, self.tracking_wake(), action.index() as u8, false));
    }
}
