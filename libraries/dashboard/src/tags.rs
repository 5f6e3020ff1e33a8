//! The metric names every process logs under. One list, so that the world, the agents and the
//! learner write the same tag for the same quantity and TensorBoard and the report group them; the
//! `section/name` form is what TensorBoard uses to group scalars into panels.

/// Team return of one episode.
pub const EPISODE_RETURN: &str = "episode/return";
/// Percentage of an episode's decision steps with a path between the two targets.
pub const EPISODE_COVERAGE: &str = "episode/coverage";
/// (agent, decision step) pairs of an episode in which the safety filter blocked an update.
pub const EPISODE_INTERVENTIONS: &str = "episode/interventions";
/// Audit incidences of an episode (0 while the safety filter works).
pub const EPISODE_SAFETY_VIOLATIONS: &str = "episode/safety_violations";
/// The arena's side of one of the policy's own episodes, in a training with a curriculum (its
/// level; `learning.curriculum`).
pub const EPISODE_ARENA_SIDE: &str = "episode/arena_side";
/// The top of the T1–T2 band, in radio ranges, of one of the policy's own episodes, in a
/// training with a curriculum (its level; `learning.curriculum`).
pub const EPISODE_TARGET_BAND_TOP: &str = "episode/target_band_top";
/// [`EPISODE_RETURN`] of a demonstration episode (flown by the demonstrator,
/// `learning.demonstration_episodes`), kept apart so that `episode/*` is the policy's own.
pub const DEMONSTRATION_RETURN: &str = "demonstration/return";
/// [`EPISODE_COVERAGE`] of a demonstration episode.
pub const DEMONSTRATION_COVERAGE: &str = "demonstration/coverage";
/// [`EPISODE_INTERVENTIONS`] of a demonstration episode.
pub const DEMONSTRATION_INTERVENTIONS: &str = "demonstration/interventions";
/// [`EPISODE_SAFETY_VIOLATIONS`] of a demonstration episode.
pub const DEMONSTRATION_SAFETY_VIOLATIONS: &str = "demonstration/safety_violations";
/// Learner loss of one gradient step.
pub const TRAIN_LOSS: &str = "train/loss";
/// Temporal-difference error of one training batch.
pub const TRAIN_TD_ERROR: &str = "train/td_error";
/// Exploration rate of the ε-greedy policy.
pub const TRAIN_EPSILON: &str = "train/epsilon";
/// Adam's learning rate (constant unless `learning.learning_rate_end` is given).
pub const TRAIN_LEARNING_RATE: &str = "train/learning_rate";
/// Environment steps per second through the whole system.
pub const ENV_STEPS_PER_S: &str = "train/env_steps_per_s";
/// Gradient steps the learner has taken.
pub const GRADIENT_STEPS: &str = "train/gradient_steps";
/// Version of the network weights last published or loaded.
pub const WEIGHTS_VERSION: &str = "weights/version";
/// Newest weights version the agents acted with, as their transitions report it: the proof that
/// pushed weights reach the agents.
pub const WEIGHTS_ACTING: &str = "weights/acting_version";
/// Transitions an agent has sent to the learner.
pub const TRANSITIONS_SENT: &str = "transitions/sent";
/// Transitions the learner has received.
pub const TRANSITIONS_RECEIVED: &str = "transitions/received";
/// Transitions dropped on the way (a full queue or a bad message).
pub const TRANSITIONS_DROPPED: &str = "transitions/dropped";
/// Received transitions whose action was a demonstrator's (`learning.demonstration_episodes`).
pub const TRANSITIONS_DEMONSTRATED: &str = "transitions/demonstrated";

/// Every tag, for code that checks or lists them.
pub const ALL: [&str; 22] = [
    EPISODE_RETURN,
    EPISODE_COVERAGE,
    EPISODE_INTERVENTIONS,
    EPISODE_SAFETY_VIOLATIONS,
    EPISODE_ARENA_SIDE,
    EPISODE_TARGET_BAND_TOP,
    DEMONSTRATION_RETURN,
    DEMONSTRATION_COVERAGE,
    DEMONSTRATION_INTERVENTIONS,
    DEMONSTRATION_SAFETY_VIOLATIONS,
    TRAIN_LOSS,
    TRAIN_TD_ERROR,
    TRAIN_EPSILON,
    TRAIN_LEARNING_RATE,
    ENV_STEPS_PER_S,
    GRADIENT_STEPS,
    WEIGHTS_VERSION,
    WEIGHTS_ACTING,
    TRANSITIONS_SENT,
    TRANSITIONS_RECEIVED,
    TRANSITIONS_DROPPED,
    TRANSITIONS_DEMONSTRATED,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_are_distinct_and_grouped() {
        let mut sorted = ALL.to_vec();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), ALL.len());
        for tag in ALL {
            let (section, name) = tag.split_once('/').expect("section/name");
            assert!(
                !section.is_empty() && !name.is_empty() && !name.contains('/'),
                "{tag}"
            );
        }
    }
}
