//! `swarmbridge certs`: credentials for a swarm started by hand, on one host or several: a swarm
//! CA, a certificate and key per identity (`world`, `agent-<i>`, `learner`, `launcher`,
//! `router`) with the identity as its common name, and a ready Zenoh configuration file for each
//! (QUIC endpoints, mutual TLS, access control). `swarmbridge_trust` says what each
//! file holds.

use std::path::PathBuf;

use anyhow::{Context, Result};
use swarmbridge_protocol::swarm::MAX_AGENTS;
use swarmbridge_trust::{
    Credentials, Deployment, Identity, PROTOCOL, Role, Topology, config_file, endpoint,
};

use crate::Refused;

/// Arguments of `swarmbridge certs`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Directory for the credentials and configuration files (created; files of the same names
    /// in it are replaced).
    #[arg(long)]
    out: PathBuf,
    /// Agents of the swarm: identities agent-0 … agent-<N-1>.
    #[arg(long)]
    agents: usize,
    /// How the processes meet: "peers" (every process connects to the world and finds the others
    /// by gossip) or "router" (every process is a client of one stock zenohd).
    #[arg(long, value_enum, default_value_t = TopologyArg::Peers)]
    topology: TopologyArg,
    /// Where the world (peers) or the router (router) is reached, e.g. quic/10.0.0.1:7447 (UDP). It
    /// listens on that port on every interface of its host.
    #[arg(long, default_value = "quic/127.0.0.1:7447")]
    endpoint: String,
    /// Where every peer but the world listens (peers only): any free port on every interface by
    /// default, which gossip tells the others.
    #[arg(long, default_value = "quic/0.0.0.0:0")]
    listen: String,
    /// Transport lease, ms: how soon a frozen or cut-off process is declared gone.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// Another name every certificate is valid for (a host name or address; repeatable), for
    /// tools that check names. swarmbridge checks identities by common name, not by address.
    #[arg(long = "host", value_name = "NAME")]
    hosts: Vec<String>,
}

/// `--topology`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TopologyArg {
    /// Zenoh peers.
    Peers,
    /// Zenoh clients of a router.
    Router,
}

/// The port of a secured (`quic/HOST:PORT`) endpoint.
fn secured_port(endpoint: &str) -> Option<&str> {
    let address = endpoint.strip_prefix(PROTOCOL)?.strip_prefix('/')?;
    let (_, port) = address.rsplit_once(':')?;
    port.parse::<u16>().ok().map(|_| port)
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    if args.agents == 0 || args.agents > MAX_AGENTS {
        return Err(Refused(format!(
            "--agents {}: must be in 1..={MAX_AGENTS}",
            args.agents
        ))
        .into());
    }
    let port = secured_port(&args.endpoint).ok_or_else(|| {
        Refused(format!(
            "--endpoint {}: must be {PROTOCOL}/HOST:PORT (only mutual-TLS links carry an identity)",
            args.endpoint
        ))
    })?;
    if !args.listen.starts_with(&format!("{PROTOCOL}/")) {
        return Err(Refused(format!(
            "--listen {}: must be a {PROTOCOL}/ endpoint",
            args.listen
        ))
        .into());
    }
    let identities = Identity::all(args.agents);
    let credentials = Credentials::generate(&args.out, &identities, &args.hosts)
        .with_context(|| format!("making credentials in {}", args.out.display()))?;
    let (topology, seed) = match args.topology {
        TopologyArg::Peers => (Topology::Peers, Identity::Role(Role::World)),
        TopologyArg::Router => (Topology::Router, Identity::Router),
    };
    let deployment = Deployment {
        topology,
        seed,
        seed_listen: endpoint(format!("0.0.0.0:{port}")),
        meet: args.endpoint.clone(),
        peer_listen: args.listen.clone(),
        lease_ms: args.lease_ms,
        inline: true,
    };
    deployment.write_all(&credentials, args.agents, &args.out)?;
    println!(
        "credentials of a swarm of {} agents ({:?}) in {}:",
        args.agents,
        topology,
        args.out.display()
    );
    println!("  ca.pem                the swarm CA (its key is not kept)");
    for identity in identities {
        let name = identity.name();
        // A peer swarm has no router to configure: its certificate only.
        let config = config_file(&args.out, identity);
        let config = config
            .file_name()
            .filter(|_| config.exists())
            .map(|f| format!(", {}", f.to_string_lossy()));
        println!("  {name}.pem, {name}.key.pem{}", config.unwrap_or_default());
    }
    println!(
        "give each process its own identity's files and --zenoh-config FILE (zenohd: -c FILE); \
         keep the .key.pem files private"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_secured_endpoints_with_a_port_are_taken() {
        assert_eq!(secured_port("quic/10.0.0.1:7447"), Some("7447"));
        assert_eq!(secured_port("quic/[::1]:7447"), Some("7447"));
        assert_eq!(secured_port("tcp/10.0.0.1:7447"), None);
        assert_eq!(secured_port("tls/10.0.0.1:7447"), None);
        assert_eq!(secured_port("quic/10.0.0.1"), None);
    }
}
