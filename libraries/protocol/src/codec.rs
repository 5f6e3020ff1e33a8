//! The wire format: a 6-byte header, then the message in bincode.
//!
//! ```text
//! offset 0  2 bytes  magic "SB"
//! offset 2  2 bytes  protocol version, little endian (PROTOCOL_VERSION)
//! offset 4  1 byte   message kind (MessageKind)
//! offset 5  1 byte   reserved, 0
//! offset 6  ...      payload: bincode 2, standard config (varint integers, little endian)
//! ```
//!
//! Decoding checks, in order: the size bound of the kind, the header, the bincode payload (with
//! the same size limit, so a forged length cannot make it allocate more), that no bytes trail, and
//! the message's own validation (finite numbers, bounded lists, ids in range). A message that fails
//! any of them is returned as a [`DecodeError`] for the receiver to count, log and drop.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// Version of the wire contract. Bumped on any incompatible change; peers of another version are
/// refused at decode, so a mixed deployment fails loudly instead of misreading messages.
pub const PROTOCOL_VERSION: u16 = 2;

const MAGIC: [u8; 2] = *b"SB";
const HEADER_BYTES: usize = 6;
/// No message of any kind may exceed this, header included.
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

/// Which message a payload holds: one byte on the wire, so that a message sent to the wrong key
/// is recognised as such rather than decoded as garbage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
#[allow(missing_docs)]
pub enum MessageKind {
    WorldToAgent = 1,
    AgentToWorld = 2,
    Peer = 3,
    Transition = 4,
    Weights = 5,
    Report = 6,
    Control = 7,
    Pace = 8,
    Progress = 9,
    /// Only for the codec's own tests and for tools that probe a key.
    Probe = 255,
}

/// A message type of the wire contract.
pub trait Message: Serialize + DeserializeOwned {
    /// Its kind byte.
    const KIND: MessageKind;
    /// Its size bound in bytes, header included (at most [`MAX_MESSAGE_BYTES`]).
    const MAX_BYTES: usize;
    /// Checks what the type system cannot: finite numbers, list lengths, ids in range.
    fn validate(&self) -> Result<(), Invalid>;
}

/// A decoded message broke a rule of its type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {field}: {reason}")]
pub struct Invalid {
    /// Which field.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl Invalid {
    /// A rule broken by `field`.
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        Self {
            field,
            reason: reason.into(),
        }
    }
}

/// Why bytes were not accepted as a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Larger than the kind's bound.
    #[error("message of {len} bytes exceeds the {max}-byte bound")]
    TooLarge {
        /// Received length.
        len: usize,
        /// The bound.
        max: usize,
    },
    /// Shorter than the header.
    #[error("message of {len} bytes is shorter than the {HEADER_BYTES}-byte header")]
    TooShort {
        /// Received length.
        len: usize,
    },
    /// Not a swarmbridge message.
    #[error("bad magic bytes {0:02x?}")]
    BadMagic([u8; 2]),
    /// Another protocol version.
    #[error("protocol version {got}, expected {PROTOCOL_VERSION}")]
    Version {
        /// Version in the header.
        got: u16,
    },
    /// A message of another kind.
    #[error("message kind {got}, expected {expected:?}")]
    WrongKind {
        /// Kind byte in the header.
        got: u8,
        /// Kind the receiver expects.
        expected: MessageKind,
    },
    /// The payload is not a valid encoding of the type.
    #[error("malformed payload: {0}")]
    Malformed(String),
    /// Bytes left after the payload.
    #[error("{0} bytes trail the payload")]
    Trailing(usize),
    /// The payload decoded but broke a rule of its type.
    #[error(transparent)]
    Invalid(#[from] Invalid),
}

/// Why a message could not be encoded (a bug on the sender's side, never the network's).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The message breaks a rule of its type.
    #[error(transparent)]
    Invalid(#[from] Invalid),
    /// The encoding exceeds the kind's bound.
    #[error("encoded message of {len} bytes exceeds the {max}-byte bound")]
    TooLarge {
        /// Encoded length.
        len: usize,
        /// The bound.
        max: usize,
    },
    /// bincode refused the value.
    #[error("cannot encode: {0}")]
    Bincode(String),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes a message with its header, validating it first so that a sender never emits what a
/// receiver would drop.
pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, EncodeError> {
    message.validate()?;
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out.push(M::KIND as u8);
    out.push(0);
    bincode::serde::encode_into_std_write(message, &mut out, config())
        .map_err(|e| EncodeError::Bincode(e.to_string()))?;
    let max = M::MAX_BYTES.min(MAX_MESSAGE_BYTES);
    if out.len() > max {
        return Err(EncodeError::TooLarge {
            len: out.len(),
            max,
        });
    }
    Ok(out)
}

/// Decodes and validates a message of type `M`.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    let max = M::MAX_BYTES.min(MAX_MESSAGE_BYTES);
    if bytes.len() > max {
        return Err(DecodeError::TooLarge {
            len: bytes.len(),
            max,
        });
    }
    let Some((header, payload)) = bytes.split_first_chunk::<HEADER_BYTES>() else {
        return Err(DecodeError::TooShort { len: bytes.len() });
    };
    if header[..2] != MAGIC {
        return Err(DecodeError::BadMagic([header[0], header[1]]));
    }
    let version = u16::from_le_bytes([header[2], header[3]]);
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version { got: version });
    }
    if header[4] != M::KIND as u8 {
        return Err(DecodeError::WrongKind {
            got: header[4],
            expected: M::KIND,
        });
    }
    let (message, used): (M, usize) = bincode::serde::decode_from_slice(payload, config())
        .map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if used != payload.len() {
        return Err(DecodeError::Trailing(payload.len() - used));
    }
    message.validate()?;
    Ok(message)
}

/// Checks that every number is finite: NaN or infinity in a state or setpoint would poison every
/// comparison of the safety filter downstream.
pub fn check_finite(field: &'static str, values: &[f64]) -> Result<(), Invalid> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Invalid::new(field, format!("element {i} is {}", values[i]))),
    }
}

/// Checks a list length against its bound.
pub fn check_len(field: &'static str, len: usize, max: usize) -> Result<(), Invalid> {
    if len <= max {
        Ok(())
    } else {
        Err(Invalid::new(field, format!("{len} entries, at most {max}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Probe {
        id: u16,
        values: Vec<f64>,
    }

    impl Message for Probe {
        const KIND: MessageKind = MessageKind::Probe;
        const MAX_BYTES: usize = 256;
        fn validate(&self) -> Result<(), Invalid> {
            check_len("values", self.values.len(), 16)?;
            check_finite("values", &self.values)
        }
    }

    fn probe() -> Probe {
        Probe {
            id: 7,
            values: vec![1.0, -2.5, 3e10],
        }
    }

    #[test]
    fn round_trips() {
        let bytes = encode(&probe()).unwrap();
        assert_eq!(&bytes[..2], b"SB");
        assert_eq!(decode::<Probe>(&bytes).unwrap(), probe());
    }

    #[test]
    fn refuses_every_kind_of_bad_input() {
        let good = encode(&probe()).unwrap();
        assert!(matches!(
            decode::<Probe>(&good[..3]),
            Err(DecodeError::TooShort { len: 3 })
        ));
        assert!(matches!(
            decode::<Probe>(&vec![0u8; 300]),
            Err(DecodeError::TooLarge { .. })
        ));
        let mut bad = good.clone();
        bad[0] = b'X';
        assert!(matches!(
            decode::<Probe>(&bad),
            Err(DecodeError::BadMagic(_))
        ));
        let mut bad = good.clone();
        bad[2] = 99;
        assert!(matches!(
            decode::<Probe>(&bad),
            Err(DecodeError::Version { got: 99 })
        ));
        let mut bad = good.clone();
        bad[4] = MessageKind::Weights as u8;
        assert!(matches!(
            decode::<Probe>(&bad),
            Err(DecodeError::WrongKind { .. })
        ));
        let mut bad = good.clone();
        bad.push(0);
        assert!(matches!(
            decode::<Probe>(&bad),
            Err(DecodeError::Trailing(1))
        ));
        assert!(matches!(
            decode::<Probe>(&good[..good.len() - 2]),
            Err(DecodeError::Malformed(_))
        ));
    }

    #[test]
    fn a_forged_length_cannot_allocate_past_the_bound() {
        // Header, id, then a varint length of 2^40 elements.
        let mut forged = encode(&Probe {
            id: 1,
            values: vec![],
        })
        .unwrap();
        forged.truncate(HEADER_BYTES + 1);
        forged.extend_from_slice(&[0xFD, 0, 0, 0, 0, 0, 1, 0, 0]);
        assert!(matches!(
            decode::<Probe>(&forged),
            Err(DecodeError::Malformed(_))
        ));
    }

    #[test]
    fn validation_runs_on_both_sides() {
        let nan = Probe {
            id: 1,
            values: vec![f64::NAN],
        };
        assert!(matches!(encode(&nan), Err(EncodeError::Invalid(_))));
        // Forge the NaN past the encoder.
        let mut bytes = encode(&Probe {
            id: 1,
            values: vec![1.0],
        })
        .unwrap();
        let n = bytes.len();
        bytes[n - 8..].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(matches!(
            decode::<Probe>(&bytes),
            Err(DecodeError::Invalid(_))
        ));
    }

    #[test]
    fn arbitrary_bytes_never_panic() {
        let mut seed = 0x1234_5678_u64;
        for len in 0..200 {
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (seed >> 56) as u8
                })
                .collect();
            let mut framed = encode(&probe()).unwrap()[..HEADER_BYTES].to_vec();
            framed.extend_from_slice(&bytes);
            let _ = decode::<Probe>(&framed);
            let _ = decode::<Probe>(&bytes);
        }
    }
}
