//! The nonlinear quadrotor under safe tracking (issue "Foundation", must show: nonlinear model).

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use nalgebra::Vector2;
use swarmbridge_safety::tracking::{Flight, fly_to, tracking_summary};
use swarmbridge_safety::{PairTest, SetGeometry};
use swarmbridge_uav::{Design, ModelConfig};

fn default_model() -> (Design, SetGeometry) {
    let design = Design::new(ModelConfig::default()).unwrap();
    let sets = SetGeometry::new(&design, PairTest::Projected, 0.0);
    (design, sets)
}

/// From hover, safe-tracking steps toward a target point 5 m away, over 72 headings: the state never
/// leaves E_c of the setpoint in force at any integration step, and every flight arrives.
#[test]
fn five_metre_flights_never_leave_the_outer_set() {
    let (design, sets) = default_model();
    let summary = tracking_summary(&design, &sets, 5.0, 72);
    println!(
        "5 m over {} headings: worst V/c = {:.4}, step interval = {:.3} s, mean speed = {:.3} m/s, \
         slowest arrival = {:.2} s",
        summary.headings,
        summary.worst_level,
        summary.mean_step_interval_s,
        summary.mean_speed_m_s,
        summary.max_arrival_time_s
    );
    assert!(summary.all_arrived);
    assert!(
        summary.worst_level <= 1.0,
        "left E_c: V/c = {}",
        summary.worst_level
    );
    // DESIGN §4: one step about every 0.85 s.
    assert!(
        (0.6..1.1).contains(&summary.mean_step_interval_s),
        "{}",
        summary.mean_step_interval_s
    );
}

/// DESIGN §4: an unblocked UAV reaches a target point δ = 1.2 m away within one decision step (6 s).
#[test]
fn one_action_is_reached_within_a_decision_step() {
    let (design, sets) = default_model();
    for heading in [0.0f64, 0.7, 1.9, 3.3] {
        let target = Vector2::new(heading.cos(), heading.sin()) * 1.2;
        let start = sets.setpoint_state(Vector2::zeros());
        let report = fly_to(&design, &sets, &start, Vector2::zeros(), target, 6.0);
        assert!(report.arrived, "heading {heading}: {report:?}");
        assert!(report.worst_level <= 1.0);
    }
}

/// Back-to-back moves: a new target point every 2.5 s, while the UAV is still flying.
#[test]
fn retargeting_in_flight_stays_in_the_outer_set() {
    let (design, sets) = default_model();
    let mut flight = Flight::new(
        &design,
        &sets,
        sets.setpoint_state(Vector2::zeros()),
        Vector2::zeros(),
    );
    for target in [(3.0, 0.0), (3.0, 3.0), (-2.0, 1.0), (0.0, 0.0)] {
        let target = Vector2::new(target.0, target.1);
        for _ in 0..50 {
            flight.advance(target);
        }
    }
    assert!(flight.worst_level <= 1.0, "{}", flight.worst_level);
}
