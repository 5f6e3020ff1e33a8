//! `swarmbridge eval`: a checkpoint's greedy policy through the full swarm (world and N agents as
//! processes, Algorithm 1 peer to peer), on episodes whose seeds training never used, with the
//! filter on whatever the experiment trained with, on the same task for every approach.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use swarmbridge_task::experiment::{Experiment, PolicyKind};

use crate::commands::run::{Output, RunSummary, describe, run_swarm};
use crate::commands::train::write_experiment;
use crate::swarm::SwarmSpec;

/// Arguments of `swarmbridge eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The experiment the checkpoint was trained on (its run directory's experiment.toml, or the
    /// file under experiments/).
    #[arg(long)]
    experiment: PathBuf,
    /// The checkpoint directory (a run's `checkpoint/`, or a shipped one under checkpoints/).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    #[command(flatten)]
    output: Output,
}

/// The evaluation variant of a training experiment: greedy learned policy, filter on, `episodes`
/// episodes from the evaluation seed, and neither the trigger penalty nor truncation: those shape
/// approach-b's and -c's training (DESIGN §7), while every approach is evaluated on the same
/// full-length episodes and the same team reward, so that coverage, interventions and return
/// compare. Refuses if any evaluation episode's seed is one training used (training runs at most
/// `learning.env_steps` episodes from `run.seed`).
pub fn evaluation_of(training: &Experiment, episodes: usize) -> Result<Experiment> {
    let mut e = training.clone();
    e.policy = PolicyKind::Learned;
    e.task.filter.enabled = true;
    e.task.filter.trigger_penalty = 0.0;
    e.task.filter.truncate_on_trigger = false;
    e.run.seed = training.learning.eval_seed;
    e.run.episodes = episodes;
    e.run.first_episode = 0;
    e.validate()?;
    let mut train = training.clone();
    train.run.episodes = usize::try_from(training.learning.env_steps)?;
    let trained: HashSet<u64> = (0..train.run.arenas)
        .flat_map(|a| (0..train.episodes_of_arena(a)).map(move |k| (a, k)))
        .map(|(a, k)| train.episode_seed(a, train.run.first_episode + k))
        .collect();
    let clash = (0..e.run.arenas)
        .flat_map(|a| (0..e.episodes_of_arena(a)).map(move |k| (a, k)))
        .filter(|&(a, k)| trained.contains(&e.episode_seed(a, k)))
        .count();
    if clash > 0 {
        bail!(
            "{clash} evaluation episodes would reuse training seeds: choose another learning.eval_seed"
        );
    }
    Ok(e)
}

/// Evaluates the checkpoint in `checkpoint` of a training experiment through the full swarm.
pub async fn evaluate(
    training: &Experiment,
    checkpoint: &Path,
    episodes: usize,
    log_dir: PathBuf,
    lease_ms: u64,
    world_args: Vec<String>,
) -> Result<RunSummary> {
    let experiment = evaluation_of(training, episodes)?;
    let design = experiment.design()?;
    design.check_assumption1(experiment.task.radio_range_m())?;
    if !checkpoint.join("state.json").exists() {
        bail!(
            "{} is not a checkpoint directory (no state.json)",
            checkpoint.display()
        );
    }
    let checkpoint = std::fs::canonicalize(checkpoint)
        .with_context(|| format!("locating {}", checkpoint.display()))?;
    let file = log_dir.join("eval-experiment.toml");
    write_experiment(&experiment, &file)?;
    let spec = SwarmSpec {
        lease_ms,
        world_args,
        agent_args: vec!["--checkpoint".to_owned(), checkpoint.display().to_string()],
        ..SwarmSpec::new(Some(file), experiment.task.agents, log_dir)?
    };
    eprintln!(
        "evaluating {} on {}: {episodes} episodes, greedy, logs in {}",
        checkpoint.display(),
        describe(&experiment),
        spec.log_dir.display()
    );
    let mut summary = run_swarm(&spec, episodes, false).await?;
    summary.experiment.clone_from(&experiment.name);
    Ok(summary)
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let training = Experiment::load(&args.experiment)?;
    let log_dir = args.output.log_dir_or_default("eval")?;
    let summary = evaluate(
        &training,
        &args.checkpoint,
        args.episodes,
        log_dir,
        args.output.lease_ms,
        args.output.world_args()?,
    )
    .await?;
    print_row(&summary);
    args.output.write(&summary)
}

/// The summary as the paper's table row.
pub fn print_row(s: &RunSummary) {
    println!(
        "| Experiment | Coverage (%) | Interventions / episode | Safety violations | Mean return | Episodes |"
    );
    println!("|---|---|---|---|---|---|");
    println!(
        "| {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} | {:.1} | {} |",
        s.experiment,
        s.coverage_mean,
        s.coverage_std,
        s.interventions_mean,
        s.interventions_std,
        s.safety_violations,
        s.mean_return,
        s.episodes
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluation_seeds_are_disjoint_from_training() {
        let mut training = Experiment::default();
        training.learning.env_steps = 20_000;
        training.run.arenas = 8;
        assert!(evaluation_of(&training, 100).is_ok());
        training.learning.eval_seed = training.run.seed;
        let err = evaluation_of(&training, 100).unwrap_err().to_string();
        assert!(err.contains("reuse training seeds"), "{err}");
    }

    #[test]
    #[allow(clippy::float_cmp)] // the penalty is assigned, not computed
    fn approach_c_is_evaluated_on_the_full_task() {
        let mut training = Experiment::default();
        training.task.filter.enabled = false;
        training.task.filter.trigger_penalty = -10.0;
        training.task.filter.truncate_on_trigger = true;
        let e = evaluation_of(&training, 10).unwrap();
        assert!(e.task.filter.enabled);
        assert_eq!(e.task.filter.trigger_penalty, 0.0);
        assert!(!e.task.filter.truncate_on_trigger);
        assert_eq!(e.task.observation, training.task.observation);
    }
}
