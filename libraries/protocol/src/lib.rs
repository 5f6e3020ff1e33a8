//! The wire contract between swarmbridge processes: every message ([`swarm`], [`lock`], [`learning`]), the key
//! expressions they travel on ([`keys`]), and the versioned, size-bounded, validating codec
//! ([`codec`]). Depends on no other crate of the workspace, so any process (or an outside tool)
//! can speak it.

pub mod codec;
pub mod keys;
pub mod learning;
pub mod lock;
pub mod swarm;

pub use codec::{
    DecodeError, EncodeError, Invalid, Message, MessageKind, PROTOCOL_VERSION, decode, encode,
};
