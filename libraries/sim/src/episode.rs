//! One arena's episode as both lockstep drivers fly it: the world process's
//! (`swarmbridge-world`'s runner, whose agents answer over Zenoh) and the in-process
//! [`ReferenceRunner`](crate::ReferenceRunner) (whose agents are function calls).
//!
//! The two differ only in how agents are asked and answer; what happens to the arena between
//! their answers is this one piece: every integration step the physics and the independent audit,
//! and at the end of each decision step the reward, the episode's tally, each agent's pay and,
//! at the episode's end, its metrics.

use swarmbridge_task::arena::Arena;
use swarmbridge_task::audit::Auditor;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::metrics::{EpisodeMetrics, EpisodeTally};
use swarmbridge_task::reward::{TeamReward, agent_reward};

/// How a decision step ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The team reward and whether the step ended bridged.
    pub team: TeamReward,
    /// The episode has run its `episode_steps`.
    pub done: bool,
    /// The episode ends early because the filter was triggered (approach-c).
    pub truncated: bool,
    /// Bit `i`: agent `i` was blocked at least once in this step.
    triggered: u64,
    /// The episode's metrics, if this step ended it (`done` or `truncated`).
    pub metrics: Option<EpisodeMetrics>,
}

impl StepReport {
    /// Whether agent `agent` was blocked at least once in this step.
    pub fn triggered(&self, agent: usize) -> bool {
        self.triggered & (1 << agent) != 0
    }

    /// Agents blocked at least once in this step.
    pub fn interventions(&self) -> usize {
        self.triggered.count_ones() as usize
    }

    /// Agent `agent`'s reward (team reward plus the trigger penalty of approach-b).
    pub fn agent_reward(&self, agent: usize, config: &TaskConfig) -> f64 {
        agent_reward(self.team.reward, self.triggered(agent), &config.filter)
    }
}

/// An arena, its audit and the tally of its current episode.
#[derive(Debug, Clone)]
pub struct Episode {
    arena: Arena,
    auditor: Auditor,
    tally: EpisodeTally,
    seed: u64,
    /// Bit `i`: agent `i` was blocked at least once in the decision step in progress.
    triggered: u64,
}

impl Episode {
    /// The episode of seed 0 of `arena`.
    pub fn new(arena: Arena) -> Self {
        let auditor = Auditor::new(arena.design(), arena.config());
        let mut episode = Self {
            arena,
            auditor,
            tally: EpisodeTally::default(),
            seed: 0,
            triggered: 0,
        };
        episode.reset(0);
        episode
    }

    /// Starts the episode of `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.arena.reset(seed);
        self.auditor.reset();
        self.tally = EpisodeTally::default();
        self.seed = seed;
        self.triggered = 0;
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// The arena, for the drivers to commit setpoints and target points the agents chose.
    pub fn arena_mut(&mut self) -> &mut Arena {
        &mut self.arena
    }

    /// The audit of the episode so far.
    pub fn auditor(&self) -> &Auditor {
        &self.auditor
    }

    /// The episode's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Agent `agent` was blocked by Algorithm 1 in the decision step in progress.
    pub fn blocked(&mut self, agent: usize) {
        self.triggered |= 1 << agent;
    }

    /// Bit `i`: agent `i` was blocked at least once in the decision step in progress.
    pub fn triggered(&self) -> u64 {
        self.triggered
    }

    /// One integration step of every UAV, audited.
    pub fn integrate(&mut self) {
        self.arena.integrate();
        self.auditor
            .observe(self.arena.states(), self.arena.setpoints());
    }

    /// Ends the decision step: the reward on the radio graph as it stands, the tally, the
    /// targets' move, and the episode's metrics if it is over. The caller resets the episode.
    pub fn end_decision_step(&mut self) -> StepReport {
        let end = self.arena.end_decision_step();
        let triggered = std::mem::take(&mut self.triggered);
        let interventions = triggered.count_ones() as usize;
        self.tally
            .record(end.reward.bridged, end.reward.reward, interventions);
        let filter = &self.arena.config().filter;
        let truncated = filter.truncate_on_trigger && triggered != 0 && !end.done;
        let metrics = (end.done || truncated).then(|| {
            self.tally
                .finish(self.seed, self.auditor.totals(), truncated)
        });
        StepReport {
            team: end.reward,
            done: end.done,
            truncated,
            triggered,
            metrics,
        }
    }
}
