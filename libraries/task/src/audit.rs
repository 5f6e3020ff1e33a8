//! The independent safety audit (DESIGN §3), run on UAV states and committed setpoints at an
//! integration step.
//!
//! It trusts nothing the filter decided: it always tests pairs with [`PairTest::Projected`]
//! (whatever test the filter ran), measures the UAVs' actual distances, and checks each state
//! against its own `E_c`. It reads plain slices, so a recorded episode can be re-audited.

use nalgebra::{Vector2, Vector3};
use serde::Serialize;
use swarmbridge_safety::{PairTest, SetGeometry};
use swarmbridge_uav::Design;
use swarmbridge_uav::state::{State, idx};

use crate::config::TaskConfig;

/// What the audit found at one integration step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AuditStep {
    /// Pairs whose committed setpoints' (projected, inflated) sets conflict.
    pub set_conflicts: usize,
    /// Pairs of UAVs closer than 2ρ (3-D distance between their centres).
    pub collisions: usize,
    /// UAVs whose state is outside their own `E_c` (`V/c > 1`).
    pub outside_outer: usize,
    /// Smallest distance between two UAVs, m (infinite with fewer than two).
    pub min_distance_m: f64,
    /// Largest `V/c` of any UAV.
    pub worst_level: f64,
}

impl AuditStep {
    /// Safety violations of any kind at this step.
    pub fn violations(&self) -> usize {
        self.set_conflicts + self.collisions + self.outside_outer
    }
}

/// Audit findings summed over integration steps: each count is of (integration step, pair) or
/// (integration step, UAV) incidences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AuditTotals {
    /// Integration steps audited.
    pub integration_steps: usize,
    /// Σ [`AuditStep::set_conflicts`].
    pub set_conflicts: usize,
    /// Σ [`AuditStep::collisions`].
    pub collisions: usize,
    /// Σ [`AuditStep::outside_outer`].
    pub outside_outer: usize,
    /// Smallest inter-UAV distance seen, m.
    pub min_distance_m: f64,
    /// Largest `V/c` seen.
    pub worst_level: f64,
}

impl Default for AuditTotals {
    fn default() -> Self {
        Self {
            integration_steps: 0,
            set_conflicts: 0,
            collisions: 0,
            outside_outer: 0,
            min_distance_m: f64::INFINITY,
            worst_level: 0.0,
        }
    }
}

impl AuditTotals {
    /// Safety violations of any kind.
    pub fn violations(&self) -> usize {
        self.set_conflicts + self.collisions + self.outside_outer
    }

    fn add(&mut self, step: &AuditStep) {
        self.integration_steps += 1;
        self.set_conflicts += step.set_conflicts;
        self.collisions += step.collisions;
        self.outside_outer += step.outside_outer;
        self.min_distance_m = self.min_distance_m.min(step.min_distance_m);
        self.worst_level = self.worst_level.max(step.worst_level);
    }
}

/// The audit, with its own projected set geometry and running totals.
#[derive(Debug, Clone)]
pub struct Auditor {
    sets: SetGeometry,
    totals: AuditTotals,
}

impl Auditor {
    /// An auditor for a design flying a task.
    pub fn new(design: &Design, config: &TaskConfig) -> Self {
        Self {
            sets: SetGeometry::new(design, PairTest::Projected, config.setpoint_z()),
            totals: AuditTotals::default(),
        }
    }

    /// Audits one integration step without recording it. `states[i]` flies toward `setpoints[i]`
    /// (m).
    pub fn check(&self, states: &[State], setpoints: &[Vector2<f64>]) -> AuditStep {
        let mut step = AuditStep {
            set_conflicts: 0,
            collisions: 0,
            outside_outer: 0,
            min_distance_m: f64::INFINITY,
            worst_level: 0.0,
        };
        let clearance = self.sets.clearance();
        for (i, (x, &sp)) in states.iter().zip(setpoints).enumerate() {
            let level = self.sets.level(x, sp);
            step.worst_level = step.worst_level.max(level);
            step.outside_outer += usize::from(level > 1.0);
            for (y, &other) in states.iter().zip(setpoints).skip(i + 1) {
                step.set_conflicts += usize::from(self.sets.conflict(sp, other));
                let distance = (position(x) - position(y)).norm();
                step.collisions += usize::from(distance < clearance);
                step.min_distance_m = step.min_distance_m.min(distance);
            }
        }
        step
    }

    /// Audits one integration step and adds it to the totals.
    pub fn observe(&mut self, states: &[State], setpoints: &[Vector2<f64>]) -> AuditStep {
        let step = self.check(states, setpoints);
        self.totals.add(&step);
        step
    }

    /// Totals since the last [`reset`](Self::reset).
    pub fn totals(&self) -> &AuditTotals {
        &self.totals
    }

    /// Clears the totals (at the start of an episode).
    pub fn reset(&mut self) {
        self.totals = AuditTotals::default();
    }
}

fn position(x: &State) -> Vector3<f64> {
    Vector3::new(x[idx::X], x[idx::Y], x[idx::Z])
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_uav::ModelConfig;

    fn auditor() -> (Auditor, SetGeometry) {
        let design = Design::new(ModelConfig::default()).unwrap();
        let config = TaskConfig::default();
        let sets = SetGeometry::new(&design, PairTest::Projected, config.setpoint_z());
        (Auditor::new(&design, &config), sets)
    }

    #[test]
    fn separated_hovering_uavs_pass() {
        let (mut audit, sets) = auditor();
        let sp = [
            Vector2::new(0.0, 0.0),
            Vector2::new(2.0, 0.0),
            Vector2::new(0.0, 2.0),
        ];
        let states: Vec<State> = sp.iter().map(|&p| sets.setpoint_state(p)).collect();
        let step = audit.observe(&states, &sp);
        assert_eq!(step.violations(), 0);
        assert!((step.min_distance_m - 2.0).abs() < 1e-12);
        assert_eq!(audit.totals().integration_steps, 1);
    }

    #[test]
    fn every_kind_of_violation_is_seen() {
        let (mut audit, sets) = auditor();
        // Setpoints 1 m apart conflict (D ≈ 1.3 m) though the UAVs hover 1 m apart.
        let sp = [Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)];
        let states: Vec<State> = sp.iter().map(|&p| sets.setpoint_state(p)).collect();
        let step = audit.observe(&states, &sp);
        assert_eq!(
            (step.set_conflicts, step.collisions, step.outside_outer),
            (1, 0, 0)
        );
        // Both UAVs at one point, one of them 3 m from its setpoint.
        let states = [sets.setpoint_state(Vector2::new(0.0, 0.0)); 2];
        let far = [Vector2::new(0.0, 0.0), Vector2::new(3.0, 0.0)];
        let step = audit.observe(&states, &far);
        assert_eq!(
            (step.set_conflicts, step.collisions, step.outside_outer),
            (0, 1, 1)
        );
        assert!(step.min_distance_m < 1e-12 && step.worst_level > 1.0);
        assert_eq!(audit.totals().violations(), 3);
        audit.reset();
        assert_eq!(audit.totals(), &AuditTotals::default());
    }
}
