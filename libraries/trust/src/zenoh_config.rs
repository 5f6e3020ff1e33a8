//! The Zenoh configuration file of each identity (JSON5, what `zenohd -c` and every swarmbridge
//! process's `--zenoh-config` read): endpoints, mutual TLS with the swarm's certificates over
//! Zenoh's QUIC transport ([`PROTOCOL`]), every other link refused, the transport lease, and the
//! access-control rules.
//!
//! QUIC rather than Zenoh's `tls` link: that one reads and writes a single rustls stream from two
//! tasks at once, and under load a write that meets a read mid-record fails ("handshake not
//! complete") and the link drops (eclipse-zenoh/zenoh#2557); QUIC (quinn) runs TLS 1.3 inside
//! the same certificates, checks and common names.
//!
//! The file carries the CA's certificate and the identity's own certificate and private key
//! inline (base64 of their PEM text), so that deploying a process is copying one file to its host;
//! it is written readable by its owner only. Or, for files kept where a deployment keeps its
//! certificates ([`Deployment::inline`] false), it names them by path.
//!
//! Name verification on connect is off, on purpose: an identity is its certificate's common
//! name, checked by the access control on every link, not the address it was reached at; and the
//! addresses peers learn from each other by gossip are not known when certificates are made. A
//! certificate that does not chain to the swarm CA is refused either way.

use std::path::{Path, PathBuf};

use base64::prelude::{BASE64_STANDARD, Engine};
use serde_json::{Value, json};

use crate::acl::{Side, access_control};
use crate::credentials::{Credentials, TrustError, write_secret};
use crate::identity::Identity;

/// The Zenoh protocol of every secured link (its endpoints are `quic/HOST:PORT`, over UDP).
pub const PROTOCOL: &str = "quic";

/// The secured endpoint at `address` (`HOST:PORT`).
pub fn endpoint(address: impl std::fmt::Display) -> String {
    format!("{PROTOCOL}/{address}")
}

/// How the processes of a swarm meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// Zenoh peers: everyone connects to a seed and finds the others by gossip.
    Peers,
    /// Zenoh clients of one router (a stock `zenohd`), which relays and checks everything.
    Router,
}

/// Where a swarm's processes meet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Deployment {
    /// Peers or a router.
    pub topology: Topology,
    /// The seed of a peer swarm (the router listens instead in a router swarm).
    pub seed: Identity,
    /// Where the seed (or the router) listens, e.g. `quic/0.0.0.0:7447`.
    pub seed_listen: String,
    /// Where everyone else connects, e.g. `quic/198.18.0.1:7447`.
    pub meet: String,
    /// Where a peer other than the seed listens, e.g. `quic/0.0.0.0:0` (any free port).
    pub peer_listen: String,
    /// The transport lease, ms: how soon a frozen or cut-off process is declared gone.
    pub lease_ms: u64,
    /// Carry the certificates and key inline (else name their files in the credentials'
    /// directory).
    pub inline: bool,
}

impl Deployment {
    /// A peer swarm on this host: `seed` listens on loopback at `port`, everyone else dials it
    /// and listens on any free loopback port; certificates inline.
    pub fn loopback(seed: Identity, port: u16, lease_ms: u64) -> Self {
        let seed_endpoint = endpoint(format!("127.0.0.1:{port}"));
        Self {
            topology: Topology::Peers,
            seed,
            seed_listen: seed_endpoint.clone(),
            meet: seed_endpoint,
            peer_listen: endpoint("127.0.0.1:0"),
            lease_ms,
            inline: true,
        }
    }

    /// The Zenoh configuration of `identity` in a swarm of `agents` agents.
    pub fn zenoh_config(
        &self,
        credentials: &Credentials,
        identity: Identity,
        agents: usize,
    ) -> Result<Value, TrustError> {
        // Zenoh reads `<item>` as a file path and `<item>_base64` as the file's content.
        let (suffix, file): (&str, &dyn Fn(PathBuf) -> Result<String, TrustError>) = if self.inline
        {
            ("_base64", &|path| {
                let pem = std::fs::read(&path).map_err(|source| TrustError::Io { path, source })?;
                Ok(BASE64_STANDARD.encode(pem))
            })
        } else {
            ("", &|path| Ok(path.display().to_string()))
        };
        let certificate = file(credentials.certificate(identity))?;
        let key = file(credentials.key(identity))?;
        let mut tls = json!({
            "enable_mtls": true,
            "verify_name_on_connect": false,
        });
        for (item, value) in [
            ("root_ca_certificate", file(credentials.ca())?),
            ("listen_certificate", certificate.clone()),
            ("listen_private_key", key.clone()),
            ("connect_certificate", certificate),
            ("connect_private_key", key),
        ] {
            tls[format!("{item}{suffix}")] = Value::String(value);
        }
        let transport = json!({
            "link": {
                // Plain links carry no identity: refuse them.
                "protocols": [PROTOCOL],
                "tx": { "lease": self.lease_ms, "keep_alive": 4 },
                "tls": tls,
            }
        });
        let router = identity == Identity::Router;
        let (mode, side, listen, connect): (&str, Side, Vec<&str>, Vec<&str>) = match self.topology
        {
            Topology::Router if router => ("router", Side::Router, vec![&self.seed_listen], vec![]),
            Topology::Router => ("client", Side::Client, vec![], vec![&self.meet]),
            Topology::Peers if identity == self.seed => {
                ("peer", Side::Peer, vec![&self.seed_listen], vec![])
            }
            Topology::Peers => (
                "peer",
                Side::Peer,
                vec![&self.peer_listen],
                vec![&self.meet],
            ),
        };
        let mut scouting = json!({ "multicast": { "enabled": false } });
        if mode == "peer" {
            // Only the greater Zenoh id dials a peer found by gossip: two links in one session
            // can leave it split for good after a one-sided lease expiry (eclipse-zenoh/zenoh#2806).
            scouting["gossip"] = json!({
                "enabled": true,
                "autoconnect_strategy": { "peer": { "to_router": "always", "to_peer": "greater-zid" } },
            });
        }
        Ok(json!({
            "mode": mode,
            "listen": { "endpoints": listen },
            "connect": { "endpoints": connect },
            "scouting": scouting,
            "transport": transport,
            "access_control": access_control(agents, side),
        }))
    }

    /// Writes the Zenoh configuration of every identity of a swarm of `agents` agents into
    /// `dir`, as [`config_file`] names them.
    pub fn write_all(
        &self,
        credentials: &Credentials,
        agents: usize,
        dir: &Path,
    ) -> Result<(), TrustError> {
        std::fs::create_dir_all(dir).map_err(|source| TrustError::Io {
            path: dir.to_owned(),
            source,
        })?;
        let members = Identity::all(agents).into_iter();
        // A peer swarm has no router to configure.
        let members =
            members.filter(|&i| i != Identity::Router || self.topology == Topology::Router);
        for identity in members {
            let config = self.zenoh_config(credentials, identity, agents)?;
            let text = format!(
                "// Zenoh configuration of `{}` in a swarm of {agents} agents ({:?}), made by \
                 swarmbridge.\n// Read by `zenohd -c FILE` and by every swarmbridge process's \
                 --zenoh-config FILE.\n{config:#}\n",
                identity.name(),
                self.topology,
            );
            write_secret(&config_file(dir, identity), text.as_bytes())?;
        }
        Ok(())
    }
}

/// The Zenoh configuration file of `identity` in `dir`.
pub fn config_file(dir: &Path, identity: Identity) -> PathBuf {
    dir.join(format!("{}.json5", identity.name()))
}
