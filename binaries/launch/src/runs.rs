//! Running a swarm to its end and summarising its episodes: what `run`, `eval` and `train`'s
//! evaluation share.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use swarmbridge_experiment::Experiment;
use swarmbridge_sim::recording::RecordEvery;

pub use swarmbridge_dashboard::RunSummary;

use crate::swarm::{Security, Swarm, SwarmEvent, SwarmSpec, WORLD};

/// How long the launcher waits for the world to exit once the swarm began to finish.
const EXIT_GRACE: Duration = Duration::from_secs(10);

/// The flags of every command that runs a swarm and reports its episodes (`run`, `eval`).
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("outputs").multiple(true).args(["record", "foxglove"])))]
pub struct Output {
    /// Write the summary and every episode as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Directory for the processes' logs (default: a fresh folder under the system temp dir).
    #[arg(long)]
    pub log_dir: Option<PathBuf>,
    /// Transport lease of every process, ms (how fast a frozen process is declared gone).
    #[arg(long, default_value_t = 1000)]
    pub lease_ms: u64,
    /// Record every arena to this file: JSON lines (docs/recording.md; for `swarmbridge audit`,
    /// `frames`, replays), or MCAP for Foxglove if its name ends in `.mcap`. Repeat to write
    /// several from the same run.
    #[arg(long, value_name = "FILE")]
    pub record: Vec<PathBuf>,
    /// The frames of the recordings and of the live view: at the end of each "decision" step, or
    /// after every "integration" step (what the world's audit saw; 120 times larger with the
    /// default model and task).
    #[arg(long, default_value_t = RecordEvery::Decision, requires = "outputs")]
    pub record_every: RecordEvery,
    /// Have the world serve every arena live over Foxglove's WebSocket protocol at this address
    /// (e.g. 127.0.0.1:8765).
    #[arg(long, value_name = "ADDR")]
    pub foxglove: Option<SocketAddr>,
    /// How the swarm is secured.
    #[command(flatten)]
    pub security: SecurityArgs,
}

/// How a launched swarm is secured: the flags of every command that spawns one.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct SecurityArgs {
    /// Run the swarm over plain TCP without identities or access control, so that any process
    /// that reaches this host's loopback can fly its UAVs or stop it. Without this flag every
    /// swarm gets fresh credentials: mutual TLS and access control on every link.
    #[arg(long, conflicts_with = "credentials")]
    pub insecure: bool,
    /// Secure the swarm with the credentials `swarmbridge certs` made in DIR instead of fresh
    /// ones (for tools that must hold a member's identity).
    #[arg(long, value_name = "DIR")]
    pub credentials: Option<PathBuf>,
}

impl SecurityArgs {
    /// The security these flags ask for.
    pub fn security(&self) -> Security {
        match (&self.credentials, self.insecure) {
            (_, true) => Security::Insecure,
            (Some(dir), false) => Security::Credentials(dir.clone()),
            (None, false) => Security::Fresh,
        }
    }
}

impl Output {
    /// `--log-dir`, or a fresh folder `<temp>/swarmbridge/<kind>-<pid>-<unix time>`.
    pub fn log_dir_or_default(&self, kind: &str) -> Result<PathBuf> {
        Ok(match &self.log_dir {
            Some(d) => d.clone(),
            None => std::env::temp_dir().join("swarmbridge").join(format!(
                "{kind}-{}-{}",
                std::process::id(),
                std::time::UNIX_EPOCH.elapsed()?.as_secs()
            )),
        })
    }

    /// The world's arguments for `--record` and `--foxglove`, checked here so that a bad path is
    /// one clear error rather than a world that exits at start-up.
    pub fn world_args(&self) -> Result<Vec<String>> {
        let mut args = Vec::new();
        for path in &self.record {
            let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
            if let Some(dir) = dir
                && !dir.is_dir()
            {
                bail!(
                    "--record {}: {} is not a directory",
                    path.display(),
                    dir.display()
                );
            }
            args.extend(["--record".to_owned(), path.display().to_string()]);
        }
        if let Some(addr) = self.foxglove {
            args.extend(["--foxglove".to_owned(), addr.to_string()]);
        }
        if !args.is_empty() {
            args.extend(["--record-every".to_owned(), self.record_every.to_string()]);
        }
        Ok(args)
    }

    /// Writes a summary to `--json`, if given.
    pub fn write(&self, summary: &RunSummary) -> Result<()> {
        self.json
            .as_deref()
            .map_or(Ok(()), |path| Ok(summary.write_json(path)?))
    }
}

/// An experiment in a few words, for the line a command prints before it spawns a swarm.
pub fn describe(experiment: &Experiment) -> String {
    format!(
        "'{}' (N = {}, {} arenas, filter {})",
        experiment.name,
        experiment.task.agents,
        experiment.run.arenas,
        if experiment.task.filter.enabled {
            "on"
        } else {
            "off"
        }
    )
}

/// What a run prints while its episodes end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Echo {
    /// A line per episode on stdout (the run's record when it is the command's output), and a
    /// progress bar on a terminal.
    Episodes,
    /// Only the progress bar: for a command whose output is a table of many runs, whose episodes
    /// are in each run's result file.
    Progress,
    /// Nothing.
    Nothing,
}

/// Runs a swarm to completion and returns its summary.
///
/// The summary is the world's own result file ([`Swarm::world_result`]), read once the world
/// has exited cleanly: the bus only carries progress.
pub async fn run_swarm(spec: &SwarmSpec, total: usize, echo: Echo) -> Result<RunSummary> {
    let mut swarm = Swarm::spawn(spec).await?;
    let result = swarm.world_result();
    let bar = if echo == Echo::Nothing {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} episodes  {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Set when the world said it is done or another process exited cleanly (agents leave when
    // they hear the world's last report): the world's own exit is then due within this long.
    let mut exit_due: Option<tokio::time::Instant> = None;
    let outcome = loop {
        let event = match exit_due {
            None => swarm.next().await,
            Some(deadline) => match tokio::time::timeout_at(deadline, swarm.next()).await {
                Ok(event) => event,
                Err(_) => {
                    break Err(anyhow::anyhow!(
                        "the swarm began to finish but the world did not exit within {EXIT_GRACE:?}; logs in {}",
                        swarm.log_dir.display()
                    ));
                }
            },
        };
        match event {
            Ok(SwarmEvent::Episodes(list)) => {
                for e in list {
                    if echo == Echo::Episodes {
                        // suspend, not println: println prints nothing when the bar is hidden
                        // (output not a terminal), and the episode lines are the run's record.
                        bar.suspend(|| println!(
                            "arena {:>2} episode {:>3}: coverage {:5.1}%  interventions {:>3}  violations {}  \
                             min distance {:.3} m  return {:.1}",
                            e.arena, e.episode, e.coverage, e.interventions, e.safety_violations,
                            e.min_distance_m, e.episode_return
                        ));
                    }
                    bar.inc(1);
                }
            }
            Ok(SwarmEvent::Exited {
                name,
                success: true,
                ..
            }) if name == WORLD => break Ok(()),
            Ok(SwarmEvent::Done { .. } | SwarmEvent::Exited { success: true, .. }) => {
                exit_due.get_or_insert(tokio::time::Instant::now() + EXIT_GRACE);
            }
            Ok(SwarmEvent::Exited { name, how, .. }) => {
                break Err(anyhow::anyhow!(
                    "{name} exited before the run finished ({how}); logs in {}",
                    swarm.log_dir.display()
                ));
            }
            Err(e) => break Err(e),
        }
    };
    bar.finish_and_clear();
    swarm.shutdown(Duration::from_secs(5)).await?;
    outcome?;
    RunSummary::read_json(&result).with_context(|| {
        format!(
            "the world exited cleanly but its result file {} is unreadable",
            result.display()
        )
    })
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
