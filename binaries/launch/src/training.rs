//! Training the shared Q-network in a run directory ([`RunDir`]): a world, N agents and a learner
//! as processes, supervised to the experiment's environment steps, with a live progress bar; the
//! summary in `<run>/train.json`. What `train` and `grid` share.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use swarmbridge_experiment::{Experiment, PolicyKind, RunDir};
use swarmbridge_qnet::checkpoint::{self, CheckpointState};

use crate::runs::describe;
use crate::swarm::{LEARNER, LearnerSpec, Security, Swarm, SwarmEvent, SwarmSpec};

/// `<run>/train.json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct TrainSummary {
    /// The experiment's name.
    pub experiment: String,
    /// Environment steps trained (all sessions).
    pub env_steps: u64,
    /// Gradient steps (all sessions).
    pub gradient_steps: u64,
    /// Episodes the world finished.
    pub episodes: u64,
    /// Wall-clock seconds of training, as the learner counts them (all sessions).
    pub wall_clock_s: f64,
    /// Wall-clock seconds of this session as the launcher saw them, process start-up included.
    pub session_wall_clock_s: f64,
    /// Mean return of the last 100 training episodes (exploring).
    pub last100_return: f64,
    /// Mean coverage of the last 100 training episodes, %.
    pub last100_coverage: f64,
    /// Safety violations over every training episode of this session.
    pub safety_violations: u64,
}

impl TrainSummary {
    /// Reads `<run>/train.json`.
    pub fn read(run_dir: &RunDir) -> Result<Self> {
        let path = run_dir.train_summary();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a training summary", path.display()))
    }
}

/// Starts a new training of `experiment` in `run_dir`: the learned policy, episodes enough for
/// the learner's environment steps, written as the run's self-contained experiment. Refuses a
/// directory that already holds a run.
pub fn create(mut experiment: Experiment, run_dir: &RunDir) -> Result<Experiment> {
    experiment.policy = PolicyKind::Learned;
    // The learner ends the run at its environment steps; the world just must not end it first
    // (every episode has at least one step).
    experiment.run.episodes = usize::try_from(experiment.learning.env_steps)?;
    experiment.validate()?;
    if run_dir.holds_run() {
        bail!(
            "{} already holds a run: continue it with --resume {0}, or choose another --run-dir",
            run_dir.root().display()
        );
    }
    experiment.write_self_contained(&run_dir.experiment())?;
    Ok(experiment)
}

/// Trains the run in `run_dir` to its environment steps, continuing from its checkpoint if it has
/// one, and writes `<run>/train.json`.
pub async fn train(run_dir: &RunDir, lease_ms: u64, security: Security) -> Result<TrainSummary> {
    let experiment = run_dir.load_experiment().with_context(|| {
        format!(
            "{} is not a training run directory",
            run_dir.root().display()
        )
    })?;
    let design = experiment.design()?;
    design.check_assumption1(experiment.task.radio_range_m())?;
    let state = checkpoint::load_state(&run_dir.checkpoint()).ok();
    let (done_before, mut world_args) = match &state {
        // The session the learner is about to start is one past the checkpoint's: its world
        // meets new episodes.
        Some(state) => (
            state.env_steps,
            vec![
                "--first-episode".to_owned(),
                Experiment::session_first_episode(state.sessions).to_string(),
            ],
        ),
        None => (0, Vec::new()),
    };
    if experiment.learning.curriculum.enabled() {
        world_args.push("--curriculum".to_owned());
        world_args.push(run_dir.curriculum().display().to_string());
    }
    let total = experiment.learning.env_steps;
    eprintln!(
        "training {} for {total} environment steps{}; run directory {}",
        describe(&experiment),
        if state.is_some() {
            format!(", resuming at {done_before}")
        } else {
            String::new()
        },
        run_dir.root().display()
    );
    let spec = SwarmSpec {
        lease_ms,
        world_args,
        security,
        learner: Some(LearnerSpec {
            run_dir: run_dir.root().to_owned(),
            resume: state.is_some(),
        }),
        ..SwarmSpec::new(
            Some(run_dir.experiment()),
            experiment.task.agents,
            run_dir.logs(),
        )?
    };
    let summary = supervise(&spec, run_dir, &experiment, total, done_before).await?;
    let path = run_dir.train_summary();
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "trained '{}': {} environment steps, {} gradient steps, {:.0} s wall clock; last 100 episodes: \
         return {:.1}, coverage {:.1} %; checkpoint in {}",
        summary.experiment,
        summary.env_steps,
        summary.gradient_steps,
        summary.wall_clock_s,
        summary.last100_return,
        summary.last100_coverage,
        run_dir.checkpoint().display()
    );
    Ok(summary)
}

async fn supervise(
    spec: &SwarmSpec,
    run_dir: &RunDir,
    experiment: &Experiment,
    total: u64,
    done_before: u64,
) -> Result<TrainSummary> {
    let mut swarm = Swarm::spawn(spec).await?;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} env steps  {per_sec}  {elapsed_precise} (eta {eta})  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(done_before);
    // The policy's own episodes, not the demonstrator's.
    let demonstrations = experiment.demonstrations();
    let mut recent: VecDeque<(f64, f64)> = VecDeque::new();
    let mut violations = 0u64;
    let started = Instant::now();
    let outcome = loop {
        match swarm.next().await {
            Ok(SwarmEvent::Episodes(list)) => {
                for e in list {
                    bar.inc(u64::from(e.decision_steps));
                    violations += u64::from(e.safety_violations);
                    if demonstrations.includes(usize::from(e.arena), e.episode) {
                        continue;
                    }
                    recent.push_back((e.episode_return, e.coverage));
                    if recent.len() > 100 {
                        recent.pop_front();
                    }
                }
                let n = recent.len().max(1) as f64;
                let (r, c) = recent
                    .iter()
                    .fold((0.0, 0.0), |(r, c), (a, b)| (r + a, c + b));
                bar.set_message(format!("return {:.1}  coverage {:.1} %", r / n, c / n));
            }
            Ok(SwarmEvent::Done { .. }) => {
                // The world ran out of episodes; the learner writes its final checkpoint and exits.
            }
            Ok(SwarmEvent::Exited {
                name,
                success: true,
                ..
            }) if name == LEARNER => {
                break Ok(());
            }
            Ok(SwarmEvent::Exited { name, how, .. }) => {
                break Err(anyhow::anyhow!(
                    "{name} exited before the training finished ({how}); logs in {}; continue with \
                     swarmbridge train --resume <run directory>",
                    swarm.log_dir.display()
                ));
            }
            // A stop signal or a lost session: the swarm is shut down below and the learner
            // checkpoints as it stops, so a resume loses nothing.
            Err(e) => {
                break Err(e.context(
                    "training stopped; continue it with swarmbridge train --resume <run directory>",
                ));
            }
        }
    };
    bar.finish_and_clear();
    swarm.shutdown(Duration::from_secs(5)).await?;
    outcome?;
    let state: Option<CheckpointState> = checkpoint::load_state(&run_dir.checkpoint()).ok();
    let n = recent.len().max(1) as f64;
    Ok(TrainSummary {
        experiment: experiment.name.clone(),
        env_steps: state.as_ref().map_or(0, |s| s.env_steps),
        gradient_steps: state.as_ref().map_or(0, |s| s.gradient_steps),
        episodes: state.as_ref().map_or(0, |s| s.episodes),
        wall_clock_s: state
            .as_ref()
            .map_or_else(|| started.elapsed().as_secs_f64(), |s| s.wall_clock_s),
        session_wall_clock_s: started.elapsed().as_secs_f64(),
        last100_return: recent.iter().map(|x| x.0).sum::<f64>() / n,
        last100_coverage: recent.iter().map(|x| x.1).sum::<f64>() / n,
        safety_violations: violations,
    })
}
