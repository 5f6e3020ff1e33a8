//! `swarmbridge report RUN...`: the paper's table for the given runs as Markdown, and their
//! training curves (mean return and filter activations per episode) as SVG.
//!
//! A RUN is a training run directory (its `eval.json` gives the row, its `metrics.jsonl` the
//! curves, its `experiment.toml` the name) or a JSON file written by `swarmbridge run --json` or
//! `swarmbridge eval --json` (a row only: the slot heuristic and random references).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use swarmbridge_dashboard::report::{Series, line_chart, markdown_table, smooth};
use swarmbridge_dashboard::{read_metrics, tags};
use swarmbridge_experiment::RunDir;

use crate::runs::RunSummary;

/// Arguments of `swarmbridge report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directories or summary JSON files, in the order of the table's rows.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Where table.md, return.svg and interventions.svg go.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Episodes averaged per point of the curves (a trailing moving average).
    #[arg(long, default_value_t = 100)]
    smooth: usize,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let mut rows = Vec::new();
    let mut returns = Vec::new();
    let mut interventions = Vec::new();
    for run in &args.runs {
        if run.is_file() {
            let s = RunSummary::read_json(run)?;
            let name = if s.experiment.is_empty() {
                run.file_stem()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            } else {
                s.experiment.clone()
            };
            rows.push(s.table_row(name));
            continue;
        }
        if !run.is_dir() {
            bail!(
                "{} is neither a run directory nor a summary file",
                run.display()
            );
        }
        let run_dir = RunDir::new(run);
        let name = run_dir
            .load_experiment()
            .map(|e| e.name)
            .unwrap_or_else(|_| run.display().to_string());
        let eval = run_dir.eval_summary();
        if eval.exists() {
            rows.push(RunSummary::read_json(&eval)?.table_row(name.clone()));
        } else {
            eprintln!(
                "{}: no {} (not evaluated yet); curves only",
                run.display(),
                eval.display()
            );
        }
        let metrics = run_dir.metrics();
        if metrics.exists() {
            let scalars =
                read_metrics(&metrics).with_context(|| format!("reading {}", metrics.display()))?;
            let series = |tag: &str| Series {
                label: name.clone(),
                points: smooth(
                    &scalars
                        .iter()
                        .filter(|s| s.tag == tag)
                        .map(|s| (s.step as f64, s.value))
                        .collect::<Vec<_>>(),
                    args.smooth,
                ),
            };
            returns.push(series(tags::EPISODE_RETURN));
            interventions.push(series(tags::EPISODE_INTERVENTIONS));
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let table = markdown_table(&rows);
    print!("{table}");
    std::io::Write::flush(&mut std::io::stdout())?;
    let outputs = [
        ("table.md", table),
        (
            "return.svg",
            line_chart(
                &format!(
                    "Mean return per episode (moving average of {} episodes)",
                    args.smooth
                ),
                "environment steps",
                "episode return",
                &returns,
            ),
        ),
        (
            "interventions.svg",
            line_chart(
                &format!(
                    "Filter activations per episode (moving average of {} episodes)",
                    args.smooth
                ),
                "environment steps",
                "interventions per episode",
                &interventions,
            ),
        ),
    ];
    for (file, text) in outputs {
        let path = args.out.join(file);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "wrote table.md, return.svg and interventions.svg to {}",
        args.out.display()
    );
    Ok(())
}
