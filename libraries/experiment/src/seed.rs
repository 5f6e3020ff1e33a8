//! The project's one seed mixer: every seed a run derives (episodes, demonstrations) goes through
//! splitmix64, whose finaliser gives consecutive keys independent-looking outputs.

/// splitmix64 of `z`.
pub(crate) fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform draw in `[0, 1)` from `key`: the top 53 bits of its splitmix64.
pub(crate) fn uniform(key: u64) -> f64 {
    ((splitmix(key) >> 11) as f64) / ((1u64 << 53) as f64)
}
