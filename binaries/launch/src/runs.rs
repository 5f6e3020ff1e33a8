//! Running a swarm to its end and summarising its episodes: what `run`, `eval` and `train`'s
//! evaluation share.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use swarmbridge_experiment::Experiment;
use swarmbridge_protocol::swarm::EpisodeReport;
use swarmbridge_sim::recording::RecordEvery;
use swarmbridge_task::metrics::MeanStd;

use crate::swarm::{Swarm, SwarmEvent, SwarmSpec, WORLD};

/// How long the launcher waits for the world's last reports after the world exited cleanly.
const REPORT_GRACE: Duration = Duration::from_secs(10);

/// The flags of every command that runs a swarm and reports its episodes (`run`, `eval`).
#[derive(Debug, clap::Args)]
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
    /// Record every arena to this file, JSON lines (docs/recording.md): for `swarmbridge audit`,
    /// replays and plots.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// The recording's frames: at the end of each "decision" step, or after every "integration"
    /// step (what the world's audit saw; 120 times larger with the default model and task).
    #[arg(long, default_value_t = RecordEvery::Decision, requires = "record")]
    pub record_every: RecordEvery,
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

    /// The world's arguments for `--record`, checked here so that a bad path is one clear
    /// error rather than a world that exits at start-up.
    pub fn world_args(&self) -> Result<Vec<String>> {
        let Some(path) = &self.record else {
            return Ok(Vec::new());
        };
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
        Ok(vec![
            "--record".to_owned(),
            path.display().to_string(),
            "--record-every".to_owned(),
            self.record_every.to_string(),
        ])
    }

    /// Writes a summary to `--json`, if given.
    pub fn write(&self, summary: &RunSummary) -> Result<()> {
        self.json
            .as_deref()
            .map_or(Ok(()), |path| summary.write_json(path))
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

/// The JSON written by `--json` (and printed as the summary).
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct RunSummary {
    /// The experiment's name.
    #[serde(default)]
    pub experiment: String,
    /// Episodes run.
    pub episodes: usize,
    /// Coverage, % of decision steps with a T1–T2 path: mean and population std over episodes.
    pub coverage_mean: f64,
    /// See `coverage_mean`.
    pub coverage_std: f64,
    /// Interventions per episode: mean.
    pub interventions_mean: f64,
    /// Interventions per episode: std.
    pub interventions_std: f64,
    /// Safety violations over all episodes (must be 0 with the filter on).
    pub safety_violations: u64,
    /// Pairs closer than 2ρ, over all episodes.
    pub collisions: u64,
    /// Smallest inter-UAV distance over all episodes, m.
    pub min_distance_m: f64,
    /// Decision steps per second through the processes (all arenas).
    pub decision_steps_per_s: f64,
    /// Mean team return per episode.
    pub mean_return: f64,
    /// Every episode.
    pub per_episode: Vec<EpisodeReport>,
}

impl RunSummary {
    /// Writes the summary as JSON (the format `swarmbridge report` reads).
    pub fn write_json(&self, path: &std::path::Path) -> Result<()> {
        std::fs::write(path, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Summarises episode reports.
    pub fn of(episodes: Vec<EpisodeReport>, decision_steps_per_s: f64) -> Self {
        let coverage = MeanStd::of(episodes.iter().map(|e| e.coverage));
        let interventions = MeanStd::of(episodes.iter().map(|e| f64::from(e.interventions)));
        let ret = MeanStd::of(episodes.iter().map(|e| e.episode_return));
        Self {
            experiment: String::new(),
            episodes: episodes.len(),
            coverage_mean: coverage.mean,
            coverage_std: coverage.std,
            interventions_mean: interventions.mean,
            interventions_std: interventions.std,
            safety_violations: episodes
                .iter()
                .map(|e| u64::from(e.safety_violations))
                .sum(),
            collisions: episodes.iter().map(|e| u64::from(e.collisions)).sum(),
            min_distance_m: episodes
                .iter()
                .map(|e| e.min_distance_m)
                .fold(f64::INFINITY, f64::min),
            decision_steps_per_s,
            mean_return: ret.mean,
            per_episode: episodes,
        }
    }
}

/// Runs a swarm to completion and returns its summary.
pub async fn run_swarm(spec: &SwarmSpec, total: usize, quiet: bool) -> Result<RunSummary> {
    let mut swarm = Swarm::spawn(spec).await?;
    let bar = if quiet {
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
    let mut episodes = Vec::with_capacity(total);
    // Set when the world has exited cleanly: its last reports may still be on the wire (the exit
    // can be seen first), so they get this long to arrive.
    let mut reports_due: Option<tokio::time::Instant> = None;
    let outcome = loop {
        let event = match reports_due {
            None => swarm.next().await,
            Some(deadline) => match tokio::time::timeout_at(deadline, swarm.next()).await {
                Ok(event) => event,
                Err(_) => {
                    break Err(anyhow::anyhow!(
                        "the world exited (exit code 0) but its final report never arrived; logs in {}",
                        swarm.log_dir.display()
                    ));
                }
            },
        };
        match event {
            Ok(SwarmEvent::Episodes(list)) => {
                for e in list {
                    if !quiet {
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
                    episodes.push(e);
                }
            }
            Ok(SwarmEvent::Done {
                decision_steps_per_s,
            }) => break Ok(decision_steps_per_s),
            Ok(SwarmEvent::Exited {
                name,
                success: true,
                ..
            }) if name == WORLD && reports_due.is_none() => {
                reports_due = Some(tokio::time::Instant::now() + REPORT_GRACE);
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
    Ok(RunSummary::of(episodes, outcome?))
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
