//! Episode recordings (DESIGN §6): what the world saw, frame by frame, so that a run can be
//! replayed, plotted and re-audited after the fact.
//!
//! A recording is JSON lines: a [`Header`] (the experiment and the UAV model it ran with), then
//! one [`Frame`] per decision step or per integration step, arenas interleaved. JSON rather than
//! bincode because its readers are outside tools (`jq`, pandas' `read_json(lines=True)`) as much
//! as `swarmbridge audit`; serde_json writes every `f64` so that it reads back bit for bit, which
//! is what lets [`reaudit`] reproduce the world's own audit exactly. The format is documented in
//! `docs/recording.md`.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use swarmbridge_uav::state::{NX, State};
use swarmbridge_uav::{Design, DesignError, ModelConfig};

use swarmbridge_experiment::Experiment;
use swarmbridge_task::arena::Arena;
use swarmbridge_task::audit::{AuditTotals, Auditor};
use swarmbridge_task::reward::TeamReward;

/// The `format` field of every recording's header.
pub const FORMAT: &str = "swarmbridge-recording";
/// The version of the format this crate writes and reads.
pub const VERSION: u32 = 2;

/// How often the world writes a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecordEvery {
    /// At the end of each decision step: small, enough to replay and plot.
    #[default]
    Decision,
    /// After every integration step: what the world's audit saw, so a re-audit is complete.
    Integration,
}

impl std::str::FromStr for RecordEvery {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "decision" => Ok(Self::Decision),
            "integration" => Ok(Self::Integration),
            other => Err(format!(
                "unknown frame rate {other:?}: expected \"decision\" or \"integration\""
            )),
        }
    }
}

impl std::fmt::Display for RecordEvery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Decision => "decision",
            Self::Integration => "integration",
        })
    }
}

/// The first line of a recording: everything needed to interpret, and re-audit, its frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] when written by this crate.
    pub version: u32,
    /// The frame rate.
    pub every: RecordEvery,
    /// The experiment the world ran (its `model` path is informational: `model` below is the
    /// model's content, so the recording stands alone).
    pub experiment: Experiment,
    /// The UAV model and controller.
    pub model: ModelConfig,
    /// Integration step, s.
    pub dt_s: f64,
    /// Integration steps per decision step.
    pub integration_steps: usize,
}

impl Header {
    /// The header of a recording of `experiment`, flown with `model` designed as `design`.
    pub fn new(
        experiment: &Experiment,
        model: ModelConfig,
        design: &Design,
        every: RecordEvery,
    ) -> Self {
        let dt_s = design.dt();
        Self {
            format: FORMAT.to_owned(),
            version: VERSION,
            every,
            experiment: experiment.clone(),
            model,
            dt_s,
            integration_steps: (experiment.task.decision_step_s / dt_s).round() as usize,
        }
    }
}

/// One moment of one arena.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// The arena.
    pub arena: u16,
    /// The episode of this arena, from 0.
    pub episode: u32,
    /// The episode's seed (the arena's reset is deterministic in it).
    pub seed: u64,
    /// The decision step being flown, from 0.
    pub decision_step: usize,
    /// The integration step of that decision step just taken, from 0; the last is
    /// `integration_steps - 1`.
    pub integration_step: usize,
    /// Simulated time since the episode began, s.
    pub t_s: f64,
    /// Every UAV's 12 states, DESIGN §4's order, metres and radians.
    pub states: Vec<[f64; NX]>,
    /// Every UAV's committed setpoint, m.
    pub setpoints_m: Vec<[f64; 2]>,
    /// Every UAV's target point of this decision step (before the filter), m.
    pub target_points_m: Vec<[f64; 2]>,
    /// T1 and T2, normalized.
    pub targets: [[f64; 2]; 2],
    /// The waypoints T1 and T2 are heading for (or waiting at), normalized.
    pub waypoints: [[f64; 2]; 2],
    /// Radio edges `[a, b]`, `a < b`, over entities: agents `0..N`, then T1 = N, T2 = N + 1.
    pub edges: Vec<[usize; 2]>,
    /// Agents that Algorithm 1 blocked at least once in this decision step so far.
    pub blocked: Vec<usize>,
    /// On the last frame of a decision step: how it ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<StepEnd>,
}

/// The end of a decision step, as the reward saw it (before the targets moved).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepEnd {
    /// A T1–T2 path existed.
    pub bridged: bool,
    /// The team reward (without an approach's trigger penalty).
    pub reward: f64,
}

impl StepEnd {
    /// From the reward of the step.
    pub fn of(reward: &TeamReward) -> Self {
        Self {
            bridged: reward.bridged,
            reward: reward.reward,
        }
    }
}

impl Frame {
    /// The frame of `arena` after integration step `integration_step`; `blocked`: bit i set if
    /// agent i was blocked in this decision step.
    pub fn of(
        arena: &Arena,
        id: u16,
        episode: u32,
        seed: u64,
        integration_step: usize,
        blocked: u64,
    ) -> Self {
        let xy = |v: &Vector2<f64>| [v.x, v.y];
        let graph = arena.radio_graph();
        let edges = (0..graph.len())
            .flat_map(|a| {
                graph
                    .neighbours(a)
                    .filter(move |&b| b > a)
                    .map(move |b| [a, b])
            })
            .collect();
        let steps = arena.integration_steps();
        Self {
            arena: id,
            episode,
            seed,
            decision_step: arena.decision_step(),
            integration_step,
            t_s: (arena.decision_step() * steps + integration_step + 1) as f64
                * arena.design().dt(),
            states: arena.states().iter().map(|x| (*x).into()).collect(),
            setpoints_m: arena.setpoints().iter().map(xy).collect(),
            target_points_m: arena.target_points().iter().map(xy).collect(),
            targets: arena.targets().positions().map(|p| xy(&p)),
            waypoints: arena.targets().waypoints().map(|p| xy(&p)),
            edges,
            blocked: (0..arena.config().agents)
                .filter(|i| blocked & (1 << i) != 0)
                .collect(),
            end: None,
        }
    }
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A header or frame could not be encoded.
    #[error("encoding a recording line: {0}")]
    Encode(serde_json::Error),
    /// A line is not the JSON of what it should be.
    #[error("line {line}: {message}")]
    Json {
        /// 1-based line number.
        line: usize,
        /// What serde_json said.
        message: String,
    },
    /// The file is empty, or its header is of another format or version.
    #[error("not a {FORMAT} version {VERSION} file: {0}")]
    Format(String),
    /// A frame does not fit the header's task.
    #[error("line {line}: {what}")]
    Frame {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// The header's UAV model cannot be designed.
    #[error(transparent)]
    Design(#[from] DesignError),
}

/// Writes a recording: the header on creation, then frames.
pub struct RecordingWriter<W: Write> {
    out: W,
}

impl<W: Write> RecordingWriter<W> {
    /// Starts a recording on `out` (buffer it: every frame is one small write).
    pub fn new(mut out: W, header: &Header) -> Result<Self, RecordingError> {
        write_line(&mut out, header)?;
        Ok(Self { out })
    }

    /// Appends a frame.
    pub fn write(&mut self, frame: &Frame) -> Result<(), RecordingError> {
        write_line(&mut self.out, frame)
    }

    /// Flushes what is buffered.
    pub fn flush(&mut self) -> Result<(), RecordingError> {
        Ok(self.out.flush()?)
    }
}

fn write_line<W: Write, T: Serialize>(out: &mut W, value: &T) -> Result<(), RecordingError> {
    serde_json::to_writer(&mut *out, value).map_err(RecordingError::Encode)?;
    Ok(out.write_all(b"\n")?)
}

/// Reads a recording: the header at once, then frames as an iterator.
pub struct RecordingReader<R: BufRead> {
    /// The recording's header.
    pub header: Header,
    lines: std::io::Lines<R>,
    line: usize,
}

impl<R: BufRead> RecordingReader<R> {
    /// Reads and checks the header.
    pub fn new(input: R) -> Result<Self, RecordingError> {
        let mut lines = input.lines();
        let first = lines
            .next()
            .ok_or_else(|| RecordingError::Format("the file is empty".to_owned()))??;
        // The format and version first, so that another file gets this error, not a field's.
        let probe: serde_json::Value =
            serde_json::from_str(&first).map_err(|e| json_error(1, &e))?;
        let (format, version) = (&probe["format"], &probe["version"]);
        if format.as_str() != Some(FORMAT) || version.as_u64() != Some(u64::from(VERSION)) {
            return Err(RecordingError::Format(format!(
                "its header has format {format} and version {version}"
            )));
        }
        let header = serde_json::from_value(probe).map_err(|e| json_error(1, &e))?;
        Ok(Self {
            header,
            lines,
            line: 1,
        })
    }
}

impl<R: BufRead> Iterator for RecordingReader<R> {
    type Item = Result<Frame, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let text = match self.lines.next()? {
                Ok(text) => text,
                Err(e) => return Some(Err(e.into())),
            };
            self.line += 1;
            if text.trim().is_empty() {
                continue;
            }
            let line = self.line;
            return Some(
                serde_json::from_str::<Frame>(&text)
                    .map_err(|e| json_error(line, &e))
                    .and_then(|frame| check(&self.header, frame, line)),
            );
        }
    }
}

fn json_error(line: usize, error: &serde_json::Error) -> RecordingError {
    RecordingError::Json {
        line,
        message: error.to_string(),
    }
}

fn check(header: &Header, frame: Frame, line: usize) -> Result<Frame, RecordingError> {
    let n = header.experiment.task.agents;
    let lengths = [
        frame.states.len(),
        frame.setpoints_m.len(),
        frame.target_points_m.len(),
    ];
    if lengths.iter().any(|&l| l != n) {
        return Err(RecordingError::Frame {
            line,
            what: format!("states, setpoints and target points {lengths:?} for {n} agents"),
        });
    }
    Ok(frame)
}

/// One episode of a recording, audited again.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeAudit {
    /// The arena.
    pub arena: u16,
    /// The episode of that arena.
    pub episode: u32,
    /// Its seed.
    pub seed: u64,
    /// Frames read.
    pub frames: usize,
    /// Decision steps whose end was recorded.
    pub decision_steps: usize,
    /// % of those decision steps with a T1–T2 path.
    pub coverage_pct: f64,
    /// The audit of every frame (its `integration_steps` counts frames).
    pub audit: AuditTotals,
}

/// Audits every frame of a recording again, with its `header`'s model and task, episode by
/// episode (ordered by arena, then episode). Frames must be in time order within an episode,
/// as the world writes them; arenas may interleave. `frames` is a [`RecordingReader`], or one
/// that other readings of the same pass look at on the way.
pub fn reaudit(
    header: &Header,
    frames: impl IntoIterator<Item = Result<Frame, RecordingError>>,
) -> Result<Vec<EpisodeAudit>, RecordingError> {
    let design = Design::new(header.model.clone())?;
    let auditor = Auditor::new(&design, &header.experiment.task);
    let mut episodes: BTreeMap<(u16, u32), (EpisodeAudit, Auditor, usize)> = BTreeMap::new();
    for frame in frames {
        let frame = frame?;
        let (entry, auditor, bridged) = episodes
            .entry((frame.arena, frame.episode))
            .or_insert_with(|| {
                let blank = EpisodeAudit {
                    arena: frame.arena,
                    episode: frame.episode,
                    seed: frame.seed,
                    frames: 0,
                    decision_steps: 0,
                    coverage_pct: 0.0,
                    audit: AuditTotals::default(),
                };
                (blank, auditor.clone(), 0)
            });
        let states: Vec<State> = frame.states.iter().map(|x| State::from(*x)).collect();
        let setpoints: Vec<Vector2<f64>> = frame
            .setpoints_m
            .iter()
            .map(|p| Vector2::new(p[0], p[1]))
            .collect();
        auditor.observe(&states, &setpoints);
        entry.frames += 1;
        if let Some(end) = frame.end {
            entry.decision_steps += 1;
            *bridged += usize::from(end.bridged);
        }
    }
    Ok(episodes
        .into_values()
        .map(|(mut e, auditor, bridged)| {
            e.audit = *auditor.totals();
            if e.decision_steps > 0 {
                e.coverage_pct = 100.0 * bridged as f64 / e.decision_steps as f64;
            }
            e
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorded(every: RecordEvery, episodes: u32, steps: usize) -> (Header, Vec<u8>, Arena) {
        let mut experiment = Experiment::default();
        experiment.task.episode_steps = steps;
        let model = ModelConfig::default();
        let design = Design::new(model.clone()).unwrap();
        let header = Header::new(&experiment, model, &design, every);
        let mut arena = Arena::new(experiment.task, design).unwrap();
        let mut writer = RecordingWriter::new(Vec::new(), &header).unwrap();
        for episode in 0..episodes {
            arena.reset(u64::from(episode) + 7);
            for _ in 0..steps {
                step_toward_agent_1(&mut arena);
                for k in 0..header.integration_steps {
                    arena.integrate();
                    let last = k + 1 == header.integration_steps;
                    if every == RecordEvery::Integration || last {
                        let mut frame = Frame::of(&arena, 0, episode, u64::from(episode) + 7, k, 1);
                        if last {
                            frame.end = Some(StepEnd::of(&arena.end_decision_step().reward));
                        }
                        writer.write(&frame).unwrap();
                    }
                }
            }
        }
        (header, writer.out, arena)
    }

    /// Agent 0 moves its setpoint one δ toward agent 1's (so that the frames change).
    fn step_toward_agent_1(arena: &mut Arena) {
        let (from, to) = (arena.setpoints()[0], arena.setpoints()[1]);
        let delta = arena.config().action_delta * arena.config().arena_scale_m;
        arena.set_setpoint(0, from + (to - from).normalize() * delta);
    }

    #[test]
    #[expect(clippy::float_cmp, reason = "a state must read back bit for bit")]
    fn a_recording_reads_back_exactly_and_its_frames_fit_the_arena() {
        let (header, bytes, arena) = recorded(RecordEvery::Decision, 1, 3);
        let reader = RecordingReader::new(bytes.as_slice()).unwrap();
        assert_eq!(reader.header, header);
        let frames: Vec<Frame> = reader.map(Result::unwrap).collect();
        assert_eq!(frames.len(), 3);
        let last = frames.last().unwrap();
        assert_eq!(last.decision_step, 2);
        assert_eq!(last.integration_step, header.integration_steps - 1);
        assert!((last.t_s - 3.0 * header.experiment.task.decision_step_s).abs() < 1e-9);
        assert_eq!(last.states[2], <[f64; NX]>::from(arena.states()[2]));
        assert_eq!(last.blocked, vec![0]);
        assert!(last.end.is_some());
        assert!(last.edges.iter().all(|[a, b]| a < b && *b < 5));
    }

    #[test]
    fn the_reaudit_is_the_audit_of_the_same_states() {
        let (header, bytes, _) = recorded(RecordEvery::Integration, 2, 2);
        let reader = RecordingReader::new(bytes.as_slice()).unwrap();
        let audits = reaudit(&reader.header.clone(), reader).unwrap();
        assert_eq!(audits.len(), 2);
        // Replays the first episode and audits it directly.
        let design = Design::new(header.model.clone()).unwrap();
        let mut arena = Arena::new(header.experiment.task.clone(), design.clone()).unwrap();
        let mut auditor = Auditor::new(&design, &header.experiment.task);
        arena.reset(7);
        for _ in 0..2 {
            step_toward_agent_1(&mut arena);
            for _ in 0..header.integration_steps {
                arena.integrate();
                auditor.observe(arena.states(), arena.setpoints());
            }
        }
        let first = &audits[0];
        assert_eq!((first.episode, first.seed, first.decision_steps), (0, 7, 2));
        assert_eq!(first.frames, 2 * header.integration_steps);
        assert_eq!(first.audit, *auditor.totals());
        assert!(first.audit.min_distance_m.is_finite());
    }

    #[test]
    fn other_files_and_misfit_frames_are_refused_with_their_line() {
        let not_ours = br#"{"format":"something-else","version":1}"#;
        assert!(matches!(
            RecordingReader::new(&not_ours[..]),
            Err(RecordingError::Format(_))
        ));
        assert!(matches!(
            RecordingReader::new(&b""[..]),
            Err(RecordingError::Format(_))
        ));
        let (_, mut bytes, _) = recorded(RecordEvery::Decision, 1, 1);
        bytes.extend_from_slice(b"{\"arena\": 0}\n");
        let frames: Vec<_> = RecordingReader::new(bytes.as_slice()).unwrap().collect();
        assert!(frames[0].is_ok());
        assert!(matches!(
            frames[1],
            Err(RecordingError::Json { line: 3, .. })
        ));
    }

    /// Targets head for the waypoints the frames name: a target gets no farther from its
    /// waypoint from one frame to the next unless it picked a new one.
    #[test]
    // A waypoint kept is the same value, bit for bit; a new pick differs.
    #[allow(clippy::float_cmp)]
    fn targets_head_for_their_recorded_waypoints() {
        let (_, bytes, _) = recorded(RecordEvery::Decision, 1, 100);
        let frames: Vec<Frame> = RecordingReader::new(bytes.as_slice())
            .unwrap()
            .map(Result::unwrap)
            .collect();
        let distance = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let mut new_picks = 0;
        for pair in frames.windows(2) {
            for k in 0..2 {
                let w = pair[1].waypoints[k];
                assert!(w.iter().all(|c| (0.0..1.0).contains(c)), "{w:?}");
                if pair[0].waypoints[k] == w {
                    let (before, after) = (
                        distance(pair[0].targets[k], w),
                        distance(pair[1].targets[k], w),
                    );
                    assert!(after <= before + 1e-12, "{before} -> {after}");
                } else {
                    new_picks += 1;
                }
            }
        }
        assert!(
            new_picks > 0,
            "100 steps see a target arrive and pick again"
        );
    }

    #[test]
    fn a_version_1_recording_is_refused() {
        let (_, bytes, _) = recorded(RecordEvery::Decision, 1, 1);
        let text = String::from_utf8(bytes).unwrap();
        let old = text.replacen("\"version\":2", "\"version\":1", 1);
        assert_ne!(old, text);
        assert!(matches!(
            RecordingReader::new(old.as_bytes()),
            Err(RecordingError::Format(_))
        ));
    }

    #[test]
    fn frame_rates_parse_and_print_as_documented() {
        for every in [RecordEvery::Decision, RecordEvery::Integration] {
            assert_eq!(every.to_string().parse::<RecordEvery>(), Ok(every));
        }
        assert!("often".parse::<RecordEvery>().is_err());
    }
}
