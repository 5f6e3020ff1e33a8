//! Curves as data, before they are drawn.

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

#[cfg(test)]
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
    fn degenerate_windows_and_inputs() {
        let points = [(0.0, 1.0), (1.0, 3.0)];
        assert!(close(&smooth(&points, 0), &points));
        assert!(close(&smooth(&points, 1), &points));
        assert!(smooth(&[], 5).is_empty());
    }
}
