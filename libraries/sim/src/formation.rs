//! How a team stands against its two targets at the end of each decision step: coverage by the
//! targets' separation, and how far the team stretches along the line between them. A team's
//! coverage alone does not say whether it bridges only the targets that come close or holds a
//! chain as they move apart; this does (`swarmbridge audit`).
//!
//! Distances are in radio ranges `r` (`task.radio_range`): a T1–T2 path over N agents can span at
//! most `(N + 1) r`, and the task keeps the targets in the band `(2r, (N + 1) r]`
//! (DESIGN §3), which the bins below split in halves of `r`.

use nalgebra::Vector2;
use serde::Serialize;
use swarmbridge_task::config::TaskConfig;
use swarmbridge_uav::state::{State, horizontal};

use crate::recording::Frame;

/// Width of a separation bin, in radio ranges.
const BIN_R: f64 = 0.5;

/// The decision steps whose targets were `[from_r, to_r)` radio ranges apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeparationBin {
    /// Lower edge, in radio ranges.
    pub from_r: f64,
    /// Upper edge, in radio ranges (`None`: unbounded).
    pub to_r: Option<f64>,
    /// Decision steps that ended with the targets so far apart.
    pub decision_steps: usize,
    /// Of those, the ones with a T1–T2 path.
    pub bridged: usize,
}

impl SeparationBin {
    /// % of the bin's decision steps bridged (`None` if it has none).
    pub fn coverage_pct(&self) -> Option<f64> {
        (self.decision_steps > 0).then(|| 100.0 * self.bridged as f64 / self.decision_steps as f64)
    }
}

/// What [`Formation`] found over the decision steps it saw.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FormationSummary {
    /// Decision steps whose end was seen.
    pub decision_steps: usize,
    /// Coverage by the targets' separation: below `2r`, halves of `r` up to `(N + 1) r`, then
    /// beyond.
    pub by_separation: Vec<SeparationBin>,
    /// Mean extent of the team along the T1–T2 line (the spread of the agents' projections
    /// onto it), in radio ranges.
    pub mean_extent_r: f64,
    /// Mean distance from the agents' centroid to the targets' midpoint, in radio ranges.
    pub mean_centroid_offset_r: f64,
}

/// Accumulates a team's formation over the decision-step ends of a recording.
#[derive(Debug, Clone)]
pub struct Formation {
    /// Metres per normalized unit.
    scale_m: f64,
    radio_range: f64,
    bins: Vec<SeparationBin>,
    /// Sums over the decision steps seen (each one is in exactly one bin).
    extent_r: f64,
    centroid_offset_r: f64,
}

impl Formation {
    /// Empty, with the bins of `task`'s band.
    pub fn new(task: &TaskConfig) -> Self {
        let top = (task.agents + 1) as f64;
        let mut edges = vec![0.0];
        let mut edge = 2.0;
        while edge < top {
            edges.push(edge);
            edge += BIN_R;
        }
        edges.push(top);
        let bins = edges
            .iter()
            .enumerate()
            .map(|(i, &from_r)| SeparationBin {
                from_r,
                to_r: edges.get(i + 1).copied(),
                decision_steps: 0,
                bridged: 0,
            })
            .collect();
        Self {
            scale_m: task.arena_scale_m,
            radio_range: task.radio_range,
            bins,
            extent_r: 0.0,
            centroid_offset_r: 0.0,
        }
    }

    /// Counts `frame` if it ends a decision step (other frames are skipped).
    pub fn observe(&mut self, frame: &Frame) {
        let Some(end) = frame.end else { return };
        if frame.states.is_empty() {
            return;
        }
        let agents: Vec<Vector2<f64>> = frame
            .states
            .iter()
            .map(|x| horizontal(&State::from(*x)) / self.scale_m)
            .collect();
        let [t1, t2] = frame.targets.map(|t| Vector2::new(t[0], t[1]));
        let separation = (t2 - t1).norm() / self.radio_range;
        // Not finite: a damaged frame, left out of the means as well.
        let Some(bin) = self.bins.iter().rposition(|b| separation >= b.from_r) else {
            return;
        };
        let along = (t2 - t1).try_normalize(f64::EPSILON);
        let projections = agents
            .iter()
            .map(|p| along.map_or(0.0, |u| (p - t1).dot(&u)));
        let (low, high) = projections.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        });
        let centroid = agents.iter().sum::<Vector2<f64>>() / agents.len() as f64;
        self.extent_r += (high - low) / self.radio_range;
        self.centroid_offset_r += (centroid - (t1 + t2) / 2.0).norm() / self.radio_range;
        let bin = &mut self.bins[bin];
        bin.decision_steps += 1;
        bin.bridged += usize::from(end.bridged);
    }

    /// The counts and means so far.
    pub fn summary(&self) -> FormationSummary {
        let decision_steps = self.bins.iter().map(|b| b.decision_steps).sum();
        let mean = |sum: f64| {
            if decision_steps == 0 {
                0.0
            } else {
                sum / decision_steps as f64
            }
        };
        FormationSummary {
            decision_steps,
            by_separation: self.bins.clone(),
            mean_extent_r: mean(self.extent_r),
            mean_centroid_offset_r: mean(self.centroid_offset_r),
        }
    }
}

#[cfg(test)]
// Values placed by hand and read back: exact where no arithmetic intervenes.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::recording::StepEnd;
    use swarmbridge_uav::state::{NX, idx};

    /// A decision step's end with agents at `agents` and targets at `targets` (normalized).
    fn frame(
        task: &TaskConfig,
        agents: &[[f64; 2]],
        targets: [[f64; 2]; 2],
        bridged: bool,
    ) -> Frame {
        let states = agents
            .iter()
            .map(|p| {
                let mut x = [0.0; NX];
                x[idx::X] = p[0] * task.arena_scale_m;
                x[idx::Y] = p[1] * task.arena_scale_m;
                x
            })
            .collect();
        Frame {
            arena: 0,
            episode: 0,
            seed: 0,
            decision_step: 0,
            integration_step: 0,
            t_s: 0.0,
            states,
            setpoints_m: vec![],
            target_points_m: vec![],
            targets,
            waypoints: targets,
            edges: vec![],
            blocked: vec![],
            end: Some(StepEnd {
                bridged,
                reward: 0.0,
            }),
        }
    }

    #[test]
    fn coverage_falls_in_its_separation_bin_and_the_extent_is_along_the_targets() {
        let task = TaskConfig::default();
        let r = task.radio_range;
        let mut f = Formation::new(&task);
        let bins: Vec<(f64, Option<f64>)> = f
            .summary()
            .by_separation
            .iter()
            .map(|b| (b.from_r, b.to_r))
            .collect();
        let top = (task.agents + 1) as f64;
        assert_eq!(bins.first(), Some(&(0.0, Some(2.0))), "below the band");
        assert_eq!(bins.last(), Some(&(top, None)), "beyond the band");
        // Targets 2.25 r apart along x, a team spread r along them, centred: bridged.
        let (t1, t2) = ([0.5 - 1.125 * r, 0.5], [0.5 + 1.125 * r, 0.5]);
        let line = [[0.5 - 0.5 * r, 0.5], [0.5, 0.5], [0.5 + 0.5 * r, 0.5]];
        f.observe(&frame(&task, &line, [t1, t2], true));
        // The same team stepped off the line by r: its extent along it is unchanged.
        let off: Vec<[f64; 2]> = line.iter().map(|p| [p[0], p[1] + r]).collect();
        f.observe(&frame(&task, &off, [t1, t2], false));
        // A frame that ends no decision step is not counted.
        let mut mid = frame(&task, &line, [t1, t2], true);
        mid.end = None;
        f.observe(&mid);
        // Targets 3.2 r apart, a team in one point: not bridged.
        let far = [[0.5 - 1.6 * r, 0.5], [0.5 + 1.6 * r, 0.5]];
        f.observe(&frame(&task, &[[0.5, 0.5]; 3], far, false));
        // A damaged frame (a target not finite) is counted nowhere.
        f.observe(&frame(&task, &line, [[f64::NAN, 0.5], t2], true));

        let s = f.summary();
        assert_eq!(s.decision_steps, 3);
        let bin = |from: f64| s.by_separation.iter().find(|b| b.from_r == from).unwrap();
        assert_eq!((bin(2.0).decision_steps, bin(2.0).bridged), (2, 1));
        assert_eq!(bin(2.0).coverage_pct(), Some(50.0));
        assert_eq!((bin(3.0).decision_steps, bin(3.0).bridged), (1, 0));
        assert_eq!(bin(2.5).coverage_pct(), None, "no step there");
        assert!(
            (s.mean_extent_r - 2.0 / 3.0).abs() < 1e-9,
            "{}",
            s.mean_extent_r
        );
        assert!((s.mean_centroid_offset_r - 1.0 / 3.0).abs() < 1e-9);
    }
}
