//! A curriculum over the task's extent (`[learning.curriculum]`): a training starts on a smaller
//! arena, where the targets are closer together and the agents start near them, or with the
//! top of the T1–T2 band lowered, so that the targets never stand far apart, or both; and it
//! widens them a level at a time as the policy's own coverage rises, up to the task's. It uses no
//! knowledge of the solution: its one input is the coverage of the episodes the policy flew
//! itself (never a demonstration's). Evaluation always flies the task as specified.
//!
//! The observation carries positions in arena coordinates (DESIGN §3's node features), so a
//! policy trained on a small side has seen only part of the task's coordinates; a curriculum
//! over the band's top alone keeps the task's arena at every level.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use swarmbridge_task::{Extent, TaskConfig};

/// A curriculum state file that cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CurriculumError {
    /// The file could not be read.
    #[error("cannot read the curriculum state {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a curriculum state.
    #[error("invalid curriculum state {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The file could not be written.
    #[error("cannot write the curriculum state {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// How the task's extent grows during a training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// The arena's side at the first level, normalized; 0: the task's side at every level. Must
    /// exceed twice the radio range, as the task's side does.
    pub start_side: f64,
    /// The top of the T1–T2 band at the first level, in radio ranges, in `(2, N + 1)`; 0: the
    /// task's band at every level. With `start_side` 0 too there is no curriculum.
    pub start_band_top: f64,
    /// With `start_band_top`: the band's width in radio ranges at every level before the last,
    /// its floor rising with its top (never below the task's floor), so that a level is passed
    /// only by bridging the farthest targets it has; 0: the floor stays the task's. The last
    /// level is the task's whole band.
    pub band_width: f64,
    /// The share of the arenas, in `[0, 1)`, that fly the task as specified at every level, so
    /// that what the earlier levels taught (close targets, once a band's floor has risen above
    /// them) is still flown while the levels ask for more; their episodes are not counted before
    /// the last level. 0: every arena flies the level.
    pub task_share: f64,
    /// Levels after the first, evenly spaced in side and band top; the last is the task's.
    pub levels: u32,
    /// Mean coverage (%) of the policy's own last `window` episodes at a level that moves the
    /// training to the next (0: every full window does, a schedule by episode count).
    pub advance_at_pct: f64,
    /// Episodes whose coverage is averaged (a few rounds of every arena, so that one lucky
    /// arena does not advance it).
    pub window: usize,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            start_side: 0.0,
            start_band_top: 0.0,
            band_width: 0.0,
            task_share: 0.0,
            levels: 4,
            advance_at_pct: 50.0,
            window: 256,
        }
    }
}

impl CurriculumConfig {
    /// Whether the training follows a curriculum.
    pub fn enabled(&self) -> bool {
        self.start_side > 0.0 || self.start_band_top > 0.0
    }
}

/// Where a curriculum stands: what a resumed training continues from (`<run>/curriculum.toml`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurriculumState {
    /// The level, from 0 (`start_side`) to `levels` (the task's side).
    pub level: u32,
    /// The policy's own episodes counted so far, over every session.
    pub episodes: u64,
    /// For each level reached after the first, the value of `episodes` when it was.
    pub reached_at: Vec<u64>,
    /// The coverage (%) of the current level's last own episodes, oldest first, at most
    /// `window` of them: saved so that a resumed training goes on filling the window it had, as
    /// an uninterrupted one would (absent: empty).
    #[serde(default)]
    pub window: VecDeque<f64>,
}

impl CurriculumState {
    /// Reads a state written by [`Self::save`]; a missing file is a curriculum not begun.
    pub fn load(path: &Path) -> Result<Self, CurriculumError> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(source) => {
                return Err(CurriculumError::Read {
                    path: path.to_owned(),
                    source,
                });
            }
        };
        toml::from_str(&text).map_err(|e| CurriculumError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })
    }

    /// Writes the state, replacing the file whole (a reader never sees half of it).
    pub fn save(&self, path: &Path) -> Result<(), CurriculumError> {
        let partial = path.with_extension("toml.partial");
        toml::to_string(self)
            .map_err(std::io::Error::other)
            .and_then(|text| std::fs::write(&partial, text))
            .and_then(|()| std::fs::rename(&partial, path))
            .map_err(|source| CurriculumError::Write {
                path: path.to_owned(),
                source,
            })
    }
}

/// A curriculum in progress: the pure bookkeeping the world runs on its episode reports.
#[derive(Debug, Clone)]
pub struct Curriculum {
    config: CurriculumConfig,
    task: TaskConfig,
    state: CurriculumState,
}

impl Curriculum {
    /// The curriculum `config` of `task`, continuing from `state`.
    pub fn new(config: CurriculumConfig, task: TaskConfig, mut state: CurriculumState) -> Self {
        state.level = state.level.min(config.levels);
        while state.window.len() > config.window {
            state.window.pop_front();
        }
        Self {
            config,
            task,
            state,
        }
    }

    /// The task's extent at the current level.
    pub fn extent(&self) -> Extent {
        let levels = self.config.levels.max(1);
        let level = self.state.level.min(levels);
        let task = self.task.extent();
        if level == levels {
            return task;
        }
        let at =
            |start: f64, end: f64| start + (end - start) * f64::from(level) / f64::from(levels);
        let top = if self.config.start_band_top > 0.0 {
            Some(at(
                self.config.start_band_top,
                self.task.target_band_top_ranges(),
            ))
        } else {
            task.target_band_top
        };
        let floor = top
            .map(|top| top - self.config.band_width)
            .filter(|&floor| {
                self.config.band_width > 0.0 && floor > self.task.target_band_floor_ranges()
            });
        Extent {
            arena_side: if self.config.start_side > 0.0 {
                at(self.config.start_side, task.arena_side)
            } else {
                task.arena_side
            },
            target_band_top: top,
            target_band_floor: floor.or(task.target_band_floor),
        }
    }

    /// The extent arena `arena` of `arenas` flies at the current level: the task's for the
    /// last `task_share` of them, the level's for the others.
    pub fn arena_extent(&self, arena: usize, arenas: usize) -> Extent {
        let task_arenas = (self.config.task_share * arenas as f64).round() as usize;
        if arena + task_arenas >= arenas {
            self.task.extent()
        } else {
            self.extent()
        }
    }

    /// Counts one of the policy's own episodes, flown on an arena of side `arena_side` with the
    /// band's top at `target_band_top` radio ranges (as its report gives them); true if the
    /// curriculum moved to its next level. An episode flown at an earlier level (begun before
    /// the last advance) is not counted.
    pub fn record(&mut self, arena_side: f64, target_band_top: f64, coverage_pct: f64) -> bool {
        if self.state.level >= self.config.levels
            || !self.at_current_level(arena_side, target_band_top)
        {
            return false;
        }
        let state = &mut self.state;
        state.episodes += 1;
        state.window.push_back(coverage_pct);
        if state.window.len() > self.config.window {
            state.window.pop_front();
        }
        let mean = state.window.iter().sum::<f64>() / state.window.len() as f64;
        if state.window.len() < self.config.window || mean < self.config.advance_at_pct {
            return false;
        }
        state.level += 1;
        state.reached_at.push(state.episodes);
        state.window.clear();
        true
    }

    /// Whether an episode reported at `arena_side` and `target_band_top` (radio ranges) was
    /// flown at the current level. The band's floor need not be compared: it follows its top.
    fn at_current_level(&self, arena_side: f64, target_band_top: f64) -> bool {
        let level = self.task.at_extent(self.extent());
        (arena_side - level.arena_side).abs() <= 1e-9
            && (target_band_top - level.target_band_top_ranges()).abs() <= 1e-9
    }

    /// Where it stands.
    pub fn state(&self) -> &CurriculumState {
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> CurriculumConfig {
        CurriculumConfig {
            start_side: 0.6,
            levels: 2,
            advance_at_pct: 50.0,
            window: 4,
            ..CurriculumConfig::default()
        }
    }

    /// The side widens a level once a full window of the level's own episodes averages the
    /// threshold, and ends at the task's; too few episodes, or episodes begun at an earlier level,
    /// do not count.
    #[test]
    fn the_side_widens_as_the_own_coverage_rises() {
        let mut c = Curriculum::new(config(), TaskConfig::default(), CurriculumState::default());
        assert!((c.extent().arena_side - 0.6).abs() < 1e-12);
        for _ in 0..3 {
            assert!(!c.record(0.6, 4.0, 0.0), "three episodes are not a window");
        }
        assert!(!c.record(0.6, 4.0, 90.0), "0, 0, 0, 90: 22.5 %");
        assert!(!c.record(0.6, 4.0, 90.0), "0, 0, 90, 90: 45 %");
        assert!(c.record(0.6, 4.0, 90.0), "0, 90, 90, 90: 67.5 %");
        assert!((c.extent().arena_side - 0.8).abs() < 1e-12);
        assert!(
            !c.record(0.6, 4.0, 100.0),
            "begun at the last level: not counted"
        );
        for _ in 0..4 {
            assert!(
                !c.record(0.8, 4.0, 49.0),
                "the window starts afresh at a new level"
            );
        }
        assert!(c.record(0.8, 4.0, 53.0), "49, 49, 49, 53: 50 %");
        assert!(
            (c.extent().arena_side - 1.0).abs() < 1e-12,
            "the last level is the task's side"
        );
        assert!(!c.record(1.0, 4.0, 100.0));
        assert_eq!(c.state().reached_at, [6, 11]);
        assert_eq!(c.state().episodes, 11);
    }

    /// A curriculum over the band's top lowers it and keeps the task's side; an episode reported
    /// at another top (an earlier level's, or the task's) is not counted.
    #[test]
    fn the_band_top_rises_as_the_own_coverage_rises() {
        let config = CurriculumConfig {
            start_band_top: 2.5,
            levels: 3,
            advance_at_pct: 50.0,
            window: 2,
            ..CurriculumConfig::default()
        };
        let task = TaskConfig::default();
        let mut c = Curriculum::new(config, task.clone(), CurriculumState::default());
        assert_eq!(
            c.extent(),
            Extent {
                arena_side: 1.0,
                target_band_top: Some(2.5),
                target_band_floor: None,
            }
        );
        assert!(!c.record(1.0, 4.0, 100.0), "flown at the task's band");
        assert!(!c.record(0.6, 2.5, 100.0), "flown on another side");
        assert_eq!(c.state().episodes, 0);
        assert!(!c.record(1.0, 2.5, 60.0));
        assert!(c.record(1.0, 2.5, 40.0), "60, 40: 50 %");
        assert_eq!(c.extent().target_band_top, Some(3.0));
        assert!(!c.record(1.0, 2.5, 100.0), "begun at the last level");
        for top in [3.0, 3.5] {
            assert!(!c.record(1.0, top, 50.0));
            assert!(c.record(1.0, top, 50.0), "{top}");
        }
        assert_eq!(c.extent(), task.extent(), "the last level is the task");
        assert!(!c.record(1.0, 4.0, 100.0));
        assert_eq!(c.state().reached_at, [2, 4, 6]);
    }

    /// With a band width the band's floor rises with its top, never below the task's floor, and
    /// the last level is the task's whole band; without one (the control) the floor stays the
    /// task's at every level.
    #[test]
    fn the_band_floor_rises_with_its_top() {
        let config = CurriculumConfig {
            start_band_top: 2.5,
            band_width: 0.75,
            levels: 3,
            advance_at_pct: 50.0,
            window: 1,
            ..CurriculumConfig::default()
        };
        let task = TaskConfig::default();
        let mut c = Curriculum::new(config.clone(), task.clone(), CurriculumState::default());
        let mut bands = vec![(c.extent().target_band_floor, c.extent().target_band_top)];
        for top in [2.5, 3.0, 3.5] {
            assert!(c.record(1.0, top, 100.0), "{top}");
            bands.push((c.extent().target_band_floor, c.extent().target_band_top));
        }
        assert_eq!(
            bands,
            [
                (None, Some(2.5)),
                (Some(2.25), Some(3.0)),
                (Some(2.75), Some(3.5)),
                (None, None),
            ]
        );
        assert_eq!(c.extent(), task.extent(), "the last level is the task");
        let control = CurriculumConfig {
            band_width: 0.0,
            ..config
        };
        let mut c = Curriculum::new(control, task, CurriculumState::default());
        for top in [2.5, 3.0, 3.5] {
            assert_eq!(c.extent().target_band_floor, None, "{top}");
            assert!(c.record(1.0, top, 100.0), "{top}");
        }
    }

    /// A task share keeps the last arenas on the task's extent at every level and their
    /// episodes out of the level's count; without one (the control) every arena flies the level.
    #[test]
    fn a_task_share_flies_the_task_beside_the_levels() {
        let config = CurriculumConfig {
            start_band_top: 2.5,
            task_share: 0.25,
            levels: 2,
            advance_at_pct: 50.0,
            window: 1,
            ..CurriculumConfig::default()
        };
        let task = TaskConfig::default();
        let mut c = Curriculum::new(config.clone(), task.clone(), CurriculumState::default());
        let tops = |c: &Curriculum| -> Vec<Option<f64>> {
            (0..8)
                .map(|a| c.arena_extent(a, 8).target_band_top)
                .collect()
        };
        let level = [Some(2.5); 6];
        assert_eq!(tops(&c), [&level[..], &[None, None]].concat());
        assert!(!c.record(1.0, 4.0, 100.0), "a task arena's episode");
        assert_eq!(c.state().episodes, 0);
        assert!(c.record(1.0, 2.5, 100.0));
        assert_eq!(tops(&c)[0], Some(3.25));
        let control = CurriculumConfig {
            task_share: 0.0,
            ..config
        };
        let c = Curriculum::new(control, task, CurriculumState::default());
        assert_eq!(tops(&c), [Some(2.5); 8]);
    }

    /// Negative control: coverage that never reaches the threshold never advances.
    #[test]
    fn low_coverage_never_advances() {
        let mut c = Curriculum::new(config(), TaskConfig::default(), CurriculumState::default());
        for _ in 0..1000 {
            assert!(!c.record(0.6, 4.0, 49.9));
        }
        assert_eq!(c.state().level, 0);
        assert_eq!(c.state().episodes, 1000);
    }

    /// A curriculum saved part-way through a window and resumed advances where the uninterrupted
    /// one does; the negative control, a state of the same level without its window, has to fill
    /// a window afresh.
    #[test]
    fn a_resumed_curriculum_goes_on_filling_its_window() {
        let mut uninterrupted =
            Curriculum::new(config(), TaskConfig::default(), CurriculumState::default());
        for _ in 0..3 {
            assert!(!uninterrupted.record(0.6, 4.0, 90.0));
        }
        // Through the file a stopped training leaves behind, as a resume reads it.
        let dir = std::env::temp_dir().join(format!("curriculum-window-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curriculum.toml");
        uninterrupted.state().save(&path).unwrap();
        let saved = CurriculumState::load(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(saved.window.len(), 3);
        let mut resumed = Curriculum::new(config(), TaskConfig::default(), saved.clone());
        assert!(uninterrupted.record(0.6, 4.0, 90.0));
        assert!(
            resumed.record(0.6, 4.0, 90.0),
            "the fourth episode fills the window"
        );
        assert_eq!(resumed.state(), uninterrupted.state());

        let mut forgetful = Curriculum::new(
            config(),
            TaskConfig::default(),
            CurriculumState {
                window: VecDeque::new(),
                ..saved
            },
        );
        assert!(
            !forgetful.record(0.6, 4.0, 90.0),
            "one episode is not a window"
        );
        // A state without `window` reads as one whose window is empty.
        let old: CurriculumState =
            toml::from_str("level = 1\nepisodes = 8\nreached_at = [4]\n").unwrap();
        assert_eq!((old.level, old.window.len()), (1, 0));
    }

    /// A resumed curriculum starts at its saved level; the last level is the task's side and
    /// counts nothing more.
    #[test]
    fn a_saved_state_resumes_and_the_last_level_is_the_task() {
        let dir = std::env::temp_dir().join(format!("curriculum-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curriculum.toml");
        assert_eq!(
            CurriculumState::load(&path).unwrap(),
            CurriculumState::default()
        );
        let state = CurriculumState {
            level: 2,
            episodes: 800,
            reached_at: vec![300, 800],
            window: VecDeque::new(),
        };
        state.save(&path).unwrap();
        let loaded = CurriculumState::load(&path).unwrap();
        assert_eq!(loaded, state);
        let mut c = Curriculum::new(config(), TaskConfig::default(), loaded);
        assert!((c.extent().arena_side - 1.0).abs() < 1e-12);
        assert!(!c.record(1.0, 4.0, 100.0));
        assert_eq!(c.state().episodes, 800, "the last level counts nothing");
        std::fs::write(&path, "level = \"x\"").unwrap();
        assert!(
            CurriculumState::load(&path).is_err(),
            "a corrupt state is an error"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
