//! The model file: physical parameters and controller design weights, as TOML.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::DesignError;

/// Everything that defines a UAV model and its controller. Defaults are DESIGN.md §4 (jMAVSim).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Principal moments of inertia `[J_x, J_y, J_z]`, kg·m².
    pub inertia_kg_m2: [f64; 3],
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Radius of the sphere that contains the airframe, m.
    pub body_radius_m: f64,
    /// LQR and invariant-set design.
    pub controller: ControllerConfig,
}

/// Controller design: LQR weights, Lyapunov weight, level sets and integration step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Diagonal of the LQR state weight Q (12 entries, state order).
    pub lqr_q_diag: Vec<f64>,
    /// Diagonal of the LQR input weight R (4 entries).
    pub lqr_r_diag: Vec<f64>,
    /// Diagonal of Q_lyap in `A_clᵀP + PA_cl = −Q_lyap` (12 entries).
    pub lyapunov_q_diag: Vec<f64>,
    /// Level `c` of the outer invariant set `E_c`.
    pub c: f64,
    /// `s / c`: the inner set `E_s` at which the next setpoint step is taken.
    pub s_over_c: f64,
    /// Closed-loop integration step, s.
    pub dt_s: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            mass_kg: 0.8,
            inertia_kg_m2: [0.005, 0.005, 0.009],
            gravity_m_s2: 9.81,
            body_radius_m: 0.15,
            controller: ControllerConfig::default(),
        }
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            lqr_q_diag: vec![1.0; 12],
            lqr_r_diag: vec![100.0; 4],
            lyapunov_q_diag: vec![1.0; 12],
            c: 0.25,
            s_over_c: 0.25,
            dt_s: 0.05,
        }
    }
}

impl ModelConfig {
    /// Reads a model file. Missing fields take their defaults; unknown fields are an error, so a
    /// typo cannot silently fall back to a default.
    pub fn from_file(path: &Path) -> Result<Self, DesignError> {
        let text = std::fs::read_to_string(path).map_err(|source| DesignError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml(&text).map_err(|e| match e {
            DesignError::Parse { message, .. } => DesignError::Parse {
                path: Some(path.to_owned()),
                message,
            },
            other => other,
        })
    }

    /// Parses a model from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, DesignError> {
        toml::from_str(text).map_err(|e| {
            // One line: the CLI refuses a model with a single error line.
            let at = e.span().map(|span| {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
                format!(" (line {line}, column {column})")
            });
            DesignError::Parse {
                path: None,
                message: format!("{}{}", e.message(), at.unwrap_or_default()),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_default_model_file_is_the_built_in_default() {
        let text = include_str!("../../../data/models/default.toml");
        assert_eq!(
            ModelConfig::from_toml(text).unwrap(),
            ModelConfig::default()
        );
    }

    #[test]
    fn missing_fields_default_and_unknown_fields_are_refused_on_one_line() {
        let m = ModelConfig::from_toml("mass_kg = 1.2\n[controller]\nc = 0.5\n").unwrap();
        assert_eq!(m.mass_kg, 1.2);
        assert_eq!(m.controller.c, 0.5);
        assert_eq!(m.controller.dt_s, ControllerConfig::default().dt_s);
        let err = ModelConfig::from_toml("mass_kg = 1.0\nmas_kg = 1\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("mas_kg") && err.contains("line 2") && !err.contains('\n'),
            "{err}"
        );
    }
}
