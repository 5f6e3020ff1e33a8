//! Statistics over a few seeds: means with Student-t confidence intervals, Welch's two-sample
//! t-test and the paired t-test. With three seeds a normal approximation would understate the uncertainty by half
//! (z 1.96 against t₂ 4.30), so every interval and p-value here uses Student's t.
//!
//! Student's t distribution is computed from the regularized incomplete beta function
//! ([`regularized_beta`], a continued fraction evaluated by the modified Lentz method) and
//! `ln Γ` by Lanczos' approximation; both are accurate to about 1e-10 in the ranges used here
//! (degrees of freedom ≥ 1), which the tests check against values computed independently.

/// Mean of `xs` (NaN if empty).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Sample variance (divisor n − 1; NaN with fewer than two values).
pub fn sample_variance(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return f64::NAN;
    }
    let m = mean(xs);
    xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64
}

/// A mean and its two-sided confidence interval `mean ± half_width`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The sample mean.
    pub mean: f64,
    /// Half the interval's width: `t_{1−α/2, n−1} · s / √n` (NaN for a single value).
    pub half_width: f64,
    /// Values it is over.
    pub n: usize,
}

impl Interval {
    /// The `level` (e.g. 0.95) confidence interval of the mean of `xs`, from Student's t.
    pub fn of(xs: &[f64], level: f64) -> Self {
        let n = xs.len();
        let half_width = if n < 2 {
            f64::NAN
        } else {
            let df = (n - 1) as f64;
            student_t_quantile(0.5 + level / 2.0, df) * (sample_variance(xs) / n as f64).sqrt()
        };
        Self {
            mean: mean(xs),
            half_width,
            n,
        }
    }
}

/// A t statistic and its degrees of freedom: Welch's two-sample test ([`TTest::welch`]) or the
/// paired test ([`TTest::paired`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TTest {
    /// The statistic.
    pub t: f64,
    /// Its degrees of freedom.
    pub df: f64,
}

impl TTest {
    /// Welch's unequal-variance test of `mean a − mean b` against `shift` (0 for a plain
    /// comparison; a margin for a non-inferiority test): `t = (mean a − mean b − shift) /
    /// √(s_a²/n_a + s_b²/n_b)`, Welch–Satterthwaite degrees of freedom. NaN if either sample has
    /// fewer than two values or both have no spread.
    pub fn welch(a: &[f64], b: &[f64], shift: f64) -> Self {
        let (va, vb) = (
            sample_variance(a) / a.len() as f64,
            sample_variance(b) / b.len() as f64,
        );
        let se2 = va + vb;
        let t = (mean(a) - mean(b) - shift) / se2.sqrt();
        let df = se2 * se2 / (va * va / (a.len() as f64 - 1.0) + vb * vb / (b.len() as f64 - 1.0));
        Self { t, df }
    }

    /// The paired test of the mean of `a − b` against `shift`, over `(a, b)` pairs (the same
    /// seed in both): `t = (mean d − shift) / (s_d / √n)`, n − 1 degrees of freedom. Where a
    /// seed moves both members of its pair alike (a run that never takes off, whatever the
    /// approach), the pairing removes that variation, which Welch's test counts as noise. NaN
    /// with fewer than two pairs or differences without spread.
    pub fn paired(pairs: &[(f64, f64)], shift: f64) -> Self {
        let d: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
        let n = d.len() as f64;
        Self {
            t: (mean(&d) - shift) / (sample_variance(&d) / n).sqrt(),
            df: n - 1.0,
        }
    }

    /// One-sided p-value for the alternative `mean a − mean b > shift`.
    pub fn p_greater(&self) -> f64 {
        1.0 - student_t_cdf(self.t, self.df)
    }

    /// One-sided p-value for the alternative `mean a − mean b < shift`.
    pub fn p_less(&self) -> f64 {
        student_t_cdf(self.t, self.df)
    }

    /// Two-sided p-value.
    pub fn p_two_sided(&self) -> f64 {
        (2.0 * student_t_cdf(-self.t.abs(), self.df)).min(1.0)
    }
}

/// `P(T ≤ t)` for Student's t with `df` degrees of freedom (NaN for NaN inputs or df ≤ 0).
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    if t.is_nan() || df.is_nan() || df <= 0.0 {
        return f64::NAN;
    }
    if t.is_infinite() {
        return if t > 0.0 { 1.0 } else { 0.0 };
    }
    // P(|T| > |t|) = I_{df/(df+t²)}(df/2, 1/2).
    let tail = 0.5 * regularized_beta(df / (df + t * t), df / 2.0, 0.5);
    if t > 0.0 { 1.0 - tail } else { tail }
}

/// The `p` quantile of Student's t with `df` degrees of freedom, by bisection on the CDF (which
/// is monotone), to 1e-12 relative.
#[allow(clippy::float_cmp)] // the median exactly: the symmetric point needs no search
pub fn student_t_quantile(p: f64, df: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) || df.is_nan() || df <= 0.0 {
        return f64::NAN;
    }
    if p == 0.5 {
        return 0.0;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, df);
    }
    let mut hi = 1.0;
    while student_t_cdf(hi, df) < p {
        hi *= 2.0;
        if hi > 1e300 {
            return f64::INFINITY;
        }
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// `ln Γ(x)` for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-13).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + G + 0.5;
    let sum = C
        .iter()
        .enumerate()
        .skip(1)
        .fold(C[0], |acc, (i, c)| acc + c / (x + i as f64));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularized incomplete beta function `I_x(a, b)` for x in [0, 1] and a, b > 0.
#[allow(clippy::float_cmp)] // the two ends exactly, where the continued fraction is not needed
pub fn regularized_beta(x: f64, a: f64, b: f64) -> f64 {
    if !(0.0..=1.0).contains(&x) || a <= 0.0 || b <= 0.0 {
        return f64::NAN;
    }
    if x == 0.0 || x == 1.0 {
        return x;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    // The continued fraction converges fast for x < (a + 1)/(a + b + 2); use the symmetry
    // I_x(a, b) = 1 − I_{1−x}(b, a) on the other side.
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(x, a, b) / a
    } else {
        1.0 - front * beta_fraction(1.0 - x, b, a) / b
    }
}

/// The continued fraction of the incomplete beta function, by the modified Lentz method.
fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-15;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let mut c = 1.0;
    let mut d = 1.0 / guard(1.0 - (a + b) * x / (a + 1.0));
    let mut h = d;
    for m in 1..1000 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        // The even step, then the odd one.
        let even = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
        d = 1.0 / guard(1.0 + even * d);
        c = guard(1.0 + even / c);
        h *= d * c;
        let odd = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
        d = 1.0 / guard(1.0 + odd * d);
        c = guard(1.0 + odd / c);
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // tests compare exact values on purpose
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1.0)
    }

    // Reference values from scipy 1.17.1 (scipy.stats.t.ppf / .cdf, scipy.stats.ttest_ind with
    // equal_var=False), computed outside this code base.
    #[test]
    fn student_t_quantiles_match_scipy() {
        for (p, df, want) in [
            (0.975, 1.0, 12.706_204_736_174_694),
            (0.975, 2.0, 4.302_652_729_749_462),
            (0.975, 4.0, 2.776_445_105_197_793_4),
            (0.975, 3.7, 2.867_520_707_191_189_5),
            (0.95, 10.0, 1.812_461_122_811_675_6),
            (0.975, 1000.0, 1.962_339_080_826_408_3),
        ] {
            let got = student_t_quantile(p, df);
            assert!(close(got, want, 1e-9), "t({p}, {df}) = {got}, want {want}");
        }
        assert!(close(
            student_t_quantile(0.025, 2.0),
            -4.302_652_729_749_462,
            1e-9
        ));
    }

    #[test]
    fn student_t_cdf_matches_scipy() {
        for (t, df, want) in [
            (2.0, 2.0, 0.908_248_290_463_863),
            (-1.5, 3.0, 0.115_291_932_622_411_47),
            (0.3, 1.0, 0.592_773_579_077_742_3),
            (
                31.960_857_741_690_45,
                2.145_283_207_235_134_6,
                0.999_674_115_265_141_7,
            ),
        ] {
            let got = student_t_cdf(t, df);
            assert!(
                close(got, want, 1e-9),
                "cdf({t}, {df}) = {got}, want {want}"
            );
        }
    }

    /// Runs of three seeds where the seed decides most (one never takes off) and the approach
    /// adds a point: the paired test sees the point, Welch's test does not; mismatched pairs
    /// (the negative control) lose it again. With 2 degrees of freedom the CDF is closed-form:
    /// `P(T > t) = 1/2 − t / (2 √(2 + t²))`.
    #[test]
    fn the_paired_test_removes_what_the_seed_moves() {
        let (a, b) = ([1.0, 80.1, 79.9], [0.0, 79.0, 79.0]);
        let pairs: Vec<(f64, f64)> = a.into_iter().zip(b).collect();
        let paired = TTest::paired(&pairs, 0.0);
        let t = 1.0 / (0.1 / 3f64.sqrt());
        assert!(close(paired.t, t, 1e-9), "{paired:?}");
        assert_eq!(paired.df, 2.0);
        let p = 0.5 - t / (2.0 * (2.0 + t * t).sqrt());
        assert!(close(paired.p_greater(), p, 1e-8), "{paired:?}");
        assert!(paired.p_greater() < 0.01);
        assert!(TTest::welch(&a, &b, 0.0).p_greater() > 0.4);
        let mismatched = [(a[0], b[1]), (a[1], b[2]), (a[2], b[0])];
        assert!(TTest::paired(&mismatched, 0.0).p_greater() > 0.3);
        assert!(
            TTest::paired(&pairs[..1], 0.0).t.is_nan(),
            "one pair tests nothing"
        );
    }

    #[test]
    fn welch_matches_scipy() {
        let a = [79.16, 79.01, 78.2];
        let b = [28.16, 30.5, 25.1];
        let w = TTest::welch(&a, &b, 0.0);
        assert!(close(w.t, 31.960_857_741_690_45, 1e-10), "{w:?}");
        assert!(close(w.df, 2.145_283_207_235_134_6, 1e-10), "{w:?}");
        assert!(
            close(w.p_two_sided(), 0.000_651_769_469_716_546_1, 1e-6),
            "{w:?}"
        );
        // A difference within the noise (scipy's one-sided p for "less": 0.243328241183).
        let w = TTest::welch(&[1.0, 2.0, 3.0], &[1.5, 3.5, 2.9], 0.0);
        assert!(close(w.t, -0.765_531_815_824_111_2, 1e-9), "{w:?}");
        assert!(close(w.df, 3.997_303_219_281_982, 1e-9), "{w:?}");
        assert!(
            close(w.p_two_sided(), 0.486_656_482_366_577_05, 1e-8),
            "{w:?}"
        );
        assert!(close(w.p_less(), 0.243_328_241_183_288_52, 1e-8), "{w:?}");
        assert!(close(w.p_less() + w.p_greater(), 1.0, 1e-12));
        assert!(w.p_less() < w.p_greater());
    }

    #[test]
    fn a_shift_is_a_margin() {
        // mean a − mean b = 1 exactly: against a shift of 1 the statistic is 0.
        let w = TTest::welch(&[2.0, 3.0, 4.0], &[1.0, 2.0, 3.0], 1.0);
        assert!(
            w.t.abs() < 1e-12 && close(w.p_greater(), 0.5, 1e-12),
            "{w:?}"
        );
    }

    #[test]
    fn intervals() {
        // mean 2, s = 1, n = 3: half width t_{0.975,2} / √3.
        let i = Interval::of(&[1.0, 2.0, 3.0], 0.95);
        assert!(close(i.mean, 2.0, 1e-12));
        assert!(
            close(i.half_width, 4.302_652_729_749_462 / 3f64.sqrt(), 1e-9),
            "{i:?}"
        );
        assert!(Interval::of(&[5.0], 0.95).half_width.is_nan());
    }

    #[test]
    fn gamma_and_beta_at_known_points() {
        assert!(close(ln_gamma(1.0), 0.0, 1e-13));
        assert!(close(ln_gamma(5.0), 24f64.ln(), 1e-13));
        assert!(close(
            ln_gamma(0.5),
            std::f64::consts::PI.sqrt().ln(),
            1e-13
        ));
        // I_x(1, 1) = x; I_x(a, 1) = x^a.
        assert!(close(regularized_beta(0.3, 1.0, 1.0), 0.3, 1e-12));
        assert!(close(
            regularized_beta(0.7, 2.5, 1.0),
            0.7f64.powf(2.5),
            1e-12
        ));
    }
}
