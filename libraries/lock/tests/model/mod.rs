//! The exhaustive interleaving checker of the neighbour lock: what a check covers ([`scope`]), the
//! toy swarm driving the real lock ([`world`]), and the breadth-first explorer of all its runs
//! ([`explore`]).

pub mod explore;
pub mod fingerprint;
pub mod scope;
pub mod world;
