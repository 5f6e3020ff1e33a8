//! `swarmbridge model`: design a model and print its controller, sets and checks.

use std::path::PathBuf;

use anyhow::Result;
use nalgebra::{Matrix, Vector2};
use serde::Serialize;
use swarmbridge_safety::tracking::{TrackingSummary, tracking_summary};
use swarmbridge_safety::{PairTest, SetGeometry};
use swarmbridge_uav::state::STATE_NAMES;
use swarmbridge_uav::{Design, ModelConfig};

/// DESIGN §3's radio range, r_comm·L = 0.20 × 20 m.
const DEFAULT_RADIO_RANGE_M: f64 = 4.0;

/// Arguments of `swarmbridge model`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model file (TOML, see models/default.toml); the built-in default model if omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Radio range r_comm·L in metres, for the Assumption-1 check.
    #[arg(long, default_value_t = DEFAULT_RADIO_RANGE_M)]
    radio_range_m: f64,
    /// Print the design as one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

/// The designed model as printed by `--json`.
#[derive(Debug, Serialize)]
struct ModelReport {
    states: [&'static str; 12],
    #[serde(rename = "K")]
    k: Vec<Vec<f64>>,
    closed_loop_eigenvalues: Vec<[f64; 2]>,
    #[serde(rename = "P")]
    p: Vec<Vec<f64>>,
    c: f64,
    s: f64,
    projection_half_widths_m: [f64; 2],
    step_m: f64,
    assumption1_margin_m: f64,
    riccati_residual: f64,
    lyapunov_residual: f64,
    rk4_contraction: f64,
    inflated_diameter_m: f64,
    body_radius_m: f64,
    radio_range_m: f64,
    tracking_5m: TrackingSummary,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let config = match &args.model {
        Some(path) => ModelConfig::from_file(path)?,
        None => ModelConfig::default(),
    };
    let design = Design::new(config)?;
    let assumption1_margin_m = design.check_assumption1(args.radio_range_m)?;
    let sets = SetGeometry::new(&design, PairTest::Projected, 0.0);
    let report = ModelReport {
        states: STATE_NAMES,
        k: rows(design.gain()),
        closed_loop_eigenvalues: design
            .closed_loop_eigenvalues()
            .iter()
            .map(|l| [l.re, l.im])
            .collect(),
        p: rows(design.p()),
        c: design.c(),
        s: design.s(),
        projection_half_widths_m: design.projection_half_widths(),
        step_m: design.step_length(Vector2::x()),
        assumption1_margin_m,
        riccati_residual: design.riccati_residual(),
        lyapunov_residual: design.lyapunov_residual(),
        rk4_contraction: design.rk4_contraction(),
        inflated_diameter_m: design.inflated_diameter(),
        body_radius_m: design.body_radius(),
        radio_range_m: args.radio_range_m,
        tracking_5m: tracking_summary(&design, &sets, 5.0, 36),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_summary(&report);
    }
    Ok(())
}

fn rows<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    m: &Matrix<f64, R, C, S>,
) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn print_summary(r: &ModelReport) {
    let slowest = r
        .closed_loop_eigenvalues
        .iter()
        .map(|l| l[0])
        .fold(f64::NEG_INFINITY, f64::max);
    println!("closed loop: stable, slowest pole Re = {slowest:.4} 1/s");
    println!(
        "residuals: Riccati {:.2e}, Lyapunov {:.2e}",
        r.riccati_residual, r.lyapunov_residual
    );
    println!(
        "sets: c = {}, s = {}, RK4 contraction per step = {:.6}",
        r.c, r.s, r.rk4_contraction
    );
    println!(
        "position projection of E_c: half-widths x {:.3} m, y {:.3} m; inflated diameter D = {:.3} m",
        r.projection_half_widths_m[0], r.projection_half_widths_m[1], r.inflated_diameter_m
    );
    println!("setpoint step along x: {:.3} m", r.step_m);
    println!(
        "Assumption 1: 2·D = {:.3} m <= radio range {:.3} m, margin {:.3} m",
        2.0 * r.inflated_diameter_m,
        r.radio_range_m,
        r.assumption1_margin_m
    );
    let t = &r.tracking_5m;
    println!(
        "5 m flights over {} headings: worst V/c = {:.4}, step every {:.3} s, mean speed {:.3} m/s",
        t.headings, t.worst_level, t.mean_step_interval_s, t.mean_speed_m_s
    );
}
