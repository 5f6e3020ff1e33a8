//! One arena's simulation state: the UAVs, their committed setpoints, their target points and the
//! targets, advanced by explicit calls.
//!
//! The arena never decides a setpoint: agents do (in the processes they send them; in the
//! reference runner they are set directly), through [`Arena::set_setpoint`]. Its own work is the
//! physics ([`Arena::integrate`]) and the task ([`Arena::end_decision_step`]: reward, then the
//! targets move). UAV states and setpoints are in metres in the arena frame (origin at the arena's
//! corner, `x` north, `y` east); the task's positions are the same divided by `arena_scale_m`.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarmbridge_safety::{PairTest, SetGeometry};
use swarmbridge_uav::state::{State, horizontal};
use swarmbridge_uav::{Design, DesignError};

use crate::config::{ConfigError, Extent, TaskConfig};
use crate::radio::RadioGraph;
use crate::reward::{TeamReward, team_reward};
use crate::targets::{MAX_SAMPLES, Targets, uniform};

/// Why an arena could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The task configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A decision step must be a whole number of integration steps.
    #[error(
        "decision_step_s = {decision_step_s} s is not a whole number of integration steps of {dt_s} s"
    )]
    DecisionStep {
        /// Configured decision step, s.
        decision_step_s: f64,
        /// The model's integration step, s.
        dt_s: f64,
    },
    /// The filter is on but the radio range is too short for its guarantee (DESIGN §5).
    #[error(transparent)]
    Assumption1(DesignError),
}

/// The end of a decision step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionStepEnd {
    /// The team reward of the step (evaluated before the targets moved).
    pub reward: TeamReward,
    /// The episode has run its `episode_steps`.
    pub done: bool,
}

/// One arena.
#[derive(Debug, Clone)]
pub struct Arena {
    config: TaskConfig,
    design: Design,
    sets: SetGeometry,
    projected: SetGeometry,
    integration_steps: usize,
    states: Vec<State>,
    setpoints: Vec<Vector2<f64>>,
    setpoint_states: Vec<State>,
    target_points: Vec<Vector2<f64>>,
    targets: Targets,
    decision_step: usize,
    rng: ChaCha8Rng,
    /// Normalized positions of every entity (agents from their states, then T1, T2), kept current.
    entities: Vec<Vector2<f64>>,
    placement_fallbacks: usize,
    /// The extent the next [`Arena::reset`] takes ([`Arena::set_extent`]): the config always
    /// describes the episode in flight.
    next_extent: Option<Extent>,
}

impl Arena {
    /// An arena for a task and a UAV design, as [`reset`](Self::reset) with seed 0.
    ///
    /// Refuses an invalid task, a decision step that is not a whole number of integration steps,
    /// and (with the filter on) a radio range that breaks Assumption 1.
    pub fn new(config: TaskConfig, design: Design) -> Result<Self, TaskError> {
        config.validate()?;
        let dt_s = design.dt();
        let steps = (config.decision_step_s / dt_s).round();
        if steps < 1.0
            || (steps * dt_s - config.decision_step_s).abs() > 1e-9 * config.decision_step_s
        {
            return Err(TaskError::DecisionStep {
                decision_step_s: config.decision_step_s,
                dt_s,
            });
        }
        if config.filter.enabled {
            design
                .check_assumption1(config.radio_range_m())
                .map_err(TaskError::Assumption1)?;
        }
        let z = config.setpoint_z();
        let n = config.agents;
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let targets = Targets::place(&config, &[], &mut rng);
        let mut arena = Self {
            sets: SetGeometry::new(&design, config.filter.pair_test, z),
            projected: SetGeometry::new(&design, PairTest::Projected, z),
            integration_steps: steps as usize,
            states: vec![State::zeros(); n],
            setpoints: vec![Vector2::zeros(); n],
            setpoint_states: vec![State::zeros(); n],
            target_points: vec![Vector2::zeros(); n],
            targets,
            decision_step: 0,
            rng,
            entities: vec![Vector2::zeros(); config.entities()],
            placement_fallbacks: 0,
            next_extent: None,
            config,
            design,
        };
        arena.reset(0);
        Ok(arena)
    }

    /// Starts an episode: setpoints uniform in the arena and pairwise safe (Assumption 2, under
    /// both the filter's test and the projected test the audit uses), every UAV hovering on its
    /// setpoint with its target point there, targets placed, decision step 0. Deterministic in
    /// `seed`.
    pub fn reset(&mut self, seed: u64) {
        if let Some(extent) = self.next_extent.take() {
            self.config = self.config.at_extent(extent);
        }
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.place_setpoints();
        for i in 0..self.config.agents {
            let sp = self.setpoints[i];
            self.set_setpoint(i, sp);
            self.states[i] = self.setpoint_states[i];
            self.target_points[i] = sp;
        }
        self.update_agent_positions();
        let agents = &self.entities[..self.config.agents];
        self.targets = Targets::place(&self.config, agents, &mut self.rng);
        self.update_target_positions();
        self.decision_step = 0;
    }

    /// Sets the arena's side and the targets' band for the episodes from the next
    /// [`Self::reset`] on (a training curriculum's level); the rest of the task stays. Refused
    /// where the task's validation would refuse it.
    pub fn set_extent(&mut self, extent: Extent) -> Result<(), TaskError> {
        self.config.at_extent(extent).validate()?;
        self.next_extent = Some(extent);
        Ok(())
    }

    /// Commits agent `agent`'s setpoint, m. The caller has run the filter (or chose not to).
    pub fn set_setpoint(&mut self, agent: usize, setpoint: Vector2<f64>) {
        self.setpoints[agent] = setpoint;
        self.setpoint_states[agent] = self.sets.setpoint_state(setpoint);
    }

    /// Records agent `agent`'s target point for this decision step, m.
    pub fn set_target_point(&mut self, agent: usize, target_point: Vector2<f64>) {
        self.target_points[agent] = target_point;
    }

    /// One closed-loop RK4 step of every UAV toward its committed setpoint.
    pub fn integrate(&mut self) {
        for (x, sp) in self.states.iter_mut().zip(&self.setpoint_states) {
            *x = self.design.rk4_step(x, sp);
        }
        self.update_agent_positions();
    }

    /// Ends the decision step: the team reward on the radio graph as it stands, then the targets
    /// move (and may pick new waypoints), then the step counter advances.
    pub fn end_decision_step(&mut self) -> DecisionStepEnd {
        let reward = team_reward(&self.radio_graph(), &self.entities, self.config.path_bonus);
        let agents = &self.entities[..self.config.agents];
        self.targets.advance(agents, &mut self.rng);
        self.update_target_positions();
        self.decision_step += 1;
        DecisionStepEnd {
            reward,
            done: self.decision_step >= self.config.episode_steps,
        }
    }

    /// The radio graph of every entity now.
    pub fn radio_graph(&self) -> RadioGraph {
        RadioGraph::new(&self.entities, self.config.radio_range)
    }

    /// The task.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }
    /// The UAV design.
    pub fn design(&self) -> &Design {
        &self.design
    }
    /// The sets under the filter's pairwise test.
    pub fn sets(&self) -> &SetGeometry {
        &self.sets
    }
    /// Integration steps per decision step.
    pub fn integration_steps(&self) -> usize {
        self.integration_steps
    }
    /// UAV states (metres).
    pub fn states(&self) -> &[State] {
        &self.states
    }
    /// Committed setpoints, m.
    pub fn setpoints(&self) -> &[Vector2<f64>] {
        &self.setpoints
    }
    /// Target points of this decision step, m.
    pub fn target_points(&self) -> &[Vector2<f64>] {
        &self.target_points
    }
    /// The targets.
    pub fn targets(&self) -> &Targets {
        &self.targets
    }
    /// Decision steps completed in this episode.
    pub fn decision_step(&self) -> usize {
        self.decision_step
    }
    /// Normalized positions of every entity: agents (from their states), then T1, T2.
    pub fn entity_positions(&self) -> &[Vector2<f64>] {
        &self.entities
    }
    /// Normalized positions of the agents (from their states).
    pub fn agent_positions(&self) -> &[Vector2<f64>] {
        &self.entities[..self.config.agents]
    }
    /// Resets whose setpoint sampling fell back to a lattice.
    pub fn placement_fallbacks(&self) -> usize {
        self.placement_fallbacks
    }

    /// Samples setpoints one by one, each uniform in the arena and safe against those before it
    /// ([`MAX_SAMPLES`] tries each). If any agent finds no place, all go on a centred lattice
    /// whose spacing is widened until every pair is safe (an arena too small for its swarm).
    fn place_setpoints(&mut self) {
        let n = self.config.agents;
        'agents: for i in 0..n {
            for _ in 0..MAX_SAMPLES {
                let p = self
                    .config
                    .to_metres(uniform(&mut self.rng, self.config.arena_side));
                if self.setpoints[..i].iter().all(|&q| self.safe_pair(p, q)) {
                    self.setpoints[i] = p;
                    continue 'agents;
                }
            }
            self.place_on_lattice();
            return;
        }
    }

    fn place_on_lattice(&mut self) {
        self.placement_fallbacks += 1;
        let n = self.config.agents;
        let columns = (n as f64).sqrt().ceil() as usize;
        let rows = n.div_ceil(columns);
        let centre = Vector2::repeat(self.config.arena_side_m() / 2.0);
        let offset = Vector2::new((columns - 1) as f64, (rows - 1) as f64) / 2.0;
        let mut spacing = self.design.inflated_diameter();
        loop {
            for (i, sp) in self.setpoints.iter_mut().enumerate() {
                let cell = Vector2::new((i % columns) as f64, (i / columns) as f64);
                *sp = centre + (cell - offset) * spacing;
            }
            let safe = (0..n)
                .all(|i| (i + 1..n).all(|j| self.safe_pair(self.setpoints[i], self.setpoints[j])));
            if safe {
                return;
            }
            spacing *= 1.5;
        }
    }

    fn safe_pair(&self, a: Vector2<f64>, b: Vector2<f64>) -> bool {
        !self.sets.conflict(a, b) && !self.projected.conflict(a, b)
    }

    fn update_agent_positions(&mut self) {
        let scale = self.config.arena_scale_m;
        for (p, x) in self.entities.iter_mut().zip(&self.states) {
            *p = horizontal(x) / scale;
        }
    }

    fn update_target_positions(&mut self) {
        let n = self.config.agents;
        self.entities[n..].copy_from_slice(&self.targets.positions());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_uav::ModelConfig;

    fn design() -> Design {
        Design::new(ModelConfig::default()).unwrap()
    }

    #[test]
    fn initial_setpoints_are_pairwise_safe_and_uavs_hover_on_them() {
        for (agents, scale, test) in [
            (3, 20.0, PairTest::Projected),
            (10, 20.0, PairTest::Projected),
            (20, 20.0, PairTest::FullState),
            // 20 agents in a 4 m arena cannot all be sampled apart: the lattice takes over.
            (20, 4.0, PairTest::Projected),
        ] {
            let mut config = TaskConfig {
                agents,
                arena_scale_m: scale,
                ..TaskConfig::default()
            };
            config.filter.pair_test = test;
            // A 4 m arena has a 0.8 m radio range: too short for the filter.
            config.filter.enabled = scale > 10.0;
            let mut arena = Arena::new(config, design()).unwrap();
            let projected = SetGeometry::new(arena.design(), PairTest::Projected, -10.0);
            for seed in 0..300 {
                arena.reset(seed);
                let sp = arena.setpoints();
                for i in 0..agents {
                    for j in i + 1..agents {
                        assert!(
                            !arena.sets().conflict(sp[i], sp[j]),
                            "seed {seed}: {i}, {j}"
                        );
                        assert!(!projected.conflict(sp[i], sp[j]), "seed {seed}: {i}, {j}");
                    }
                    assert!(arena.sets().level(&arena.states()[i], sp[i]) < 1e-20);
                    assert_eq!(arena.target_points()[i], sp[i]);
                }
                assert_eq!(arena.decision_step(), 0);
            }
            assert_eq!(
                arena.placement_fallbacks() > 0,
                scale < 10.0,
                "{agents} agents, {scale} m"
            );
        }
    }

    #[test]
    fn reset_is_deterministic_in_its_seed() {
        let mut a = Arena::new(TaskConfig::default(), design()).unwrap();
        let mut b = a.clone();
        a.reset(42);
        b.reset(42);
        assert_eq!(a.setpoints(), b.setpoints());
        assert_eq!(a.targets().positions(), b.targets().positions());
        b.reset(43);
        assert_ne!(a.setpoints(), b.setpoints());
    }

    /// A smaller side holds the next episode's setpoints and targets inside it (a curriculum's
    /// first level); a side without room for the target band is refused and changes nothing.
    #[test]
    fn a_new_side_holds_the_next_episodes() {
        let mut arena = Arena::new(TaskConfig::default(), design()).unwrap();
        let inside = |arena: &Arena, side: f64| {
            let side_m = side * arena.config().arena_scale_m;
            let points = arena.setpoints().iter().copied();
            let targets = arena
                .targets()
                .positions()
                .map(|t| arena.config().to_metres(t));
            points
                .chain(targets)
                .all(|p| p.iter().all(|&x| (-1e-9..=side_m + 1e-9).contains(&x)))
        };
        let escaped = (0..50).any(|seed| {
            arena.reset(seed);
            !inside(&arena, 0.6)
        });
        assert!(
            escaped,
            "the control: on the task's side some episode leaves 0.6"
        );
        let side = |arena_side| Extent {
            arena_side,
            target_band_top: None,
            target_band_floor: None,
        };
        arena.set_extent(side(0.6)).unwrap();
        assert!(
            (arena.config().arena_side - 1.0).abs() < 1e-12,
            "the episode in flight keeps its side"
        );
        for seed in 0..50 {
            arena.reset(seed);
            assert!(inside(&arena, 0.6), "seed {seed}");
        }
        assert!(matches!(
            arena.set_extent(side(0.3)),
            Err(TaskError::Config(_))
        ));
        assert!((arena.config().arena_side - 0.6).abs() < 1e-12);
    }

    /// The targets' separation over every decision step of an episode, in radio ranges: its
    /// least and its greatest.
    fn separations(arena: &mut Arena, seed: u64) -> (f64, f64) {
        let r = arena.config().radio_range;
        arena.reset(seed);
        let (mut least, mut greatest) = (f64::INFINITY, 0.0_f64);
        loop {
            let [t1, t2] = arena.targets().positions();
            let d = (t1 - t2).norm() / r;
            (least, greatest) = (least.min(d), greatest.max(d));
            if arena.end_decision_step().done {
                return (least, greatest);
            }
        }
    }

    fn band(top: Option<f64>, floor: Option<f64>) -> Extent {
        Extent {
            arena_side: 1.0,
            target_band_top: top,
            target_band_floor: floor,
        }
    }

    /// A lower band top holds the next episodes' targets closer together, at every decision
    /// step; a top outside `(2, N + 1]` is refused and changes nothing.
    #[test]
    fn a_lower_band_top_holds_the_targets_closer() {
        let mut arena = Arena::new(TaskConfig::default(), design()).unwrap();
        let task = (0..20)
            .map(|seed| separations(&mut arena, seed).1)
            .fold(0.0, f64::max);
        assert!(
            task > 3.0,
            "the control: the task's targets stand {task} r apart"
        );
        for bad in [2.0, 4.5, f64::NAN] {
            assert!(arena.set_extent(band(Some(bad), None)).is_err(), "{bad}");
        }
        arena.set_extent(band(Some(2.5), None)).unwrap();
        for seed in 0..20 {
            let (_, widest) = separations(&mut arena, seed);
            assert!(widest <= 2.5 + 1e-9, "seed {seed}: {widest} r");
        }
        assert_eq!(arena.config().target_band_top, Some(2.5));
    }

    /// A raised band floor keeps the next episodes' targets apart at every decision step, within
    /// a lowered top too; a floor outside `[2, top)` is refused and changes nothing.
    #[test]
    fn a_raised_band_floor_holds_the_targets_apart() {
        let mut arena = Arena::new(TaskConfig::default(), design()).unwrap();
        let task = (0..20)
            .map(|seed| separations(&mut arena, seed).0)
            .fold(f64::INFINITY, f64::min);
        assert!(
            task < 2.5,
            "the control: the task's targets come within {task} r"
        );
        for (top, bad) in [(None, 1.5), (None, 4.0), (Some(3.0), 3.0), (None, f64::NAN)] {
            assert!(arena.set_extent(band(top, Some(bad))).is_err(), "{bad}");
        }
        arena.set_extent(band(Some(3.5), Some(2.75))).unwrap();
        for seed in 0..20 {
            let (closest, widest) = separations(&mut arena, seed);
            assert!(closest > 2.75 - 1e-9, "seed {seed}: {closest} r");
            assert!(widest <= 3.5 + 1e-9, "seed {seed}: {widest} r");
        }
        assert_eq!(arena.config().target_band_floor, Some(2.75));
    }

    #[test]
    fn an_episode_ends_after_its_steps_and_hovering_uavs_stay_put() {
        let config = TaskConfig {
            episode_steps: 3,
            ..TaskConfig::default()
        };
        let mut arena = Arena::new(config, design()).unwrap();
        assert_eq!(arena.integration_steps(), 120);
        let start = arena.agent_positions().to_vec();
        for step in 1..=3 {
            for _ in 0..arena.integration_steps() {
                arena.integrate();
            }
            let end = arena.end_decision_step();
            assert_eq!(end.done, step == 3);
        }
        for (p, q) in arena.agent_positions().iter().zip(&start) {
            assert!((p - q).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_setups_are_refused() {
        let bad_step = TaskConfig {
            decision_step_s: 6.01,
            ..TaskConfig::default()
        };
        assert!(matches!(
            Arena::new(bad_step, design()),
            Err(TaskError::DecisionStep { .. })
        ));
        let short_radio = TaskConfig {
            radio_range: 0.1,
            ..TaskConfig::default()
        };
        assert!(matches!(
            Arena::new(short_radio.clone(), design()),
            Err(TaskError::Assumption1(_))
        ));
        let mut unfiltered = short_radio;
        unfiltered.filter.enabled = false;
        assert!(Arena::new(unfiltered, design()).is_ok());
        let invalid = TaskConfig {
            agents: 0,
            ..TaskConfig::default()
        };
        assert!(matches!(
            Arena::new(invalid, design()),
            Err(TaskError::Config(_))
        ));
    }
}
