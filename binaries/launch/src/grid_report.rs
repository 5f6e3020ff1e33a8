//! The report of a grid (`swarmbridge grid`): per experiment, the evaluation's coverage,
//! activations and return as the mean over seeds with a 95 % confidence interval and the
//! per-seed values, beside the paper's; the paper's four claims tested over the seeds
//! ([`crate::claims`]); and training curves with a band over seeds.
//!
//! The report is made from one record per finished run ([`RunFigures`], `runs/<run>.json` beside
//! `table.md`), not from the run directories: those hold checkpoints and event files, live
//! outside the checkout and are lost with their machine, while the records are small enough to
//! commit, so a report (and a grid's claim to have finished a run) outlives the runs it was made
//! from. A record is written from its run directory when the run is evaluated and again whenever
//! the directory is there; the rendering is pure.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use swarmbridge_dashboard::report::{
    Banded, TableRow, band_over_runs, banded_chart, binned, markdown_table,
};
use swarmbridge_dashboard::stats::Interval;
use swarmbridge_dashboard::{read_metrics, tags};

use crate::claims::{self, Approaches, Claim, PAPER, PaperRow, Samples, late_mean};
use crate::commands::grid::{Grid, GridRun, Stage, run_name};
use crate::runs::RunSummary;

/// Confidence level of every interval.
const LEVEL: f64 = 0.95;

/// Bins per training run in the curves.
const CURVE_BINS: u64 = 40;

/// The folder of the report that holds the records of its runs.
const RECORDS: &str = "runs";

/// What one finished run of the grid measured: its record, as kept in the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFigures {
    /// Its experiment's name.
    pub experiment: String,
    /// Its seed.
    pub seed: u64,
    /// Its environment steps.
    pub env_steps: u64,
    /// Whether it trained with the filter on.
    pub filter_in_training: bool,
    /// Coverage, activations, return and violations of its evaluation.
    pub eval: Row,
    /// Safety violations over every training episode (demonstrations too), every session
    /// (none: not recorded).
    pub training_violations: Option<u64>,
    /// Mean return of the policy's own training episodes in the last [`claims::LATE_FRACTION`]
    /// of its steps ([`late_mean`]; none: no such episodes, or not recorded).
    pub late_return: Option<f64>,
    /// Mean activations per episode of the same episodes.
    pub late_activations: Option<f64>,
    /// The policy's own training episodes' return, binned into [`CURVE_BINS`]: (bin centre in
    /// environment steps, mean). Binning again at the same width leaves it as it is, so the
    /// curves over seeds are what they would be from every episode.
    pub returns: Vec<(f64, f64)>,
    /// The same episodes' filter activations, binned alike.
    pub activations: Vec<(f64, f64)>,
    /// Where the figures come from when not from the run's own directory (a record written by
    /// hand from an earlier report whose run directory was lost, say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// An evaluation's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// Episodes.
    pub episodes: usize,
    /// Coverage %, mean over episodes.
    pub coverage: f64,
    /// Activations per episode, mean.
    pub activations: f64,
    /// Mean return.
    pub ret: f64,
    /// Safety violations over its episodes.
    pub violations: u64,
}

/// Where the record of the run named `run` is kept in the report `report`.
pub fn record_path(report: &Path, run: &str) -> std::path::PathBuf {
    report.join(RECORDS).join(format!("{run}.json"))
}

/// Writes the record of `run`, which must be done, into the report `report`.
pub fn record(run: &GridRun, report: &Path) -> Result<RunFigures> {
    let figures = gather(run)?;
    let path = record_path(report, &run_name(&run.experiment.name, run.seed));
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let json = serde_json::to_string_pretty(&figures).context("encoding a run's record")?;
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    Ok(figures)
}

/// The record of `run` in the report `report`, if there is one; an error if it is unreadable, is
/// another run's, or is of another setting (environment steps, evaluation episodes) than the
/// grid's now: a record counts its run as done, so a stale one would stand for a run never made.
pub fn recorded(run: &GridRun, eval_episodes: usize, report: &Path) -> Result<Option<RunFigures>> {
    let path = record_path(report, &run_name(&run.experiment.name, run.seed));
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let figures: RunFigures = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a run's record", path.display()))?;
    if figures.experiment != run.experiment.name || figures.seed != run.seed {
        bail!(
            "{} is the record of {} seed {}, not of {} seed {}",
            path.display(),
            figures.experiment,
            figures.seed,
            run.experiment.name,
            run.seed
        );
    }
    let asked = (run.experiment.learning.env_steps, eval_episodes);
    if (figures.env_steps, figures.eval.episodes) != asked {
        bail!(
            "{} records {} environment steps and {} evaluation episodes, the grid asks for {} and \
             {}: delete the record to make the run again",
            path.display(),
            figures.env_steps,
            figures.eval.episodes,
            asked.0,
            asked.1
        );
    }
    Ok(Some(figures))
}

/// Records every run whose directory says it is done, gathers the records of every finished
/// run (its directory's, else the report's), renders the report and writes `table.md` and the
/// curves to `out`.
pub fn write(grid: &Grid, runs: &[GridRun], out: &Path, command: &str) -> Result<()> {
    let mut figures = Vec::new();
    for r in runs {
        if Stage::of(&r.dir) == Stage::Done {
            figures.push(record(r, out)?);
        } else if let Some(f) = recorded(r, grid.eval_episodes, out)? {
            figures.push(f);
        }
    }
    let names: Vec<String> = grid.experiments.iter().map(|e| e.name.clone()).collect();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let markdown = render(&names, grid.roles.as_ref(), &figures, runs.len(), command);
    let mut files = vec![("table.md".to_owned(), markdown.clone())];
    let curves = |select: &dyn Fn(&RunFigures) -> &Vec<(f64, f64)>, names: &[String]| {
        curves_over_seeds(&figures, names, select)
    };
    let charts: Vec<(&str, &str, Vec<String>)> = {
        let mut c = vec![("all", "every experiment", names)];
        if let Some(roles) = &grid.roles {
            c.push((
                "fig2",
                "approach-a against approach-a-node",
                vec![roles.a.clone(), roles.a_node.clone()],
            ));
        }
        c
    };
    for (prefix, what, names) in charts {
        files.push((
            format!("{prefix}-return.svg"),
            banded_chart(
                &format!("Training return per episode, {what} (mean over seeds, 95 % band)"),
                "environment steps",
                "episode return",
                &curves(&|f| &f.returns, &names),
            ),
        ));
        files.push((
            format!("{prefix}-interventions.svg"),
            banded_chart(
                &format!("Filter activations per episode, {what} (mean over seeds, 95 % band)"),
                "environment steps",
                "interventions per episode",
                &curves(&|f| &f.activations, &names),
            ),
        ));
    }
    for (file, text) in files {
        let path = out.join(file);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    print!("{markdown}");
    eprintln!("wrote the grid's report to {}", out.display());
    Ok(())
}

fn gather(run: &GridRun) -> Result<RunFigures> {
    let eval = RunSummary::read_json(&run.dir.eval_summary())?;
    let metrics = run.dir.metrics();
    let scalars =
        read_metrics(&metrics).with_context(|| format!("reading {}", metrics.display()))?;
    let points = |tag: &str| -> Vec<(f64, f64)> {
        scalars
            .iter()
            .filter(|s| s.tag == tag)
            .map(|s| (s.step as f64, s.value))
            .collect()
    };
    let training_violations = scalars
        .iter()
        .filter(|s| {
            s.tag == tags::EPISODE_SAFETY_VIOLATIONS
                || s.tag == tags::DEMONSTRATION_SAFETY_VIOLATIONS
        })
        .map(|s| s.value)
        .sum::<f64>() as u64;
    let env_steps = run.experiment.learning.env_steps;
    let width = env_steps as f64 / CURVE_BINS as f64;
    let finite = |x: f64| x.is_finite().then_some(x);
    let returns = points(tags::EPISODE_RETURN);
    let activations = points(tags::EPISODE_INTERVENTIONS);
    Ok(RunFigures {
        experiment: run.experiment.name.clone(),
        seed: run.seed,
        env_steps,
        filter_in_training: run.experiment.task.filter.enabled,
        eval: Row {
            episodes: eval.episodes,
            coverage: eval.coverage_mean,
            activations: eval.interventions_mean,
            ret: eval.mean_return,
            violations: eval.safety_violations,
        },
        training_violations: Some(training_violations),
        late_return: finite(late_mean(&returns, env_steps)),
        late_activations: finite(late_mean(&activations, env_steps)),
        returns: binned(&returns, width),
        activations: binned(&activations, width),
        source: None,
    })
}

/// Each named experiment's curve (selected from its runs) as the mean over the seeds that have
/// it, with a band, binned into [`CURVE_BINS`] per run.
fn curves_over_seeds(
    figures: &[RunFigures],
    names: &[String],
    select: &dyn Fn(&RunFigures) -> &Vec<(f64, f64)>,
) -> Vec<Banded> {
    names
        .iter()
        .filter_map(|name| {
            // A record without curves (its run directory lost) would empty every bin.
            let runs: Vec<&RunFigures> = figures
                .iter()
                .filter(|f| &f.experiment == name && !select(f).is_empty())
                .collect();
            let width = runs.first()?.env_steps as f64 / CURVE_BINS as f64;
            let curves: Vec<Vec<(f64, f64)>> = runs.iter().map(|f| select(f).clone()).collect();
            Some(band_over_runs(
                &format!("{name} ({} seeds)", runs.len()),
                &curves,
                width,
                LEVEL,
            ))
        })
        .collect()
}

/// The figures of one experiment's runs, one value per seed.
fn samples(figures: &[&RunFigures]) -> Samples {
    let get = |f: &dyn Fn(&RunFigures) -> f64| figures.iter().map(|r| f(r)).collect();
    Samples {
        seeds: figures.iter().map(|r| r.seed).collect(),
        coverage: get(&|r| r.eval.coverage),
        activations: get(&|r| r.eval.activations),
        ret: get(&|r| r.eval.ret),
        late_return: get(&|r| r.late_return.unwrap_or(f64::NAN)),
        late_activations: get(&|r| r.late_activations.unwrap_or(f64::NAN)),
    }
}

fn mean_ci(xs: &[f64]) -> String {
    let i = Interval::of(xs, LEVEL);
    if i.half_width.is_finite() {
        format!("{:.2} ± {:.2}", i.mean, i.half_width)
    } else {
        format!("{:.2}", i.mean)
    }
}

fn list(xs: &[f64], decimals: usize) -> String {
    xs.iter()
        .map(|x| format!("{x:.decimals$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn p_value(p: f64) -> String {
    if p.is_nan() {
        "—".to_owned()
    } else if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

fn paper_cell(row: Option<PaperRow>) -> String {
    row.map_or_else(
        || "—".to_owned(),
        |p| {
            format!(
                "{:.2} ± {:.2} %, {:.2} ± {:.2}",
                p.coverage.0, p.coverage.1, p.activations.0, p.activations.1
            )
        },
    )
}

/// The report as Markdown: the per-experiment table in `names`' order, the claims if `roles`
/// are given, and every run's row.
pub fn render(
    names: &[String],
    roles: Option<&Approaches<String>>,
    figures: &[RunFigures],
    runs_in_grid: usize,
    command: &str,
) -> String {
    let mut md = String::new();
    let by_name = |name: &str| -> Vec<&RunFigures> {
        figures.iter().filter(|f| f.experiment == name).collect()
    };
    let paper_of = |name: &str| -> Option<PaperRow> {
        let roles = roles?;
        let papers = PAPER.named();
        roles
            .named()
            .iter()
            .zip(papers)
            .find(|((_, n), _)| n.as_str() == name)
            .and_then(|(_, (_, p))| *p)
    };
    let _ = writeln!(
        md,
        "# The grid's report\n\n`{command}`\n\n{} of {runs_in_grid} runs done. Each run's final \
         checkpoint is evaluated on the same episodes (greedy, filter on, the full task); a cell \
         is the mean over seeds ± the half-width of its {:.0} % confidence interval (Student's t), \
         then the per-seed values in seed order.\n",
        figures.len(),
        LEVEL * 100.0
    );
    md.push_str(
        "| Experiment | Seeds | Coverage (%) | Activations / episode | Return | Safety violations \
         (evaluation; training) | Coverage per seed | Activations per seed | Return per seed | \
         Paper: coverage, activations |\n|---|---:|---:|---:|---:|---:|---|---|---|---|\n",
    );
    for name in names {
        let runs = by_name(name);
        if runs.is_empty() {
            let _ = writeln!(
                md,
                "| {name} | 0 | | | | | | | | {} |",
                paper_cell(paper_of(name))
            );
            continue;
        }
        let s = samples(&runs);
        let eval_violations: u64 = runs.iter().map(|r| r.eval.violations).sum();
        let train_violations = runs
            .iter()
            .map(|r| r.training_violations)
            .sum::<Option<u64>>()
            .map_or_else(|| "not recorded".to_owned(), |v| v.to_string());
        let filter_off = runs.iter().any(|r| !r.filter_in_training);
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {} | {eval_violations}; {train_violations}{} | {} | {} | {} | {} |",
            runs.len(),
            mean_ci(&s.coverage),
            mean_ci(&s.activations),
            mean_ci(&s.ret),
            if filter_off {
                " (filter off in training)"
            } else {
                ""
            },
            list(&s.coverage, 2),
            list(&s.activations, 2),
            list(&s.ret, 1),
            paper_cell(paper_of(name)),
        );
    }
    if let Some(roles) = roles {
        let role = |name: &String| samples(&by_name(name));
        let samples = Approaches {
            baseline: role(&roles.baseline),
            a: role(&roles.a),
            b: role(&roles.b),
            c: role(&roles.c),
            a_node: role(&roles.a_node),
        };
        let _ = writeln!(
            md,
            "\n## The paper's claims\n\nOne-sided Welch t-tests over the seeds, α = {}; a claim's \
             p is the largest of its parts' (all must hold). Beside each, the paired t-test over \
             the seeds both approaches ran (a grid seed sets the initial network and the \
             episodes of every approach alike), reported but not part of the verdict. \"Late in training\": the policy's \
             own episodes in the last {:.0} % of the environment steps. Roles: baseline = {}, A = \
             {}, B = {}, C = {}, A-node = {}.\n",
            claims::ALPHA,
            claims::LATE_FRACTION * 100.0,
            roles.baseline,
            roles.a,
            roles.b,
            roles.c,
            roles.a_node
        );
        md.push_str(&claims_table(&claims::claims(&samples)));
    }
    md.push_str("\n## Every run\n\n");
    let rows: Vec<TableRow> = figures
        .iter()
        .map(|f| TableRow {
            name: run_name(&f.experiment, f.seed),
            episodes: f.eval.episodes,
            coverage_mean: f.eval.coverage,
            coverage_std: f64::NAN,
            interventions_mean: f.eval.activations,
            interventions_std: f64::NAN,
            safety_violations: f.eval.violations,
            mean_return: f.eval.ret,
        })
        .collect();
    md.push_str(&markdown_table(&rows).replace(" ± NaN", ""));
    let sourced: Vec<&RunFigures> = figures.iter().filter(|f| f.source.is_some()).collect();
    if !sourced.is_empty() {
        md.push_str("\nRecords not written from their run's own directory:\n\n");
        for f in sourced {
            let _ = writeln!(
                md,
                "- {}: {}",
                run_name(&f.experiment, f.seed),
                f.source.as_deref().unwrap_or_default()
            );
        }
    }
    md
}

/// The claims as a Markdown table, one row per claim, its parts in one cell.
pub fn claims_table(claims: &[Claim]) -> String {
    let mut md = String::from(
        "| # | Claim | Verdict | p | Parts: difference of means, Welch's t, df, p; paired over n seeds: t, p | Paper |\n|---|---|---|---:|---|---|\n",
    );
    for c in claims {
        let parts = c
            .parts
            .iter()
            .map(|p| {
                format!(
                    "{}: {:+.2}, t = {:.2}, df = {:.1}, p = {}; paired (n = {}): t = {:.2}, p = {}",
                    p.alternative,
                    p.difference,
                    p.welch.t,
                    p.welch.df,
                    p_value(p.p),
                    p.paired.1,
                    p.paired.0.t,
                    p_value(p.p_paired)
                )
            })
            .collect::<Vec<_>>()
            .join("<br>");
        let _ = writeln!(
            md,
            "| {} | {} | **{}** | {} | {parts} | {} |",
            c.number,
            c.statement,
            c.verdict,
            p_value(c.p),
            c.paper
        );
    }
    md
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // tests compare exact values on purpose
mod tests {
    use super::*;

    fn run(experiment: &str, seed: u64, coverage: f64) -> RunFigures {
        RunFigures {
            experiment: experiment.to_owned(),
            seed,
            env_steps: 100,
            filter_in_training: experiment != "base",
            eval: Row {
                episodes: 100,
                coverage,
                activations: 10.0 + seed as f64,
                ret: coverage * 100.0,
                violations: 0,
            },
            training_violations: Some(0),
            late_return: Some(2.0 + seed as f64),
            late_activations: Some(6.0),
            returns: vec![(10.0, 1.0), (90.0, 2.0 + seed as f64)],
            activations: vec![(10.0, 5.0), (90.0, 6.0)],
            source: None,
        }
    }

    #[test]
    fn the_table_has_means_intervals_per_seed_values_and_the_claims() {
        let names: Vec<String> = ["base", "a", "b", "c", "node"].map(String::from).to_vec();
        let roles = Approaches {
            baseline: "base".to_owned(),
            a: "a".to_owned(),
            b: "b".to_owned(),
            c: "c".to_owned(),
            a_node: "node".to_owned(),
        };
        let mut figures = Vec::new();
        for (name, cov) in [("base", 30.0), ("a", 50.0), ("b", 49.0), ("c", 11.0)] {
            for seed in 1..=3 {
                figures.push(run(name, seed, cov + seed as f64));
            }
        }
        let md = render(&names, Some(&roles), &figures, 15, "swarmbridge grid x");
        // a: 51, 52, 53: mean 52, s 1, half width t_{.975,2}/√3 = 2.48.
        assert!(md.contains("| a | 3 | 52.00 ± 2.48 |"), "{md}");
        assert!(md.contains("51.00, 52.00, 53.00"), "{md}");
        assert!(md.contains("50.14 ± 12.72 %, 20.45 ± 7.49"), "{md}");
        assert!(md.contains("(filter off in training)"), "{md}");
        assert!(md.contains("| node | 0 |"), "{md}");
        assert!(md.contains("12 of 15 runs done"), "{md}");
        // Claim 1 holds (52 against 32); claim 4 cannot be tested without approach-a-node.
        assert!(
            md.contains("| 1 | approach-a's coverage is above the baseline's | **supported** |"),
            "{md}"
        );
        assert!(
            md.contains("| 4 |") && md.contains("**not established** | — |"),
            "{md}"
        );
        assert!(
            md.contains("| a-s2 | 52.00 | 12.00 | 0 | 5200.00 | 100 |"),
            "{md}"
        );
    }

    #[test]
    fn curves_are_banded_per_experiment() {
        let mut lost = run("a", 3, 50.0);
        lost.returns.clear();
        let figures = [
            run("a", 1, 50.0),
            run("a", 2, 50.0),
            run("b", 1, 40.0),
            lost,
        ];
        let names = ["a".to_owned(), "b".to_owned(), "none".to_owned()];
        let curves = curves_over_seeds(&figures, &names, &|f| &f.returns);
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].series.label, "a (2 seeds)");
        // Bins of 100/40 = 2.5 steps: the episodes at 10 and 90; at 90 the seeds give 3 and 4.
        assert_eq!(curves[0].series.points.len(), 2);
        assert!((curves[0].series.points[1].1 - 3.5).abs() < 1e-12);
        assert!(curves[0].band[1].1 < 3.5 && curves[0].band[1].2 > 3.5);
    }

    #[test]
    fn a_record_is_read_back_for_its_own_run_and_setting_only() {
        use crate::commands::grid::seeded;
        use swarmbridge_experiment::{Experiment, RunDir};
        let report = std::env::temp_dir().join(format!("sb-grid-record-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&report);
        let experiment = Experiment {
            name: "a".to_owned(),
            ..Experiment::default()
        };
        let figures = run("a", 2, 50.0);
        let grid_run = |seed, env_steps| {
            let mut experiment = seeded(&experiment, seed);
            experiment.learning.env_steps = env_steps;
            GridRun {
                experiment,
                seed,
                dir: RunDir::new(report.join("no-such-run")),
            }
        };
        let (steps, episodes) = (figures.env_steps, figures.eval.episodes);
        assert_eq!(
            recorded(&grid_run(2, steps), episodes, &report).unwrap(),
            None
        );
        std::fs::create_dir_all(report.join(RECORDS)).unwrap();
        let json = serde_json::to_string_pretty(&figures).unwrap();
        std::fs::write(record_path(&report, "a-s2"), &json).unwrap();
        assert_eq!(
            recorded(&grid_run(2, steps), episodes, &report).unwrap(),
            Some(figures)
        );
        // Negative controls: the record of a grid with other steps or evaluation episodes, and
        // the same file under another run's name, are refused, not counted.
        let e = recorded(&grid_run(2, 2 * steps), episodes, &report).unwrap_err();
        assert!(e.to_string().contains("delete the record"), "{e}");
        assert!(recorded(&grid_run(2, steps), episodes + 1, &report).is_err());
        std::fs::write(record_path(&report, "a-s3"), &json).unwrap();
        let e = recorded(&grid_run(3, steps), episodes, &report)
            .unwrap_err()
            .to_string();
        assert!(e.contains("record of a seed 2"), "{e}");
        std::fs::write(record_path(&report, "a-s3"), "{").unwrap();
        assert!(recorded(&grid_run(3, steps), episodes, &report).is_err());
        std::fs::remove_dir_all(&report).unwrap();
    }

    #[test]
    fn a_record_without_training_figures_leaves_them_out_of_the_table() {
        let names: Vec<String> = ["a".to_owned()].to_vec();
        let mut f = run("a", 1, 50.0);
        f.training_violations = None;
        f.source = Some("transcribed".to_owned());
        let md = render(&names, None, &[f, run("a", 2, 50.0)], 2, "x");
        assert!(md.contains("| 0; not recorded |"), "{md}");
        assert!(md.contains("- a-s1: transcribed"), "{md}");
    }
}
