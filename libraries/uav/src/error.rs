use std::path::PathBuf;

/// Why a model could not be designed. Each message names the bound and the values, so that a
/// refused model file can be fixed from the one line the CLI prints.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The model file could not be read.
    #[error("cannot read model file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The model file is not valid TOML for a model.
    #[error("invalid model{}: {message}", path.as_ref().map(|p| format!(" file {}", p.display())).unwrap_or_default())]
    Parse {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// The parser's message.
        message: String,
    },
    /// A parameter is outside its valid range.
    #[error("invalid model parameter {name} = {value}: must be {bound}")]
    InvalidParameter {
        /// Parameter name as in the model file.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// The bound it breaks.
        bound: &'static str,
    },
    /// The Kronecker system of a Lyapunov equation is singular.
    #[error("Lyapunov equation is singular (two eigenvalues of the matrix sum to zero)")]
    SingularLyapunov,
    /// R is not invertible.
    #[error("LQR input weight R is singular")]
    SingularInputWeight,
    /// (A, B) is not controllable, so no stabilising gain exists.
    #[error("the hover linearization (A, B) is not controllable")]
    NotControllable,
    /// Newton–Kleinman produced no iterate.
    #[error("Riccati iteration did not converge")]
    RiccatiDidNotConverge,
    /// The solved Riccati equation fails its residual check.
    #[error("Riccati residual {residual:.3e} exceeds {bound:.0e}")]
    RiccatiResidual {
        /// Relative residual.
        residual: f64,
        /// Bound it must meet.
        bound: f64,
    },
    /// The closed loop `A − BK` is not Hurwitz.
    #[error("closed loop is not stable: max Re λ(A − BK) = {max_real:.6e}, must be < 0")]
    Unstable {
        /// Largest real part among the closed-loop eigenvalues.
        max_real: f64,
    },
    /// The Lyapunov matrix P is not positive definite.
    #[error(
        "Lyapunov matrix P is not positive definite (min eigenvalue {min_eigenvalue:.3e}, must be > 0)"
    )]
    NotPositiveDefinite {
        /// Smallest eigenvalue of P.
        min_eigenvalue: f64,
    },
    /// RK4 at the configured step can leave E_c: the discrete map does not contract `V = xᵀPx`.
    #[error(
        "RK4 at dt = {dt_s} s does not keep E_c invariant: max ‖Φx‖_P/‖x‖_P = {factor:.9}, must be ≤ 1"
    )]
    Rk4NotContractive {
        /// Integration step, s.
        dt_s: f64,
        /// Induced P-norm of the one-step transition matrix.
        factor: f64,
    },
    /// Assumption 1: a set that can conflict with an agent's could belong to a UAV out of radio range.
    #[error(
        "Assumption 1 violated: 2·D = {two_d_m:.3} m must be ≤ radio range r_comm·L = {radio_range_m:.3} m \
         (D = {diameter_m:.3} m is the diameter of E_c's position projection inflated by the body radius)"
    )]
    Assumption1 {
        /// Twice the inflated diameter, m.
        two_d_m: f64,
        /// Inflated diameter, m.
        diameter_m: f64,
        /// Radio range, m.
        radio_range_m: f64,
    },
}
