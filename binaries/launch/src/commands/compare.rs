//! `swarmbridge compare ENTRY...`: shipped policies and the references on the same evaluation
//! episodes, in one table with the paper's approach A below: what the main job prints.
//!
//! An ENTRY is `NAME` for the shipped policy `data/experiments/NAME.toml` with
//! `data/checkpoints/NAME` (under `--data`), or `slot` / `random` for the references. Every entry
//! runs on the evaluation episodes of the first shipped policy's experiment
//! ([`crate::evaluation`]), so the rows compare episode for episode.

use std::path::PathBuf;

use anyhow::{Result, bail};
use swarmbridge_dashboard::report::markdown_table;
use swarmbridge_experiment::{Experiment, PolicyKind};

use crate::claims::PAPER;
use crate::evaluation::{EvalSwarm, evaluate, evaluate_reference};
use crate::runs::Echo;
use crate::runs::SecurityArgs;

/// Arguments of `swarmbridge compare`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Shipped policies by name (data/experiments/NAME.toml, data/checkpoints/NAME), or `slot`,
    /// `random`; rows in this order. The first shipped policy's experiment gives the episodes.
    #[arg(required = true)]
    entries: Vec<String>,
    /// The folder with experiments/ and checkpoints/.
    #[arg(long, default_value = "data")]
    data: PathBuf,
    /// Evaluation episodes of every row.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Where the processes' logs go (one folder per row); default: a fresh folder under the
    /// system temp dir.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Transport lease of every process, ms.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// How the swarms are secured.
    #[command(flatten)]
    security: SecurityArgs,
}

/// What one entry names.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Entry {
    Shipped(String),
    Reference(PolicyKind),
}

impl Entry {
    fn parse(text: &str) -> Self {
        match text {
            "slot" => Self::Reference(PolicyKind::Slot),
            "random" => Self::Reference(PolicyKind::Random),
            name => Self::Shipped(name.to_owned()),
        }
    }
}

/// The paper's approach A as a last line of [`markdown_table`]'s table (its violations and
/// return are not reported).
fn paper_line() -> String {
    PAPER.a.map_or_else(String::new, |p| {
        format!(
            "| paper: approach A | {:.2} ± {:.2} | {:.2} ± {:.2} | — | — | 100 |\n",
            p.coverage.0, p.coverage.1, p.activations.0, p.activations.1
        )
    })
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let entries: Vec<Entry> = args.entries.iter().map(|e| Entry::parse(e)).collect();
    let Some(Entry::Shipped(first)) = entries.iter().find(|e| matches!(e, Entry::Shipped(_)))
    else {
        bail!("name at least one shipped policy: its experiment gives the evaluation episodes");
    };
    let experiment_of = |name: &str| args.data.join("experiments").join(format!("{name}.toml"));
    let episodes_of = Experiment::load(&experiment_of(first))?;
    let logs = match &args.log_dir {
        Some(d) => d.clone(),
        None => std::env::temp_dir().join("swarmbridge").join(format!(
            "compare-{}-{}",
            std::process::id(),
            std::time::UNIX_EPOCH.elapsed()?.as_secs()
        )),
    };
    let mut rows = Vec::with_capacity(entries.len());
    for (entry, text) in entries.iter().zip(&args.entries) {
        let swarm = EvalSwarm {
            echo: Echo::Progress,
            ..EvalSwarm::new(logs.join(text), args.lease_ms, args.security.security())
        };
        let summary = match entry {
            Entry::Shipped(name) => {
                let mut training = Experiment::load(&experiment_of(name))?;
                // The first policy's episodes for every row: the evaluation seed and arenas.
                training.learning.eval_seed = episodes_of.learning.eval_seed;
                training.run.arenas = episodes_of.run.arenas;
                let checkpoint = args.data.join("checkpoints").join(name);
                evaluate(&training, &checkpoint, args.episodes, swarm).await?
            }
            Entry::Reference(policy) => {
                evaluate_reference(&episodes_of, *policy, args.episodes, swarm).await?
            }
        };
        rows.push(summary.table_row(text.clone()));
    }
    println!(
        "\nEvery row on the same {} evaluation episodes (seed {}), greedy, filter on:\n",
        args.episodes, episodes_of.learning.eval_seed
    );
    print!("{}{}", markdown_table(&rows), paper_line());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_and_the_papers_line() {
        assert_eq!(Entry::parse("slot"), Entry::Reference(PolicyKind::Slot));
        assert_eq!(Entry::parse("random"), Entry::Reference(PolicyKind::Random));
        assert_eq!(
            Entry::parse("approach-a"),
            Entry::Shipped("approach-a".to_owned())
        );
        assert_eq!(
            paper_line(),
            "| paper: approach A | 50.14 ± 12.72 | 20.45 ± 7.49 | — | — | 100 |\n"
        );
    }
}
