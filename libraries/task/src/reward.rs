//! The team reward (DESIGN §3) and the per-agent shaping of approach-b.

use nalgebra::Vector2;
use serde::Serialize;

use crate::config::{FilterConfig, TARGETS};
use crate::radio::RadioGraph;

/// The shared reward of one decision step and what it was made of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TeamReward {
    /// `R`: the path bonus if T1 and T2 are connected, else `|C_max|/|V| − P_cent`.
    pub reward: f64,
    /// Whether a T1–T2 path exists.
    pub bridged: bool,
    /// `|C_max|`, entities in the largest connected component.
    pub largest_component: usize,
    /// `P_cent`: distance from the agents' centroid to the targets' midpoint, normalized.
    pub centroid_distance: f64,
}

/// The team reward for entities at `entities` (agents, then T1, T2; normalized) whose radio
/// graph is `graph`.
pub fn team_reward(graph: &RadioGraph, entities: &[Vector2<f64>], path_bonus: f64) -> TeamReward {
    let agents = entities.len().saturating_sub(TARGETS);
    let (agent_positions, targets) = entities.split_at(agents);
    let centroid = agent_positions.iter().sum::<Vector2<f64>>() / agents.max(1) as f64;
    let midpoint = targets.iter().sum::<Vector2<f64>>() / TARGETS as f64;
    let centroid_distance = (centroid - midpoint).norm();
    let bridged = graph.bridged(agents);
    let largest_component = graph.largest_component();
    let reward = if bridged {
        path_bonus
    } else {
        largest_component as f64 / entities.len() as f64 - centroid_distance
    };
    TeamReward {
        reward,
        bridged,
        largest_component,
        centroid_distance,
    }
}

/// An agent's reward: the team reward plus the trigger penalty if its attempt triggered the filter
/// in this decision step (approach-b; the penalty is 0 otherwise).
pub fn agent_reward(team_reward: f64, triggered: bool, filter: &FilterConfig) -> f64 {
    if triggered {
        team_reward + filter.trigger_penalty
    } else {
        team_reward
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reward(entities: &[Vector2<f64>]) -> TeamReward {
        team_reward(&RadioGraph::new(entities, 0.2), entities, 100.0)
    }

    #[test]
    fn a_bridge_earns_the_bonus() {
        let e: Vec<_> = [0.25, 0.4, 0.55, 0.1, 0.7]
            .iter()
            .map(|&x| Vector2::new(x, 0.5))
            .collect();
        let r = reward(&e);
        assert!(r.bridged);
        assert!((r.reward - 100.0).abs() < 1e-12);
        assert_eq!(r.largest_component, 5);
    }

    #[test]
    fn without_a_bridge_component_share_minus_centroid_distance() {
        // Agents at (0.1, 0.1), (0.2, 0.1) [joined], (0.9, 0.9); T1 (0.1, 0.9), T2 (0.9, 0.1).
        let e = [
            Vector2::new(0.1, 0.1),
            Vector2::new(0.2, 0.1),
            Vector2::new(0.9, 0.9),
            Vector2::new(0.1, 0.9),
            Vector2::new(0.9, 0.1),
        ];
        let r = reward(&e);
        assert!(!r.bridged);
        assert_eq!(r.largest_component, 2);
        let centroid = Vector2::new(1.2 / 3.0, 1.1 / 3.0);
        let p_cent: f64 = (centroid - Vector2::new(0.5, 0.5)).norm();
        assert!((r.centroid_distance - p_cent).abs() < 1e-12);
        assert!((r.reward - (2.0 / 5.0 - p_cent)).abs() < 1e-12);
    }

    #[test]
    fn the_penalty_applies_only_to_triggering_agents() {
        let filter = FilterConfig {
            trigger_penalty: -10.0,
            ..FilterConfig::default()
        };
        assert!((agent_reward(1.5, true, &filter) - -8.5).abs() < 1e-12);
        assert!((agent_reward(1.5, false, &filter) - 1.5).abs() < 1e-12);
        assert!((agent_reward(1.5, true, &FilterConfig::default()) - 1.5).abs() < 1e-12);
    }
}
