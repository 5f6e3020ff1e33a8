//! Messages between the world, the agents and the launcher (keys in [`crate::keys`]).
//!
//! # The lockstep
//!
//! The world simulates every arena; simulated time pauses while agents decide. It sends an agent
//! an [`ArenaEvent`] when that agent has something to do in an arena:
//!
//! - [`EventKind::Decide`] at every decision step: pick an action (target point), after exchanging
//!   [`PeerBody::Status`] with the neighbours the radio gives;
//! - [`EventKind::Track`] during flight, when the agent's own [`Wake`] condition holds (its state
//!   has entered `E_s` of its setpoint, or something that blocked it changed): run the safe-tracking
//!   step and Algorithm 1 under the neighbour lock, then report the setpoint.
//!
//! The agent answers every event with an [`ArenaReply`] carrying the same `seq`. The world never
//! decides a setpoint: it applies the ones agents report, and evaluates each agent's wake condition
//! only to know when to pause (a sensor's job, not a decision). Events and replies of many arenas
//! travel in one message per agent, so the cost of a round trip is shared by every arena in it.

use serde::{Deserialize, Serialize};

use crate::codec::{Invalid, Message, MessageKind, check_finite, check_len};
use crate::lock::{AgentId, LockMessage, Setpoint};

/// Most agents in a swarm.
pub const MAX_AGENTS: usize = 64;
/// Most arenas one world runs.
pub const MAX_ARENAS: usize = 256;
/// Most items in one batch (events, replies, peer items).
pub const MAX_BATCH: usize = 4 * MAX_ARENAS;

/// Index of an arena within the world.
pub type ArenaId = u16;
/// A UAV state, as in `swarmbridge_uav::state::State`.
pub type StateVector = [f64; 12];

/// What the world asks of an agent in one arena.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EventKind {
    /// A decision step: choose an action.
    Decide,
    /// Flight: the wake condition holds; try a setpoint step.
    Track,
}

/// When the world should next send [`EventKind::Track`] to an agent in an arena.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Wake {
    /// When the state is inside `E_s` of the setpoint (and the setpoint is not at the target point).
    InnerSet,
    /// When a neighbour's setpoint or the set of neighbours changes (the agent is blocked).
    NeighbourChange,
    /// Not before the next decision step.
    NextDecision,
}

/// One arena's event for one agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArenaEvent {
    /// The arena.
    pub arena: ArenaId,
    /// The arena's pause counter; the reply must carry it back.
    pub seq: u32,
    /// Decide or track.
    pub kind: EventKind,
    /// Episode number within this arena.
    pub episode: u32,
    /// Decision step within the episode (0 at the start of an episode).
    pub decision_step: u32,
    /// The agent's own UAV state (the sensor), metres.
    pub state: StateVector,
    /// The setpoint the world applies now, m (at the start of an episode: the initial setpoint).
    pub setpoint: Setpoint,
    /// Agents within radio range now, with the setpoints the world flies their UAVs to.
    pub neighbours: Vec<Neighbour>,
    /// Positions of targets T1 and T2, m.
    pub targets: [Setpoint; 2],
    /// Decide: team reward of the decision step that just ended (0 at an episode's start).
    pub reward: f64,
    /// Decide: the decision step that just ended was the episode's last; this event starts a new
    /// episode (the state and setpoint are the new episode's).
    pub episode_ended: bool,
}

/// A neighbour as the world sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    /// The agent.
    pub id: AgentId,
    /// The setpoint the world applies to its UAV now, m. Usually the one its neighbours were
    /// told under the lock; it differs when a commit has not reached the world (a reply in
    /// flight, or lost with a link to the world while the links between agents held), and
    /// then the UAV is where the world says, so a neighbour checks against both.
    pub setpoint: Setpoint,
}

/// World → agent: the events of every arena that needs this agent now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldToAgent {
    /// Events, at most one per arena.
    pub events: Vec<ArenaEvent>,
}

/// One arena's answer of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArenaReply {
    /// The arena.
    pub arena: ArenaId,
    /// The `seq` of the event answered.
    pub seq: u32,
    /// The episode the event belonged to: a setpoint is applied only within its episode.
    pub episode: u32,
    /// The agent's setpoint now (changed only by a commit), m. The world applies it from every
    /// reply of the current episode, late ones included: the agent's setpoint is what its
    /// neighbours were told, so the world must never fly the UAV anywhere else.
    pub setpoint: Setpoint,
    /// The target point the agent is flying to, m.
    pub target_point: Setpoint,
    /// When to wake the agent next.
    pub wake: Wake,
    /// Decide: the action chosen (0..9).
    pub action: u8,
    /// Track: Algorithm 1 blocked this attempt.
    pub blocked: bool,
    /// Weights version the policy acted with (0: not a learned policy).
    pub weights_version: u64,
}

/// Agent → world: replies, one per event received.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentToWorld {
    /// The sender, which the key names too: a reply put under another agent's key is refused
    /// (see [`crate::keys::Keys::sender`]).
    pub agent: AgentId,
    /// Replies.
    pub replies: Vec<ArenaReply>,
}

/// What one agent tells a neighbour about itself in one arena.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PeerBody {
    /// The neighbour lock.
    Lock(LockMessage),
    /// At a decision step: what the neighbour needs for its observation.
    Status {
        /// Episode and decision step this status is for.
        episode: u32,
        /// Decision step.
        decision_step: u32,
        /// The sender's position, m.
        position: Setpoint,
        /// The sender's setpoint, m.
        setpoint: Setpoint,
        /// The sender's last action (0..9).
        last_action: u8,
        /// The sender's filter blocked at least one of its updates in the last decision step (its
        /// node feature `S_k` in the receiver's observation).
        triggered: bool,
    },
}

/// One peer item: a body for one arena.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeerItem {
    /// The arena.
    pub arena: ArenaId,
    /// The sender's episode in that arena: a lock message from another episode is dropped (its
    /// setpoints belong to an arena that has been reset).
    pub episode: u32,
    /// The body.
    pub body: PeerBody,
}

/// Agent → agent: everything the sender has for the receiver now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeerBatch {
    /// The sender, which the key names too: a batch put under another agent's key is refused.
    pub from: AgentId,
    /// Items.
    pub items: Vec<PeerItem>,
}

/// Metrics of one finished episode in one arena (DESIGN §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReport {
    /// Arena.
    pub arena: ArenaId,
    /// Episode within the arena.
    pub episode: u32,
    /// % of decision steps with a T1–T2 path.
    pub coverage: f64,
    /// (agent, decision step) pairs in which Algorithm 1 blocked at least one update.
    pub interventions: u32,
    /// Safety violations the audit saw (overlapping sets, distance < 2ρ, a state outside its E_c).
    pub safety_violations: u32,
    /// Pairs closer than 2ρ.
    pub collisions: u32,
    /// Smallest distance between two UAVs, m.
    pub min_distance_m: f64,
    /// Sum of team rewards.
    pub episode_return: f64,
    /// Decision steps simulated.
    pub decision_steps: u32,
    /// The arena's side in this episode, normalized: the task's, or a training curriculum's
    /// level. 0 in a result file written before episodes reported it.
    #[serde(default)]
    pub arena_side: f64,
    /// The top of the T1–T2 band in this episode, in radio ranges: the task's (`N + 1`), or a
    /// training curriculum's level. 0 in a result file written before episodes reported it.
    #[serde(default)]
    pub target_band_top: f64,
}

/// World → launcher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Report {
    /// Episodes that just finished.
    Episodes(Vec<EpisodeReport>),
    /// Every requested episode has finished.
    Done {
        /// Decision steps per second over the run (all arenas), wall clock.
        decision_steps_per_s: f64,
        /// Messages the world refused: their key named a sender they cannot have come from.
        refused: u64,
    },
}

impl Report {
    /// Finished episodes as `Episodes` messages of at most [`MAX_ARENAS`] each: one round ends at
    /// most one episode per arena, but a world may send the reports of several rounds at once.
    pub fn episodes(list: &[EpisodeReport]) -> Vec<Report> {
        list.chunks(MAX_ARENAS)
            .map(|chunk| Report::Episodes(chunk.to_vec()))
            .collect()
    }
}

/// Launcher → everyone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Control {
    /// Finish and exit cleanly.
    Shutdown,
}

fn check_setpoint(field: &'static str, s: &Setpoint) -> Result<(), Invalid> {
    check_finite(field, s)
}

fn check_agent(field: &'static str, id: AgentId) -> Result<(), Invalid> {
    if usize::from(id) < MAX_AGENTS {
        Ok(())
    } else {
        Err(Invalid::new(field, format!("agent id {id} ≥ {MAX_AGENTS}")))
    }
}

fn check_arena(arena: ArenaId) -> Result<(), Invalid> {
    if usize::from(arena) < MAX_ARENAS {
        Ok(())
    } else {
        Err(Invalid::new("arena", format!("{arena} ≥ {MAX_ARENAS}")))
    }
}

impl Message for WorldToAgent {
    const KIND: MessageKind = MessageKind::WorldToAgent;
    const MAX_BYTES: usize = 512 * 1024;
    fn validate(&self) -> Result<(), Invalid> {
        check_len("events", self.events.len(), MAX_ARENAS)?;
        for e in &self.events {
            check_arena(e.arena)?;
            check_finite("state", &e.state)?;
            check_setpoint("setpoint", &e.setpoint)?;
            check_setpoint("targets", &e.targets[0])?;
            check_setpoint("targets", &e.targets[1])?;
            check_finite("reward", &[e.reward])?;
            check_len("neighbours", e.neighbours.len(), MAX_AGENTS)?;
            for n in &e.neighbours {
                check_agent("neighbours", n.id)?;
                check_setpoint("neighbours", &n.setpoint)?;
            }
        }
        Ok(())
    }
}

impl Message for AgentToWorld {
    const KIND: MessageKind = MessageKind::AgentToWorld;
    const MAX_BYTES: usize = 128 * 1024;
    fn validate(&self) -> Result<(), Invalid> {
        check_agent("agent", self.agent)?;
        check_len("replies", self.replies.len(), MAX_ARENAS)?;
        for r in &self.replies {
            check_arena(r.arena)?;
            check_setpoint("setpoint", &r.setpoint)?;
            check_setpoint("target_point", &r.target_point)?;
            if r.action >= 9 {
                return Err(Invalid::new("action", format!("{} ≥ 9", r.action)));
            }
        }
        Ok(())
    }
}

impl Message for PeerBatch {
    const KIND: MessageKind = MessageKind::Peer;
    const MAX_BYTES: usize = 256 * 1024;
    fn validate(&self) -> Result<(), Invalid> {
        check_agent("from", self.from)?;
        check_len("items", self.items.len(), MAX_BATCH)?;
        for item in &self.items {
            check_arena(item.arena)?;
            match &item.body {
                PeerBody::Lock(m) => {
                    if !m.setpoints_are_finite() {
                        return Err(Invalid::new("lock", "setpoint not finite"));
                    }
                }
                PeerBody::Status {
                    position,
                    setpoint,
                    last_action,
                    ..
                } => {
                    check_setpoint("position", position)?;
                    check_setpoint("setpoint", setpoint)?;
                    if *last_action >= 9 {
                        return Err(Invalid::new("last_action", format!("{last_action} ≥ 9")));
                    }
                }
            }
        }
        Ok(())
    }
}

impl Message for Report {
    const KIND: MessageKind = MessageKind::Report;
    const MAX_BYTES: usize = 256 * 1024;
    fn validate(&self) -> Result<(), Invalid> {
        match self {
            Report::Episodes(list) => {
                check_len("episodes", list.len(), MAX_ARENAS)?;
                for e in list {
                    check_finite("episode", &[e.coverage, e.min_distance_m, e.episode_return])?;
                }
                Ok(())
            }
            Report::Done {
                decision_steps_per_s,
                ..
            } => check_finite("rate", &[*decision_steps_per_s]),
        }
    }
}

impl Message for Control {
    const KIND: MessageKind = MessageKind::Control;
    const MAX_BYTES: usize = 64;
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DecodeError, decode, encode};

    fn event() -> ArenaEvent {
        ArenaEvent {
            arena: 3,
            seq: 17,
            kind: EventKind::Track,
            episode: 2,
            decision_step: 40,
            state: [0.1; 12],
            setpoint: [1.0, 2.0],
            neighbours: vec![
                Neighbour {
                    id: 0,
                    setpoint: [3.0, 2.0],
                },
                Neighbour {
                    id: 2,
                    setpoint: [1.0, 4.0],
                },
            ],
            targets: [[0.0, 0.0], [10.0, 5.0]],
            reward: -0.3,
            episode_ended: false,
        }
    }

    #[test]
    fn messages_round_trip() {
        let w = WorldToAgent {
            events: vec![event(), event()],
        };
        assert_eq!(decode::<WorldToAgent>(&encode(&w).unwrap()).unwrap(), w);
        let p = PeerBatch {
            from: 3,
            items: vec![PeerItem {
                arena: 1,
                episode: 0,
                body: PeerBody::Status {
                    episode: 0,
                    decision_step: 1,
                    position: [1.0, 1.0],
                    setpoint: [1.0, 1.2],
                    last_action: 4,
                    triggered: true,
                },
            }],
        };
        assert_eq!(decode::<PeerBatch>(&encode(&p).unwrap()).unwrap(), p);
    }

    #[test]
    fn invalid_fields_are_refused() {
        let mut e = event();
        e.state[4] = f64::INFINITY;
        assert!(encode(&WorldToAgent { events: vec![e] }).is_err());
        let mut e = event();
        e.neighbours[0].id = MAX_AGENTS as AgentId;
        assert!(encode(&WorldToAgent { events: vec![e] }).is_err());
        let mut e = event();
        e.neighbours[1].setpoint[0] = f64::NAN;
        assert!(encode(&WorldToAgent { events: vec![e] }).is_err());
        let too_many = WorldToAgent {
            events: vec![event(); MAX_ARENAS + 1],
        };
        assert!(encode(&too_many).is_err());
    }

    #[test]
    fn any_number_of_episode_reports_goes_out_in_messages_the_codec_takes() {
        let report = EpisodeReport {
            arena: 0,
            episode: 0,
            coverage: 50.0,
            interventions: 1,
            safety_violations: 0,
            collisions: 0,
            min_distance_m: 1.3,
            episode_return: 10.0,
            decision_steps: 100,
            arena_side: 1.0,
            target_band_top: 4.0,
        };
        let many = vec![report; 2 * MAX_ARENAS + 3];
        // The control: all of them in one message is refused.
        assert!(encode(&Report::Episodes(many.clone())).is_err());
        let messages = Report::episodes(&many);
        assert_eq!(messages.len(), 3);
        let mut sent = 0;
        for m in &messages {
            assert_eq!(decode::<Report>(&encode(m).unwrap()).unwrap(), *m);
            let Report::Episodes(list) = m else {
                unreachable!()
            };
            sent += list.len();
        }
        assert_eq!(sent, 2 * MAX_ARENAS + 3);
        assert!(Report::episodes(&[]).is_empty());
    }

    #[test]
    fn a_message_on_the_wrong_key_is_recognised() {
        let bytes = encode(&Control::Shutdown).unwrap();
        assert!(matches!(
            decode::<PeerBatch>(&bytes),
            Err(DecodeError::WrongKind { .. })
        ));
    }
}
