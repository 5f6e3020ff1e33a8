//! The channel set and its messages: a frame's [`Snapshot`] and [`Observed`] as Foxglove's
//! well-known schemas (protobuf) plus one JSON channel of scalars. Pure: the sink
//! ([`crate::Foxglove`]) only logs what these functions build.
//!
//! Per arena `A`:
//!
//! | topic | schema | one message per |
//! |---|---|---|
//! | `/arenaA/scene` | `foxglove.SceneUpdate` | frame |
//! | `/arenaA/filter_blocks` | `foxglove.Event` | (agent, decision step) the filter blocked |
//! | `/arenaA/scalars` | JSON ([`SCALARS_SCHEMA`]) | decision step (its last frame) |
//!
//! Every message is stamped with the frame's simulated time on its arena's clock
//! ([`crate::View::time_s`]); a scene update replaces every entity of the arena, so a viewer that
//! joins late sees the whole scene at the next frame.

use foxglove::bytes::BufMut;
use foxglove::messages::{
    Color, CubePrimitive, Event, KeyValuePair, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3, line_primitive,
};
use foxglove::{Encode, Schema};
use nalgebra::Vector2;

use crate::scene::{Snapshot, View};
use crate::style::{self, Rgb};
use crate::tally::Scalars;

/// The scene of an arena.
pub const SCENE: &str = "scene";
/// The filter's blocks.
pub const BLOCKS: &str = "filter_blocks";
/// The scalars of each decision step.
pub const SCALARS: &str = "scalars";
/// The reference frame of every entity: the arena's plane, metres.
pub const FRAME_ID: &str = "arena";

/// The topic of channel `name` of arena `arena`.
pub fn topic(arena: u16, name: &str) -> String {
    format!("/arena{arena}/{name}")
}

/// JSON Schema of [`Scalars`].
pub const SCALARS_SCHEMA: &str = r#"{
  "title": "swarmbridge.Scalars",
  "description": "One ended decision step of one arena's episode",
  "type": "object",
  "properties": {
    "arena": {"type": "integer"},
    "episode": {"type": "integer"},
    "decision_step": {"type": "integer"},
    "bridged": {"type": "boolean", "description": "a T1-T2 path existed at the step's end"},
    "reward": {"type": "number", "description": "team reward of the step"},
    "episode_return": {"type": "number", "description": "team return of the episode so far"},
    "coverage_pct": {"type": "number", "description": "% of the episode's steps so far with a T1-T2 path"},
    "interventions": {"type": "integer", "description": "(agent, decision step) pairs blocked so far"}
  },
  "required": ["arena", "episode", "decision_step", "bridged", "reward", "episode_return", "coverage_pct", "interventions"]
}"#;

/// The name of [`SCALARS_SCHEMA`].
pub const SCALARS_SCHEMA_NAME: &str = "swarmbridge.Scalars";

impl Encode for Scalars {
    type Error = serde_json::Error;

    fn get_schema() -> Option<Schema> {
        Some(Schema::new(
            SCALARS_SCHEMA_NAME,
            "jsonschema",
            SCALARS_SCHEMA.as_bytes(),
        ))
    }

    fn get_message_encoding() -> String {
        "json".to_owned()
    }

    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        serde_json::to_writer(buf.writer(), self)
    }
}

/// Simulated seconds as nanoseconds (a message's log time); negative times are 0.
pub fn nanos(seconds: f64) -> u64 {
    (seconds * 1e9).round().max(0.0) as u64
}

/// Simulated seconds as a Foxglove time stamp.
pub fn timestamp(seconds: f64) -> Timestamp {
    let ns = nanos(seconds);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

fn color([r, g, b]: Rgb, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn point(p: Vector2<f64>, z: f64) -> Point3 {
    Point3 { x: p.x, y: p.y, z }
}

fn pose(p: Vector2<f64>, z: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x: p.x, y: p.y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    })
}

fn line(
    kind: line_primitive::Type,
    points: Vec<Point3>,
    thickness: f64,
    rgb: Rgb,
) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: pose(Vector2::zeros(), 0.0),
        thickness,
        scale_invariant: false,
        points,
        color: color(rgb, 1.0),
        ..LinePrimitive::default()
    }
}

fn label(at: Vector2<f64>, text: String, rgb: Rgb) -> TextPrimitive {
    TextPrimitive {
        pose: pose(at, 0.5),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: color(rgb, 1.0),
        text,
    }
}

fn entity(id: String, time: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp: Some(time),
        frame_id: FRAME_ID.to_owned(),
        id,
        ..SceneEntity::default()
    }
}

fn kv(key: &str, value: &dyn std::fmt::Display) -> KeyValuePair {
    KeyValuePair {
        key: key.to_owned(),
        value: value.to_string(),
    }
}

/// Half the side of the cube that marks a target, m.
const TARGET_HALF_M: f64 = 0.3;

/// The whole scene of `s`: the arena, the radio edges, the T1–T2 path (an empty entity when there
/// is none, so that the last one goes), every UAV and the targets with their waypoints.
pub fn scene_update(view: &View, s: &Snapshot) -> SceneUpdate {
    use line_primitive::Type::{LineList, LineLoop, LineStrip};
    let time = timestamp(s.time_s);
    let l = view.side_m;
    let corners = [(0.0, 0.0), (l, 0.0), (l, l), (0.0, l)]
        .map(|(x, y)| point(Vector2::new(x, y), 0.0))
        .to_vec();
    let mut arena = entity("arena".to_owned(), time);
    arena
        .lines
        .push(line(LineLoop, corners, 0.05, style::ARENA));
    let status = match s.end {
        Some(end) if end.bridged => "bridged",
        Some(_) => "no path",
        None => "",
    };
    arena.texts.push(label(
        Vector2::new(0.0, l + 1.0),
        format!(
            "episode {}, step {}, t = {:.2} s {status}",
            s.episode, s.decision_step, s.t_s
        ),
        style::ARENA,
    ));

    let mut radio = entity("radio".to_owned(), time);
    let off_path: Vec<Point3> = s
        .edges
        .iter()
        .filter(|&&e| !s.on_path(e))
        .flat_map(|&[a, b]| [point(s.entity(a), 0.0), point(s.entity(b), 0.0)])
        .collect();
    if !off_path.is_empty() {
        radio
            .lines
            .push(line(LineList, off_path, 0.04, style::RADIO));
    }
    let mut path = entity("path".to_owned(), time);
    if let Some(hops) = &s.path {
        let points = hops.iter().map(|&i| point(s.entity(i), 0.02)).collect();
        path.lines.push(line(LineStrip, points, 0.15, style::PATH));
    }

    let mut entities = vec![arena, radio, path];
    for (i, uav) in s.uavs.iter().enumerate() {
        let rgb = style::uav(i);
        let mut e = entity(format!("uav/{i}"), time);
        e.metadata = vec![kv("blocked", &uav.blocked)];
        let diameter = 2.0 * view.body_radius_m;
        e.spheres.push(SpherePrimitive {
            pose: pose(uav.position, 0.0),
            size: Some(Vector3 {
                x: diameter,
                y: diameter,
                z: diameter,
            }),
            color: color(rgb, 1.0),
        });
        let (set_rgb, thickness) = if uav.blocked {
            (style::BLOCKED, 0.08)
        } else {
            (rgb, 0.04)
        };
        let outline = uav.outline.iter().map(|&p| point(p, 0.01)).collect();
        e.lines.push(line(LineLoop, outline, thickness, set_rgb));
        e.lines.push(line(
            LineStrip,
            vec![point(uav.setpoint, 0.01), point(uav.target_point, 0.01)],
            0.02,
            rgb,
        ));
        let c = 0.15;
        let cross = [(-c, -c, c, c), (-c, c, c, -c)]
            .into_iter()
            .flat_map(|(x0, y0, x1, y1)| {
                let at = uav.target_point;
                [
                    point(at + Vector2::new(x0, y0), 0.01),
                    point(at + Vector2::new(x1, y1), 0.01),
                ]
            })
            .collect();
        e.lines.push(line(LineList, cross, 0.04, rgb));
        e.cubes.push(CubePrimitive {
            pose: pose(uav.setpoint, 0.0),
            size: Some(Vector3 {
                x: 0.15,
                y: 0.15,
                z: 0.02,
            }),
            color: color(rgb, 1.0),
        });
        e.texts.push(label(uav.position, format!("UAV {i}"), rgb));
        entities.push(e);
    }

    let mut targets = entity("targets".to_owned(), time);
    for k in 0..2 {
        let (at, to) = (s.targets[k], s.waypoints[k]);
        targets.cubes.push(CubePrimitive {
            pose: pose(at, 0.0),
            size: Some(Vector3 {
                x: 2.0 * TARGET_HALF_M,
                y: 2.0 * TARGET_HALF_M,
                z: 2.0 * TARGET_HALF_M,
            }),
            color: color(style::TARGET, 1.0),
        });
        targets
            .texts
            .push(label(at, format!("T{}", k + 1), style::TARGET));
        let h = TARGET_HALF_M;
        let square = [(-h, -h), (h, -h), (h, h), (-h, h)]
            .map(|(x, y)| point(to + Vector2::new(x, y), 0.0))
            .to_vec();
        targets
            .lines
            .push(line(LineLoop, square, 0.04, style::TARGET));
        targets.lines.push(line(
            LineStrip,
            vec![point(at, 0.0), point(to, 0.0)],
            0.02,
            style::TARGET,
        ));
    }
    entities.push(targets);
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// A filter block of `agent` seen in `s`: it happened after the previous frame (or the episode's
/// start) and by this one.
pub fn block_event(view: &View, s: &Snapshot, agent: usize) -> Event {
    let episode_start = f64::from(s.episode) * view.episode_s;
    Event {
        start_time: Some(timestamp((s.time_s - view.frame_s).max(episode_start))),
        end_time: Some(timestamp(s.time_s)),
        metadata: vec![
            kv("kind", &"filter_block"),
            kv("arena", &s.arena),
            kv("episode", &s.episode),
            kv("decision_step", &s.decision_step),
            kv("agent", &agent),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::recorded;
    use swarmbridge_sim::recording::RecordEvery;

    #[test]
    fn a_scene_has_every_entity_with_the_frames_geometry() {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 30);
        let view = View::new(&header).unwrap();
        let bridged = frames
            .iter()
            .find(|f| f.end.is_some_and(|e| e.bridged))
            .unwrap();
        let s = view.snapshot(bridged);
        let update = scene_update(&view, &s);
        let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "arena", "radio", "path", "uav/0", "uav/1", "uav/2", "targets"
            ]
        );
        let uav1 = &update.entities[4];
        let at = uav1.spheres[0].pose.unwrap().position.unwrap();
        assert_eq!((at.x, at.y), (s.uavs[1].position.x, s.uavs[1].position.y));
        assert_eq!(uav1.lines[0].points.len(), crate::scene::OUTLINE_POINTS);
        assert_eq!(
            uav1.lines[0].color,
            color(style::BLOCKED, 1.0),
            "agent 1 is blocked"
        );
        let path = &update.entities[2];
        assert_eq!(path.lines[0].points.len(), s.path.as_ref().unwrap().len());
        assert!(
            update
                .entities
                .iter()
                .all(|e| e.frame_id == FRAME_ID && e.timestamp == Some(timestamp(s.time_s)))
        );
        // Without a path the path entity is there, and empty.
        let unbridged = frames
            .iter()
            .find(|f| f.end.is_some_and(|e| !e.bridged))
            .unwrap();
        let update = scene_update(&view, &view.snapshot(unbridged));
        assert!(update.entities[2].lines.is_empty());
        // Well-formed protobuf: it encodes.
        let mut bytes = Vec::new();
        update.encode(&mut bytes).unwrap();
        assert!(!bytes.is_empty());
    }

    #[test]
    fn times_are_simulated_nanoseconds() {
        assert_eq!(nanos(6.05), 6_050_000_000);
        let t = timestamp(1234.5);
        assert_eq!((t.sec(), t.nsec()), (1234, 500_000_000));
        assert_eq!(nanos(-1.0), 0);
    }

    #[test]
    fn a_block_spans_the_time_since_the_previous_frame() {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 2);
        let view = View::new(&header).unwrap();
        let s = view.snapshot(&frames[1]);
        let event = block_event(&view, &s, 1);
        assert_eq!(event.end_time, Some(timestamp(s.time_s)));
        assert_eq!(event.start_time, Some(timestamp(view.time_s(&frames[0]))));
        assert!(event.metadata.contains(&kv("agent", &1)));
    }

    #[test]
    fn scalars_are_json_of_their_schema() {
        let scalars = Scalars {
            arena: 2,
            episode: 1,
            decision_step: 9,
            bridged: true,
            reward: 100.0,
            episode_return: 250.5,
            coverage_pct: 30.0,
            interventions: 4,
        };
        let mut bytes = Vec::new();
        scalars.encode(&mut bytes).unwrap();
        let value: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let schema: serde_json::Value = serde_json::from_str(SCALARS_SCHEMA).unwrap();
        let required: Vec<&str> = schema["required"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let mut keys: Vec<&str> = value
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        keys.sort_unstable();
        let mut required_sorted = required.clone();
        required_sorted.sort_unstable();
        assert_eq!(keys, required_sorted);
        assert_eq!(value["interventions"], 4);
    }
}
