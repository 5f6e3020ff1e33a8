//! The paper's four claims about its approaches, tested over seeds (pure: the figures in, the
//! verdicts out).
//!
//! 1. approach-a's coverage is above the baseline's;
//! 2. approach-b has fewer activations than approach-a at competitive coverage;
//! 3. approach-c has the fewest activations and loses coverage;
//! 4. approach-a-node converges to a lower return than approach-a, with more activations late in
//!    training.
//!
//! Each part is a one-sided Welch t-test over the seeds in the paper's direction. A claim is
//! *supported* when every part is significant at [`ALPHA`] (the claim's p-value is the largest of
//! its parts', an intersection–union test), *contradicted* when some part is significant the
//! other way, and otherwise *not established*. "Competitive coverage" is a non-inferiority test:
//! B's coverage above A's minus [`COMPETITIVE_MARGIN`] points.
//!
//! Beside each Welch test, the paired t-test over the seeds both approaches ran: a grid seed sets
//! the network's initialisation and the episodes alike for every approach, and where that decides
//! more than the approach (whether a run takes off at all), pairing removes it.
//! It is reported, not used for the verdict: a test picked after the data are seen would not keep
//! its α.

use swarmbridge_dashboard::stats::{Interval, TTest};

/// Significance level of every test.
pub const ALPHA: f64 = 0.05;

/// Coverage points approach-b may lose to approach-a and still be "competitive": the paper's B is
/// 5.12 points below its A (45.02 against 50.14 %).
pub const COMPETITIVE_MARGIN: f64 = 5.12;

/// The share of training, at its end, whose episodes measure where a run "converges" (claim 4).
pub const LATE_FRACTION: f64 = 0.2;

/// What one approach measured, one value per seed (in the same order in every field).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Samples {
    /// The grid seed of each value.
    pub seeds: Vec<u64>,
    /// Evaluation coverage, %, mean over the evaluation episodes.
    pub coverage: Vec<f64>,
    /// Evaluation filter activations (interventions) per episode.
    pub activations: Vec<f64>,
    /// Evaluation mean return.
    pub ret: Vec<f64>,
    /// Training: mean return of the policy's own episodes over the last [`LATE_FRACTION`].
    pub late_return: Vec<f64>,
    /// Training: mean activations per episode over the same episodes.
    pub late_activations: Vec<f64>,
}

/// Something per approach, for the five of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Approaches<T> {
    /// No filter in training.
    pub baseline: T,
    /// The filter, S_ij on the edges.
    pub a: T,
    /// A with the trigger penalty.
    pub b: T,
    /// B with truncation on a trigger.
    pub c: T,
    /// A with S as a node feature.
    pub a_node: T,
}

impl<T> Approaches<T> {
    /// The five in the paper's order, with their names.
    pub fn named(&self) -> [(&'static str, &T); 5] {
        [
            ("baseline", &self.baseline),
            ("approach-a", &self.a),
            ("approach-b", &self.b),
            ("approach-c", &self.c),
            ("approach-a-node", &self.a_node),
        ]
    }
}

/// The paper's evaluation figures (DESIGN §7): coverage % and activations per episode, mean ±
/// std over its evaluation episodes; approach-a-node has none (only its curves' claim).
pub const PAPER: Approaches<Option<PaperRow>> = Approaches {
    baseline: Some(PaperRow {
        coverage: (37.63, 16.62),
        activations: (26.99, 12.31),
    }),
    a: Some(PaperRow {
        coverage: (50.14, 12.72),
        activations: (20.45, 7.49),
    }),
    b: Some(PaperRow {
        coverage: (45.02, 11.81),
        activations: (15.25, 7.82),
    }),
    c: Some(PaperRow {
        coverage: (10.86, 6.44),
        activations: (9.76, 5.72),
    }),
    a_node: None,
};

/// One row of the paper's table: (mean, std) over its evaluation episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Coverage, %.
    pub coverage: (f64, f64),
    /// Filter activations per episode.
    pub activations: (f64, f64),
}

/// A claim's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Every part significant in the paper's direction.
    Supported,
    /// Some part significant against it.
    Contradicted,
    /// Neither (or too few seeds to test).
    NotEstablished,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Supported => "supported",
            Self::Contradicted => "contradicted",
            Self::NotEstablished => "not established",
        })
    }
}

/// One one-sided test of a claim.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The alternative, in words ("approach-a coverage > baseline coverage").
    pub alternative: String,
    /// Mean difference of the two samples (first minus second).
    pub difference: f64,
    /// The test.
    pub welch: TTest,
    /// p-value of the alternative.
    pub p: f64,
    /// p-value of the opposite direction.
    pub p_opposite: f64,
    /// The paired test over the seeds both samples have, and how many they are.
    pub paired: (TTest, usize),
    /// Its p-value of the alternative.
    pub p_paired: f64,
}

/// One field of an approach's [`Samples`], with the seeds of its values.
#[derive(Clone, Copy)]
struct Seeded<'a> {
    seeds: &'a [u64],
    values: &'a [f64],
}

impl Samples {
    fn of<'a>(&'a self, values: &'a [f64]) -> Seeded<'a> {
        Seeded {
            seeds: &self.seeds,
            values,
        }
    }
}

/// A claim, tested.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// 1–4.
    pub number: u8,
    /// The claim, in words.
    pub statement: &'static str,
    /// What the paper reports for it.
    pub paper: &'static str,
    /// Its parts.
    pub parts: Vec<Part>,
    /// The verdict.
    pub verdict: Verdict,
    /// The claim's p-value: the largest of its parts' (NaN if a part could not be tested).
    pub p: f64,
}

/// Which way a part's alternative points.
#[derive(Clone, Copy)]
enum Side {
    Greater,
    Less,
}

fn part(alternative: String, a: Seeded<'_>, b: Seeded<'_>, shift: f64, side: Side) -> Part {
    let welch = TTest::welch(a.values, b.values, shift);
    let pairs: Vec<(f64, f64)> = a
        .seeds
        .iter()
        .zip(a.values)
        .filter_map(|(seed, &x)| {
            let j = b.seeds.iter().position(|s| s == seed)?;
            Some((x, *b.values.get(j)?))
        })
        .collect();
    let paired = TTest::paired(&pairs, shift);
    let one_sided = |t: &TTest| match side {
        Side::Greater => (t.p_greater(), t.p_less()),
        Side::Less => (t.p_less(), t.p_greater()),
    };
    let (p, p_opposite) = one_sided(&welch);
    Part {
        alternative,
        difference: Interval::of(a.values, 0.95).mean - Interval::of(b.values, 0.95).mean,
        welch,
        p,
        p_opposite,
        paired: (paired, pairs.len()),
        p_paired: one_sided(&paired).0,
    }
}

fn claim(number: u8, statement: &'static str, paper: &'static str, parts: Vec<Part>) -> Claim {
    let p = parts.iter().map(|p| p.p).fold(0.0, f64::max);
    let untestable = parts.iter().any(|p| p.p.is_nan());
    let verdict = if untestable {
        Verdict::NotEstablished
    } else if parts.iter().all(|p| p.p < ALPHA) {
        Verdict::Supported
    } else if parts.iter().any(|p| p.p_opposite < ALPHA) {
        Verdict::Contradicted
    } else {
        Verdict::NotEstablished
    };
    Claim {
        number,
        statement,
        paper,
        parts,
        verdict,
        p: if untestable { f64::NAN } else { p },
    }
}

/// The four claims on the five approaches' samples.
pub fn claims(s: &Approaches<Samples>) -> Vec<Claim> {
    use Side::{Greater, Less};
    let (base, a, b, c, node) = (&s.baseline, &s.a, &s.b, &s.c, &s.a_node);
    let fewest: Vec<Part> = [
        ("baseline", base),
        ("approach-a", a),
        ("approach-b", b),
        ("approach-a-node", node),
    ]
    .into_iter()
    .map(|(name, other)| {
        part(
            format!("approach-c activations < {name} activations"),
            c.of(&c.activations),
            other.of(&other.activations),
            0.0,
            Less,
        )
    })
    .collect();
    vec![
        claim(
            1,
            "approach-a's coverage is above the baseline's",
            "50.14 against 37.63 %",
            vec![part(
                "approach-a coverage > baseline coverage".into(),
                a.of(&a.coverage),
                base.of(&base.coverage),
                0.0,
                Greater,
            )],
        ),
        claim(
            2,
            "approach-b has fewer activations than approach-a at competitive coverage",
            "15.25 against 20.45 activations, 45.02 against 50.14 %",
            vec![
                part(
                    "approach-b activations < approach-a activations".into(),
                    b.of(&b.activations),
                    a.of(&a.activations),
                    0.0,
                    Less,
                ),
                part(
                    format!(
                        "approach-b coverage > approach-a coverage − {COMPETITIVE_MARGIN} points"
                    ),
                    b.of(&b.coverage),
                    a.of(&a.coverage),
                    -COMPETITIVE_MARGIN,
                    Greater,
                ),
            ],
        ),
        claim(
            3,
            "approach-c has the fewest activations and loses coverage",
            "9.76 activations (the fewest), 10.86 % coverage",
            fewest
                .into_iter()
                .chain([part(
                    "approach-c coverage < approach-a coverage".into(),
                    c.of(&c.coverage),
                    a.of(&a.coverage),
                    0.0,
                    Less,
                )])
                .collect(),
        ),
        claim(
            4,
            "approach-a-node converges to a lower return than approach-a, with more activations \
             late in training",
            "Fig. 2: a lower return curve and more activations late in training",
            vec![
                part(
                    "approach-a-node late training return < approach-a's".into(),
                    node.of(&node.late_return),
                    a.of(&a.late_return),
                    0.0,
                    Less,
                ),
                part(
                    "approach-a-node late training activations > approach-a's".into(),
                    node.of(&node.late_activations),
                    a.of(&a.late_activations),
                    0.0,
                    Greater,
                ),
            ],
        ),
    ]
}

/// The mean over the episodes in the last [`LATE_FRACTION`] of `env_steps`, of `(step, value)`
/// points (NaN if none).
pub fn late_mean(points: &[(f64, f64)], env_steps: u64) -> f64 {
    let from = env_steps as f64 * (1.0 - LATE_FRACTION);
    let late: Vec<f64> = points
        .iter()
        .filter(|(x, _)| *x >= from)
        .map(|&(_, y)| y)
        .collect();
    Interval::of(&late, 0.95).mean
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // tests compare exact values on purpose
mod tests {
    use super::*;

    /// Samples near the given means, with a small spread over three seeds.
    fn samples(coverage: f64, activations: f64, late_return: f64, late_act: f64) -> Samples {
        let spread = |m: f64| vec![m - 1.0, m, m + 1.2];
        Samples {
            seeds: vec![1, 2, 3],
            coverage: spread(coverage),
            activations: spread(activations),
            ret: spread(coverage * 100.0),
            late_return: spread(late_return),
            late_activations: spread(late_act),
        }
    }

    /// The paper's picture.
    fn papers() -> Approaches<Samples> {
        Approaches {
            baseline: samples(37.6, 27.0, 3000.0, 0.0),
            a: samples(50.1, 20.5, 4000.0, 30.0),
            b: samples(49.0, 15.3, 3900.0, 20.0),
            c: samples(10.9, 9.8, 500.0, 1.0),
            a_node: samples(48.0, 25.0, 3500.0, 40.0),
        }
    }

    #[test]
    fn the_papers_picture_supports_every_claim() {
        let claims = claims(&papers());
        assert_eq!(claims.len(), 4);
        for c in &claims {
            assert_eq!(c.verdict, Verdict::Supported, "{c:#?}");
            assert!(c.p < ALPHA);
        }
    }

    #[test]
    fn the_opposite_contradicts_and_noise_does_not_establish() {
        let mut s = papers();
        // Claim 1 the other way round.
        std::mem::swap(&mut s.a.coverage, &mut s.baseline.coverage);
        // B as many activations as A: claim 2 not established, not contradicted.
        s.b.activations = s.a.activations.clone();
        // C keeps A's coverage: its coverage part fails.
        s.c.coverage = s.a.coverage.clone();
        // A-node's late return above A's.
        s.a_node.late_return = vec![4100.0, 4200.0, 4300.0];
        let claims = claims(&s);
        assert_eq!(claims[0].verdict, Verdict::Contradicted, "{:#?}", claims[0]);
        assert_eq!(
            claims[1].verdict,
            Verdict::NotEstablished,
            "{:#?}",
            claims[1]
        );
        assert!(claims[1].p > ALPHA);
        assert_ne!(claims[2].verdict, Verdict::Supported, "{:#?}", claims[2]);
        assert_eq!(claims[3].verdict, Verdict::Contradicted, "{:#?}", claims[3]);
    }

    /// Where the seed decides (seed 1 never takes off for either) and A adds about a point on the
    /// others, Welch's test establishes nothing and the paired test sees the point; pairs are
    /// matched by seed, not by position (the negative control: the same values in another seed
    /// order lose it), and a seed only one approach ran is left out.
    #[test]
    fn the_paired_test_matches_seeds() {
        let mut s = papers();
        s.a.coverage = vec![1.0, 80.1, 79.9];
        s.baseline.coverage = vec![0.0, 79.0, 79.0];
        let part = &claims(&s)[0].parts[0];
        assert_eq!(claims(&s)[0].verdict, Verdict::NotEstablished, "{part:#?}");
        assert!(part.p > 0.4 && part.p_paired < 0.01, "{part:#?}");
        assert_eq!(part.paired.1, 3);

        s.baseline.seeds = vec![2, 3, 1];
        s.baseline.coverage = vec![79.0, 79.0, 0.0];
        assert!((claims(&s)[0].parts[0].p_paired - part.p_paired).abs() < 1e-12);
        s.baseline.coverage = vec![0.0, 79.0, 79.0];
        assert!(claims(&s)[0].parts[0].p_paired > 0.3, "mismatched seeds");

        s.baseline.seeds = vec![2, 3, 4];
        s.baseline.coverage = vec![79.0, 79.0, 50.0];
        assert_eq!(claims(&s)[0].parts[0].paired.1, 2, "seeds 2 and 3 only");
    }

    #[test]
    fn a_coverage_loss_within_the_margin_is_competitive() {
        let mut s = papers();
        // B 3 points below A: within the margin of 5.12.
        s.b.coverage = s.a.coverage.iter().map(|c| c - 3.0).collect();
        assert_eq!(claims(&s)[1].verdict, Verdict::Supported);
        // 12 points below: beyond it, significantly.
        s.b.coverage = s.a.coverage.iter().map(|c| c - 12.0).collect();
        assert_eq!(claims(&s)[1].verdict, Verdict::Contradicted);
    }

    #[test]
    fn one_seed_establishes_nothing() {
        let mut s = papers();
        s.c = Samples {
            seeds: vec![1],
            coverage: vec![10.0],
            activations: vec![1.0],
            ret: vec![1.0],
            late_return: vec![1.0],
            late_activations: vec![1.0],
        };
        let c3 = &claims(&s)[2];
        assert_eq!(c3.verdict, Verdict::NotEstablished);
        assert!(c3.p.is_nan());
    }

    #[test]
    fn late_means_take_the_last_fifth() {
        let points = [(10.0, 100.0), (79.0, 100.0), (80.0, 1.0), (95.0, 3.0)];
        assert!((late_mean(&points, 100) - 2.0).abs() < 1e-12);
        assert!(late_mean(&[], 100).is_nan());
    }
}
