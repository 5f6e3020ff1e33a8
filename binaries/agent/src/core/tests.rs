//! The agent core on its own: decisions, steps, blocks and transitions.

use super::*;
use swarmbridge_lock::LockConfig;
use swarmbridge_protocol::lock::LockMessage;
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

fn event(kind: EventKind, seq: u32, setpoint: Setpoint, neighbours: Vec<AgentId>) -> ArenaEvent {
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
        neighbours,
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
        &event(EventKind::Decide, 1, [2.0, 2.0], vec![]),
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
        &event(EventKind::Track, 2, [2.0, 2.0], vec![]),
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
        &event(EventKind::Decide, 1, [2.0, 2.0], vec![1]),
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

fn track_with_one_neighbour(neighbour_at: Setpoint, item_episode: u32) -> Outbox {
    let sh = shared(0);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    // A target point 1 m east, set through a decision with the neighbour's status in hand.
    a.on_event(
        &sh,
        0,
        &event(EventKind::Decide, 1, [0.0, 0.0], vec![1]),
        &mut out,
    );
    a.tick(&sh, 2000, &mut out);
    act_slot(&mut a, &sh, &mut out);
    a.target_point = Vector2::new(1.0, 0.0);
    out = Outbox::default();
    a.on_event(
        &sh,
        10,
        &event(EventKind::Track, 2, [0.0, 0.0], vec![1]),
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
    let mut out = track_with_one_neighbour([1.1, 0.0], 0);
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
    let mut out = track_with_one_neighbour([6.0, 0.0], 0);
    let reply = out.world.pop().unwrap();
    assert!(!reply.blocked);
    assert!(reply.setpoint[0] > 0.1);
}

#[test]
fn each_decision_becomes_a_transition_when_its_reward_arrives() {
    let sh = shared(0);
    let mut a = ArenaAgent::new(&sh, 0);
    let mut out = Outbox::default();
    let mut decide = |step: u32, episode: u32, ended: bool, reward: f64| {
        let mut e = event(EventKind::Decide, step + 1, [2.0, 2.0], vec![]);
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
    let out = track_with_one_neighbour([6.0, 0.0], 7);
    assert!(
        out.world.is_empty(),
        "the stale grant did not complete the attempt"
    );
}
