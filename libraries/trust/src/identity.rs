//! The identities of a swarm: a certificate's common name for each.

use swarmbridge_protocol::keys::Role;

/// One identity of a swarm: a process role, or the router a client-mode swarm goes through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Identity {
    /// A process of the swarm.
    Role(Role),
    /// A stock `zenohd` router: it relays, and owns no key.
    Router,
}

impl Identity {
    /// The common name of the identity's certificate, and the name of its files.
    pub fn name(self) -> String {
        match self {
            Self::Role(role) => role.name(),
            Self::Router => "router".to_owned(),
        }
    }

    /// Every identity of a swarm of `agents` agents, the router included.
    pub fn all(agents: usize) -> Vec<Self> {
        Role::all(agents)
            .map(Self::Role)
            .chain(std::iter::once(Self::Router))
            .collect()
    }
}
