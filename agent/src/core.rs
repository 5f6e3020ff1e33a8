//! One agent's work in one arena: the pure core of the agent process, with no Zenoh in it.
//!
//! It turns the world's events and its neighbours' messages into replies and peer messages:
//! at a decision step it tells its neighbours its status, waits for theirs (bounded), builds its
//! one-hop observation and asks for an action; during flight it proposes the safe-tracking step
//! and, with the filter on, runs Algorithm 1 under the neighbour lock before committing.
//!
//! The action itself comes from outside ([`ArenaAgent::decision`], then [`ArenaAgent::act`]), so
//! that the process can choose the actions of every arena that is ready in one batch: one
//! forward pass of the Q-network costs about the same for one graph as for sixty-four.

use std::collections::BTreeMap;

use nalgebra::Vector2;
use swarmbridge_lock::{AbortReason, LockAgent, LockConfig, Output};
use swarmbridge_protocol::learning::Transition;
use swarmbridge_protocol::lock::{AgentId, Setpoint};
use swarmbridge_protocol::swarm::{
    ArenaEvent, ArenaId, ArenaReply, EventKind, PeerBody, PeerItem, Wake,
};
use swarmbridge_safety::{Claim, Decision, SetGeometry, decide, tracking};
use swarmbridge_task::action::Action;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::observation::{
    LocalGraph, NeighbourView, ObservationInput, ObservationLayout,
};
use swarmbridge_task::policy::DecisionInput;
use swarmbridge_uav::state::{State, horizontal};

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

/// A neighbour's status for one decision step.
#[derive(Debug, Clone, Copy)]
struct Status {
    episode: u32,
    decision_step: u32,
    position: Setpoint,
    last_action: Action,
    triggered: bool,
}

#[derive(Debug)]
struct PendingDecide {
    seq: u32,
    deadline_us: u64,
}

/// A decision whose reward is not known yet: it arrives with the next decision step's event.
#[derive(Debug)]
struct Acted {
    episode: u32,
    decision_step: u32,
    graph: LocalGraph,
    action: Action,
    weights_version: u64,
    demonstrated: bool,
}

#[derive(Debug)]
struct PendingTrack {
    seq: u32,
    proposed: Vector2<f64>,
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
    neighbours: Vec<AgentId>,
    last_action: Action,
    /// Neighbours that blocked this agent in the decision step in progress / the last one.
    blocked_by: u64,
    blocked_by_last: u64,
    triggered: bool,
    triggered_last: bool,
    statuses: BTreeMap<AgentId, Status>,
    /// Peers liveliness says are gone: no grant can come from them, so an attempt that needs one
    /// is not even started (it could only time out).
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

    fn on_decide(&mut self, shared: &Shared, now_us: u64, event: &ArenaEvent, out: &mut Outbox) {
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
        for &n in &self.neighbours {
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
        self.statuses
            .retain(|_, s| (s.episode, s.decision_step) >= (self.episode, self.decision_step));
        self.decide = Some(PendingDecide {
            seq: event.seq,
            deadline_us: now_us + shared.status_wait_us,
        });
        self.try_complete_decide(shared, now_us);
    }

    /// The last decision's reward arrived: hand it to the learner with its observation. Only a
    /// decision followed by the very next step of its episode (or by the episode's end) makes a
    /// transition; after a gap (the world released this agent meanwhile) the reward is another
    /// step's, so the decision is discarded.
    fn close_transition(&mut self, event: &ArenaEvent, out: &mut Outbox) {
        let Some(acted) = self.acted.take() else {
            return;
        };
        let next_step =
            event.episode == acted.episode && event.decision_step == acted.decision_step + 1;
        let ended = event.episode_ended && event.episode == acted.episode + 1;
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
            episode: acted.episode,
            decision_step: acted.decision_step,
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

    fn try_complete_decide(&mut self, shared: &Shared, now_us: u64) {
        let Some(pending) = &self.decide else { return };
        let current = (self.episode, self.decision_step);
        let heard = |n: &AgentId| {
            self.statuses
                .get(n)
                .is_some_and(|s| (s.episode, s.decision_step) == current)
        };
        let lost = |n: &AgentId| self.lost & (1 << n) != 0;
        if now_us < pending.deadline_us && !self.neighbours.iter().all(|n| heard(n) || lost(n)) {
            return;
        }
        let seq = pending.seq;
        self.decide = None;
        let task = &shared.task;
        let views: Vec<NeighbourView> = self
            .neighbours
            .iter()
            .filter(|n| heard(n))
            .filter_map(|n| self.statuses.get(n).map(|s| (*n, s)))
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
                episode: self.episode,
                decision_step: self.decision_step,
                graph: self.graph.clone(),
                action,
                weights_version,
                demonstrated,
            });
        }
        self.weights_version = weights_version;
        self.last_action = action;
        self.target_point = task.to_metres(action.target_point(setpoint_n, task.action_delta));
        let wake = if (self.target_point - self.setpoint).norm() > tracking::AT_TARGET_M {
            Wake::InnerSet
        } else {
            Wake::NextDecision
        };
        out.world
            .push(self.reply(seq, wake, action.index() as u8, false));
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

    fn on_track(&mut self, shared: &Shared, now_us: u64, seq: u32, out: &mut Outbox) {
        let action = self.last_action.index() as u8;
        let Some(proposed) =
            tracking::propose(&shared.sets, &self.state, self.setpoint, self.target_point)
        else {
            let wake = if (self.target_point - self.setpoint).norm() > tracking::AT_TARGET_M {
                Wake::InnerSet
            } else {
                Wake::NextDecision
            };
            out.world.push(self.reply(seq, wake, action, false));
            return;
        };
        if !shared.task.filter.enabled {
            self.setpoint = proposed;
            out.world
                .push(self.reply(seq, Wake::InnerSet, action, false));
            return;
        }
        if self.neighbours.iter().any(|&n| self.lost & (1 << n) != 0) {
            // Fail-safe: no commit without every grant. Wait for the neighbourhood to change.
            out.world
                .push(self.reply(seq, Wake::NeighbourChange, action, false));
            return;
        }
        match self
            .lock
            .begin(now_us, arr(proposed), self.neighbours.iter().copied())
        {
            Ok(outputs) => {
                self.track = Some(PendingTrack { seq, proposed });
                self.carry_out(shared, now_us, outputs, out);
            }
            // Frozen by a grant, or yielding to an older attempt: try again at the next step.
            Err(_) => out
                .world
                .push(self.reply(seq, Wake::InnerSet, action, false)),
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
                self.statuses.insert(
                    from,
                    Status {
                        episode,
                        decision_step,
                        position,
                        last_action,
                        triggered,
                    },
                );
                self.try_complete_decide(shared, now_us);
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

    fn carry_out(&mut self, shared: &Shared, now_us: u64, outputs: Vec<Output>, out: &mut Outbox) {
        let mut queue = std::collections::VecDeque::from(outputs);
        while let Some(output) = queue.pop_front() {
            match output {
                Output::Send { to, message } => {
                    out.peer(to, self.arena, self.episode, PeerBody::Lock(message));
                }
                Output::Check { grants, .. } => {
                    let commit = self.check(shared, &grants);
                    queue.extend(self.lock.resolve(now_us, commit));
                }
                Output::Committed { setpoint, .. } => {
                    self.setpoint = vec2(setpoint);
                    self.finish_track(Wake::InnerSet, false, out);
                }
                Output::Aborted { reason, .. } => {
                    let blocked = reason == AbortReason::Blocked;
                    let wake = if blocked {
                        Wake::NeighbourChange
                    } else {
                        Wake::InnerSet
                    };
                    self.finish_track(wake, blocked, out);
                }
            }
        }
    }

    /// Algorithm 1 on the frozen grants, with every pending setpoint this agent knows of; records
    /// every neighbour that blocked.
    fn check(&mut self, shared: &Shared, grants: &[(AgentId, Setpoint)]) -> bool {
        let Some(track) = &self.track else {
            return false;
        };
        let known: BTreeMap<AgentId, Vector2<f64>> = self
            .lock
            .claims()
            .filter_map(|(id, c)| c.pending.map(|p| (id, vec2(p))))
            .collect();
        let claims: Vec<(AgentId, Claim)> = grants
            .iter()
            .map(|&(id, sp)| {
                (
                    id,
                    Claim {
                        setpoint: vec2(sp),
                        pending: known.get(&id).copied(),
                    },
                )
            })
            .collect();
        match decide(
            &shared.sets,
            track.proposed,
            claims.iter().map(|(id, c)| (*id, c)),
        ) {
            Decision::Commit => true,
            Decision::Blocked(by) => {
                for id in by {
                    self.blocked_by |= 1 << id;
                }
                self.triggered = true;
                false
            }
        }
    }

    fn finish_track(&mut self, wake: Wake, blocked: bool, out: &mut Outbox) {
        // An attempt that outlived its Track event (real time: a Decide came meanwhile) still
        // reports its setpoint: the world must fly the UAV where the neighbours were told it is.
        // A seq of 0 answers no event (event seqs start at 1), so only the setpoint is applied.
        let seq = self.track.take().map_or(0, |t| t.seq);
        out.world
            .push(self.reply(seq, wake, self.last_action.index() as u8, blocked));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_lock::LockConfig;
    use swarmbridge_protocol::lock::LockMessage;
    use swarmbridge_safety::PairTest;
    use swarmbridge_task::policy::{Policy, SlotHeuristic};
    use swarmbridge_uav::{Design, ModelConfig};

    fn shared(id: AgentId) -> Shared {
        let task = TaskConfig::default();
        let design = Design::new(ModelConfig::default()).unwrap();
        Shared {
            id,
            sets: SetGeometry::new(&design, PairTest::Projected, task.setpoint_z()),
            layout: ObservationLayout::new(&task),
            lock: LockConfig {
                grant_validity_us: 1000,
                freeze_lease_us: 2000,
            },
            status_wait_us: 1000,
            record_transitions: true,
            task,
        }
    }

    /// Completes a waiting decision the way the process does, with the slot heuristic.
    fn act_slot(a: &mut ArenaAgent, sh: &Shared, out: &mut Outbox) {
        if let Some(input) = a.decision(sh) {
            let action = SlotHeuristic.act(&input);
            a.act(sh, action, 0, false, out);
        }
    }

    fn event(
        kind: EventKind,
        seq: u32,
        setpoint: Setpoint,
        neighbours: Vec<AgentId>,
    ) -> ArenaEvent {
        let mut state = [0.0; 12];
        state[1] = setpoint[0];
        state[3] = setpoint[1];
        state[5] = -10.0;
        ArenaEvent {
            arena: 0,
            seq,
            kind,
            episode: 0,
            decision_step: if kind == EventKind::Decide { 0 } else { 1 },
            state,
            setpoint,
            neighbours,
            targets: [[0.0, 0.0], [12.0, 0.0]],
            reward: 0.0,
            episode_ended: false,
        }
    }

    #[test]
    fn a_lone_agent_decides_at_once_and_commits_its_step() {
        let sh = shared(0);
        let mut a = ArenaAgent::new(&sh, 0);
        let mut out = Outbox::default();
        a.on_event(
            &sh,
            0,
            &event(EventKind::Decide, 1, [2.0, 2.0], vec![]),
            &mut out,
        );
        act_slot(&mut a, &sh, &mut out);
        assert_eq!(out.world.len(), 1, "no neighbour to wait for");
        let decided = out.world.pop().unwrap();
        assert_eq!(decided.seq, 1);
        if decided.wake == Wake::NextDecision {
            return; // The slot heuristic chose to stay: nothing to track.
        }
        a.on_event(
            &sh,
            10,
            &event(EventKind::Track, 2, [2.0, 2.0], vec![]),
            &mut out,
        );
        let tracked = out.world.pop().unwrap();
        assert_eq!(
            (tracked.seq, tracked.wake, tracked.blocked),
            (2, Wake::InnerSet, false)
        );
        assert_ne!(tracked.setpoint, [2.0, 2.0], "the step was committed");
        assert!(out.peers.is_empty());
    }

    #[test]
    fn a_decision_waits_for_the_neighbours_status_but_not_forever() {
        let sh = shared(0);
        let mut a = ArenaAgent::new(&sh, 0);
        let mut out = Outbox::default();
        a.on_event(
            &sh,
            0,
            &event(EventKind::Decide, 1, [2.0, 2.0], vec![1]),
            &mut out,
        );
        assert!(out.world.is_empty(), "waits for agent 1's status");
        assert!(
            matches!(out.peers[&1][0].body, PeerBody::Status { .. }),
            "and sends its own"
        );
        a.tick(&sh, 500, &mut out);
        assert!(a.decision(&sh).is_none());
        a.tick(&sh, 1000, &mut out);
        act_slot(&mut a, &sh, &mut out);
        assert_eq!(
            out.world.len(),
            1,
            "decides without it once the wait is over"
        );
    }

    fn track_with_one_neighbour(neighbour_at: Setpoint, item_episode: u32) -> Outbox {
        let sh = shared(0);
        let mut a = ArenaAgent::new(&sh, 0);
        let mut out = Outbox::default();
        // A target point 1 m east, set through a decision with the neighbour's status in hand.
        a.on_event(
            &sh,
            0,
            &event(EventKind::Decide, 1, [0.0, 0.0], vec![1]),
            &mut out,
        );
        a.tick(&sh, 2000, &mut out);
        act_slot(&mut a, &sh, &mut out);
        a.target_point = Vector2::new(1.0, 0.0);
        out = Outbox::default();
        a.on_event(
            &sh,
            10,
            &event(EventKind::Track, 2, [0.0, 0.0], vec![1]),
            &mut out,
        );
        let request = out.peers.remove(&1).unwrap().remove(0);
        let PeerBody::Lock(LockMessage::Request { attempt, .. }) = request.body else {
            panic!("{request:?}")
        };
        let grant = PeerItem {
            arena: 0,
            episode: item_episode,
            body: PeerBody::Lock(LockMessage::Grant {
                attempt,
                setpoint: neighbour_at,
            }),
        };
        a.on_peer(&sh, 20, 1, &grant, &mut out);
        out
    }

    #[test]
    fn a_close_neighbour_blocks_the_step_and_is_recorded() {
        let mut out = track_with_one_neighbour([1.1, 0.0], 0);
        let reply = out.world.pop().unwrap();
        assert_eq!(
            (reply.wake, reply.blocked, reply.setpoint),
            (Wake::NeighbourChange, true, [0.0, 0.0])
        );
        let outcome = &out.peers[&1][0].body;
        assert!(
            matches!(
                outcome,
                PeerBody::Lock(LockMessage::Outcome {
                    committed: false,
                    ..
                })
            ),
            "{outcome:?}"
        );
    }

    #[test]
    fn a_distant_neighbour_lets_the_step_commit() {
        let mut out = track_with_one_neighbour([6.0, 0.0], 0);
        let reply = out.world.pop().unwrap();
        assert!(!reply.blocked);
        assert!(reply.setpoint[0] > 0.1);
    }

    #[test]
    fn each_decision_becomes_a_transition_when_its_reward_arrives() {
        let sh = shared(0);
        let mut a = ArenaAgent::new(&sh, 0);
        let mut out = Outbox::default();
        let mut decide = |step: u32, episode: u32, ended: bool, reward: f64| {
            let mut e = event(EventKind::Decide, step + 1, [2.0, 2.0], vec![]);
            (e.decision_step, e.episode, e.episode_ended, e.reward) =
                (step, episode, ended, reward);
            a.on_event(&sh, 0, &e, &mut out);
            act_slot(&mut a, &sh, &mut out);
            out.transitions.len()
        };
        assert_eq!(decide(0, 0, false, 0.0), 0, "no reward yet");
        decide(1, 0, false, 0.5);
        decide(2, 0, false, 100.0);
        // The world ended episode 0 after step 2 and starts episode 1.
        decide(0, 1, true, -1.0);
        // A gap: step 5 of episode 1 follows step 0; its reward is not step 0's.
        decide(5, 1, false, 7.0);
        let got: Vec<_> = out
            .transitions
            .iter()
            .map(|t| (t.episode, t.decision_step, t.reward, t.last))
            .collect();
        assert_eq!(
            got,
            [(0, 0, 0.5, false), (0, 1, 100.0, false), (0, 2, -1.0, true)]
        );
        let t = &out.transitions[0];
        assert_eq!(
            t.nodes.len(),
            sh.layout.max_nodes() * sh.layout.node_features()
        );
        assert_eq!(t.mask & 0b11, 0b11, "itself, and T1 2.8 m away");
    }

    #[test]
    fn lock_messages_of_another_episode_are_dropped() {
        let out = track_with_one_neighbour([6.0, 0.0], 7);
        assert!(
            out.world.is_empty(),
            "the stale grant did not complete the attempt"
        );
    }
}
