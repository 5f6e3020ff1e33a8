//! Nonlinear rigid-body quadrotor dynamics and their hover linearization.

use crate::state::{Input, InputMatrix, State, StateMatrix, idx};

/// Physical parameters the dynamics need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia, kg·m².
    pub inertia: [f64; 3],
    /// Gravity, m/s².
    pub gravity: f64,
}

impl Airframe {
    /// Thrust that holds hover.
    pub fn hover_thrust(&self) -> f64 {
        self.mass * self.gravity
    }

    /// `ẋ = f(x, u)`: translational acceleration `R(φ,θ,ψ)·(0,0,−F/M) + (0,0,g)` (z down), Euler's
    /// equations for the body rates and the Euler-angle kinematics (ZYX convention).
    pub fn derivative(&self, x: &State, u: &Input) -> State {
        let [jx, jy, jz] = self.inertia;
        let (p, q, r) = (x[idx::P], x[idx::Q], x[idx::R]);
        let (sphi, cphi) = x[idx::PHI].sin_cos();
        let (sth, cth) = x[idx::THETA].sin_cos();
        let (spsi, cpsi) = x[idx::PSI].sin_cos();
        let thrust_acc = u[0] / self.mass;

        let mut dx = State::zeros();
        // Third column of R = Rz(ψ)·Ry(θ)·Rx(φ), scaled by the upward thrust −F/M.
        dx[idx::VX] = -thrust_acc * (cphi * sth * cpsi + sphi * spsi);
        dx[idx::VY] = -thrust_acc * (cphi * sth * spsi - sphi * cpsi);
        dx[idx::VZ] = self.gravity - thrust_acc * cphi * cth;
        dx[idx::X] = x[idx::VX];
        dx[idx::Y] = x[idx::VY];
        dx[idx::Z] = x[idx::VZ];
        dx[idx::P] = ((jy - jz) * q * r + u[1]) / jx;
        dx[idx::Q] = ((jz - jx) * p * r + u[2]) / jy;
        dx[idx::R] = ((jx - jy) * p * q + u[3]) / jz;
        let tth = sth / cth;
        dx[idx::PHI] = p + (sphi * q + cphi * r) * tth;
        dx[idx::THETA] = cphi * q - sphi * r;
        dx[idx::PSI] = (sphi * q + cphi * r) / cth;
        dx
    }

    /// `(A, B)` of the linearization at hover (all angles and rates zero, `F = M·g`), in closed form.
    pub fn hover_linearization(&self) -> (StateMatrix, InputMatrix) {
        let g = self.gravity;
        let [jx, jy, jz] = self.inertia;
        let mut a = StateMatrix::zeros();
        let mut b = InputMatrix::zeros();
        a[(idx::VX, idx::THETA)] = -g;
        a[(idx::VY, idx::PHI)] = g;
        for (pos, vel) in [(idx::X, idx::VX), (idx::Y, idx::VY), (idx::Z, idx::VZ)] {
            a[(pos, vel)] = 1.0;
        }
        for (angle, rate) in [(idx::PHI, idx::P), (idx::THETA, idx::Q), (idx::PSI, idx::R)] {
            a[(angle, rate)] = 1.0;
        }
        b[(idx::VZ, 0)] = -1.0 / self.mass;
        b[(idx::P, 1)] = 1.0 / jx;
        b[(idx::Q, 2)] = 1.0 / jy;
        b[(idx::R, 3)] = 1.0 / jz;
        (a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{NU, NX};

    fn airframe() -> Airframe {
        Airframe {
            mass: 0.8,
            inertia: [0.005, 0.005, 0.009],
            gravity: 9.81,
        }
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let af = airframe();
        let u = Input::new(af.hover_thrust(), 0.0, 0.0, 0.0);
        assert!(af.derivative(&State::zeros(), &u).norm() < 1e-12);
    }

    /// The closed-form linearization must match central differences of the nonlinear model.
    #[test]
    fn linearization_matches_finite_differences() {
        let af = airframe();
        let (a, b) = af.hover_linearization();
        let u0 = Input::new(af.hover_thrust(), 0.0, 0.0, 0.0);
        let h = 1e-6;
        for j in 0..NX {
            let mut e = State::zeros();
            e[j] = h;
            let col = (af.derivative(&e, &u0) - af.derivative(&-e, &u0)) / (2.0 * h);
            for i in 0..NX {
                assert!(
                    (col[i] - a[(i, j)]).abs() < 1e-6,
                    "A[{i},{j}]: {} vs {}",
                    col[i],
                    a[(i, j)]
                );
            }
        }
        for j in 0..NU {
            let mut e = Input::zeros();
            e[j] = h;
            let col = (af.derivative(&State::zeros(), &(u0 + e))
                - af.derivative(&State::zeros(), &(u0 - e)))
                / (2.0 * h);
            for i in 0..NX {
                assert!((col[i] - b[(i, j)]).abs() < 1e-6, "B[{i},{j}]");
            }
        }
    }

    /// Positive roll (right side down) must push east, positive pitch (nose up) must push south.
    #[test]
    fn tilt_directions_follow_ned() {
        let af = airframe();
        let u = Input::new(af.hover_thrust(), 0.0, 0.0, 0.0);
        let mut x = State::zeros();
        x[idx::PHI] = 0.1;
        assert!(af.derivative(&x, &u)[idx::VY] > 0.0);
        let mut x = State::zeros();
        x[idx::THETA] = 0.1;
        assert!(af.derivative(&x, &u)[idx::VX] < 0.0);
    }
}
