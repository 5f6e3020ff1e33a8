//! Messages between the agents and the learner (keys in [`crate::keys`]).
//!
//! Agents send what they lived through, one [`Transition`] per (arena, decision step), batched per
//! flush; the learner sends [`Weights`] back, and tells the world its [`Pace`]; a world the pace
//! holds tells the learner its [`Progress`]. Transitions carry the observation as the flat padded
//! arrays of the task's observation layout, so the learner needs no knowledge of how they were
//! built, only their sizes (which it checks against its own layout).
//!
//! Nothing is dropped silently: every batch carries the agent's running count of transitions sent,
//! so the learner knows how many it never received (`sent − received`) even when whole batches are
//! lost.

use serde::{Deserialize, Serialize};

use crate::codec::{Invalid, MAX_MESSAGE_BYTES, Message, MessageKind, check_len};
use crate::lock::AgentId;
use crate::swarm::{ArenaId, MAX_AGENTS, MAX_ARENAS};

/// Most values in one observation array (node or edge features of every slot).
pub const MAX_OBSERVATION_VALUES: usize = 4096;

/// One agent's decision step in one arena, with the reward that followed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The arena.
    pub arena: ArenaId,
    /// Episode number within the arena.
    pub episode: u32,
    /// Decision step within the episode.
    pub decision_step: u32,
    /// Node features of the observation, row-major `[slot][feature]`.
    pub nodes: Vec<f32>,
    /// Edge features of the observation, row-major `[slot][feature]`.
    pub edges: Vec<f32>,
    /// Which slots hold an entity, bit `k` for slot `k`.
    pub mask: u64,
    /// The action taken, `0..9`.
    pub action: u8,
    /// The reward that followed (the team's, plus this agent's own filter penalty).
    pub reward: f32,
    /// This was the episode's last decision step (by its length or by truncation).
    pub last: bool,
    /// Weights version of the policy that acted (0: before the first weights arrived).
    pub weights_version: u64,
    /// The action was the demonstrator's, in a demonstration episode
    /// (`learning.demonstration_episodes`): the learner's large-margin loss ranks it first.
    pub demonstrated: bool,
}

/// Agent → learner: transitions since the last flush.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransitionBatch {
    /// The sending agent.
    pub agent: AgentId,
    /// Transitions this agent has sent so far, this batch included.
    pub sent_total: u64,
    /// The transitions.
    pub items: Vec<Transition>,
}

/// Learner → agents: a new version of the shared Q-network's weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Increases by one per push; agents ignore versions not newer than theirs.
    pub version: u64,
    /// Gradient steps behind these weights.
    pub gradient_steps: u64,
    /// Exploration rate agents act with from now on.
    pub epsilon: f64,
    /// The network's weights, in the Q-network crate's byte format.
    pub bytes: Vec<u8>,
}

/// Learner → world: the environment steps the world may have simulated, this session, before it
/// waits for the learner to catch up with its gradient-step ratio. A world that hears no pace
/// (or whose learner's liveliness is gone) waits for nobody.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pace {
    /// Decision steps summed over the arenas, counted from the world's start.
    pub env_steps: u64,
}

impl Message for Pace {
    const KIND: MessageKind = MessageKind::Pace;
    const MAX_BYTES: usize = 64;
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

/// World → learner, while the learner's [`Pace`] holds the world: the decision steps it has
/// simulated. Transitions lost on the way (Zenoh drops what it cannot send, and a learner frozen
/// beyond its transport lease hears nothing meanwhile) would otherwise leave the learner counting
/// fewer environment steps than the world ran, waiting for data the held world cannot send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Progress {
    /// Decision steps summed over the arenas, counted from the world's start (as in [`Pace`]).
    pub env_steps: u64,
}

impl Message for Progress {
    const KIND: MessageKind = MessageKind::Progress;
    const MAX_BYTES: usize = 64;
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

/// Most transitions in one batch: one per arena, a few flushes' worth.
pub const MAX_TRANSITIONS: usize = 4 * MAX_ARENAS;

impl Message for TransitionBatch {
    const KIND: MessageKind = MessageKind::Transition;
    const MAX_BYTES: usize = MAX_MESSAGE_BYTES;
    fn validate(&self) -> Result<(), Invalid> {
        if usize::from(self.agent) >= MAX_AGENTS {
            return Err(Invalid::new(
                "agent",
                format!("{} ≥ {MAX_AGENTS}", self.agent),
            ));
        }
        check_len("items", self.items.len(), MAX_TRANSITIONS)?;
        if (self.sent_total as u128) < self.items.len() as u128 {
            return Err(Invalid::new("sent_total", "fewer than this batch holds"));
        }
        for t in &self.items {
            if usize::from(t.arena) >= MAX_ARENAS {
                return Err(Invalid::new("arena", format!("{} ≥ {MAX_ARENAS}", t.arena)));
            }
            check_len("nodes", t.nodes.len(), MAX_OBSERVATION_VALUES)?;
            check_len("edges", t.edges.len(), MAX_OBSERVATION_VALUES)?;
            if !t.nodes.iter().chain(&t.edges).all(|v| v.is_finite()) || !t.reward.is_finite() {
                return Err(Invalid::new("transition", "a value is not finite"));
            }
            if t.action >= 9 {
                return Err(Invalid::new("action", format!("{} ≥ 9", t.action)));
            }
        }
        Ok(())
    }
}

impl Message for Weights {
    const KIND: MessageKind = MessageKind::Weights;
    const MAX_BYTES: usize = MAX_MESSAGE_BYTES;
    fn validate(&self) -> Result<(), Invalid> {
        if !(0.0..=1.0).contains(&self.epsilon) {
            return Err(Invalid::new(
                "epsilon",
                format!("{} not in [0, 1]", self.epsilon),
            ));
        }
        if self.bytes.is_empty() {
            return Err(Invalid::new("bytes", "empty"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode};

    fn transition() -> Transition {
        Transition {
            arena: 2,
            episode: 1,
            decision_step: 7,
            nodes: vec![0.5; 55],
            edges: vec![0.1; 20],
            mask: 0b111,
            action: 4,
            reward: -0.25,
            last: false,
            weights_version: 3,
            demonstrated: true,
        }
    }

    #[test]
    fn transitions_and_weights_round_trip() {
        let b = TransitionBatch {
            agent: 1,
            sent_total: 10,
            items: vec![transition(), transition()],
        };
        assert_eq!(decode::<TransitionBatch>(&encode(&b).unwrap()).unwrap(), b);
        let w = Weights {
            version: 4,
            gradient_steps: 400,
            epsilon: 0.3,
            bytes: vec![1, 2, 3],
        };
        assert_eq!(decode::<Weights>(&encode(&w).unwrap()).unwrap(), w);
        let pace = Pace { env_steps: 12_345 };
        assert_eq!(decode::<Pace>(&encode(&pace).unwrap()).unwrap(), pace);
        let progress = Progress { env_steps: 54_321 };
        assert_eq!(
            decode::<Progress>(&encode(&progress).unwrap()).unwrap(),
            progress
        );
        assert!(
            decode::<Pace>(&encode(&progress).unwrap()).is_err(),
            "kinds differ"
        );
    }

    #[test]
    fn bad_transitions_are_refused() {
        let mut t = transition();
        t.reward = f32::NAN;
        let batch = |t| TransitionBatch {
            agent: 0,
            sent_total: 1,
            items: vec![t],
        };
        assert!(encode(&batch(t)).is_err());
        let mut t = transition();
        t.action = 9;
        assert!(encode(&batch(t)).is_err());
        let short = TransitionBatch {
            agent: 0,
            sent_total: 0,
            items: vec![transition()],
        };
        assert!(encode(&short).is_err());
    }
}
