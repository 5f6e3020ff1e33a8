//! The invariant sets `E_c ⊃ E_s` in the P-norm, and their position projection.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use swarmbridge_uav::Design;
use swarmbridge_uav::state::{State, StateMatrix, setpoint_state};

/// Which pairwise test decides whether two setpoints' sets conflict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairTest {
    /// The position projection of `E_c`, inflated by the body radius (DESIGN §5, corrected):
    /// disjoint means the two airframes keep a clearance of at least 2ρ.
    #[default]
    Projected,
    /// The paper's test on the full 12-state ellipsoids, `‖a − b‖²_P ≤ 4c`. Kept for comparison
    /// only: disjoint 12-state ellipsoids still allow two UAVs at one position.
    FullState,
}

/// The geometry the filter needs, taken once from a [`Design`].
#[derive(Debug, Clone)]
pub struct SetGeometry {
    p: StateMatrix,
    c: f64,
    s: f64,
    /// NED `z` of every setpoint (negative above ground).
    setpoint_z: f64,
    p_xy: Matrix2<f64>,
    /// Step length `√c − √s` in the P-norm.
    step_norm: f64,
    /// Principal axes of the projection (columns), longest first.
    axes: Matrix2<f64>,
    /// Semi-axes of `2·proj(E_c)`, the Minkowski difference of two projected sets, longest first.
    diff_semi_axes: [f64; 2],
    clearance: f64,
    test: PairTest,
}

impl SetGeometry {
    /// The sets of a design, with the given pairwise test. `setpoint_z` is the setpoints' fixed NED
    /// `z` (down positive: −altitude).
    pub fn new(design: &Design, test: PairTest, setpoint_z: f64) -> Self {
        let projection = design.projection_ellipse();
        let c = design.c();
        Self {
            p: *design.p(),
            c,
            s: design.s(),
            setpoint_z,
            p_xy: *design.p_xy(),
            step_norm: c.sqrt() - design.s().sqrt(),
            axes: projection.axes,
            diff_semi_axes: projection.semi_axes.map(|e| 2.0 * e),
            clearance: 2.0 * design.body_radius(),
            test,
        }
    }

    /// The pairwise test in use.
    pub fn pair_test(&self) -> PairTest {
        self.test
    }
    /// Outer level `c`.
    pub fn c(&self) -> f64 {
        self.c
    }
    /// Inner level `s`.
    pub fn s(&self) -> f64 {
        self.s
    }
    /// Minimum clearance between airframes, 2ρ, m.
    pub fn clearance(&self) -> f64 {
        self.clearance
    }
    /// The full setpoint state for a horizontal setpoint.
    pub fn setpoint_state(&self, setpoint: Vector2<f64>) -> State {
        setpoint_state(setpoint, self.setpoint_z)
    }

    /// `V/c` with `V = ‖x − x_sp‖²_P`: at most 1 inside `E_c(x_sp)`.
    pub fn level(&self, x: &State, setpoint: Vector2<f64>) -> f64 {
        let e = x - self.setpoint_state(setpoint);
        e.dot(&(self.p * e)) / self.c
    }
    /// `x ∈ E_c(x_sp)`.
    pub fn in_outer(&self, x: &State, setpoint: Vector2<f64>) -> bool {
        self.level(x, setpoint) <= 1.0
    }
    /// `x ∈ E_s(x_sp)`.
    pub fn in_inner(&self, x: &State, setpoint: Vector2<f64>) -> bool {
        self.level(x, setpoint) * self.c <= self.s
    }

    /// The P-norm of a horizontal setpoint displacement.
    pub fn p_norm_xy(&self, v: Vector2<f64>) -> f64 {
        v.dot(&(self.p_xy * v)).sqrt()
    }

    /// The safe-tracking step (DESIGN §5, corrected): `x_sp + (√c − √s)·v/‖v‖_P`, `v = w − x_sp`,
    /// clamped to `w` when `w` is closer. Normalising in the P-norm (not ‖v‖₂ as the paper) is what
    /// makes `x ∈ E_s(x_sp) ⇒ x ∈ E_c(x'_sp)` hold for every P: `√s + (√c − √s) = √c`.
    pub fn step_toward(&self, setpoint: Vector2<f64>, target: Vector2<f64>) -> Vector2<f64> {
        let v = target - setpoint;
        let norm = self.p_norm_xy(v);
        if norm <= self.step_norm {
            target
        } else {
            setpoint + v * (self.step_norm / norm)
        }
    }

    /// Whether the sets of two setpoints conflict under the configured test.
    pub fn conflict(&self, a: Vector2<f64>, b: Vector2<f64>) -> bool {
        match self.test {
            PairTest::Projected => {
                let d = a - b;
                let r = d.norm();
                let [e0, e1] = self.diff_semi_axes;
                // 2E lies between the discs of radius e1 and e0: only the annulus between needs the
                // exact distance.
                if r > e0 + self.clearance {
                    false
                } else if r <= e1 + self.clearance {
                    true
                } else {
                    self.projected_distance(d) <= self.clearance
                }
            }
            PairTest::FullState => {
                let d = a - b;
                d.dot(&(self.p_xy * d)) <= 4.0 * self.c
            }
        }
    }

    /// Distance, m, between the position projections of `E_c(a)` and `E_c(b)` with `d = a − b`
    /// (0 when they overlap). Two equal ellipses are `d + 2E` apart, so this is the distance from
    /// `d` to the ellipse `2·proj(E_c)`.
    pub fn projected_distance(&self, d: Vector2<f64>) -> f64 {
        let [e0, e1] = self.diff_semi_axes;
        if d.norm() <= e1 {
            return 0.0;
        }
        let y = self.axes.transpose() * d;
        distance_to_ellipse(e0, e1, y.x.abs(), y.y.abs())
    }
}

/// Distance from the point `(y0, y1)`, `y0, y1 ≥ 0`, to the solid ellipse with semi-axes
/// `e0 ≥ e1 > 0` (Eberly, "Distance from a point to an ellipse", robust bisection on the
/// Lagrange parameter). 0 inside.
fn distance_to_ellipse(e0: f64, e1: f64, y0: f64, y1: f64) -> f64 {
    let z0 = y0 / e0;
    let z1 = y1 / e1;
    let g = z0 * z0 + z1 * z1 - 1.0;
    if g <= 0.0 {
        return 0.0;
    }
    if y1 > 0.0 {
        if y0 > 0.0 {
            let r0 = (e0 / e1) * (e0 / e1);
            let sbar = ellipse_root(r0, z0, z1, g);
            let x0 = r0 * y0 / (sbar + r0);
            let x1 = y1 / (sbar + 1.0);
            ((x0 - y0).powi(2) + (x1 - y1).powi(2)).sqrt()
        } else {
            y1 - e1
        }
    } else {
        // On the major axis and outside: the closest point is its vertex.
        y0 - e0
    }
}

fn ellipse_root(r0: f64, z0: f64, z1: f64, g: f64) -> f64 {
    let n0 = r0 * z0;
    let mut s0 = z1 - 1.0;
    let mut s1 = if g < 0.0 { 0.0 } else { n0.hypot(z1) - 1.0 };
    let mut s = 0.0;
    // Bisection halves a double's interval; 200 rounds are far more than it ever needs.
    for _ in 0..200 {
        s = 0.5 * (s0 + s1);
        // Exact comparison on purpose: the midpoint equals an end only when the interval is one ulp.
        #[allow(clippy::float_cmp)]
        let converged = s == s0 || s == s1;
        if converged {
            break;
        }
        let ratio0 = n0 / (s + r0);
        let ratio1 = z1 / (s + 1.0);
        let g = ratio0 * ratio0 + ratio1 * ratio1 - 1.0;
        if g > 0.0 {
            s0 = s;
        } else if g < 0.0 {
            s1 = s;
        } else {
            break;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_uav::ModelConfig;

    fn sets(test: PairTest) -> (Design, SetGeometry) {
        let design = Design::new(ModelConfig::default()).unwrap();
        let sets = SetGeometry::new(&design, test, 0.0);
        (design, sets)
    }

    #[test]
    fn step_has_p_norm_root_c_minus_root_s_and_clamps_at_target() {
        let (_, s) = sets(PairTest::Projected);
        let sp = Vector2::new(1.0, -2.0);
        let far = Vector2::new(10.0, 3.0);
        let next = s.step_toward(sp, far);
        assert!((s.p_norm_xy(next - sp) - (s.c().sqrt() - s.s().sqrt())).abs() < 1e-12);
        let near = sp + Vector2::new(0.01, 0.0);
        assert_eq!(s.step_toward(sp, near), near);
    }

    /// The paper's ‖v‖₂ = 1 normalisation with λ_max(P_xy) > 1 (true of the default model) steps
    /// further than √c − √s in the P-norm, so a state on the far side of E_s ends outside E_c.
    #[test]
    fn paper_euclidean_step_can_leave_the_outer_set() {
        let (design, s) = sets(PairTest::Projected);
        assert!(design.p_xy().symmetric_eigenvalues().max() > 1.0);
        let sp = Vector2::zeros();
        let dir = Vector2::x();
        let paper_next = sp + dir * (s.c().sqrt() - s.s().sqrt());
        let corrected_next = s.step_toward(sp, dir * 10.0);
        // A state on the boundary of E_s, behind the setpoint.
        let mut x = s.setpoint_state(sp);
        x[swarmbridge_uav::state::idx::X] = -s.s().sqrt() / s.p_norm_xy(dir);
        assert!((s.level(&x, sp) * s.c() - s.s()).abs() < 1e-12);
        assert!(
            s.level(&x, paper_next) > 1.0,
            "paper step stays inside: {}",
            s.level(&x, paper_next)
        );
        assert!(s.level(&x, corrected_next) <= 1.0 + 1e-12);
    }

    #[test]
    fn conflict_is_symmetric_and_translation_invariant() {
        let (_, s) = sets(PairTest::Projected);
        for (a, b) in [
            ((0.0, 0.0), (1.2, 0.3)),
            ((5.0, 5.0), (5.5, 6.3)),
            ((-3.0, 1.0), (-1.0, 1.0)),
        ] {
            let (a, b) = (Vector2::new(a.0, a.1), Vector2::new(b.0, b.1));
            let shift = Vector2::new(17.0, -4.0);
            assert_eq!(s.conflict(a, b), s.conflict(b, a));
            assert_eq!(s.conflict(a, b), s.conflict(a + shift, b + shift));
        }
    }

    /// DESIGN §4: setpoints closer than about 1.3 m block each other (0.065 arena units).
    #[test]
    fn blocking_distance_is_about_1_3_m() {
        let (design, s) = sets(PairTest::Projected);
        let (mut lo, mut hi) = (0.0, 10.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if s.conflict(Vector2::zeros(), Vector2::new(mid, 0.0)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!((1.2..1.4).contains(&lo), "{lo}");
        // Two semi-axes of the projection plus the clearance 2ρ.
        let expected = 2.0 * design.projection_half_widths()[0] + 2.0 * design.body_radius();
        assert!((lo - expected).abs() < 1e-6, "{lo} vs {expected}");
    }

    /// The paper's full-state test lets two UAVs' position sets overlap: it uses P's position block,
    /// which is larger than the projection's shape, so it blocks at a shorter distance.
    #[test]
    fn full_state_test_misses_overlapping_position_sets() {
        let (_, projected) = sets(PairTest::Projected);
        let (_, full) = sets(PairTest::FullState);
        let d = Vector2::new(0.9, 0.0);
        assert!(projected.conflict(Vector2::zeros(), d));
        assert!(
            projected.projected_distance(d) == 0.0,
            "the position sets overlap"
        );
        assert!(
            !full.conflict(Vector2::zeros(), d),
            "the paper's test calls them disjoint"
        );
    }
}
