//! `sb-agent`: one UAV's agent process. Normally started by `swarmbridge run`; can be started by
//! hand on a companion computer that reaches the swarm's Zenoh network.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use swarmbridge_bus::ProcessArgs;
use swarmbridge_experiment::Experiment;

/// One UAV's agent: policy, safe tracking, Algorithm 1 under the neighbour lock.
#[derive(Debug, Parser)]
#[command(name = "sb-agent", version)]
struct Args {
    /// This agent's id, 0..N.
    #[arg(long)]
    id: u16,
    /// Experiment file; the documented default if omitted.
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// A learned policy acts with this checkpoint's weights, greedily (evaluation). Without it a
    /// learned policy takes the learner's weight pushes and sends it its transitions (training).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    #[command(flatten)]
    process: ProcessArgs,
}

// One worker: the process is one event loop, and on cores the swarm's processes share a second
// worker adds wake-ups across threads, not parallel work (`swarmbridge_bus::SWARM_ZENOH_RUNTIME`).
#[tokio::main(flavor = "multi_thread", worker_threads = 1)]
async fn main() -> Result<()> {
    swarmbridge_bus::init_logging();
    let args = Args::parse();
    let experiment = Experiment::load_or_default(args.experiment.as_deref())?;
    swarmbridge_bus::serve(&args.process, |bus, keys| async move {
        swarmbridge_agent::node::run(
            &bus,
            &keys,
            &experiment,
            args.id,
            args.checkpoint.as_deref(),
        )
        .await
    })
    .await
}
