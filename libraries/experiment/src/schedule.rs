//! Every schedule of a training, from its configuration and counters alone: ε and the learning
//! rate over the environment steps, and what the learner does next (train, push weights, sync the
//! target, checkpoint, stop, let the world run on). Pure, so the cadences are tested without a
//! network or a clock.

use crate::LearningConfig;

impl LearningConfig {
    /// ε after `env_steps` environment steps: exponential decay from start to end over
    /// `epsilon_decay_fraction` of training, then flat.
    pub fn epsilon(&self, env_steps: u64) -> f64 {
        let horizon = self.epsilon_decay_fraction * self.env_steps as f64;
        if horizon <= 0.0 || env_steps as f64 >= horizon {
            return self.epsilon_end;
        }
        let progress = env_steps as f64 / horizon;
        self.epsilon_start * (self.epsilon_end / self.epsilon_start).powf(progress)
    }

    /// This training's first `env_steps` environment steps as a training of their own: ε and the
    /// learning rate follow exactly the schedules they have here, and the run ends there. The
    /// ε decay is re-expressed over the shorter run (its end value is where this one's decay has
    /// come by then, or its own end if the decay is over), and so is the rate's.
    pub fn cut_at(&self, env_steps: u64) -> Self {
        let mut cut = self.clone();
        cut.env_steps = env_steps;
        let decay = self.epsilon_decay_fraction * self.env_steps as f64;
        if (env_steps as f64) < decay {
            cut.epsilon_decay_fraction = 1.0;
            cut.epsilon_end = self.epsilon(env_steps);
        } else {
            cut.epsilon_decay_fraction = decay / env_steps as f64;
        }
        cut.learning_rate_end = self
            .learning_rate_end
            .map(|_| self.learning_rate_at(env_steps));
        cut
    }

    /// The learning rate after `env_steps` environment steps (see `learning_rate_end`).
    pub fn learning_rate_at(&self, env_steps: u64) -> f64 {
        let Some(end) = self.learning_rate_end else {
            return self.learning_rate;
        };
        let progress = (env_steps as f64 / self.env_steps as f64).min(1.0);
        self.learning_rate * (end / self.learning_rate).powf(progress)
    }

    /// Gradient steps due after `env_steps` environment steps.
    pub fn gradient_steps_due(&self, env_steps: u64) -> u64 {
        if env_steps < self.learning_starts {
            return 0;
        }
        ((env_steps - self.learning_starts) as f64 / self.env_steps_per_gradient_step) as u64
    }
}

/// The learner's counters.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    /// Environment steps, all sessions: see [`session_env_steps`] for this session's.
    pub env_steps: u64,
    /// Gradient steps taken (all sessions).
    pub gradient_steps: u64,
    /// Sequences the replay can sample from (transitions in complete episodes).
    pub replay_len: usize,
}

/// This session's environment steps: the transitions received divided by the number of agents
/// (each environment step yields one transition per agent), or what a held world last said it
/// simulated, whichever is more. Transitions can be lost on the way; the world's count cannot,
/// and a learner that counted fewer steps than the world ran would wait for data the world,
/// held by that learner's pace, never sends.
pub fn session_env_steps(transitions_received: u64, agents: u64, world_simulated: u64) -> u64 {
    (transitions_received / agents.max(1)).max(world_simulated)
}

/// After a gradient step, what else is due.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AfterStep {
    /// Sync the target network.
    pub sync_target: bool,
    /// Push the weights to the agents.
    pub push_weights: bool,
    /// Write a checkpoint.
    pub checkpoint: bool,
}

/// Whether a gradient step is due now: the replay holds a batch's worth, and the environment is
/// ahead of the configured ratio.
pub fn train_due(config: &LearningConfig, c: &Counters) -> bool {
    replay_ready(config, c) && c.gradient_steps < config.gradient_steps_due(c.env_steps)
}

fn replay_ready(config: &LearningConfig, c: &Counters) -> bool {
    c.replay_len >= config.batch_size * (config.burn_in + config.train_steps + config.n_step)
}

/// The environment steps (all sessions) the world may reach before it waits for the learner, or
/// `None` if it never waits (`pace_lead` 0).
///
/// It runs `pace_lead` gradient steps' worth ahead of the ratio. The lead is never less than two
/// rounds of `arenas` plus one ratio: the last round's transitions reach the learner only once the
/// world has begun the next decision step (they carry its reward), so with a smaller lead a
/// learner that has caught up could still hold the world, waiting for data the world cannot send.
/// While the replay cannot fill a batch the learner has nothing to do but wait for data, so the
/// allowance follows the data alone.
pub fn env_step_allowance(config: &LearningConfig, c: &Counters, arenas: usize) -> Option<u64> {
    if config.pace_lead == 0 {
        return None;
    }
    let ratio = config.env_steps_per_gradient_step;
    let lead = ((config.pace_lead as f64 * ratio).ceil() as u64)
        .max(2 * arenas as u64 + ratio.ceil() as u64);
    if !replay_ready(config, c) {
        return Some(c.env_steps + lead);
    }
    // Where `gradient_steps` were due, then the lead.
    Some(config.learning_starts + (c.gradient_steps as f64 * ratio).ceil() as u64 + lead)
}

/// What is due after gradient step number `gradient_steps` (counted from 1).
pub fn after_step(config: &LearningConfig, gradient_steps: u64) -> AfterStep {
    AfterStep {
        sync_target: gradient_steps.is_multiple_of(config.target_update),
        push_weights: gradient_steps.is_multiple_of(config.weights_every),
        checkpoint: gradient_steps.is_multiple_of(config.checkpoint_every),
    }
}

/// The run has its environment steps.
pub fn finished(config: &LearningConfig, c: &Counters) -> bool {
    c.env_steps >= config.env_steps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_training_keeps_the_schedules_it_had() {
        let full = LearningConfig {
            learning_rate_end: Some(1e-4),
            ..LearningConfig::default()
        };
        for cut_at in [400_000, 600_000, 800_000] {
            let cut = full.cut_at(cut_at);
            assert_eq!(cut.env_steps, cut_at);
            for t in (0..cut_at).step_by(997) {
                let (e, c) = (full.epsilon(t), cut.epsilon(t));
                assert!(
                    (e - c).abs() < 1e-12 * e,
                    "ε at {t} of {cut_at}: {e} against {c}"
                );
                let (e, c) = (full.learning_rate_at(t), cut.learning_rate_at(t));
                assert!(
                    (e - c).abs() < 1e-12 * e,
                    "rate at {t} of {cut_at}: {e} against {c}"
                );
            }
        }
        // 400k of 1M: ε has come to 0.05^(4/6), the rate to 1e-3 · 0.1^0.4.
        let cut = full.cut_at(400_000);
        assert!((cut.epsilon_end - 0.135_720_880_829_745_34).abs() < 1e-12);
        assert!((cut.learning_rate_end.unwrap() - 3.981_071_705_534_972e-4).abs() < 1e-15);
        // The control: shortening env_steps alone compresses both schedules.
        let mut short = full.clone();
        short.env_steps = 400_000;
        assert!(short.epsilon(200_000) < 0.5 * full.epsilon(200_000));
        // A constant rate stays constant.
        assert_eq!(
            LearningConfig::default().cut_at(1000).learning_rate_end,
            None
        );
    }

    #[test]
    fn epsilon_decays_exponentially_then_holds() {
        let c = LearningConfig::default();
        assert!((c.epsilon(0) - 1.0).abs() < 1e-12);
        let mid = c.epsilon(300_000);
        assert!(
            (mid - 0.05f64.sqrt()).abs() < 1e-9,
            "halfway is the geometric mean: {mid}"
        );
        assert!((c.epsilon(600_000) - 0.05).abs() < 1e-12);
        assert!((c.epsilon(999_999) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_learning_rate_decays_only_when_asked() {
        let constant = LearningConfig::default();
        assert!((constant.learning_rate_at(700_000) - 1e-3).abs() < 1e-15);
        let decaying = LearningConfig {
            learning_rate_end: Some(1e-4),
            ..LearningConfig::default()
        };
        assert!((decaying.learning_rate_at(0) - 1e-3).abs() < 1e-15);
        let mid = decaying.learning_rate_at(500_000);
        assert!(
            (mid - 1e-7f64.sqrt()).abs() < 1e-12,
            "geometric mean: {mid}"
        );
        assert!((decaying.learning_rate_at(1_000_000) - 1e-4).abs() < 1e-15);
        assert!(
            (decaying.learning_rate_at(2_000_000) - 1e-4).abs() < 1e-15,
            "holds"
        );
        let rising = LearningConfig {
            learning_rate_end: Some(1e-2),
            ..LearningConfig::default()
        };
        assert_eq!(
            rising.validate().map_err(|e| e.0),
            Err("learning.learning_rate_end")
        );
    }

    #[test]
    fn gradient_steps_follow_the_environment() {
        let c = LearningConfig::default();
        assert_eq!(c.gradient_steps_due(4_999), 0);
        assert_eq!(c.gradient_steps_due(5_000), 0);
        assert_eq!(c.gradient_steps_due(15_000), 1_000);
    }

    #[test]
    fn training_waits_for_data_then_keeps_the_ratio() {
        let config = LearningConfig::default();
        let mut c = Counters {
            env_steps: 100_000,
            gradient_steps: 0,
            replay_len: 10,
        };
        assert!(!train_due(&config, &c), "replay too small");
        c.replay_len = 10_000;
        assert!(train_due(&config, &c));
        c.gradient_steps = config.gradient_steps_due(c.env_steps);
        assert!(
            !train_due(&config, &c),
            "ratio met: wait for the environment"
        );
    }

    #[test]
    fn the_world_waits_only_for_a_learner_behind_its_ratio() {
        let config = LearningConfig {
            pace_lead: 32,
            ..LearningConfig::default()
        };
        let ready = config.batch_size * (config.burn_in + config.train_steps + config.n_step);
        let lead = 320;
        // Before the replay can fill a batch the allowance follows the data.
        let mut c = Counters {
            env_steps: 20_000,
            gradient_steps: 0,
            replay_len: ready - 1,
        };
        assert_eq!(env_step_allowance(&config, &c, 64), Some(20_000 + lead));
        // Then the gradient steps: a learner 100 steps behind holds the world 1,000 env steps back.
        c.replay_len = ready;
        let due = config.gradient_steps_due(c.env_steps);
        c.gradient_steps = due - 100;
        let allowance = env_step_allowance(&config, &c, 64).unwrap();
        assert!(allowance < c.env_steps, "{allowance} ≥ {}", c.env_steps);
        // A learner that has caught up never holds the world short of its data in flight.
        for env_steps in [5_000, 5_009, 123_456, 999_999] {
            c.env_steps = env_steps;
            c.gradient_steps = config.gradient_steps_due(env_steps);
            for arenas in [1, 64, 512] {
                let allowance = env_step_allowance(&config, &c, arenas).unwrap();
                assert!(
                    allowance >= env_steps + 2 * arenas as u64,
                    "{env_steps} {arenas}"
                );
            }
        }
        let unpaced = LearningConfig {
            pace_lead: 0,
            ..config
        };
        assert_eq!(env_step_allowance(&unpaced, &c, 64), None);
    }

    #[test]
    fn lost_transitions_do_not_hold_a_world_that_says_how_far_it_ran() {
        let config = LearningConfig {
            pace_lead: 32,
            ..LearningConfig::default()
        };
        let (agents, world) = (3, 10_000);
        // The transitions of 800 of the world's steps never arrived (more than the lead of 320).
        let received = (world - 800) * agents;
        assert_eq!(session_env_steps(received, agents, 0), 9_200);
        let caught_up = |env_steps| Counters {
            env_steps,
            gradient_steps: config.gradient_steps_due(env_steps),
            replay_len: 10_000,
        };
        // Counting only what arrived, a learner that has caught up holds the world where it is,
        // and the world can send nothing more: both wait for good.
        let alone = env_step_allowance(&config, &caught_up(9_200), 64).unwrap();
        assert!(alone <= world, "{alone}");
        // With the held world's word it trains on and lets the world go on.
        let env_steps = session_env_steps(received, agents, world);
        assert_eq!(env_steps, world);
        let told = env_step_allowance(&config, &caught_up(env_steps), 64).unwrap();
        assert!(told > world, "{told}");
        // The world's word can be older than the transitions since: then they count.
        assert_eq!(session_env_steps(30_300, agents, world), 10_100);
    }

    #[test]
    fn cadences() {
        let config = LearningConfig::default();
        assert_eq!(
            after_step(&config, 1000),
            AfterStep {
                sync_target: true,
                push_weights: true,
                checkpoint: true
            }
        );
        assert_eq!(after_step(&config, 7), AfterStep::default());
        assert!(after_step(&config, 50).push_weights);
    }
}
