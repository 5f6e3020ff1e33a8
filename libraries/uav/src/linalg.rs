//! Exact solvers for the continuous Lyapunov and algebraic Riccati equations.
//!
//! The Lyapunov equation is solved directly as its Kronecker-product linear system (144 unknowns
//! for 12 states: small enough that an LU factorisation is both exact to rounding and fast), then
//! polished with one step of iterative refinement. The Riccati equation is solved by
//! Newton–Kleinman, which converges quadratically from any stabilising gain; the first gain comes
//! from Bass's method, so no model-specific hand tuning is needed.

use nalgebra::{DMatrix, DVector, SMatrix};

use crate::DesignError;

/// Solves `aᵀX + Xa + q = 0` for `X` (symmetric when `q` is). `a` must have no two eigenvalues
/// summing to zero; for a Hurwitz `a` the solution exists and is unique.
pub fn solve_lyapunov<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, DesignError> {
    // Column-major vec: vec(aᵀX) = (I⊗aᵀ)·vec X and vec(Xa) = (aᵀ⊗I)·vec X.
    let n2 = N * N;
    let mut kron = DMatrix::<f64>::zeros(n2, n2);
    for col in 0..N {
        for row in 0..N {
            let r = col * N + row;
            for k in 0..N {
                kron[(r, col * N + k)] += a[(k, row)];
                kron[(r, k * N + row)] += a[(k, col)];
            }
        }
    }
    let lu = kron.clone().lu();
    let rhs = DVector::from_iterator(n2, q.iter().map(|v| -v));
    let mut sol = lu.solve(&rhs).ok_or(DesignError::SingularLyapunov)?;
    // One step of iterative refinement: recovers the digits lost to the conditioning of `kron`.
    let residual = &rhs - &kron * &sol;
    if let Some(correction) = lu.solve(&residual) {
        sol += correction;
    }
    let x = SMatrix::<f64, N, N>::from_iterator(sol.iter().copied());
    Ok((x + x.transpose()) * 0.5)
}

/// Relative residual of `aᵀX + Xa + q = 0`.
pub fn lyapunov_residual<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
    x: &SMatrix<f64, N, N>,
) -> f64 {
    let ax = a.transpose() * x;
    let xa = x * a;
    (ax + xa + q).norm() / (ax.norm() + xa.norm() + q.norm())
}

/// The stabilising solution of the continuous algebraic Riccati equation
/// `AᵀX + XA − XBR⁻¹BᵀX + Q = 0`, and the LQR gain `K = R⁻¹BᵀX`.
#[derive(Debug, Clone)]
pub struct Riccati<const N: usize, const M: usize> {
    /// The stabilising solution `X`.
    pub x: SMatrix<f64, N, N>,
    /// The optimal gain `K = R⁻¹BᵀX`.
    pub gain: SMatrix<f64, M, N>,
    /// Newton–Kleinman iterations taken.
    pub iterations: usize,
}

/// Solves the CARE by Newton–Kleinman. `(A, B)` must be stabilisable, `Q ≥ 0`, `R > 0`.
pub fn solve_care<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<Riccati<N, M>, DesignError> {
    const MAX_ITERATIONS: usize = 100;
    let r_inv = r.try_inverse().ok_or(DesignError::SingularInputWeight)?;
    let mut gain = bass_gain(a, b)?;
    let mut previous: Option<SMatrix<f64, N, N>> = None;
    for iteration in 1..=MAX_ITERATIONS {
        let a_k = a - b * gain;
        let q_k = q + gain.transpose() * r * gain;
        let x = solve_lyapunov(&a_k, &q_k)?;
        gain = r_inv * b.transpose() * x;
        if let Some(prev) = previous
            && (x - prev).norm() <= 1e-15 * x.norm() * (N as f64)
        {
            return Ok(Riccati {
                x,
                gain,
                iterations: iteration,
            });
        }
        previous = Some(x);
    }
    match previous {
        // Quadratic convergence stalls at rounding level; a residual check by the caller decides.
        Some(x) => Ok(Riccati {
            x,
            gain,
            iterations: MAX_ITERATIONS,
        }),
        None => Err(DesignError::RiccatiDidNotConverge),
    }
}

/// Relative residual of the CARE at `x`.
pub fn care_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    x: &SMatrix<f64, N, N>,
) -> f64 {
    let Some(r_inv) = r.try_inverse() else {
        return f64::INFINITY;
    };
    let ax = a.transpose() * x;
    let xa = x * a;
    let quad = x * b * r_inv * b.transpose() * x;
    (ax + xa - quad + q).norm() / (ax.norm() + xa.norm() + quad.norm() + q.norm())
}

/// A stabilising gain by Bass's method: with `β` above every eigenvalue's real part of `A`, solve
/// `−(A+βI)X − X(A+βI)ᵀ + 2BBᵀ = 0`; then `K = BᵀX⁻¹` makes `A − BK` Hurwitz, because
/// `(A−BK)X + X(A−BK)ᵀ = −2βX` with `X > 0`.
fn bass_gain<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
) -> Result<SMatrix<f64, M, N>, DesignError> {
    // ‖A‖_F bounds every eigenvalue's modulus.
    let beta = a.norm() + 1.0;
    let shifted = -(a + SMatrix::<f64, N, N>::identity() * beta);
    // solve_lyapunov takes the transposed form: aᵀX + Xa + q = 0 with a = shiftedᵀ.
    let x = solve_lyapunov(&shifted.transpose(), &(b * b.transpose() * 2.0))?;
    let x_inv = x.try_inverse().ok_or(DesignError::NotControllable)?;
    Ok(b.transpose() * x_inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn lyapunov_of_a_scalar_chain() {
        // A Hurwitz 2×2 whose solution is known: a = diag(-1, -2), q = I → X = diag(1/2, 1/4).
        let a = Matrix2::new(-1.0, 0.0, 0.0, -2.0);
        let x = solve_lyapunov(&a, &Matrix2::identity()).unwrap();
        assert!((x - Matrix2::new(0.5, 0.0, 0.0, 0.25)).norm() < 1e-15);
    }

    #[test]
    fn care_of_a_double_integrator_matches_closed_form() {
        // ẍ = u, Q = I, R = 1: X = [[√3, 1], [1, √3]] in state order (x, v).
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let b = SMatrix::<f64, 2, 1>::new(0.0, 1.0);
        let sol = solve_care(
            &a,
            &b,
            &Matrix2::identity(),
            &SMatrix::<f64, 1, 1>::new(1.0),
        )
        .unwrap();
        let s3 = 3f64.sqrt();
        assert!(
            (sol.x - Matrix2::new(s3, 1.0, 1.0, s3)).norm() < 1e-12,
            "{}",
            sol.x
        );
    }
}
