//! One agent's work in one arena: the pure core of the agent process, with no Zenoh in it.
//!
//! It turns the world's events and its neighbours' messages into replies and peer messages, in
//! three concerns:
//! - [`decide`]: at a decision step it tells its neighbours its status, waits for theirs
//!   (bounded), builds its one-hop observation and asks for an action;
//! - [`track`]: during flight it proposes the safe-tracking step and, with the filter on, runs
//!   Algorithm 1 under the neighbour lock before committing;
//! - [`transition`]: in training, each decision becomes a transition for the learner once its
//!   reward arrives.
//!
//! The action itself comes from outside ([`ArenaAgent::decision`], then [`ArenaAgent::act`]), so
//! that the process can choose the actions of every arena that is ready in one batch: one
//! forward pass of the Q-network costs about the same for one graph as for sixty-four.

mod decide;
#[cfg(test)]
mod tests;
mod track;
mod transition;

use std::collections::BTreeMap;

use nalgebra::Vector2;
use swarmbridge_lock::{LockAgent, LockConfig};
use swarmbridge_protocol::learning::Transition;
use swarmbridge_protocol::lock::{AgentId, Setpoint};
use swarmbridge_protocol::swarm::{
    ArenaEvent, ArenaId, ArenaReply, EventKind, Neighbour, PeerBody, PeerItem, Wake,
};
use swarmbridge_safety::{SetGeometry, tracking};
use swarmbridge_task::action::Action;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::observation::{LocalGraph, ObservationLayout};
use swarmbridge_uav::state::State;

use self::decide::{PendingDecide, Status};
use self::track::PendingTrack;
use self::transition::Acted;

/// What an agent sends after handling something: peer items per neighbour and replies to the world.
#[derive(Debug, Default)]
pub struct Outbox {
    /// Peer items, by receiving neighbour.
    pub peers: BTreeMap<AgentId, Vec<PeerItem>>,
    /// Replies to the world.
    pub world: Vec<ArenaReply>,
    /// Transitions for the learner (only when [`Shared::record_transitions`]).
    pub transitions: Vec<Transition>,
}

impl Outbox {
    fn peer(&mut self, to: AgentId, arena: ArenaId, episode: u32, body: PeerBody) {
        self.peers.entry(to).or_default().push(PeerItem {
            arena,
            episode,
            body,
        });
    }

    /// Nothing to send.
    pub fn is_empty(&self) -> bool {
        self.peers.is_empty() && self.world.is_empty() && self.transitions.is_empty()
    }
}

/// Everything an agent's arenas share: the task, the sets and the observation layout.
pub struct Shared {
    /// This agent's id.
    pub id: AgentId,
    /// The task.
    pub task: TaskConfig,
    /// The filter's sets.
    pub sets: SetGeometry,
    /// The observation layout.
    pub layout: ObservationLayout,
    /// The lock's leases.
    pub lock: LockConfig,
    /// How long to wait for neighbours' statuses at a decision step, µs.
    pub status_wait_us: u64,
    /// Send every decision step to the learner as a [`Transition`] (training).
    pub record_transitions: bool,
}

/// A decision step of an arena: its episode, and its number within the episode. Ordered as
/// they come.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Step {
    episode: u32,
    decision_step: u32,
}

/// One agent in one arena.
pub struct ArenaAgent {
    arena: ArenaId,
    lock: LockAgent,
    episode: u32,
    decision_step: u32,
    state: State,
    setpoint: Vector2<f64>,
    target_point: Vector2<f64>,
    targets: [Setpoint; 2],
    /// The neighbours of the last event, with the setpoints the world flies their UAVs to.
    neighbours: Vec<Neighbour>,
    last_action: Action,
    /// Neighbours that blocked this agent in the decision step in progress / the last one.
    blocked_by: u64,
    blocked_by_last: u64,
    triggered: bool,
    triggered_last: bool,
    statuses: BTreeMap<AgentId, Status>,
    /// Peers liveliness says are gone, until heard from again: no grant can come from them, so
    /// an attempt goes on without those it may bypass (`swarmbridge_lock::may_bypass`) and is
    /// not even started while it needs another's (it could only time out).
    lost: u64,
    decide: Option<PendingDecide>,
    /// The observation is built and the decision waits for its action.
    awaiting_action: Option<u32>,
    track: Option<PendingTrack>,
    graph: LocalGraph,
    acted: Option<Acted>,
    weights_version: u64,
}

fn vec2(s: Setpoint) -> Vector2<f64> {
    Vector2::new(s[0], s[1])
}
fn arr(v: Vector2<f64>) -> Setpoint {
    [v.x, v.y]
}

impl ArenaAgent {
    /// An agent for arena `arena`.
    pub fn new(shared: &Shared, arena: ArenaId) -> Self {
        let lock = LockAgent::new(shared.id, shared.lock, [0.0, 0.0])
            .unwrap_or_else(|_| unreachable!("lock config validated by the experiment"));
        Self {
            arena,
            lock,
            episode: 0,
            decision_step: 0,
            state: State::zeros(),
            setpoint: Vector2::zeros(),
            target_point: Vector2::zeros(),
            targets: [[0.0; 2]; 2],
            neighbours: Vec::new(),
            last_action: Action::STAY,
            blocked_by: 0,
            blocked_by_last: 0,
            triggered: false,
            triggered_last: false,
            statuses: BTreeMap::new(),
            lost: 0,
            decide: None,
            awaiting_action: None,
            track: None,
            graph: shared.layout.empty(),
            acted: None,
            weights_version: 0,
        }
    }

    /// The arena this agent serves.
    pub fn arena(&self) -> ArenaId {
        self.arena
    }

    /// The decision step in progress.
    pub fn decision_step(&self) -> u32 {
        self.decision_step
    }

    /// The arena's current episode.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// The decision step in progress, with its episode.
    fn step(&self) -> Step {
        Step {
            episode: self.episode,
            decision_step: self.decision_step,
        }
    }

    /// The ids of the neighbours of the last event.
    fn neighbour_ids(&self) -> impl Iterator<Item = AgentId> + '_ {
        self.neighbours.iter().map(|n| n.id)
    }

    /// The setpoint the world flies neighbour `id`'s UAV to, as of the last event.
    fn applied_setpoint(&self, id: AgentId) -> Option<Setpoint> {
        self.neighbours
            .iter()
            .find(|n| n.id == id)
            .map(|n| n.setpoint)
    }

    /// The earliest time at which [`Self::tick`] has something to do, µs.
    pub fn next_deadline(&self) -> Option<u64> {
        let decide = self.decide.as_ref().map(|d| d.deadline_us);
        match (decide, self.lock.next_deadline()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Handles an event from the world.
    pub fn on_event(&mut self, shared: &Shared, now_us: u64, event: &ArenaEvent, out: &mut Outbox) {
        self.state = State::from_column_slice(&event.state);
        self.neighbours.clone_from(&event.neighbours);
        self.targets = event.targets;
        match event.kind {
            EventKind::Decide => self.on_decide(shared, now_us, event, out),
            EventKind::Track => self.on_track(shared, now_us, event.seq, out),
        }
    }

    fn reply(&self, seq: u32, wake: Wake, action: u8, blocked: bool) -> ArenaReply {
        ArenaReply {
            arena: self.arena,
            seq,
            episode: self.episode,
            setpoint: arr(self.setpoint),
            target_point: arr(self.target_point),
            wake,
            action,
            blocked,
            weights_version: self.weights_version,
        }
    }

    /// How to be woken after a decision or a step: when the state is back in `E_s` while the
    /// target point is still ahead, else not before the next decision.
    fn tracking_wake(&self) -> Wake {
        if tracking::at_target(self.setpoint, self.target_point) {
            Wake::NextDecision
        } else {
            Wake::InnerSet
        }
    }

    /// Handles one item from neighbour `from`.
    pub fn on_peer(
        &mut self,
        shared: &Shared,
        now_us: u64,
        from: AgentId,
        item: &PeerItem,
        out: &mut Outbox,
    ) {
        match item.body {
            // Another episode's lock traffic speaks of setpoints of an arena since reset.
            PeerBody::Lock(_) if item.episode != self.episode => {}
            PeerBody::Lock(message) => {
                // Heard from, so not lost, whatever liveliness said.
                self.neighbour_present(from);
                let outputs = self.lock.handle(now_us, from, message);
                self.carry_out(shared, now_us, outputs, out);
            }
            PeerBody::Status {
                episode,
                decision_step,
                position,
                last_action,
                triggered,
                ..
            } => {
                let last_action =
                    Action::from_index(usize::from(last_action)).unwrap_or(Action::STAY);
                let status = Status {
                    step: Step {
                        episode,
                        decision_step,
                    },
                    position,
                    last_action,
                    triggered,
                };
                self.on_status(shared, now_us, from, status);
            }
        }
    }

    /// Handles the passing of time: lock leases and the status wait.
    pub fn tick(&mut self, shared: &Shared, now_us: u64, out: &mut Outbox) {
        let outputs = self.lock.tick(now_us);
        self.carry_out(shared, now_us, outputs, out);
        self.try_complete_decide(shared, now_us);
    }

    /// Neighbour `id` vanished (liveliness).
    pub fn neighbour_lost(&mut self, shared: &Shared, now_us: u64, id: AgentId, out: &mut Outbox) {
        self.lost |= 1 << id;
        let outputs = self.lock.neighbour_lost(now_us, id);
        self.carry_out(shared, now_us, outputs, out);
    }

    /// Neighbour `id` is present (again).
    pub fn neighbour_present(&mut self, id: AgentId) {
        self.lost &= !(1 << id);
    }
}
