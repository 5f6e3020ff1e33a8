//! One test per transition of the lock, through its public API, on integer setpoints.

use swarmbridge_lock::{
    AbortReason, AgentId, AttemptId, BeginError, Claim, ConfigError, LockAgent, LockConfig,
    LockMessage, Output, Priority,
};

/// Grant validity 10, freeze lease 15.
const CONFIG: LockConfig = LockConfig {
    grant_validity_us: 10,
    freeze_lease_us: 15,
};

type Message = LockMessage<i32>;

fn agent(id: AgentId, setpoint: i32) -> LockAgent<i32> {
    LockAgent::new(id, CONFIG, setpoint).expect("the test config is valid")
}

/// The messages among `out`, in order.
fn sent(out: &[Output<i32>]) -> Vec<(AgentId, Message)> {
    out.iter()
        .filter_map(|o| match o {
            Output::Send { to, message } => Some((*to, *message)),
            _ => None,
        })
        .collect()
}

/// The outputs that are not sends.
fn events(out: &[Output<i32>]) -> Vec<Output<i32>> {
    out.iter()
        .filter(|o| !matches!(o, Output::Send { .. }))
        .cloned()
        .collect()
}

/// The one request `out` sends to `to`.
fn request_to(out: &[Output<i32>], to: AgentId) -> Message {
    let mut requests = sent(out)
        .into_iter()
        .filter(|&(t, m)| t == to && is_request(m));
    requests.next().map(|(_, m)| m).expect("a request")
}

fn is_request(message: Message) -> bool {
    matches!(message, LockMessage::Request { .. })
}

fn attempt_of(message: Message) -> AttemptId {
    match message {
        LockMessage::Request { attempt, .. }
        | LockMessage::Grant { attempt, .. }
        | LockMessage::Deny { attempt, .. }
        | LockMessage::Outcome { attempt, .. } => attempt,
    }
}

fn priority_of(message: Message) -> Priority {
    match message {
        LockMessage::Request { priority, .. } => priority,
        other => panic!("not a request: {other:?}"),
    }
}

/// Agent 0 at 0 asks 1 and 2 to let it move to 5, at time 0.
fn requesting() -> (LockAgent<i32>, AttemptId) {
    let mut a = agent(0, 0);
    let out = a.begin(0, 5, [1, 2]).expect("an idle agent may begin");
    (a, attempt_of(request_to(&out, 1)))
}

fn grant(attempt: AttemptId, setpoint: i32) -> Message {
    LockMessage::Grant { attempt, setpoint }
}

fn request(agent: AgentId, seq: u32, stamp: u64, current: i32, proposed: i32) -> Message {
    LockMessage::Request {
        attempt: AttemptId { agent, seq },
        priority: Priority { stamp, agent },
        current,
        proposed,
    }
}

fn outcome(agent: AgentId, seq: u32, committed: bool, setpoint: i32) -> Message {
    LockMessage::Outcome {
        attempt: AttemptId { agent, seq },
        committed,
        setpoint,
    }
}

fn claim(a: &LockAgent<i32>, of: AgentId) -> Option<Claim<i32>> {
    a.claims().find(|&(id, _)| id == of).map(|(_, c)| c)
}

#[test]
fn a_config_whose_freeze_does_not_outlast_the_grant_is_refused() {
    let bad = LockConfig {
        grant_validity_us: 10,
        freeze_lease_us: 10,
    };
    assert_eq!(
        LockAgent::new(0, bad, 0).unwrap_err(),
        ConfigError::LeaseNotLonger {
            validity_us: 10,
            lease_us: 10
        }
    );
    let zero = LockConfig {
        grant_validity_us: 0,
        freeze_lease_us: 5,
    };
    assert_eq!(zero.validate().unwrap_err(), ConfigError::ZeroValidity);
    assert_eq!(CONFIG.validate(), Ok(CONFIG));
}

#[test]
fn begin_requests_every_neighbour_once_with_the_current_and_proposed_setpoints() {
    let mut a = agent(0, 0);
    let out = a.begin(3, 5, [2, 1, 0, 2]).unwrap();
    let to: Vec<AgentId> = sent(&out).iter().map(|&(to, _)| to).collect();
    assert_eq!(to, [1, 2]);
    let attempt = AttemptId { agent: 0, seq: 0 };
    let expected = LockMessage::Request {
        attempt,
        priority: Priority { stamp: 1, agent: 0 },
        current: 0,
        proposed: 5,
    };
    assert!(sent(&out).iter().all(|&(_, m)| m == expected));
    assert!(events(&out).is_empty());
    assert_eq!(a.live_attempt(), Some(attempt));
    assert_eq!(a.next_deadline(), Some(13), "valid for 10 from sending");
    assert_eq!(a.begin(4, 6, [1]).unwrap_err(), BeginError::AttemptLive);
}

#[test]
fn without_neighbours_an_attempt_goes_straight_to_check() {
    let mut a = agent(0, 0);
    let out = a.begin(0, 5, []).unwrap();
    let attempt = AttemptId { agent: 0, seq: 0 };
    assert_eq!(
        out,
        [Output::Check {
            attempt,
            grants: vec![]
        }]
    );
    assert_eq!(
        a.resolve(1, true),
        [Output::Committed {
            attempt,
            setpoint: 5
        }]
    );
    assert_eq!(a.setpoint(), 5);
}

#[test]
fn once_every_neighbour_granted_the_driver_checks_against_the_granted_setpoints() {
    let (mut a, attempt) = requesting();
    assert!(a.handle(1, 2, grant(attempt, 9)).is_empty());
    let out = a.handle(2, 1, grant(attempt, 7));
    assert_eq!(
        out,
        [Output::Check {
            attempt,
            grants: vec![(1, 7), (2, 9)]
        }]
    );
    assert_eq!(
        claim(&a, 1),
        Some(Claim::settled(7)),
        "a granter is frozen where it said"
    );
}

#[test]
fn a_commit_moves_and_releases_every_neighbour() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    a.handle(1, 2, grant(attempt, 9));
    let out = a.resolve(2, true);
    let released = LockMessage::Outcome {
        attempt,
        committed: true,
        setpoint: 5,
    };
    assert_eq!(sent(&out), [(1, released), (2, released)]);
    assert_eq!(
        events(&out),
        [Output::Committed {
            attempt,
            setpoint: 5
        }]
    );
    assert_eq!(
        (a.setpoint(), a.live_attempt(), a.next_deadline()),
        (5, None, None)
    );
}

#[test]
fn a_blocked_attempt_keeps_the_setpoint_and_releases_every_neighbour() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    a.handle(1, 2, grant(attempt, 9));
    let out = a.resolve(2, false);
    let released = LockMessage::Outcome {
        attempt,
        committed: false,
        setpoint: 0,
    };
    assert_eq!(sent(&out), [(1, released), (2, released)]);
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Blocked
        }]
    );
    assert_eq!(a.setpoint(), 0);
}

#[test]
fn grants_expire_validity_after_the_requests_were_sent_and_then_nothing_commits() {
    let (mut a, attempt) = requesting();
    a.handle(9, 1, grant(attempt, 7));
    a.handle(9, 2, grant(attempt, 9));
    let out = a.resolve(10, true);
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Timeout
        }]
    );
    assert_eq!(sent(&out).len(), 2, "the timeout releases every neighbour");
    assert_eq!(a.setpoint(), 0);
}

#[test]
fn a_wait_for_grants_times_out_at_the_validity_deadline() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    assert!(a.tick(9).is_empty());
    let out = a.tick(10);
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Timeout
        }]
    );
    let released = LockMessage::Outcome {
        attempt,
        committed: false,
        setpoint: 0,
    };
    assert_eq!(sent(&out), [(1, released), (2, released)]);
    assert!(a.may_begin(10));
}

#[test]
fn a_granter_answers_with_its_setpoint_and_freezes_it() {
    let mut b = agent(1, 7);
    let out = b.handle(4, 0, request(0, 0, 1, 0, 5));
    let attempt = AttemptId { agent: 0, seq: 0 };
    assert_eq!(
        out,
        [Output::Send {
            to: 0,
            message: grant(attempt, 7)
        }]
    );
    assert!(!b.may_change_setpoint(4));
    assert_eq!(b.begin(4, 8, [0]).unwrap_err(), BeginError::Frozen);
    assert_eq!(b.freezes(4).collect::<Vec<_>>(), [(attempt, 19)]);
    assert_eq!(b.next_deadline(), Some(19));
    assert_eq!(
        claim(&b, 0),
        Some(Claim {
            setpoint: 0,
            pending: Some(5)
        })
    );
}

#[test]
fn an_outcome_releases_the_freeze_and_settles_the_claim() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    assert!(b.handle(3, 0, outcome(0, 0, true, 5)).is_empty());
    assert!(b.may_change_setpoint(3) && b.may_begin(3));
    assert_eq!(claim(&b, 0), Some(Claim::settled(5)));
    assert_eq!(b.next_deadline(), None);
}

#[test]
fn a_lapsed_freeze_keeps_the_conservative_claim_until_the_requester_is_heard_again() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    assert!(b.tick(14).is_empty());
    assert!(!b.may_change_setpoint(14));
    b.tick(15);
    assert!(b.may_change_setpoint(15));
    assert_eq!(
        claim(&b, 0),
        Some(Claim {
            setpoint: 0,
            pending: Some(5)
        })
    );
    b.handle(20, 0, outcome(0, 0, false, 0));
    assert_eq!(
        claim(&b, 0),
        Some(Claim::settled(0)),
        "a late outcome is still news"
    );
}

#[test]
fn stale_and_duplicate_messages_from_a_requester_are_ignored() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 1, 1, 0, 5));
    assert!(
        b.handle(1, 0, request(0, 1, 1, 0, 5)).is_empty(),
        "duplicate"
    );
    assert!(
        b.handle(1, 0, request(0, 0, 1, 0, 3)).is_empty(),
        "older attempt"
    );
    b.handle(1, 0, outcome(0, 0, false, 0));
    assert!(
        !b.may_change_setpoint(1),
        "an older attempt's outcome releases nothing"
    );
    assert_eq!(
        claim(&b, 0),
        Some(Claim {
            setpoint: 0,
            pending: Some(5)
        })
    );
}

#[test]
fn a_request_overtaken_by_its_own_outcome_is_not_granted() {
    let mut b = agent(1, 7);
    b.handle(0, 0, outcome(0, 0, false, 0));
    assert!(b.handle(1, 0, request(0, 0, 1, 0, 5)).is_empty());
    assert!(b.may_change_setpoint(1));
    assert_eq!(claim(&b, 0), Some(Claim::settled(0)));
}

#[test]
fn a_newer_attempt_supersedes_the_freeze_of_an_older_one() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    b.handle(5, 0, request(0, 1, 1, 0, 4));
    assert_eq!(
        b.freezes(5).collect::<Vec<_>>(),
        [(AttemptId { agent: 0, seq: 1 }, 20)]
    );
    assert_eq!(
        claim(&b, 0),
        Some(Claim {
            setpoint: 0,
            pending: Some(4)
        })
    );
}

#[test]
fn several_requesters_share_one_freeze_until_every_outcome_is_in() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    b.handle(0, 2, request(2, 0, 1, 12, 10));
    b.handle(1, 0, outcome(0, 0, true, 5));
    assert!(!b.may_change_setpoint(1));
    b.handle(2, 2, outcome(2, 0, false, 12));
    assert!(b.may_change_setpoint(2));
}

#[test]
fn an_older_request_preempts_a_younger_attempt_which_releases_its_neighbours() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    let out = a.handle(2, 2, request(2, 0, 0, 12, 10));
    let released = LockMessage::Outcome {
        attempt,
        committed: false,
        setpoint: 0,
    };
    let granted = grant(AttemptId { agent: 2, seq: 0 }, 0);
    assert_eq!(sent(&out), [(1, released), (2, released), (2, granted)]);
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Preempted { by: 2 }
        }]
    );
    assert!(
        !a.may_change_setpoint(2),
        "the preempted agent is now frozen for the older one"
    );
}

#[test]
fn a_preempted_checking_attempt_can_no_longer_be_resolved() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    a.handle(1, 2, grant(attempt, 9));
    a.handle(2, 2, request(2, 0, 0, 12, 10));
    assert!(a.resolve(3, true).is_empty());
    assert_eq!(a.setpoint(), 0);
}

#[test]
fn a_younger_request_is_denied_by_an_agent_mid_attempt() {
    let (mut a, attempt) = requesting();
    let out = a.handle(1, 2, request(2, 0, 5, 12, 10));
    let denied = AttemptId { agent: 2, seq: 0 };
    assert_eq!(
        out,
        [Output::Send {
            to: 2,
            message: LockMessage::Deny {
                attempt: denied,
                holder: attempt
            }
        }]
    );
    assert_eq!(a.live_attempt(), Some(attempt));
    assert_eq!(
        claim(&a, 2),
        Some(Claim::settled(12)),
        "it cannot move without our grant"
    );
}

#[test]
fn equal_stamps_go_to_the_smaller_id() {
    let (mut a, _) = requesting();
    let out = a.handle(1, 2, request(2, 0, 1, 12, 10));
    assert!(matches!(sent(&out)[..], [(2, LockMessage::Deny { .. })]));
    let mut c = agent(2, 12);
    let mine = c.begin(0, 10, [0]).unwrap();
    assert_eq!(
        priority_of(request_to(&mine, 0)),
        Priority { stamp: 1, agent: 2 }
    );
    let out = c.handle(1, 0, request(0, 0, 1, 0, 5));
    assert!(matches!(
        events(&out)[..],
        [Output::Aborted {
            reason: AbortReason::Preempted { by: 0 },
            ..
        }]
    ));
}

#[test]
fn a_denied_requester_releases_the_others_and_yields_to_the_denier_until_it_hears_of_it() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    let holder = AttemptId { agent: 2, seq: 4 };
    let out = a.handle(2, 2, LockMessage::Deny { attempt, holder });
    let released = LockMessage::Outcome {
        attempt,
        committed: false,
        setpoint: 0,
    };
    assert_eq!(
        sent(&out),
        [(1, released)],
        "the denier holds nothing to release"
    );
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Denied { by: 2 }
        }]
    );
    assert_eq!(
        a.begin(3, 5, [1, 2]).unwrap_err(),
        BeginError::Yielding { to: 2 }
    );
    assert_eq!(a.next_deadline(), Some(12));
    a.handle(4, 2, outcome(2, 4, true, 10));
    assert!(a.may_begin(4), "the holder is over");
}

#[test]
fn a_yield_ends_when_the_holder_requests_or_after_one_validity() {
    let (mut a, attempt) = requesting();
    let holder = AttemptId { agent: 2, seq: 0 };
    a.handle(2, 2, LockMessage::Deny { attempt, holder });
    assert!(!a.may_begin(11));
    assert!(a.may_begin(12));
    a.tick(12);
    assert_eq!(a.next_deadline(), None);

    let (mut a, attempt) = requesting();
    a.handle(2, 2, LockMessage::Deny { attempt, holder });
    a.handle(3, 2, request(2, 0, 0, 12, 10));
    assert_eq!(
        a.begin(3, 5, [1, 2]).unwrap_err(),
        BeginError::Frozen,
        "no longer yielding"
    );
}

#[test]
fn a_denial_naming_an_attempt_already_over_needs_no_yield() {
    let mut a = agent(0, 0);
    let out = a.begin(0, 5, [2]).unwrap();
    let mine = attempt_of(request_to(&out, 2));
    a.handle(1, 2, outcome(2, 3, false, 12));
    a.handle(
        2,
        2,
        LockMessage::Deny {
            attempt: mine,
            holder: AttemptId { agent: 2, seq: 3 },
        },
    );
    assert!(a.may_begin(2));
}

#[test]
fn a_retry_keeps_its_priority_and_a_new_update_gets_a_younger_one() {
    let mut a = agent(0, 0);
    let first = a.begin(0, 5, [1]).unwrap();
    let old = priority_of(request_to(&first, 1));
    a.handle(1, 1, request(1, 0, 7, 9, 8)); // denied: a's attempt is older; a hears stamp 7
    a.tick(10); // timeout
    let retry = a.begin(10, 5, [1]).unwrap();
    assert_eq!(
        priority_of(request_to(&retry, 1)),
        old,
        "the pending update ages"
    );
    let attempt = attempt_of(request_to(&retry, 1));
    a.handle(11, 1, grant(attempt, 9));
    a.resolve(11, true);
    let next = a.begin(12, 6, [1]).unwrap();
    let new = priority_of(request_to(&next, 1));
    assert_eq!(
        new,
        Priority { stamp: 8, agent: 0 },
        "younger than anything heard of"
    );
}

#[test]
fn late_duplicate_and_unsolicited_grants_change_nothing() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    assert!(a.handle(1, 1, grant(attempt, 7)).is_empty(), "duplicate");
    assert!(
        a.handle(1, 3, grant(attempt, 1)).is_empty(),
        "never requested"
    );
    let other = AttemptId { agent: 0, seq: 9 };
    assert!(
        a.handle(1, 2, grant(other, 9)).is_empty(),
        "another attempt"
    );
    a.tick(10);
    assert!(
        a.handle(11, 2, grant(attempt, 9)).is_empty(),
        "after the abort"
    );
    assert_eq!(a.live_attempt(), None);
}

#[test]
fn messages_that_misname_their_sender_are_ignored() {
    let mut b = agent(1, 7);
    assert!(b.handle(0, 2, request(0, 0, 1, 0, 5)).is_empty());
    let (mut a, attempt) = requesting();
    let holder = AttemptId { agent: 1, seq: 0 };
    assert!(
        a.handle(1, 3, LockMessage::Deny { attempt, holder })
            .is_empty()
    );
    a.handle(1, 1, grant(attempt, 7));
    assert!(
        a.handle(1, 1, LockMessage::Deny { attempt, holder })
            .is_empty(),
        "it granted"
    );
    assert_eq!(a.live_attempt(), Some(attempt));
}

#[test]
fn a_lost_neighbour_aborts_an_attempt_only_if_its_grant_is_missing() {
    let (mut a, attempt) = requesting();
    a.handle(1, 1, grant(attempt, 7));
    assert!(
        a.neighbour_lost(2, 1).is_empty(),
        "its grant holds: its lease outlasts validity"
    );
    let out = a.neighbour_lost(3, 2);
    let reason = AbortReason::NeighbourLost { id: 2 };
    assert_eq!(events(&out), [Output::Aborted { attempt, reason }]);
}

#[test]
fn a_lost_requester_keeps_its_freeze_until_the_lease_runs_out() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    assert!(b.neighbour_lost(1, 0).is_empty());
    assert!(
        !b.may_change_setpoint(1),
        "liveliness can be wrong; the requester may commit"
    );
    b.tick(15);
    assert!(b.may_change_setpoint(15));
}

#[test]
fn every_call_first_lets_expired_deadlines_expire() {
    let (mut a, attempt) = requesting();
    let out = a.handle(10, 1, grant(attempt, 7));
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Timeout
        }]
    );
    let (mut a, attempt) = requesting();
    let out = a.handle(12, 2, request(2, 0, 9, 12, 10));
    assert_eq!(
        events(&out),
        [Output::Aborted {
            attempt,
            reason: AbortReason::Timeout
        }]
    );
    assert!(matches!(
        sent(&out).last(),
        Some((2, LockMessage::Grant { .. }))
    ));
}

#[test]
fn the_next_deadline_is_the_earliest_of_validity_freeze_and_yield() {
    let mut b = agent(1, 7);
    b.handle(0, 0, request(0, 0, 1, 0, 5));
    b.handle(2, 2, request(2, 0, 1, 12, 10));
    assert_eq!(b.next_deadline(), Some(15));
    b.tick(15);
    assert_eq!(b.next_deadline(), Some(17));
    b.tick(17);
    let out = b.begin(20, 8, [0]).unwrap();
    assert!(!out.is_empty());
    assert_eq!(b.next_deadline(), Some(30));
}

#[test]
fn the_default_setpoint_is_the_wire_setpoint() {
    let mut a: LockAgent = LockAgent::new(0, CONFIG, [0.0, 0.0]).unwrap();
    let out = a.begin(0, [1.0, 2.0], []).unwrap();
    assert!(matches!(out[..], [Output::Check { .. }]));
    let out = a.resolve(1, true);
    assert!(matches!(out[..], [Output::Committed { setpoint: [x, y], .. }] if x > 0.5 && y > 1.5));
}
