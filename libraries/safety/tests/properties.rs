//! Property tests of the safety math (issue "Foundation", must show (a)–(c)).

// Integration tests: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use nalgebra::{Cholesky, Matrix2, Vector2};
use proptest::prelude::*;
use swarmbridge_uav::state::{NX, State};

use common::models;

/// A point `e` with `‖e‖²_P = level` along a random direction of the 12-state space.
fn scaled_to_level(p: &nalgebra::SMatrix<f64, NX, NX>, direction: &[f64], level: f64) -> State {
    let d = State::from_column_slice(direction);
    let norm2 = d.dot(&(p * d));
    d * (level / norm2).sqrt()
}

fn direction() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0f64..1.0, NX)
        .prop_filter("non-zero", |v| v.iter().any(|x| x.abs() > 1e-3))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4096, ..ProptestConfig::default() })]

    /// (a) x ∈ E_s(x_sp) ⇒ x ∈ E_c(x'_sp): the corrected (P-normalised) step never leaves E_c.
    #[test]
    fn step_from_inner_set_stays_in_outer_set(
        model in 0..24usize,
        dir in direction(),
        depth in 0.0f64..=1.0,
        sp in (-50.0f64..50.0, -50.0f64..50.0),
        offset in (-20.0f64..20.0, -20.0f64..20.0),
    ) {
        let f = &models()[model % models().len()];
        let setpoint = Vector2::new(sp.0, sp.1);
        let target = setpoint + Vector2::new(offset.0, offset.1);
        let x = f.sets.setpoint_state(setpoint) + scaled_to_level(f.design.p(), &dir, f.sets.s() * depth);
        prop_assert!(f.sets.in_inner(&x, setpoint) || depth > 1.0 - 1e-12);
        let next = f.sets.step_toward(setpoint, target);
        prop_assert!(f.sets.level(&x, next) <= 1.0 + 1e-9, "V/c = {}", f.sets.level(&x, next));
        // The step never overshoots the target point.
        prop_assert!((target - next).norm() <= (target - setpoint).norm() + 1e-12);
    }

    /// (b1) Against ground truth by construction: a point at distance exactly `2ρ + ε` from the
    /// Minkowski-difference ellipse (offset along its outward normal from a boundary point) must
    /// be a conflict iff ε ≤ 0. Near-tangent pairs: |ε| down to 1 nm.
    #[test]
    fn pair_test_is_exact_near_tangency(
        model in 0..24usize,
        theta in 0.0f64..std::f64::consts::TAU,
        eps_exp in -9.0f64..-2.0,
        closer in any::<bool>(),
        base in (-50.0f64..50.0, -50.0f64..50.0),
    ) {
        let f = &models()[model % models().len()];
        let c = f.design.c();
        // Boundary of {d : dᵀ(P⁻¹)_xy⁻¹d ≤ 4c} is 2√c·L·u(θ) with LLᵀ = (P⁻¹)_xy.
        let l = Cholesky::new(*f.design.p_inv_xy()).expect("P⁻¹ block is SPD").l();
        let m = f.design.p_inv_xy().try_inverse().expect("invertible");
        let z = l * Vector2::new(theta.cos(), theta.sin()) * (2.0 * c.sqrt());
        let normal = (m * z).normalize();
        let eps = if closer { -(10f64.powf(eps_exp)) } else { 10f64.powf(eps_exp) };
        let clearance = f.sets.clearance();
        let d = z + normal * (clearance + eps);
        let b = Vector2::new(base.0, base.1);
        prop_assert_eq!(f.sets.conflict(b + d, b), eps <= 0.0, "eps = {:e}", eps);
        prop_assert!((f.sets.projected_distance(d) - (clearance + eps)).abs() <= 1e-9);
    }

    /// (b2) Against an independent method on random pairs: the distance between two convex sets is
    /// the best separation over directions u, `u·d − 2·h(u)` with the support function
    /// `h(u) = √(c·uᵀ(P⁻¹)_xy u)` of the projected ellipse (duality), maximised numerically.
    #[test]
    fn pair_test_agrees_with_support_function_duality(
        model in 0..24usize,
        d in (-4.0f64..4.0, -4.0f64..4.0),
        scale in 0.1f64..3.0,
    ) {
        let f = &models()[model % models().len()];
        let semi = f.design.projection_max_semi_axis() + f.design.body_radius();
        let d = Vector2::new(d.0, d.1) * (semi * scale / 2.0);
        let dual = dual_distance(f.design.p_inv_xy(), f.design.c(), d);
        let primal = f.sets.projected_distance(d);
        prop_assert!((primal - dual).abs() <= 1e-7 * (1.0 + dual), "primal {} dual {}", primal, dual);
        if (dual - f.sets.clearance()).abs() > 1e-6 {
            prop_assert_eq!(f.sets.conflict(d, Vector2::zeros()), dual <= f.sets.clearance());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    /// (c) Linear closed-loop trajectories (RK4 at the design step) that start in E_c never leave
    /// it: V is non-increasing along them.
    #[test]
    fn linear_closed_loop_stays_in_outer_set(
        model in 0..24usize,
        dir in direction(),
        depth in 0.0f64..=1.0,
    ) {
        let f = &models()[model % models().len()];
        let c = f.design.c();
        let mut e = scaled_to_level(f.design.p(), &dir, c * depth);
        let value = |e: &State| e.dot(&(f.design.p() * e));
        let mut v = value(&e);
        for _ in 0..400 {
            e = f.design.linear_rk4_step(&e);
            let next = value(&e);
            prop_assert!(next <= v * (1.0 + 1e-12) + 1e-300);
            prop_assert!(next <= c * (1.0 + 1e-12));
            v = next;
        }
    }
}

/// `max(0, max_u u·d − 2√(c·uᵀSu))` over unit `u`, by a dense scan and golden-section refinement.
fn dual_distance(s: &Matrix2<f64>, c: f64, d: Vector2<f64>) -> f64 {
    let g = |t: f64| {
        let u = Vector2::new(t.cos(), t.sin());
        u.dot(&d) - 2.0 * (c * u.dot(&(s * u))).sqrt()
    };
    let n = 720;
    let step = std::f64::consts::TAU / n as f64;
    let best = (0..n)
        .map(|k| k as f64 * step)
        .max_by(|a, b| g(*a).total_cmp(&g(*b)))
        .unwrap_or(0.0);
    let (mut lo, mut hi) = (best - step, best + step);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..100 {
        let m1 = hi - phi * (hi - lo);
        let m2 = lo + phi * (hi - lo);
        if g(m1) < g(m2) {
            lo = m1;
        } else {
            hi = m2;
        }
    }
    g(0.5 * (lo + hi)).max(0.0)
}

/// The pool must exercise what the properties claim: strongly elongated projections (the exact
/// distance path) as well as the round default.
#[test]
fn model_pool_covers_elongated_projections() {
    let ratios: Vec<f64> = models()
        .iter()
        .map(|f| {
            let e = f.design.p_inv_xy().symmetric_eigenvalues();
            (e.max() / e.min()).sqrt()
        })
        .collect();
    println!("projection axis ratios: {ratios:.3?}");
    assert!(ratios.iter().any(|r| *r > 1.5), "{ratios:?}");
}
