//! `sb-world`: the world process. Normally started by `swarmbridge run`; can be started by hand
//! on any host that reaches the swarm's Zenoh network.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use swarmbridge_bus::ProcessArgs;
use swarmbridge_experiment::Experiment;
use swarmbridge_sim::recording::RecordEvery;
use swarmbridge_world::recorder::RecordTo;

/// The world process: arenas, dynamics, targets, radio, reward, audit.
#[derive(Debug, Parser)]
#[command(name = "sb-world", version)]
#[command(group(clap::ArgGroup::new("outputs").multiple(true).args(["record", "foxglove"])))]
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
    /// Record every arena to this file: MCAP for Foxglove if its name ends in `.mcap`, JSON lines
    /// otherwise (docs/recording.md). Repeat to write several from the same run.
    #[arg(long, value_name = "FILE")]
    record: Vec<PathBuf>,
    /// Frames of the recordings and of the live view: at the end of each "decision" step, or
    /// after every "integration" step (what the audit saw; far larger).
    #[arg(long, default_value_t = RecordEvery::Decision, requires = "outputs")]
    record_every: RecordEvery,
    /// When every episode has run, write their summary to this file (the fields of
    /// `swarmbridge run --json`): a swarm started by hand has its result without a launcher.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// A training's curriculum state (`<run>/curriculum.toml`): read at start, written at
    /// every new level. Without it, or without `[learning.curriculum]`, the task's side
    /// throughout.
    #[arg(long, value_name = "FILE")]
    curriculum: Option<PathBuf>,
    /// Serve every arena live over Foxglove's WebSocket protocol at this address (e.g.
    /// 127.0.0.1:8765; port 0 picks a free one, logged at start).
    #[arg(long, value_name = "ADDR")]
    foxglove: Option<SocketAddr>,
    #[command(flatten)]
    process: ProcessArgs,
}

// One worker: the process is one event loop, and on cores the swarm's processes share a second
// worker adds wake-ups across threads, not parallel work (`swarmbridge_bus::SWARM_ZENOH_RUNTIME`).
#[tokio::main(flavor = "multi_thread", worker_threads = 1)]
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
    let record = Some(RecordTo {
        paths: args.record,
        every: args.record_every,
        foxglove: args.foxglove,
    })
    .filter(|to| !to.is_empty());
    swarmbridge_bus::serve(&args.process, |bus, keys| async move {
        swarmbridge_world::node::run(
            &bus,
            &keys,
            &experiment,
            record.as_ref(),
            args.json.as_deref(),
            args.curriculum.as_deref(),
        )
        .await
    })
    .await
}
