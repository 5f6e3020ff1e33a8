//! `sb-learner`: the swarm's trainer. Normally started by `swarmbridge train`; can be started by
//! hand on any host that reaches the swarm's Zenoh network.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use swarmbridge_bus::ProcessArgs;
use swarmbridge_experiment::{Experiment, RunDir};

/// The learner: gathers transitions, trains the shared Q-network, pushes weights, checkpoints.
#[derive(Debug, Parser)]
#[command(name = "sb-learner", version)]
struct Args {
    /// Experiment file; the documented default if omitted.
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// The run directory: where checkpoints and dashboard logs go.
    #[arg(long)]
    run_dir: PathBuf,
    /// Continue from the checkpoint in the run directory.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    process: ProcessArgs,
}

#[tokio::main]
async fn main() -> Result<()> {
    swarmbridge_bus::init_logging();
    let args = Args::parse();
    let experiment = Experiment::load_or_default(args.experiment.as_deref())?;
    let run_dir = RunDir::new(args.run_dir);
    swarmbridge_bus::serve(&args.process, |bus, keys| async move {
        swarmbridge_learner::node::run(&bus, &keys, &experiment, &run_dir, args.resume).await
    })
    .await
}
