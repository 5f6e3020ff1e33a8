//! The designed controller: LQR gain, Lyapunov matrix, invariant sets and the closed-loop RK4.

use nalgebra::{Complex, Matrix2, SMatrix, Vector2};

use crate::DesignError;
use crate::config::ModelConfig;
use crate::dynamics::Airframe;
use crate::linalg::{care_residual, lyapunov_residual, solve_care, solve_lyapunov};
use crate::state::{Gain, Input, InputMatrix, NU, NX, State, StateMatrix, idx};

/// Relative CARE residual a design must meet.
pub const RICCATI_RESIDUAL_BOUND: f64 = 1e-8;

/// The position projection of `E_c(x_sp)`, `{d : dᵀ (P⁻¹)_xy⁻¹ d ≤ c}` around the setpoint: an
/// ellipse `x_sp + axes · (a cos θ, b sin θ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionEllipse {
    /// Principal directions (unit columns), the longest axis first.
    pub axes: Matrix2<f64>,
    /// Semi-axes along them, m, longest first.
    pub semi_axes: [f64; 2],
}

/// A validated model with its controller and invariant sets, ready to simulate and to filter.
///
/// `E_c(x_sp) = {x : ‖x − x_sp‖²_P ≤ c}` is positively invariant for the linearised closed loop
/// (and, checked in tests, for the nonlinear one at these levels); `E_s` is the same with `s < c`.
#[derive(Debug, Clone)]
pub struct Design {
    config: ModelConfig,
    airframe: Airframe,
    a: StateMatrix,
    b: InputMatrix,
    gain: Gain,
    riccati_residual: f64,
    a_cl: StateMatrix,
    eigenvalues: Vec<Complex<f64>>,
    p: StateMatrix,
    lyapunov_residual: f64,
    rk4: StateMatrix,
    rk4_contraction: f64,
    p_xy: Matrix2<f64>,
    p_inv_xy: Matrix2<f64>,
}

impl Design {
    /// Designs the controller for a model, refusing models that break a bound (see [`DesignError`]).
    pub fn new(config: ModelConfig) -> Result<Self, DesignError> {
        validate(&config)?;
        let airframe = Airframe {
            mass: config.mass_kg,
            inertia: config.inertia_kg_m2,
            gravity: config.gravity_m_s2,
        };
        let (a, b) = airframe.hover_linearization();
        let ctl = &config.controller;
        let q =
            StateMatrix::from_diagonal(&SMatrix::<f64, NX, 1>::from_column_slice(&ctl.lqr_q_diag));
        let r = SMatrix::<f64, NU, NU>::from_diagonal(&SMatrix::<f64, NU, 1>::from_column_slice(
            &ctl.lqr_r_diag,
        ));
        let riccati = solve_care(&a, &b, &q, &r)?;
        let riccati_residual = care_residual(&a, &b, &q, &r, &riccati.x);
        if riccati_residual.is_nan() || riccati_residual > RICCATI_RESIDUAL_BOUND {
            return Err(DesignError::RiccatiResidual {
                residual: riccati_residual,
                bound: RICCATI_RESIDUAL_BOUND,
            });
        }
        let gain = riccati.gain;
        let a_cl = a - b * gain;
        let eigenvalues: Vec<Complex<f64>> = a_cl.complex_eigenvalues().iter().copied().collect();
        let max_real = eigenvalues
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        if max_real.is_nan() || max_real >= 0.0 {
            return Err(DesignError::Unstable { max_real });
        }

        let q_lyap = StateMatrix::from_diagonal(&SMatrix::<f64, NX, 1>::from_column_slice(
            &ctl.lyapunov_q_diag,
        ));
        let p = solve_lyapunov(&a_cl, &q_lyap)?;
        let lyapunov_residual = lyapunov_residual(&a_cl, &q_lyap, &p);
        let min_eigenvalue = p.symmetric_eigenvalues().min();
        if min_eigenvalue.is_nan() || min_eigenvalue <= 0.0 {
            return Err(DesignError::NotPositiveDefinite { min_eigenvalue });
        }
        let Some(p_inv) = p.try_inverse() else {
            return Err(DesignError::NotPositiveDefinite { min_eigenvalue });
        };

        let rk4 = rk4_transition(&a_cl, ctl.dt_s);
        let rk4_contraction = induced_p_norm(&rk4, &p);
        if rk4_contraction.is_nan() || rk4_contraction > 1.0 {
            return Err(DesignError::Rk4NotContractive {
                dt_s: ctl.dt_s,
                factor: rk4_contraction,
            });
        }

        let xy = [idx::X, idx::Y];
        let block = |m: &StateMatrix| Matrix2::from_fn(|i, j| m[(xy[i], xy[j])]);
        Ok(Self {
            p_xy: block(&p),
            p_inv_xy: block(&p_inv),
            config,
            airframe,
            a,
            b,
            gain,
            riccati_residual,
            a_cl,
            eigenvalues,
            p,
            lyapunov_residual,
            rk4,
            rk4_contraction,
        })
    }

    /// The model this was designed from.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }
    /// Physical parameters.
    pub fn airframe(&self) -> &Airframe {
        &self.airframe
    }
    /// Hover linearization `(A, B)`.
    pub fn linearization(&self) -> (&StateMatrix, &InputMatrix) {
        (&self.a, &self.b)
    }
    /// LQR gain `K` (4×12).
    pub fn gain(&self) -> &Gain {
        &self.gain
    }
    /// Relative residual of the Riccati solution.
    pub fn riccati_residual(&self) -> f64 {
        self.riccati_residual
    }
    /// `A − BK`.
    pub fn closed_loop(&self) -> &StateMatrix {
        &self.a_cl
    }
    /// Eigenvalues of `A − BK`.
    pub fn closed_loop_eigenvalues(&self) -> &[Complex<f64>] {
        &self.eigenvalues
    }
    /// Lyapunov matrix `P` of `A_clᵀP + PA_cl = −Q_lyap`.
    pub fn p(&self) -> &StateMatrix {
        &self.p
    }
    /// Relative residual of the Lyapunov solution.
    pub fn lyapunov_residual(&self) -> f64 {
        self.lyapunov_residual
    }
    /// Outer level `c`.
    pub fn c(&self) -> f64 {
        self.config.controller.c
    }
    /// Inner level `s`.
    pub fn s(&self) -> f64 {
        self.config.controller.c * self.config.controller.s_over_c
    }
    /// Integration step, s.
    pub fn dt(&self) -> f64 {
        self.config.controller.dt_s
    }
    /// Body radius ρ, m.
    pub fn body_radius(&self) -> f64 {
        self.config.body_radius_m
    }
    /// The `(x, y)` block of `P`: the P-norm of a setpoint displacement, which only moves position.
    pub fn p_xy(&self) -> &Matrix2<f64> {
        &self.p_xy
    }
    /// `(P⁻¹)_xy`: the position projection of `E_c` is `{d : dᵀ (P⁻¹)_xy⁻¹ d ≤ c}`.
    pub fn p_inv_xy(&self) -> &Matrix2<f64> {
        &self.p_inv_xy
    }
    /// Induced P-norm of the one-step RK4 map of the linear closed loop (≤ 1: E_c stays invariant).
    pub fn rk4_contraction(&self) -> f64 {
        self.rk4_contraction
    }

    /// `V = ‖x − x_sp‖²_P`.
    pub fn lyapunov_value(&self, x: &State, x_sp: &State) -> f64 {
        let e = x - x_sp;
        e.dot(&(self.p * e))
    }

    /// `u = −K(x − x_sp) + (M·g, 0, 0, 0)`.
    pub fn control(&self, x: &State, x_sp: &State) -> Input {
        let mut u = -(self.gain * (x - x_sp));
        u[0] += self.airframe.hover_thrust();
        u
    }

    /// One closed-loop RK4 step of the nonlinear dynamics; the controller is evaluated at every stage.
    pub fn rk4_step(&self, x: &State, x_sp: &State) -> State {
        let h = self.dt();
        let f = |x: &State| self.airframe.derivative(x, &self.control(x, x_sp));
        let k1 = f(x);
        let k2 = f(&(x + k1 * (h / 2.0)));
        let k3 = f(&(x + k2 * (h / 2.0)));
        let k4 = f(&(x + k3 * h));
        x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }

    /// One RK4 step of the *linearised* closed loop on the error `x − x_sp` (exactly `Φ·e`).
    pub fn linear_rk4_step(&self, error: &State) -> State {
        self.rk4 * error
    }

    /// Half-widths `[x, y]` of `E_c`'s position projection along the axes, m.
    pub fn projection_half_widths(&self) -> [f64; 2] {
        let c = self.c();
        [
            (c * self.p_inv_xy[(0, 0)]).sqrt(),
            (c * self.p_inv_xy[(1, 1)]).sqrt(),
        ]
    }

    /// The position projection of `E_c` as an ellipse: its principal directions and semi-axes.
    pub fn projection_ellipse(&self) -> ProjectionEllipse {
        let eig = self.p_inv_xy.symmetric_eigen();
        let (major, minor) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
            (0, 1)
        } else {
            (1, 0)
        };
        let semi = |k: usize| (self.c() * eig.eigenvalues[k].max(0.0)).sqrt();
        ProjectionEllipse {
            axes: Matrix2::from_columns(&[
                eig.eigenvectors.column(major).into_owned(),
                eig.eigenvectors.column(minor).into_owned(),
            ]),
            semi_axes: [semi(major), semi(minor)],
        }
    }

    /// The longest semi-axis of `E_c`'s position projection, m.
    pub fn projection_max_semi_axis(&self) -> f64 {
        (self.c() * self.p_inv_xy.symmetric_eigenvalues().max()).sqrt()
    }

    /// Diameter `D` of the position projection of `E_c` inflated by the body radius, m.
    pub fn inflated_diameter(&self) -> f64 {
        2.0 * (self.projection_max_semi_axis() + self.body_radius())
    }

    /// Length of one safe-tracking setpoint step along `direction`, m: `(√c − √s)/‖d̂‖_P`.
    pub fn step_length(&self, direction: Vector2<f64>) -> f64 {
        let d = direction.normalize();
        (self.c().sqrt() - self.s().sqrt()) / d.dot(&(self.p_xy * d)).sqrt()
    }

    /// Checks Assumption 1 (DESIGN §5) against a radio range: `2·D ≤ r_comm·L`. Returns the margin
    /// `r_comm·L − 2·D`, m.
    pub fn check_assumption1(&self, radio_range_m: f64) -> Result<f64, DesignError> {
        let diameter_m = self.inflated_diameter();
        let two_d_m = 2.0 * diameter_m;
        if two_d_m <= radio_range_m {
            Ok(radio_range_m - two_d_m)
        } else {
            Err(DesignError::Assumption1 {
                two_d_m,
                diameter_m,
                radio_range_m,
            })
        }
    }
}

/// The one-step RK4 transition matrix of `ė = A e`: `I + hA + (hA)²/2 + (hA)³/6 + (hA)⁴/24`.
fn rk4_transition(a: &StateMatrix, h: f64) -> StateMatrix {
    let ha = a * h;
    let ha2 = ha * ha;
    let ha3 = ha2 * ha;
    StateMatrix::identity() + ha + ha2 / 2.0 + ha3 / 6.0 + ha3 * ha / 24.0
}

/// `max ‖Φx‖_P / ‖x‖_P`: the square root of the largest eigenvalue of `L⁻¹ΦᵀPΦL⁻ᵀ`, `P = LLᵀ`.
fn induced_p_norm(phi: &StateMatrix, p: &StateMatrix) -> f64 {
    let Some(chol) = p.cholesky() else {
        return f64::INFINITY;
    };
    let l = chol.l();
    let Some(l_inv) = l.try_inverse() else {
        return f64::INFINITY;
    };
    let m = l_inv * phi.transpose() * p * phi * l_inv.transpose();
    let sym = (m + m.transpose()) * 0.5;
    sym.symmetric_eigenvalues().max().max(0.0).sqrt()
}

fn validate(config: &ModelConfig) -> Result<(), DesignError> {
    fn check(
        name: &'static str,
        value: f64,
        ok: bool,
        bound: &'static str,
    ) -> Result<(), DesignError> {
        if ok && value.is_finite() {
            Ok(())
        } else {
            Err(DesignError::InvalidParameter {
                name,
                value: value.to_string(),
                bound,
            })
        }
    }
    fn check_len(
        name: &'static str,
        v: &[f64],
        n: usize,
        bound: &'static str,
    ) -> Result<(), DesignError> {
        if v.len() == n {
            Ok(())
        } else {
            Err(DesignError::InvalidParameter {
                name,
                value: format!("{v:?}"),
                bound,
            })
        }
    }
    let ctl = &config.controller;
    check("mass_kg", config.mass_kg, config.mass_kg > 0.0, "> 0")?;
    for j in config.inertia_kg_m2 {
        check("inertia_kg_m2", j, j > 0.0, "> 0")?;
    }
    check(
        "gravity_m_s2",
        config.gravity_m_s2,
        config.gravity_m_s2 > 0.0,
        "> 0",
    )?;
    check(
        "body_radius_m",
        config.body_radius_m,
        config.body_radius_m >= 0.0,
        ">= 0",
    )?;
    check_len("controller.lqr_q_diag", &ctl.lqr_q_diag, NX, "12 entries")?;
    check_len("controller.lqr_r_diag", &ctl.lqr_r_diag, NU, "4 entries")?;
    check_len(
        "controller.lyapunov_q_diag",
        &ctl.lyapunov_q_diag,
        NX,
        "12 entries",
    )?;
    for &q in &ctl.lqr_q_diag {
        check("controller.lqr_q_diag", q, q >= 0.0, ">= 0")?;
    }
    for &r in &ctl.lqr_r_diag {
        check("controller.lqr_r_diag", r, r > 0.0, "> 0")?;
    }
    for &q in &ctl.lyapunov_q_diag {
        check("controller.lyapunov_q_diag", q, q > 0.0, "> 0")?;
    }
    check("controller.c", ctl.c, ctl.c > 0.0, "> 0")?;
    check(
        "controller.s_over_c",
        ctl.s_over_c,
        ctl.s_over_c > 0.0 && ctl.s_over_c < 1.0,
        "in (0, 1)",
    )?;
    check("controller.dt_s", ctl.dt_s, ctl.dt_s > 0.0, "> 0")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{care_residual, lyapunov_residual, solve_care};

    fn default_design() -> Design {
        Design::new(ModelConfig::default()).unwrap()
    }

    #[test]
    fn riccati_residual_is_tiny() {
        let d = default_design();
        let q = StateMatrix::identity();
        let r = SMatrix::<f64, NU, NU>::identity() * 100.0;
        // Recompute the residual from K: X is recoverable from the design only through K, so check
        // both the stored figure and the gain's optimality condition K = R⁻¹BᵀX below.
        assert!(d.riccati_residual() <= 1e-8, "{:e}", d.riccati_residual());
        let x = solve_care(&d.a, &d.b, &q, &r).unwrap().x;
        assert!(care_residual(&d.a, &d.b, &q, &r, &x) <= 1e-8);
        assert!(
            (r.try_inverse().unwrap() * d.b.transpose() * x - d.gain).norm()
                <= 1e-9 * d.gain.norm()
        );
    }

    #[test]
    fn lyapunov_residual_is_tiny() {
        let d = default_design();
        let res = lyapunov_residual(&d.a_cl, &StateMatrix::identity(), &d.p);
        assert!(res <= 1e-9, "{res:e}");
        assert!(d.lyapunov_residual() <= 1e-9);
    }

    #[test]
    fn closed_loop_is_hurwitz() {
        let d = default_design();
        assert_eq!(d.closed_loop_eigenvalues().len(), NX);
        for l in d.closed_loop_eigenvalues() {
            assert!(l.re < 0.0, "{l}");
        }
        assert!(d.p.cholesky().is_some(), "P must be positive definite");
    }

    #[test]
    fn rk4_at_default_step_keeps_e_c_invariant() {
        let d = default_design();
        assert!(d.rk4_contraction() < 1.0, "{}", d.rk4_contraction());
    }

    /// DESIGN §4's figures: projection close to a disc of 0.5 m, steps of about 0.2 m, D ≈ 1.3 m.
    #[test]
    fn default_figures_match_design_section_4() {
        let d = default_design();
        let [hx, hy] = d.projection_half_widths();
        assert!(
            (0.4..0.6).contains(&hx) && (0.4..0.6).contains(&hy),
            "{hx} {hy}"
        );
        assert!((hx - hy).abs() < 0.05 * hx, "close to a disc: {hx} {hy}");
        let step = d.step_length(Vector2::x());
        assert!((0.15..0.25).contains(&step), "{step}");
        let diameter = d.inflated_diameter();
        assert!((1.2..1.4).contains(&diameter), "{diameter}");
        assert!(d.check_assumption1(4.0).unwrap() > 1.0);
    }

    /// The ellipse's boundary is the level set `dᵀ (P⁻¹)_xy⁻¹ d = c`, for a round projection and an
    /// elongated one (unequal weights on x and y), and its axes are orthonormal.
    #[test]
    fn the_projection_ellipse_is_the_projections_boundary() {
        let mut elongated = ModelConfig::default();
        elongated.controller.lqr_q_diag[idx::X] = 1000.0;
        elongated.controller.lqr_q_diag[idx::Y] = 0.001;
        for (config, min_ratio) in [(ModelConfig::default(), 1.0), (elongated, 1.2)] {
            let d = Design::new(config).unwrap();
            let e = d.projection_ellipse();
            let [a, b] = e.semi_axes;
            assert!(a >= min_ratio * b && b > 0.0, "{a} {b}");
            assert!((a - d.projection_max_semi_axis()).abs() < 1e-12);
            assert!((e.axes.transpose() * e.axes - Matrix2::identity()).norm() < 1e-12);
            let shape = d.p_inv_xy().try_inverse().unwrap();
            for k in 0..16 {
                let t = f64::from(k) * std::f64::consts::TAU / 16.0;
                let p = e.axes * Vector2::new(a * t.cos(), b * t.sin());
                let level = p.dot(&(shape * p)) / d.c();
                assert!((level - 1.0).abs() < 1e-9, "θ = {t}: level {level}");
            }
        }
    }

    #[test]
    fn assumption1_is_refused_with_the_bound_and_values() {
        let d = default_design();
        let err = d.check_assumption1(2.0).unwrap_err().to_string();
        assert!(err.contains("2·D") && err.contains("2.000 m"), "{err}");
    }

    #[test]
    fn an_rk4_step_too_long_for_the_poles_is_refused() {
        let mut config = ModelConfig::default();
        config.controller.dt_s = 2.0;
        assert!(matches!(
            Design::new(config),
            Err(DesignError::Rk4NotContractive { .. })
        ));
    }

    #[test]
    fn invalid_parameters_are_refused_by_name() {
        let mut config = ModelConfig::default();
        config.controller.s_over_c = 1.5;
        let err = Design::new(config).unwrap_err().to_string();
        assert!(
            err.contains("controller.s_over_c") && err.contains("1.5"),
            "{err}"
        );
    }

    #[test]
    fn linear_rk4_step_matches_nonlinear_near_hover() {
        let d = default_design();
        let mut e = State::zeros();
        e[idx::X] = 1e-4;
        e[idx::VY] = -1e-4;
        let nonlinear = d.rk4_step(&e, &State::zeros());
        let linear = d.linear_rk4_step(&e);
        assert!((nonlinear - linear).norm() < 1e-8 * e.norm() + 1e-12);
    }
}
