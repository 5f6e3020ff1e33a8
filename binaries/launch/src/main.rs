//! `swarmbridge`: the user-facing command line of the swarmbridge system.

use swarmbridge_launch::commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Safety-aware multi-agent RL on UAV swarms: design models, run, train, evaluate and benchmark
/// swarms, and report results.
#[derive(Debug, Parser)]
#[command(name = "swarmbridge", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Design a UAV model's controller and invariant sets, check them, and print the result.
    Model(commands::model::Args),
    /// Spawn a world and N agents as processes, supervise them, and report every episode.
    Run(commands::run::Args),
    /// Measure DESIGN §8's figures: Zenoh and lock latencies, decision steps per second.
    Bench(commands::bench::Args),
    /// Train the shared Q-network: spawn a world, N agents and a learner; then evaluate.
    Train(commands::train::Args),
    /// Evaluate a checkpoint's greedy policy through the full swarm on unseen episodes.
    Eval(commands::eval::Args),
    /// Shipped policies, the slot heuristic and random on the same evaluation episodes, one table.
    Compare(commands::compare::Args),
    /// Train and evaluate every experiment of a grid file on every seed (resumable), then report.
    Grid(commands::grid::Args),
    /// The table (Markdown) and training curves (SVG) of the given runs.
    Report(commands::report::Args),
    /// Audit a recording again (`run --record`), episode by episode; optionally plot its tracks.
    Audit(commands::audit::Args),
    /// Make a swarm's credentials and Zenoh configurations, for swarms started by hand.
    Certs(commands::certs::Args),
    /// Draw a row of top-down frames of one recorded episode at chosen decision steps (SVG).
    Frames(commands::frames::Args),
    /// Fly one task at N = 3…20 at one density, through the processes and in one process.
    Scale(commands::scale::Args),
    /// One neighbour of `bench`'s lock measurement, a process `bench` spawns for itself.
    #[command(hide = true)]
    BenchNeighbour(commands::bench::NeighbourArgs),
}

/// Runs an async command on a multi-threaded runtime (Zenoh needs one), a worker per core.
fn block_on<F: Future<Output = anyhow::Result<()>>>(f: F) -> anyhow::Result<()> {
    block_on_workers(None, f)
}

/// Runs an async command on a multi-threaded runtime of `workers` threads (default: one per
/// core); `bench`'s neighbours stand for agents and run on one, as an agent does.
fn block_on_workers<F: Future<Output = anyhow::Result<()>>>(
    workers: Option<usize>,
    f: F,
) -> anyhow::Result<()> {
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    if let Some(n) = workers {
        builder.worker_threads(n);
    }
    builder.enable_all().build()?.block_on(f)
}

/// Exit code of a refused input (invalid model, violated assumption), as for a usage error.
const EXIT_REFUSED: u8 = 2;

fn main() -> ExitCode {
    let cli = Cli::parse();
    swarmbridge_bus::init_logging();
    let result = match cli.command {
        Command::Model(args) => commands::model::run(&args),
        Command::Run(args) => block_on(commands::run::run(&args)),
        Command::Bench(args) => block_on(commands::bench::run(&args)),
        Command::Train(args) => block_on(commands::train::run(&args)),
        Command::Eval(args) => block_on(commands::eval::run(&args)),
        Command::Compare(args) => block_on(commands::compare::run(&args)),
        Command::Grid(args) => block_on(commands::grid::run(&args)),
        Command::Report(args) => commands::report::run(&args),
        Command::Audit(args) => commands::audit::run(&args),
        Command::Certs(args) => commands::certs::run(&args),
        Command::Frames(args) => commands::frames::run(&args),
        Command::Scale(args) => block_on(commands::scale::run(&args)),
        Command::BenchNeighbour(args) => {
            block_on_workers(Some(1), commands::bench::neighbour(&args))
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            if err.downcast_ref::<swarmbridge_launch::Refused>().is_some()
                || err.downcast_ref::<swarmbridge_uav::DesignError>().is_some()
                || err
                    .downcast_ref::<swarmbridge_experiment::ExperimentError>()
                    .is_some()
            {
                ExitCode::from(EXIT_REFUSED)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
