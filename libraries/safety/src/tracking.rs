//! Safe tracking of a target point by setpoint steps, for one UAV on its own (no neighbours).

use nalgebra::Vector2;
use serde::Serialize;
use swarmbridge_uav::Design;
use swarmbridge_uav::state::{State, horizontal};

use crate::sets::SetGeometry;

/// Setpoints closer than this to the target point count as at it, m. The step clamps to the target
/// exactly, so this only absorbs rounding in callers that compute targets themselves.
const AT_TARGET_M: f64 = 1e-9;

/// Whether `setpoint` has reached the target point `target`: nothing is left to track.
pub fn at_target(setpoint: Vector2<f64>, target: Vector2<f64>) -> bool {
    (target - setpoint).norm() <= AT_TARGET_M
}

/// Whether the safe-tracking law steps now: the setpoint is not yet at `target` and the state is
/// inside `E_s` of the setpoint. This is also the world's test of when to wake an agent that
/// tracks: the agent would find a step to propose.
pub fn steps_now(
    sets: &SetGeometry,
    x: &State,
    setpoint: Vector2<f64>,
    target: Vector2<f64>,
) -> bool {
    !at_target(setpoint, target) && sets.in_inner(x, setpoint)
}

/// The setpoint the safe-tracking law proposes now, if any: a step toward `target` when
/// [`steps_now`].
pub fn propose(
    sets: &SetGeometry,
    x: &State,
    setpoint: Vector2<f64>,
    target: Vector2<f64>,
) -> Option<Vector2<f64>> {
    steps_now(sets, x, setpoint, target).then(|| sets.step_toward(setpoint, target))
}

/// What a flight to one target point looked like.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackReport {
    /// The setpoint reached the target and the state settled inside its `E_s`.
    pub arrived: bool,
    /// Time until then, s (the time limit if it never arrived).
    pub arrival_time_s: f64,
    /// Setpoint steps taken.
    pub setpoint_steps: usize,
    /// Mean time between consecutive setpoint steps, s.
    pub mean_step_interval_s: f64,
    /// Largest `V/c` relative to the setpoint in force, over every integration step.
    pub worst_level: f64,
    /// Straight-line distance over arrival time, m/s.
    pub mean_speed_m_s: f64,
}

/// One UAV flying under the safe-tracking law: the nonlinear closed loop, its setpoint and the
/// record [`fly_to`] reports from. A flight can be retargeted and continued at any integration step.
#[derive(Debug, Clone)]
pub struct Flight<'a> {
    design: &'a Design,
    sets: &'a SetGeometry,
    /// The UAV's state.
    pub state: State,
    /// The setpoint in force, m.
    pub setpoint: Vector2<f64>,
    /// Simulated time, s.
    pub time_s: f64,
    /// Largest `V/c` relative to the setpoint in force so far.
    pub worst_level: f64,
    step_times: Vec<f64>,
}

impl<'a> Flight<'a> {
    /// A flight from state `x0` with setpoint `setpoint`.
    pub fn new(
        design: &'a Design,
        sets: &'a SetGeometry,
        x0: State,
        setpoint: Vector2<f64>,
    ) -> Self {
        let worst_level = sets.level(&x0, setpoint);
        Self {
            design,
            sets,
            state: x0,
            setpoint,
            time_s: 0.0,
            worst_level,
            step_times: Vec::new(),
        }
    }

    /// One integration step toward `target`: a setpoint step first if the law proposes one.
    pub fn advance(&mut self, target: Vector2<f64>) {
        if let Some(next) = propose(self.sets, &self.state, self.setpoint, target) {
            self.setpoint = next;
            self.step_times.push(self.time_s);
            self.worst_level = self.worst_level.max(self.sets.level(&self.state, next));
        }
        self.state = self
            .design
            .rk4_step(&self.state, &self.sets.setpoint_state(self.setpoint));
        self.time_s += self.design.dt();
        self.worst_level = self
            .worst_level
            .max(self.sets.level(&self.state, self.setpoint));
    }

    /// The setpoint is at `target` and the state has settled inside its `E_s`.
    pub fn arrived(&self, target: Vector2<f64>) -> bool {
        at_target(self.setpoint, target) && self.sets.in_inner(&self.state, self.setpoint)
    }

    /// Mean time between consecutive setpoint steps so far, s.
    pub fn mean_step_interval_s(&self) -> f64 {
        match self.step_times.as_slice() {
            [first, .., last] => (last - first) / (self.step_times.len() - 1) as f64,
            _ => 0.0,
        }
    }
}

/// Flies the nonlinear model from `x0` (setpoint `setpoint`) to `target` with the safe-tracking law,
/// for at most `max_time_s`, and reports the worst `V/c` seen after every integration step.
pub fn fly_to(
    design: &Design,
    sets: &SetGeometry,
    x0: &State,
    setpoint: Vector2<f64>,
    target: Vector2<f64>,
    max_time_s: f64,
) -> TrackReport {
    let distance = (target - horizontal(x0)).norm();
    let mut flight = Flight::new(design, sets, *x0, setpoint);
    let max_steps = (max_time_s / design.dt()).ceil() as usize;
    let mut arrived = false;
    for _ in 0..max_steps {
        flight.advance(target);
        if flight.arrived(target) {
            arrived = true;
            break;
        }
    }
    let t = flight.time_s;
    TrackReport {
        arrived,
        arrival_time_s: t,
        setpoint_steps: flight.step_times.len(),
        mean_step_interval_s: flight.mean_step_interval_s(),
        worst_level: flight.worst_level,
        mean_speed_m_s: if t > 0.0 { distance / t } else { 0.0 },
    }
}

/// [`fly_to`] from hover at the origin toward `distance_m` away at each of `headings` evenly spaced
/// directions: the summary `swarmbridge model` prints and the nonlinear test checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingSummary {
    /// Distance flown, m.
    pub distance_m: f64,
    /// Number of headings flown.
    pub headings: usize,
    /// Every flight arrived.
    pub all_arrived: bool,
    /// Largest `V/c` over all flights and integration steps (≤ 1: never left `E_c`).
    pub worst_level: f64,
    /// Mean time between setpoint steps over all flights, s.
    pub mean_step_interval_s: f64,
    /// Mean speed over all flights, m/s.
    pub mean_speed_m_s: f64,
    /// Longest arrival time, s.
    pub max_arrival_time_s: f64,
}

/// Flies the grid of headings and summarises it.
pub fn tracking_summary(
    design: &Design,
    sets: &SetGeometry,
    distance_m: f64,
    headings: usize,
) -> TrackingSummary {
    let start = sets.setpoint_state(Vector2::zeros());
    let reports: Vec<TrackReport> = (0..headings)
        .map(|k| {
            let angle = std::f64::consts::TAU * k as f64 / headings as f64;
            let target = Vector2::new(angle.cos(), angle.sin()) * distance_m;
            fly_to(
                design,
                sets,
                &start,
                Vector2::zeros(),
                target,
                60.0 + 20.0 * distance_m,
            )
        })
        .collect();
    let n = reports.len().max(1) as f64;
    TrackingSummary {
        distance_m,
        headings,
        all_arrived: reports.iter().all(|r| r.arrived),
        worst_level: reports.iter().map(|r| r.worst_level).fold(0.0, f64::max),
        mean_step_interval_s: reports.iter().map(|r| r.mean_step_interval_s).sum::<f64>() / n,
        mean_speed_m_s: reports.iter().map(|r| r.mean_speed_m_s).sum::<f64>() / n,
        max_arrival_time_s: reports.iter().map(|r| r.arrival_time_s).fold(0.0, f64::max),
    }
}
