//! A frame resolved into what is drawn, in metres, on the plane of flight (the altitude is fixed).
//!
//! Coordinates are the recording's `x`, `y` (metres; the targets' normalized units scaled by
//! `task.arena_scale_m`), drawn `x` to the right and `y` up. The one drawing of a UAV's invariant
//! set is the exact outline of the position projection of `E_c` around its setpoint, Minkowski-
//! inflated by the body radius ρ: the set whose overlap the filter's pairwise test rules out
//! (DESIGN §5). It is an ellipse grown by ρ along its normals, a circle only when the projection
//! is one.

use nalgebra::Vector2;
use swarmbridge_sim::recording::{Frame, Header, RecordEvery, StepEnd};
use swarmbridge_task::radio::{RadioGraph, t1, t2};
use swarmbridge_uav::state::idx;
use swarmbridge_uav::{Design, DesignError, ProjectionEllipse};

/// Points on the outline of one UAV's inflated set.
pub const OUTLINE_POINTS: usize = 48;

/// What a recording's header fixes for drawing its frames.
#[derive(Debug, Clone)]
pub struct View {
    /// The experiment's name.
    pub experiment: String,
    /// UAVs per arena.
    pub agents: usize,
    /// Metres per normalized unit (the task's `arena_scale_m`).
    pub arena_m: f64,
    /// Side of the arena, m: the border drawn.
    pub side_m: f64,
    /// Radio range, m.
    pub radio_range_m: f64,
    /// Body radius ρ, m.
    pub body_radius_m: f64,
    /// The position projection of `E_c`, not inflated.
    pub ellipse: ProjectionEllipse,
    /// Simulated length of a full episode, s.
    pub episode_s: f64,
    /// Simulated time between two frames, s.
    pub frame_s: f64,
    /// The recording's frame rate.
    pub every: RecordEvery,
}

impl View {
    /// The view of a recording with this header (its UAV model is designed again).
    pub fn new(header: &Header) -> Result<Self, DesignError> {
        let design = Design::new(header.model.clone())?;
        let task = &header.experiment.task;
        let decision_s = header.integration_steps as f64 * header.dt_s;
        Ok(Self {
            experiment: header.experiment.name.clone(),
            agents: task.agents,
            arena_m: task.arena_scale_m,
            side_m: task.arena_side_m(),
            radio_range_m: task.radio_range_m(),
            body_radius_m: design.body_radius(),
            ellipse: design.projection_ellipse(),
            episode_s: (task.episode_steps * header.integration_steps) as f64 * header.dt_s,
            frame_s: match header.every {
                RecordEvery::Decision => decision_s,
                RecordEvery::Integration => header.dt_s,
            },
            every: header.every,
        })
    }

    /// A frame's simulated time on its arena's clock, s: the arena's episodes one after another,
    /// each given a full episode's length (so a truncated one leaves a gap), from 0.
    pub fn time_s(&self, frame: &Frame) -> f64 {
        f64::from(frame.episode) * self.episode_s + frame.t_s
    }

    /// The outline of the inflated position projection of `E_c` around `setpoint`, counter-
    /// clockwise, [`OUTLINE_POINTS`] points: `x_sp + A·(a cos θ, b sin θ) + ρ·n(θ)`, `n` the
    /// ellipse's outward unit normal.
    pub fn outline(&self, setpoint: Vector2<f64>) -> Vec<Vector2<f64>> {
        let [a, b] = self.ellipse.semi_axes;
        (0..OUTLINE_POINTS)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / OUTLINE_POINTS as f64;
                let (sin, cos) = t.sin_cos();
                let normal = Vector2::new(cos * b, sin * a).normalize();
                let local = Vector2::new(a * cos, b * sin) + normal * self.body_radius_m;
                setpoint + self.ellipse.axes * local
            })
            .collect()
    }

    /// Where every entity of `frame` is (agents `0..N`, then T1, T2), m.
    pub fn entities(&self, frame: &Frame) -> Vec<Vector2<f64>> {
        let agents = frame
            .states
            .iter()
            .map(|x| Vector2::new(x[idx::X], x[idx::Y]));
        let targets = frame
            .targets
            .iter()
            .map(|p| Vector2::new(p[0], p[1]) * self.arena_m);
        agents.chain(targets).collect()
    }

    /// What `frame` shows. Edges and blocked agents that name no entity of the task are left out.
    pub fn snapshot(&self, frame: &Frame) -> Snapshot {
        let n = self.agents;
        let v = |p: &[f64; 2]| Vector2::new(p[0], p[1]);
        let scaled = |p: &[f64; 2]| v(p) * self.arena_m;
        let edges: Vec<[usize; 2]> = frame
            .edges
            .iter()
            .copied()
            .filter(|e| e.iter().all(|&i| i < n + 2) && e[0] != e[1])
            .collect();
        let mut graph = RadioGraph::empty(n + 2);
        for &[a, b] in &edges {
            graph.add_edge(a, b);
        }
        let uavs = (0..n)
            .map(|i| {
                let setpoint = v(&frame.setpoints_m[i]);
                Uav {
                    position: Vector2::new(frame.states[i][idx::X], frame.states[i][idx::Y]),
                    setpoint,
                    target_point: v(&frame.target_points_m[i]),
                    outline: self.outline(setpoint),
                    blocked: frame.blocked.contains(&i),
                }
            })
            .collect();
        Snapshot {
            arena: frame.arena,
            episode: frame.episode,
            seed: frame.seed,
            decision_step: frame.decision_step,
            t_s: frame.t_s,
            time_s: self.time_s(frame),
            uavs,
            targets: frame.targets.each_ref().map(scaled),
            waypoints: frame.waypoints.each_ref().map(scaled),
            edges,
            path: graph.shortest_path(t1(n), t2(n)),
            end: frame.end,
        }
    }
}

/// One UAV in a [`Snapshot`], m.
#[derive(Debug, Clone, PartialEq)]
pub struct Uav {
    /// Where it is.
    pub position: Vector2<f64>,
    /// Its committed setpoint, the centre of its set.
    pub setpoint: Vector2<f64>,
    /// The point its action asked for in this decision step.
    pub target_point: Vector2<f64>,
    /// The outline of its inflated set ([`View::outline`]).
    pub outline: Vec<Vector2<f64>>,
    /// Algorithm 1 blocked it in this decision step so far.
    pub blocked: bool,
}

/// One frame of one arena, as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The arena.
    pub arena: u16,
    /// Its episode.
    pub episode: u32,
    /// The episode's seed.
    pub seed: u64,
    /// The decision step being flown.
    pub decision_step: usize,
    /// Simulated time since the episode began, s.
    pub t_s: f64,
    /// Simulated time on the arena's clock ([`View::time_s`]), s.
    pub time_s: f64,
    /// The UAVs, by id.
    pub uavs: Vec<Uav>,
    /// T1 and T2, m.
    pub targets: [Vector2<f64>; 2],
    /// Their waypoints, m.
    pub waypoints: [Vector2<f64>; 2],
    /// Radio edges `[a, b]`, `a < b`, over entities (agents `0..N`, then T1, T2).
    pub edges: Vec<[usize; 2]>,
    /// A T1–T2 path of the fewest hops, over entities, when one exists.
    pub path: Option<Vec<usize>>,
    /// How the decision step ended, on its last frame.
    pub end: Option<StepEnd>,
}

impl Snapshot {
    /// Where entity `i` is (agents `0..N`, then T1, T2), m.
    pub fn entity(&self, i: usize) -> Vector2<f64> {
        match self.uavs.get(i) {
            Some(uav) => uav.position,
            None => self.targets[(i - self.uavs.len()).min(1)],
        }
    }

    /// Whether the edge `[a, b]` is a hop of the T1–T2 path.
    pub fn on_path(&self, [a, b]: [usize; 2]) -> bool {
        self.path.as_ref().is_some_and(|path| {
            path.windows(2)
                .any(|hop| (hop[0], hop[1]) == (a, b) || (hop[1], hop[0]) == (a, b))
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use swarmbridge_experiment::Experiment;
    use swarmbridge_sim::recording::{Frame, Header};
    use swarmbridge_task::arena::Arena;
    use swarmbridge_uav::ModelConfig;

    /// The header and frames of a short recording of one arena whose agents head for their slots
    /// on the T1–T2 segment (setpoints one action's δ at a time, kept when their sets stay
    /// apart), so that paths form; agent 1 is marked blocked in every frame.
    pub(crate) fn recorded(
        every: RecordEvery,
        episodes: u32,
        steps: usize,
    ) -> (Header, Vec<Frame>) {
        let mut experiment = Experiment::default();
        experiment.task.episode_steps = steps;
        let model = ModelConfig::default();
        let design = Design::new(model.clone()).unwrap();
        let header = Header::new(&experiment, model, &design, every);
        let mut arena = Arena::new(experiment.task.clone(), design).unwrap();
        let n = experiment.task.agents;
        let mut frames = Vec::new();
        for episode in 0..episodes {
            let seed = u64::from(episode) + 3;
            arena.reset(seed);
            for _ in 0..steps {
                let [a, b] = arena.targets().positions();
                for i in 0..n {
                    let slot = (a + (b - a) * ((i + 1) as f64 / (n + 1) as f64))
                        * arena.config().arena_scale_m;
                    let from = arena.setpoints()[i];
                    let delta = arena.config().action_delta * arena.config().arena_scale_m;
                    let step = from + (slot - from).cap_magnitude(delta);
                    arena.set_target_point(i, slot);
                    if arena
                        .setpoints()
                        .iter()
                        .enumerate()
                        .all(|(j, &other)| j == i || !arena.sets().conflict(step, other))
                    {
                        arena.set_setpoint(i, step);
                    }
                }
                for k in 0..header.integration_steps {
                    arena.integrate();
                    let last = k + 1 == header.integration_steps;
                    if every == RecordEvery::Integration || last {
                        let mut frame = Frame::of(&arena, 0, episode, seed, k, 0b10);
                        if last {
                            frame.end = Some(StepEnd::of(&arena.end_decision_step().reward));
                        }
                        frames.push(frame);
                    }
                }
            }
        }
        (header, frames)
    }

    #[test]
    fn the_outline_is_the_projection_grown_by_the_body_radius() {
        let (header, _) = recorded(RecordEvery::Decision, 1, 1);
        let view = View::new(&header).unwrap();
        let design = Design::new(header.model).unwrap();
        let shape = design.p_inv_xy().try_inverse().unwrap();
        let centre = Vector2::new(3.0, -2.0);
        let outline = view.outline(centre);
        assert_eq!(outline.len(), OUTLINE_POINTS);
        let rho = view.body_radius_m;
        for p in &outline {
            // Its distance to the projection (a level set of dᵀ M d) is ρ: the nearest point of
            // the ellipse, found by dense sampling, is ρ away, and the point itself is outside.
            let d = p - centre;
            assert!(d.dot(&(shape * d)) > design.c());
            let [a, b] = view.ellipse.semi_axes;
            let nearest = (0..20_000)
                .map(|k| {
                    let t = f64::from(k) * std::f64::consts::TAU / 20_000.0;
                    let q = view.ellipse.axes * Vector2::new(a * t.cos(), b * t.sin());
                    (d - q).norm()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((nearest - rho).abs() < 1e-6, "{nearest} vs ρ = {rho}");
        }
    }

    #[test]
    fn a_snapshot_holds_the_frame_in_metres_and_its_path_when_bridged() {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 30);
        let view = View::new(&header).unwrap();
        let scale = header.experiment.task.arena_scale_m;
        let mut bridged = 0;
        for frame in &frames {
            let s = view.snapshot(frame);
            assert_eq!(s.uavs.len(), 3);
            assert_eq!(s.uavs[1].position.x, frame.states[1][idx::X]);
            assert_eq!(s.targets[0].x, frame.targets[0][0] * scale);
            assert_eq!(s.waypoints[1].y, frame.waypoints[1][1] * scale);
            assert_eq!(
                s.uavs.iter().map(|u| u.blocked).collect::<Vec<_>>(),
                [false, true, false]
            );
            let end = frame.end.unwrap();
            assert_eq!(
                s.path.is_some(),
                end.bridged,
                "step {}",
                frame.decision_step
            );
            if let Some(path) = &s.path {
                bridged += 1;
                assert_eq!((path[0], *path.last().unwrap()), (3, 4));
                for hop in path.windows(2) {
                    assert!(s.on_path([hop[0].min(hop[1]), hop[0].max(hop[1])]));
                    let length = (s.entity(hop[0]) - s.entity(hop[1])).norm();
                    assert!(length <= view.radio_range_m + 1e-9, "{length}");
                }
            }
        }
        assert!(bridged > 0, "the slot direction bridges within 30 steps");
    }

    #[test]
    fn edges_and_blocks_naming_no_entity_are_left_out() {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 1);
        let view = View::new(&header).unwrap();
        let mut frame = frames[0].clone();
        frame.edges = vec![[0, 99], [3, 3], [0, 1]];
        frame.blocked = vec![7];
        let s = view.snapshot(&frame);
        assert_eq!(s.edges, vec![[0, 1]]);
        assert!(s.uavs.iter().all(|u| !u.blocked));
    }

    #[test]
    fn an_arenas_clock_runs_on_across_its_episodes() {
        let (header, frames) = recorded(RecordEvery::Integration, 2, 2);
        let view = View::new(&header).unwrap();
        let times: Vec<f64> = frames.iter().map(|f| view.time_s(f)).collect();
        assert!(times.windows(2).all(|w| w[1] > w[0]), "increasing");
        let second = frames.iter().position(|f| f.episode == 1).unwrap();
        assert!((times[second] - (view.episode_s + header.dt_s)).abs() < 1e-9);
        assert!((view.frame_s - header.dt_s).abs() < 1e-15);
    }
}
