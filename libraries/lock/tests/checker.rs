//! Exhaustive interleaving checks of the neighbour lock on toy swarms (DESIGN §5, Assumption 3):
//! every reachable state of small scopes, with lost and duplicated messages, crashes, false
//! liveliness reports and lease expiries, is checked for safety, no deadlock, bounded waits and
//! progress; a sabotaged lock must be caught. `--nocapture` prints the state counts.

#![allow(clippy::unwrap_used)]

// The model serves exploratory scopes beyond these too.
#[allow(dead_code)]
mod model;

use model::explore::{Property, explore};
use model::scope::{Channels, Faults, LostRule, Sabotage, Scope};
use swarmbridge_lock::AgentId;

fn path(n: AgentId) -> Vec<(AgentId, AgentId)> {
    (1..n).map(|b| (b - 1, b)).collect()
}

fn complete(n: AgentId) -> Vec<(AgentId, AgentId)> {
    (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .collect()
}

/// Three agents on a line, each with one move toward its neighbours.
fn three(faults: Faults, attempts: Option<u8>) -> Scope {
    Scope {
        name: "3 agents",
        start: vec![0, 4, 8],
        moves: vec![vec![2], vec![3], vec![5]],
        edges: path(3),
        channels: Channels::Fifo,
        faults,
        attempts,
        deferred_resolve: true,
        sabotage: None,
        lost: LostRule::Request,
    }
}

fn check(scope: &Scope) {
    let t = std::time::Instant::now();
    match explore(scope) {
        Ok(r) => println!(
            "{}: {} states, {} transitions, {:.1} s",
            scope.name,
            r.states,
            r.transitions,
            t.elapsed().as_secs_f64()
        ),
        Err(v) => panic!(
            "{}: {:?} violated: {}\ntrace: {:?}",
            scope.name, v.property, v.detail, v.trace
        ),
    }
}

#[test]
fn three_agents_fault_free() {
    check(&Scope {
        name: "3 agents, fault-free",
        ..three(Faults::NONE, None)
    });
}

#[test]
fn three_agents_with_lease_expiries() {
    let faults = Faults {
        timeouts: true,
        ..Faults::NONE
    };
    check(&Scope {
        name: "3 agents, timeouts",
        ..three(faults, Some(1))
    });
}

#[test]
fn three_agents_with_a_lost_message() {
    let faults = Faults {
        drops: 1,
        timeouts: true,
        ..Faults::NONE
    };
    check(&Scope {
        name: "3 agents, a drop",
        ..three(faults, Some(1))
    });
}

#[test]
fn three_agents_with_a_crash() {
    let faults = Faults {
        crashes: 1,
        timeouts: true,
        ..Faults::NONE
    };
    check(&Scope {
        name: "3 agents, a crash",
        ..three(faults, Some(1))
    });
}

/// Four agents: the two inner ones contend with two neighbours each.
#[test]
fn four_agents_in_a_line_fault_free() {
    check(&Scope {
        name: "4 agents in a line, fault-free",
        start: vec![0, 4, 8, 12],
        moves: vec![vec![2], vec![3], vec![9], vec![10]],
        edges: path(4),
        ..three(Faults::NONE, None)
    });
}

/// Three agents, all neighbours of each other (every pair contends), with lease expiries.
#[test]
fn three_agents_all_neighbours_with_lease_expiries() {
    let faults = Faults {
        timeouts: true,
        ..Faults::NONE
    };
    check(&Scope {
        name: "3 agents, complete, timeouts",
        edges: complete(3),
        ..three(faults, Some(1))
    });
}

/// Every fault kind at once (a drop, a duplicate, a crash, a false liveliness report, expiries):
/// minutes, not seconds, so not in every test run: `cargo test -p swarmbridge-lock --test checker
/// -- --ignored --nocapture`.
#[test]
#[ignore = "minutes of exploration"]
fn three_agents_all_neighbours_every_fault() {
    check(&Scope {
        name: "3 agents, complete, every fault",
        edges: complete(3),
        ..three(Faults::ALL, Some(1))
    });
}

/// The checker can fail: a granter that moves while it has granted is caught.
#[test]
fn a_sabotaged_lock_is_caught() {
    let scope = Scope {
        sabotage: Some(Sabotage::MoveWhileFrozen),
        ..three(Faults::NONE, None)
    };
    let violation = explore(&scope).expect_err("the sabotage must be found");
    assert_eq!(violation.property, Property::Safety, "{}", violation.detail);
}
