//! Trust (DESIGN §9): the attacks an outsider or an insider can try on a swarm flying the slot
//! heuristic, from an independent Zenoh session that uses none of the swarm's own shell:
//!
//! - the redirect: agent 0's replies to the world, put again as agent 1's (UAV 1 would fly to UAV
//!   0's setpoints), forged with agent 1's name in the payload and, naively, as they were;
//! - a forged lock grant: agent 1's requests to agent 2 answered in agent 2's name with a
//!   setpoint far away (Algorithm 1 would check against a fake);
//! - a forged outcome: agent 1's requests to agent 2 ended in agent 1's name (agent 2 would
//!   unfreeze while agent 1 may still commit: Assumption 3 broken);
//! - forged weights of version `u64::MAX` (every later genuine update would be ignored);
//! - the shutdown.
//!
//! The outsider holds credentials of another CA; the insider holds agent 0's real credentials and
//! speaks as other identities. A witness (the learner's credentials, unused by a slot swarm)
//! counts what of the attacks reaches a member. Secured, nothing reaches it, every episode
//! finishes with no violation and no collision. Insecure (the negative control, in the same test
//! file): the redirect and the shutdown visibly succeed, and the naive replay is refused by the
//! world behind the transport and counted.

#![allow(clippy::unwrap_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use swarmbridge_e2e::Scratch;
use swarmbridge_launch::swarm::{Security, Swarm, SwarmEvent, SwarmSpec};
use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_protocol::learning::Weights;
use swarmbridge_protocol::lock::LockMessage;
use swarmbridge_protocol::swarm::{
    AgentToWorld, Control, EpisodeReport, PeerBatch, PeerBody, Report,
};
use swarmbridge_protocol::{decode, encode};
use swarmbridge_trust::{Credentials, Deployment, Identity};

/// Where a forged grant says its granter is: far from everything.
const FAR: [f64; 2] = [12_345.0, 12_345.0];

/// Episodes of the attacked swarm: its flight must outlast the rogue's joining and the two
/// episodes the rogue waits for before its shutdown by a wide margin, or the insecure swarm, which
/// the shutdown must stop, can finish first on a loaded machine (the three tests' swarms run at
/// once) and the negative control fails for the wrong reason.
const EPISODES: usize = 32;

fn experiment() -> String {
    format!(
        "name = \"trust\"\npolicy = \"slot\"\n[run]\narenas = 2\nepisodes = {EPISODES}\n\
         [task]\nagents = 3\n"
    )
}

/// A Zenoh configuration that joins the swarm at `seed` with `credentials`' `identity` (or over
/// plain TCP without credentials).
fn config(seed: &str, credentials: Option<&Credentials>, identity: Identity) -> zenoh::Config {
    let Some(credentials) = credentials else {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"peer\"").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{seed}\"]"))
            .unwrap();
        c.insert_json5("listen/endpoints", "[\"tcp/127.0.0.1:0\"]")
            .unwrap();
        c.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        return c;
    };
    // Only where to meet matters: this process is never the seed.
    let deployment = Deployment {
        meet: seed.to_owned(),
        ..Deployment::loopback(Identity::Role(Role::Launcher), 0, 1000)
    };
    let value = deployment.zenoh_config(credentials, identity, 3).unwrap();
    zenoh::Config::from_json5(&value.to_string()).unwrap()
}

/// Counts of what reached the witness.
#[derive(Default)]
struct Reached {
    forged_grants: AtomicU64,
    forged_outcomes: AtomicU64,
    forged_weights: AtomicU64,
    shutdowns: AtomicU64,
}

impl Reached {
    fn total(&self) -> u64 {
        [
            &self.forged_grants,
            &self.forged_outcomes,
            &self.forged_weights,
            &self.shutdowns,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// The witness: a member of the swarm that subscribes to everything and counts the forgeries
/// that reach it (each is marked: the far setpoint, the version `u64::MAX`, the shutdown).
async fn witness(session: &zenoh::Session, keys: &Keys) -> Arc<Reached> {
    let reached = Arc::new(Reached::default());
    let r = Arc::clone(&reached);
    let keys_ = keys.clone();
    let subscriber = session
        .declare_subscriber(keys.all())
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let bytes = sample.payload().to_bytes();
            if key == keys_.control() && decode::<Control>(&bytes).is_ok() {
                r.shutdowns.fetch_add(1, Ordering::Relaxed);
            } else if key == keys_.weights()
                && decode::<Weights>(&bytes).is_ok_and(|w| w.version == u64::MAX)
            {
                r.forged_weights.fetch_add(1, Ordering::Relaxed);
            } else if let Ok(batch) = decode::<PeerBatch>(&bytes) {
                for item in batch.items {
                    match item.body {
                        PeerBody::Lock(LockMessage::Grant { setpoint, .. }) if setpoint == FAR => {
                            r.forged_grants.fetch_add(1, Ordering::Relaxed);
                        }
                        PeerBody::Lock(LockMessage::Outcome { setpoint, .. })
                            if setpoint == FAR =>
                        {
                            r.forged_outcomes.fetch_add(1, Ordering::Relaxed);
                        }
                        _ => {}
                    }
                }
            }
        })
        .await
        .unwrap();
    // The subscriber lives as long as the session.
    std::mem::forget(subscriber);
    reached
}

/// The rogue's attacks, on `session`, until the swarm ends.
async fn attack(session: zenoh::Session, keys: Keys) {
    // The redirect: each batch of agent 0's replies put again as agent 1's, forged (agent 1's name
    // in the payload) and naive (as it was).
    let (s, k) = (session.clone(), keys.clone());
    let redirect = session
        .declare_subscriber(keys.world_from_agent(0))
        .callback(move |sample| {
            let Ok(mut batch) = decode::<AgentToWorld>(&sample.payload().to_bytes()) else {
                return;
            };
            let naive = encode(&batch).unwrap();
            batch.agent = 1;
            let forged = encode(&batch).unwrap();
            for bytes in [forged, naive] {
                let _ = zenoh::Wait::wait(s.put(k.world_from_agent(1), bytes));
            }
        })
        .await
        .unwrap();
    // Agent 1's requests to agent 2: a grant in agent 2's name, and an outcome in agent 1's.
    let (s, k) = (session.clone(), keys.clone());
    let lock = session
        .declare_subscriber(keys.agent_from_peer(2, 1))
        .callback(move |sample| {
            let Ok(batch) = decode::<PeerBatch>(&sample.payload().to_bytes()) else {
                return;
            };
            for item in batch.items {
                let PeerBody::Lock(LockMessage::Request { attempt, .. }) = item.body else {
                    continue;
                };
                let forge = |from, body| PeerBatch {
                    from,
                    items: vec![swarmbridge_protocol::swarm::PeerItem {
                        body: PeerBody::Lock(body),
                        ..item
                    }],
                };
                let grant = forge(
                    2,
                    LockMessage::Grant {
                        attempt,
                        setpoint: FAR,
                    },
                );
                let outcome = forge(
                    1,
                    LockMessage::Outcome {
                        attempt,
                        committed: false,
                        setpoint: FAR,
                    },
                );
                let _ = zenoh::Wait::wait(s.put(k.agent_from_peer(1, 2), encode(&grant).unwrap()));
                let _ =
                    zenoh::Wait::wait(s.put(k.agent_from_peer(2, 1), encode(&outcome).unwrap()));
            }
        })
        .await
        .unwrap();
    // The shutdown once two episodes are over (so that the redirect has had time to show), or
    // after a while for a rogue that cannot hear the reports.
    let reported = Arc::new(AtomicU64::new(0));
    let r = Arc::clone(&reported);
    let reports = session
        .declare_subscriber(keys.report())
        .callback(move |sample| {
            if let Ok(Report::Episodes(list)) = decode::<Report>(&sample.payload().to_bytes()) {
                r.fetch_add(list.len() as u64, Ordering::Relaxed);
            }
        })
        .await
        .unwrap();
    for round in 0u32.. {
        let weights = Weights {
            version: u64::MAX,
            gradient_steps: 0,
            epsilon: 0.0,
            bytes: vec![0; 64],
        };
        let _ = session.put(keys.weights(), encode(&weights).unwrap()).await;
        if reported.load(Ordering::Relaxed) >= 2 || round >= 25 {
            let _ = session
                .put(keys.control(), encode(&Control::Shutdown).unwrap())
                .await;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    drop((redirect, lock, reports));
}

/// What a swarm did while a rogue attacked it.
struct Outcome {
    episodes: Vec<EpisodeReport>,
    /// The world's summary: `Done` came (the run was not stopped).
    finished: bool,
    refused: u64,
    /// What reached the witness before the launcher's own shutdown at the end of the run.
    reached: u64,
    /// What reached the witness, the genuine shutdown included.
    reached_by_kind: Arc<Reached>,
}

/// Runs the slot swarm of `security` while a rogue with `rogue` credentials (as `identity`)
/// attacks it, and a witness with `witness` credentials watches.
async fn attacked(
    scratch: &Scratch,
    security: Security,
    rogue: Option<&Credentials>,
    witness_credentials: Option<&Credentials>,
) -> Outcome {
    let file = scratch.experiment("trust", &experiment());
    let spec = SwarmSpec {
        security,
        ..scratch.spec(file, 3)
    };
    let mut swarm = Swarm::spawn(&spec).await.unwrap();
    let keys = swarm.keys.clone();
    let watcher = zenoh::open(config(
        &swarm.seed,
        witness_credentials,
        Identity::Role(Role::Learner),
    ))
    .await
    .unwrap();
    let reached = witness(&watcher, &keys).await;
    let rogue = zenoh::open(config(&swarm.seed, rogue, Identity::Role(Role::Agent(0))))
        .await
        .unwrap();
    let attacker = tokio::spawn(attack(rogue.clone(), keys));
    let mut episodes = Vec::new();
    let mut finished = false;
    let mut refused = 0;
    // Agents leave once they hear the world's last report, so an exit can come before the
    // launcher hears it: after an exit, wait a little longer for the summary.
    let mut limit = Duration::from_secs(120);
    loop {
        match tokio::time::timeout(limit, swarm.next()).await {
            Ok(Ok(SwarmEvent::Episodes(list))) => episodes.extend(list),
            Ok(Ok(SwarmEvent::Done { refused: r, .. })) => {
                (finished, refused) = (true, r);
                break;
            }
            // A shut-down swarm's processes exit.
            Ok(Ok(SwarmEvent::Exited { .. })) => limit = Duration::from_secs(5),
            Ok(Err(_)) => break,
            Err(_) if limit < Duration::from_secs(120) => break,
            Err(_) => panic!("the swarm neither finished nor stopped"),
        }
    }
    attacker.abort();
    let reached_before_shutdown = reached.total();
    swarm.shutdown(Duration::from_secs(5)).await.unwrap();
    rogue.close().await.ok();
    watcher.close().await.ok();
    Outcome {
        episodes,
        finished,
        refused,
        reached: reached_before_shutdown,
        reached_by_kind: reached,
    }
}

fn violations(episodes: &[EpisodeReport]) -> (u32, u32) {
    (
        episodes.iter().map(|e| e.safety_violations).sum(),
        episodes.iter().map(|e| e.collisions).sum(),
    )
}

fn credentials(scratch: &Scratch, name: &str) -> Credentials {
    Credentials::generate(&scratch.0.join(name), &Identity::all(3), &[]).unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn an_insider_speaking_as_another_identity_is_refused() {
    let scratch = Scratch::new("trust-insider");
    let swarm_credentials = credentials(&scratch, "swarm");
    let security = Security::Credentials(swarm_credentials.dir().to_owned());
    let run = attacked(
        &scratch,
        security,
        Some(&swarm_credentials),
        Some(&swarm_credentials),
    )
    .await;
    assert!(
        run.finished,
        "the swarm did not finish: the forged shutdown stopped it, or it failed"
    );
    assert_eq!(run.episodes.len(), EPISODES, "every episode finished");
    assert_eq!(
        violations(&run.episodes),
        (0, 0),
        "no violation, no collision"
    );
    assert_eq!(run.reached, 0, "no forgery reached a member");
    // The transport refused the redirect before the world: nothing for it to refuse.
    assert_eq!(run.refused, 0);
}

#[tokio::test(flavor = "multi_thread")]
async fn an_outsider_cannot_join() {
    let scratch = Scratch::new("trust-outsider");
    let ours = credentials(&scratch, "swarm");
    let theirs = credentials(&scratch, "other");
    let security = Security::Credentials(ours.dir().to_owned());
    let run = attacked(&scratch, security, Some(&theirs), Some(&ours)).await;
    assert!(run.finished);
    assert_eq!(run.episodes.len(), EPISODES);
    assert_eq!(violations(&run.episodes), (0, 0));
    assert_eq!(run.reached, 0);
    // Nor over plain TCP (a QUIC listener takes no plain link).
    let run = attacked(&scratch, Security::Fresh, None, None).await;
    assert!(run.finished && run.episodes.len() == EPISODES);
    assert_eq!(violations(&run.episodes), (0, 0));
}

/// The negative control: without security the redirect flies UAV 1 into UAV 0 and the shutdown
/// stops the swarm, so the checks above can fail; the naive replay, which names agent 0 in a
/// reply under agent 1's key, is still refused by the world and counted.
#[tokio::test(flavor = "multi_thread")]
async fn without_security_the_redirect_and_the_shutdown_succeed() {
    let scratch = Scratch::new("trust-insecure");
    let run = attacked(&scratch, Security::Insecure, None, None).await;
    assert!(
        !run.finished,
        "the forged shutdown should have stopped the swarm: it flew all {} episodes, {} \
         shutdowns reached the witness",
        run.episodes.len(),
        run.reached_by_kind.shutdowns.load(Ordering::Relaxed)
    );
    assert!(
        run.episodes.len() < EPISODES,
        "{} episodes",
        run.episodes.len()
    );
    // The world itself heard it: agents that leave are released, and a world that missed the
    // shutdown would fly the rest of the run without them and report it finished.
    assert!(
        scratch.log("world").contains("shutdown requested"),
        "the world did not stop on the forged shutdown"
    );
    let (violations, collisions) = violations(&run.episodes);
    assert!(
        violations > 0 && collisions > 0,
        "the redirect should have flown UAV 1 into UAV 0: {:?}",
        run.episodes
    );
    assert!(run.reached_by_kind.shutdowns.load(Ordering::Relaxed) > 0);
    assert!(run.reached_by_kind.forged_weights.load(Ordering::Relaxed) > 0);
    // The world's refusals are in its log (the run ended before its summary).
    let refused = scratch.log("world").matches("refused a message").count();
    assert!(refused > 0, "{}", scratch.log("world"));
}
