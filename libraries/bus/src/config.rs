//! How a process joins the swarm's Zenoh network, and the Zenoh configuration that stands for it.

use std::path::PathBuf;

use crate::error::BusError;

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

/// How a process joins the swarm's Zenoh network: a Zenoh configuration file as Zenoh users
/// write it (JSON5, what `zenohd -c` reads), or swarmbridge's defaults for a swarm on one host,
/// with the fields given here layered on top. A field left `None` keeps what the base says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// The base: a Zenoh configuration file, or `None` for [`BusConfig::default`]'s.
    pub file: Option<PathBuf>,
    /// Peer or client.
    pub mode: Option<Mode>,
    /// Endpoints to connect to, e.g. `quic/10.0.0.1:7447`: replaces the base's.
    pub connect: Option<Vec<String>>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:0` (any free port): replaces the base's.
    pub listen: Option<Vec<String>>,
    /// Transport lease, ms: how long a silent (frozen) peer is kept before liveliness drops it.
    /// A crashed peer is seen at once (its sockets close); a frozen one only after this.
    pub lease_ms: Option<u64>,
    /// Multicast scouting. Off by default: tests and multi-swarm hosts must not join strangers.
    pub multicast_scouting: Option<bool>,
    /// Who opens a link between two peers found by gossip.
    pub autoconnect: Option<Autoconnect>,
}

impl Default for BusConfig {
    /// A peer on loopback: listening on any free port, a lease of 1 s, no multicast scouting.
    fn default() -> Self {
        Self {
            file: None,
            mode: Some(Mode::Peer),
            connect: Some(Vec::new()),
            listen: Some(vec!["tcp/127.0.0.1:0".to_owned()]),
            lease_ms: Some(1000),
            multicast_scouting: Some(false),
            autoconnect: Some(Autoconnect::default()),
        }
    }
}

impl BusConfig {
    /// The configuration file `path`, nothing layered on it yet.
    pub fn from_file(path: impl Into<PathBuf>) -> Self {
        Self {
            file: Some(path.into()),
            mode: None,
            connect: None,
            listen: None,
            lease_ms: None,
            multicast_scouting: None,
            autoconnect: None,
        }
    }

    /// The Zenoh configuration this stands for.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, BusError> {
        let mut config = match &self.file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| BusError::ConfigFile {
                path: path.clone(),
                message: e.to_string(),
            })?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &'static str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| BusError::Config {
                    key,
                    value,
                    message: e.to_string(),
                })
        };
        if let Some(mode) = self.mode {
            let mode = match mode {
                Mode::Peer => "\"peer\"",
                Mode::Client => "\"client\"",
            };
            set("mode", mode.to_owned())?;
        }
        if let Some(connect) = &self.connect {
            set("connect/endpoints", json_list(connect))?;
        }
        if let Some(listen) = &self.listen {
            set("listen/endpoints", json_list(listen))?;
        }
        if let Some(multicast) = self.multicast_scouting {
            set("scouting/multicast/enabled", multicast.to_string())?;
        }
        if let Some(autoconnect) = self.autoconnect {
            let to_peer = match autoconnect {
                Autoconnect::GreaterZid => "greater-zid",
                Autoconnect::Always => "always",
            };
            set(
                "scouting/gossip/autoconnect_strategy",
                format!("{{ peer: {{ to_router: \"always\", to_peer: \"{to_peer}\" }} }}"),
            )?;
        }
        if let Some(lease_ms) = self.lease_ms {
            set("transport/link/tx/lease", lease_ms.to_string())?;
            // Zenoh sends keep-alives lease/keep_alive times per lease; 4 is its default ratio.
            set("transport/link/tx/keep_alive", "4".to_owned())?;
        }
        Ok(config)
    }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|e| format!("{e:?}")).collect();
    format!("[{}]", quoted.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::zenoh_err;

    fn strategy(autoconnect: Autoconnect) -> String {
        let config = BusConfig {
            autoconnect: Some(autoconnect),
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

    /// A configuration file is read as Zenoh reads it, and what is set on top replaces its
    /// values while the rest stays the file's.
    #[test]
    fn a_configuration_file_is_the_base_of_the_flags() {
        let dir = std::env::temp_dir().join(format!("sb-bus-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("client.json5");
        std::fs::write(
            &file,
            r#"{ mode: "client", connect: { endpoints: ["tcp/198.18.0.1:7447"] },
                 transport: { link: { tx: { lease: 5000 } } } }"#,
        )
        .unwrap();
        let layered = BusConfig {
            lease_ms: Some(700),
            ..BusConfig::from_file(&file)
        };
        let z = layered.to_zenoh().unwrap_or_else(|e| panic!("{e}"));
        let get = |key| z.get_json(key).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(get("mode"), "\"client\"");
        assert!(get("connect/endpoints").contains("198.18.0.1:7447"));
        assert_eq!(get("transport/link/tx/lease"), "700");
        let missing = BusConfig::from_file(dir.join("none.json5")).to_zenoh();
        assert!(matches!(missing, Err(BusError::ConfigFile { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn only_the_greater_zid_dials_a_gossiped_peer_unless_told_otherwise() {
        assert!(strategy(Autoconnect::default()).contains("greater-zid"));
        assert!(!strategy(Autoconnect::Always).contains("greater-zid"));
    }
}
