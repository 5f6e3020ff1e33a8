//! Exhaustive interleaving checks of the neighbour lock (DESIGN §5, Assumption 3) on toy swarms of
//! three and four agents; see `model` for the world and the properties. `--nocapture` prints the
//! state count of every scope.
//!
//! Scopes are kept to about a million states each (seconds in a debug build): fault-free scopes
//! run unbounded attempts (a finite exploration then proves no run retries for ever), scopes with
//! faults bound them. Larger swarms with more of every fault are covered by seeded random walks
//! through the same model, which check the same properties but not every run.

mod model;

use model::explore::{Property, Report, explore, walk};
use model::scope::{Channels, Faults, LostRule, Sabotage, Scope};
use swarmbridge_lock::AgentId;

/// Every pair of the first `n` agents are radio neighbours.
fn complete(n: AgentId) -> Vec<(AgentId, AgentId)> {
    (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .collect()
}

/// Agents `0..n` in a chain, as in a bridge.
fn chain(n: AgentId) -> Vec<(AgentId, AgentId)> {
    (1..n).map(|b| (b - 1, b)).collect()
}

/// Only lease expiries and timeouts.
const TIME: Faults = Faults {
    timeouts: true,
    ..Faults::NONE
};

/// Three agents at 0, 4, 8. Agents 0 and 1 want adjacent cells, so only one of them can have its
/// way; 2's move is safe only once 1 has moved away; 1 has a second move.
fn three(edges: Vec<(AgentId, AgentId)>, faults: Faults) -> Scope {
    Scope {
        name: "3 agents",
        start: vec![0, 4, 8],
        moves: vec![vec![2], vec![3, 4], vec![5]],
        edges,
        channels: Channels::Fifo,
        faults,
        attempts: None,
        deferred_resolve: true,
        sabotage: None,
        lost: LostRule::Request,
    }
}

/// Like [`three`], one move each and one attempt each (faults need a bound on retries).
fn three_once(name: &'static str, edges: Vec<(AgentId, AgentId)>, faults: Faults) -> Scope {
    let moves = vec![vec![2], vec![3], vec![5]];
    Scope {
        name,
        moves,
        attempts: Some(1),
        ..three(edges, faults)
    }
}

/// Four agents at 0, 3, 6, 9, one move each: 0 and 1 contend, 3's move waits for 2's.
fn four(name: &'static str, edges: Vec<(AgentId, AgentId)>, faults: Faults) -> Scope {
    Scope {
        name,
        start: vec![0, 3, 6, 9],
        moves: vec![vec![1], vec![2], vec![5], vec![7]],
        ..three(edges, faults)
    }
}

fn check(scope: &Scope) -> Report {
    let started = std::time::Instant::now();
    let report = explore(scope).unwrap_or_else(|v| panic!("{}: {v:?}", scope.name));
    println!(
        "{}: {} states, {} transitions, {} quiescent, depth {}, {}..={} commits, {:.1} s",
        scope.name,
        report.states,
        report.transitions,
        report.quiescent,
        report.depth,
        report.commits.0,
        report.commits.1,
        started.elapsed().as_secs_f64()
    );
    report
}

#[test]
fn three_neighbours_contending_without_faults_all_progress() {
    let report = check(&Scope {
        name: "3 all neighbours, fault-free",
        ..three(complete(3), Faults::NONE)
    });
    assert!(report.commits.0 >= 1);
}

#[test]
fn three_agents_in_a_chain_survive_reordering() {
    let scope = Scope {
        name: "3 in a chain, fault-free, overtaking",
        channels: Channels::Overtaking(1),
        ..three(chain(3), Faults::NONE)
    };
    check(&scope);
}

#[test]
fn three_agents_in_a_chain_survive_every_fault() {
    check(&three_once(
        "3 in a chain, every fault",
        chain(3),
        Faults::ALL,
    ));
}

/// A million states, some ten seconds: `cargo test -p swarmbridge-lock --test interleavings --
/// --ignored`. The triangle with a crash is also in the every-fault scope with a pure granter.
#[test]
#[ignore = "ten seconds of exploration"]
fn three_neighbours_survive_a_crash_and_false_liveliness() {
    let faults = Faults {
        crashes: 1,
        false_losses: 1,
        ..TIME
    };
    check(&three_once(
        "3 all neighbours, crash and false loss",
        complete(3),
        faults,
    ));
}

#[test]
fn a_triangle_with_a_pure_granter_survives_every_fault() {
    let scope = three_once(
        "3 all neighbours (2 moving), every fault",
        complete(3),
        Faults::ALL,
    );
    check(&Scope {
        moves: vec![vec![2], vec![3], vec![]],
        ..scope
    });
}

#[test]
fn a_triangle_survives_retries_after_timeouts() {
    let scope = three_once(
        "3 all neighbours (2 moving), timeouts, 2 attempts",
        complete(3),
        TIME,
    );
    check(&Scope {
        moves: vec![vec![2], vec![3], vec![]],
        attempts: Some(2),
        ..scope
    });
}

#[test]
fn four_agents_without_faults_all_progress() {
    check(&four("4 in a chain, fault-free", chain(4), Faults::NONE));
    check(&four(
        "4 around a hub, fault-free",
        vec![(0, 1), (0, 2), (0, 3)],
        Faults::NONE,
    ));
}

#[test]
fn four_agents_in_a_chain_survive_every_fault() {
    let scope = four(
        "4 in a chain (inner 2 moving), every fault",
        chain(4),
        Faults::ALL,
    );
    let moves = vec![vec![], vec![2], vec![5], vec![]];
    check(&Scope {
        moves,
        attempts: Some(1),
        ..scope
    });
}

#[test]
fn bigger_swarms_survive_random_runs_with_more_faults() {
    let faults = Faults {
        drops: 2,
        duplicates: 2,
        crashes: 1,
        false_losses: 2,
        timeouts: true,
    };
    let scope = Scope {
        name: "4 all neighbours, two moves each, every fault twice, overtaking",
        moves: vec![vec![1, 0], vec![2, 4], vec![5, 7], vec![7, 10]],
        channels: Channels::Overtaking(2),
        attempts: Some(4),
        ..four("", complete(4), faults)
    };
    let walks = walk(&scope, 0x5eed, 2_000).unwrap_or_else(|v| panic!("{}: {v:?}", scope.name));
    println!("{}: {walks:?}", scope.name);
    let fault_free = Scope {
        faults: Faults::NONE,
        attempts: None,
        ..scope
    };
    let walks = walk(&fault_free, 0x5eed, 2_000).unwrap_or_else(|v| panic!("fault-free: {v:?}"));
    println!("{}, fault-free: {walks:?}", fault_free.name);
    assert!(walks.commits.0 >= 1);
}

/// The property a sabotaged `scope` violates, on a shortest run.
fn caught(scope: &Scope) -> Property {
    let violation = explore(scope).expect_err("the sabotage must be caught");
    println!("{} caught: {violation:?}", scope.name);
    violation.property
}

#[test]
fn a_driver_committing_on_expired_grants_is_caught() {
    let scope = Scope {
        name: "sabotage: commit on expired grants",
        sabotage: Some(Sabotage::CommitOnExpiredGrant),
        attempts: Some(2),
        ..three(complete(3), TIME)
    };
    assert_eq!(caught(&scope), Property::Safety);
}

#[test]
fn a_granter_moving_while_frozen_is_caught() {
    let scope = Scope {
        name: "sabotage: move while frozen",
        sabotage: Some(Sabotage::MoveWhileFrozen),
        ..three(complete(3), Faults::NONE)
    };
    assert_eq!(caught(&scope), Property::Safety);
}

/// A finding, kept as a test: when every agent requests every radio neighbour, safety does not
/// rest on the clocks. Even if freezes lapse while the attempts they back are live, a neighbour
/// can only move with a grant of the requester, which a requester mid-attempt never gives without
/// first aborting (wound-die). The lease relation is a second barrier: it is what stops a granter
/// whose view of the radio graph lags from moving, and it keeps granters from wasting attempts.
#[test]
fn safety_does_not_rest_on_the_lease_relation_when_neighbours_agree() {
    let scope = three_once("sabotage: freezes lapse early", complete(3), TIME);
    check(&Scope {
        sabotage: Some(Sabotage::FreezeLapsesEarly),
        ..scope
    });
}

/// Crashes and partitions: a crash, and a false loss each way (the two sides of a cut link).
const LOSSES: Faults = Faults {
    crashes: 1,
    false_losses: 2,
    ..TIME
};

/// Three neighbours, 0 and 1 contending and 2 a pure granter, with `attempts` each, under `rule`.
fn losing(name: &'static str, rule: LostRule, faults: Faults, attempts: u8) -> Scope {
    Scope {
        name,
        lost: rule,
        moves: vec![vec![2], vec![3], vec![]],
        attempts: Some(attempts),
        ..three(complete(3), faults)
    }
}

#[test]
fn a_lost_neighbour_of_higher_id_is_bypassed_safely_through_crashes_and_partitions() {
    let scope = losing(
        "bypass: 3 all neighbours (2 moving), a crash and a partition",
        LostRule::Bypass,
        LOSSES,
        1,
    );
    let report = check(&scope);
    println!(
        "{}: {} commits bypassing a lost neighbour, {} quiescent worlds held back",
        scope.name, report.bypassing_commits, report.held_back
    );
    assert!(report.bypassing_commits > 0, "the rule is exercised");
    let faults = Faults {
        drops: 2,
        duplicates: 2,
        crashes: 1,
        false_losses: 3,
        timeouts: true,
    };
    let scope = Scope {
        name: "bypass: 4 all neighbours, two moves each, every fault, overtaking",
        moves: vec![vec![1, 0], vec![2, 4], vec![5, 7], vec![7, 10]],
        channels: Channels::Overtaking(2),
        attempts: Some(4),
        lost: LostRule::Bypass,
        ..four("", complete(4), faults)
    };
    let walks = walk(&scope, 0x5eed, 2_000).unwrap_or_else(|v| panic!("{}: {v:?}", scope.name));
    println!("{}: {walks:?}", scope.name);
}

/// What the rule is for: under the strict one, an agent waits for as long as a neighbour is lost.
#[test]
fn the_strict_rule_stalls_where_the_bypass_goes_on() {
    let scope = losing("strict: a crash and a partition", LostRule::Wait, LOSSES, 1);
    assert_eq!(caught(&scope), Property::Stall);
}

/// The negative control: on the two sides of a cut link, each bypassing the other, both move into
/// the space between.
#[test]
fn bypassing_a_lost_neighbour_of_any_id_is_caught() {
    let partition = Faults {
        crashes: 0,
        ..LOSSES
    };
    let scope = losing(
        "unsafe: bypass any lost neighbour",
        LostRule::BypassAny,
        partition,
        2,
    );
    assert_eq!(caught(&scope), Property::Safety);
}
