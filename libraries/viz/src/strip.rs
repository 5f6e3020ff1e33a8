//! The frames of one episode that a strip shows, each with the trail since the one before.

use nalgebra::Vector2;
use swarmbridge_sim::recording::Frame;

use crate::VizError;
use crate::scene::{Snapshot, View};

/// Which decision steps to show.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Wanted {
    /// These decision steps (each drawn at its last frame), in time order.
    Steps(Vec<usize>),
    /// The episode's last recorded decision step, with the trail since the episode began.
    Last,
}

/// One frame of a strip.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// What the frame shows.
    pub snapshot: Snapshot,
    /// Per entity (agents `0..N`, then T1, T2), its positions since the previous panel (or the
    /// episode's first frame), ending where the frame shows it, m.
    pub trails: Vec<Vec<Vector2<f64>>>,
}

/// Collects the panels of one episode from its frames, in time order.
#[derive(Debug, Clone)]
pub struct StripBuilder {
    wanted: Wanted,
    trails: Vec<Vec<Vector2<f64>>>,
    panels: Vec<Panel>,
    /// [`Wanted::Last`]: the latest frame ending a decision step, and the trails' lengths then.
    last: Option<(Frame, Vec<usize>)>,
}

impl StripBuilder {
    /// A builder for these steps (sorted, duplicates dropped).
    pub fn new(wanted: Wanted) -> Self {
        let wanted = match wanted {
            Wanted::Steps(mut steps) => {
                steps.sort_unstable();
                steps.dedup();
                Wanted::Steps(steps)
            }
            Wanted::Last => Wanted::Last,
        };
        Self {
            wanted,
            trails: Vec::new(),
            panels: Vec::new(),
            last: None,
        }
    }

    /// Takes in the episode's next frame.
    pub fn push(&mut self, view: &View, frame: &Frame) {
        let entities = view.entities(frame);
        self.trails.resize_with(entities.len(), Vec::new);
        for (trail, p) in self.trails.iter_mut().zip(&entities) {
            trail.push(*p);
        }
        if frame.end.is_none() {
            return;
        }
        match &self.wanted {
            Wanted::Steps(steps) => {
                if steps.contains(&frame.decision_step) {
                    // The next trail starts where this panel leaves each entity.
                    let trails = self
                        .trails
                        .iter_mut()
                        .zip(&entities)
                        .map(|(t, p)| std::mem::replace(t, vec![*p]))
                        .collect();
                    self.panels.push(Panel {
                        snapshot: view.snapshot(frame),
                        trails,
                    });
                }
            }
            Wanted::Last => {
                self.last = Some((frame.clone(), self.trails.iter().map(Vec::len).collect()));
            }
        }
    }

    /// The panels, or which wanted steps the episode's frames did not end.
    pub fn finish(mut self, view: &View) -> Result<Vec<Panel>, VizError> {
        match &self.wanted {
            Wanted::Steps(steps) => {
                let shown: Vec<usize> = self
                    .panels
                    .iter()
                    .map(|p| p.snapshot.decision_step)
                    .collect();
                let missing: Vec<usize> = steps
                    .iter()
                    .copied()
                    .filter(|s| !shown.contains(s))
                    .collect();
                if missing.is_empty() {
                    Ok(self.panels)
                } else {
                    Err(VizError::Missing(format!(
                        "decision steps {missing:?} do not end in the episode's frames"
                    )))
                }
            }
            Wanted::Last => {
                let (frame, lengths) = self.last.take().ok_or_else(|| {
                    VizError::Missing("the episode has no decision step's end".to_owned())
                })?;
                let trails = self
                    .trails
                    .into_iter()
                    .zip(lengths)
                    .map(|(mut t, n)| {
                        t.truncate(n);
                        t
                    })
                    .collect();
                Ok(vec![Panel {
                    snapshot: view.snapshot(&frame),
                    trails,
                }])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::recorded;
    use swarmbridge_sim::recording::RecordEvery;

    #[test]
    fn panels_are_the_wanted_steps_with_the_trails_between() {
        let (header, frames) = recorded(RecordEvery::Integration, 1, 6);
        let view = View::new(&header).unwrap();
        let mut strip = StripBuilder::new(Wanted::Steps(vec![4, 1, 4]));
        for f in &frames {
            strip.push(&view, f);
        }
        let panels = strip.finish(&view).unwrap();
        let steps: Vec<usize> = panels.iter().map(|p| p.snapshot.decision_step).collect();
        assert_eq!(steps, [1, 4]);
        let per_step = header.integration_steps;
        // Steps 0 and 1 for the first panel; the second starts where the first ended.
        assert_eq!(panels[0].trails[0].len(), 2 * per_step);
        assert_eq!(panels[1].trails[0].len(), 1 + 3 * per_step);
        assert_eq!(panels[1].trails[0][0], panels[0].snapshot.uavs[0].position);
        assert_eq!(
            *panels[1].trails[4].last().unwrap(),
            panels[1].snapshot.targets[1]
        );
    }

    #[test]
    fn the_last_step_has_the_whole_trail_and_missing_steps_are_named() {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 5);
        let view = View::new(&header).unwrap();
        let mut last = StripBuilder::new(Wanted::Last);
        let mut missing = StripBuilder::new(Wanted::Steps(vec![2, 7]));
        for f in &frames {
            last.push(&view, f);
            missing.push(&view, f);
        }
        let panels = last.finish(&view).unwrap();
        assert_eq!(panels.len(), 1);
        assert_eq!(panels[0].snapshot.decision_step, 4);
        assert_eq!(panels[0].trails[2].len(), 5);
        let err = missing.finish(&view).unwrap_err().to_string();
        assert!(err.contains("[7]"), "{err}");
        assert!(StripBuilder::new(Wanted::Last).finish(&view).is_err());
    }
}
