//! Axis ranges and tick labels a reader can take in at a glance: ticks on 1, 2 or 5 times a power
//! of ten, the range widened to whole ticks, and large numbers shortened to `250k`, `1.5M`.

/// An axis range and the ticks on it, from `lo` to `hi` inclusive.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Axis {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) step: f64,
    pub(crate) ticks: Vec<f64>,
}

/// Data beyond this is clamped, so that the span of the range stays finite.
const LIMIT: f64 = 1e300;

/// An axis covering `min..=max` with about `target` intervals. No data (non-finite bounds) gives
/// 0..1, and a constant gives a small range around it, so that the chart always has a scale and
/// never divides by a zero span.
pub(crate) fn nice_axis(min: f64, max: f64, target: usize) -> Axis {
    let (mut min, mut max) = if min.is_finite() && max.is_finite() {
        (
            min.min(max).clamp(-LIMIT, LIMIT),
            max.max(min).clamp(-LIMIT, LIMIT),
        )
    } else {
        (0.0, 1.0)
    };
    let mid = min / 2.0 + max / 2.0;
    if max - min <= mid.abs() * 1e-9 {
        let pad = if mid.abs() > 0.0 {
            mid.abs() * 0.1
        } else {
            1.0
        };
        (min, max) = if mid.abs() > 0.0 {
            (mid - pad, mid + pad)
        } else {
            (0.0, 1.0)
        };
    }
    let step = nice_step((max - min) / target.max(1) as f64);
    // Rounding in the product can land a tick an ulp inside the data; widen by a step then.
    let mut lo = (min / step).floor() * step;
    if lo > min {
        lo -= step;
    }
    let mut hi = (max / step).ceil() * step;
    if hi < max {
        hi += step;
    }
    let intervals = ((hi - lo) / step).round().max(1.0) as usize;
    Axis {
        lo,
        hi: lo + intervals as f64 * step,
        step,
        ticks: (0..=intervals).map(|i| lo + i as f64 * step).collect(),
    }
}

/// The smallest of 1, 2, 5 times a power of ten that is at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let magnitude = 10f64.powi(raw.log10().floor() as i32);
    let fraction = raw / magnitude;
    let nice = if fraction <= 1.0 {
        1.0
    } else if fraction <= 2.0 {
        2.0
    } else if fraction <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * magnitude
}

/// A tick's label: as many decimals as the step needs (no trailing zeros), and `k`, `M`, `G` for
/// thousands, millions, billions, since step counts run into the millions.
pub(crate) fn tick_label(value: f64, step: f64) -> String {
    // A tick at lo + i·step can land a rounding error away from zero; show it as 0, not -0.
    let value = if value.abs() < step.abs() * 1e-6 {
        0.0
    } else {
        value
    };
    if value == 0.0 {
        return "0".to_owned();
    }
    let magnitude = value.abs();
    if magnitude >= 1e15 || step.abs() < 1e-4 {
        // Beyond G, or so fine that fixed decimals would be a row of zeros.
        let exponent = magnitude.log10().floor();
        let decimals = decimals_for(step / 10f64.powf(exponent)).min(6);
        return format!("{value:.decimals$e}");
    }
    let (unit, suffix) = if magnitude >= 1e9 {
        (1e9, "G")
    } else if magnitude >= 1e6 {
        (1e6, "M")
    } else if magnitude >= 1e3 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let text = format!("{:.*}", decimals_for(step / unit), value / unit);
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        &text
    };
    format!("{text}{suffix}")
}

/// Decimals needed to write `x` (a step, so 1, 2, 2.5 or 5 times a power of ten) exactly.
fn decimals_for(x: f64) -> usize {
    const MAX: usize = 15;
    let x = x.abs();
    (0..MAX)
        .find(|&d| {
            let scaled = x * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() <= 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} != {b}");
    }

    #[test]
    fn ticks_are_round_and_cover_the_data() {
        let axis = nice_axis(0.0, 1_000_000.0, 5);
        assert_close(axis.step, 200_000.0);
        assert_eq!(axis.ticks.len(), 6);
        let axis = nice_axis(3.2, 47.9, 5);
        assert_close(axis.step, 10.0);
        assert_close(axis.lo, 0.0);
        assert_close(axis.hi, 50.0);
        let axis = nice_axis(-0.013, 0.021, 8);
        assert_close(axis.step, 0.005);
        assert_close(axis.lo, -0.015);
        assert_close(axis.hi, 0.025);
    }

    #[test]
    fn degenerate_ranges_still_have_a_scale() {
        for (min, max) in [
            (0.0, 0.0),
            (5.0, 5.0),
            (-3.0, -3.0),
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::NAN, 1.0),
            (-f64::MAX, f64::MAX),
            (1e-300, 1e-300),
            (7.0, 2.0),
        ] {
            let axis = nice_axis(min, max, 5);
            assert!(
                axis.lo.is_finite() && axis.hi.is_finite() && axis.step > 0.0,
                "{axis:?}"
            );
            assert!(axis.hi > axis.lo, "{axis:?}");
            assert!(axis.ticks.len() >= 2 && axis.ticks.len() < 20, "{axis:?}");
        }
    }

    /// A sweep over many ranges, in place of a property test: every axis covers its data, has a
    /// 1-2-5 step and a handful of ticks.
    #[test]
    fn sweep() {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..10_000 {
            let scale = 10f64.powf(next() * 24.0 - 12.0);
            let a = (next() - 0.5) * scale;
            let b = a + next() * scale;
            let axis = nice_axis(a, b, 5);
            assert!(axis.lo <= a && axis.hi >= b, "{a} {b} {axis:?}");
            assert!((2..=12).contains(&axis.ticks.len()), "{a} {b} {axis:?}");
            let mantissa = axis.step / 10f64.powi(axis.step.log10().floor() as i32);
            assert!(
                [1.0, 2.0, 5.0, 10.0]
                    .iter()
                    .any(|m| (mantissa - m).abs() < 1e-9),
                "{axis:?}"
            );
            for tick in &axis.ticks {
                let label = tick_label(*tick, axis.step);
                assert!(
                    !label.is_empty() && !label.contains("NaN") && label != "-0",
                    "{label}"
                );
            }
        }
    }

    #[test]
    fn labels() {
        for (value, step, label) in [
            (0.0, 250_000.0, "0"),
            (250_000.0, 250_000.0, "250k"),
            (750_000.0, 250_000.0, "750k"),
            (1_000_000.0, 250_000.0, "1M"),
            (1_250_000.0, 250_000.0, "1.25M"),
            (1_500_000.0, 500_000.0, "1.5M"),
            (3e9, 1e9, "3G"),
            (2_000.0, 500.0, "2k"),
            (500.0, 500.0, "500"),
            (-1_500.0, 500.0, "-1.5k"),
            (0.25, 0.05, "0.25"),
            (0.3, 0.1, "0.3"),
            (0.30000000000000004, 0.1, "0.3"),
            (-2.0, 0.5, "-2"),
            (1e-17, 0.1, "0"),
            (-1e-17, 0.1, "0"),
            (0.0005, 0.0005, "0.0005"),
            (0.0003, 0.0001, "0.0003"),
            (5e16, 1e16, "5e16"),
            (2.5e-5, 2.5e-5, "2.5e-5"),
            (1.2e-12, 2e-13, "1.2e-12"),
            (9.99999999e-5, 1e-5, "1e-4"),
        ] {
            assert_eq!(tick_label(value, step), label, "{value} / {step}");
        }
    }
}
