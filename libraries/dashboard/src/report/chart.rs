//! Learning curves as standalone SVG 1.1 documents, readable in any browser and embeddable in
//! Markdown, with no plotting crate.

use std::fmt::{self, Write as _};

use super::ticks::{Axis, nice_axis, tick_label};
use super::{Banded, Series};

const WIDTH: f64 = 720.0;
const PLOT_LEFT: f64 = 80.0;
const PLOT_RIGHT: f64 = WIDTH - 24.0;
const PLOT_TOP: f64 = 44.0;
const PLOT_BOTTOM: f64 = PLOT_TOP + 300.0;
/// The legend goes below the plot, one row per series, so long labels never cover a curve.
const LEGEND_TOP: f64 = PLOT_BOTTOM + 66.0;
const LEGEND_ROW: f64 = 20.0;

/// Okabe–Ito colours (without yellow, too faint on white): told apart with the common forms of
/// colour blindness. Cycled when there are more series.
const PALETTE: [&str; 7] = [
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#000000",
];

/// A line chart of `series` as a standalone SVG document: round 1-2-5 ticks with grid lines,
/// one coloured line per series (a dot for a single point) and a legend. Non-finite points are
/// left out; with no points at all the chart still has axes and says so.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    let series: Vec<&Series> = series.iter().collect();
    chart(title, x_label, y_label, &series, &[])
}

/// A line chart of each [`Banded`]'s series over its band (a translucent area of its colour
/// between the band's low and high values), as [`line_chart`] draws lines: for a mean over seeds
/// with its confidence interval.
pub fn banded_chart(title: &str, x_label: &str, y_label: &str, curves: &[Banded]) -> String {
    let series: Vec<&Series> = curves.iter().map(|c| &c.series).collect();
    let bands: Vec<&[(f64, f64, f64)]> = curves.iter().map(|c| c.band.as_slice()).collect();
    chart(title, x_label, y_label, &series, &bands)
}

fn chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[&Series],
    bands: &[&[(f64, f64, f64)]],
) -> String {
    let finite = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
    let curves: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| s.points.iter().copied().filter(finite).collect())
        .collect();
    let bands: Vec<Vec<(f64, f64, f64)>> = bands
        .iter()
        .map(|b| {
            b.iter()
                .copied()
                .filter(|&(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite())
                .collect()
        })
        .collect();
    let all = || curves.iter().flatten().copied();
    let band_ends = || {
        bands
            .iter()
            .flatten()
            .flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)])
    };
    let (x_min, x_max) = extent(all().chain(band_ends()).map(|p| p.0));
    let (y_min, y_max) = extent(all().chain(band_ends()).map(|p| p.1));
    let frame = Frame {
        x: nice_axis(x_min, x_max, 6),
        y: nice_axis(y_min, y_max, 5),
    };
    let height = LEGEND_TOP + LEGEND_ROW * series.len() as f64;

    let mut svg = Svg(String::new());
    svg.put(format_args!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{WIDTH}\" \
         height=\"{height}\" viewBox=\"0 0 {WIDTH} {height}\" font-family=\"sans-serif\" \
         font-size=\"12\">\n\
         <title>{}</title>\n\
         <rect x=\"0\" y=\"0\" width=\"{WIDTH}\" height=\"{height}\" fill=\"#ffffff\"/>\n",
        Escaped(title)
    ));
    svg.text(
        WIDTH / 2.0,
        26.0,
        "middle",
        "font-size=\"16\" font-weight=\"bold\"",
        title,
    );
    frame.draw_axes(&mut svg);
    let x_mid = (PLOT_LEFT + PLOT_RIGHT) / 2.0;
    let y_mid = (PLOT_TOP + PLOT_BOTTOM) / 2.0;
    svg.text(x_mid, PLOT_BOTTOM + 40.0, "middle", "", x_label);
    svg.text(
        20.0,
        y_mid,
        "middle",
        &format!("transform=\"rotate(-90 20 {y_mid})\""),
        y_label,
    );
    if curves.iter().all(Vec::is_empty) {
        svg.text(x_mid, y_mid, "middle", "fill=\"#888888\"", "no data");
    }
    for (i, band) in bands.iter().enumerate() {
        frame.draw_band(&mut svg, band, PALETTE[i % PALETTE.len()]);
    }
    for (i, (s, curve)) in series.iter().zip(&curves).enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        frame.draw_curve(&mut svg, curve, colour);
        let y = LEGEND_TOP + LEGEND_ROW * i as f64;
        svg.put(format_args!(
            "<line x1=\"{PLOT_LEFT}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{colour}\" \
             stroke-width=\"3\"/>\n",
            y - 4.0,
            PLOT_LEFT + 24.0,
            y - 4.0
        ));
        svg.text(PLOT_LEFT + 32.0, y, "start", "", &s.label);
    }
    svg.put(format_args!("</svg>\n"));
    svg.0
}

/// Smallest and largest value, or NaNs (which [`nice_axis`] turns into a default) for none.
fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::NAN, f64::NAN), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

/// The two axes and the mapping from data to pixels.
struct Frame {
    x: Axis,
    y: Axis,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        PLOT_LEFT + (x - self.x.lo) / (self.x.hi - self.x.lo) * (PLOT_RIGHT - PLOT_LEFT)
    }

    fn py(&self, y: f64) -> f64 {
        PLOT_BOTTOM - (y - self.y.lo) / (self.y.hi - self.y.lo) * (PLOT_BOTTOM - PLOT_TOP)
    }

    fn draw_axes(&self, svg: &mut Svg) {
        svg.put(format_args!("<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n"));
        for &t in &self.x.ticks {
            let x = self.px(t);
            svg.put(format_args!(
                "<line x1=\"{x:.1}\" y1=\"{PLOT_TOP}\" x2=\"{x:.1}\" y2=\"{PLOT_BOTTOM}\"/>\n"
            ));
        }
        for &t in &self.y.ticks {
            let y = self.py(t);
            svg.put(format_args!(
                "<line x1=\"{PLOT_LEFT}\" y1=\"{y:.1}\" x2=\"{PLOT_RIGHT}\" y2=\"{y:.1}\"/>\n"
            ));
        }
        svg.put(format_args!("</g>\n"));
        svg.put(format_args!(
            "<rect x=\"{PLOT_LEFT}\" y=\"{PLOT_TOP}\" width=\"{}\" height=\"{}\" fill=\"none\" \
             stroke=\"#333333\"/>\n",
            PLOT_RIGHT - PLOT_LEFT,
            PLOT_BOTTOM - PLOT_TOP
        ));
        for &t in &self.x.ticks {
            let label = tick_label(t, self.x.step);
            svg.text(self.px(t), PLOT_BOTTOM + 18.0, "middle", "", &label);
        }
        for &t in &self.y.ticks {
            let label = tick_label(t, self.y.step);
            svg.text(PLOT_LEFT - 8.0, self.py(t) + 4.0, "end", "", &label);
        }
    }

    /// The area between a band's low and high values: along the lows, back along the highs.
    fn draw_band(&self, svg: &mut Svg, band: &[(f64, f64, f64)], colour: &str) {
        if band.len() < 2 {
            return;
        }
        svg.put(format_args!(
            "<polygon fill=\"{colour}\" fill-opacity=\"0.2\" stroke=\"none\" points=\""
        ));
        let lows = band.iter().map(|&(x, lo, _)| (x, lo));
        let highs = band.iter().rev().map(|&(x, _, hi)| (x, hi));
        for (i, (x, y)) in lows.chain(highs).enumerate() {
            let sep = if i == 0 { "" } else { " " };
            svg.put(format_args!("{sep}{:.1},{:.1}", self.px(x), self.py(y)));
        }
        svg.put(format_args!("\"/>\n"));
    }

    fn draw_curve(&self, svg: &mut Svg, curve: &[(f64, f64)], colour: &str) {
        match curve {
            [] => {}
            [(x, y)] => svg.put(format_args!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{colour}\"/>\n",
                self.px(*x),
                self.py(*y)
            )),
            _ => {
                svg.put(format_args!(
                    "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" \
                     stroke-linejoin=\"round\" points=\""
                ));
                for (i, &(x, y)) in curve.iter().enumerate() {
                    let sep = if i == 0 { "" } else { " " };
                    svg.put(format_args!("{sep}{:.1},{:.1}", self.px(x), self.py(y)));
                }
                svg.put(format_args!("\"/>\n"));
            }
        }
    }
}

/// The document being built.
struct Svg(String);

impl Svg {
    fn put(&mut self, args: fmt::Arguments<'_>) {
        // Writing into a String cannot fail.
        let _ = self.0.write_fmt(args);
    }

    /// A `<text>` element; `attrs` are extra attributes, already valid XML.
    fn text(&mut self, x: f64, y: f64, anchor: &str, attrs: &str, content: &str) {
        let sep = if attrs.is_empty() { "" } else { " " };
        self.put(format_args!(
            "<text x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"{anchor}\"{sep}{attrs}>{}</text>\n",
            Escaped(content)
        ));
    }
}

/// Text as XML character data or attribute value: labels come from experiment names.
struct Escaped<'a>(&'a str);

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in self.0.chars() {
            match c {
                '&' => f.write_str("&amp;")?,
                '<' => f.write_str("&lt;")?,
                '>' => f.write_str("&gt;")?,
                '"' => f.write_str("&quot;")?,
                '\'' => f.write_str("&apos;")?,
                // XML 1.0 forbids most control characters even as references.
                c if c.is_control() && !matches!(c, '\t' | '\n' | '\r') => f.write_str(" ")?,
                c => f.write_char(c)?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // tests compare exact values on purpose
mod tests {
    use super::*;

    /// Checks that every tag is closed in order (a stand-in for an XML parser).
    fn assert_well_formed(svg: &str) {
        assert!(svg.starts_with("<?xml"), "{svg}");
        let mut stack: Vec<&str> = Vec::new();
        let mut rest = svg;
        while let Some(open) = rest.find('<') {
            let close = rest[open..].find('>').expect("unclosed tag") + open;
            let tag = &rest[open + 1..close];
            assert!(!tag.contains('<'), "'<' inside a tag: {tag}");
            if tag.starts_with('?') || tag.starts_with('!') {
            } else if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop(), Some(name), "mismatched </{name}>");
            } else if !tag.ends_with('/') {
                let name = tag.split_whitespace().next().expect("tag name");
                stack.push(name);
            }
            let text = &rest[..open];
            assert!(!text.contains('>'), "stray '>' in text: {text}");
            for (i, _) in text.match_indices('&') {
                let entity = &text[i..];
                assert!(
                    ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                        .iter()
                        .any(|e| entity.starts_with(e)),
                    "bare '&' in text: {text}"
                );
            }
            rest = &rest[close + 1..];
        }
        assert!(stack.is_empty(), "unclosed: {stack:?}");
        assert_eq!(rest.trim(), "");
    }

    fn noisy_series(label: &str, n: usize, offset: f64) -> Series {
        Series {
            label: label.to_owned(),
            points: (0..n)
                .map(|i| (i as f64 * 1000.0, offset + (i as f64 * 0.7).sin() * 5.0))
                .collect(),
        }
    }

    #[test]
    fn a_chart_is_well_formed_and_labelled() {
        let series = [
            noisy_series("filter on", 1000, 50.0),
            noisy_series("filter off & <random>", 500, 20.0),
        ];
        let svg = line_chart("Coverage", "environment steps", "coverage (%)", &series);
        assert_well_formed(&svg);
        for text in [
            "Coverage",
            "environment steps",
            "coverage (%)",
            "filter on",
            "filter off &amp; &lt;random&gt;",
        ] {
            assert!(svg.contains(text), "missing {text}");
        }
        assert!(svg.contains(">200k<") && svg.contains(">1M<"), "{svg}");
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.contains(PALETTE[0]) && svg.contains(PALETTE[1]));
    }

    #[test]
    fn empty_single_point_and_constant_series() {
        let cases = [
            vec![],
            vec![Series {
                label: "empty".into(),
                points: vec![],
            }],
            vec![Series {
                label: "one".into(),
                points: vec![(5.0, 3.0)],
            }],
            vec![Series {
                label: "flat".into(),
                points: vec![(0.0, 0.0), (10.0, 0.0)],
            }],
            vec![Series {
                label: "holes".into(),
                points: vec![
                    (f64::NAN, 1.0),
                    (1.0, f64::INFINITY),
                    (2.0, 2.0),
                    (3.0, f64::NAN),
                ],
            }],
        ];
        for series in cases {
            let svg = line_chart("t", "x", "y", &series);
            assert_well_formed(&svg);
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
            for s in &series {
                assert!(svg.contains(&s.label), "missing {}", s.label);
            }
        }
        let svg = line_chart("t", "x", "y", &[]);
        assert!(svg.contains(">no data<"));
        let one = line_chart(
            "t",
            "x",
            "y",
            &[Series {
                label: "one".into(),
                points: vec![(5.0, 3.0)],
            }],
        );
        assert_eq!(one.matches("<circle").count(), 1);
    }

    #[test]
    fn many_series_cycle_the_palette() {
        let series: Vec<Series> = (0..9)
            .map(|i| noisy_series(&format!("s{i}"), 10, i as f64))
            .collect();
        let svg = line_chart("t", "x", "y", &series);
        assert_well_formed(&svg);
        assert_eq!(svg.matches("<polyline").count(), 9);
        assert!(svg.contains(&format!("height=\"{}\"", LEGEND_TOP + LEGEND_ROW * 9.0)));
    }

    #[test]
    fn bands_are_drawn_under_their_lines_and_widen_the_axes() {
        let curve = |label: &str, y: f64| Banded {
            series: Series {
                label: label.to_owned(),
                points: vec![(0.0, y), (10.0, y), (20.0, y)],
            },
            band: vec![
                (0.0, y - 1.0, y + 1.0),
                (10.0, y - 2.0, 90.0),
                (20.0, y - 1.0, y + 1.0),
            ],
        };
        let svg = banded_chart("t", "x", "y", &[curve("a", 10.0), curve("b", 20.0)]);
        assert_well_formed(&svg);
        assert_eq!(svg.matches("<polygon").count(), 2);
        assert_eq!(svg.matches("<polyline").count(), 2);
        // Each band is drawn before any line, so no band covers a line.
        assert!(svg.rfind("<polygon").unwrap() < svg.find("<polyline").unwrap());
        // The band's top (90) is inside the y axis, whose ticks reach it.
        assert!(svg.contains(">100<") || svg.contains(">90<"), "{svg}");
        // A line chart has no band.
        assert_eq!(
            line_chart("t", "x", "y", &[curve("a", 1.0).series])
                .matches("<polygon")
                .count(),
            0
        );
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(
            Escaped("a<b>&\"c'\u{1}").to_string(),
            "a&lt;b&gt;&amp;&quot;c&apos; "
        );
    }
}
