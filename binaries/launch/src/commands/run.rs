//! `swarmbridge run`: spawn a swarm, supervise it, and report its episodes.

use std::path::PathBuf;

use anyhow::Result;
use swarmbridge_experiment::Experiment;

use crate::runs::{Echo, Output, describe, run_swarm};
use crate::swarm::SwarmSpec;

/// Arguments of `swarmbridge run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment file (TOML, see experiments/); the documented default (N = 3, filter on,
    /// random policy, 10 episodes) if omitted.
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// Number of episodes (overrides the experiment's).
    #[arg(long)]
    episodes: Option<usize>,
    #[command(flatten)]
    output: Output,
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let experiment = Experiment::load_or_default(args.experiment.as_deref())?;
    let total = args.episodes.unwrap_or(experiment.run.episodes);
    // Checked here so that a bad model or task is one clear error, not N crashed children.
    let design = experiment.design()?;
    design.check_assumption1(experiment.task.radio_range_m())?;
    let log_dir = args.output.log_dir_or_default("run")?;
    let spec = SwarmSpec {
        episodes: args.episodes,
        lease_ms: args.output.lease_ms,
        world_args: args.output.world_args()?,
        security: args.output.security.security(),
        ..SwarmSpec::new(args.experiment.clone(), experiment.task.agents, log_dir)?
    };
    eprintln!(
        "running {total} episodes of {}, logs in {}",
        describe(&experiment),
        spec.log_dir.display()
    );
    let mut summary = run_swarm(&spec, total, Echo::Episodes).await?;
    summary.experiment.clone_from(&experiment.name);
    println!(
        "episodes {}  coverage {:.2} ± {:.2} %  interventions {:.2} ± {:.2}  safety violations {}  \
         collisions {}  min distance {:.3} m  {:.0} decision steps/s",
        summary.episodes,
        summary.coverage_mean,
        summary.coverage_std,
        summary.interventions_mean,
        summary.interventions_std,
        summary.safety_violations,
        summary.collisions,
        summary.min_distance_m,
        summary.decision_steps_per_s
    );
    args.output.write(&summary)
}
