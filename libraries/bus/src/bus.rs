//! Typed messaging over a Zenoh session: what every process puts and subscribes to.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use swarmbridge_protocol::keys::{Keys, Role};
use swarmbridge_protocol::lock::AgentId;
use swarmbridge_protocol::{Message, decode, encode};
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

use crate::config::BusConfig;
use crate::error::{BusError, zenoh_err};

/// Message counts of one process: nothing is dropped without being counted.
#[derive(Debug, Default)]
pub struct Counters {
    sent: AtomicU64,
    received: AtomicU64,
    dropped: AtomicU64,
    refused: AtomicU64,
}

/// A snapshot of [`Counters`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CountSnapshot {
    /// Messages put.
    pub sent: u64,
    /// Messages received and decoded.
    pub received: u64,
    /// Messages received and dropped (malformed, oversized, wrong version or kind, invalid).
    pub dropped: u64,
    /// Messages decoded but refused by their receiver: their key names a sender they cannot
    /// have come from ([`Bus::refuse`]).
    pub refused: u64,
}

impl Counters {
    /// The counts now.
    pub fn snapshot(&self) -> CountSnapshot {
        CountSnapshot {
            sent: self.sent.load(Ordering::Relaxed),
            received: self.received.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
            refused: self.refused.load(Ordering::Relaxed),
        }
    }
}

/// How many keys a process keeps a declared publisher for. A swarm process puts on a handful of
/// keys (its neighbours', the world's, the learner's), far fewer; keys past it (a forwarding
/// tool's) are put without one.
pub const KEPT_PUBLISHERS: usize = 256;

/// Blocking congestion control: the swarm's messages are small and each one matters (a lost
/// grant only stalls, but a lost setpoint report stalls a lockstep).
const CONGESTION: CongestionControl = CongestionControl::Block;

/// Express: sent at once rather than held for batching; every message here is on the critical
/// path of a lockstep round.
const EXPRESS: bool = true;

/// Whether `config` makes a Zenoh peer (its mode, or Zenoh's default, which is peer).
fn is_peer(config: &zenoh::Config) -> bool {
    match config.get_json("mode") {
        Ok(mode) => matches!(mode.as_str(), "\"peer\"" | "null"),
        Err(_) => false,
    }
}

/// An open Zenoh session with typed messaging.
#[derive(Clone)]
pub struct Bus {
    pub(crate) session: zenoh::Session,
    counters: Arc<Counters>,
    /// A declared publisher per key put on: Zenoh routes a put on a bare key by matching it
    /// against every known subscription, each time, and that grows with the swarm; a declared
    /// publisher's key is resolved once and its route cached until subscriptions change.
    ///
    /// Peers only (`None` for a client). A client's publisher declares an interest to its
    /// router and sends by the subscribers the router tells it of; behind the stock router with
    /// the swarm's access control, an agent's puts then do not all reach the world (the hosts
    /// test of clients of a stock router fails). A client's puts are the router's to route.
    publishers: Option<Arc<Mutex<HashMap<String, zenoh::pubsub::Publisher<'static>>>>>,
}

impl Bus {
    /// Opens a session.
    pub async fn open(config: &BusConfig) -> Result<Self, BusError> {
        let config = config.to_zenoh()?;
        let publishers = is_peer(&config).then(Arc::default);
        let session = zenoh::open(config).await.map_err(zenoh_err)?;
        Ok(Self {
            session,
            counters: Arc::default(),
            publishers,
        })
    }

    /// The underlying session, for what this shell does not wrap (queries, admin space).
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// This process's message counts.
    pub fn counters(&self) -> &Arc<Counters> {
        &self.counters
    }

    /// Refuses a message that arrived on `key` but cannot have come from the sender the key
    /// names (`why`): counted and logged, never acted on. The transport's access control keeps
    /// such messages out; this is the check behind it.
    pub fn refuse(&self, key: &str, why: &str) {
        self.counters.refused.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(%key, why, "refused a message: its key names another sender");
    }

    /// The agent a message on `key` comes from: the one its key names, when that is an agent of
    /// a swarm of `agents` and the message itself says it is that agent (`claimed`). Anything
    /// else is refused and counted, because the access control lets agent i put only on keys
    /// that name i, so a body naming another agent is a forgery or a bug.
    pub fn from_agent(
        &self,
        keys: &Keys,
        key: &str,
        claimed: AgentId,
        agents: usize,
    ) -> Option<AgentId> {
        match keys.sender(key) {
            Some(Role::Agent(i)) if usize::from(i) < agents && i == claimed => Some(i),
            Some(Role::Agent(i)) if usize::from(i) < agents => {
                self.refuse(key, &format!("a message of agent {claimed}"));
                None
            }
            _ => {
                self.refuse(key, "not an agent of this swarm");
                None
            }
        }
    }

    /// Encodes and puts a message ([`CONGESTION`], [`EXPRESS`]).
    pub async fn put<M: Message>(&self, key: &str, message: &M) -> Result<(), BusError> {
        let bytes = encode(message).map_err(|source| BusError::Encode {
            key: key.to_owned(),
            source,
        })?;
        self.put_raw(key, bytes).await
    }

    /// Puts raw bytes: for forwarding and for fault-injection tools.
    pub async fn put_raw(&self, key: &str, bytes: Vec<u8>) -> Result<(), BusError> {
        if let Some(publishers) = &self.publishers {
            // Held only across Zenoh's put, which hands the message to the link's queue and
            // returns (it waits only while that queue is full, as a bare put would).
            let mut publishers = publishers
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if !publishers.contains_key(key) && publishers.len() < KEPT_PUBLISHERS {
                let publisher = zenoh::Wait::wait(
                    self.session
                        .declare_publisher(key.to_owned())
                        .congestion_control(CONGESTION)
                        .express(EXPRESS),
                )
                .map_err(zenoh_err)?;
                publishers.insert(key.to_owned(), publisher);
            }
            if let Some(publisher) = publishers.get(key) {
                zenoh::Wait::wait(publisher.put(bytes)).map_err(zenoh_err)?;
                self.counters.sent.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
        }
        zenoh::Wait::wait(
            self.session
                .put(key, bytes)
                .congestion_control(CONGESTION)
                .express(EXPRESS),
        )
        .map_err(zenoh_err)?;
        self.counters.sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Subscribes to a key expression and decodes what arrives as `M`.
    pub async fn subscribe<M: Message + Send + 'static>(
        &self,
        key_expr: &str,
    ) -> Result<Inbox<M>, BusError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let counters = Arc::clone(&self.counters);
        let subscriber = self
            .session
            .declare_subscriber(key_expr)
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                match decode::<M>(&sample.payload().to_bytes()) {
                    Ok(message) => {
                        counters.received.fetch_add(1, Ordering::Relaxed);
                        // A closed receiver means the process is shutting down.
                        let _ = tx.send((key.to_owned(), message));
                    }
                    Err(error) => {
                        counters.dropped.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(%key, %error, "dropped a bad message");
                    }
                }
            })
            .await
            .map_err(zenoh_err)?;
        Ok(Inbox {
            rx,
            _subscriber: subscriber,
        })
    }

    /// Closes the session, flushing what was put.
    pub async fn close(self) -> Result<(), BusError> {
        self.session.close().await.map_err(zenoh_err)
    }
}

/// Decoded messages arriving on a subscription, with the key each came on.
pub struct Inbox<M> {
    rx: mpsc::UnboundedReceiver<(String, M)>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl<M> Inbox<M> {
    /// The next message, or `None` once the session is closed.
    pub async fn recv(&mut self) -> Option<(String, M)> {
        self.rx.recv().await
    }

    /// A message if one is already waiting.
    pub fn try_recv(&mut self) -> Option<(String, M)> {
        self.rx.try_recv().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BusConfig, Mode};

    #[test]
    fn only_peers_declare_publishers() {
        let peer = BusConfig::default().to_zenoh().unwrap();
        assert!(is_peer(&peer));
        let client = BusConfig {
            mode: Some(Mode::Client),
            ..BusConfig::default()
        };
        assert!(!is_peer(&client.to_zenoh().unwrap()));
        assert!(
            is_peer(&zenoh::Config::default()),
            "Zenoh's own default is a peer"
        );
    }
}
