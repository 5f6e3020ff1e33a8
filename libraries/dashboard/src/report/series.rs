//! Curves as data, before they are drawn.

use crate::stats::Interval;

/// One curve of a chart: `(x, y)` points in x order, typically (environment steps, metric).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// The points; non-finite ones are left out when drawing.
    pub points: Vec<(f64, f64)>,
}

/// Trailing moving average of the y values over the last `window` points (fewer at the start), x
/// unchanged. Per-episode metrics are noisy enough to hide a trend; a trailing window, unlike a
/// centred one, never lets a point borrow from the future, so the curve at x is what was known at
/// x. A window of 0 or 1 returns the points as they are.
pub fn smooth(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let window = window.max(1);
    (0..points.len())
        .map(|i| {
            let recent = &points[(i + 1).saturating_sub(window)..=i];
            let mean = recent.iter().map(|&(_, y)| y).sum::<f64>() / recent.len() as f64;
            (points[i].0, mean)
        })
        .collect()
}

/// A curve with a band around it: `(x, low, high)` per point.
#[derive(Debug, Clone, PartialEq)]
pub struct Banded {
    /// The curve (and its legend entry).
    pub series: Series,
    /// The band, in x order.
    pub band: Vec<(f64, f64, f64)>,
}

/// The mean of the y values in each bin `[k·width, (k+1)·width)` of x that holds any, at the
/// bin's centre: runs whose episodes end at different steps then share their x values.
pub fn binned(points: &[(f64, f64)], width: f64) -> Vec<(f64, f64)> {
    let mut bins: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            let bin = bins.entry((x / width).floor() as i64).or_default();
            bin.0 += y;
            bin.1 += 1;
        }
    }
    bins.into_iter()
        .map(|(k, (sum, n))| ((k as f64 + 0.5) * width, sum / n as f64))
        .collect()
}

/// Several runs' curves (e.g. one per seed) as their mean over the runs with a `level`
/// confidence band (Student's t, [`Interval`]), per bin of `width` ([`binned`]); only bins that
/// every run reaches.
pub fn band_over_runs(label: &str, runs: &[Vec<(f64, f64)>], width: f64, level: f64) -> Banded {
    let binned: Vec<std::collections::BTreeMap<u64, f64>> = runs
        .iter()
        .map(|r| {
            binned(r, width)
                .into_iter()
                .map(|(x, y)| (x.to_bits(), y))
                .collect()
        })
        .collect();
    let mut points = Vec::new();
    let mut band = Vec::new();
    if let Some(first) = binned.first() {
        for &x in first.keys() {
            let ys: Option<Vec<f64>> = binned.iter().map(|b| b.get(&x).copied()).collect();
            let Some(ys) = ys else { continue };
            let interval = Interval::of(&ys, level);
            let x = f64::from_bits(x);
            points.push((x, interval.mean));
            // One run has no spread to show: its band is the line itself.
            let half = if interval.half_width.is_finite() {
                interval.half_width
            } else {
                0.0
            };
            band.push((x, interval.mean - half, interval.mean + half));
        }
    }
    Banded {
        series: Series {
            label: label.to_owned(),
            points,
        },
        band,
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // tests compare exact values on purpose
mod tests {
    use super::*;

    fn close(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(p, q)| (p.0 - q.0).abs() < 1e-12 && (p.1 - q.1).abs() < 1e-12)
    }

    #[test]
    fn trailing_window() {
        let points = [(0.0, 1.0), (1.0, 3.0), (2.0, 5.0), (3.0, 7.0)];
        let smoothed = smooth(&points, 2);
        assert!(
            close(&smoothed, &[(0.0, 1.0), (1.0, 2.0), (2.0, 4.0), (3.0, 6.0)]),
            "{smoothed:?}"
        );
        let wide = smooth(&points, 10);
        assert!(
            close(&wide, &[(0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0)]),
            "{wide:?}"
        );
    }

    #[test]
    fn bins_and_bands_over_runs() {
        let a = [(1.0, 1.0), (4.0, 3.0), (12.0, 10.0), (25.0, 7.0)];
        assert!(close(
            &binned(&a, 10.0),
            &[(5.0, 2.0), (15.0, 10.0), (25.0, 7.0)]
        ));
        // Three runs: bin 0 holds 2, 4, 6 (mean 4, s = 2); the last bin only the first reaches.
        let runs = vec![
            vec![(1.0, 2.0), (15.0, 1.0), (25.0, 9.0)],
            vec![(2.0, 4.0), (16.0, 1.0)],
            vec![(3.0, 6.0), (17.0, 1.0)],
        ];
        let b = band_over_runs("r", &runs, 10.0, 0.95);
        assert!(close(&b.series.points, &[(5.0, 4.0), (15.0, 1.0)]), "{b:?}");
        let half = 4.302_652_729_749_462 * 2.0 / 3f64.sqrt();
        assert!(
            (b.band[0].1 - (4.0 - half)).abs() < 1e-9 && (b.band[0].2 - (4.0 + half)).abs() < 1e-9
        );
        assert!(b.band[1].1 == 1.0 && b.band[1].2 == 1.0, "no spread: {b:?}");
        let one = band_over_runs("one", &runs[..1], 10.0, 0.95);
        assert_eq!(one.band.len(), 3);
        assert!(one.band.iter().all(|&(_, lo, hi)| lo == hi));
    }

    #[test]
    fn degenerate_windows_and_inputs() {
        let points = [(0.0, 1.0), (1.0, 3.0)];
        assert!(close(&smooth(&points, 0), &points));
        assert!(close(&smooth(&points, 1), &points));
        assert!(smooth(&[], 5).is_empty());
    }

    #[test]
    fn binning_twice_at_the_same_width_changes_nothing() {
        // The grid's records keep curves binned (`launch::grid_report`) and bin them again.
        let points: Vec<(f64, f64)> = (0..500)
            .map(|i| (i as f64 * 7.3, (i % 13) as f64))
            .collect();
        let once = binned(&points, 100.0);
        assert_eq!(binned(&once, 100.0), once);
        assert_ne!(binned(&once, 150.0), once);
    }
}
