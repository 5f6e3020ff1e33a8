//! The run directory of a training: the one owner of every name in it.
//!
//! ```text
//! <run>/experiment.toml   the effective experiment every process read (self-contained)
//! <run>/checkpoint/       the latest checkpoint (its contents: swarmbridge_qnet::checkpoint)
//! <run>/metrics.jsonl     every scalar as JSON lines
//! <run>/tensorboard/      the same scalars as TensorBoard event files
//! <run>/logs/             one log file per process; logs/eval/ for the evaluation's
//! <run>/curriculum.toml  where a curriculum stands (swarmbridge_experiment::curriculum)
//! <run>/train.json        the training's summary, written at its end
//! <run>/eval.json         the evaluation that follows (as `swarmbridge eval --json`)
//! ```

use std::path::{Path, PathBuf};

use crate::{Experiment, ExperimentError};

/// A training's run directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The run directory at `root` (which need not exist yet).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The effective experiment.
    pub fn experiment(&self) -> PathBuf {
        self.root.join("experiment.toml")
    }

    /// The latest checkpoint.
    pub fn checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint")
    }

    /// Every scalar, as JSON lines.
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.jsonl")
    }

    /// The TensorBoard event files.
    pub fn tensorboard(&self) -> PathBuf {
        self.root.join("tensorboard")
    }

    /// The processes' logs.
    pub fn logs(&self) -> PathBuf {
        self.root.join("logs")
    }

    /// The evaluation's processes' logs.
    pub fn eval_logs(&self) -> PathBuf {
        self.logs().join("eval")
    }

    /// Where the training's curriculum stands.
    pub fn curriculum(&self) -> PathBuf {
        self.root.join("curriculum.toml")
    }

    /// The training's summary.
    pub fn train_summary(&self) -> PathBuf {
        self.root.join("train.json")
    }

    /// The evaluation's summary.
    pub fn eval_summary(&self) -> PathBuf {
        self.root.join("eval.json")
    }

    /// Whether a training has been started here (its experiment is written).
    pub fn holds_run(&self) -> bool {
        self.experiment().exists()
    }

    /// The run's experiment.
    pub fn load_experiment(&self) -> Result<Experiment, ExperimentError> {
        Experiment::load(&self.experiment())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_is_inside_the_run() {
        let run = RunDir::new("/tmp/r");
        let paths = [
            run.experiment(),
            run.checkpoint(),
            run.metrics(),
            run.tensorboard(),
            run.logs(),
            run.eval_logs(),
            run.train_summary(),
            run.eval_summary(),
        ];
        assert!(paths.iter().all(|p| p.starts_with(run.root())));
        let mut names: Vec<_> = paths.iter().map(|p| p.to_owned()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), paths.len(), "no two entries share a path");
    }
}
