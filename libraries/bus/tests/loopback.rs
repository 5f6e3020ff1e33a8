//! The bus over real Zenoh sessions on loopback (multicast scouting off, a unique port per test).

#![allow(clippy::unwrap_used)]

use std::time::Duration;

use serde::{Deserialize, Serialize};
use swarmbridge_bus::{Bus, BusConfig, KEPT_PUBLISHERS, free_loopback_port};
use swarmbridge_protocol::codec::{Invalid, Message, MessageKind, check_finite};
use tokio::time::timeout;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Ping {
    seq: u32,
    value: f64,
}

impl Message for Ping {
    const KIND: MessageKind = MessageKind::Probe;
    const MAX_BYTES: usize = 64;
    fn validate(&self) -> Result<(), Invalid> {
        check_finite("value", &[self.value])
    }
}

async fn pair() -> (Bus, Bus) {
    let port = free_loopback_port().unwrap();
    let seed = BusConfig {
        listen: Some(vec![format!("tcp/127.0.0.1:{port}")]),
        ..BusConfig::default()
    };
    let joiner = BusConfig {
        connect: Some(vec![format!("tcp/127.0.0.1:{port}")]),
        ..BusConfig::default()
    };
    let a = Bus::open(&seed).await.unwrap();
    let b = Bus::open(&joiner).await.unwrap();
    (a, b)
}

/// How long a test waits for a delivery before calling it lost: a guard against a hang, not a
/// speed goal (a loaded machine has delayed one past 5 s).
const LOST_AFTER: Duration = Duration::from_secs(60);

/// Puts until the subscriber sees one: declarations take a moment to propagate between peers.
/// Then takes every ping still in flight (one key, one publisher: they arrive in order, so the
/// last one sent comes last), so the caller's next message is the next one it receives.
async fn until_received(from: &Bus, key: &str, inbox: &mut swarmbridge_bus::Inbox<Ping>) -> Ping {
    for seq in 0..100 {
        from.put(key, &Ping { seq, value: 1.0 }).await.unwrap();
        if let Ok(Some((_, mut msg))) = timeout(Duration::from_millis(50), inbox.recv()).await {
            while msg.seq < seq {
                msg = timeout(LOST_AFTER, inbox.recv()).await.unwrap().unwrap().1;
            }
            return msg;
        }
    }
    panic!("nothing arrived on {key}");
}

#[tokio::test(flavor = "multi_thread")]
async fn typed_messages_cross_between_sessions() {
    let (a, b) = pair().await;
    let mut inbox = b.subscribe::<Ping>("test/ping/**").await.unwrap();
    until_received(&a, "test/ping/from/a", &mut inbox).await;
    a.put(
        "test/ping/from/a",
        &Ping {
            seq: 1000,
            value: 2.5,
        },
    )
    .await
    .unwrap();
    let (key, msg) = timeout(LOST_AFTER, inbox.recv()).await.unwrap().unwrap();
    assert_eq!(key, "test/ping/from/a");
    assert_eq!(
        msg,
        Ping {
            seq: 1000,
            value: 2.5
        }
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn puts_on_more_keys_than_publishers_are_kept_all_arrive() {
    let (a, b) = pair().await;
    let mut inbox = b.subscribe::<Ping>("test/many/**").await.unwrap();
    until_received(&a, "test/many/first", &mut inbox).await;
    // Past the kept publishers, puts go out without one; and every key is put on twice, so a
    // kept publisher is used again.
    let keys = KEPT_PUBLISHERS + 8;
    for round in 0..2 {
        for k in 0..keys {
            let seq = (round * keys + k) as u32;
            a.put(&format!("test/many/{k}"), &Ping { seq, value: 1.0 })
                .await
                .unwrap();
        }
    }
    let mut seen = vec![0u32; keys];
    for _ in 0..2 * keys {
        let (key, msg) = timeout(LOST_AFTER, inbox.recv()).await.unwrap().unwrap();
        let k: usize = key.rsplit('/').next().unwrap().parse().unwrap();
        assert_eq!(
            msg.seq as usize % keys,
            k,
            "a message arrived on another key"
        );
        seen[k] += 1;
    }
    assert!(
        seen.iter().all(|&n| n == 2),
        "not every put arrived once: {seen:?}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_messages_are_counted_and_dropped_and_nothing_else_is_lost() {
    let (a, b) = pair().await;
    let mut inbox = b.subscribe::<Ping>("test/bad/**").await.unwrap();
    until_received(&a, "test/bad/from/a", &mut inbox).await;
    let before = b.counters().snapshot();
    let good = swarmbridge_protocol::encode(&Ping { seq: 7, value: 1.0 }).unwrap();
    let mut nan = good.clone();
    let n = nan.len();
    nan[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
    let garbage: Vec<Vec<u8>> = vec![
        vec![],
        b"hello".to_vec(),
        vec![0xFF; 1000],
        good[..good.len() - 1].to_vec(),
        nan,
    ];
    for bytes in &garbage {
        a.put_raw("test/bad/from/intruder", bytes.clone())
            .await
            .unwrap();
    }
    a.put("test/bad/from/a", &Ping { seq: 8, value: 3.0 })
        .await
        .unwrap();
    let (_, msg) = timeout(LOST_AFTER, inbox.recv()).await.unwrap().unwrap();
    assert_eq!(
        msg.seq, 8,
        "the good message after the bad ones arrives, and only it"
    );
    let after = b.counters().snapshot();
    assert_eq!(after.dropped - before.dropped, garbage.len() as u64);
    assert_eq!(after.received - before.received, 1);
}

#[tokio::test(flavor = "multi_thread")]
async fn liveliness_sees_a_closed_session_go() {
    let (a, b) = pair().await;
    let mut watch = a.watch("test/alive/**").await.unwrap();
    let token = b.token("test/alive/b").await.unwrap();
    let (key, alive) = timeout(LOST_AFTER, watch.recv()).await.unwrap().unwrap();
    assert_eq!((key.as_str(), alive), ("test/alive/b", true));
    drop(token);
    b.close().await.unwrap();
    let (key, alive) = timeout(LOST_AFTER, watch.recv()).await.unwrap().unwrap();
    assert_eq!((key.as_str(), alive), ("test/alive/b", false));
}
