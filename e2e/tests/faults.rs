//! Fault tolerance: an agent killed (SIGKILL) and another frozen (SIGSTOP) in the middle of a run
//! with constant lock contention. The others keep running, never violate safety, and the run
//! finishes: no wait outlives its lease.

#![allow(clippy::unwrap_used)]

use std::time::{Duration, Instant};

use swarmbridge_e2e::Scratch;
use swarmbridge_launch::swarm::{Swarm, SwarmEvent, WORLD};

fn signal(pid: u32, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} {pid}");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_and_a_frozen_agent_stall_nobody_for_longer_than_a_lease() {
    let scratch = Scratch::new("faults");
    // Five agents heading for slots between the targets keep meeting each other: the lock is
    // contended all the time. Short leases and reply timeout keep the test quick.
    let file = scratch.experiment(
        "e",
        "name = \"faults\"\npolicy = \"slot\"\n[run]\narenas = 4\nepisodes = 24\nreply_timeout_ms = 600\n\
         [lock]\ngrant_validity_ms = 100\nfreeze_lease_ms = 150\n[task]\nagents = 5\n",
    );
    let mut swarm = Swarm::spawn(&scratch.spec(file, 5)).await.unwrap();
    let pid = |name: &str| {
        swarm
            .pids()
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, p)| *p)
            .unwrap()
    };
    let (killed, frozen) = (pid("agent 1"), pid("agent 3"));

    let mut episodes = Vec::new();
    let mut faulted_at: Option<Instant> = None;
    let mut exited = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(240);
    let rate = loop {
        assert!(
            Instant::now() < deadline,
            "the run did not finish: {} episodes",
            episodes.len()
        );
        match tokio::time::timeout(Duration::from_secs(60), swarm.next())
            .await
            .unwrap()
            .unwrap()
        {
            SwarmEvent::Episodes(list) => {
                episodes.extend(list);
                if faulted_at.is_none() && episodes.len() >= 4 {
                    signal(killed, "-KILL");
                    signal(frozen, "-STOP");
                    faulted_at = Some(Instant::now());
                }
            }
            SwarmEvent::Done {
                decision_steps_per_s,
                ..
            } => break decision_steps_per_s,
            SwarmEvent::Exited { name, how, .. } => exited.push((name, how)),
        }
    };
    signal(frozen, "-CONT");
    swarm.shutdown(Duration::from_secs(5)).await.unwrap();

    assert!(faulted_at.is_some());
    assert_eq!(episodes.len(), 24, "every episode ran to the end");
    assert_eq!(exited.len(), 1, "only the killed agent died: {exited:?}");
    assert_eq!(exited[0].0, "agent 1");
    let violations: u32 = episodes.iter().map(|e| e.safety_violations).sum();
    assert_eq!(violations, 0, "no violation, before or after the faults");
    assert!(rate > 0.0);
    // The world released both faulty agents instead of waiting on them forever.
    let world = scratch.log("world");
    assert!(
        world.contains("agent lost") || world.contains("agent silent"),
        "{world}"
    );
    // The survivors saw the crash through liveliness and kept going.
    for survivor in ["agent0", "agent2", "agent4"] {
        let log = scratch.log(survivor);
        assert!(log.contains("neighbour lost"), "{survivor}: {log}");
        assert!(!log.contains("panicked"), "{survivor}: {log}");
    }
}

/// A world whose every agent is gone holds its arenas for `agentless_timeout_ms`, then stops the
/// run unfinished and exits with an error, rather than fly the rest of the run for nobody and
/// report it finished.
#[tokio::test(flavor = "multi_thread")]
async fn a_world_whose_every_agent_is_gone_stops_the_run_unfinished() {
    const EPISODES: usize = 400;
    const TIMEOUT: Duration = Duration::from_millis(2000);
    let scratch = Scratch::new("agentless");
    let file = scratch.experiment(
        "e",
        &format!(
            "name = \"agentless\"\n[run]\narenas = 2\nepisodes = {EPISODES}\n\
             agentless_timeout_ms = {}\n",
            TIMEOUT.as_millis()
        ),
    );
    let mut swarm = Swarm::spawn(&scratch.spec(file, 3)).await.unwrap();
    let agents: Vec<u32> = swarm
        .pids()
        .iter()
        .filter(|(name, _)| name.starts_with("agent"))
        .map(|(_, pid)| *pid)
        .collect();
    assert_eq!(agents.len(), 3);

    let mut episodes = 0;
    let mut killed_at: Option<Instant> = None;
    let mut exited = Vec::new();
    let (how, success) = loop {
        match tokio::time::timeout(Duration::from_secs(60), swarm.next())
            .await
            .unwrap()
            .unwrap()
        {
            SwarmEvent::Episodes(list) => {
                episodes += list.len();
                if killed_at.is_none() {
                    for &pid in &agents {
                        signal(pid, "-KILL");
                    }
                    killed_at = Some(Instant::now());
                }
            }
            SwarmEvent::Done { .. } => {
                panic!("a run nobody flew after {episodes} episodes was reported done")
            }
            SwarmEvent::Exited { name, how, success } if name == WORLD => break (how, success),
            SwarmEvent::Exited { name, .. } => exited.push(name),
        }
    };
    let held = killed_at.map(|at| at.elapsed());
    swarm.shutdown(Duration::from_secs(5)).await.unwrap();

    assert!(!success, "the world {how}");
    assert_eq!(exited.len(), 3, "{exited:?}");
    assert!(episodes < EPISODES, "{episodes} episodes");
    assert!(held.is_some_and(|h| h >= TIMEOUT), "held {held:?}");
    let world = scratch.log("world");
    assert!(
        world.contains("every agent is gone; holding") && world.contains("stops unfinished"),
        "{world}"
    );
}
