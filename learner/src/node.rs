//! The learner process's I/O shell: transitions and episode reports in, weights and dashboards
//! out, checkpoints on disk.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarmbridge_bus::Bus;
use swarmbridge_dashboard::{Dashboard, tags};
use swarmbridge_protocol::keys::Keys;
use swarmbridge_protocol::learning::{Pace, Progress, TransitionBatch, Weights};
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::swarm::{Control, Report};
use swarmbridge_qnet::checkpoint::{self, CheckpointState};
use swarmbridge_qnet::{Mixer, MixerConfig, QNetConfig, Trainer};
use swarmbridge_task::experiment::Experiment;
use swarmbridge_task::learning::Demonstrations;
use swarmbridge_task::observation::ObservationLayout;
use swarmbridge_task::{Mixing, TimeLimit};

use crate::replay::{Replay, Shape};
use crate::schedule::{self, Counters};
use crate::streams::Streams;

/// The checkpoint directory inside a run directory.
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// How often the dashboard gets the slow-moving scalars (ε, rates, counts).
const DASHBOARD_EVERY: Duration = Duration::from_secs(2);

/// How often the learner repeats an unchanged pace (the select below wakes at least every 200 ms).
const PACE_REPEAT: Duration = Duration::from_millis(500);

/// An agent whose transitions stop this long while the others' arrive is warned about ...
const STREAM_QUIET: Duration = Duration::from_secs(10);
/// ... and this long ends the training: its data would be missing from the rest of the run.
const STREAM_LOST: Duration = Duration::from_secs(60);
/// "The others' arrive": one was heard within this.
const STREAM_FRESH: Duration = Duration::from_secs(2);

/// Per-agent transition accounting: what it says it sent against what arrived.
#[derive(Debug, Default, Clone, Copy)]
struct Sender {
    /// `sent_total` before the first batch this session heard (sent while no learner listened).
    baseline: u64,
    /// The latest `sent_total`.
    latest: u64,
    received: u64,
}

/// The session's counts for the dashboard and the log.
#[derive(Debug, Default)]
struct Accounting {
    senders: BTreeMap<AgentId, Sender>,
    refused: u64,
    /// Received transitions marked as demonstrated.
    demonstrated: u64,
    /// Newest weights version a received transition was acted with.
    acting_version: u64,
}

impl Accounting {
    fn record(&mut self, batch: &TransitionBatch) {
        let n = batch.items.len() as u64;
        let s = self.senders.entry(batch.agent).or_insert_with(|| {
            let baseline = batch.sent_total.saturating_sub(n);
            if baseline > 0 {
                tracing::warn!(
                    agent = batch.agent,
                    unheard = baseline,
                    "the first transitions heard from this agent follow others never received"
                );
            }
            Sender {
                baseline,
                ..Sender::default()
            }
        });
        s.latest = s.latest.max(batch.sent_total);
        s.received += n;
        self.demonstrated += batch.items.iter().filter(|t| t.demonstrated).count() as u64;
        if let Some(v) = batch.items.iter().map(|t| t.weights_version).max() {
            self.acting_version = self.acting_version.max(v);
        }
    }
    fn sent(&self) -> u64 {
        self.senders.values().map(|s| s.latest - s.baseline).sum()
    }
    fn received(&self) -> u64 {
        self.senders.values().map(|s| s.received).sum()
    }
    fn dropped(&self) -> u64 {
        self.sent().saturating_sub(self.received())
    }
}

/// Trains until the experiment's environment steps are done (or the world finishes, or the
/// launcher says stop), writing `run_dir/checkpoint`, `run_dir/metrics.jsonl` and
/// `run_dir/tensorboard/`. With `resume`, continues from the checkpoint in `run_dir`.
pub async fn run(
    bus: &Bus,
    keys: &Keys,
    experiment: &Experiment,
    run_dir: &Path,
    resume: bool,
) -> Result<()> {
    // One core per process: the swarm's processes share the machine's cores.
    tch::set_num_threads(1);
    let l = &experiment.learning;
    let layout = ObservationLayout::new(&experiment.task);
    let config = QNetConfig::for_layout(&layout);
    let agents = experiment.task.agents as u64;
    let checkpoint_dir = run_dir.join(CHECKPOINT_DIR);
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;

    let group = l.mixing.group(experiment.task.agents);
    let mixer_config = (l.mixing == Mixing::Qmix).then(|| MixerConfig {
        agents: group,
        state_features: group * config.node_features,
        embed: l.mixer_embed,
    });
    let (mut trainer, mut state) = if resume {
        let mut state = checkpoint::load_state(&checkpoint_dir)
            .with_context(|| format!("resuming from {}", checkpoint_dir.display()))?;
        state.sessions += 1;
        let online = checkpoint::load_online(&checkpoint_dir, &config)?;
        let target = checkpoint::load_target(&checkpoint_dir, &config)?;
        let trainer = Trainer::try_from_nets(online, target, l.learning_rate)?;
        let trainer = match (checkpoint::load_mixers(&checkpoint_dir)?, mixer_config) {
            (Some((mixer, target)), Some(want)) if mixer.config() == &want => {
                trainer.with_mixer(mixer, target, l.learning_rate)?
            }
            (None, None) => trainer,
            (found, want) => anyhow::bail!(
                "{}: the checkpoint's mixer is {:?}, this experiment's {want:?}",
                checkpoint_dir.display(),
                found.as_ref().map(|(m, _)| m.config())
            ),
        };
        tracing::info!(
            gradient_steps = state.gradient_steps,
            env_steps = state.env_steps,
            session = state.sessions,
            "resumed from the checkpoint"
        );
        (trainer, state)
    } else {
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
        (trainer, state)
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
    let mut replay = Replay::new(shape, l.replay_capacity, l.reward_scale, cut_at, group);
    let mut rng = ChaCha8Rng::seed_from_u64(l.seed ^ state.gradient_steps);
    let params = swarmbridge_qnet::DqnParams {
        gamma: l.gamma,
        n_step: l.n_step,
        huber_delta: 1.0,
        group,
        negative_td_weight: l.negative_td_weight,
        large_margin_weight: l.large_margin_weight,
        large_margin: l.large_margin,
    };
    let demonstrations = experiment.demonstrations();
    let mut dashboard = Dashboard::create(run_dir).context("opening the dashboard logs")?;

    let mut transitions = bus
        .subscribe::<TransitionBatch>(&keys.learner_inbox())
        .await?;
    let mut reports = bus.subscribe::<Report>(&keys.report()).await?;
    let mut control = bus.subscribe::<Control>(&keys.control()).await?;
    let mut progress = bus.subscribe::<Progress>(&keys.progress()).await?;
    let _token = bus.token(&keys.alive_learner()).await?;

    let session_start = Instant::now();
    let mut streams = Streams::new(experiment.task.agents, session_start);
    let wall_before = state.wall_clock_s;
    let env_before = state.env_steps;
    let received_before = state.transitions_received;
    let mut accounting = Accounting::default();
    let mut last_dashboard = Instant::now();
    let mut last_log = Instant::now();
    let mut env_at_last_dashboard = state.env_steps;
    let mut loss_sum = 0.0;
    let mut td_sum = 0.0;
    let mut loss_count = 0u32;
    let mut paced_to = 0u64;
    // What a held world last said it simulated, this session.
    let mut world_simulated = 0u64;
    let mut last_pace = Instant::now();

    let push = |bus: &Bus, trainer: &Trainer, state: &mut CheckpointState| {
        state.weights_version += 1;
        let bytes = trainer.online().to_bytes();
        let version = state.weights_version;
        let gradient_steps = state.gradient_steps;
        let epsilon = l.epsilon(state.env_steps);
        let bus = bus.clone();
        let key = keys.weights();
        async move {
            let weights = Weights {
                version,
                gradient_steps,
                epsilon,
                bytes: bytes?,
            };
            bus.put(&key, &weights).await?;
            anyhow::Ok(())
        }
    };
    push(bus, &trainer, &mut state).await?;
    tracing::info!(
        env_steps = l.env_steps,
        mixing = ?l.mixing,
        agents_per_sample = group,
        negative_td_weight = l.negative_td_weight,
        large_margin_weight = l.large_margin_weight,
        demonstration_episodes = l.demonstration_episodes,
        "learner ready"
    );

    let stop = loop {
        // Everything that arrived, before deciding what to do.
        while let Some((key, batch)) = transitions.try_recv() {
            take_batch(&key, &batch, &mut replay, &mut accounting, &mut streams);
        }
        while let Some((_, p)) = progress.try_recv() {
            world_simulated = world_simulated.max(p.env_steps);
        }
        let mut world_done = false;
        while let Some((_, report)) = reports.try_recv() {
            world_done |= record_report(&report, &demonstrations, &mut dashboard, &mut state);
        }
        if world_done {
            break "the world finished every episode";
        }
        state.transitions_received = received_before + accounting.received();
        state.env_steps = env_before
            + schedule::session_env_steps(accounting.received(), agents, world_simulated);
        state.wall_clock_s = wall_before + session_start.elapsed().as_secs_f64();
        let counters = Counters {
            env_steps: state.env_steps,
            gradient_steps: state.gradient_steps,
            replay_len: replay.len(),
        };
        if schedule::finished(l, &counters) {
            break "the environment steps are done";
        }
        // The world counts this session's steps only. Sent again now and then: a pace lost under
        // congestion would otherwise hold a world whose learner waits for its data.
        if let Some(allowance) = schedule::env_step_allowance(l, &counters, experiment.run.arenas)
            .map(|a| a.saturating_sub(env_before))
            && (allowance > paced_to || last_pace.elapsed() >= PACE_REPEAT)
        {
            paced_to = paced_to.max(allowance);
            let pace = Pace {
                env_steps: paced_to,
            };
            bus.put(&keys.pace(), &pace).await?;
            last_pace = Instant::now();
        }
        if last_dashboard.elapsed() >= DASHBOARD_EVERY {
            let dt = last_dashboard.elapsed().as_secs_f64();
            let step = state.env_steps;
            let scalars = [
                (tags::TRAIN_EPSILON, l.epsilon(step)),
                (tags::TRAIN_LEARNING_RATE, l.learning_rate_at(step)),
                (
                    tags::ENV_STEPS_PER_S,
                    (step - env_at_last_dashboard) as f64 / dt,
                ),
                (tags::GRADIENT_STEPS, state.gradient_steps as f64),
                (tags::WEIGHTS_VERSION, state.weights_version as f64),
                (tags::WEIGHTS_ACTING, accounting.acting_version as f64),
                (tags::TRANSITIONS_SENT, accounting.sent() as f64),
                (tags::TRANSITIONS_RECEIVED, accounting.received() as f64),
                (tags::TRANSITIONS_DROPPED, accounting.dropped() as f64),
                (
                    tags::TRANSITIONS_DEMONSTRATED,
                    accounting.demonstrated as f64,
                ),
            ];
            for (tag, value) in scalars {
                dashboard.scalar(tag, step, value)?;
            }
            if loss_count > 0 {
                dashboard.scalar(tags::TRAIN_LOSS, step, loss_sum / f64::from(loss_count))?;
                dashboard.scalar(tags::TRAIN_TD_ERROR, step, td_sum / f64::from(loss_count))?;
                (loss_sum, td_sum, loss_count) = (0.0, 0.0, 0);
            }
            dashboard.flush()?;
            env_at_last_dashboard = step;
            last_dashboard = Instant::now();
        }
        if last_log.elapsed() >= Duration::from_secs(10) {
            tracing::info!(
                env_steps = state.env_steps,
                gradient_steps = state.gradient_steps,
                replay = replay.len(),
                sent = accounting.sent(),
                received = accounting.received(),
                dropped = accounting.dropped(),
                refused = accounting.refused,
                paced_to,
                world_simulated,
                "progress"
            );
            let quiet = streams.quiet(Instant::now(), STREAM_QUIET, STREAM_FRESH);
            for &(agent, quiet_for) in &quiet {
                tracing::warn!(
                    agent,
                    ?quiet_for,
                    "no transitions from this agent while the others' arrive: its link to the \
                     learner may be broken"
                );
            }
            if let Some(&(agent, quiet_for)) = quiet.iter().find(|(_, d)| *d >= STREAM_LOST) {
                state.wall_clock_s = wall_before + session_start.elapsed().as_secs_f64();
                checkpoint::save(&checkpoint_dir, &trainer, &state)?;
                anyhow::bail!(
                    "agent {agent} has sent no transitions for {quiet_for:?} while the others have: \
                     its link to the learner is broken, and the rest of the run would miss its \
                     data. The checkpoint is written: continue with --resume {}",
                    run_dir.display()
                );
            }
            last_log = Instant::now();
        }
        if schedule::train_due(l, &counters) {
            let Some(window) =
                replay.sample(&mut rng, l.batch_size, l.burn_in, l.train_steps, l.n_step)
            else {
                continue;
            };
            let batch =
                crate::batch::to_sequence_batch(&config, &window, l.burn_in, l.train_steps)?;
            if l.learning_rate_end.is_some() {
                trainer.set_lr(l.learning_rate_at(state.env_steps));
            }
            let stats = trainer.train_step(&batch, &params)?;
            loss_sum += stats.loss;
            td_sum += stats.td_abs;
            loss_count += 1;
            state.gradient_steps += 1;
            let due = schedule::after_step(l, state.gradient_steps);
            if due.sync_target {
                trainer.sync_target()?;
            }
            if due.push_weights {
                push(bus, &trainer, &mut state).await?;
            }
            if due.checkpoint {
                checkpoint::save(&checkpoint_dir, &trainer, &state)?;
                tracing::info!(gradient_steps = state.gradient_steps, "checkpoint written");
            }
            continue;
        }
        tokio::select! {
            batch = transitions.recv() => match batch {
                Some((key, batch)) => take_batch(&key, &batch, &mut replay, &mut accounting, &mut streams),
                None => break "the Zenoh session closed",
            },
            report = reports.recv() => match report {
                Some((_, report)) => if record_report(&report, &demonstrations, &mut dashboard, &mut state) {
                    break "the world finished every episode";
                },
                None => break "the Zenoh session closed",
            },
            command = control.recv() => {
                if matches!(command, Some((_, Control::Shutdown)) | None) {
                    break "the launcher said stop";
                }
            }
            Some((_, p)) = progress.recv() => world_simulated = world_simulated.max(p.env_steps),
            () = tokio::time::sleep(Duration::from_millis(200)) => {}
        }
    };
    // The select may take the world's `Done` before the progress it sent just ahead of it.
    while let Some((_, p)) = progress.try_recv() {
        world_simulated = world_simulated.max(p.env_steps);
    }
    state.env_steps =
        env_before + schedule::session_env_steps(accounting.received(), agents, world_simulated);
    state.wall_clock_s = wall_before + session_start.elapsed().as_secs_f64();
    checkpoint::save(&checkpoint_dir, &trainer, &state)?;
    push(bus, &trainer, &mut state).await?;
    dashboard.flush()?;
    tracing::info!(
        why = stop,
        env_steps = state.env_steps,
        gradient_steps = state.gradient_steps,
        wall_clock_s = state.wall_clock_s,
        sent = accounting.sent(),
        received = accounting.received(),
        dropped = accounting.dropped(),
        "training finished; final checkpoint written"
    );
    Ok(())
}

fn take_batch(
    key: &str,
    batch: &TransitionBatch,
    replay: &mut Replay,
    accounting: &mut Accounting,
    streams: &mut Streams,
) {
    if Keys::trailing_agent(key) != Some(batch.agent) {
        tracing::warn!(%key, agent = batch.agent, "transitions under another agent's key; dropped");
        return;
    }
    accounting.record(batch);
    streams.heard(usize::from(batch.agent), Instant::now());
    for t in &batch.items {
        if let Err(why) = replay.push(batch.agent, t) {
            accounting.refused += 1;
            tracing::debug!(agent = batch.agent, arena = t.arena, %why, "transition not stored");
        }
    }
}

/// Logs finished episodes, a demonstration's under `demonstration/*`; true when the world
/// reports every episode done.
fn record_report(
    report: &Report,
    demonstrations: &Demonstrations,
    dashboard: &mut Dashboard,
    state: &mut CheckpointState,
) -> bool {
    match report {
        Report::Episodes(list) => {
            for e in list {
                state.episodes += 1;
                let step = state.env_steps;
                let names = if demonstrations.includes(usize::from(e.arena), e.episode) {
                    [
                        tags::DEMONSTRATION_RETURN,
                        tags::DEMONSTRATION_COVERAGE,
                        tags::DEMONSTRATION_INTERVENTIONS,
                        tags::DEMONSTRATION_SAFETY_VIOLATIONS,
                    ]
                } else {
                    [
                        tags::EPISODE_RETURN,
                        tags::EPISODE_COVERAGE,
                        tags::EPISODE_INTERVENTIONS,
                        tags::EPISODE_SAFETY_VIOLATIONS,
                    ]
                };
                let values = [
                    e.episode_return,
                    e.coverage,
                    f64::from(e.interventions),
                    f64::from(e.safety_violations),
                ];
                let scalars = names.into_iter().zip(values);
                for (tag, value) in scalars {
                    if let Err(error) = dashboard.scalar(tag, step, value) {
                        tracing::warn!(%error, "dashboard write failed");
                    }
                }
            }
            false
        }
        Report::Done { .. } => true,
    }
}
