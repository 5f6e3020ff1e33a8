//! Per-episode metrics (DESIGN §3) and their summary over episodes.
//!
//! Spreads are the **population** standard deviation (divide by the number of episodes, as
//! `numpy.std` does by default), which is what a table of "mean ± std over 100 episodes" usually
//! reports.

use serde::Serialize;

use crate::audit::AuditTotals;

/// What one episode achieved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    /// The episode's seed.
    pub seed: u64,
    /// Decision steps run (fewer than `episode_steps` if truncated).
    pub decision_steps: usize,
    /// Decision steps that ended with a T1–T2 path.
    pub bridged_steps: usize,
    /// `100 · bridged_steps / decision_steps`.
    pub coverage_pct: f64,
    /// (agent, decision step) pairs in which Algorithm 1 blocked at least one update.
    pub interventions: usize,
    /// Safety violations of any kind, as (integration step, pair or UAV) incidences: the sum of
    /// the three below.
    pub safety_violations: usize,
    /// (integration step, pair) incidences of conflicting committed sets.
    pub set_conflicts: usize,
    /// (integration step, pair) incidences of UAVs closer than 2ρ.
    pub collisions: usize,
    /// (integration step, UAV) incidences of a state outside its own `E_c`.
    pub outside_outer: usize,
    /// Smallest inter-UAV distance, m.
    pub min_distance_m: f64,
    /// Sum of the team rewards.
    pub team_return: f64,
    /// The episode was cut short by a filter trigger (approach-c).
    pub truncated: bool,
}

/// Accumulates an episode's decision steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpisodeTally {
    decision_steps: usize,
    bridged_steps: usize,
    interventions: usize,
    team_return: f64,
}

impl EpisodeTally {
    /// Adds one decision step: whether it ended bridged, its team reward, and how many agents
    /// were blocked at least once in it.
    pub fn record(&mut self, bridged: bool, team_reward: f64, interventions: usize) {
        self.decision_steps += 1;
        self.bridged_steps += usize::from(bridged);
        self.interventions += interventions;
        self.team_return += team_reward;
    }

    /// The episode's metrics, with the audit of its integration steps.
    pub fn finish(&self, seed: u64, audit: &AuditTotals, truncated: bool) -> EpisodeMetrics {
        EpisodeMetrics {
            seed,
            decision_steps: self.decision_steps,
            bridged_steps: self.bridged_steps,
            coverage_pct: 100.0 * self.bridged_steps as f64 / self.decision_steps.max(1) as f64,
            interventions: self.interventions,
            safety_violations: audit.violations(),
            set_conflicts: audit.set_conflicts,
            collisions: audit.collisions,
            outside_outer: audit.outside_outer,
            min_distance_m: audit.min_distance_m,
            team_return: self.team_return,
            truncated,
        }
    }
}

/// Mean and population standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean (0 for no values).
    pub mean: f64,
    /// Population standard deviation (0 for no values).
    pub std: f64,
}

impl MeanStd {
    /// Of a set of values.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let values: Vec<f64> = values.into_iter().collect();
        if values.is_empty() {
            return Self {
                mean: 0.0,
                std: 0.0,
            };
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self {
            mean,
            std: variance.sqrt(),
        }
    }
}

impl std::fmt::Display for MeanStd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let precision = f.precision().unwrap_or(2);
        write!(f, "{:.p$} ± {:.p$}", self.mean, self.std, p = precision)
    }
}

/// Metrics over a set of episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Episodes summarised.
    pub episodes: usize,
    /// Coverage, %.
    pub coverage_pct: MeanStd,
    /// Interventions per episode.
    pub interventions: MeanStd,
    /// Team return per episode.
    pub team_return: MeanStd,
    /// Safety violations over all episodes.
    pub safety_violations: usize,
    /// Collisions over all episodes.
    pub collisions: usize,
    /// Episodes with at least one safety violation.
    pub unsafe_episodes: usize,
    /// Smallest inter-UAV distance over all episodes, m.
    pub min_distance_m: f64,
    /// Mean over episodes of each episode's smallest inter-UAV distance, m.
    pub mean_min_distance_m: f64,
}

impl Summary {
    /// Summarises episodes.
    pub fn of(episodes: &[EpisodeMetrics]) -> Self {
        let stat = |f: fn(&EpisodeMetrics) -> f64| MeanStd::of(episodes.iter().map(f));
        Self {
            episodes: episodes.len(),
            coverage_pct: stat(|e| e.coverage_pct),
            interventions: stat(|e| e.interventions as f64),
            team_return: stat(|e| e.team_return),
            safety_violations: episodes.iter().map(|e| e.safety_violations).sum(),
            collisions: episodes.iter().map(|e| e.collisions).sum(),
            unsafe_episodes: episodes.iter().filter(|e| e.safety_violations > 0).count(),
            min_distance_m: episodes
                .iter()
                .map(|e| e.min_distance_m)
                .fold(f64::INFINITY, f64::min),
            mean_min_distance_m: stat(|e| e.min_distance_m).mean,
        }
    }
}

impl std::fmt::Display for Summary {
    /// One line: coverage, interventions, return, violations, collisions, min distance.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} episodes: coverage {:.1} %, interventions {:.1}, return {:.0}, \
             safety violations {} ({} episodes), collisions {}, min distance {:.3} m",
            self.episodes,
            self.coverage_pct,
            self.interventions,
            self.team_return,
            self.safety_violations,
            self.unsafe_episodes,
            self.collisions,
            self.min_distance_m,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn population_std() {
        let s = MeanStd::of([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert!((s.mean - 5.0).abs() < 1e-12 && (s.std - 2.0).abs() < 1e-12);
        assert_eq!(format!("{s}"), "5.00 ± 2.00");
        assert_eq!(format!("{s:.1}"), "5.0 ± 2.0");
        assert_eq!(
            MeanStd::of([]),
            MeanStd {
                mean: 0.0,
                std: 0.0
            }
        );
    }

    #[test]
    fn tally_and_summary() {
        let mut tally = EpisodeTally::default();
        tally.record(true, 100.0, 0);
        tally.record(false, -0.5, 2);
        tally.record(false, 0.5, 1);
        tally.record(true, 100.0, 0);
        let audit = AuditTotals {
            collisions: 1,
            min_distance_m: 0.2,
            ..AuditTotals::default()
        };
        let a = tally.finish(1, &audit, false);
        assert!((a.coverage_pct - 50.0).abs() < 1e-12);
        assert_eq!((a.interventions, a.safety_violations), (3, 1));
        assert!((a.team_return - 200.0).abs() < 1e-12);
        let b = EpisodeTally::default().finish(2, &AuditTotals::default(), true);
        let s = Summary::of(&[a, b]);
        assert!((s.coverage_pct.mean - 25.0).abs() < 1e-12);
        assert!((s.coverage_pct.std - 25.0).abs() < 1e-12);
        assert_eq!((s.safety_violations, s.unsafe_episodes), (1, 1));
        assert!((s.min_distance_m - 0.2).abs() < 1e-12);
    }
}
