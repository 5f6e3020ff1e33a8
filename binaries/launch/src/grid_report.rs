//! The report of a grid (`swarmbridge grid`): per experiment, the evaluation's coverage,
//! activations and return as the mean over seeds with a 95 % confidence interval and the
//! per-seed values, beside the paper's; the paper's four claims tested over the seeds
//! ([`crate::claims`]); and training curves with a band over seeds. The figures are gathered
//! from the run directories here and rendered by pure functions.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use swarmbridge_dashboard::report::{
    Banded, TableRow, band_over_runs, banded_chart, markdown_table,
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

/// What one finished run of the grid measured.
#[derive(Debug, Clone, PartialEq)]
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
    /// Safety violations over every training episode (demonstrations too), every session.
    pub training_violations: u64,
    /// Training episodes of the policy's own: (environment step, return).
    pub returns: Vec<(f64, f64)>,
    /// The same episodes' (environment step, filter activations).
    pub activations: Vec<(f64, f64)>,
}

/// An evaluation's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// Gathers the figures of every finished run, renders the report and writes `table.md` and the
/// curves to `out`.
pub fn write(grid: &Grid, runs: &[GridRun], out: &Path, command: &str) -> Result<()> {
    let figures = runs
        .iter()
        .filter(|r| Stage::of(&r.dir) == Stage::Done)
        .map(gather)
        .collect::<Result<Vec<_>>>()?;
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
    Ok(RunFigures {
        experiment: run.experiment.name.clone(),
        seed: run.seed,
        env_steps: run.experiment.learning.env_steps,
        filter_in_training: run.experiment.task.filter.enabled,
        eval: Row {
            episodes: eval.episodes,
            coverage: eval.coverage_mean,
            activations: eval.interventions_mean,
            ret: eval.mean_return,
            violations: eval.safety_violations,
        },
        training_violations,
        returns: points(tags::EPISODE_RETURN),
        activations: points(tags::EPISODE_INTERVENTIONS),
    })
}

/// Each named experiment's curve (selected from its runs) as the mean over its seeds with a
/// band, binned into [`CURVE_BINS`] per run.
fn curves_over_seeds(
    figures: &[RunFigures],
    names: &[String],
    select: &dyn Fn(&RunFigures) -> &Vec<(f64, f64)>,
) -> Vec<Banded> {
    names
        .iter()
        .filter_map(|name| {
            let runs: Vec<&RunFigures> = figures.iter().filter(|f| &f.experiment == name).collect();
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
        late_return: get(&|r| late_mean(&r.returns, r.env_steps)),
        late_activations: get(&|r| late_mean(&r.activations, r.env_steps)),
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
        let train_violations: u64 = runs.iter().map(|r| r.training_violations).sum();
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
            training_violations: 0,
            returns: vec![(10.0, 1.0), (90.0, 2.0 + seed as f64)],
            activations: vec![(10.0, 5.0), (90.0, 6.0)],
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
        let figures = [run("a", 1, 50.0), run("a", 2, 50.0), run("b", 1, 40.0)];
        let names = ["a".to_owned(), "b".to_owned(), "none".to_owned()];
        let curves = curves_over_seeds(&figures, &names, &|f| &f.returns);
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].series.label, "a (2 seeds)");
        // Bins of 100/40 = 2.5 steps: the episodes at 10 and 90; at 90 the seeds give 3 and 4.
        assert_eq!(curves[0].series.points.len(), 2);
        assert!((curves[0].series.points[1].1 - 3.5).abs() < 1e-12);
        assert!(curves[0].band[1].1 < 3.5 && curves[0].band[1].2 > 3.5);
    }
}
