//! The 9 discrete actions: one of {−1, 0, +1} on each horizontal axis.
//!
//! Index `i` encodes `(a_x, a_y) = (i / 3 − 1, i % 3 − 1)`, so index 4 is "stay", 0 is `(−1, −1)`
//! and 8 is `(+1, +1)`. The action moves the agent's target point, not the UAV:
//! `w = setpoint + δ·a` (normalized); the safety filter then walks the setpoint toward `w`.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// One of the 9 actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "usize", into = "usize")]
pub struct Action(u8);

/// Number of actions.
pub const ACTIONS: usize = 9;

/// An action index outside `0..9`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("action index {0} is not in 0..9")]
pub struct InvalidAction(pub usize);

impl Action {
    /// `(0, 0)`: keep the target point on the current setpoint.
    pub const STAY: Self = Self(4);

    /// Every action, in index order.
    pub fn all() -> impl Iterator<Item = Self> {
        (0..ACTIONS as u8).map(Self)
    }

    /// The action with this index.
    pub fn from_index(index: usize) -> Result<Self, InvalidAction> {
        if index < ACTIONS {
            Ok(Self(index as u8))
        } else {
            Err(InvalidAction(index))
        }
    }

    /// The action moving by `(a_x, a_y)`, each in {−1, 0, 1}.
    pub fn from_axes(a_x: i8, a_y: i8) -> Option<Self> {
        let ok = |a: i8| (-1..=1).contains(&a);
        (ok(a_x) && ok(a_y)).then(|| Self(((a_x + 1) * 3 + (a_y + 1)) as u8))
    }

    /// Index in `0..9`.
    pub fn index(self) -> usize {
        usize::from(self.0)
    }

    /// `(a_x, a_y)`, each in {−1, 0, 1}.
    pub fn axes(self) -> (i8, i8) {
        (self.0 as i8 / 3 - 1, self.0 as i8 % 3 - 1)
    }

    /// `a` as a vector.
    pub fn direction(self) -> Vector2<f64> {
        let (x, y) = self.axes();
        Vector2::new(f64::from(x), f64::from(y))
    }

    /// The target point `w = setpoint + δ·a`, in the units of `setpoint` and `delta`.
    pub fn target_point(self, setpoint: Vector2<f64>, delta: f64) -> Vector2<f64> {
        setpoint + self.direction() * delta
    }
}

impl TryFrom<usize> for Action {
    type Error = InvalidAction;
    fn try_from(index: usize) -> Result<Self, InvalidAction> {
        Self::from_index(index)
    }
}

impl From<Action> for usize {
    fn from(action: Action) -> Self {
        action.index()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_and_axes_round_trip() {
        let mut seen = Vec::new();
        for a in Action::all() {
            let (x, y) = a.axes();
            assert_eq!(Action::from_axes(x, y), Some(a));
            assert_eq!(Action::from_index(a.index()), Ok(a));
            seen.push((x, y));
        }
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), ACTIONS);
        assert_eq!(Action::STAY.axes(), (0, 0));
        assert_eq!(Action::from_index(0).map(Action::axes), Ok((-1, -1)));
        assert_eq!(Action::from_index(8).map(Action::axes), Ok((1, 1)));
        assert_eq!(Action::from_index(5).map(Action::axes), Ok((0, 1)));
        assert_eq!(Action::from_index(9), Err(InvalidAction(9)));
        assert_eq!(Action::from_axes(2, 0), None);
    }

    #[test]
    fn target_point_moves_by_delta_per_axis() {
        let sp = Vector2::new(0.5, 0.25);
        let a = Action::from_axes(1, -1).unwrap();
        let w = a.target_point(sp, 0.0625);
        assert!((w - Vector2::new(0.5625, 0.1875)).norm() < 1e-15);
        assert!((Action::STAY.target_point(sp, 0.06) - sp).norm() < 1e-15);
    }

    #[test]
    fn serializes_as_its_index() {
        let a = Action::from_index(7).unwrap();
        assert_eq!(toml::to_string(&Wrapper { a }).unwrap().trim(), "a = 7");
        assert!(toml::from_str::<Wrapper>("a = 9").is_err());
    }

    #[derive(Serialize, Deserialize)]
    struct Wrapper {
        a: Action,
    }
}
