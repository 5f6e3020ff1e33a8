//! `swarmbridge eval`: a checkpoint's greedy policy through the full swarm on unseen episodes
//! ([`crate::evaluation`]).

use std::path::PathBuf;

use anyhow::Result;
use swarmbridge_experiment::Experiment;

use crate::evaluation::{EvalSwarm, evaluate};
use crate::runs::{Output, print_row};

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

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let training = Experiment::load(&args.experiment)?;
    let log_dir = args.output.log_dir_or_default("eval")?;
    let swarm = EvalSwarm {
        world_args: args.output.world_args()?,
        ..EvalSwarm::new(
            log_dir,
            args.output.lease_ms,
            args.output.security.security(),
        )
    };
    let summary = evaluate(&training, &args.checkpoint, args.episodes, swarm).await?;
    print_row(&summary);
    args.output.write(&summary)
}
