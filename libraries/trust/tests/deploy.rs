//! The example deployments in the repository's `deploy/` folder are what the code makes (so they
//! cannot drift from the access-control rules), and they work: with the paths pointed at real
//! credentials and the endpoints at loopback, Zenoh opens them and an agent is heard by the world.
//!
//! `SWARMBRIDGE_WRITE_DEPLOY=1 cargo test -p swarmbridge-trust --test deploy` writes them anew.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_trust::{Credentials, Deployment, Identity, Topology, config_file};

/// Where the examples say a host keeps its credentials.
const KEPT_IN: &str = "/etc/swarmbridge";

fn deploy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy")
}

/// The two example deployments of 3 agents: peers seeded by the world at 10.0.0.1, and clients
/// of a router at 10.0.0.2.
fn examples() -> [(&'static str, Deployment); 2] {
    let peers = Deployment {
        topology: Topology::Peers,
        seed: Identity::Role(Role::World),
        seed_listen: "quic/0.0.0.0:7447".to_owned(),
        meet: "quic/10.0.0.1:7447".to_owned(),
        peer_listen: "quic/0.0.0.0:0".to_owned(),
        lease_ms: 1000,
        inline: false,
    };
    let router = Deployment {
        topology: Topology::Router,
        seed: Identity::Router,
        meet: "quic/10.0.0.2:7447".to_owned(),
        ..peers.clone()
    };
    [("peers", peers), ("router", router)]
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sb-deploy-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn the_examples_are_what_the_code_makes() {
    let kept = Credentials::expected_in(Path::new(KEPT_IN));
    for (name, deployment) in examples() {
        let made = scratch(name);
        deployment
            .write_all(&kept, 3, &made)
            .unwrap_or_else(|e| panic!("{e}"));
        let committed = deploy().join(name);
        if std::env::var_os("SWARMBRIDGE_WRITE_DEPLOY").is_some() {
            std::fs::create_dir_all(&committed).unwrap_or_else(|e| panic!("{e}"));
        }
        let members = Identity::all(3).into_iter();
        let members = members.filter(|&i| i != Identity::Router || name == "router");
        for identity in members {
            let want = std::fs::read_to_string(config_file(&made, identity))
                .unwrap_or_else(|e| panic!("{e}"));
            let path = config_file(&committed, identity);
            if std::env::var_os("SWARMBRIDGE_WRITE_DEPLOY").is_some() {
                std::fs::write(&path, &want).unwrap_or_else(|e| panic!("{e}"));
            }
            let have = std::fs::read_to_string(&path).unwrap_or_default();
            assert!(
                have == want,
                "{} is not what the code makes: SWARMBRIDGE_WRITE_DEPLOY=1 cargo test -p \
                 swarmbridge-trust --test deploy writes it anew",
                path.display()
            );
        }
        std::fs::remove_dir_all(&made).ok();
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_peer_example_opens_and_carries_an_agent_to_the_world() {
    let dir = scratch("peers-open");
    let credentials = Credentials::generate(&dir.join("creds"), &Identity::all(3), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("{e}"));
    // The committed file, with this machine's paths and loopback for the hosts.
    let local = |identity| {
        let text = std::fs::read_to_string(config_file(&deploy().join("peers"), identity))
            .unwrap_or_else(|e| panic!("{e}"))
            .replace(KEPT_IN, &credentials.dir().display().to_string())
            .replace("quic/10.0.0.1:7447", &format!("quic/127.0.0.1:{port}"))
            .replace("quic/0.0.0.0:7447", &format!("quic/127.0.0.1:{port}"))
            .replace("quic/0.0.0.0:0", "quic/127.0.0.1:0");
        let path = dir.join(format!("{}.json5", identity.name()));
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
        zenoh::Config::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
    };
    let world = zenoh::open(local(Identity::Role(Role::World)))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let agent = zenoh::open(local(Identity::Role(Role::Agent(2))))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let keys = Keys::new("lab").unwrap_or_else(|e| panic!("{e}"));
    let heard = Arc::new(Mutex::new(Vec::new()));
    let h = Arc::clone(&heard);
    let _sub = world
        .declare_subscriber(keys.all())
        .callback(move |s| {
            if let Ok(mut h) = h.lock() {
                h.push(s.key_expr().to_string());
            }
        })
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    tokio::time::sleep(Duration::from_millis(500)).await;
    for key in [keys.world_from_agent(2), keys.world_from_agent(0)] {
        agent.put(key, "x").await.unwrap_or_else(|e| panic!("{e}"));
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let heard = heard.lock().map(|h| h.clone()).unwrap_or_default();
    assert_eq!(heard, [keys.world_from_agent(2)], "its own key only");
    agent.close().await.ok();
    world.close().await.ok();
    std::fs::remove_dir_all(&dir).ok();
}
