//! Malformed and oversized messages on every key the processes listen on: counted and logged,
//! no crash, and the run finishes with every episode.

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use swarmbridge_e2e::Scratch;
use swarmbridge_launch::swarm::{Security, Swarm, SwarmEvent, SwarmSpec};
use swarmbridge_protocol::swarm::{AgentToWorld, ArenaReply, Wake};
use swarmbridge_protocol::{MessageKind, encode};

/// Bytes no receiver may accept: empty, random, a bad header, a valid header with the wrong kind,
/// a truncated valid message, one with a NaN, and one far over every size bound.
fn garbage() -> Vec<Vec<u8>> {
    let valid = encode(&AgentToWorld {
        agent: 0,
        replies: vec![ArenaReply {
            arena: 0,
            seq: 0,
            episode: 0,
            setpoint: [0.0, 0.0],
            target_point: [0.0, 0.0],
            wake: Wake::NextDecision,
            action: 4,
            blocked: false,
            weights_version: 0,
        }],
    })
    .unwrap();
    let mut wrong_kind = valid.clone();
    wrong_kind[4] = MessageKind::Weights as u8;
    let mut nan = valid.clone();
    let at = nan.len() - 20;
    nan[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    vec![
        Vec::new(),
        b"not a swarmbridge message".to_vec(),
        vec![b'S', b'B', 0xFF, 0xFF, 1, 0, 1, 2, 3],
        wrong_kind,
        valid[..valid.len() - 3].to_vec(),
        nan,
        vec![0xAB; 3 << 20],
    ]
}

#[tokio::test(flavor = "multi_thread")]
async fn garbage_on_every_key_is_dropped_and_nothing_else_is_lost() {
    let scratch = Scratch::new("malformed");
    let file = scratch.experiment(
        "e",
        "name = \"malformed\"\npolicy = \"slot\"\n[run]\narenas = 2\nepisodes = 6\n[task]\nagents = 3\n",
    );
    // Insecure, so that the launcher's session may put on every key: the decoders behind the
    // transport are under test here, and a secured swarm's access control would keep another
    // identity's bytes from reaching them at all (tests/trust.rs).
    let spec = SwarmSpec {
        security: Security::Insecure,
        ..scratch.spec(file, 3)
    };
    let mut swarm = Swarm::spawn(&spec).await.unwrap();
    let keys = swarm.keys.clone();
    let mut targets = vec![keys.control(), keys.report(), keys.pace()];
    for i in 0..3 {
        targets.push(keys.world_from_agent(i));
        targets.push(keys.agent_from_world(i));
        for j in 0..3 {
            if i != j {
                targets.push(keys.agent_from_peer(i, j));
            }
        }
    }
    let garbage = garbage();
    let mut injected = false;
    let mut episodes = 0;
    loop {
        match tokio::time::timeout(Duration::from_secs(60), swarm.next())
            .await
            .unwrap()
            .unwrap()
        {
            SwarmEvent::Episodes(list) => {
                episodes += list.len();
                if !injected {
                    // Mid-run, while every process is busy.
                    for key in &targets {
                        for bytes in &garbage {
                            swarm.bus.put_raw(key, bytes.clone()).await.unwrap();
                        }
                    }
                    injected = true;
                }
            }
            SwarmEvent::Done { .. } => break,
            SwarmEvent::Exited { name, how, .. } => {
                panic!("{name} died: {how}\n{}", scratch.log("world"))
            }
        }
    }
    swarm.shutdown(Duration::from_secs(5)).await.unwrap();
    assert_eq!(episodes, 6, "every episode finished");
    // Each process counted and logged every bad message addressed to it.
    let count = |log: &str| log.matches("dropped a bad message").count();
    let per_key = garbage.len();
    assert!(
        // Its three agent keys, control and pace.
        count(&scratch.log("world")) >= 3 * per_key + 2 * per_key,
        "world: {}",
        scratch.log("world")
    );
    for i in 0..3 {
        let log = scratch.log(&format!("agent{i}"));
        // Its world key, its two peer keys, and control.
        assert!(count(&log) >= 4 * per_key, "agent {i}: {log}");
        assert!(!log.contains("panicked"));
    }
}
