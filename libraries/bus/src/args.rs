//! The command-line flags every process takes to join a swarm.

use crate::config::{Autoconnect, BusConfig, Mode};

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
        ] {
            let parent = Cli::parse_from(flags).bus;
            let child_flags = std::iter::once("x".to_owned()).chain(parent.to_args());
            let child = Cli::parse_from(child_flags).bus;
            assert_eq!(child.config(), parent.config());
        }
    }
}
