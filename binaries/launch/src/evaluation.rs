//! Evaluating a checkpoint through the full swarm (world and N agents as processes, Algorithm 1
//! peer to peer), on episodes whose seeds training never used, with the filter on, on the same
//! task for every approach: what `eval` and `train`'s closing evaluation share.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use swarmbridge_experiment::{Experiment, PolicyKind};
use swarmbridge_qnet::QNetConfig;
use swarmbridge_task::ObservationLayout;

use crate::Refused;
use crate::runs::{Echo, RunSummary, describe, run_swarm};
use crate::swarm::{Security, SwarmSpec};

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

/// How an evaluation's swarm runs.
#[derive(Debug, Clone)]
pub struct EvalSwarm {
    /// Where its processes' logs and the world's result file go.
    pub log_dir: PathBuf,
    /// Transport lease of every process, ms.
    pub lease_ms: u64,
    /// Extra arguments of the world (recording, live view).
    pub world_args: Vec<String>,
    /// How the swarm is secured.
    pub security: Security,
    /// What it prints as episodes end.
    pub echo: Echo,
}

impl EvalSwarm {
    /// Logs in `log_dir`, `lease_ms`, `security`, a line per episode, no extra world arguments.
    pub fn new(log_dir: PathBuf, lease_ms: u64, security: Security) -> Self {
        Self {
            log_dir,
            lease_ms,
            world_args: Vec::new(),
            security,
            echo: Echo::Episodes,
        }
    }
}

/// Evaluates the checkpoint in `checkpoint` of a training experiment through the full swarm.
pub async fn evaluate(
    training: &Experiment,
    checkpoint: &Path,
    episodes: usize,
    swarm: EvalSwarm,
) -> Result<RunSummary> {
    let state = swarmbridge_qnet::checkpoint::load_state(checkpoint)
        .with_context(|| format!("{} is not a checkpoint directory", checkpoint.display()))?;
    // Refused before anything is spawned, like a bad experiment file.
    let wanted = QNetConfig::for_layout(&ObservationLayout::new(&training.task));
    if let Some(why) = state.qnet.cannot_serve(&wanted) {
        return Err(Refused(format!(
            "{}: its network has {why} by experiment '{}' (N = {})",
            checkpoint.display(),
            training.name,
            training.task.agents
        ))
        .into());
    }
    let checkpoint = std::fs::canonicalize(checkpoint)
        .with_context(|| format!("locating {}", checkpoint.display()))?;
    let experiment = evaluation_of(training, episodes)?;
    let agent_args = vec!["--checkpoint".to_owned(), checkpoint.display().to_string()];
    eprintln!("evaluating {}", checkpoint.display());
    run_evaluation(&experiment, agent_args, swarm).await
}

/// Runs `policy` (the slot heuristic, random: a reference) on the evaluation episodes of a
/// training experiment, as [`evaluate`] runs a checkpoint on them.
pub async fn evaluate_reference(
    training: &Experiment,
    policy: PolicyKind,
    episodes: usize,
    swarm: EvalSwarm,
) -> Result<RunSummary> {
    let mut experiment = evaluation_of(training, episodes)?;
    experiment.policy = policy;
    let mut summary = run_evaluation(&experiment, Vec::new(), swarm).await?;
    summary.experiment = format!("{policy:?}").to_lowercase();
    Ok(summary)
}

async fn run_evaluation(
    experiment: &Experiment,
    agent_args: Vec<String>,
    swarm: EvalSwarm,
) -> Result<RunSummary> {
    let design = experiment.design()?;
    design.check_assumption1(experiment.task.radio_range_m())?;
    let EvalSwarm {
        log_dir,
        lease_ms,
        world_args,
        security,
        echo,
    } = swarm;
    let file = log_dir.join("eval-experiment.toml");
    experiment.write_self_contained(&file)?;
    let episodes = experiment.run.episodes;
    let spec = SwarmSpec {
        lease_ms,
        world_args,
        agent_args,
        security,
        ..SwarmSpec::new(Some(file), experiment.task.agents, log_dir)?
    };
    eprintln!(
        "evaluating {}: {episodes} episodes, {:?} policy, logs in {}",
        describe(experiment),
        experiment.policy,
        spec.log_dir.display()
    );
    let mut summary = run_swarm(&spec, episodes, echo).await?;
    summary.experiment.clone_from(&experiment.name);
    Ok(summary)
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
