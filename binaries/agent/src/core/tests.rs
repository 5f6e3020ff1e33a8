//! The agent core on its own: decisions, steps, blocks and transitions.

use super::*;
use swarmbridge_lock::LockConfig;
use swarmbridge_protocol::lock::{AttemptId, LockMessage, Priority};
use swarmbridge_safety::PairTest;
use swarmbridge_task::policy::{Policy, SlotHeuristic};
use swarmbridge_uav::{Design, ModelConfig};

fn shared(id: AgentId) -> Shared {
    let task = TaskConfig::default();
    let design = Design::new(ModelConfig::default()).unwrap();
    Shared {
        id,
        sets: SetGeometry::new(&design, PairTest::Projected, task.setpoint_z()),
        layout: ObservationLayout::new(&task),
        lock: LockConfig {
            grant_validity_us: 1000,
            freeze_lease_us: 2000,
        },
        status_wait_us: 1000,
        record_transitions: true,
        task,
    }
}

/// Completes a waiting decision the way the process does, with the slot heuristic.
fn act_slot(a: &mut ArenaAgent, sh: &Shared, out: &mut Outbox) {
    if let Some(input) = a.decision(sh) {
        let action = SlotHeuristic.act(&input);
        a.act(sh, action, 0, false, out);
    }
}

/// Where the tests' neighbours are when nothing puts them elsewhere: far from the origin.
const AWAY: Setpoint = [6.0, 0.0];

/// An event with `neighbours` at the setpoints the world flies them to.
fn event(
    kind: EventKind,
    seq: u32,
    setpoint: Setpoint,
    neighbours: &[(AgentId, Setpoint)],
) -> ArenaEvent {
    let mut state = [0.0; 12];
    state[1] = setpoint[0];
    state[3] = setpoint[1];
    state[5] = -10.0;
    ArenaEvent {
        arena: 0,
        seq,
        kind,
        episode: 0,
        decision_step: if kind == EventKind::Decide { 0 } else { 1 },
        state,
        setpoint,
        neighbours: neighbours
            .iter()
            .map(|&(id, setpoint)| Neighbour { id, setpoint })
            .collect(),
        targets: [[0.0, 0.0], [12.0, 0.0]],
        reward: 0.0,
        episode_ended: false,
    }
}

#[test]
fn a_lone_agent_decides_at_once_and_commits_its_step() {
    let sh = shared(0);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    a.on_event(
        &sh,
        0,
        &event(EventKind::Decide, 1, [2.0, 2.0], &[]),
        &mut out,
    );
    act_slot(&mut a, &sh, &mut out);
    assert_eq!(out.world.len(), 1, "no neighbour to wait for");
    let decided = out.world.pop().unwrap();
    assert_eq!(decided.seq, 1);
    if decided.wake == Wake::NextDecision {
        return; // The slot heuristic chose to stay: nothing to track.
    }
    a.on_event(
        &sh,
        10,
        &event(EventKind::Track, 2, [2.0, 2.0], &[]),
        &mut out,
    );
    let tracked = out.world.pop().unwrap();
    assert_eq!(
        (tracked.seq, tracked.wake, tracked.blocked),
        (2, Wake::InnerSet, false)
    );
    assert_ne!(tracked.setpoint, [2.0, 2.0], "the step was committed");
    assert!(out.peers.is_empty());
}

#[test]
fn a_decision_waits_for_the_neighbours_status_but_not_forever() {
    let sh = shared(0);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    a.on_event(
        &sh,
        0,
        &event(EventKind::Decide, 1, [2.0, 2.0], &[(1, AWAY)]),
        &mut out,
    );
    assert!(out.world.is_empty(), "waits for agent 1's status");
    assert!(
        matches!(out.peers[&1][0].body, PeerBody::Status { .. }),
        "and sends its own"
    );
    a.tick(&sh, 500, &mut out);
    assert!(a.decision(&sh).is_none());
    a.tick(&sh, 1000, &mut out);
    act_slot(&mut a, &sh, &mut out);
    assert_eq!(
        out.world.len(),
        1,
        "decides without it once the wait is over"
    );
}

/// Agent `me` at the origin with one neighbour, its decision made, its target point 1 m east.
fn ready_to_track(me: AgentId, neighbour: AgentId) -> (Shared, ArenaAgent) {
    let sh = shared(me);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    // The target point is set through a decision, made once the status wait is over.
    a.on_event(
        &sh,
        0,
        &event(EventKind::Decide, 1, [0.0, 0.0], &[(neighbour, AWAY)]),
        &mut out,
    );
    a.tick(&sh, 2000, &mut out);
    act_slot(&mut a, &sh, &mut out);
    a.target_point = Vector2::new(1.0, 0.0);
    (sh, a)
}

/// A step tried with neighbour 1 granting at `neighbour_at`, the world flying it to `applied`.
fn track_with_one_neighbour(
    neighbour_at: Setpoint,
    applied: Setpoint,
    item_episode: u32,
) -> Outbox {
    let (sh, mut a) = ready_to_track(0, 1);
    let mut out = Outbox::default();
    a.on_event(
        &sh,
        10,
        &event(EventKind::Track, 2, [0.0, 0.0], &[(1, applied)]),
        &mut out,
    );
    let request = out.peers.remove(&1).unwrap().remove(0);
    let PeerBody::Lock(LockMessage::Request { attempt, .. }) = request.body else {
        panic!("{request:?}")
    };
    let grant = PeerItem {
        arena: 0,
        episode: item_episode,
        body: PeerBody::Lock(LockMessage::Grant {
            attempt,
            setpoint: neighbour_at,
        }),
    };
    a.on_peer(&sh, 20, 1, &grant, &mut out);
    out
}

#[test]
fn a_close_neighbour_blocks_the_step_and_is_recorded() {
    let mut out = track_with_one_neighbour([1.1, 0.0], [1.1, 0.0], 0);
    let reply = out.world.pop().unwrap();
    assert_eq!(
        (reply.wake, reply.blocked, reply.setpoint),
        (Wake::NeighbourChange, true, [0.0, 0.0])
    );
    let outcome = &out.peers[&1][0].body;
    assert!(
        matches!(
            outcome,
            PeerBody::Lock(LockMessage::Outcome {
                committed: false,
                ..
            })
        ),
        "{outcome:?}"
    );
}

#[test]
fn a_distant_neighbour_lets_the_step_commit() {
    let mut out = track_with_one_neighbour(AWAY, AWAY, 0);
    let reply = out.world.pop().unwrap();
    assert!(!reply.blocked);
    assert!(reply.setpoint[0] > 0.1);
}

/// A neighbour whose last commit has not reached the world grants at its new setpoint while the
/// world still flies its UAV to the old one: the step is checked against both.
#[test]
fn a_neighbour_the_world_still_flies_elsewhere_blocks_there_too() {
    let mut out = track_with_one_neighbour(AWAY, [1.1, 0.0], 0);
    let reply = out.world.pop().unwrap();
    assert_eq!(
        (reply.wake, reply.blocked, reply.setpoint),
        (Wake::NeighbourChange, true, [0.0, 0.0])
    );
    // The negative control: the same grant, the world flying the UAV there too, commits.
    let mut out = track_with_one_neighbour(AWAY, AWAY, 0);
    let reply = out.world.pop().unwrap();
    assert!(!reply.blocked);
    assert!(reply.setpoint[0] > 0.1, "the step was committed");
}

#[test]
fn each_decision_becomes_a_transition_when_its_reward_arrives() {
    let sh = shared(0);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    let mut decide = |step: u32, episode: u32, ended: bool, reward: f64| {
        let mut e = event(EventKind::Decide, step + 1, [2.0, 2.0], &[]);
        (e.decision_step, e.episode, e.episode_ended, e.reward) = (step, episode, ended, reward);
        a.on_event(&sh, 0, &e, &mut out);
        act_slot(&mut a, &sh, &mut out);
        out.transitions.len()
    };
    assert_eq!(decide(0, 0, false, 0.0), 0, "no reward yet");
    decide(1, 0, false, 0.5);
    decide(2, 0, false, 100.0);
    // The world ended episode 0 after step 2 and starts episode 1.
    decide(0, 1, true, -1.0);
    // A gap: step 5 of episode 1 follows step 0; its reward is not step 0's.
    decide(5, 1, false, 7.0);
    let got: Vec<_> = out
        .transitions
        .iter()
        .map(|t| (t.episode, t.decision_step, t.reward, t.last))
        .collect();
    assert_eq!(
        got,
        [(0, 0, 0.5, false), (0, 1, 100.0, false), (0, 2, -1.0, true)]
    );
    let t = &out.transitions[0];
    assert_eq!(
        t.nodes.len(),
        sh.layout.max_nodes() * sh.layout.node_features()
    );
    assert_eq!(t.mask & 0b11, 0b11, "itself, and T1 2.8 m away");
}

#[test]
fn lock_messages_of_another_episode_are_dropped() {
    let out = track_with_one_neighbour(AWAY, AWAY, 7);
    assert!(
        out.world.is_empty(),
        "the stale grant did not complete the attempt"
    );
}

fn lock_item(body: LockMessage) -> PeerItem {
    PeerItem {
        arena: 0,
        episode: 0,
        body: PeerBody::Lock(body),
    }
}

/// Agent `me` grants neighbour `other`'s request to move from `at` to `proposed`; then `other`
/// falls silent (no outcome), liveliness reports it gone, the freeze lapses, and `me` tracks a
/// step: the agent, and what it sent for the step.
fn track_past_a_lost_requester(
    me: AgentId,
    other: AgentId,
    at: Setpoint,
    proposed: Setpoint,
) -> (ArenaAgent, Outbox) {
    let (sh, mut a) = ready_to_track(me, other);
    let mut out = Outbox::default();
    let request = lock_item(LockMessage::Request {
        attempt: AttemptId {
            agent: other,
            seq: 0,
        },
        priority: Priority {
            stamp: 1,
            agent: other,
        },
        current: at,
        proposed,
    });
    a.on_peer(&sh, 2100, other, &request, &mut out);
    let granted = &out.peers[&other][0].body;
    assert!(
        matches!(granted, PeerBody::Lock(LockMessage::Grant { .. })),
        "{granted:?}"
    );
    a.neighbour_lost(&sh, 2200, other, &mut out);
    // Past the freeze lease (2000 µs).
    let mut out = Outbox::default();
    let track = event(EventKind::Track, 2, [0.0, 0.0], &[(other, at)]);
    a.on_event(&sh, 5000, &track, &mut out);
    (a, out)
}

#[test]
fn a_lost_neighbour_of_higher_id_is_passed_at_its_claim() {
    let (_, mut out) = track_past_a_lost_requester(0, 1, [6.0, 0.0], [5.0, 0.0]);
    assert!(out.peers.is_empty(), "the lost neighbour is not requested");
    let reply = out.world.pop().unwrap();
    assert!(!reply.blocked);
    assert!(reply.setpoint[0] > 0.1, "the step was committed");

    // Its claim is an obstacle: the setpoint it proposed, whose outcome never came, blocks.
    let (a, mut out) = track_past_a_lost_requester(0, 1, [6.0, 0.0], [1.1, 0.0]);
    assert!(out.peers.is_empty());
    let reply = out.world.pop().unwrap();
    assert_eq!(
        (reply.wake, reply.blocked, reply.setpoint),
        (Wake::NeighbourChange, true, [0.0, 0.0])
    );
    assert_eq!(a.blocked_by, 1 << 1, "and is recorded as the blocker");
}

#[test]
fn a_lost_neighbour_of_lower_id_or_never_heard_from_still_stalls() {
    let stalled = |mut out: Outbox| {
        assert!(out.peers.is_empty(), "nothing requested");
        let reply = out.world.pop().unwrap();
        assert_eq!(
            (reply.wake, reply.blocked, reply.setpoint),
            (Wake::NeighbourChange, false, [0.0, 0.0])
        );
    };
    // Agent 0 may move without agent 1, so agent 1 must not move without agent 0.
    let (_, out) = track_past_a_lost_requester(1, 0, [6.0, 0.0], [5.0, 0.0]);
    stalled(out);

    let (sh, mut a) = ready_to_track(0, 1);
    let mut out = Outbox::default();
    a.neighbour_lost(&sh, 2200, 1, &mut out);
    let track = event(EventKind::Track, 2, [0.0, 0.0], &[(1, AWAY)]);
    let mut out = Outbox::default();
    a.on_event(&sh, 2300, &track, &mut out);
    stalled(out);
}

#[test]
fn a_lost_neighbour_heard_from_again_is_requested_again() {
    let (sh, mut a) = ready_to_track(1, 0);
    let mut out = Outbox::default();
    a.neighbour_lost(&sh, 2100, 0, &mut out);
    let outcome = lock_item(LockMessage::Outcome {
        attempt: AttemptId { agent: 0, seq: 0 },
        committed: false,
        setpoint: [6.0, 0.0],
    });
    a.on_peer(&sh, 2200, 0, &outcome, &mut out);
    let track = event(EventKind::Track, 2, [0.0, 0.0], &[(0, AWAY)]);
    let mut out = Outbox::default();
    a.on_event(&sh, 2300, &track, &mut out);
    let request = &out.peers[&0][0].body;
    assert!(
        matches!(request, PeerBody::Lock(LockMessage::Request { .. })),
        "{request:?}"
    );
}
