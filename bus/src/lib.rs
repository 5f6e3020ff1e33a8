//! The Zenoh shell shared by every swarmbridge process.
//!
//! - [`BusConfig`]: how a process joins the swarm (peer or client mode, endpoints, transport lease,
//!   multicast scouting), from command-line flags, so the same binaries run on one machine or on
//!   several hosts;
//! - [`Bus`]: typed `put` and `subscribe` over the [`swarmbridge_protocol`] codec. A message that
//!   fails to decode is counted, logged with the key it came on (keys name their sender) and
//!   dropped — never a panic, never a silent loss;
//! - liveliness tokens and watchers, the crash detector of the lock protocol.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use swarmbridge_protocol::{Message, decode, encode};
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

/// A failure of the bus (set-up or sending).
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// A configuration value Zenoh refused.
    #[error("invalid Zenoh configuration {key} = {value}: {message}")]
    Config {
        /// Configuration key.
        key: &'static str,
        /// Value given.
        value: String,
        /// Zenoh's message.
        message: String,
    },
    /// Zenoh failed to open the session or declare an entity.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A message could not be encoded (a bug of the sender).
    #[error("cannot encode message for {key}: {source}")]
    Encode {
        /// Destination key.
        key: String,
        /// Why.
        source: swarmbridge_protocol::EncodeError,
    },
}

fn zenoh_err(e: impl std::fmt::Display) -> BusError {
    BusError::Zenoh(e.to_string())
}

/// Whether a process is a Zenoh peer (direct links, gossip discovery) or a client of a router.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Peer: talks to other peers directly; no router needed.
    #[default]
    Peer,
    /// Client: all traffic through the router(s) it connects to.
    Client,
}

/// Which of two peers that learn of each other by gossip opens the link between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Autoconnect {
    /// Only the one with the greater Zenoh id. Both dialling gives one session two links, and
    /// when the lease expires on one side only, Zenoh can leave that session split for good: one
    /// direction's declarations lost, its data never routed again (eclipse-zenoh/zenoh#2806).
    #[default]
    GreaterZid,
    /// Both (Zenoh's default): for networks where only one side can reach the other.
    Always,
}

/// How a process joins the swarm's Zenoh network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// Peer or client.
    pub mode: Mode,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:0` (any free port).
    pub listen: Vec<String>,
    /// Transport lease, ms: how long a silent (frozen) peer is kept before liveliness drops it.
    /// A crashed peer is seen at once (its sockets close); a frozen one only after this.
    pub lease_ms: u64,
    /// Multicast scouting. Off by default: tests and multi-swarm hosts must not join strangers.
    pub multicast_scouting: bool,
    /// Who opens a link between two peers found by gossip.
    pub autoconnect: Autoconnect,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            mode: Mode::Peer,
            connect: Vec::new(),
            listen: vec!["tcp/127.0.0.1:0".to_owned()],
            lease_ms: 1000,
            multicast_scouting: false,
            autoconnect: Autoconnect::default(),
        }
    }
}

impl BusConfig {
    /// The Zenoh configuration this stands for.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, BusError> {
        let mut config = zenoh::Config::default();
        let mut set = |key: &'static str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| BusError::Config {
                    key,
                    value,
                    message: e.to_string(),
                })
        };
        let mode = match self.mode {
            Mode::Peer => "\"peer\"",
            Mode::Client => "\"client\"",
        };
        set("mode", mode.to_owned())?;
        set("connect/endpoints", json_list(&self.connect))?;
        set("listen/endpoints", json_list(&self.listen))?;
        set(
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        let to_peer = match self.autoconnect {
            Autoconnect::GreaterZid => "greater-zid",
            Autoconnect::Always => "always",
        };
        set(
            "scouting/gossip/autoconnect_strategy",
            format!("{{ peer: {{ to_router: \"always\", to_peer: \"{to_peer}\" }} }}"),
        )?;
        set("transport/link/tx/lease", self.lease_ms.to_string())?;
        // Zenoh sends keep-alives lease/keep_alive times per lease; 4 is its default ratio.
        set("transport/link/tx/keep_alive", "4".to_owned())?;
        Ok(config)
    }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// Message counts of one process: nothing is dropped without being counted.
#[derive(Debug, Default)]
pub struct Counters {
    sent: AtomicU64,
    received: AtomicU64,
    dropped: AtomicU64,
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
}

impl Counters {
    /// The counts now.
    pub fn snapshot(&self) -> CountSnapshot {
        CountSnapshot {
            sent: self.sent.load(Ordering::Relaxed),
            received: self.received.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
        }
    }
}

/// An open Zenoh session with typed messaging.
#[derive(Clone)]
pub struct Bus {
    session: zenoh::Session,
    counters: Arc<Counters>,
}

impl Bus {
    /// Opens a session.
    pub async fn open(config: &BusConfig) -> Result<Self, BusError> {
        let session = zenoh::open(config.to_zenoh()?).await.map_err(zenoh_err)?;
        Ok(Self {
            session,
            counters: Arc::default(),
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

    /// Encodes and puts a message. Blocking congestion control: the swarm's messages are small and
    /// each one matters (a lost grant only stalls, but a lost setpoint report stalls a lockstep).
    pub async fn put<M: Message>(&self, key: &str, message: &M) -> Result<(), BusError> {
        let bytes = encode(message).map_err(|source| BusError::Encode {
            key: key.to_owned(),
            source,
        })?;
        self.put_raw(key, bytes).await
    }

    /// Puts raw bytes: for forwarding and for fault-injection tools.
    pub async fn put_raw(&self, key: &str, bytes: Vec<u8>) -> Result<(), BusError> {
        self.session
            .put(key, bytes)
            .congestion_control(CongestionControl::Block)
            // Express: sent at once rather than held for batching; every message here is on the
            // critical path of a lockstep round.
            .express(true)
            .await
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

    /// Declares a liveliness token: peers watching a matching expression see it appear now and
    /// vanish when this process dies (at once) or freezes (after the transport lease).
    pub async fn token(&self, key: &str) -> Result<zenoh::liveliness::LivelinessToken, BusError> {
        self.session
            .liveliness()
            .declare_token(key)
            .await
            .map_err(zenoh_err)
    }

    /// Watches liveliness tokens under a key expression, current ones included.
    pub async fn watch(&self, key_expr: &str) -> Result<Liveliness, BusError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(key_expr)
            .history(true)
            .callback(move |sample| {
                let alive = sample.kind() == SampleKind::Put;
                let _ = tx.send((sample.key_expr().as_str().to_owned(), alive));
            })
            .await
            .map_err(zenoh_err)?;
        Ok(Liveliness {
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

/// Liveliness changes under a key expression: `(key, alive)`.
pub struct Liveliness {
    rx: mpsc::UnboundedReceiver<(String, bool)>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Liveliness {
    /// The next change, or `None` once the session is closed.
    pub async fn recv(&mut self) -> Option<(String, bool)> {
        self.rx.recv().await
    }
}

/// A TCP port on 127.0.0.1 that was free a moment ago: for a seed endpoint that others must know
/// in advance (tests, the launcher). Processes that only need *a* port listen on port 0.
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// The flags every process of a swarm takes: which swarm (the run name, the key prefix) and how
/// to join its Zenoh network.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Run name: the key prefix shared by every process of this swarm.
    #[arg(long)]
    pub run: String,
    /// How to join the swarm's Zenoh network.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Leave the swarm when stdin reaches its end. A launcher passes a pipe it holds, so that
    /// its children stop with it even when it is killed outright (SIGKILL), which no signal
    /// handler of its own can pass on.
    #[arg(long)]
    pub exit_with_stdin: bool,
}

/// Why a process could not join its swarm.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    /// The run name is not one key chunk.
    #[error("invalid run name: {0}")]
    Run(#[from] swarmbridge_protocol::Invalid),
    /// The Zenoh session could not be opened.
    #[error("opening the Zenoh session: {0}")]
    Bus(#[from] BusError),
}

/// The life of every swarm process: the Zenoh session the flags describe, `body` with it and the
/// run's keys, then the session closed whatever `body` returned. With `--exit-with-stdin`,
/// `body` is abandoned when stdin ends: the process leaves as a crashed one would (its
/// liveliness tokens go with the session), which every peer already tolerates.
pub async fn serve<F, Fut, E>(args: &ProcessArgs, body: F) -> Result<(), E>
where
    F: FnOnce(Bus, swarmbridge_protocol::keys::Keys) -> Fut,
    Fut: Future<Output = Result<(), E>>,
    E: From<JoinError>,
{
    let keys = swarmbridge_protocol::keys::Keys::new(&args.run).map_err(JoinError::from)?;
    let bus = Bus::open(&args.bus.config())
        .await
        .map_err(JoinError::from)?;
    let result = if args.exit_with_stdin {
        tokio::select! {
            result = body(bus.clone(), keys) => result,
            () = stdin_closed() => {
                tracing::warn!("stdin closed: the launcher is gone; leaving the swarm");
                Ok(())
            }
        }
    } else {
        body(bus.clone(), keys).await
    };
    bus.close().await.ok();
    result
}

/// Resolves when stdin reaches its end or cannot be read; never if no thread can watch it.
async fn stdin_closed() {
    use std::io::Read;
    let (closed, on_closed) = tokio::sync::oneshot::channel();
    // A plain thread, not `spawn_blocking`: the runtime waits for its blocking pool when it shuts
    // down, and this read ends only with the launcher.
    let watcher = std::thread::Builder::new()
        .name("stdin-watch".to_owned())
        .spawn(move || {
            let mut stdin = std::io::stdin().lock();
            let mut scratch = [0_u8; 256];
            loop {
                match stdin.read(&mut scratch) {
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Ok(0) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            let _ = closed.send(());
        });
    match watcher {
        Ok(_) => {
            let _ = on_closed.await;
        }
        Err(error) => {
            tracing::warn!(%error, "cannot watch stdin; --exit-with-stdin has no effect");
            std::future::pending::<()>().await;
        }
    }
}

/// The command-line flags every swarmbridge process takes to join a swarm.
#[derive(Debug, Clone, clap::Args)]
pub struct BusArgs {
    /// Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447 or a router's address.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable); tcp/127.0.0.1:0 picks a free port.
    #[arg(
        long = "listen",
        value_name = "ENDPOINT",
        default_value = "tcp/127.0.0.1:0"
    )]
    pub listen: Vec<String>,
    /// Join as a Zenoh client of a router instead of as a peer.
    #[arg(long)]
    pub client: bool,
    /// Transport lease, ms: a frozen peer is declared gone after this.
    #[arg(long, default_value_t = 1000)]
    pub lease_ms: u64,
    /// Enable multicast scouting (off: only the given endpoints and gossip are used).
    #[arg(long)]
    pub multicast_scouting: bool,
    /// Which of two peers found by gossip opens the link between them: greater-zid (only one,
    /// which keeps Zenoh from splitting a session) or always (both; when only one can reach the other).
    #[arg(long, value_enum, default_value_t = Autoconnect::GreaterZid)]
    pub autoconnect: Autoconnect,
}

impl BusArgs {
    /// The bus configuration these flags stand for.
    pub fn config(&self) -> BusConfig {
        BusConfig {
            mode: if self.client {
                Mode::Client
            } else {
                Mode::Peer
            },
            connect: self.connect.clone(),
            listen: if self.client {
                Vec::new()
            } else {
                self.listen.clone()
            },
            lease_ms: self.lease_ms,
            multicast_scouting: self.multicast_scouting,
            autoconnect: self.autoconnect,
        }
    }

    /// The flags as arguments, for a launcher passing them on to a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        for c in &self.connect {
            args.extend(["--connect".to_owned(), c.clone()]);
        }
        if self.client {
            args.push("--client".to_owned());
        } else {
            for l in &self.listen {
                args.extend(["--listen".to_owned(), l.clone()]);
            }
        }
        args.extend(["--lease-ms".to_owned(), self.lease_ms.to_string()]);
        if self.multicast_scouting {
            args.push("--multicast-scouting".to_owned());
        }
        if let Some(value) = clap::ValueEnum::to_possible_value(&self.autoconnect) {
            args.extend(["--autoconnect".to_owned(), value.get_name().to_owned()]);
        }
        args
    }
}

/// Logs to stderr for a swarmbridge process: `RUST_LOG` if set, else info for swarmbridge and
/// warnings only from Zenoh (whose info lines would drown the process's own). Colours only on a
/// terminal: the launcher sends children's stderr to log files, which tools and tests grep.
pub fn init_logging() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strategy(autoconnect: Autoconnect) -> String {
        let config = BusConfig {
            autoconnect,
            ..BusConfig::default()
        };
        config
            .to_zenoh()
            .and_then(|c| {
                c.get_json("scouting/gossip/autoconnect_strategy")
                    .map_err(zenoh_err)
            })
            .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn only_the_greater_zid_dials_a_gossiped_peer_unless_told_otherwise() {
        assert!(strategy(Autoconnect::default()).contains("greater-zid"));
        assert!(!strategy(Autoconnect::Always).contains("greater-zid"));
    }

    #[test]
    fn the_flags_given_to_a_child_mean_what_they_meant_to_the_parent() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            bus: BusArgs,
        }
        for flags in [
            &["x"][..],
            &["x", "--autoconnect", "always", "--lease-ms", "300"],
        ] {
            let parent = Cli::parse_from(flags).bus;
            let child_flags = std::iter::once("x".to_owned()).chain(parent.to_args());
            let child = Cli::parse_from(child_flags).bus;
            assert_eq!(child.config(), parent.config());
        }
    }
}
