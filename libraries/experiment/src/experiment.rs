//! The experiment file: everything one run of the swarm needs, read by every process.
//!
//! ```toml
//! name = "default"
//! model = "../models/default.toml"   # relative to this file; the built-in default if absent
//! policy = "random"                  # "random" | "slot" | "learned"
//!
//! [run]
//! arenas = 1          # independent arenas in the world, served by every agent in batch
//! episodes = 10       # episodes in all, spread over the arenas
//! seed = 0            # episode seeds derive from it (see `Experiment::episode_seed`)
//! clock = "lockstep"  # "lockstep" (as fast as possible) | "realtime" (wall-clock pacing)
//! reply_timeout_ms = 2000
//! agentless_timeout_ms = 60000
//! realtime_speed = 1.0  # real time only: simulated seconds per wall-clock second
//!
//! [lock]
//! grant_validity_ms = 200
//! freeze_lease_ms = 300
//!
//! [task]              # see `TaskConfig`; [task.filter], [task.observation] likewise
//! agents = 3
//!
//! [learning]          # see `LearningConfig`; only for policy = "learned"
//! env_steps = 1000000
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use swarmbridge_uav::{Design, DesignError, ModelConfig};

use swarmbridge_task::{ConfigError, TaskConfig};

use crate::demonstrations::Demonstrations;
use crate::learning::LearningConfig;
use crate::seed::splitmix;

/// Which non-learned policy the agents act with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// Uniform over the 9 actions.
    #[default]
    Random,
    /// The slot heuristic of DESIGN §7.
    Slot,
    /// The shared Q-network: trained by the learner (`swarmbridge train`), or loaded from a
    /// checkpoint (`swarmbridge eval`).
    Learned,
}

impl PolicyKind {
    /// Whether the agents choose with a network, whose forward pass costs about the same for
    /// one arena's graphs as for a batch of them: a lockstep world then has its arenas begin
    /// their decision steps together, so that each agent decides all of them in one pass.
    pub fn decides_in_batches(self) -> bool {
        self == PolicyKind::Learned
    }
}

/// How simulated time relates to wall-clock time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Clock {
    /// Simulated time pauses while agents decide and while Algorithm 1 runs; as fast as possible.
    #[default]
    Lockstep,
    /// Simulated time follows the wall clock; agents update asynchronously.
    Realtime,
}

/// How a run is driven.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Independent arenas in the world.
    pub arenas: usize,
    /// Episodes in all, over every arena.
    pub episodes: usize,
    /// Base of the episode seeds.
    pub seed: u64,
    /// Lockstep or real time.
    pub clock: Clock,
    /// How long the world waits for an agent's reply before treating it as silent (it keeps its
    /// setpoint; its UAV keeps flying to it), ms.
    pub reply_timeout_ms: u64,
    /// How long the world goes on with every agent released (gone or silent) before it stops the
    /// run unfinished, ms: a run nobody decides in is not a run of the experiment. Lockstep
    /// holds the arenas meanwhile, so an agent that comes back finds them where it left them.
    pub agentless_timeout_ms: u64,
    /// Real time only: simulated seconds per wall-clock second (1 = real time).
    pub realtime_speed: f64,
    /// Where each arena's episodes start in its stream of episode seeds: a resumed training's
    /// world starts past its earlier sessions' (see [`Experiment::session_first_episode`]).
    pub first_episode: usize,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            arenas: 1,
            episodes: 10,
            seed: 0,
            clock: Clock::Lockstep,
            reply_timeout_ms: 2000,
            agentless_timeout_ms: 60_000,
            realtime_speed: 1.0,
            first_episode: 0,
        }
    }
}

/// The neighbour lock's two leases (see the `swarmbridge-lock` crate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LockTimes {
    /// How long a requester may commit on its grants, ms.
    pub grant_validity_ms: u64,
    /// How long a granter stays frozen without hearing the outcome, ms (> validity).
    pub freeze_lease_ms: u64,
}

impl Default for LockTimes {
    fn default() -> Self {
        Self {
            grant_validity_ms: 200,
            freeze_lease_ms: 300,
        }
    }
}

/// One experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Experiment {
    /// A name for reports.
    pub name: String,
    /// The UAV model file (resolved against the experiment file's folder when loaded).
    pub model: Option<PathBuf>,
    /// The agents' policy.
    pub policy: PolicyKind,
    /// How the run is driven.
    pub run: RunConfig,
    /// The neighbour lock.
    pub lock: LockTimes,
    /// The task.
    pub task: TaskConfig,
    /// Training, for a learned policy.
    pub learning: LearningConfig,
}

impl Default for Experiment {
    fn default() -> Self {
        Self {
            name: "default".to_owned(),
            model: None,
            policy: PolicyKind::default(),
            run: RunConfig::default(),
            lock: LockTimes::default(),
            task: TaskConfig::default(),
            learning: LearningConfig::default(),
        }
    }
}

/// Why an experiment could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The file could not be read.
    #[error("cannot read experiment file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not valid TOML for an experiment.
    #[error("invalid experiment file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The task section is invalid.
    #[error(transparent)]
    Task(#[from] ConfigError),
    /// A run or lock parameter is out of range.
    #[error("invalid experiment parameter {name} = {value}: must be {bound}")]
    OutOfRange {
        /// The field.
        name: &'static str,
        /// Its value.
        value: String,
        /// The bound.
        bound: &'static str,
    },
    /// The model could not be designed.
    #[error(transparent)]
    Model(#[from] DesignError),
    /// The file could not be written.
    #[error("cannot write experiment file {path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

impl Experiment {
    /// The run's demonstration episodes (`learning.demonstration_episodes`): the agents fly
    /// them and the learner tells them from the policy's own by the same function.
    pub fn demonstrations(&self) -> Demonstrations {
        self.learning
            .demonstrations(self.learning.seed ^ self.run.seed)
    }

    /// Reads an experiment file; a relative `model` path is taken relative to the file's folder.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
            path: path.to_owned(),
            source,
        })?;
        let mut experiment: Self = toml::from_str(&text).map_err(|e| ExperimentError::Parse {
            path: path.to_owned(),
            message: e.message().to_owned(),
        })?;
        if let Some(model) = &experiment.model
            && model.is_relative()
        {
            let base = path.parent().unwrap_or_else(|| Path::new("."));
            experiment.model = Some(base.join(model));
        }
        experiment.validate()?;
        Ok(experiment)
    }

    /// Writes the experiment to `path` as a file that stands alone: its model path made absolute,
    /// so that every process reads the same model wherever the file goes (a run directory, an
    /// evaluation's log folder).
    pub fn write_self_contained(&self, path: &Path) -> Result<(), ExperimentError> {
        let failed = |message: String| ExperimentError::Write {
            path: path.to_owned(),
            message,
        };
        let mut e = self.clone();
        if let Some(model) = &e.model {
            let absolute = std::fs::canonicalize(model).map_err(|err| {
                failed(format!(
                    "locating the model file {}: {err}",
                    model.display()
                ))
            })?;
            e.model = Some(absolute);
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|err| failed(err.to_string()))?;
        }
        let text = toml::to_string(&e).map_err(|err| failed(err.to_string()))?;
        std::fs::write(path, text).map_err(|err| failed(err.to_string()))
    }

    /// [`Self::load`] a file, or the documented default when there is none: what every process
    /// does with its `--experiment` flag.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ExperimentError> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// Checks every section.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        self.task.validate()?;
        let out = |name, value: String, bound| ExperimentError::OutOfRange { name, value, bound };
        if self.run.arenas == 0 || self.run.arenas > 256 {
            return Err(out("run.arenas", self.run.arenas.to_string(), "in 1..=256"));
        }
        if !(self.run.realtime_speed > 0.0 && self.run.realtime_speed.is_finite()) {
            return Err(out(
                "run.realtime_speed",
                self.run.realtime_speed.to_string(),
                "> 0",
            ));
        }
        if self.run.episodes == 0 {
            return Err(out("run.episodes", "0".to_owned(), "> 0"));
        }
        if self.episodes_of_arena(0) > SESSION_EPISODES {
            return Err(out(
                "run.episodes",
                self.run.episodes.to_string(),
                "at most 2^24 per arena",
            ));
        }
        if self.run.first_episode > (1 << 32) - SESSION_EPISODES {
            return Err(out(
                "run.first_episode",
                self.run.first_episode.to_string(),
                "at most 2^32 - 2^24",
            ));
        }
        self.learning
            .validate()
            .map_err(|(name, value, bound)| out(name, value, bound))?;
        let curriculum = &self.learning.curriculum;
        // Checked with or without a curriculum: a width or a share that no curriculum would use
        // is refused rather than silently ignored.
        let width = curriculum.band_width;
        if !(width == 0.0 || width.is_finite() && width > 0.0 && curriculum.start_band_top > 0.0) {
            return Err(out(
                "learning.curriculum.band_width",
                width.to_string(),
                "0, or > 0 with learning.curriculum.start_band_top set",
            ));
        }
        let share = curriculum.task_share;
        if !(share == 0.0 || (0.0..1.0).contains(&share) && curriculum.enabled()) {
            return Err(out(
                "learning.curriculum.task_share",
                share.to_string(),
                "0, or in (0, 1) with a curriculum",
            ));
        }
        // Anything but 0 is a level to check, so that a negative or NaN start is refused rather
        // than read as no curriculum.
        if curriculum.start_side != 0.0 || curriculum.start_band_top != 0.0 {
            // The task's own checks of a side (room for the target band) and of a band top.
            let start = TaskConfig {
                arena_side: curriculum.start_side,
                ..self.task.clone()
            };
            if curriculum.start_side != 0.0
                && (curriculum.start_side >= self.task.arena_side || start.validate().is_err())
            {
                return Err(out(
                    "learning.curriculum.start_side",
                    curriculum.start_side.to_string(),
                    "0, or in (2 · task.radio_range, task.arena_side)",
                ));
            }
            let start = TaskConfig {
                target_band_top: Some(curriculum.start_band_top),
                ..self.task.clone()
            };
            if curriculum.start_band_top != 0.0
                && (curriculum.start_band_top >= self.task.target_band_top_ranges()
                    || start.validate().is_err())
            {
                return Err(out(
                    "learning.curriculum.start_band_top",
                    curriculum.start_band_top.to_string(),
                    "0, or in (2, the task's band top: task.target_band_top, else task.agents + 1)",
                ));
            }
            if curriculum.levels == 0 || curriculum.window == 0 {
                return Err(out(
                    "learning.curriculum.levels",
                    format!("{} (window {})", curriculum.levels, curriculum.window),
                    "≥ 1, with window ≥ 1",
                ));
            }
            if !(0.0..=100.0).contains(&curriculum.advance_at_pct) {
                return Err(out(
                    "learning.curriculum.advance_at_pct",
                    curriculum.advance_at_pct.to_string(),
                    "in [0, 100]",
                ));
            }
        }
        if self.lock.grant_validity_ms == 0
            || self.lock.freeze_lease_ms <= self.lock.grant_validity_ms
        {
            return Err(out(
                "lock.freeze_lease_ms",
                self.lock.freeze_lease_ms.to_string(),
                "> lock.grant_validity_ms > 0",
            ));
        }
        Ok(())
    }

    /// The UAV model of this experiment.
    pub fn model_config(&self) -> Result<ModelConfig, ExperimentError> {
        Ok(match &self.model {
            Some(path) => ModelConfig::from_file(path)?,
            None => ModelConfig::default(),
        })
    }

    /// The designed UAV model.
    pub fn design(&self) -> Result<Design, ExperimentError> {
        Ok(Design::new(self.model_config()?)?)
    }

    /// The seed of episode `episode` of arena `arena`: distinct for every (seed, arena, episode).
    pub fn episode_seed(&self, arena: usize, episode: usize) -> u64 {
        splitmix(self.run.seed ^ splitmix(((arena as u64) << 32) | episode as u64))
    }

    /// The first episode of session `session` (0, 1, …) of a training: sessions are
    /// [`SESSION_EPISODES`] apart in every arena's stream of episodes, so a resumed training
    /// meets new episodes instead of its first session's again.
    pub fn session_first_episode(session: u64) -> usize {
        usize::try_from(session).map_or(usize::MAX, |s| s.saturating_mul(SESSION_EPISODES))
    }

    /// How many episodes arena `arena` runs: the total spread as evenly as possible.
    pub fn episodes_of_arena(&self, arena: usize) -> usize {
        let (n, k) = (self.run.episodes, self.run.arenas);
        n / k + usize::from(arena < n % k)
    }
}

/// Episodes an arena may run in one session (2^24; the stream of an arena holds 2^32).
pub const SESSION_EPISODES: usize = 1 << 24;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_spread_over_arenas() {
        let mut e = Experiment::default();
        e.run.episodes = 10;
        e.run.arenas = 4;
        let per: Vec<usize> = (0..4).map(|a| e.episodes_of_arena(a)).collect();
        assert_eq!(per, [3, 3, 2, 2]);
    }

    #[test]
    fn sessions_of_a_training_meet_different_episodes() {
        let mut e = Experiment::default();
        e.run.episodes = 1_000_000;
        e.run.arenas = 64;
        e.validate().unwrap();
        let per_arena = e.episodes_of_arena(0);
        for session in [1, 2, 255] {
            let first = Experiment::session_first_episode(session);
            assert!(first >= Experiment::session_first_episode(session - 1) + per_arena);
            e.run.first_episode = first;
            e.validate().unwrap();
        }
        for past in [256, u64::MAX] {
            e.run.first_episode = Experiment::session_first_episode(past);
            assert!(e.validate().is_err(), "past the arena's stream");
        }
    }

    /// Asserts that `e` is refused with an error that names `key`; `why` says what makes it bad.
    fn refused_naming(e: &Experiment, key: &str, why: &str) {
        match e.validate() {
            Ok(()) => panic!("{why}: accepted"),
            Err(error) => assert!(error.to_string().contains(key), "{why}: {error}"),
        }
    }

    /// A curriculum must start on a side with room for the target band, below the task's, and
    /// with a band top inside the task's band; a band width needs a band top and a task share a
    /// curriculum.
    #[test]
    fn a_curriculum_is_checked_against_the_task() {
        let mut e = Experiment::default();
        e.learning.curriculum.start_side = 0.6;
        e.validate().unwrap();
        for bad in [0.3, 1.0, 1.5, -0.5, f64::NAN] {
            e.learning.curriculum.start_side = bad;
            refused_naming(&e, "start_side", &bad.to_string());
        }
        e.learning.curriculum.start_side = 0.0;
        e.learning.curriculum.start_band_top = 2.5;
        e.validate().unwrap();
        for bad in [1.5, 2.0, 4.0, 5.0, -3.0, f64::NAN] {
            e.learning.curriculum.start_band_top = bad;
            refused_naming(&e, "start_band_top", &bad.to_string());
        }
        e.learning.curriculum.start_band_top = 2.5;
        e.learning.curriculum.band_width = 0.75;
        e.validate().unwrap();
        for bad in [-0.5, f64::NAN, f64::INFINITY] {
            e.learning.curriculum.band_width = bad;
            refused_naming(&e, "band_width", &bad.to_string());
        }
        e.learning.curriculum.band_width = 0.75;
        e.learning.curriculum.start_band_top = 0.0;
        e.learning.curriculum.start_side = 0.6;
        refused_naming(&e, "band_width", "a band width without a band top");
        e.learning.curriculum.band_width = 0.0;
        e.learning.curriculum.task_share = 0.25;
        e.validate().unwrap();
        for bad in [-0.1, 1.0, f64::NAN] {
            e.learning.curriculum.task_share = bad;
            refused_naming(&e, "task_share", &bad.to_string());
        }
        e.learning.curriculum.start_side = 0.0;
        refused_naming(&e, "task_share", "a task share without a curriculum");
        e.learning.curriculum.task_share = 0.0;
        e.learning.curriculum.band_width = 0.75;
        refused_naming(&e, "band_width", "a band width without a curriculum");
        e.learning.curriculum.band_width = 0.0;
        e.validate().unwrap();
        e.learning.curriculum.start_side = 0.6;
        e.learning.curriculum.advance_at_pct = 101.0;
        refused_naming(&e, "advance_at_pct", "a threshold past 100 %");
        e.learning.curriculum.advance_at_pct = 50.0;
        e.learning.curriculum.window = 0;
        refused_naming(&e, "window", "an empty window");
    }

    #[test]
    fn seeds_are_distinct() {
        let e = Experiment::default();
        let mut seeds: Vec<u64> = (0..8)
            .flat_map(|a| (0..100).map(move |k| (a, k)))
            .map(|(a, k)| e.episode_seed(a, k))
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        assert_eq!(seeds.len(), 800);
    }

    #[test]
    fn a_file_resolves_its_model_relative_to_itself() {
        let dir = std::env::temp_dir().join(format!("sb-exp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("e.toml");
        std::fs::write(
            &file,
            "model = \"m.toml\"\n[run]\narenas = 2\n[task]\nagents = 5\n",
        )
        .unwrap();
        let e = Experiment::load(&file).unwrap();
        assert_eq!(e.model.as_deref(), Some(dir.join("m.toml").as_path()));
        assert_eq!((e.run.arenas, e.task.agents), (2, 5));
        std::fs::write(&file, "[run]\narena = 2\n").unwrap();
        assert!(
            Experiment::load(&file)
                .unwrap_err()
                .to_string()
                .contains("arena")
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[cfg(test)]
mod shipped {
    use super::*;

    /// The shipped default experiment file is the built-in default, so `swarmbridge run` means
    /// the same with and without `--experiment experiments/default.toml`.
    #[test]
    fn the_shipped_default_experiment_is_the_built_in_default() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/experiments/default.toml");
        assert_eq!(Experiment::load(&path).unwrap(), Experiment::default());
    }

    /// Every shipped experiment file loads (unknown fields and out-of-range values are refused).
    #[test]
    fn every_shipped_experiment_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/experiments");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let experiment =
                    Experiment::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                names.push(experiment.name);
            }
        }
        names.sort();
        assert_eq!(
            names,
            [
                "approach-a",
                "approach-a-curriculum",
                "approach-a-curriculum-25",
                "approach-a-curriculum-25-sil",
                "approach-a-curriculum-band",
                "approach-a-curriculum-band-40",
                "approach-a-curriculum-band-40-vdn",
                "approach-a-curriculum-band-vdn",
                "approach-a-curriculum-floor-share-vdn",
                "approach-a-curriculum-floor-vdn",
                "approach-a-demo",
                "approach-a-node",
                "approach-a-node-demo",
                "approach-a-qmix",
                "approach-a-vdn",
                "approach-b",
                "approach-b-demo",
                "approach-c",
                "approach-c-demo",
                "baseline",
                "baseline-demo",
                "default"
            ]
        );
    }
}
