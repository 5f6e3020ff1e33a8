//! Algorithm 1: commit a proposed setpoint only if its set is disjoint from every neighbour's.

use nalgebra::Vector2;

use crate::sets::SetGeometry;

/// What an agent knows a neighbour may occupy: its setpoint's set and, while that neighbour is
/// between a granted lock and its outcome, the set of the setpoint it proposed as well.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Claim {
    /// The neighbour's committed setpoint, m.
    pub setpoint: Vector2<f64>,
    /// A setpoint the neighbour proposed whose outcome is not yet known, m.
    pub pending: Option<Vector2<f64>>,
}

impl Claim {
    /// A neighbour with a committed setpoint and nothing pending.
    pub fn settled(setpoint: Vector2<f64>) -> Self {
        Self {
            setpoint,
            pending: None,
        }
    }

    /// Every setpoint whose set the neighbour may occupy.
    pub fn setpoints(&self) -> impl Iterator<Item = Vector2<f64>> + '_ {
        std::iter::once(self.setpoint).chain(self.pending)
    }
}

/// The outcome of Algorithm 1 for one proposal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision<I> {
    /// The proposed set is disjoint from every neighbour's: commit it.
    Commit,
    /// Keep the current setpoint; these neighbours' sets (all of them, for the `S_ij` edge feature)
    /// conflict with the proposal.
    Blocked(Vec<I>),
}

impl<I> Decision<I> {
    /// Whether the proposal may be committed.
    pub fn is_commit(&self) -> bool {
        matches!(self, Self::Commit)
    }
}

/// Checks a proposed setpoint against every neighbour's claim and returns the decision with every
/// neighbour that blocked it. Pure: the caller holds the neighbour locks that make the claims
/// current (Assumption 3).
pub fn decide<'a, I: Copy + 'a>(
    sets: &SetGeometry,
    proposed: Vector2<f64>,
    neighbours: impl IntoIterator<Item = (I, &'a Claim)>,
) -> Decision<I> {
    let blocked: Vec<I> = neighbours
        .into_iter()
        .filter(|(_, claim)| claim.setpoints().any(|sp| sets.conflict(proposed, sp)))
        .map(|(id, _)| id)
        .collect();
    if blocked.is_empty() {
        Decision::Commit
    } else {
        Decision::Blocked(blocked)
    }
}

/// Remembers why an agent was blocked, so it retries only when something that blocked it changed
/// or at the next decision step (DESIGN §5) rather than flooding its neighbours with lock requests
/// at every integration step.
#[derive(Debug, Clone, Default)]
pub struct RetryGate<I> {
    /// The neighbour claims seen at the blocked attempt, sorted by id; `None` when not blocked.
    blocked_on: Option<Vec<(I, Claim)>>,
}

impl<I: Copy + Ord> RetryGate<I> {
    /// A gate that allows the first attempt.
    pub fn new() -> Self {
        Self { blocked_on: None }
    }

    /// Records a blocked attempt against these neighbour claims.
    pub fn record_block(&mut self, neighbours: impl IntoIterator<Item = (I, Claim)>) {
        let mut seen: Vec<(I, Claim)> = neighbours.into_iter().collect();
        seen.sort_by_key(|(id, _)| *id);
        self.blocked_on = Some(seen);
    }

    /// Forgets the block: at a new decision step, after a commit, or when the target point moves.
    pub fn reset(&mut self) {
        self.blocked_on = None;
    }

    /// Whether an attempt may be made now: not blocked, or a neighbour, its claim, or the set of
    /// neighbours has changed since the block.
    pub fn may_attempt(&self, neighbours: impl IntoIterator<Item = (I, Claim)>) -> bool {
        let Some(seen) = &self.blocked_on else {
            return true;
        };
        let mut now: Vec<(I, Claim)> = neighbours.into_iter().collect();
        now.sort_by_key(|(id, _)| *id);
        now != *seen
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_uav::{Design, ModelConfig};

    use crate::PairTest;

    fn sets() -> SetGeometry {
        SetGeometry::new(
            &Design::new(ModelConfig::default()).unwrap(),
            PairTest::Projected,
            0.0,
        )
    }

    #[test]
    fn commits_when_every_neighbour_is_clear() {
        let s = sets();
        let far = [
            (1u16, Claim::settled(Vector2::new(3.0, 0.0))),
            (2, Claim::settled(Vector2::new(0.0, -3.0))),
        ];
        assert_eq!(
            decide(&s, Vector2::zeros(), far.iter().map(|(i, c)| (*i, c))),
            Decision::Commit
        );
        assert_eq!(decide::<u16>(&s, Vector2::zeros(), []), Decision::Commit);
    }

    #[test]
    fn reports_every_blocking_neighbour() {
        let s = sets();
        let claims = [
            (1u16, Claim::settled(Vector2::new(1.0, 0.0))),
            (2, Claim::settled(Vector2::new(5.0, 0.0))),
            (3, Claim::settled(Vector2::new(0.0, -0.8))),
        ];
        let d = decide(&s, Vector2::zeros(), claims.iter().map(|(i, c)| (*i, c)));
        assert_eq!(d, Decision::Blocked(vec![1, 3]));
    }

    #[test]
    fn a_pending_setpoint_blocks_like_a_committed_one() {
        let s = sets();
        let claim = Claim {
            setpoint: Vector2::new(5.0, 0.0),
            pending: Some(Vector2::new(1.0, 0.0)),
        };
        assert_eq!(
            decide(&s, Vector2::zeros(), [(7u16, &claim)]),
            Decision::Blocked(vec![7])
        );
    }

    #[test]
    fn retry_gate_waits_for_a_change() {
        let mut gate = RetryGate::<u16>::new();
        let a = Claim::settled(Vector2::new(1.0, 0.0));
        let b = Claim::settled(Vector2::new(1.5, 0.0));
        assert!(gate.may_attempt([(1, a)]));
        gate.record_block([(1, a), (2, b)]);
        assert!(
            !gate.may_attempt([(2, b), (1, a)]),
            "same neighbours, same claims, any order"
        );
        assert!(
            gate.may_attempt([(1, Claim::settled(Vector2::new(1.2, 0.0))), (2, b)]),
            "a setpoint moved"
        );
        assert!(gate.may_attempt([(1, a)]), "the neighbour set changed");
        gate.reset();
        assert!(gate.may_attempt([(1, a), (2, b)]));
    }
}
