//! The task's configuration (DESIGN §3 defaults), as TOML with typed validation errors.
//!
//! Positions, ranges, speeds and the action step are in **normalized arena units** (1 unit =
//! `arena_scale_m` metres); only `arena_scale_m`, `altitude_m` and `decision_step_s` carry physical
//! units. The UAV model (and so the integration step) is configured separately, in the model file.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use swarmbridge_safety::PairTest;

use crate::radio::MAX_ENTITIES;

/// Number of targets (T1, T2).
pub const TARGETS: usize = 2;
/// Largest number of agents: agents and targets must fit the radio graph's 64-bit masks.
pub const MAX_AGENTS: usize = MAX_ENTITIES - TARGETS;

/// The bridging task. Missing fields take their defaults; unknown fields are an error, so that a
/// typo cannot silently fall back to a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// Number of agents (UAVs), `N`.
    pub agents: usize,
    /// Length of one normalized unit, m (`L`).
    pub arena_scale_m: f64,
    /// Side of the arena `[0, s]²` where setpoints start and targets move, normalized (DESIGN
    /// §3: 1). A larger swarm at the same density has a larger arena
    /// ([`TaskConfig::at_density_of`]).
    pub arena_side: f64,
    /// Radio range `r_comm`, normalized: an edge iff distance ≤ this.
    pub radio_range: f64,
    /// Distance a target moves per decision step, normalized.
    pub target_speed: f64,
    /// Decision steps a target waits at a waypoint before picking the next one.
    pub target_pause_steps: usize,
    /// When the T1–T2 distance band is enforced (see [`BandKept`]).
    pub target_band_kept: BandKept,
    /// The T1–T2 band's upper end in radio ranges, in `(2, N + 1]` (absent: `N + 1`, DESIGN
    /// §3). A training curriculum's level lowers it so that the targets start close together.
    pub target_band_top: Option<f64>,
    /// The T1–T2 band's lower end in radio ranges, in `[2, top)` (absent: 2, DESIGN §3). A
    /// training curriculum's level raises it so that only targets that stand apart are flown.
    pub target_band_floor: Option<f64>,
    /// Decision steps per episode.
    pub episode_steps: usize,
    /// Action step `δ`, normalized: target point `w = setpoint + δ·a`.
    pub action_delta: f64,
    /// Team reward for a decision step that ends with a T1–T2 path.
    pub path_bonus: f64,
    /// Flight time of one decision step, s (a whole number of integration steps).
    pub decision_step_s: f64,
    /// Flight altitude above ground, m (positive up; the NED setpoint has `z = −altitude_m`).
    pub altitude_m: f64,
    /// The safety filter.
    pub filter: FilterConfig,
    /// What the observation tells the agent about the filter.
    pub observation: ObservationConfig,
}

/// Whether and how the safety filter (Algorithm 1) runs, and how its activations shape learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Run Algorithm 1 (off: setpoints update unchecked, the Baseline's training).
    pub enabled: bool,
    /// The pairwise set test the filter uses (the audit always uses [`PairTest::Projected`]).
    pub pair_test: PairTest,
    /// Reward added to an agent whose attempt triggered the filter in a decision step
    /// (approach-b: −10; 0 disables it).
    pub trigger_penalty: f64,
    /// End the episode after a decision step in which the filter was triggered (approach-c).
    pub truncate_on_trigger: bool,
}

/// How far a task reaches: the arena's side and the ends of the targets' band, what a training
/// curriculum varies level by level (everything else stays the task's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// [`TaskConfig::arena_side`].
    pub arena_side: f64,
    /// [`TaskConfig::target_band_top`].
    pub target_band_top: Option<f64>,
    /// [`TaskConfig::target_band_floor`].
    pub target_band_floor: Option<f64>,
}

/// When the targets keep their distance in [`TaskConfig::target_band`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BandKept {
    /// At every decision step (DESIGN §3): a bridge always needs agents.
    #[default]
    EveryStep,
    /// Only between the two waypoints when one is picked, so targets may pass within radio range
    /// of each other on the way (a direct link, a path no agent made). Not DESIGN's task: a
    /// control for comparing with results from environments built that way (docs/RESULTS.md).
    AtPicks,
}

/// Where the filter activations `S` appear in the observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterFeature {
    /// Not at all (baseline).
    None,
    /// As the edge feature `S_ij` (approach-a, -b, -c).
    #[default]
    Edge,
    /// As a node feature `S_j` (approach-a-node).
    Node,
}

/// How an agent's id is written into its node (DESIGN §3 lists the id, not its encoding).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IdEncoding {
    /// One number, `(k + 1)/N`.
    #[default]
    Scalar,
    /// The number and, appended after every other node feature, a one-hot block of `N`: a
    /// shared network can then give each id its own pathway instead of decoding a number.
    OneHot,
}

/// In which frame the nodes carry the targets' positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetFrame {
    /// Arena coordinates, the same in every node.
    #[default]
    Absolute,
    /// Relative to the node's own position, `T − p_k`: what a bridging move depends on, with no
    /// subtraction left for the network to learn.
    Relative,
}

/// Observation options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Where the filter activations appear.
    pub filter_feature: FilterFeature,
    /// How ids are encoded.
    pub id: IdEncoding,
    /// The frame of the targets' positions.
    pub targets: TargetFrame,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            agents: 3,
            arena_scale_m: 20.0,
            arena_side: 1.0,
            radio_range: 0.20,
            target_speed: 0.02,
            target_pause_steps: 5,
            target_band_kept: BandKept::EveryStep,
            target_band_top: None,
            target_band_floor: None,
            episode_steps: 100,
            action_delta: 0.06,
            path_bonus: 100.0,
            decision_step_s: 6.0,
            altitude_m: 10.0,
            filter: FilterConfig::default(),
            observation: ObservationConfig::default(),
        }
    }
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            pair_test: PairTest::Projected,
            trigger_penalty: 0.0,
            truncate_on_trigger: false,
        }
    }
}

/// Why a task configuration was refused. Each message names the field and its bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The text is not valid TOML for a task.
    #[error("invalid task configuration: {0}")]
    Parse(String),
    /// A field is outside its valid range.
    #[error("invalid task parameter {name} = {value}: must be {bound}")]
    OutOfRange {
        /// Field name as in the TOML file.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// The bound it breaks.
        bound: &'static str,
    },
}

impl TaskConfig {
    /// Parses and validates a task from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every field against its bound.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn check(
            name: &'static str,
            value: impl std::fmt::Display,
            ok: bool,
            bound: &'static str,
        ) -> Result<(), ConfigError> {
            if ok {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    name,
                    value: format!("{value}"),
                    bound,
                })
            }
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        check(
            "agents",
            self.agents,
            (2..=MAX_AGENTS).contains(&self.agents),
            "in 2..=62",
        )?;
        check(
            "arena_scale_m",
            self.arena_scale_m,
            positive(self.arena_scale_m),
            "> 0",
        )?;
        check(
            "arena_side",
            self.arena_side,
            positive(self.arena_side),
            "> 0",
        )?;
        // The target band (2·r, (N+1)·r] must leave room inside the arena.
        check(
            "radio_range",
            self.radio_range,
            positive(self.radio_range) && 2.0 * self.radio_range < self.arena_side,
            "in (0, arena_side / 2)",
        )?;
        if let Some(top) = self.target_band_top {
            check(
                "target_band_top",
                top,
                top.is_finite() && top > 2.0 && top <= (self.agents + 1) as f64,
                "in (2, agents + 1]",
            )?;
        }
        if let Some(floor) = self.target_band_floor {
            check(
                "target_band_floor",
                floor,
                floor.is_finite() && floor >= 2.0 && floor < self.target_band_top_ranges(),
                "in [2, the band's top: target_band_top, else agents + 1)",
            )?;
        }
        check(
            "target_speed",
            self.target_speed,
            positive(self.target_speed),
            "> 0",
        )?;
        check(
            "episode_steps",
            self.episode_steps,
            self.episode_steps > 0,
            "> 0",
        )?;
        check(
            "action_delta",
            self.action_delta,
            positive(self.action_delta),
            "> 0",
        )?;
        check(
            "path_bonus",
            self.path_bonus,
            self.path_bonus.is_finite(),
            "finite",
        )?;
        check(
            "decision_step_s",
            self.decision_step_s,
            positive(self.decision_step_s),
            "> 0",
        )?;
        check(
            "altitude_m",
            self.altitude_m,
            self.altitude_m.is_finite(),
            "finite",
        )?;
        check(
            "filter.trigger_penalty",
            self.filter.trigger_penalty,
            self.filter.trigger_penalty.is_finite(),
            "finite",
        )?;
        Ok(())
    }

    /// Number of radio-graph entities: the agents and the two targets.
    pub fn entities(&self) -> usize {
        self.agents + TARGETS
    }

    /// The setpoints' fixed NED `z`, m.
    pub fn setpoint_z(&self) -> f64 {
        -self.altitude_m
    }

    /// Radio range, m.
    pub fn radio_range_m(&self) -> f64 {
        self.radio_range * self.arena_scale_m
    }

    /// The allowed target-to-target distance band `(low, high]`, normalized: `(2·r, (N+1)·r]`,
    /// so that at least two and at most `N` agents are needed for a bridge (the top lowered by
    /// [`Self::target_band_top`], the floor raised by [`Self::target_band_floor`], if given).
    pub fn target_band(&self) -> (f64, f64) {
        (
            self.target_band_floor_ranges() * self.radio_range,
            self.target_band_top_ranges() * self.radio_range,
        )
    }

    /// How far this task reaches.
    pub fn extent(&self) -> Extent {
        Extent {
            arena_side: self.arena_side,
            target_band_top: self.target_band_top,
            target_band_floor: self.target_band_floor,
        }
    }

    /// This task at another extent.
    pub fn at_extent(&self, extent: Extent) -> Self {
        Self {
            arena_side: extent.arena_side,
            target_band_top: extent.target_band_top,
            target_band_floor: extent.target_band_floor,
            ..self.clone()
        }
    }

    /// The band's upper end in radio ranges: [`Self::target_band_top`], or `N + 1`.
    pub fn target_band_top_ranges(&self) -> f64 {
        self.target_band_top.unwrap_or((self.agents + 1) as f64)
    }

    /// The band's lower end in radio ranges: [`Self::target_band_floor`], or 2.
    pub fn target_band_floor_ranges(&self) -> f64 {
        self.target_band_floor.unwrap_or(2.0)
    }

    /// The same task for `agents` agents at this task's density: the arena's area grows with
    /// the number of agents (its side by `√(agents / N)`), and everything per agent (radio range,
    /// body, action step, target speed) stays. The T1–T2 band `(2r, (N+1)r]` grows with N, and
    /// faster than the side: from N = 15 at the default density its upper end lies beyond
    /// the arena's diagonal and no longer binds, so a larger swarm has agents to spare.
    pub fn at_density_of(&self, agents: usize) -> Self {
        let ratio = agents as f64 / self.agents as f64;
        Self {
            agents,
            arena_side: self.arena_side * ratio.sqrt(),
            ..self.clone()
        }
    }

    /// The arena's side, m.
    pub fn arena_side_m(&self) -> f64 {
        self.arena_side * self.arena_scale_m
    }

    /// A normalized position in metres.
    pub fn to_metres(&self, normalized: Vector2<f64>) -> Vector2<f64> {
        normalized * self.arena_scale_m
    }

    /// A position in metres, normalized.
    pub fn to_normalized(&self, metres: Vector2<f64>) -> Vector2<f64> {
        metres / self.arena_scale_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_design() {
        let c = TaskConfig::default();
        c.validate().unwrap();
        assert_eq!(c.agents, 3);
        let (low, high) = c.target_band();
        assert!((low - 0.4).abs() < 1e-12 && (high - 0.8).abs() < 1e-12);
        assert!((c.radio_range_m() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn empty_toml_is_the_default() {
        assert_eq!(TaskConfig::from_toml("").unwrap(), TaskConfig::default());
    }

    #[test]
    fn toml_sets_nested_fields() {
        let c = TaskConfig::from_toml(
            "agents = 5\n[filter]\nenabled = false\npair_test = \"full-state\"\n\
             trigger_penalty = -10.0\n[observation]\nfilter_feature = \"node\"\n",
        )
        .unwrap();
        assert_eq!(c.agents, 5);
        assert!(!c.filter.enabled);
        assert_eq!(c.filter.pair_test, PairTest::FullState);
        assert_eq!(c.observation.filter_feature, FilterFeature::Node);
    }

    #[test]
    fn unknown_fields_are_refused() {
        assert!(matches!(
            TaskConfig::from_toml("agent = 3"),
            Err(ConfigError::Parse(_))
        ));
        assert!(matches!(
            TaskConfig::from_toml("[filter]\nenable = true"),
            Err(ConfigError::Parse(_))
        ));
    }

    #[test]
    fn a_larger_swarm_at_the_same_density_has_a_larger_arena_and_nothing_else() {
        let three = TaskConfig::default();
        let twelve = three.at_density_of(12);
        assert_eq!(twelve.agents, 12);
        assert!(
            (twelve.arena_side - 2.0).abs() < 1e-12,
            "{}",
            twelve.arena_side
        );
        let density = |t: &TaskConfig| t.agents as f64 / (t.arena_side * t.arena_side);
        assert!((density(&twelve) - density(&three)).abs() < 1e-12);
        assert_eq!(
            TaskConfig {
                agents: 3,
                arena_side: 1.0,
                ..twelve.clone()
            },
            three
        );
        assert!(twelve.validate().is_ok());
        assert!((twelve.arena_side_m() - 40.0).abs() < 1e-9);
    }

    #[test]
    fn out_of_range_fields_name_themselves() {
        for (text, field) in [
            ("agents = 1", "agents"),
            ("agents = 63", "agents"),
            ("radio_range = 0.5", "radio_range"),
            ("arena_side = 0.0", "arena_side"),
            ("arena_side = 0.3", "radio_range"),
            ("radio_range = -0.1", "radio_range"),
            ("target_speed = 0.0", "target_speed"),
            ("episode_steps = 0", "episode_steps"),
            ("action_delta = nan", "action_delta"),
            ("decision_step_s = 0.0", "decision_step_s"),
            ("arena_scale_m = inf", "arena_scale_m"),
            ("[filter]\ntrigger_penalty = -inf", "filter.trigger_penalty"),
        ] {
            match TaskConfig::from_toml(text) {
                Err(ConfigError::OutOfRange { name, .. }) => assert_eq!(name, field, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
