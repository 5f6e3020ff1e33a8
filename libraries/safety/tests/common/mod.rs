//! Shared fixtures: a deterministic pool of valid random models, so that property tests cover many
//! models without designing one per case (a design costs milliseconds).

#![allow(dead_code)]

use std::sync::OnceLock;

use swarmbridge_safety::{PairTest, SetGeometry};
use swarmbridge_uav::{Design, ModelConfig};

/// A model and its sets.
pub struct Fixture {
    pub design: Design,
    pub sets: SetGeometry,
}

/// SplitMix64: enough randomness to spread model parameters, reproducible without a dependency.
struct SplitMix(u64);
impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Log-uniform in [lo, hi].
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + self.next_f64() * (hi.ln() - lo.ln())).exp()
    }
}

/// The default model first, then random ones: masses, inertias (anisotropic in roll and pitch, so
/// the projected ellipse is not a disc), LQR weights, levels and body radii over wide ranges.
pub fn models() -> &'static [Fixture] {
    static POOL: OnceLock<Vec<Fixture>> = OnceLock::new();
    POOL.get_or_init(|| {
        let mut rng = SplitMix(0x5AFE_F11E);
        let mut pool = vec![fixture(ModelConfig::default())];
        while pool.len() < 24 {
            let mut m = ModelConfig {
                mass_kg: rng.log_uniform(0.3, 3.0),
                inertia_kg_m2: [
                    rng.log_uniform(0.002, 0.05),
                    rng.log_uniform(0.002, 0.05),
                    rng.log_uniform(0.004, 0.08),
                ],
                body_radius_m: rng.log_uniform(0.05, 0.5),
                ..ModelConfig::default()
            };
            // Independent weights per axis make the projected ellipse elongated; the widest spread is on
            // the two horizontal positions.
            m.controller.lqr_q_diag = (0..12)
                .map(|i| {
                    if i == 1 || i == 3 {
                        rng.log_uniform(0.01, 100.0)
                    } else {
                        rng.log_uniform(0.1, 10.0)
                    }
                })
                .collect();
            m.controller.lqr_r_diag = (0..4).map(|_| rng.log_uniform(1.0, 1000.0)).collect();
            m.controller.c = rng.log_uniform(0.01, 2.0);
            m.controller.s_over_c = 0.05 + 0.85 * rng.next_f64();
            // Models whose poles are too fast for the default RK4 step are refused by design; the
            // pool keeps only valid ones, as a user would.
            if let Ok(design) = Design::new(m) {
                pool.push(fixture_from(design));
            }
        }
        pool
    })
}

fn fixture(config: ModelConfig) -> Fixture {
    fixture_from(Design::new(config).expect("default model designs"))
}

fn fixture_from(design: Design) -> Fixture {
    let sets = SetGeometry::new(&design, PairTest::Projected, 0.0);
    Fixture { design, sets }
}
