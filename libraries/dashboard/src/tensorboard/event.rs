//! The two `Event` protobuf messages the writer emits, encoded by hand: a protobuf crate and a
//! build step for four fields would cost more than it saves.
//!
//! ```text
//! Event   { double wall_time = 1; int64 step = 2;
//!           oneof what { string file_version = 3; Summary summary = 5; } }
//! Summary { repeated Value value = 1; }
//! Value   { string tag = 1; oneof value { float simple_value = 2; } }
//! ```
//!
//! Every field is written, zeros included: proto3 readers decode an explicit zero the same as an
//! absent one, and always writing keeps the length arithmetic simple.

const WIRE_VARINT: u8 = 0;
const WIRE_FIXED64: u8 = 1;
const WIRE_LEN: u8 = 2;
const WIRE_FIXED32: u8 = 5;

/// The first event of every file, which tells the reader the format version.
pub(crate) fn file_version_event(buf: &mut Vec<u8>, wall_time: f64, version: &str) {
    buf.clear();
    put_double(buf, 1, wall_time);
    put_bytes(buf, 3, version.as_bytes());
}

/// An event carrying one scalar. TensorBoard stores scalars as `float`, hence `f32`.
pub(crate) fn scalar_event(buf: &mut Vec<u8>, wall_time: f64, step: u64, tag: &str, value: f32) {
    buf.clear();
    put_double(buf, 1, wall_time);
    // int64 is encoded as the varint of its two's complement, so a u64 step goes in unchanged.
    put_key(buf, 2, WIRE_VARINT);
    put_varint(buf, step);
    let value_len = key_len(1) + len_prefixed(tag.len()) + key_len(2) + 4;
    let summary_len = key_len(1) + len_prefixed(value_len);
    put_key(buf, 5, WIRE_LEN);
    put_varint(buf, summary_len as u64);
    put_key(buf, 1, WIRE_LEN);
    put_varint(buf, value_len as u64);
    put_bytes(buf, 1, tag.as_bytes());
    put_key(buf, 2, WIRE_FIXED32);
    buf.extend_from_slice(&value.to_le_bytes());
}

fn put_double(buf: &mut Vec<u8>, field: u32, value: f64) {
    put_key(buf, field, WIRE_FIXED64);
    buf.extend_from_slice(&value.to_le_bytes());
}

fn put_bytes(buf: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(buf, field, WIRE_LEN);
    put_varint(buf, bytes.len() as u64);
    buf.extend_from_slice(bytes);
}

fn put_key(buf: &mut Vec<u8>, field: u32, wire_type: u8) {
    put_varint(buf, u64::from(field) << 3 | u64::from(wire_type));
}

fn put_varint(buf: &mut Vec<u8>, mut value: u64) {
    while value >= 0x80 {
        buf.push((value as u8) | 0x80);
        value >>= 7;
    }
    buf.push(value as u8);
}

fn varint_len(value: u64) -> usize {
    let bits = 64 - value.leading_zeros() as usize;
    bits.max(1).div_ceil(7)
}

/// Bytes of a key for a field number below 16 (all of ours).
fn key_len(field: u32) -> usize {
    varint_len(u64::from(field) << 3)
}

/// Bytes of a length-delimited payload of `len` bytes, its length prefix included.
fn len_prefixed(len: usize) -> usize {
    varint_len(len as u64) + len
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints() {
        for (value, bytes) in [
            (0u64, vec![0u8]),
            (1, vec![1]),
            (127, vec![127]),
            (128, vec![0x80, 1]),
            (300, vec![0xac, 0x02]),
            (
                u64::MAX,
                vec![0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 1],
            ),
        ] {
            let mut buf = Vec::new();
            put_varint(&mut buf, value);
            assert_eq!(buf, bytes, "{value}");
            assert_eq!(varint_len(value), bytes.len(), "{value}");
        }
    }

    /// `Event(wall_time=1700000000.25, file_version="brain.Event:2").SerializeToString()` from
    /// TensorBoard's own protobuf classes.
    #[test]
    fn file_version_event_matches_protobuf() {
        let mut buf = Vec::new();
        file_version_event(&mut buf, 1_700_000_000.25, "brain.Event:2");
        let mut expected = vec![9, 0, 0, 16, 64, 252, 84, 217, 65, 26, 13];
        expected.extend_from_slice(b"brain.Event:2");
        assert_eq!(buf, expected);
    }

    /// `Event(wall_time=1700000000.5, step=300, summary=Summary(value=[Summary.Value(
    /// tag="train/loss", simple_value=0.125)]))` from TensorBoard's own protobuf classes.
    #[test]
    fn scalar_event_matches_protobuf() {
        let mut buf = Vec::new();
        scalar_event(&mut buf, 1_700_000_000.5, 300, "train/loss", 0.125);
        let mut expected = vec![
            9, 0, 0, 32, 64, 252, 84, 217, 65, 16, 172, 2, 42, 19, 10, 17, 10, 10,
        ];
        expected.extend_from_slice(b"train/loss");
        expected.extend_from_slice(&[21, 0, 0, 0, 62]);
        assert_eq!(buf, expected);
    }

    #[test]
    fn long_tags_get_multi_byte_lengths() {
        let tag = "t".repeat(200);
        let mut buf = Vec::new();
        scalar_event(&mut buf, 0.0, 0, &tag, 1.0);
        // key 0x2a, then the summary length as a 2-byte varint: 1 + 2 + (1 + 2 + 200 + 1 + 4).
        let header = 9 + 2;
        assert_eq!(&buf[header..header + 3], &[0x2a, 211, 1]);
        assert_eq!(buf.len(), header + 3 + 211);
    }
}
