//! Hashing for the visited set: worlds are remembered by a 128-bit fingerprint rather than in
//! full (hash compaction). A collision could only hide a world; at the state counts explored here
//! its odds are negligible.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

/// The fingerprint of `value`.
pub fn fingerprint(value: &impl Hash) -> u128 {
    let mut hasher = Fingerprinter::default();
    value.hash(&mut hasher);
    hasher.finish128()
}

/// A map keyed by fingerprints, which are already uniform, so its buckets use them as they are.
pub type FingerprintMap<V> = HashMap<u128, V, BuildHasherDefault<PassThrough>>;

/// Two independent multiply-rotate lanes, each finished by the MurmurHash3 mixer: several times
/// faster than SipHash, which dominated the exploration's profile.
#[derive(Default)]
struct Fingerprinter {
    lanes: [u64; 2],
}

impl Fingerprinter {
    const K: [u64; 2] = [0x9e37_79b9_7f4a_7c15, 0xc2b2_ae3d_27d4_eb4f];

    fn finish128(&self) -> u128 {
        let mix = |mut h: u64| {
            h ^= h >> 33;
            h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
            h ^= h >> 33;
            h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
            h ^ (h >> 33)
        };
        (u128::from(mix(self.lanes[0])) << 64) | u128::from(mix(self.lanes[1]))
    }
}

impl Hasher for Fingerprinter {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, word: u64) {
        self.lanes[0] = (self.lanes[0].rotate_left(5) ^ word).wrapping_mul(Self::K[0]);
        self.lanes[1] = (self.lanes[1].rotate_left(29) ^ word).wrapping_mul(Self::K[1]);
    }

    fn write_u8(&mut self, v: u8) {
        self.write_u64(u64::from(v));
    }

    fn write_u16(&mut self, v: u16) {
        self.write_u64(u64::from(v));
    }

    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }

    fn finish(&self) -> u64 {
        self.lanes[1]
    }
}

/// Hands a fingerprint's low half to the map as its bucket hash.
#[derive(Default)]
pub struct PassThrough(u64);

impl Hasher for PassThrough {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }

    fn write_u128(&mut self, v: u128) {
        // Truncation intended: the low half of a fingerprint is as uniform as all of it.
        self.0 = v as u64;
    }

    fn finish(&self) -> u64 {
        self.0
    }
}
