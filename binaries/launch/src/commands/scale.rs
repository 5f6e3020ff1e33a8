//! `swarmbridge scale`: one task at every swarm size, at one density, through the processes and
//! in one process (DESIGN §10).
//!
//! For each N the experiment's task is [`TaskConfig::at_density_of`] N: the arena's area grows
//! with the number of agents and everything per agent stays. At each N the slot heuristic, the
//! random policy and, with `--checkpoint`, a learned policy zero-shot fly the same evaluation
//! episodes through a swarm of processes ([`crate::evaluation`]); the references fly them in this
//! process too ([`ReferenceRunner`]), for what the processes cost. The results go to
//! `scale.json`, `scale.md`, `coverage.svg` and `cost.svg` in `--out`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use swarmbridge_dashboard::report::{Series, line_chart};
use swarmbridge_experiment::{Experiment, PolicyKind};
use swarmbridge_sim::ReferenceRunner;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_task::policy::{RandomPolicy, SlotHeuristic};

use crate::evaluation::{EvalSwarm, evaluate, evaluate_reference, evaluation_of};
use crate::runs::{Echo, RunSummary, SecurityArgs};

/// Arguments of `swarmbridge scale`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Swarm sizes, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [3, 5, 10, 15, 20])]
    agents: Vec<usize>,
    /// The experiment whose task (at its own N) sets the density kept at every N; the built-in
    /// default if omitted. A checkpoint's training experiment when `--checkpoint` is given.
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// A checkpoint whose greedy policy flies every N zero-shot, beside the references.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Evaluation episodes of every (N, policy).
    #[arg(long, default_value_t = 8)]
    episodes: usize,
    /// Arenas of every run.
    #[arg(long, default_value_t = 4)]
    arenas: usize,
    /// Where scale.json, scale.md, coverage.svg and cost.svg go (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Where the processes' logs go (one folder per run); default: `--out`/logs.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Transport lease of every process, ms.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// How the swarms are secured.
    #[command(flatten)]
    security: SecurityArgs,
}

/// One (N, policy) of a scale run: a row of `scale.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ScaleRow {
    /// Agents, N.
    pub agents: usize,
    /// `slot`, `random` or `learned`.
    pub policy: String,
    /// The arena's side at this N, m.
    pub arena_side_m: f64,
    /// Episodes flown through the processes.
    pub episodes: usize,
    /// Coverage, % of decision steps with a T1–T2 path: mean and standard deviation over episodes.
    pub coverage_mean: f64,
    /// See `coverage_mean`.
    pub coverage_std: f64,
    /// Interventions per episode, mean.
    pub interventions_mean: f64,
    /// Safety violations, all episodes.
    pub safety_violations: u64,
    /// Collisions (UAVs closer than 2ρ), all episodes.
    pub collisions: u64,
    /// Smallest inter-UAV distance of any episode, m.
    pub min_distance_m: f64,
    /// Arena decision steps per second through the processes (every arena's steps summed).
    pub decision_steps_per_s: f64,
    /// Agent decision steps per second through the processes: `decision_steps_per_s × N`.
    pub agent_steps_per_s: f64,
    /// Wall time of one agent's decision step through the processes, µs.
    pub us_per_agent_step: f64,
    /// Arena decision steps per second of the same episodes in this process (references only).
    pub in_process_decision_steps_per_s: Option<f64>,
}

impl ScaleRow {
    fn new(task: &TaskConfig, policy: &str, s: &RunSummary, in_process: Option<f64>) -> Self {
        let n = task.agents;
        let agent_steps = s.decision_steps_per_s * n as f64;
        Self {
            agents: n,
            policy: policy.to_owned(),
            arena_side_m: task.arena_side_m(),
            episodes: s.episodes,
            coverage_mean: s.coverage_mean,
            coverage_std: s.coverage_std,
            interventions_mean: s.interventions_mean,
            safety_violations: s.safety_violations,
            collisions: s.collisions,
            min_distance_m: s.min_distance_m,
            decision_steps_per_s: s.decision_steps_per_s,
            agent_steps_per_s: agent_steps,
            us_per_agent_step: 1e6 / agent_steps.max(1e-9),
            in_process_decision_steps_per_s: in_process,
        }
    }
}

/// The policies of a scale run, in their table order.
fn policies(checkpoint: bool) -> Vec<PolicyKind> {
    let mut p = vec![PolicyKind::Slot, PolicyKind::Random];
    if checkpoint {
        p.push(PolicyKind::Learned);
    }
    p
}

fn policy_name(p: PolicyKind) -> String {
    format!("{p:?}").to_lowercase()
}

/// The evaluation episodes of `experiment` flown by `policy` (a reference) in this process:
/// arena decision steps per second.
fn in_process(experiment: &Experiment, policy: PolicyKind, episodes: usize) -> Result<f64> {
    let evaluation = evaluation_of(experiment, episodes)?;
    let n = evaluation.task.agents;
    let mut runner = ReferenceRunner::new(evaluation.task.clone(), evaluation.design()?)?;
    let started = Instant::now();
    let mut steps = 0usize;
    for arena in 0..evaluation.run.arenas {
        for episode in 0..evaluation.episodes_of_arena(arena) {
            let seed = evaluation.episode_seed(arena, episode);
            steps += match policy {
                PolicyKind::Random => runner.run_episode(seed, &mut RandomPolicy::team(seed, n)),
                PolicyKind::Slot => runner.run_episode(seed, &mut vec![SlotHeuristic; n]),
                other => bail!("the {other:?} policy is not flown in one process here"),
            }
            .decision_steps;
        }
    }
    Ok(steps as f64 / started.elapsed().as_secs_f64().max(1e-9))
}

/// The Markdown table of `rows`.
fn table(rows: &[ScaleRow]) -> String {
    let mut t = String::from(
        "| N | policy | arena side (m) | coverage (%) | interventions / episode | violations | \
         collisions | min distance (m) | decision steps/s | agent steps/s | µs per agent step | \
         in one process (steps/s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let own = r
            .in_process_decision_steps_per_s
            .map_or_else(|| "—".to_owned(), |v| format!("{v:.0}"));
        t.push_str(&format!(
            "| {} | {} | {:.1} | {:.2} ± {:.2} | {:.2} | {} | {} | {:.3} | {:.1} | {:.0} | {:.0} | {own} |\n",
            r.agents,
            r.policy,
            r.arena_side_m,
            r.coverage_mean,
            r.coverage_std,
            r.interventions_mean,
            r.safety_violations,
            r.collisions,
            r.min_distance_m,
            r.decision_steps_per_s,
            r.agent_steps_per_s,
            r.us_per_agent_step,
        ));
    }
    t
}

/// One series per policy of `value` against N.
fn series_by_policy(
    rows: &[ScaleRow],
    label: impl Fn(&str) -> String,
    value: impl Fn(&ScaleRow) -> Option<f64>,
) -> Vec<Series> {
    let mut names: Vec<&str> = rows.iter().map(|r| r.policy.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    names
        .into_iter()
        .filter_map(|name| {
            let points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.policy == name)
                .filter_map(|r| value(r).map(|v| (r.agents as f64, v)))
                .collect();
            (!points.is_empty()).then(|| Series {
                label: label(name),
                points,
            })
        })
        .collect()
}

/// Writes `text` to `dir/name`.
fn write(dir: &Path, name: &str, text: &str) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// Writes the run's four files into `dir`.
fn write_outputs(dir: &Path, rows: &[ScaleRow]) -> Result<()> {
    write(dir, "scale.json", &serde_json::to_string_pretty(rows)?)?;
    write(dir, "scale.md", &table(rows))?;
    let coverage = series_by_policy(rows, str::to_owned, |r| Some(r.coverage_mean));
    write(
        dir,
        "coverage.svg",
        &line_chart(
            "Coverage against swarm size, one density",
            "agents N",
            "coverage (%)",
            &coverage,
        ),
    )?;
    let mut cost = series_by_policy(
        rows,
        |p| format!("{p}, through the processes"),
        |r| Some(r.agent_steps_per_s),
    );
    cost.extend(series_by_policy(
        rows,
        |p| format!("{p}, in one process"),
        |r| {
            r.in_process_decision_steps_per_s
                .map(|v| v * r.agents as f64)
        },
    ));
    write(
        dir,
        "cost.svg",
        &line_chart(
            "Agent decision steps per second against swarm size",
            "agents N",
            "agent decision steps / s",
            &cost,
        ),
    )
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    if args.agents.is_empty() {
        bail!("--agents names no swarm size");
    }
    let base = Experiment::load_or_default(args.experiment.as_deref())?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let log_root = args
        .log_dir
        .clone()
        .unwrap_or_else(|| args.out.join("logs"));
    let security = args.security.security();
    let mut rows = Vec::new();
    for &n in &args.agents {
        let mut experiment = base.clone();
        experiment.name = format!("{}-n{n}", base.name);
        experiment.task = base.task.at_density_of(n);
        experiment.run.arenas = args.arenas;
        experiment.validate()?;
        for policy in policies(args.checkpoint.is_some()) {
            let name = policy_name(policy);
            let log_dir = log_root.join(format!("n{n}-{name}"));
            std::fs::create_dir_all(&log_dir)
                .with_context(|| format!("creating {}", log_dir.display()))?;
            let (summary, own) = match (policy, &args.checkpoint) {
                (PolicyKind::Learned, Some(checkpoint)) => {
                    let swarm = EvalSwarm {
                        echo: Echo::Progress,
                        ..EvalSwarm::new(log_dir, args.lease_ms, security.clone())
                    };
                    let s = evaluate(&experiment, checkpoint, args.episodes, swarm).await?;
                    (s, None)
                }
                _ => {
                    let swarm = EvalSwarm {
                        echo: Echo::Progress,
                        ..EvalSwarm::new(log_dir, args.lease_ms, security.clone())
                    };
                    let s = evaluate_reference(&experiment, policy, args.episodes, swarm).await?;
                    (s, Some(in_process(&experiment, policy, args.episodes)?))
                }
            };
            let row = ScaleRow::new(&experiment.task, &name, &summary, own);
            eprintln!(
                "N = {n:>2} {name:<7} coverage {:5.1} %  violations {}  collisions {}  {:.0} agent steps/s",
                row.coverage_mean, row.safety_violations, row.collisions, row.agent_steps_per_s
            );
            rows.push(row);
            // Written after every run, so that a long scale run shows what it has so far.
            write_outputs(&args.out, &rows)?;
        }
    }
    print!("{}", table(&rows));
    let unsafe_runs = rows
        .iter()
        .filter(|r| r.safety_violations > 0 || r.collisions > 0)
        .count();
    if unsafe_runs > 0 {
        bail!(
            "{unsafe_runs} runs had safety violations or collisions (see {})",
            args.out.join("scale.md").display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(agents: usize, policy: &str, in_process: Option<f64>) -> ScaleRow {
        let task = TaskConfig::default().at_density_of(agents);
        let summary = RunSummary {
            decision_steps_per_s: 100.0,
            ..RunSummary::of(Vec::new(), 100.0)
        };
        ScaleRow::new(&task, policy, &summary, in_process)
    }

    #[test]
    fn rows_count_every_agents_steps_and_the_charts_have_a_line_per_policy() {
        let rows = vec![
            row(3, "slot", Some(300.0)),
            row(3, "learned", None),
            row(12, "slot", Some(100.0)),
            row(12, "learned", None),
        ];
        assert!((rows[2].agent_steps_per_s - 1200.0).abs() < 1e-9);
        assert!((rows[2].us_per_agent_step - 1e6 / 1200.0).abs() < 1e-9);
        assert!((rows[2].arena_side_m - 40.0).abs() < 1e-9);
        let coverage = series_by_policy(&rows, str::to_owned, |r| Some(r.coverage_mean));
        assert_eq!(coverage.len(), 2);
        let own = series_by_policy(&rows, str::to_owned, |r| r.in_process_decision_steps_per_s);
        assert_eq!(own.len(), 1, "only the references ran in one process");
        assert_eq!(own[0].points, vec![(3.0, 300.0), (12.0, 100.0)]);
        let t = table(&rows);
        assert_eq!(t.lines().count(), 2 + rows.len());
        assert!(t.contains("| 12 | learned |"), "{t}");
    }
}
