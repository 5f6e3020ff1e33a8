//! Which training episodes are demonstrations (`learning.demonstration_episodes`), and which of
//! their decisions the demonstrator leaves to chance (`learning.demonstration_noise`).

use crate::seed::uniform;

/// Which training episodes are demonstrations, and which of their decisions the demonstrator
/// leaves to chance: hashes of the run's seed, the arena, the episode (and the decision step), so
/// every agent of the arena decides alike without a message and a resumed run picks the same.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demonstrations {
    /// Share of episodes, in `[0, 1]` (0: none).
    pub share: f64,
    /// Of a demonstration's decisions, the share that take a uniformly random action instead of
    /// the demonstrator's (`learning.demonstration_noise`).
    pub noise: f64,
    /// The run's seed.
    pub seed: u64,
}

impl Demonstrations {
    /// No demonstrations (evaluation, or a run without them).
    pub const NONE: Self = Self {
        share: 0.0,
        noise: 0.0,
        seed: 0,
    };

    /// Whether episode `episode` of arena `arena` is a demonstration.
    pub fn includes(&self, arena: usize, episode: u32) -> bool {
        self.share > 0.0
            && uniform(self.seed ^ ((arena as u64) << 32) ^ u64::from(episode)) < self.share
    }

    /// Whether the demonstrator chooses the action of decision step `step` (a demonstration's
    /// step not left to chance): the steps the large-margin loss ranks.
    pub fn demonstrates(&self, arena: usize, episode: u32, step: u32) -> bool {
        // Another salt than `includes`', so step 0's draw is not the episode's.
        let key = self.seed.rotate_left(29)
            ^ ((arena as u64) << 48)
            ^ (u64::from(episode) << 16)
            ^ u64::from(step);
        self.includes(arena, episode) && !(self.noise > 0.0 && uniform(key) < self.noise)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LearningConfig;

    /// Demonstration episodes come in their configured share, the same for every caller with
    /// the same seed, and differently under another seed.
    #[test]
    fn demonstration_episodes_are_a_seeded_share() {
        let share = |fraction: f64, seed: u64| {
            let d = LearningConfig {
                demonstration_episodes: fraction,
                ..LearningConfig::default()
            }
            .demonstrations(seed);
            let picked: Vec<bool> = (0..4)
                .flat_map(|arena| (0..2_500).map(move |e| (arena, e)))
                .map(|(arena, e)| d.includes(arena, e))
                .collect();
            (picked.iter().filter(|&&d| d).count(), picked)
        };
        assert_eq!(share(0.0, 1).0, 0);
        assert_eq!(share(1.0, 1).0, 10_000);
        let (quarter, picked) = share(0.25, 1);
        assert!((2_300..2_700).contains(&quarter), "{quarter} of 10,000");
        assert_eq!(
            picked,
            share(0.25, 1).1,
            "the same seed picks the same episodes"
        );
        assert_ne!(picked, share(0.25, 2).1, "another seed picks others");

        let noisy = Demonstrations {
            share: 0.5,
            noise: 0.2,
            seed: 1,
        };
        let (mut steps, mut chosen) = (0, 0);
        for episode in (0..400).filter(|&e| noisy.includes(0, e)) {
            for step in 0..100 {
                steps += 1;
                chosen += usize::from(noisy.demonstrates(0, episode, step));
            }
        }
        let left = 1.0 - chosen as f64 / f64::from(steps);
        assert!(
            (left - 0.2).abs() < 0.02,
            "{left} of the steps left to chance"
        );
        assert!(
            (0..400).all(|e| noisy.includes(0, e) || !noisy.demonstrates(0, e, 3)),
            "only a demonstration's steps are demonstrated"
        );
    }
}
