//! The colours every drawing uses, so that a Foxglove scene and an SVG strip read alike.

/// An RGB colour, each channel in `[0, 1]`.
pub type Rgb = [f64; 3];

/// UAV colours by id (cycled); red is kept for filter blocks.
const UAVS: [Rgb; 8] = [
    [0.122, 0.467, 0.706],
    [1.000, 0.498, 0.055],
    [0.580, 0.404, 0.741],
    [0.549, 0.337, 0.294],
    [0.890, 0.467, 0.761],
    [0.090, 0.745, 0.812],
    [0.737, 0.741, 0.133],
    [0.498, 0.498, 0.498],
];
/// A UAV's set while Algorithm 1 blocks it.
pub const BLOCKED: Rgb = [0.839, 0.153, 0.157];
/// The hops of the T1–T2 path.
pub const PATH: Rgb = [0.173, 0.627, 0.173];
/// A radio edge off the path.
pub const RADIO: Rgb = [0.62, 0.62, 0.62];
/// Targets and their waypoints.
pub const TARGET: Rgb = [0.15, 0.15, 0.15];
/// The arena's border.
pub const ARENA: Rgb = [0.45, 0.45, 0.45];

/// The colour of UAV `i`.
pub fn uav(i: usize) -> Rgb {
    UAVS[i % UAVS.len()]
}

/// `#rrggbb`.
pub fn hex([r, g, b]: Rgb) -> String {
    let byte = |c: f64| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_print_as_hex_and_uavs_never_look_blocked() {
        assert_eq!(hex([1.0, 0.0, 0.5]), "#ff0080");
        assert!((0..64).all(|i| uav(i) != BLOCKED && uav(i) != PATH));
    }
}
