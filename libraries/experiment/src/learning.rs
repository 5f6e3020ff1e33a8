//! The `[learning]` section of an experiment: how the learner trains the shared Q-network and how
//! agents explore (DESIGN §7's starting hyperparameters, tuned for a 2-core CPU where noted). The
//! schedules that follow from it (ε, the learning rate, the learner's cadences) are in
//! [`crate::schedule`]; the demonstration episodes in [`crate::demonstrations`].

use serde::{Deserialize, Serialize};

use crate::curriculum::CurriculumConfig;
use crate::demonstrations::Demonstrations;

/// Training hyperparameters. An environment step is one decision step of one arena (all `N`
/// agents act once, so it yields `N` transitions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearningConfig {
    /// Environment steps of a training run.
    pub env_steps: u64,
    /// Adam learning rate (at the start of training, if it decays).
    pub learning_rate: f64,
    /// Learning rate at the end of training: it decays exponentially from `learning_rate` over
    /// `env_steps`, so the late updates no longer undo what the policy learned. Absent: constant.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learning_rate_end: Option<f64>,
    /// Discount γ.
    pub gamma: f64,
    /// n of the n-step returns.
    pub n_step: usize,
    /// Steps that only warm the LSTM's state before the trained part of a replayed sequence.
    pub burn_in: usize,
    /// Trained steps per replayed sequence.
    pub train_steps: usize,
    /// Sequences per gradient step.
    pub batch_size: usize,
    /// Transitions the replay holds (whole episodes are evicted, oldest first).
    pub replay_capacity: usize,
    /// Environment steps before the first gradient step.
    pub learning_starts: u64,
    /// Environment steps per gradient step.
    pub env_steps_per_gradient_step: f64,
    /// Gradient steps the world may run ahead of the learner: beyond them it waits at a decision
    /// step, so the ratio above holds however slow the learner is. 0: the world never waits (the
    /// learner then takes the gradient steps it manages, fewer than the ratio on a busy machine).
    pub pace_lead: u64,
    /// Gradient steps between target-network syncs.
    pub target_update: u64,
    /// ε at the start of training.
    pub epsilon_start: f64,
    /// ε from `epsilon_decay_fraction` of training on.
    pub epsilon_end: f64,
    /// Fraction of `env_steps` over which ε decays exponentially from start to end.
    pub epsilon_decay_fraction: f64,
    /// Of the exploring decisions (probability ε), the fraction that take the slot heuristic's
    /// action instead of a uniform one. 0 (the default, and DESIGN's method) is plain ε-greedy; more
    /// puts bridged configurations in the replay early, which uniform exploration almost never
    /// reaches (not one of DESIGN §7's experiments: a diagnostic of exploration against learning).
    pub explore_slot_fraction: f64,
    /// Share of training episodes that are *demonstrations*: every agent of the arena flies the
    /// slot heuristic for the whole episode, and its transitions are marked as the
    /// demonstrator's (learning from demonstrations, Hester et al. 2018's DQfD; not one of
    /// DESIGN §7's experiments); which ones, [`Demonstrations`] decides. 0 (the default): none.
    pub demonstration_episodes: f64,
    /// Of a demonstration's decisions, the share where the demonstrator takes a uniformly random
    /// action instead (not marked as demonstrated), as DART (Laskey et al., 2017) injects noise
    /// into demonstrations: the replay then holds the states an erring policy reaches and the
    /// demonstrator's way back from them, and the last action alone no longer predicts the
    /// demonstrator's next one (imitation's copycat shortcut: the heuristic mostly repeats its
    /// move, and the observation holds the last action). 0 (the default): none.
    pub demonstration_noise: f64,
    /// Weight λ of DQfD's large-margin loss on the demonstrated steps,
    /// `max_a [Q(s, a) + margin · (a ≠ a_E)] − Q(s, a_E)`, which ranks the demonstrator's action
    /// `a_E` above every other by `large_margin`: the TD loss alone values where the
    /// demonstrator goes but not which action leads there. 0 (the default): no such loss.
    pub large_margin_weight: f64,
    /// The margin of that loss, in the units of the scaled Q-values (DQfD: 0.8 with rewards
    /// clipped to ±1, about the scale of a bridged step after `reward_scale`).
    pub large_margin: f64,
    /// Weight of the self-imitation loss (lower-bound Q-learning): each trained step's value is
    /// raised toward the discounted return its episode actually got, where that is higher. A
    /// return the agents once reached bounds the best value from below, so a rare bridge found
    /// by exploration lifts the values along its whole episode at once rather than `n_step`
    /// steps per target update. It learns from the policy's own episodes only, no prior
    /// knowledge. 0 (the default): no such loss.
    pub self_imitation_weight: f64,
    /// What the learner makes of an episode that reaches `task.episode_steps` (see
    /// [`TimeLimit`]).
    pub time_limit: TimeLimit,
    /// Whether the agents' values are learned each alone or mixed (see [`Mixing`]).
    pub mixing: Mixing,
    /// Width of QMIX's mixing layer and of its hypernetworks' hidden layer (`mixing = "qmix"`).
    pub mixer_embed: usize,
    /// Weight of the loss on a step whose target is below its Q-value (a negative TD error),
    /// in `(0, 1]`. 1 is the plain loss (DESIGN §7). Less makes the learners *hysteretic*
    /// (Matignon et al. 2007; Omidshafiei et al. 2017's Dec-HDRQN): an agent lowers a value
    /// more slowly than it raises it, so a move that bridges when the teammates play along is
    /// not unlearned each time an exploring teammate did not, the independent learners' trap
    /// called relative overgeneralisation.
    pub negative_td_weight: f64,
    /// Gradient steps between weight pushes to the agents.
    pub weights_every: u64,
    /// Gradient steps between checkpoints.
    pub checkpoint_every: u64,
    /// Rewards are multiplied by this for training (the path bonus of 100 would otherwise dwarf
    /// the per-step shaping and make Huber losses saturate); returns are reported unscaled.
    pub reward_scale: f64,
    /// ε of evaluation (0: greedy).
    pub eval_epsilon: f64,
    /// Base seed of evaluation episodes; evaluation refuses seeds that training used.
    pub eval_seed: u64,
    /// Seed of the network's initialisation and of the replay's sampling.
    pub seed: u64,
    /// The arena's side widening with the policy's own coverage (`[learning.curriculum]`; off
    /// by default).
    pub curriculum: CurriculumConfig,
}

impl Default for LearningConfig {
    fn default() -> Self {
        Self {
            env_steps: 1_000_000,
            learning_rate: 1e-3,
            learning_rate_end: None,
            gamma: 0.99,
            n_step: 4,
            burn_in: 8,
            train_steps: 16,
            batch_size: 32,
            replay_capacity: 100_000,
            learning_starts: 5_000,
            env_steps_per_gradient_step: 10.0,
            pace_lead: 32,
            target_update: 500,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_fraction: 0.6,
            explore_slot_fraction: 0.0,
            demonstration_episodes: 0.0,
            demonstration_noise: 0.0,
            large_margin_weight: 0.0,
            large_margin: 0.8,
            self_imitation_weight: 0.0,
            time_limit: TimeLimit::Terminal,
            mixing: Mixing::Independent,
            mixer_embed: 32,
            negative_td_weight: 1.0,
            weights_every: 50,
            checkpoint_every: 1_000,
            reward_scale: 0.01,
            eval_epsilon: 0.0,
            eval_seed: 0xE7A1_u64 << 32,
            seed: 0,
            curriculum: CurriculumConfig::default(),
        }
    }
}

/// How the end of an episode by its length enters the learner's targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeLimit {
    /// The last step is a terminal state, like any other end. As the observation does not show
    /// the time left, the same observation then has targets that differ by up to the whole
    /// discounted future. The default, because [`Cut`](Self::Cut) did not learn measurably
    /// better (docs/RESULTS.md, "The time limit").
    #[default]
    Terminal,
    /// The episode was cut, not ended: the world would have gone on. A step whose n-step return
    /// reaches past the cut has no target and gets no loss. An episode that ends earlier (by a
    /// trigger, under `truncate_on_trigger`) still ends in a terminal state.
    Cut,
}

/// How the agents' Q-values enter the loss. Either way every agent acts on its own `Q_i` from its
/// own observation: only the training target differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mixing {
    /// Independent Q-learning (DESIGN §7): each agent's transition is its own sample, and `Q_i`
    /// is fitted to the team reward, whatever its teammates did.
    #[default]
    Independent,
    /// Value decomposition (VDN; Sunehag et al., 2018), not DESIGN §7's method: the agents of an
    /// arena are sampled together and `Σ_i Q_i` is fitted to the sum of their rewards, so each
    /// `Q_i` learns its own share of the team's value rather than the teammates' noise. Each
    /// sample is `N` windows, so a `batch_size` of `b` trains `b × N` windows.
    Vdn,
    /// QMIX (Rashid et al., 2018), not DESIGN §7's method: as [`Vdn`](Self::Vdn), but the team's
    /// value is a monotonic network of the `Q_i` whose weights the learner computes from the joint
    /// state (every agent's own node), so an agent's share may depend on where the others are.
    /// The mixer is the learner's alone.
    Qmix,
}

impl Mixing {
    /// Agents whose transitions form one sample: 1 for independent learners, else all `agents`.
    pub fn group(self, agents: usize) -> usize {
        match self {
            Self::Independent => 1,
            Self::Vdn | Self::Qmix => agents,
        }
    }
}

/// A learning parameter out of range: `(field, value, bound)`.
pub type OutOfRange = (&'static str, String, &'static str);

impl LearningConfig {
    /// The demonstration episodes of a run seeded `seed` (see `demonstration_episodes`).
    pub fn demonstrations(&self, seed: u64) -> Demonstrations {
        Demonstrations {
            share: self.demonstration_episodes,
            noise: self.demonstration_noise,
            seed,
        }
    }

    /// Checks every field; the first out of range is named.
    pub fn validate(&self) -> Result<(), OutOfRange> {
        let positive = [
            ("learning.learning_rate", self.learning_rate),
            (
                "learning.env_steps_per_gradient_step",
                self.env_steps_per_gradient_step,
            ),
            ("learning.reward_scale", self.reward_scale),
        ];
        let shares = [
            ("learning.gamma", self.gamma),
            ("learning.epsilon_start", self.epsilon_start),
            (
                "learning.epsilon_decay_fraction",
                self.epsilon_decay_fraction,
            ),
            ("learning.eval_epsilon", self.eval_epsilon),
            ("learning.explore_slot_fraction", self.explore_slot_fraction),
            (
                "learning.demonstration_episodes",
                self.demonstration_episodes,
            ),
            ("learning.demonstration_noise", self.demonstration_noise),
        ];
        let non_negative = [
            ("learning.large_margin_weight", self.large_margin_weight),
            ("learning.large_margin", self.large_margin),
            ("learning.self_imitation_weight", self.self_imitation_weight),
        ];
        let counts = [
            ("learning.env_steps", self.env_steps),
            ("learning.n_step", self.n_step as u64),
            ("learning.train_steps", self.train_steps as u64),
            ("learning.batch_size", self.batch_size as u64),
            ("learning.mixer_embed", self.mixer_embed as u64),
            ("learning.target_update", self.target_update),
            ("learning.weights_every", self.weights_every),
            ("learning.checkpoint_every", self.checkpoint_every),
        ];
        let failed =
            |name, value: &dyn std::fmt::Display, bound| Err((name, value.to_string(), bound));
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return failed(name, &v, "> 0");
            }
        }
        for (name, v) in shares {
            if !(0.0..=1.0).contains(&v) {
                return failed(name, &v, "in [0, 1]");
            }
        }
        for (name, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return failed(name, &v, "≥ 0");
            }
        }
        for (name, v) in counts {
            if v < 1 {
                return failed(name, &v, "≥ 1");
            }
        }
        if let Some(end) = self.learning_rate_end
            && !(end > 0.0 && end <= self.learning_rate)
        {
            return failed("learning.learning_rate_end", &end, "in (0, learning_rate]");
        }
        if self.replay_capacity < 1000 {
            return failed("learning.replay_capacity", &self.replay_capacity, "≥ 1000");
        }
        if !(self.negative_td_weight > 0.0 && self.negative_td_weight <= 1.0) {
            return failed(
                "learning.negative_td_weight",
                &self.negative_td_weight,
                "in (0, 1]",
            );
        }
        if !(self.epsilon_end > 0.0 && self.epsilon_end <= self.epsilon_start) {
            return failed(
                "learning.epsilon_end",
                &self.epsilon_end,
                "in (0, epsilon_start]",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_bad_values_are_named() {
        assert!(LearningConfig::default().validate().is_ok());
        let bad = LearningConfig {
            gamma: 1.5,
            ..LearningConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "learning.gamma");
    }
}
