//! How a process joins the swarm's Zenoh network, and the Zenoh configuration that stands for it.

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::zenoh_err;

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
}
