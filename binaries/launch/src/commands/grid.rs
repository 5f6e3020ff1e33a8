//! `swarmbridge grid FILE --out DIR`: every experiment of a grid file trained on every seed, one
//! run directory each, each final checkpoint evaluated on the same episodes, then the report.
//!
//! Resumable by running it again: a run's own directory says how far it got ([`Stage`]), so
//! finished runs are skipped, a run stopped mid-way resumes from its checkpoint, and a run
//! trained but not evaluated is evaluated. A run is also finished when the report holds its
//! record ([`grid_report::recorded`]), which it gets as soon as it is evaluated: keep the report
//! in the checkout and commit its records, and the grid continues on another machine where the
//! run directories are gone. Once every run is done, running it again only writes the report
//! again.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use swarmbridge_experiment::{Experiment, RunDir};
use swarmbridge_qnet::checkpoint;

use crate::claims::Approaches;
use crate::evaluation::{EvalSwarm, evaluate};
use crate::grid_report;
use crate::runs::{SecurityArgs, print_row};
use crate::swarm::stop_signals;
use crate::training::{create, train};

/// Arguments of `swarmbridge grid`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The grid file (TOML: `experiments`, `seeds`, `env_steps`, `eval_episodes`; data/grids/).
    grid: PathBuf,
    /// Where the runs go, one directory per experiment and seed (`<out>/<name>-s<seed>`).
    #[arg(long)]
    out: PathBuf,
    /// Where the report goes (default `<out>/report`).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Print every run's stage and exit.
    #[arg(long)]
    status: bool,
    /// Write the report of the runs done so far, and train nothing (while the grid runs elsewhere).
    #[arg(long)]
    report_only: bool,
    /// Times a failed training is resumed before the grid gives up (a stop signal never is).
    #[arg(long, default_value_t = 2)]
    retries: u32,
    /// Transport lease of every process, ms.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// How the swarms are secured.
    #[command(flatten)]
    security: SecurityArgs,
}

/// A grid file.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridFile {
    /// Experiment files, relative to the grid file; one row of the report each, in this order.
    pub experiments: Vec<PathBuf>,
    /// Seeds every experiment is trained on ([`seeded`]).
    pub seeds: Vec<u64>,
    /// Environment steps of every run.
    pub env_steps: u64,
    /// If given, every run is the first `env_steps` of a training this long: its ε and learning
    /// rate follow that training's schedules ([`LearningConfig::cut_at`]). Without it the
    /// schedules are fitted to `env_steps`.
    ///
    /// [`LearningConfig::cut_at`]: swarmbridge_experiment::LearningConfig::cut_at
    #[serde(default)]
    pub schedule_horizon: Option<u64>,
    /// Evaluation episodes of every final checkpoint, from `learning.eval_seed`.
    pub eval_episodes: usize,
    /// Which experiment plays which of the paper's approaches, for the claims (none: no claims).
    #[serde(default)]
    pub roles: Option<Approaches<String>>,
}

/// The grid's experiments, seeds and their runs, loaded and checked before anything is spawned.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Every experiment as trained (environment steps set), in the file's order.
    pub experiments: Vec<Experiment>,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Evaluation episodes.
    pub eval_episodes: usize,
    /// The experiments (by name) in the paper's roles.
    pub roles: Option<Approaches<String>>,
}

impl Grid {
    /// Reads and checks a grid file: experiment names distinct, seeds distinct, every seeded
    /// experiment valid.
    pub fn load(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let file: GridFile = toml::from_str(&text)
            .with_context(|| format!("{} is not a grid file", path.display()))?;
        let dir = path.parent().unwrap_or_else(|| Path::new("."));
        let experiments = file
            .experiments
            .iter()
            .map(|e| {
                let mut experiment = Experiment::load(&dir.join(e))?;
                match file.schedule_horizon {
                    Some(horizon) => {
                        experiment.learning.env_steps = horizon;
                        experiment.learning = experiment.learning.cut_at(file.env_steps);
                    }
                    None => experiment.learning.env_steps = file.env_steps,
                }
                Ok(experiment)
            })
            .collect::<Result<Vec<_>>>()?;
        let grid = Self {
            experiments,
            seeds: file.seeds,
            eval_episodes: file.eval_episodes,
            roles: file.roles,
        };
        grid.check()?;
        Ok(grid)
    }

    fn check(&self) -> Result<()> {
        if self.experiments.is_empty() || self.seeds.is_empty() {
            bail!("a grid needs at least one experiment and one seed");
        }
        let mut names: Vec<&str> = self.experiments.iter().map(|e| e.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            bail!("experiment '{}' appears twice in the grid", w[0]);
        }
        let mut seeds = self.seeds.clone();
        seeds.sort_unstable();
        if let Some(w) = seeds.windows(2).find(|w| w[0] == w[1]) {
            bail!("seed {} appears twice in the grid", w[0]);
        }
        for e in &self.experiments {
            for &s in &self.seeds {
                seeded(e, s).validate()?;
            }
        }
        if let Some(roles) = &self.roles {
            for (role, name) in roles.named() {
                if !self.experiments.iter().any(|e| &e.name == name) {
                    bail!("the grid's {role} is '{name}', which is none of its experiments");
                }
            }
        }
        Ok(())
    }

    /// Every run of the grid, seed-major (every experiment on the first seed first), so that a
    /// grid stopped part-way has compared the approaches on as many seeds as it got to.
    pub fn runs(&self, out: &Path) -> Vec<GridRun> {
        self.seeds
            .iter()
            .flat_map(|&seed| {
                self.experiments.iter().map(move |e| GridRun {
                    experiment: seeded(e, seed),
                    seed,
                    dir: RunDir::new(out.join(run_name(&e.name, seed))),
                })
            })
            .collect()
    }
}

/// One run of a grid.
#[derive(Debug, Clone)]
pub struct GridRun {
    /// Its experiment, seeded.
    pub experiment: Experiment,
    /// The seed.
    pub seed: u64,
    /// Its run directory.
    pub dir: RunDir,
}

/// The experiment trained with seed `seed`: its episodes (`run.seed`) and its network's
/// initialisation and replay sampling (`learning.seed`) both change with the seed. The two are
/// combined by XOR where the agents seed their exploration and the demonstrations their choice of
/// episodes (`Experiment::demonstrations`), so equal values would cancel to the same stream for
/// every seed: `learning.seed` takes the seed in its upper half.
pub fn seeded(experiment: &Experiment, seed: u64) -> Experiment {
    let mut e = experiment.clone();
    e.run.seed = seed;
    e.learning.seed = seed << 32;
    e
}

/// A run's directory name in the grid's output.
pub fn run_name(experiment: &str, seed: u64) -> String {
    format!("{experiment}-s{seed}")
}

/// How far a run of the grid got, as its directory says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Nothing there yet.
    New,
    /// Training started (its experiment written), not finished: resume it.
    Training {
        /// Environment steps of its checkpoint (0: none yet).
        env_steps: u64,
    },
    /// Trained (`train.json` written), not evaluated.
    Trained,
    /// Evaluated (`eval.json` written).
    Done,
}

impl Stage {
    /// The stage of the run in `dir`.
    pub fn of(dir: &RunDir) -> Self {
        if dir.eval_summary().exists() {
            Self::Done
        } else if dir.train_summary().exists() {
            Self::Trained
        } else if dir.holds_run() {
            Self::Training {
                env_steps: checkpoint::load_state(&dir.checkpoint()).map_or(0, |s| s.env_steps),
            }
        } else {
            Self::New
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::New => f.write_str("not started"),
            Self::Training { env_steps } => write!(f, "training, checkpoint at {env_steps}"),
            Self::Trained => f.write_str("trained, not evaluated"),
            Self::Done => f.write_str("done"),
        }
    }
}

/// Runs the command.
pub async fn run(args: &Args) -> Result<()> {
    let grid = Grid::load(&args.grid)?;
    let runs = grid.runs(&args.out);
    let report = args
        .report
        .clone()
        .unwrap_or_else(|| args.out.join("report"));
    let mut recorded = Vec::with_capacity(runs.len());
    for r in &runs {
        let stage = Stage::of(&r.dir);
        let is_recorded = stage != Stage::Done
            && grid_report::recorded(r, grid.eval_episodes, &report)?.is_some();
        if is_recorded {
            eprintln!(
                "{}: done (recorded in {})",
                r.dir.root().display(),
                report.display()
            );
        } else {
            eprintln!("{}: {stage}", r.dir.root().display());
        }
        recorded.push(is_recorded);
    }
    if args.status {
        return Ok(());
    }
    if !args.report_only {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
        for (i, r) in runs.iter().enumerate() {
            if recorded[i] {
                continue;
            }
            // A run done already (said above) has nothing to run; `write` records it.
            if Stage::of(&r.dir) == Stage::Done {
                continue;
            }
            eprintln!(
                "grid: run {} of {}: {} seed {}",
                i + 1,
                runs.len(),
                r.experiment.name,
                r.seed
            );
            complete(r, &grid, args).await?;
            grid_report::record(r, &report)?;
        }
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    grid_report::write(&grid, &runs, &report, &command)
}

/// Takes one run from its stage to done.
async fn complete(r: &GridRun, grid: &Grid, args: &Args) -> Result<()> {
    if Stage::of(&r.dir) == Stage::New {
        create(r.experiment.clone(), &r.dir)?;
    }
    let mut failures = 0;
    while matches!(Stage::of(&r.dir), Stage::Training { .. }) {
        match train(&r.dir, args.lease_ms, args.security.security()).await {
            Ok(_) => {}
            Err(e) if stop_signals()?.borrow().is_none() && failures < args.retries => {
                failures += 1;
                eprintln!(
                    "grid: {} failed ({e:#}); resuming it (retry {failures} of {})",
                    r.dir.root().display(),
                    args.retries
                );
            }
            Err(e) => return Err(e),
        }
    }
    if Stage::of(&r.dir) == Stage::Trained {
        let summary = evaluate(
            &r.dir.load_experiment()?,
            &r.dir.checkpoint(),
            grid.eval_episodes,
            EvalSwarm::new(r.dir.eval_logs(), args.lease_ms, args.security.security()),
        )
        .await?;
        print_row(&summary);
        summary.write_json(&r.dir.eval_summary())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/grids")
    }

    #[test]
    fn the_shipped_grid_loads() {
        let grid = Grid::load(&grid_dir().join("demo.toml")).unwrap();
        assert_eq!(grid.experiments.len(), 5);
        assert!(
            grid.experiments
                .iter()
                .all(|e| e.learning.env_steps == 400_000)
        );
        // The first 400k steps of the 1M schedules, as the runs of the 78f7ddf binaries had them
        // written out.
        let l = &grid.experiments[1].learning;
        assert!(
            (l.epsilon_end - 0.135_720_880_829_745_34).abs() < 1e-12,
            "{l:?}"
        );
        assert!((l.learning_rate_end.unwrap() - 3.981_071_705_534_972e-4).abs() < 1e-15);
        let runs = grid.runs(Path::new("out"));
        assert_eq!(runs.len(), 15);
        assert_eq!(
            runs[0].dir.root(),
            Path::new("out").join("baseline-demo-s1")
        );
        assert_eq!(
            runs[1].dir.root(),
            Path::new("out").join("approach-a-demo-s1")
        );
        assert!(grid.roles.is_some());
    }

    #[test]
    fn seeds_give_distinct_streams() {
        let e = Experiment::default();
        let streams: Vec<u64> = [1, 2, 3]
            .iter()
            .map(|&s| {
                let e = seeded(&e, s);
                e.learning.seed ^ e.run.seed
            })
            .collect();
        assert!(streams[0] != streams[1] && streams[1] != streams[2] && streams[0] != streams[2]);
        // The control: both seeds set equal would cancel.
        let mut same = e;
        same.run.seed = 2;
        same.learning.seed = 2;
        assert_eq!(same.learning.seed ^ same.run.seed, 0);
    }

    #[test]
    fn duplicates_are_refused() {
        let grid = Grid {
            experiments: vec![Experiment::default()],
            seeds: vec![1, 1],
            eval_episodes: 1,
            roles: None,
        };
        assert!(grid.check().unwrap_err().to_string().contains("seed 1"));
        let grid = Grid {
            experiments: vec![Experiment::default(), Experiment::default()],
            seeds: vec![1],
            eval_episodes: 1,
            roles: None,
        };
        assert!(grid.check().unwrap_err().to_string().contains("twice"));
        let grid = Grid {
            experiments: vec![Experiment::default()],
            seeds: vec![1, 2],
            eval_episodes: 1,
            roles: None,
        };
        grid.check().unwrap();
    }

    #[test]
    fn stages_follow_the_run_directory() {
        let root = std::env::temp_dir().join(format!("sb-grid-stage-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = RunDir::new(&root);
        assert_eq!(Stage::of(&dir), Stage::New);
        create(Experiment::default(), &dir).unwrap();
        assert_eq!(Stage::of(&dir), Stage::Training { env_steps: 0 });
        std::fs::write(dir.train_summary(), "{}").unwrap();
        assert_eq!(Stage::of(&dir), Stage::Trained);
        std::fs::write(dir.eval_summary(), "{}").unwrap();
        assert_eq!(Stage::of(&dir), Stage::Done);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
