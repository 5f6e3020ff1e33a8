//! The life of a swarm process: its run, its session, and leaving with its launcher.

use std::time::Duration;

use crate::args::BusArgs;
use crate::bus::Bus;
use crate::error::BusError;

/// The environment variable through which Zenoh sizes its runtimes, read once, when a process
/// first uses Zenoh; only the environment sets it.
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// Zenoh's runtimes for a world or an agent: one receive worker instead of Zenoh's two. Such a
/// process is one event loop (its tokio runtime has one worker too), and a swarm's processes
/// share the machine's cores, so more threads per process buy wake-ups across threads, not
/// parallel work (docs/RESULTS.md: `swarmbridge bench` with both sizings).
pub const SWARM_ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1))";

/// What a launcher adds to the environment of a world or an agent it spawns:
/// [`SWARM_ZENOH_RUNTIME`], unless the launcher's own environment sizes Zenoh's runtimes, which
/// the process then inherits.
#[must_use]
pub fn swarm_process_env() -> Option<(&'static str, &'static str)> {
    std::env::var_os(ZENOH_RUNTIME_ENV)
        .is_none()
        .then_some((ZENOH_RUNTIME_ENV, SWARM_ZENOH_RUNTIME))
}

/// A TCP port on 127.0.0.1 that was free a moment ago: for a seed endpoint that others must know
/// in advance (tests, the launcher). Processes that only need *a* port listen on port 0.
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// A UDP port on 127.0.0.1 that was free a moment ago, as [`free_loopback_port`]: for a QUIC seed.
pub fn free_loopback_udp_port() -> std::io::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?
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
    // Bounded: over QUIC (UDP) a peer that was killed sends no reset, and closing its link
    // waits out a timeout; a process that has done its work leaves rather than hang on that.
    if tokio::time::timeout(CLOSE_GRACE, bus.close())
        .await
        .is_err()
    {
        tracing::warn!(grace = ?CLOSE_GRACE, "the Zenoh session did not close in time; leaving");
    }
    result
}

/// How long a process waits for its Zenoh session to close before it leaves anyway.
const CLOSE_GRACE: Duration = Duration::from_secs(2);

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
