//! One logging set-up for every process.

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
