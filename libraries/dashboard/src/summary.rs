//! A run's result file (`swarmbridge run --json`, `swarmbridge eval --json`, `sb-world --json`):
//! the paper's metrics over its episodes and every episode's report, which `swarmbridge report`
//! reads back.

use std::path::Path;

use serde::{Deserialize, Serialize};
use swarmbridge_protocol::swarm::EpisodeReport;
use swarmbridge_task::metrics::MeanStd;

use crate::DashboardError;
use crate::report::TableRow;

/// The summary of a run's episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Messages the world refused because their key named a sender they cannot have come from.
    #[serde(default)]
    pub refused_messages: u64,
    /// Every episode.
    pub per_episode: Vec<EpisodeReport>,
}

impl RunSummary {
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
            refused_messages: 0,
            per_episode: episodes,
        }
    }

    /// Writes the summary as JSON.
    pub fn write_json(&self, path: &Path) -> Result<(), DashboardError> {
        let text = serde_json::to_string_pretty(self).map_err(|source| DashboardError::Encode {
            tag: "summary".to_owned(),
            path: path.to_owned(),
            source,
        })?;
        std::fs::write(path, text).map_err(DashboardError::io("write", path))
    }

    /// This run as a row of the results table, named `name`.
    pub fn table_row(&self, name: impl Into<String>) -> TableRow {
        TableRow {
            name: name.into(),
            episodes: self.episodes,
            coverage_mean: self.coverage_mean,
            coverage_std: self.coverage_std,
            interventions_mean: self.interventions_mean,
            interventions_std: self.interventions_std,
            safety_violations: self.safety_violations,
            mean_return: self.mean_return,
        }
    }

    /// Reads a summary written by [`Self::write_json`].
    pub fn read_json(path: &Path) -> Result<Self, DashboardError> {
        let text = std::fs::read_to_string(path).map_err(DashboardError::io("read", path))?;
        serde_json::from_str(&text).map_err(|source| DashboardError::BadSummary {
            path: path.to_owned(),
            source,
        })
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // a default compared exactly
mod tests {
    use super::*;

    /// A result file from before episodes reported their arena's side still reads; the same
    /// file with a field renamed does not.
    #[test]
    fn a_result_file_without_the_arena_side_reads() {
        let episode = r#"{"arena": 3, "episode": 1, "coverage": 50.0, "interventions": 2,
            "safety_violations": 0, "collisions": 0, "min_distance_m": 1.3,
            "episode_return": 10.0, "decision_steps": 100}"#;
        let file = format!(
            r#"{{"episodes": 1, "coverage_mean": 50.0, "coverage_std": 0.0,
            "interventions_mean": 2.0, "interventions_std": 0.0, "safety_violations": 0,
            "collisions": 0, "min_distance_m": 1.3, "decision_steps_per_s": 9.0,
            "mean_return": 10.0, "per_episode": [{episode}]}}"#
        );
        let dir = std::env::temp_dir().join(format!("sb-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("eval.json");
        std::fs::write(&path, &file).unwrap();
        let summary = RunSummary::read_json(&path).unwrap();
        assert_eq!(summary.per_episode[0].arena, 3);
        assert_eq!(summary.per_episode[0].arena_side, 0.0);
        std::fs::write(&path, file.replace("coverage_mean", "coverage_avg")).unwrap();
        assert!(RunSummary::read_json(&path).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
