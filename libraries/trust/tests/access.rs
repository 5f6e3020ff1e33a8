//! The generated mutual-TLS and access-control configuration holds in both modes it ships in
//! (Zenoh peers, each carrying the rules; clients of a router that carries them): over real Zenoh
//! sessions on loopback, an identity's puts and tokens reach another member only on the keys its
//! role owns, even when that identity has removed the rules from its own configuration, and a
//! process with credentials from another CA cannot join at all. Negative control: the same
//! traffic without the receiver's (or the router's) rules gets through, so the checks can fail.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_trust::{Credentials, Deployment, Identity, Topology};

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("no free port: {e}"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sb-trust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn deployment(port: u16) -> Deployment {
    Deployment::loopback(Identity::Role(Role::World), port, 1000)
}

async fn open(config: serde_json::Value) -> zenoh::Session {
    let config = zenoh::Config::from_json5(&config.to_string()).unwrap_or_else(|e| panic!("{e}"));
    zenoh::open(config).await.unwrap_or_else(|e| panic!("{e}"))
}

/// What the world hears of agent 0 putting on its own key and on agent 1's, and declaring its own
/// token and agent 1's.
async fn heard_by_world(world: &zenoh::Session, agent0: &zenoh::Session) -> Vec<String> {
    let keys = Keys::new("r").unwrap_or_else(|e| panic!("{e}"));
    let heard = Arc::new(Mutex::new(Vec::new()));
    let (h1, h2) = (Arc::clone(&heard), Arc::clone(&heard));
    let push = |h: &Arc<Mutex<Vec<String>>>, s: String| {
        if let Ok(mut h) = h.lock() {
            h.push(s);
        }
    };
    let _messages = world
        .declare_subscriber(keys.all())
        .callback(move |s| push(&h1, s.key_expr().to_string()))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let _tokens = world
        .liveliness()
        .declare_subscriber(keys.all())
        .callback(move |s| push(&h2, format!("token {}", s.key_expr())))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    tokio::time::sleep(Duration::from_millis(500)).await;
    for key in [
        keys.world_from_agent(0),
        keys.world_from_agent(1),
        keys.control(),
    ] {
        agent0.put(key, "x").await.unwrap_or_else(|e| panic!("{e}"));
    }
    let _own = agent0.liveliness().declare_token(keys.alive_agent(0)).await;
    let _other = agent0.liveliness().declare_token(keys.alive_agent(1)).await;
    tokio::time::sleep(Duration::from_millis(700)).await;
    let mut heard = heard.lock().map(|h| h.clone()).unwrap_or_default();
    heard.sort();
    heard
}

/// `identity`'s configuration in `d` with its access control on or off: an insider can edit
/// its own file, so the rules that count are the receiver's (or the router's).
fn config(
    d: &Deployment,
    credentials: &Credentials,
    identity: Identity,
    rules: bool,
) -> serde_json::Value {
    let mut c = d
        .zenoh_config(credentials, identity, 2)
        .unwrap_or_else(|e| panic!("{e}"));
    c["access_control"]["enabled"] = serde_json::json!(rules);
    c
}

const OWN_KEYS_ONLY: [&str; 2] = ["sb/r/world/agent/0", "token sb/r/alive/agent/0"];

#[tokio::test(flavor = "multi_thread")]
async fn an_identity_is_heard_only_on_the_keys_its_role_owns() {
    let dir = scratch("owned");
    let credentials =
        Credentials::generate(&dir, &Identity::all(2), &[]).unwrap_or_else(|e| panic!("{e}"));
    let world_id = Identity::Role(Role::World);
    let agent_id = Identity::Role(Role::Agent(0));

    // Agent 0 without rules of its own; the world keeps its rules.
    let d = deployment(free_port());
    let world = open(config(&d, &credentials, world_id, true)).await;
    let agent0 = open(config(&d, &credentials, agent_id, false)).await;
    let secured = heard_by_world(&world, &agent0).await;
    assert_eq!(
        secured, OWN_KEYS_ONLY,
        "agent 0 is heard on its own keys only"
    );
    agent0.close().await.ok();
    world.close().await.ok();

    // Negative control: the same mutual TLS without the world's rules lets everything through.
    let d = deployment(free_port());
    let world = open(config(&d, &credentials, world_id, false)).await;
    let agent0 = open(config(&d, &credentials, agent_id, false)).await;
    let unruled = heard_by_world(&world, &agent0).await;
    assert_eq!(
        unruled.len(),
        5,
        "without the rules all is heard: {unruled:?}"
    );
    agent0.close().await.ok();
    world.close().await.ok();
    std::fs::remove_dir_all(&dir).ok();
}

/// The router's rules hold for its clients: Zenoh's own router (the code `zenohd` runs) with the
/// router configuration, the world and agent 0 its clients, agent 0 without rules of its own.
#[tokio::test(flavor = "multi_thread")]
async fn a_router_relays_an_identity_only_on_the_keys_its_role_owns() {
    let dir = scratch("router");
    let credentials =
        Credentials::generate(&dir, &Identity::all(2), &[]).unwrap_or_else(|e| panic!("{e}"));
    let world_id = Identity::Role(Role::World);
    let agent_id = Identity::Role(Role::Agent(0));
    for router_rules in [true, false] {
        let d = Deployment {
            topology: Topology::Router,
            ..Deployment::loopback(Identity::Router, free_port(), 1000)
        };
        let router = open(config(&d, &credentials, Identity::Router, router_rules)).await;
        let world = open(config(&d, &credentials, world_id, true)).await;
        let agent0 = open(config(&d, &credentials, agent_id, false)).await;
        let heard = heard_by_world(&world, &agent0).await;
        if router_rules {
            assert_eq!(
                heard, OWN_KEYS_ONLY,
                "the router relays agent 0's own keys only"
            );
        } else {
            // Negative control: without the router's rules, everything is relayed.
            assert_eq!(heard.len(), 5, "without the router's rules: {heard:?}");
        }
        for s in [agent0, world, router] {
            s.close().await.ok();
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[tokio::test(flavor = "multi_thread")]
async fn credentials_of_another_swarm_cannot_join() {
    let (ours, theirs) = (scratch("ours"), scratch("theirs"));
    let identities = Identity::all(1);
    let swarm = Credentials::generate(&ours, &identities, &[]).unwrap_or_else(|e| panic!("{e}"));
    let other = Credentials::generate(&theirs, &identities, &[]).unwrap_or_else(|e| panic!("{e}"));
    let d = deployment(free_port());
    let world = open(
        d.zenoh_config(&swarm, Identity::Role(Role::World), 1)
            .unwrap(),
    )
    .await;
    // An outsider's certificate names the world's own agent, but another CA signed it.
    let outsider = open(
        d.zenoh_config(&other, Identity::Role(Role::Agent(0)), 1)
            .unwrap(),
    )
    .await;
    let member = open(
        d.zenoh_config(&swarm, Identity::Role(Role::Agent(0)), 1)
            .unwrap(),
    )
    .await;
    tokio::time::sleep(Duration::from_millis(700)).await;
    let peers = world.info().peers_zid().await.collect::<Vec<_>>();
    assert_eq!(peers, [member.zid()], "only the member's link is up");
    let heard = heard_by_world(&world, &outsider).await;
    assert!(
        heard.is_empty(),
        "nothing of the outsider arrives: {heard:?}"
    );
    for s in [outsider, member, world] {
        s.close().await.ok();
    }
    std::fs::remove_dir_all(&ours).ok();
    std::fs::remove_dir_all(&theirs).ok();
}
