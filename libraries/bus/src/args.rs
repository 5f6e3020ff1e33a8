//! The command-line flags every process takes to join a swarm.

use std::path::PathBuf;

use crate::config::{Autoconnect, BusConfig, Mode};

/// The command-line flags every swarmbridge process takes to join a swarm: a Zenoh configuration
/// file, and flags layered on top of it (or on swarmbridge's defaults without one).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BusArgs {
    /// Zenoh configuration file, JSON5 as zenohd reads it (endpoints, mutual TLS, access control; see
    /// deploy/ and `swarmbridge certs`): the base the flags below are layered on. Without it, a
    /// peer on loopback (listening on tcp/127.0.0.1:0, lease 1000 ms, no multicast scouting).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh endpoint to connect to (repeatable), e.g. quic/10.0.0.1:7447: replaces the file's.
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:0 (any free port): replaces
    /// the file's.
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Join as a Zenoh client of a router instead of as a peer (a client listens on nothing).
    #[arg(long)]
    pub client: bool,
    /// Transport lease, ms: a frozen peer is declared gone after this (default 1000 without a
    /// configuration file).
    #[arg(long)]
    pub lease_ms: Option<u64>,
    /// Enable multicast scouting (off by default: only the given endpoints and gossip are used).
    #[arg(long)]
    pub multicast_scouting: bool,
    /// Which of two peers found by gossip opens the link between them: greater-zid (only one,
    /// which keeps Zenoh from splitting a session; the default) or always (both; when only one
    /// can reach the other).
    #[arg(long, value_enum)]
    pub autoconnect: Option<Autoconnect>,
}

impl BusArgs {
    /// The bus configuration these flags stand for.
    pub fn config(&self) -> BusConfig {
        let base = self
            .zenoh_config
            .as_ref()
            .map_or_else(BusConfig::default, BusConfig::from_file);
        let listen = if self.client {
            Some(Vec::new())
        } else {
            Some(self.listen.clone()).filter(|l| !l.is_empty())
        };
        BusConfig {
            mode: self.client.then_some(Mode::Client).or(base.mode),
            connect: Some(self.connect.clone())
                .filter(|c| !c.is_empty())
                .or(base.connect),
            listen: listen.or(base.listen),
            lease_ms: self.lease_ms.or(base.lease_ms),
            multicast_scouting: self
                .multicast_scouting
                .then_some(true)
                .or(base.multicast_scouting),
            autoconnect: self.autoconnect.or(base.autoconnect),
            file: base.file,
        }
    }

    /// The flags as arguments, for a launcher passing them on to a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(file) = &self.zenoh_config {
            args.extend(["--zenoh-config".to_owned(), file.display().to_string()]);
        }
        for c in &self.connect {
            args.extend(["--connect".to_owned(), c.clone()]);
        }
        if self.client {
            args.push("--client".to_owned());
        }
        for l in &self.listen {
            args.extend(["--listen".to_owned(), l.clone()]);
        }
        if let Some(lease_ms) = self.lease_ms {
            args.extend(["--lease-ms".to_owned(), lease_ms.to_string()]);
        }
        if self.multicast_scouting {
            args.push("--multicast-scouting".to_owned());
        }
        if let Some(value) = self
            .autoconnect
            .and_then(|a| clap::ValueEnum::to_possible_value(&a))
        {
            args.extend(["--autoconnect".to_owned(), value.get_name().to_owned()]);
        }
        args
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            &[
                "x",
                "--zenoh-config",
                "z.json5",
                "--client",
                "--connect",
                "quic/h:1",
            ],
        ] {
            let parent = Cli::parse_from(flags).bus;
            let child_flags = std::iter::once("x".to_owned()).chain(parent.to_args());
            let child = Cli::parse_from(child_flags).bus;
            assert_eq!(child.config(), parent.config());
        }
    }

    /// A flag given overrides the file; a flag not given leaves the file's value, where without
    /// a file swarmbridge's defaults apply.
    #[test]
    fn flags_are_layered_on_the_configuration_file() {
        use clap::Parser;
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            bus: BusArgs,
        }
        let plain = Cli::parse_from(["x"]).bus.config();
        assert_eq!(plain, BusConfig::default());
        let filed = Cli::parse_from(["x", "--zenoh-config", "z.json5"])
            .bus
            .config();
        assert_eq!(filed, BusConfig::from_file("z.json5"));
        let layered = Cli::parse_from(["x", "--zenoh-config", "z.json5", "--lease-ms", "300"])
            .bus
            .config();
        assert_eq!(layered.lease_ms, Some(300));
        assert_eq!((layered.listen, layered.mode), (None, None));
        let client = Cli::parse_from(["x", "--client"]).bus.config();
        assert_eq!(client.mode, Some(Mode::Client));
        assert_eq!(
            client.listen,
            Some(Vec::new()),
            "a client listens on nothing"
        );
    }
}
