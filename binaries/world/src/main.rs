//! `sb-world`: the world process. Normally started by `swarmbridge run`; can be started by hand
//! on any host that reaches the swarm's Zenoh network.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use swarmbridge_bus::ProcessArgs;
use swarmbridge_experiment::Experiment;
use swarmbridge_sim::recording::RecordEvery;
use swarmbridge_world::node::RecordTo;

/// The world process: arenas, dynamics, targets, radio, reward, audit.
#[derive(Debug, Parser)]
#[command(name = "sb-world", version)]
struct Args {
    /// Experiment file; the documented default if omitted.
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// Override the experiment's number of episodes.
    #[arg(long)]
    episodes: Option<usize>,
    /// Override where the arenas' episodes start in their seed streams (`run.first_episode`;
    /// a resumed training's launcher passes its session's).
    #[arg(long)]
    first_episode: Option<usize>,
    /// Record every arena to this file (JSON lines, docs/recording.md).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Frames of the recording: at the end of each "decision" step, or after every
    /// "integration" step (what the audit saw; far larger).
    #[arg(long, default_value_t = RecordEvery::Decision, requires = "record")]
    record_every: RecordEvery,
    #[command(flatten)]
    process: ProcessArgs,
}

#[tokio::main]
async fn main() -> Result<()> {
    swarmbridge_bus::init_logging();
    let args = Args::parse();
    let mut experiment = Experiment::load_or_default(args.experiment.as_deref())?;
    if let Some(episodes) = args.episodes {
        experiment.run.episodes = episodes;
    }
    if let Some(first) = args.first_episode {
        experiment.run.first_episode = first;
        tracing::info!(
            first_episode = first,
            "episodes start past an earlier session's"
        );
    }
    experiment.validate()?;
    let record = args.record.map(|path| RecordTo {
        path,
        every: args.record_every,
    });
    swarmbridge_bus::serve(&args.process, |bus, keys| async move {
        swarmbridge_world::node::run(&bus, &keys, &experiment, record.as_ref()).await
    })
    .await
}
