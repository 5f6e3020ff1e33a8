//! Policies that choose an agent's action at a decision step, from what that agent knows.
//!
//! Two non-learned references live here: a seeded uniform [`RandomPolicy`] and the
//! [`SlotHeuristic`] of DESIGN §7. Learned policies implement the same trait elsewhere.

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::action::{ACTIONS, Action};
use crate::observation::LocalGraph;

/// What an agent decides from: its identity, its committed setpoint, the sensed targets and its
/// observation. All positions normalized.
#[derive(Debug, Clone, Copy)]
pub struct DecisionInput<'a> {
    /// Its id, in `0..agents`.
    pub agent: usize,
    /// `N`.
    pub agents: usize,
    /// Its committed setpoint (the target point is `setpoint + δ·a`).
    pub setpoint: Vector2<f64>,
    /// Action step `δ`.
    pub action_delta: f64,
    /// Sensed target positions `[T1, T2]`.
    pub targets: [Vector2<f64>; 2],
    /// Its one-hop graph.
    pub observation: &'a LocalGraph,
}

/// Chooses an action at each decision step.
pub trait Policy {
    /// The action for this decision step.
    fn act(&mut self, input: &DecisionInput<'_>) -> Action;
}

/// Uniform over the 9 actions, from its own ChaCha8 stream.
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    /// Agent `agent`'s random policy for a run seeded `seed`: agents draw from distinct streams of
    /// one seed, so a run is reproducible from its seed alone.
    pub fn new(seed: u64, agent: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(agent as u64);
        Self { rng }
    }

    /// One random policy per agent of an `agents`-agent team, for a run seeded `seed`.
    pub fn team(seed: u64, agents: usize) -> Vec<Self> {
        (0..agents).map(|agent| Self::new(seed, agent)).collect()
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _input: &DecisionInput<'_>) -> Action {
        Action::from_index(self.rng.random_range(0..ACTIONS)).unwrap_or(Action::STAY)
    }
}

/// Agent `k` of `N` heads for its slot, the point `(k + 1)/(N + 1)` of the way from T1 to T2,
/// by choosing the action whose target point is nearest the slot (ties: lowest action index).
#[derive(Debug, Clone, Copy, Default)]
pub struct SlotHeuristic;

impl SlotHeuristic {
    /// Agent `agent`'s slot among `agents` between the targets.
    pub fn slot(agent: usize, agents: usize, targets: [Vector2<f64>; 2]) -> Vector2<f64> {
        let fraction = (agent + 1) as f64 / (agents + 1) as f64;
        targets[0] + (targets[1] - targets[0]) * fraction
    }
}

impl Policy for SlotHeuristic {
    fn act(&mut self, input: &DecisionInput<'_>) -> Action {
        let slot = Self::slot(input.agent, input.agents, input.targets);
        nearest_action(input.setpoint, input.action_delta, slot)
    }
}

/// The action whose target point `setpoint + δ·a` is nearest `point` (ties: lowest index).
pub fn nearest_action(setpoint: Vector2<f64>, delta: f64, point: Vector2<f64>) -> Action {
    let miss = |a: &Action| (a.target_point(setpoint, delta) - point).norm();
    Action::all()
        .min_by(|a, b| miss(a).total_cmp(&miss(b)))
        .unwrap_or(Action::STAY)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TaskConfig;
    use crate::observation::ObservationLayout;

    fn decide(policy: &mut impl Policy, agent: usize, setpoint: Vector2<f64>) -> Action {
        let graph = ObservationLayout::new(&TaskConfig::default()).empty();
        policy.act(&DecisionInput {
            agent,
            agents: 3,
            setpoint,
            action_delta: 0.06,
            targets: [Vector2::new(0.2, 0.5), Vector2::new(0.8, 0.5)],
            observation: &graph,
        })
    }

    #[test]
    fn slots_split_the_segment_evenly() {
        let t = [Vector2::new(0.2, 0.5), Vector2::new(0.8, 0.5)];
        for (k, x) in [(0, 0.35), (1, 0.5), (2, 0.65)] {
            assert!((SlotHeuristic::slot(k, 3, t) - Vector2::new(x, 0.5)).norm() < 1e-12);
        }
    }

    #[test]
    fn slot_heuristic_heads_for_its_slot_and_stays_there() {
        let mut h = SlotHeuristic;
        // Agent 0's slot is (0.35, 0.5): from far below-left, move up-right.
        assert_eq!(
            decide(&mut h, 0, Vector2::new(0.0, 0.0)),
            Action::from_axes(1, 1).unwrap()
        );
        // From straight above, move down only.
        assert_eq!(
            decide(&mut h, 0, Vector2::new(0.35, 0.9)),
            Action::from_axes(0, -1).unwrap()
        );
        assert_eq!(decide(&mut h, 1, Vector2::new(0.5, 0.5)), Action::STAY);
        // Within δ/2 of the slot, staying is nearest.
        assert_eq!(decide(&mut h, 2, Vector2::new(0.67, 0.48)), Action::STAY);
    }

    #[test]
    fn random_policy_is_seeded_and_covers_every_action() {
        let draw = |seed, agent| {
            let mut p = RandomPolicy::new(seed, agent);
            (0..900)
                .map(|_| decide(&mut p, agent, Vector2::zeros()).index())
                .collect::<Vec<_>>()
        };
        let a = draw(1, 0);
        assert_eq!(a, draw(1, 0));
        assert_ne!(a, draw(1, 1));
        assert_ne!(a, draw(2, 0));
        for action in 0..ACTIONS {
            let count = a.iter().filter(|&&x| x == action).count();
            assert!((60..140).contains(&count), "action {action}: {count}");
        }
    }
}
