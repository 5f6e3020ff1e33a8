//! Who may speak in a swarm, and how Zenoh is told (DESIGN §9).
//!
//! The safety argument of the neighbour lock holds only if every message comes from the process
//! its key names. So every process has an identity ([`Identity`]: a [`Role`] of the protocol's
//! key table, or the router), a certificate from the swarm's own CA whose common name is that
//! identity ([`credentials`]), mutual TLS on every Zenoh link, and Zenoh access control that lets
//! each identity put only on the keys its role owns ([`acl`], generated from
//! [`swarmbridge_protocol::keys::Keys::owned_by`], the one table of who owns what). [`zenoh_config`]
//! writes the Zenoh configuration file of each identity, as `zenohd` and every swarmbridge
//! process read it.
//!
//! No cryptography of its own: certificates come from `rcgen`, the TLS is Zenoh's (rustls, inside
//! its QUIC transport).

pub mod acl;
pub mod credentials;
pub mod identity;
pub mod zenoh_config;

pub use credentials::{Credentials, TrustError};
pub use identity::Identity;
pub use swarmbridge_protocol::keys::Role;
pub use zenoh_config::{Deployment, PROTOCOL, Topology, config_file, endpoint};
