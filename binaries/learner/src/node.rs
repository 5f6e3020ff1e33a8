//! The learner process's I/O shell: transitions and episode reports in, weights and dashboards
//! out, checkpoints on disk. Its loop decides nothing itself: the schedules
//! ([`swarmbridge_experiment::schedule`]), the [`Accounting`], the [`Pacer`] and the [`Streams`]
//! are pure, and the loop only asks them and carries out what they say.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use swarmbridge_bus::Bus;
use swarmbridge_dashboard::{Dashboard, tags};
use swarmbridge_experiment::schedule::{self, Counters};
use swarmbridge_experiment::{Demonstrations, Experiment, LearningConfig, RunDir};
use swarmbridge_protocol::keys::Keys;
use swarmbridge_protocol::learning::{Pace, Progress, TransitionBatch, Weights};
use swarmbridge_protocol::swarm::{Control, Report};
use swarmbridge_qnet::checkpoint::{self, CheckpointState};
use swarmbridge_qnet::{TrainStats, Trainer};

use crate::accounting::Accounting;
use crate::pacing::Pacer;
use crate::replay::Replay;
use crate::session::{self, Session};
use crate::streams::Streams;

/// How often the dashboard gets the slow-moving scalars (ε, rates, counts).
const DASHBOARD_EVERY: Duration = Duration::from_secs(2);

/// How often the learner repeats an unchanged pace (the select below wakes at least every 200 ms).
const PACE_REPEAT: Duration = Duration::from_millis(500);

/// How often the learner logs its progress and checks the agents' streams.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// An agent whose transitions stop this long while the others' arrive is warned about ...
const STREAM_QUIET: Duration = Duration::from_secs(10);
/// ... and this long ends the training: its data would be missing from the rest of the run.
const STREAM_LOST: Duration = Duration::from_secs(60);
/// "The others' arrive": one was heard within this.
const STREAM_FRESH: Duration = Duration::from_secs(2);

/// Mean loss and TD error over the gradient steps since they were last logged.
#[derive(Debug, Default)]
struct LossMeans {
    loss: f64,
    td: f64,
    steps: u32,
}

impl LossMeans {
    fn add(&mut self, stats: &TrainStats) {
        self.loss += stats.loss;
        self.td += stats.td_abs;
        self.steps += 1;
    }

    /// The means, and a fresh start; `None` if no step was taken.
    fn take(&mut self) -> Option<(f64, f64)> {
        let taken = std::mem::take(self);
        (taken.steps > 0).then(|| {
            let n = f64::from(taken.steps);
            (taken.loss / n, taken.td / n)
        })
    }
}

/// The slow-moving scalars of the dashboard at `state`'s environment step; `env_rate`: the
/// environment steps per second since the last time.
fn periodic_scalars(
    l: &LearningConfig,
    state: &CheckpointState,
    accounting: &Accounting,
    env_rate: f64,
) -> [(&'static str, f64); 10] {
    let step = state.env_steps;
    [
        (tags::TRAIN_EPSILON, l.epsilon(step)),
        (tags::TRAIN_LEARNING_RATE, l.learning_rate_at(step)),
        (tags::ENV_STEPS_PER_S, env_rate),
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
    ]
}

/// Pushes the trainer's online weights to the agents as the next version.
async fn push_weights(
    bus: &Bus,
    keys: &Keys,
    l: &LearningConfig,
    trainer: &Trainer,
    state: &mut CheckpointState,
) -> Result<()> {
    state.weights_version += 1;
    let weights = Weights {
        version: state.weights_version,
        gradient_steps: state.gradient_steps,
        epsilon: l.epsilon(state.env_steps),
        bytes: trainer.online().to_bytes()?,
    };
    bus.put(&keys.weights(), &weights).await?;
    Ok(())
}

/// One gradient step on a window batch from the replay; `None` if the replay could not fill one.
fn train_step(session: &mut Session, l: &LearningConfig) -> Result<Option<TrainStats>> {
    let Some(window) = session.replay.sample(
        &mut session.rng,
        l.batch_size,
        l.burn_in,
        l.train_steps,
        l.n_step,
    ) else {
        return Ok(None);
    };
    let batch =
        crate::batch::to_sequence_batch(&session.config, &window, l.burn_in, l.train_steps)?;
    if l.learning_rate_end.is_some() {
        session
            .trainer
            .set_lr(l.learning_rate_at(session.state.env_steps));
    }
    let stats = session.trainer.train_step(&batch, &session.params)?;
    session.state.gradient_steps += 1;
    Ok(Some(stats))
}

/// Trains until the experiment's environment steps are done (or the world finishes, or the
/// launcher says stop), writing the run directory's checkpoint, metrics and TensorBoard files.
/// With `resume`, continues from the run directory's checkpoint.
pub async fn run(
    bus: &Bus,
    keys: &Keys,
    experiment: &Experiment,
    run_dir: &RunDir,
    resume: bool,
) -> Result<()> {
    // One core per process: the swarm's processes share the machine's cores.
    tch::set_num_threads(1);
    let l = &experiment.learning;
    let agents = experiment.task.agents as u64;
    let checkpoint_dir = run_dir.checkpoint();
    std::fs::create_dir_all(run_dir.root())
        .with_context(|| format!("creating {}", run_dir.root().display()))?;
    let mut session = session::open(experiment, &checkpoint_dir, resume)?;
    let demonstrations = experiment.demonstrations();
    let curriculum = experiment.learning.curriculum.enabled();
    let mut dashboard = Dashboard::create(run_dir.metrics(), run_dir.tensorboard())
        .context("opening the dashboard logs")?;

    let mut transitions = bus
        .subscribe::<TransitionBatch>(&keys.learner_inbox())
        .await?;
    let mut reports = bus.subscribe::<Report>(&keys.report()).await?;
    let mut control = bus.subscribe::<Control>(&keys.control()).await?;
    let mut progress = bus.subscribe::<Progress>(&keys.progress()).await?;
    let _token = bus.token(&keys.alive_learner()).await?;

    let session_start = Instant::now();
    let now_us = || session_start.elapsed().as_micros() as u64;
    let mut streams = Streams::new(experiment.task.agents, session_start);
    let wall_before = session.state.wall_clock_s;
    let env_before = session.state.env_steps;
    let received_before = session.state.transitions_received;
    let mut accounting = Accounting::default();
    let mut pacer = Pacer::new(PACE_REPEAT.as_micros() as u64);
    let mut losses = LossMeans::default();
    let mut last_dashboard = Instant::now();
    let mut last_log = Instant::now();
    let mut env_at_last_dashboard = session.state.env_steps;
    // What a held world last said it simulated, this session.
    let mut world_simulated = 0u64;

    push_weights(bus, keys, l, &session.trainer, &mut session.state).await?;
    tracing::info!(
        env_steps = l.env_steps,
        mixing = ?l.mixing,
        agents_per_sample = session.params.group,
        negative_td_weight = l.negative_td_weight,
        large_margin_weight = l.large_margin_weight,
        self_imitation_weight = l.self_imitation_weight,
        demonstration_episodes = l.demonstration_episodes,
        "learner ready"
    );

    let stop = loop {
        // Everything that arrived, before deciding what to do.
        while let Some((key, batch)) = transitions.try_recv() {
            take_batch(
                bus,
                keys,
                &key,
                &batch,
                &mut session.replay,
                &mut accounting,
                &mut streams,
            );
        }
        while let Some((_, p)) = progress.try_recv() {
            world_simulated = world_simulated.max(p.env_steps);
        }
        let mut world_done = false;
        while let Some((_, report)) = reports.try_recv() {
            world_done |= record_report(
                &report,
                &demonstrations,
                curriculum,
                &mut dashboard,
                &mut session.state,
            );
        }
        if world_done {
            break "the world finished every episode";
        }
        let state = &mut session.state;
        state.transitions_received = received_before + accounting.received();
        state.env_steps = env_before
            + schedule::session_env_steps(accounting.received(), agents, world_simulated);
        state.wall_clock_s = wall_before + session_start.elapsed().as_secs_f64();
        let counters = Counters {
            env_steps: state.env_steps,
            gradient_steps: state.gradient_steps,
            replay_len: session.replay.len(),
        };
        if schedule::finished(l, &counters) {
            break "the environment steps are done";
        }
        // The world counts this session's steps only.
        let allowance = schedule::env_step_allowance(l, &counters, experiment.run.arenas)
            .map(|a| a.saturating_sub(env_before));
        if let Some(env_steps) = pacer.due(allowance, now_us()) {
            bus.put(&keys.pace(), &Pace { env_steps }).await?;
        }
        if last_dashboard.elapsed() >= DASHBOARD_EVERY {
            let rate = (state.env_steps - env_at_last_dashboard) as f64
                / last_dashboard.elapsed().as_secs_f64();
            for (tag, value) in periodic_scalars(l, state, &accounting, rate) {
                dashboard.scalar(tag, state.env_steps, value)?;
            }
            if let Some((loss, td)) = losses.take() {
                dashboard.scalar(tags::TRAIN_LOSS, state.env_steps, loss)?;
                dashboard.scalar(tags::TRAIN_TD_ERROR, state.env_steps, td)?;
            }
            dashboard.flush()?;
            env_at_last_dashboard = state.env_steps;
            last_dashboard = Instant::now();
        }
        if last_log.elapsed() >= LOG_EVERY {
            tracing::info!(
                env_steps = state.env_steps,
                gradient_steps = state.gradient_steps,
                replay = session.replay.len(),
                sent = accounting.sent(),
                received = accounting.received(),
                dropped = accounting.dropped(),
                refused = accounting.refused,
                paced_to = pacer.paced_to(),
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
                checkpoint::save(&checkpoint_dir, &session.trainer, &session.state)?;
                anyhow::bail!(
                    "agent {agent} has sent no transitions for {quiet_for:?} while the others have: \
                     its link to the learner is broken, and the rest of the run would miss its \
                     data. The checkpoint is written: continue with --resume {}",
                    run_dir.root().display()
                );
            }
            last_log = Instant::now();
        }
        if schedule::train_due(l, &counters) {
            let Some(stats) = train_step(&mut session, l)? else {
                continue;
            };
            losses.add(&stats);
            let due = schedule::after_step(l, session.state.gradient_steps);
            if due.sync_target {
                session.trainer.sync_target()?;
            }
            if due.push_weights {
                push_weights(bus, keys, l, &session.trainer, &mut session.state).await?;
            }
            if due.checkpoint {
                checkpoint::save(&checkpoint_dir, &session.trainer, &session.state)?;
                tracing::info!(
                    gradient_steps = session.state.gradient_steps,
                    "checkpoint written"
                );
            }
            continue;
        }
        tokio::select! {
            batch = transitions.recv() => match batch {
                Some((key, batch)) => take_batch(bus, keys, &key, &batch, &mut session.replay, &mut accounting, &mut streams),
                None => break "the Zenoh session closed",
            },
            report = reports.recv() => match report {
                Some((_, report)) => if record_report(&report, &demonstrations, curriculum, &mut dashboard, &mut session.state) {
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
    let state = &mut session.state;
    state.env_steps =
        env_before + schedule::session_env_steps(accounting.received(), agents, world_simulated);
    state.wall_clock_s = wall_before + session_start.elapsed().as_secs_f64();
    checkpoint::save(&checkpoint_dir, &session.trainer, &session.state)?;
    push_weights(bus, keys, l, &session.trainer, &mut session.state).await?;
    dashboard.flush()?;
    let state = &session.state;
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
    bus: &Bus,
    keys: &Keys,
    key: &str,
    batch: &TransitionBatch,
    replay: &mut Replay,
    accounting: &mut Accounting,
    streams: &mut Streams,
) {
    if bus
        .from_agent(keys, key, batch.agent, streams.agents())
        .is_none()
    {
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

/// Logs finished episodes, a demonstration's under `demonstration/*` (and with `curriculum` the
/// arena's side and the band's top of the policy's own); true when the world reports every
/// episode done.
fn record_report(
    report: &Report,
    demonstrations: &Demonstrations,
    curriculum: bool,
    dashboard: &mut Dashboard,
    state: &mut CheckpointState,
) -> bool {
    match report {
        Report::Episodes(list) => {
            for e in list {
                state.episodes += 1;
                let step = state.env_steps;
                let demonstrated = demonstrations.includes(usize::from(e.arena), e.episode);
                if curriculum && !demonstrated {
                    for (tag, value) in [
                        (tags::EPISODE_ARENA_SIDE, e.arena_side),
                        (tags::EPISODE_TARGET_BAND_TOP, e.target_band_top),
                    ] {
                        if let Err(error) = dashboard.scalar(tag, step, value) {
                            tracing::warn!(%error, "dashboard write failed");
                        }
                    }
                }
                let names = if demonstrated {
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
