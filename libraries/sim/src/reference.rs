//! The in-process reference runner: one arena, a policy per agent, and Algorithm 1 applied
//! directly, with no messaging. Between the agents' answers the arena is flown by the same
//! [`Episode`] as the world process's.
//!
//! It is both the reference the processes are checked against (slot heuristic, random policy) and
//! the "same arenas simulated in one process" baseline of DESIGN §8, so it does everything the
//! processes do except talk: every agent builds its observation from what it would hear, acts,
//! and safe-tracks its target point under the filter.
//!
//! One decision step:
//! 1. each agent `i` observes (neighbours = agents within radio range now; the `S` flags of the
//!    last decision step), acts, and sets its target point `w_i = setpoint_i + δ·a_i`;
//! 2. for each of the `decision_step_s / dt` integration steps, in agent order: an agent whose
//!    state is in `E_s` of its setpoint and whose setpoint is not `w_i` proposes the safe-tracking
//!    step; with the filter on it runs [`decide`] against the settled claims of its radio
//!    neighbours *as they stand* (each commit is visible to the agents after it) and commits or is
//!    blocked; a blocked agent's [`RetryGate`] lets it retry only when a blocker's claim or its
//!    neighbour set changed (or at the next decision step). With the filter off every proposal is
//!    committed unchecked. Then every UAV integrates one RK4 step and the audit runs;
//! 3. the episode ends the decision step (reward, targets move).
//!
//! Sequential checking in agent order is what Assumption 3's locks make of concurrent agents: no
//! neighbour changes its setpoint while an agent checks and commits.

use swarmbridge_safety::{Claim, Decision, RetryGate, decide, tracking};
use swarmbridge_task::action::Action;
use swarmbridge_task::arena::{Arena, TaskError};
use swarmbridge_task::audit::Auditor;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::metrics::EpisodeMetrics;
use swarmbridge_task::observation::{
    LocalGraph, NeighbourView, ObservationInput, ObservationLayout,
};
use swarmbridge_task::policy::{DecisionInput, Policy};
use swarmbridge_task::radio::{bits, in_range};
use swarmbridge_uav::Design;

use crate::episode::{Episode, StepReport};

/// What the runner keeps per agent between integration and decision steps: what the agent itself
/// would know.
#[derive(Debug, Clone)]
struct AgentMemory {
    last_action: Action,
    gate: RetryGate<usize>,
    /// Bit `j`: agent `j` blocked this agent in the current decision step.
    blocked_by: u64,
    /// `blocked_by` of the last decision step, for the observation.
    last_blocked_by: u64,
}

impl AgentMemory {
    fn new() -> Self {
        Self {
            last_action: Action::STAY,
            gate: RetryGate::new(),
            blocked_by: 0,
            last_blocked_by: 0,
        }
    }
}

/// Runs episodes of one arena in process.
#[derive(Debug, Clone)]
pub struct ReferenceRunner {
    episode: Episode,
    layout: ObservationLayout,
    observations: Vec<LocalGraph>,
    memory: Vec<AgentMemory>,
    /// Scratch: the neighbours an agent hears.
    heard: Vec<NeighbourView>,
    /// Scratch: the claims of an agent's radio neighbours.
    claims: Vec<(usize, Claim)>,
}

impl ReferenceRunner {
    /// A runner for a task and a UAV design.
    pub fn new(config: TaskConfig, design: Design) -> Result<Self, TaskError> {
        let layout = ObservationLayout::new(&config);
        let n = config.agents;
        Ok(Self {
            episode: Episode::new(Arena::new(config, design)?),
            observations: vec![layout.empty(); n],
            layout,
            memory: vec![AgentMemory::new(); n],
            heard: Vec::with_capacity(n),
            claims: Vec::with_capacity(n),
        })
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        self.episode.arena()
    }

    /// The audit of the current episode.
    pub fn auditor(&self) -> &Auditor {
        self.episode.auditor()
    }

    /// Agent `agent`'s latest observation.
    pub fn observation(&self, agent: usize) -> &LocalGraph {
        &self.observations[agent]
    }

    /// The agents that blocked `agent` in the last completed decision step, ascending (the `S_ij`
    /// flags of its next observation).
    pub fn blocked_by(&self, agent: usize) -> impl Iterator<Item = usize> + use<> {
        bits(self.memory[agent].last_blocked_by)
    }

    /// Starts an episode.
    pub fn reset(&mut self, seed: u64) {
        self.episode.reset(seed);
        self.memory.fill(AgentMemory::new());
    }

    /// Runs a whole episode from `seed`, with `policies[i]` acting for agent `i`.
    ///
    /// # Panics
    /// If there is not exactly one policy per agent.
    pub fn run_episode<P: Policy>(&mut self, seed: u64, policies: &mut [P]) -> EpisodeMetrics {
        self.reset(seed);
        loop {
            if let Some(metrics) = self.decision_step(policies).metrics {
                return metrics;
            }
        }
    }

    /// Runs one episode per seed, with the policies `policies(seed)` builds for it.
    ///
    /// # Panics
    /// If a set of policies does not hold exactly one per agent.
    pub fn run_episodes<P: Policy>(
        &mut self,
        seeds: impl IntoIterator<Item = u64>,
        mut policies: impl FnMut(u64) -> Vec<P>,
    ) -> Vec<EpisodeMetrics> {
        seeds
            .into_iter()
            .map(|seed| self.run_episode(seed, &mut policies(seed)))
            .collect()
    }

    /// Runs one decision step (see the module docs).
    ///
    /// # Panics
    /// If there is not exactly one policy per agent.
    pub fn decision_step<P: Policy>(&mut self, policies: &mut [P]) -> StepReport {
        let n = self.arena().config().agents;
        assert_eq!(policies.len(), n, "one policy per agent");
        for (i, policy) in policies.iter_mut().enumerate() {
            self.act(i, policy);
        }
        for memory in &mut self.memory {
            memory.blocked_by = 0;
            memory.gate.reset();
        }
        for _ in 0..self.arena().integration_steps() {
            for i in 0..n {
                self.track(i);
            }
            self.episode.integrate();
        }
        for memory in &mut self.memory {
            memory.last_blocked_by = memory.blocked_by;
        }
        self.episode.end_decision_step()
    }

    /// Agent `i` observes, acts and sets its target point.
    fn act(&mut self, i: usize, policy: &mut impl Policy) {
        let arena = self.episode.arena();
        let config = arena.config();
        let positions = arena.agent_positions();
        let own = positions[i];
        let memory = &self.memory[i];
        self.heard.clear();
        for (j, &position) in positions.iter().enumerate() {
            if j != i && in_range(own, position, config.radio_range) {
                self.heard.push(NeighbourView {
                    id: j,
                    position,
                    last_action: self.memory[j].last_action,
                    blocked_me: memory.last_blocked_by & (1 << j) != 0,
                    triggered: self.memory[j].last_blocked_by != 0,
                });
            }
        }
        let targets = arena.targets().positions();
        let input = ObservationInput {
            agent: i,
            position: own,
            last_action: memory.last_action,
            triggered: memory.last_blocked_by != 0,
            neighbours: &self.heard,
            targets,
        };
        let built = self.layout.fill(&input, &mut self.observations[i]);
        debug_assert!(
            built.is_ok(),
            "the runner's own neighbour list is valid: {built:?}"
        );
        let setpoint = config.to_normalized(arena.setpoints()[i]);
        let action = policy.act(&DecisionInput {
            agent: i,
            agents: config.agents,
            setpoint,
            action_delta: config.action_delta,
            targets,
            observation: &self.observations[i],
        });
        let target_point = config.to_metres(action.target_point(setpoint, config.action_delta));
        self.memory[i].last_action = action;
        self.episode.arena_mut().set_target_point(i, target_point);
    }

    /// Agent `i`'s safe tracking at one integration step: propose, check, commit or block.
    fn track(&mut self, i: usize) {
        let arena = self.episode.arena();
        let setpoint = arena.setpoints()[i];
        let Some(proposed) = tracking::propose(
            arena.sets(),
            &arena.states()[i],
            setpoint,
            arena.target_points()[i],
        ) else {
            return;
        };
        let config = arena.config();
        if !config.filter.enabled {
            self.episode.arena_mut().set_setpoint(i, proposed);
            return;
        }
        let positions = arena.agent_positions();
        self.claims.clear();
        self.claims.extend(
            positions
                .iter()
                .enumerate()
                .filter(|&(j, &p)| j != i && in_range(positions[i], p, config.radio_range))
                .map(|(j, _)| (j, Claim::settled(arena.setpoints()[j]))),
        );
        let memory = &mut self.memory[i];
        if !memory.gate.may_attempt(self.claims.iter().copied()) {
            return;
        }
        match decide(
            arena.sets(),
            proposed,
            self.claims.iter().map(|(j, c)| (*j, c)),
        ) {
            Decision::Commit => {
                memory.gate.reset();
                self.episode.arena_mut().set_setpoint(i, proposed);
            }
            Decision::Blocked(blockers) => {
                for j in blockers {
                    memory.blocked_by |= 1 << j;
                }
                memory.gate.record_block(self.claims.iter().copied());
                self.episode.blocked(i);
            }
        }
    }
}
