//! TFRecord framing, the container of TensorBoard event files: each record is its length, a
//! checksum of the length, the data and a checksum of the data, so a reader can tell a truncated
//! or corrupt record from a good one and stop there.

use std::io::{self, Write};

/// TFRecord's checksum: CRC-32C, rotated and offset so that the CRC of data that itself contains
/// CRCs does not degenerate (the "masked CRC" of TensorFlow's `crc32c::Mask`).
pub(crate) fn masked_crc32c(data: &[u8]) -> u32 {
    crc32c::crc32c(data)
        .rotate_right(15)
        .wrapping_add(0xa282_ead8)
}

/// Writes one record: u64 little-endian length, masked CRC of those 8 bytes, the data, masked CRC
/// of the data (all little-endian).
pub(crate) fn write_record(out: &mut impl Write, data: &[u8]) -> io::Result<()> {
    let len = (data.len() as u64).to_le_bytes();
    let mut header = [0u8; 12];
    header[..8].copy_from_slice(&len);
    header[8..].copy_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.write_all(&header)?;
    out.write_all(data)?;
    out.write_all(&masked_crc32c(data).to_le_bytes())
}

/// Splits a file's bytes back into records, checking both checksums: tests read what was written.
#[cfg(test)]
pub(crate) fn read_records(mut bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut records = Vec::new();
    while !bytes.is_empty() {
        let (len, rest) = bytes.split_at(8);
        let (len_crc, rest) = rest.split_at(4);
        assert_eq!(len_crc, masked_crc32c(len).to_le_bytes(), "length crc");
        let n = usize::try_from(u64::from_le_bytes(len.try_into().unwrap())).unwrap();
        let (data, rest) = rest.split_at(n);
        let (data_crc, rest) = rest.split_at(4);
        assert_eq!(data_crc, masked_crc32c(data).to_le_bytes(), "data crc");
        records.push(data.to_vec());
        bytes = rest;
    }
    records
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn mask_is_the_documented_rotation_and_offset() {
        let crc = crc32c::crc32c(b"123456789");
        #[allow(clippy::manual_rotate, reason = "the formula as TensorFlow writes it")]
        let by_formula = ((crc >> 15) | (crc << 17)).wrapping_add(0xa282_ead8);
        assert_eq!(masked_crc32c(b"123456789"), by_formula);
    }

    /// The bytes TensorBoard's own `RecordWriter` writes for the data `hello`.
    #[test]
    fn framing_matches_tensorboards_record_writer() {
        let expected: [u8; 21] = [
            5, 0, 0, 0, 0, 0, 0, 0, 234, 178, 4, 62, b'h', b'e', b'l', b'l', b'o', 187, 31, 28, 25,
        ];
        let mut out = Vec::new();
        write_record(&mut out, b"hello").unwrap();
        assert_eq!(out, expected);
        assert_eq!(read_records(&out), vec![b"hello".to_vec()]);
    }

    #[test]
    fn empty_record_round_trips() {
        let mut out = Vec::new();
        write_record(&mut out, b"").unwrap();
        write_record(&mut out, b"x").unwrap();
        assert_eq!(out.len(), 16 + 17);
        assert_eq!(read_records(&out), vec![Vec::new(), b"x".to_vec()]);
    }
}
