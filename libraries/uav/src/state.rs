//! The 12-state quadrotor state and 4-input vector, in the order of the safe-tracking literature.

use nalgebra::{SMatrix, SVector, Vector2};

/// Number of states.
pub const NX: usize = 12;
/// Number of inputs.
pub const NU: usize = 4;

/// `[v_x, x, v_y, y, v_z, z, p, φ, q, θ, r, ψ]`, SI units, z pointing down (NED).
pub type State = SVector<f64, NX>;
/// `[F, τ_φ, τ_θ, τ_ψ]`: collective thrust (N) and body torques (N·m).
pub type Input = SVector<f64, NU>;
/// A 12×12 matrix over the state.
pub type StateMatrix = SMatrix<f64, NX, NX>;
/// State-to-input gain.
pub type Gain = SMatrix<f64, NU, NX>;
/// Input matrix of the linearization.
pub type InputMatrix = SMatrix<f64, NX, NU>;

/// Index of each state in [`State`].
pub mod idx {
    /// North velocity.
    pub const VX: usize = 0;
    /// North position.
    pub const X: usize = 1;
    /// East velocity.
    pub const VY: usize = 2;
    /// East position.
    pub const Y: usize = 3;
    /// Down velocity.
    pub const VZ: usize = 4;
    /// Down position.
    pub const Z: usize = 5;
    /// Roll rate.
    pub const P: usize = 6;
    /// Roll angle.
    pub const PHI: usize = 7;
    /// Pitch rate.
    pub const Q: usize = 8;
    /// Pitch angle.
    pub const THETA: usize = 9;
    /// Yaw rate.
    pub const R: usize = 10;
    /// Yaw angle.
    pub const PSI: usize = 11;
}

/// State names in order, as printed by `swarmbridge model`.
pub const STATE_NAMES: [&str; NX] = [
    "v_x", "x", "v_y", "y", "v_z", "z", "p", "phi", "q", "theta", "r", "psi",
];

/// The horizontal position `(x, y)` of a state, in metres.
pub fn horizontal(x: &State) -> Vector2<f64> {
    Vector2::new(x[idx::X], x[idx::Y])
}

/// The setpoint state for a horizontal position: hover there at altitude `z`, heading north.
///
/// A setpoint differs from another only in its horizontal position, which is why the safety
/// filter can work in the plane with 2×2 blocks of `P`.
pub fn setpoint_state(position: Vector2<f64>, z: f64) -> State {
    let mut x = State::zeros();
    x[idx::X] = position.x;
    x[idx::Y] = position.y;
    x[idx::Z] = z;
    x
}
