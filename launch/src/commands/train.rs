//! `swarmbridge train`: spawn a world, N agents and a learner, and train the shared Q-network for
//! the experiment's environment steps, with a live progress bar and dashboards in the run
//! directory.
//!
//! The run directory holds everything a run needs to be resumed, evaluated and reported:
//!
//! ```text
//! <run>/experiment.toml      the effective experiment (what every process read)
//! <run>/checkpoint/          the latest checkpoint (see swarmbridge_qnet::checkpoint)
//! <run>/metrics.jsonl        every scalar as JSON lines
//! <run>/tensorboard/         the same scalars as TensorBoard event files
//! <run>/logs/                one log file per process
//! <run>/train.json           the training's summary, written at the end
//! <run>/eval.json            the evaluation that follows (as `swarmbridge eval --json`)
//! ```

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use swarmbridge_task::experiment::{Experiment, PolicyKind};

use crate::commands::eval::{evaluate, print_row};
use crate::commands::report::EVAL_FILE;
use crate::commands::run::describe;
use crate::swarm::{LEARNER, LearnerSpec, Swarm, SwarmEvent, SwarmSpec};

/// Arguments of `swarmbridge train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment file (TOML, see experiments/); its policy is taken to be "learned".
    #[arg(long, required_unless_present = "resume")]
    experiment: Option<PathBuf>,
    /// Run directory (default: runs/<experiment name>-<unix time>).
    #[arg(long, conflicts_with = "resume")]
    run_dir: Option<PathBuf>,
    /// Continue the training in this run directory from its checkpoint (after a crash or a kill).
    #[arg(long, conflicts_with = "experiment")]
    resume: Option<PathBuf>,
    /// Environment steps (overrides the experiment's `learning.env_steps`).
    #[arg(long)]
    env_steps: Option<u64>,
    /// Episodes of the evaluation that follows training (written to `<run>/eval.json`); 0 skips it.
    #[arg(long, default_value_t = 100)]
    eval_episodes: usize,
    /// Transport lease of every process, ms.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
}

/// `<run>/train.json`.
#[derive(Debug, Serialize)]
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

/// The experiment file of a run directory.
pub fn experiment_file(run_dir: &Path) -> PathBuf {
    run_dir.join("experiment.toml")
}

/// Writes an experiment as a self-contained file (its model path made absolute).
pub fn write_experiment(experiment: &Experiment, path: &Path) -> Result<()> {
    let mut e = experiment.clone();
    if let Some(model) = &e.model {
        e.model = Some(
            std::fs::canonicalize(model)
                .with_context(|| format!("locating the model file {}", model.display()))?,
        );
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, toml::to_string(&e)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// A field of a checkpoint's `state.json` (read as JSON: the launcher does not link libtorch).
pub fn checkpoint_field(checkpoint: &Path, field: &str) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(checkpoint.join("state.json")).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    value.get(field).cloned()
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let (run_dir, experiment, resume) = match (&args.resume, &args.experiment) {
        (Some(dir), _) => {
            let experiment = Experiment::load(&experiment_file(dir))
                .with_context(|| format!("{} is not a training run directory", dir.display()))?;
            let resumable = dir.join("checkpoint").join("state.json").exists()
                || dir.join("checkpoint.old").join("state.json").exists();
            if !resumable {
                eprintln!(
                    "no checkpoint in {} yet: starting the training afresh",
                    dir.display()
                );
            }
            (dir.clone(), experiment, resumable)
        }
        (None, Some(file)) => {
            let mut experiment = Experiment::load(file)?;
            experiment.policy = PolicyKind::Learned;
            if let Some(steps) = args.env_steps {
                experiment.learning.env_steps = steps;
            }
            // The learner ends the run at its environment steps; the world just must not end it
            // first (every episode has at least one step).
            experiment.run.episodes = usize::try_from(experiment.learning.env_steps)?;
            experiment.validate()?;
            let dir = args.run_dir.clone().unwrap_or_else(|| {
                let secs = std::time::UNIX_EPOCH.elapsed().map_or(0, |d| d.as_secs());
                PathBuf::from("runs").join(format!("{}-{secs}", experiment.name))
            });
            if experiment_file(&dir).exists() {
                bail!(
                    "{} already holds a run: continue it with --resume {0}, or choose another --run-dir",
                    dir.display()
                );
            }
            write_experiment(&experiment, &experiment_file(&dir))?;
            (dir, experiment, false)
        }
        (None, None) => bail!("give --experiment FILE or --resume RUN_DIR"),
    };
    let design = experiment.design()?;
    design.check_assumption1(experiment.task.radio_range_m())?;

    let (done_before, world_args) = if resume {
        let checkpoint = run_dir.join("checkpoint");
        let done = checkpoint_field(&checkpoint, "env_steps")
            .and_then(|v| v.as_u64())
            .unwrap_or(0);
        // The session the learner is about to start is one past the checkpoint's (which has
        // had one at least): its world meets new episodes.
        let sessions = checkpoint_field(&checkpoint, "sessions")
            .and_then(|v| v.as_u64())
            .unwrap_or(1);
        let first = Experiment::session_first_episode(sessions);
        (done, vec!["--first-episode".to_owned(), first.to_string()])
    } else {
        (0, Vec::new())
    };
    let total = experiment.learning.env_steps;
    eprintln!(
        "training {} for {total} environment steps{}; run directory {}",
        describe(&experiment),
        if resume {
            format!(", resuming at {done_before}")
        } else {
            String::new()
        },
        run_dir.display()
    );
    let spec = SwarmSpec {
        lease_ms: args.lease_ms,
        world_args,
        learner: Some(LearnerSpec {
            run_dir: run_dir.clone(),
            resume,
        }),
        ..SwarmSpec::new(
            Some(experiment_file(&run_dir)),
            experiment.task.agents,
            run_dir.join("logs"),
        )?
    };
    let summary = supervise(&spec, &experiment, total, done_before).await?;
    let path = run_dir.join("train.json");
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
        run_dir.join("checkpoint").display()
    );
    if args.eval_episodes > 0 {
        let summary = evaluate(
            &experiment,
            &run_dir.join("checkpoint"),
            args.eval_episodes,
            run_dir.join("logs").join("eval"),
            args.lease_ms,
            Vec::new(),
        )
        .await?;
        print_row(&summary);
        summary.write_json(&run_dir.join(EVAL_FILE))?;
    }
    Ok(())
}

async fn supervise(
    spec: &SwarmSpec,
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
    let checkpoint = spec
        .learner
        .as_ref()
        .map(|l| l.run_dir.join("checkpoint"))
        .unwrap_or_default();
    let field = |name| checkpoint_field(&checkpoint, name);
    let n = recent.len().max(1) as f64;
    Ok(TrainSummary {
        experiment: experiment.name.clone(),
        env_steps: field("env_steps").and_then(|v| v.as_u64()).unwrap_or(0),
        gradient_steps: field("gradient_steps")
            .and_then(|v| v.as_u64())
            .unwrap_or(0),
        episodes: field("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
        wall_clock_s: field("wall_clock_s")
            .and_then(|v| v.as_f64())
            .unwrap_or_else(|| started.elapsed().as_secs_f64()),
        session_wall_clock_s: started.elapsed().as_secs_f64(),
        last100_return: recent.iter().map(|x| x.0).sum::<f64>() / n,
        last100_coverage: recent.iter().map(|x| x.1).sum::<f64>() / n,
        safety_violations: violations,
    })
}
