//! The safety filter of swarmbridge (DESIGN.md §5), as pure functions over a [`swarmbridge_uav::Design`]:
//!
//! - [`SetGeometry`]: membership in `E_c ⊃ E_s` (P-norm), the corrected safe-tracking step, and the
//!   pairwise conflict test on the position projection inflated by the body radius (with the
//!   paper's full-state test selectable as [`PairTest::FullState`]);
//! - [`decide`]: Algorithm 1, returning the decision and every blocking neighbour;
//! - [`RetryGate`]: when a blocked agent may try again;
//! - [`tracking`]: one UAV flying to a target point under the safe-tracking law.
//!
//! No I/O and no async: agents drive these under the neighbour lock, the world audits with them.

// Tests compare exactly computed values (parsed literals, clamped steps) on purpose.
#![cfg_attr(test, allow(clippy::float_cmp))]

mod algorithm1;
mod sets;
pub mod tracking;

pub use algorithm1::{Claim, Decision, RetryGate, decide};
pub use sets::{PairTest, SetGeometry};
