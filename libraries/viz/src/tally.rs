//! What each frame adds to its episode: the figures so far, and the filter blocks it reveals.
//!
//! A frame names the agents blocked in its decision step *so far*, so a block is new in the
//! first frame of the decision step that names it: one per (agent, decision step), which is what
//! the interventions metric counts (DESIGN §3). Frames of one arena come in time order; arenas may
//! interleave.

use std::collections::BTreeMap;

use serde::Serialize;
use swarmbridge_sim::recording::Frame;

/// The scalars of one ended decision step, on the channel [`crate::messages::SCALARS`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scalars {
    /// The arena.
    pub arena: u16,
    /// Its episode.
    pub episode: u32,
    /// The decision step that ended.
    pub decision_step: usize,
    /// A T1–T2 path existed at its end.
    pub bridged: bool,
    /// Its team reward.
    pub reward: f64,
    /// The team return of the episode so far.
    pub episode_return: f64,
    /// % of the episode's decision steps so far with a T1–T2 path.
    pub coverage_pct: f64,
    /// (agent, decision step) pairs blocked by the filter in the episode so far.
    pub interventions: usize,
}

/// What one frame added.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Observed {
    /// Agents first seen blocked in this decision step by this frame.
    pub new_blocks: Vec<usize>,
    /// The decision step's scalars, on the frame that ends it.
    pub scalars: Option<Scalars>,
}

#[derive(Debug, Clone, Default)]
struct Episode {
    /// (episode, decision step) whose blocks `blocked` holds.
    step: (u32, usize),
    blocked: Vec<usize>,
    steps: usize,
    bridged: usize,
    interventions: usize,
    episode_return: f64,
}

/// Every arena's episode so far.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    arenas: BTreeMap<u16, Episode>,
}

impl Tally {
    /// An empty tally.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes in the next frame of its arena.
    pub fn observe(&mut self, frame: &Frame) -> Observed {
        let step = (frame.episode, frame.decision_step);
        let e = self.arenas.entry(frame.arena).or_insert_with(|| Episode {
            step,
            ..Episode::default()
        });
        if e.step.0 != frame.episode {
            *e = Episode {
                step,
                ..Episode::default()
            };
        } else if e.step != step {
            e.step = step;
            e.blocked.clear();
        }
        let new_blocks: Vec<usize> = frame
            .blocked
            .iter()
            .copied()
            .filter(|i| !e.blocked.contains(i))
            .collect();
        e.blocked.extend(&new_blocks);
        e.interventions += new_blocks.len();
        let scalars = frame.end.map(|end| {
            e.steps += 1;
            e.bridged += usize::from(end.bridged);
            e.episode_return += end.reward;
            Scalars {
                arena: frame.arena,
                episode: frame.episode,
                decision_step: frame.decision_step,
                bridged: end.bridged,
                reward: end.reward,
                episode_return: e.episode_return,
                coverage_pct: 100.0 * e.bridged as f64 / e.steps as f64,
                interventions: e.interventions,
            }
        });
        Observed {
            new_blocks,
            scalars,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::recorded;
    use swarmbridge_sim::recording::RecordEvery;

    /// The same episode recorded at both rates gives the same scalars, and its blocks are one per
    /// (agent, decision step) however many frames name them.
    #[test]
    fn both_rates_tally_alike_and_count_a_block_once_per_step() {
        let (_, fine) = recorded(RecordEvery::Integration, 2, 3);
        let (_, coarse) = recorded(RecordEvery::Decision, 2, 3);
        let run = |frames: &[Frame]| {
            let mut tally = Tally::new();
            let observed: Vec<Observed> = frames.iter().map(|f| tally.observe(f)).collect();
            let blocks: usize = observed.iter().map(|o| o.new_blocks.len()).sum();
            let scalars: Vec<Scalars> = observed.iter().filter_map(|o| o.scalars).collect();
            (blocks, scalars)
        };
        let (fine_blocks, fine_scalars) = run(&fine);
        let (coarse_blocks, coarse_scalars) = run(&coarse);
        // Agent 1 is marked blocked in every frame: once per decision step, 3 steps, 2 episodes.
        assert_eq!((fine_blocks, coarse_blocks), (6, 6));
        assert_eq!(fine_scalars, coarse_scalars);
        assert_eq!(fine_scalars.len(), 6);
        let last = fine_scalars[2];
        assert_eq!(
            (last.episode, last.decision_step, last.interventions),
            (0, 2, 3)
        );
        // A new episode starts from nothing.
        assert_eq!(fine_scalars[3].interventions, 1);
        let bridged = fine_scalars[..3].iter().filter(|s| s.bridged).count();
        assert!((last.coverage_pct - 100.0 * bridged as f64 / 3.0).abs() < 1e-12);
        let ret: f64 = fine_scalars[..3].iter().map(|s| s.reward).sum();
        assert!((last.episode_return - ret).abs() < 1e-9);
    }

    #[test]
    fn arenas_interleaved_keep_their_own_tallies() {
        let (_, frames) = recorded(RecordEvery::Decision, 1, 2);
        let mut other = frames.clone();
        for f in &mut other {
            f.arena = 5;
            f.blocked.clear();
        }
        let mut tally = Tally::new();
        let mut got = Vec::new();
        for (a, b) in frames.iter().zip(&other) {
            got.push(tally.observe(a));
            got.push(tally.observe(b));
        }
        let interventions: Vec<usize> = got
            .iter()
            .filter_map(|o| o.scalars)
            .map(|s| s.interventions)
            .collect();
        assert_eq!(interventions, vec![1, 0, 2, 0]);
    }
}
