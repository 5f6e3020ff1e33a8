//! One arena driven in lockstep: the world's pure core, with no Zenoh in it.
//!
//! The runner flies an arena's [`Episode`] (the core it shares with the in-process reference
//! runner) until some agent has something to do, then emits the events for those agents and waits
//! for their replies before simulated time goes on:
//!
//! ```text
//! Decide ──replies──▶ Fly(step k) ──wake holds for some agents──▶ Track ──replies──▶ integrate k
//!    ▲                    │ no wake: integrate k, k+1 …                                   │
//!    └── end of decision step (reward, targets move; episode end: report, reset) ◀────────┘
//! ```
//!
//! Each agent gets at most one `Track` per integration step, so an agent that was denied a lock
//! retries at the next step rather than spinning at a frozen time.
//!
//! When the agents choose with a network, the arenas of a lockstep world also keep step with
//! each other at decision steps ([`advance_lockstep`]): an arena that has ended its decision step
//! waits until every arena has, and then all of them ask for decisions together. Each agent then
//! chooses the actions of all its arenas in one forward pass; arenas left to drift apart would
//! arrive a few at a time, each costing a forward pass. The price is that every decision step
//! takes as many world–agent exchanges as its busiest arena's tracking steps. The slot heuristic
//! and the random policy decide per arena at no batch cost, so there each arena begins its next
//! decision step as soon as it has ended one, and a run takes about the average arena's
//! exchanges rather than the busiest one's at every step. Agents
//! the world has stopped hearing from (crashed, frozen) are *released*: they are no longer waited
//! for and their UAVs keep flying to their last setpoints.

use nalgebra::Vector2;
use swarmbridge_experiment::Experiment;
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{
    ArenaEvent, ArenaId, ArenaReply, EpisodeReport, EventKind, Neighbour, Wake,
};
use swarmbridge_safety::tracking;
use swarmbridge_sim::recording::{Frame, RecordEvery, StepEnd};
use swarmbridge_sim::{Episode, StepReport};
use swarmbridge_task::arena::Arena;
use swarmbridge_task::config::Extent;
use swarmbridge_task::metrics::EpisodeMetrics;
use swarmbridge_task::radio::RadioGraph;

/// Where an arena is in its cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the agents' decisions.
    Deciding,
    /// The decision step has ended; the next one begins when every arena of the world is here
    /// ([`advance_lockstep`]).
    Boundary,
    /// Flying integration step `step` of the decision step; `tracked`: the Track round for this
    /// step has been held (replies may still be pending).
    Flying { step: usize, tracked: bool },
    /// Every episode of this arena has run.
    Finished,
}

/// What the world remembers of one agent's last reply.
#[derive(Debug, Clone)]
struct AgentSlot {
    wake: Wake,
    /// Neighbours and their setpoint versions when the agent reported `NeighbourChange`.
    snapshot: Vec<(usize, u64)>,
    /// Still waiting for its reply to the event `seq`, of kind `kind`.
    pending: bool,
    seq: u32,
    kind: EventKind,
    /// It may be sent events (the node clears this for silent or lost agents).
    responsive: bool,
    /// Bumped at every commit of this agent's setpoint.
    version: u64,
}

/// One arena and its episode bookkeeping.
pub struct ArenaRunner {
    id: ArenaId,
    episode: Episode,
    phase: Phase,
    seq: u32,
    /// The episode in progress, counted from the arena's first of this session.
    episode_number: usize,
    episodes: usize,
    agents: Vec<AgentSlot>,
    /// Per-agent reward of the decision step that just ended, for the next Decide.
    rewards: Vec<f64>,
    episode_ended: bool,
    decision_steps: u64,
    /// Frames are kept for the node to write when set ([`Self::record`]).
    record: Option<RecordEvery>,
    frames: Vec<Frame>,
}

impl ArenaRunner {
    /// A runner for arena `id` of an experiment.
    pub fn new(id: ArenaId, arena: Arena, experiment: &Experiment) -> Self {
        let n = arena.config().agents;
        let slot = AgentSlot {
            wake: Wake::NextDecision,
            snapshot: Vec::new(),
            pending: false,
            seq: 0,
            kind: EventKind::Decide,
            responsive: true,
            version: 0,
        };
        let index = usize::from(id);
        Self {
            id,
            episode: Episode::new(arena),
            phase: Phase::Deciding,
            seq: 0,
            episode_number: 0,
            episodes: experiment.episodes_of_arena(index),
            agents: vec![slot; n],
            rewards: vec![0.0; n],
            episode_ended: false,
            decision_steps: 0,
            record: None,
            frames: Vec::new(),
        }
    }

    /// Starts the first episode and emits its Decide events.
    pub fn start(&mut self, experiment: &Experiment, out: &mut Vec<(AgentId, ArenaEvent)>) {
        if self.episodes == 0 {
            self.phase = Phase::Finished;
            return;
        }
        self.episode
            .reset(experiment.episode_seed(usize::from(self.id), experiment.run.first_episode));
        self.emit_decide(out);
    }

    /// Sets the arena's extent from its next episode on (a training curriculum's level).
    pub fn set_extent(&mut self, extent: Extent) -> Result<(), swarmbridge_task::TaskError> {
        self.episode.arena_mut().set_extent(extent)
    }

    /// Keeps a frame of the arena at this rate from now on, for [`Self::take_frames`].
    pub fn record(&mut self, every: RecordEvery) {
        self.record = Some(every);
    }

    /// The frames kept since the last call, in time order.
    pub fn take_frames(&mut self) -> Vec<Frame> {
        std::mem::take(&mut self.frames)
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        self.episode.arena()
    }

    /// Every episode has run.
    pub fn finished(&self) -> bool {
        self.phase == Phase::Finished
    }

    /// Decision steps simulated so far.
    pub fn decision_steps(&self) -> u64 {
        self.decision_steps
    }

    /// Waiting for at least one reply.
    pub fn waiting(&self) -> bool {
        self.agents.iter().any(|a| a.pending)
    }

    /// Waiting for agent `agent`'s reply.
    pub fn waiting_for(&self, agent: usize) -> bool {
        self.agents.get(agent).is_some_and(|a| a.pending)
    }

    /// Applies a reply. Its setpoint is applied whenever it belongs to the current episode, even
    /// late (the agent's neighbours already know it); the rest only if it answers the event the
    /// agent owes. Returns whether it answered that event.
    pub fn apply(&mut self, agent: usize, reply: &ArenaReply) -> bool {
        let Some(slot) = self.agents.get(agent) else {
            return false;
        };
        if reply.episode as usize != self.episode_number || self.phase == Phase::Finished {
            return false;
        }
        let answers = slot.pending && reply.seq == slot.seq;
        let kind = slot.kind;
        let setpoint = Vector2::new(reply.setpoint[0], reply.setpoint[1]);
        if (self.arena().setpoints()[agent] - setpoint).norm() > 0.0 {
            self.episode.arena_mut().set_setpoint(agent, setpoint);
            self.agents[agent].version += 1;
        }
        if !answers {
            return false;
        }
        if kind == EventKind::Decide {
            let target = Vector2::new(reply.target_point[0], reply.target_point[1]);
            self.episode.arena_mut().set_target_point(agent, target);
        }
        if reply.blocked {
            self.episode.blocked(agent);
        }
        let snapshot = if reply.wake == Wake::NeighbourChange {
            self.neighbour_snapshot(agent)
        } else {
            Vec::new()
        };
        let slot = &mut self.agents[agent];
        slot.wake = reply.wake;
        slot.snapshot = snapshot;
        slot.pending = false;
        true
    }

    /// Stops waiting for `agent` and sends it nothing until [`Self::set_responsive`]: its UAV
    /// keeps its setpoint.
    pub fn release(&mut self, agent: usize) {
        if let Some(slot) = self.agents.get_mut(agent) {
            slot.pending = false;
            slot.responsive = false;
            slot.wake = Wake::NextDecision;
        }
    }

    /// Sends events to `agent` again.
    pub fn set_responsive(&mut self, agent: usize) {
        if let Some(slot) = self.agents.get_mut(agent) {
            slot.responsive = true;
        }
    }

    /// At the end of a decision step, waiting for the other arenas.
    fn at_boundary(&self) -> bool {
        self.phase == Phase::Boundary
    }

    /// Runs the arena until it waits for replies, reaches the end of a decision step or finishes,
    /// emitting events and episode reports.
    fn advance(
        &mut self,
        experiment: &Experiment,
        out: &mut Vec<(AgentId, ArenaEvent)>,
        reports: &mut Vec<EpisodeReport>,
    ) {
        while !self.waiting() {
            match self.phase {
                Phase::Finished | Phase::Boundary => return,
                Phase::Deciding => {
                    self.phase = Phase::Flying {
                        step: 0,
                        tracked: false,
                    }
                }
                Phase::Flying { step, tracked } => {
                    if !tracked {
                        self.phase = Phase::Flying {
                            step,
                            tracked: true,
                        };
                        if self.emit_track(out) {
                            continue;
                        }
                    }
                    self.integrate(step, experiment, reports);
                }
            }
        }
    }

    /// Real time: one integration step without waiting for anyone. Agents woken get a Track event
    /// unless they still owe one; replies are applied whenever they arrive.
    pub fn step_realtime(
        &mut self,
        experiment: &Experiment,
        out: &mut Vec<(AgentId, ArenaEvent)>,
        reports: &mut Vec<EpisodeReport>,
    ) {
        let step = match self.phase {
            Phase::Finished => return,
            Phase::Deciding | Phase::Boundary => 0,
            Phase::Flying { step, .. } => step,
        };
        self.emit_track(out);
        self.integrate(step, experiment, reports);
        // Real time waits for nobody, other arenas included.
        if self.at_boundary() {
            self.emit_decide(out);
        }
    }

    /// Integration step `step` of the decision step for every UAV, audited; then the next step or
    /// the end of the decision step.
    fn integrate(
        &mut self,
        step: usize,
        experiment: &Experiment,
        reports: &mut Vec<EpisodeReport>,
    ) {
        self.episode.integrate();
        let last = step + 1 == self.arena().integration_steps();
        // Taken before the decision step ends: the end moves the targets and may reset the arena.
        let frame = self
            .record
            .filter(|&every| last || every == RecordEvery::Integration)
            .map(|_| {
                Frame::of(
                    self.episode.arena(),
                    self.id,
                    self.episode_number as u32,
                    self.episode.seed(),
                    step,
                    self.episode.triggered(),
                )
            });
        if last {
            let step = self.end_decision_step(experiment, reports);
            self.frames.extend(frame.map(|f| Frame {
                end: Some(StepEnd::of(&step.team)),
                ..f
            }));
        } else {
            self.frames.extend(frame);
            self.phase = Phase::Flying {
                step: step + 1,
                tracked: false,
            };
        }
    }

    /// Ends the decision step (and the episode, if it is over); returns how the step ended.
    fn end_decision_step(
        &mut self,
        experiment: &Experiment,
        reports: &mut Vec<EpisodeReport>,
    ) -> StepReport {
        let step = self.episode.end_decision_step();
        self.decision_steps += 1;
        let task = self.episode.arena().config();
        for (i, r) in self.rewards.iter_mut().enumerate() {
            *r = step.agent_reward(i, task);
        }
        if let Some(metrics) = &step.metrics {
            reports.push(self.report(metrics));
            self.episode_number += 1;
            if self.episode_number >= self.episodes {
                self.phase = Phase::Finished;
                return step;
            }
            self.episode.reset(experiment.episode_seed(
                usize::from(self.id),
                experiment.run.first_episode + self.episode_number,
            ));
            self.episode_ended = true;
        }
        self.phase = Phase::Boundary;
        step
    }

    fn report(&self, m: &EpisodeMetrics) -> EpisodeReport {
        EpisodeReport {
            arena: self.id,
            episode: self.episode_number as u32,
            coverage: m.coverage_pct,
            interventions: m.interventions as u32,
            safety_violations: m.safety_violations as u32,
            collisions: m.collisions as u32,
            min_distance_m: m.min_distance_m,
            episode_return: m.team_return,
            decision_steps: m.decision_steps as u32,
            arena_side: self.episode.arena().config().arena_side,
            target_band_top: self.episode.arena().config().target_band_top_ranges(),
        }
    }

    fn emit_decide(&mut self, out: &mut Vec<(AgentId, ArenaEvent)>) {
        self.next_seq();
        self.phase = Phase::Deciding;
        let graph = self.arena().radio_graph();
        for i in 0..self.agents.len() {
            if !self.agents[i].responsive {
                continue;
            }
            let event = self.event(i, EventKind::Decide, &graph);
            self.owe(i, &event);
            out.push((i as AgentId, event));
        }
        self.episode_ended = false;
    }

    /// Event seqs start at 1 and skip 0 when they wrap: 0 is the seq of a reply that answers no
    /// event (an agent reporting a late commit).
    fn next_seq(&mut self) {
        self.seq = self.seq.wrapping_add(1).max(1);
    }

    fn owe(&mut self, i: usize, event: &ArenaEvent) {
        let slot = &mut self.agents[i];
        slot.pending = true;
        slot.seq = event.seq;
        slot.kind = event.kind;
    }

    /// Emits Track to every responsive agent whose wake condition holds and that owes nothing;
    /// true if any.
    fn emit_track(&mut self, out: &mut Vec<(AgentId, ArenaEvent)>) -> bool {
        let woken: Vec<usize> = (0..self.agents.len())
            .filter(|&i| !self.agents[i].pending && self.wakes(i))
            .collect();
        if woken.is_empty() {
            return false;
        }
        self.next_seq();
        let graph = self.arena().radio_graph();
        for i in woken {
            let event = self.event(i, EventKind::Track, &graph);
            self.owe(i, &event);
            out.push((i as AgentId, event));
        }
        true
    }

    fn wakes(&self, i: usize) -> bool {
        let slot = &self.agents[i];
        if !slot.responsive {
            return false;
        }
        match slot.wake {
            Wake::NextDecision => false,
            Wake::InnerSet => {
                let arena = self.arena();
                tracking::steps_now(
                    arena.sets(),
                    &arena.states()[i],
                    arena.setpoints()[i],
                    arena.target_points()[i],
                )
            }
            Wake::NeighbourChange => self.neighbour_snapshot(i) != slot.snapshot,
        }
    }

    fn neighbour_snapshot(&self, i: usize) -> Vec<(usize, u64)> {
        let graph = self.arena().radio_graph();
        (0..self.agents.len())
            .filter(|&j| j != i && graph.adjacent(i, j))
            .map(|j| (j, self.agents[j].version))
            .collect()
    }

    fn event(&self, i: usize, kind: EventKind, graph: &RadioGraph) -> ArenaEvent {
        let n = self.agents.len();
        let config = self.arena().config();
        let setpoints = self.arena().setpoints();
        let neighbours = (0..n)
            .filter(|&j| j != i && graph.adjacent(i, j))
            .map(|j| Neighbour {
                id: j as AgentId,
                setpoint: [setpoints[j].x, setpoints[j].y],
            })
            .collect();
        let targets = self.arena().targets().positions().map(|t| {
            let m = config.to_metres(t);
            [m.x, m.y]
        });
        let sp = self.arena().setpoints()[i];
        let mut state = [0.0; 12];
        state.copy_from_slice(self.arena().states()[i].as_slice());
        ArenaEvent {
            arena: self.id,
            seq: self.seq,
            kind,
            episode: self.episode_number as u32,
            decision_step: self.arena().decision_step() as u32,
            state,
            setpoint: [sp.x, sp.y],
            neighbours,
            targets,
            reward: if kind == EventKind::Decide {
                self.rewards[i]
            } else {
                0.0
            },
            episode_ended: kind == EventKind::Decide && self.episode_ended,
        }
    }
}

/// Runs every arena of a lockstep world until each waits for replies, sits at the end of a decision
/// step or has finished. The arenas at the end of a decision step then begin the next one (and run
/// on if nobody is left to answer them): at once, or, when the experiment's policy decides in
/// batches, once none is still flying — unless the decision steps simulated so far, summed over
/// the arenas, have reached `allowance` (a learner's pace).
pub fn advance_lockstep(
    runners: &mut [ArenaRunner],
    allowance: Option<u64>,
    experiment: &Experiment,
    out: &mut Vec<(AgentId, ArenaEvent)>,
    reports: &mut Vec<EpisodeReport>,
) {
    loop {
        for r in runners.iter_mut() {
            r.advance(experiment, out, reports);
        }
        let simulated: u64 = runners.iter().map(ArenaRunner::decision_steps).sum();
        let held = allowance.is_some_and(|a| simulated >= a);
        let aligned = runners.iter().all(|r| r.finished() || r.at_boundary());
        let at_boundary = runners.iter().any(ArenaRunner::at_boundary);
        if held || !at_boundary || (experiment.policy.decides_in_batches() && !aligned) {
            return;
        }
        for r in runners.iter_mut().filter(|r| r.at_boundary()) {
            r.emit_decide(out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_experiment::{Experiment, PolicyKind};

    fn runner(episodes: usize, steps: usize) -> (ArenaRunner, Experiment) {
        let mut e = Experiment::default();
        e.run.episodes = episodes;
        e.task.episode_steps = steps;
        let arena = Arena::new(e.task.clone(), e.design().unwrap()).unwrap();
        (ArenaRunner::new(0, arena, &e), e)
    }

    /// A resumed training's world starts where its experiment says in the arena's stream of
    /// episodes, not at the first session's first episode.
    #[test]
    fn the_first_episode_is_where_the_experiment_says() {
        let (_, mut e) = runner(2, 3);
        e.run.first_episode = 3;
        let arena = || Arena::new(e.task.clone(), e.design().unwrap()).unwrap();
        let mut r = ArenaRunner::new(0, arena(), &e);
        r.start(&e, &mut Vec::new());
        let mut third = arena();
        third.reset(e.episode_seed(0, 3));
        assert_eq!(r.arena().setpoints(), third.setpoints());
        let mut first = arena();
        first.reset(e.episode_seed(0, 0));
        assert_ne!(r.arena().setpoints(), first.setpoints());
    }

    /// A lockstep world of one arena, unpaced.
    fn advance_alone(
        r: &mut ArenaRunner,
        e: &Experiment,
        out: &mut Vec<(AgentId, ArenaEvent)>,
        reports: &mut Vec<EpisodeReport>,
    ) {
        advance_lockstep(std::slice::from_mut(r), None, e, out, reports);
    }

    fn reply(event: &ArenaEvent, setpoint: [f64; 2], target: [f64; 2], wake: Wake) -> ArenaReply {
        ArenaReply {
            arena: event.arena,
            seq: event.seq,
            episode: event.episode,
            setpoint,
            target_point: target,
            wake,
            action: 4,
            blocked: false,
            weights_version: 0,
        }
    }

    /// Agents that never move: the world only asks them to decide, once per decision step, and
    /// every episode is reported.
    #[test]
    fn still_agents_are_asked_to_decide_once_per_decision_step() {
        let (mut r, e) = runner(2, 3);
        let mut out = Vec::new();
        let mut reports = Vec::new();
        r.start(&e, &mut out);
        let mut decides = 0;
        while !r.finished() {
            assert_eq!(out.len(), 3, "one event per agent");
            for (agent, event) in std::mem::take(&mut out) {
                assert_eq!(event.kind, EventKind::Decide);
                decides += 1;
                assert!(r.apply(
                    usize::from(agent),
                    &reply(&event, event.setpoint, event.setpoint, Wake::NextDecision)
                ));
            }
            advance_alone(&mut r, &e, &mut out, &mut reports);
        }
        assert_eq!(decides, 3 * 3 * 2);
        assert_eq!(reports.len(), 2);
        assert!(
            reports
                .iter()
                .all(|rep| rep.decision_steps == 3 && rep.safety_violations == 0)
        );
    }

    /// A recording arena keeps one frame per decision step (or per integration step), each
    /// decision step's last frame with its end, the blocked agents as they replied, episodes
    /// and seeds as reported.
    #[test]
    fn a_recording_runner_keeps_the_frames_of_its_rate() {
        for every in [RecordEvery::Decision, RecordEvery::Integration] {
            let (mut r, e) = runner(2, 3);
            r.record(every);
            let (mut out, mut reports, mut frames) = (Vec::new(), Vec::new(), Vec::new());
            r.start(&e, &mut out);
            while !r.finished() {
                for (agent, event) in std::mem::take(&mut out) {
                    let mut answer =
                        reply(&event, event.setpoint, event.setpoint, Wake::NextDecision);
                    answer.blocked = agent == 2;
                    assert!(r.apply(usize::from(agent), &answer));
                }
                advance_alone(&mut r, &e, &mut out, &mut reports);
                frames.extend(r.take_frames());
            }
            let per_step = match every {
                RecordEvery::Decision => 1,
                RecordEvery::Integration => r.arena().integration_steps(),
            };
            assert_eq!(frames.len(), 2 * 3 * per_step, "{every}");
            let ends: Vec<&Frame> = frames.iter().filter(|f| f.end.is_some()).collect();
            assert_eq!(ends.len(), 2 * 3);
            assert!(
                ends.iter()
                    .all(|f| f.integration_step + 1 == r.arena().integration_steps())
            );
            assert!(frames.iter().all(|f| f.blocked == [2]));
            for (episode, report) in reports.iter().enumerate() {
                let seed = e.episode_seed(0, episode);
                let of_episode = frames.iter().filter(|f| f.episode as usize == episode);
                assert!(of_episode.clone().all(|f| f.seed == seed));
                let steps: Vec<usize> = of_episode
                    .filter(|f| f.end.is_some())
                    .map(|f| f.decision_step)
                    .collect();
                assert_eq!(steps, [0, 1, 2]);
                assert_eq!(report.decision_steps, 3);
            }
        }
    }

    /// Every agent is told the step's team reward, plus the trigger penalty if it was blocked
    /// (approach-b), while the recording and the episode's return keep the team reward alone.
    #[test]
    fn agents_are_told_the_team_reward_and_their_own_penalty() {
        let (_, mut e) = runner(1, 6);
        e.task.filter.trigger_penalty = -10.0;
        let arena = Arena::new(e.task.clone(), e.design().unwrap()).unwrap();
        let mut r = ArenaRunner::new(0, arena, &e);
        r.record(RecordEvery::Decision);
        let (mut out, mut reports, mut frames) = (Vec::new(), Vec::new(), Vec::new());
        r.start(&e, &mut out);
        let mut told = vec![Vec::new(); 3];
        while !r.finished() {
            for (agent, event) in std::mem::take(&mut out) {
                if event.decision_step > 0 {
                    told[usize::from(agent)].push(event.reward);
                }
                let mut answer = reply(&event, event.setpoint, event.setpoint, Wake::NextDecision);
                answer.blocked = agent == 2;
                assert!(r.apply(usize::from(agent), &answer));
            }
            advance_alone(&mut r, &e, &mut out, &mut reports);
            frames.extend(r.take_frames());
        }
        let ends: Vec<StepEnd> = frames.iter().filter_map(|f| f.end).collect();
        for (agent, rewards) in told.iter().enumerate() {
            assert_eq!(rewards.len(), ends.len() - 1);
            let penalty = if agent == 2 { -10.0 } else { 0.0 };
            for (reward, end) in rewards.iter().zip(&ends) {
                assert!(
                    (reward - (end.reward + penalty)).abs() < 1e-12,
                    "agent {agent}"
                );
            }
        }
        let team_return: f64 = ends.iter().map(|end| end.reward).sum();
        assert!((reports[0].episode_return - team_return).abs() < 1e-9);
    }

    /// An agent that asks to be woken in E_s gets Track only when its state is there, at most
    /// once per integration step, and a stale reply is ignored while a late setpoint is applied.
    #[test]
    fn track_follows_the_wake_condition_and_late_setpoints_are_applied() {
        let (mut r, e) = runner(1, 2);
        let mut out = Vec::new();
        let mut reports = Vec::new();
        r.start(&e, &mut out);
        let decide = out
            .iter()
            .find(|(a, _)| *a == 0)
            .map(|(_, ev)| ev.clone())
            .unwrap();
        let sp = decide.setpoint;
        for (agent, event) in std::mem::take(&mut out) {
            let (target, wake) = if agent == 0 {
                ([sp[0] + 1.0, sp[1]], Wake::InnerSet)
            } else {
                (event.setpoint, Wake::NextDecision)
            };
            assert!(r.apply(
                usize::from(agent),
                &reply(&event, event.setpoint, target, wake)
            ));
        }
        advance_alone(&mut r, &e, &mut out, &mut reports);
        // Agent 0 hovers on its setpoint, deep inside E_s: woken at once.
        assert_eq!(out.len(), 1);
        let (agent, track) = out.pop().unwrap();
        assert_eq!((agent, track.kind), (0, EventKind::Track));
        // A reply with another seq answers nothing…
        let mut stale = reply(&track, sp, [sp[0] + 1.0, sp[1]], Wake::InnerSet);
        stale.seq = 0;
        stale.setpoint = [sp[0] + 0.2, sp[1]];
        assert!(!r.apply(0, &stale));
        assert!(r.waiting_for(0));
        // …but its setpoint is the agent's, so the world flies there.
        assert_eq!(r.arena().setpoints()[0].x, sp[0] + 0.2);
        assert!(r.apply(
            0,
            &reply(
                &track,
                [sp[0] + 0.2, sp[1]],
                [sp[0] + 1.0, sp[1]],
                Wake::NextDecision
            )
        ));
        advance_alone(&mut r, &e, &mut out, &mut reports);
        assert!(
            out.iter().all(|(_, ev)| ev.kind == EventKind::Decide),
            "no Track after NextDecision"
        );
    }

    /// Two arenas of 3-step episodes acting with `policy`, started: their runners, the
    /// experiment and their first Decide events.
    fn two_arenas(
        policy: PolicyKind,
    ) -> (Vec<ArenaRunner>, Experiment, Vec<(AgentId, ArenaEvent)>) {
        let mut e = Experiment {
            policy,
            ..Experiment::default()
        };
        e.run.arenas = 2;
        e.run.episodes = 4;
        e.task.episode_steps = 3;
        let design = e.design().unwrap();
        let mut runners: Vec<ArenaRunner> = (0..2)
            .map(|a| ArenaRunner::new(a, Arena::new(e.task.clone(), design.clone()).unwrap(), &e))
            .collect();
        let mut out = Vec::new();
        for r in &mut runners {
            r.start(&e, &mut out);
        }
        (runners, e, out)
    }

    /// An arena that has ended its decision step waits for the others; then all of them ask for
    /// the next decisions in the same round.
    #[test]
    fn arenas_begin_their_decision_steps_together() {
        let (mut runners, e, mut out) = two_arenas(PolicyKind::Learned);
        let mut reports = Vec::new();
        let answer = |runners: &mut [ArenaRunner], events: Vec<(AgentId, ArenaEvent)>| {
            for (agent, event) in events {
                let still = reply(&event, event.setpoint, event.setpoint, Wake::NextDecision);
                assert!(runners[usize::from(event.arena)].apply(usize::from(agent), &still));
            }
        };
        for _ in 0..3 {
            let (first, second): (Vec<_>, Vec<_>) = std::mem::take(&mut out)
                .into_iter()
                .partition(|(_, ev)| ev.arena == 0);
            assert_eq!(
                (first.len(), second.len()),
                (3, 3),
                "both arenas decide together"
            );
            // Arena 0 answers and flies its whole decision step; arena 1 has not answered yet.
            answer(&mut runners, first);
            advance_lockstep(&mut runners, None, &e, &mut out, &mut reports);
            assert!(out.is_empty(), "arena 0 waited for arena 1: {out:?}");
            assert!(runners[0].at_boundary() && runners[1].waiting());
            answer(&mut runners, second);
            advance_lockstep(&mut runners, None, &e, &mut out, &mut reports);
        }
        assert_eq!(reports.len(), 2, "each arena ended its first episode");
    }

    /// Without a network to batch for, an arena that has ended its decision step begins the next
    /// at once, whatever the others do.
    #[test]
    fn arenas_of_a_policy_without_a_network_run_free() {
        let (mut runners, e, mut out) = two_arenas(PolicyKind::Random);
        assert!(!e.policy.decides_in_batches());
        let mut reports = Vec::new();
        let (mut first, _second): (Vec<_>, Vec<_>) = std::mem::take(&mut out)
            .into_iter()
            .partition(|(_, ev)| ev.arena == 0);
        // Arena 0 flies its whole first episode while arena 1 never answers.
        for step in 0..3 {
            assert_eq!(first.len(), 3, "arena 0's decision step {step}");
            for (agent, event) in first {
                assert_eq!((event.arena, event.kind), (0, EventKind::Decide));
                let still = reply(&event, event.setpoint, event.setpoint, Wake::NextDecision);
                assert!(runners[0].apply(usize::from(agent), &still));
            }
            advance_lockstep(&mut runners, None, &e, &mut out, &mut reports);
            first = std::mem::take(&mut out);
        }
        assert!(runners[1].waiting() && runners[1].decision_steps() == 0);
        assert_eq!(reports.len(), 1, "arena 0 ended its first episode alone");
        assert_eq!(reports[0].arena, 0);
    }

    /// A learner's pace holds the next decision step until it allows more.
    #[test]
    fn the_pace_holds_decision_steps_at_the_allowance() {
        let (mut r, e) = runner(1, 5);
        let (mut out, mut reports) = (Vec::new(), Vec::new());
        r.start(&e, &mut out);
        for allowance in 1..=3 {
            for (agent, event) in std::mem::take(&mut out) {
                let still = reply(&event, event.setpoint, event.setpoint, Wake::NextDecision);
                assert!(r.apply(usize::from(agent), &still));
            }
            let runners = std::slice::from_mut(&mut r);
            advance_lockstep(runners, Some(allowance), &e, &mut out, &mut reports);
            assert!(out.is_empty(), "held at {allowance}");
            assert_eq!(r.decision_steps(), allowance);
            let runners = std::slice::from_mut(&mut r);
            advance_lockstep(runners, Some(allowance + 1), &e, &mut out, &mut reports);
            assert_eq!(out.len(), 3, "released by a larger allowance");
        }
    }

    /// A released agent is neither waited for nor sent anything; the arena runs on.
    #[test]
    fn a_released_agent_does_not_stall_the_arena() {
        let (mut r, e) = runner(1, 2);
        let mut out = Vec::new();
        let mut reports = Vec::new();
        r.release(2);
        r.start(&e, &mut out);
        while !r.finished() {
            for (agent, event) in std::mem::take(&mut out) {
                assert_ne!(agent, 2, "nothing is sent to a released agent");
                if agent != 2 {
                    r.apply(
                        usize::from(agent),
                        &reply(&event, event.setpoint, event.setpoint, Wake::NextDecision),
                    );
                }
            }
            advance_alone(&mut r, &e, &mut out, &mut reports);
        }
        assert_eq!(reports.len(), 1);
    }
}
