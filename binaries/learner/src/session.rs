//! A training session's set-up: the trainer and counters from the checkpoint (resumed) or fresh,
//! the replay and the loss's parameters, all from the experiment.

use anyhow::{Context, Result, bail};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarmbridge_experiment::{Experiment, Mixing, TimeLimit};
use swarmbridge_qnet::checkpoint::{self, CheckpointState};
use swarmbridge_qnet::{DqnParams, Mixer, MixerConfig, QNetConfig, Trainer};
use swarmbridge_task::observation::ObservationLayout;

use crate::replay::{Replay, Shape};

/// Everything the learner trains with.
pub struct Session {
    /// The network's sizes.
    pub config: QNetConfig,
    /// The networks (and mixers) and their optimiser.
    pub trainer: Trainer,
    /// The counters, as checkpointed.
    pub state: CheckpointState,
    /// The sequences replayed.
    pub replay: Replay,
    /// The loss's parameters.
    pub params: DqnParams,
    /// The replay's sampling.
    pub rng: ChaCha8Rng,
}

/// Opens the session of `experiment` on the checkpoint in `checkpoint_dir`: resumed from it, a
/// session later, or fresh.
pub fn open(
    experiment: &Experiment,
    checkpoint_dir: &std::path::Path,
    resume: bool,
) -> Result<Session> {
    let l = &experiment.learning;
    let layout = ObservationLayout::new(&experiment.task);
    let config = QNetConfig::for_layout(&layout);
    let group = l.mixing.group(experiment.task.agents);
    let mixer_config = (l.mixing == Mixing::Qmix).then(|| MixerConfig {
        agents: group,
        state_features: group * config.node_features,
        embed: l.mixer_embed,
    });
    let (trainer, state) = if resume {
        resumed(checkpoint_dir, &config, mixer_config, l.learning_rate)?
    } else {
        fresh(experiment, &config, mixer_config)?
    };
    let shape = Shape {
        max_nodes: layout.max_nodes(),
        node_features: layout.node_features(),
        edge_features: layout.edge_features(),
    };
    let cut_at = match l.time_limit {
        TimeLimit::Cut => Some(experiment.task.episode_steps),
        TimeLimit::Terminal => None,
    };
    let replay = Replay::new(
        shape,
        l.replay_capacity,
        l.reward_scale,
        l.gamma,
        cut_at,
        group,
    );
    let rng = ChaCha8Rng::seed_from_u64(l.seed ^ state.gradient_steps);
    let params = DqnParams {
        gamma: l.gamma,
        n_step: l.n_step,
        huber_delta: 1.0,
        group,
        negative_td_weight: l.negative_td_weight,
        large_margin_weight: l.large_margin_weight,
        large_margin: l.large_margin,
        self_imitation_weight: l.self_imitation_weight,
    };
    Ok(Session {
        config,
        trainer,
        state,
        replay,
        params,
        rng,
    })
}

fn resumed(
    dir: &std::path::Path,
    config: &QNetConfig,
    mixer_config: Option<MixerConfig>,
    learning_rate: f64,
) -> Result<(Trainer, CheckpointState)> {
    let mut state =
        checkpoint::load_state(dir).with_context(|| format!("resuming from {}", dir.display()))?;
    state.sessions += 1;
    let online = checkpoint::load_online(dir, config)?;
    let target = checkpoint::load_target(dir, config)?;
    let trainer = Trainer::try_from_nets(online, target, learning_rate)?;
    let mut trainer = match (checkpoint::load_mixers(dir)?, mixer_config) {
        (Some((mixer, target)), Some(want)) if mixer.config() == &want => {
            trainer.with_mixer(mixer, target, learning_rate)?
        }
        (None, None) => trainer,
        (found, want) => bail!(
            "{}: the checkpoint's mixer is {:?}, this experiment's {want:?}",
            dir.display(),
            found.as_ref().map(|(m, _)| m.config())
        ),
    };
    if !checkpoint::load_optimizer(dir, &mut trainer)? {
        tracing::warn!(
            "the checkpoint has no optimiser state (written before it was kept): Adam's moments \
             start afresh"
        );
    }
    tracing::info!(
        gradient_steps = state.gradient_steps,
        env_steps = state.env_steps,
        session = state.sessions,
        "resumed from the checkpoint"
    );
    Ok((trainer, state))
}

fn fresh(
    experiment: &Experiment,
    config: &QNetConfig,
    mixer_config: Option<MixerConfig>,
) -> Result<(Trainer, CheckpointState)> {
    let l = &experiment.learning;
    let state = CheckpointState {
        format: checkpoint::FORMAT,
        experiment: experiment.name.clone(),
        qnet: config.clone(),
        gradient_steps: 0,
        env_steps: 0,
        weights_version: 0,
        episodes: 0,
        transitions_received: 0,
        wall_clock_s: 0.0,
        mixer: mixer_config.clone(),
        sessions: 1,
    };
    let trainer = Trainer::try_new(config.clone(), l.seed as i64, l.learning_rate)?;
    let trainer = match mixer_config {
        Some(mixer) => {
            // Its own seed: the mixer's weights owe nothing to the network's.
            let mixer = Mixer::try_new(mixer, !(l.seed as i64))?;
            let target = mixer.try_clone()?;
            trainer.with_mixer(mixer, target, l.learning_rate)?
        }
        None => trainer,
    };
    Ok((trainer, state))
}
