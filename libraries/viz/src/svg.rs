//! A row of top-down frames of one episode as SVG, to scale: one metre is the same length along
//! both axes and in every panel, and every panel shows the same extent (the arena and everything
//! drawn in any panel), so that panels compare at a glance.
//!
//! Each panel shows the arena, the radio edges, the T1–T2 path when one exists, every UAV's
//! position (a disc of its body radius), setpoint, target point and inflated set (red while the
//! filter blocks it), the targets and their waypoints, and the trail since the previous panel.

use std::fmt::Write as _;

use nalgebra::Vector2;

use crate::scene::View;
use crate::strip::Panel;
use crate::style;

/// The longer side of a panel's drawing, px.
const PANEL_PX: f64 = 320.0;
const MARGIN: f64 = 16.0;
const GAP: f64 = 16.0;
const TITLE_H: f64 = 30.0;
const CAPTION_H: f64 = 20.0;
const LEGEND_H: f64 = 64.0;
/// Free space around what is drawn, m.
const PAD_M: f64 = 1.0;
/// Length of the scale bar, m.
const SCALE_BAR_M: f64 = 5.0;

/// The extent every panel shows, m: `(min, max)` corners.
fn extent(view: &View, panels: &[Panel]) -> (Vector2<f64>, Vector2<f64>) {
    let mut lo = Vector2::new(0.0, 0.0);
    let mut hi = Vector2::new(view.side_m, view.side_m);
    let mut take = |p: &Vector2<f64>| {
        lo = lo.inf(p);
        hi = hi.sup(p);
    };
    for panel in panels {
        let s = &panel.snapshot;
        for uav in &s.uavs {
            uav.outline.iter().for_each(&mut take);
            take(&uav.position);
            take(&uav.target_point);
        }
        s.targets.iter().chain(&s.waypoints).for_each(&mut take);
        panel.trails.iter().flatten().for_each(&mut take);
    }
    let pad = Vector2::repeat(PAD_M);
    (lo - pad, hi + pad)
}

/// Metres to the pixels of one panel (y up on paper).
#[derive(Debug, Clone, Copy)]
struct Map {
    left: f64,
    top: f64,
    lo: Vector2<f64>,
    hi: Vector2<f64>,
    px_per_m: f64,
}

impl Map {
    fn x(&self, p: Vector2<f64>) -> f64 {
        self.left + (p.x - self.lo.x) * self.px_per_m
    }
    fn y(&self, p: Vector2<f64>) -> f64 {
        self.top + (self.hi.y - p.y) * self.px_per_m
    }
    fn xy(&self, p: Vector2<f64>) -> String {
        format!("{:.2},{:.2}", self.x(p), self.y(p))
    }
    fn points(&self, ps: &[Vector2<f64>]) -> String {
        ps.iter().map(|&p| self.xy(p)).collect::<Vec<_>>().join(" ")
    }
}

/// Escapes text for an SVG element.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The title of a strip of one episode's panels: the experiment, arena, episode and seed.
pub fn title(view: &View, panels: &[Panel]) -> String {
    match panels.first() {
        Some(p) => format!(
            "{} · arena {} · episode {} (seed {})",
            view.experiment, p.snapshot.arena, p.snapshot.episode, p.snapshot.seed
        ),
        None => view.experiment.clone(),
    }
}

/// The strip of `panels` (of one episode), titled `title`.
pub fn strip(view: &View, title: &str, panels: &[Panel]) -> String {
    let (lo, hi) = extent(view, panels);
    let size = hi - lo;
    let px_per_m = PANEL_PX / size.x.max(size.y);
    let (w, h) = (size.x * px_per_m, size.y * px_per_m);
    let n = panels.len().max(1) as f64;
    let (_, legend_w) = legend_layout(&legend_items(view));
    let width = (2.0 * MARGIN + n * w + (n - 1.0) * GAP).max(2.0 * MARGIN + legend_w);
    let height = TITLE_H + CAPTION_H + h + LEGEND_H + MARGIN;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="Helvetica, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{MARGIN}" y="20" font-size="15" font-weight="bold">{}</text>"#,
        escape(title)
    );
    for (k, panel) in panels.iter().enumerate() {
        let map = Map {
            left: MARGIN + k as f64 * (w + GAP),
            top: TITLE_H + CAPTION_H,
            lo,
            hi,
            px_per_m,
        };
        draw_panel(&mut svg, view, &map, (w, h), panel, k == 0);
    }
    legend(&mut svg, view, TITLE_H + CAPTION_H + h + 14.0);
    svg.push_str("</svg>\n");
    svg
}

fn draw_panel(
    svg: &mut String,
    view: &View,
    map: &Map,
    (w, h): (f64, f64),
    panel: &Panel,
    first: bool,
) {
    let s = &panel.snapshot;
    let status = match s.end {
        Some(end) if end.bridged => "bridged",
        Some(_) => "no path",
        None => "",
    };
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}">step {} · t = {:.0} s · {status}</text>"#,
        map.left,
        map.top - 6.0,
        s.decision_step,
        s.t_s
    );
    let _ = writeln!(
        svg,
        r##"<rect x="{:.2}" y="{:.2}" width="{w:.2}" height="{h:.2}" fill="none" stroke="#dddddd"/>"##,
        map.left, map.top
    );
    let l = view.side_m;
    let corner = Vector2::new(0.0, l);
    let _ = writeln!(
        svg,
        r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#f5f5f5" stroke="{}"/>"##,
        map.x(corner),
        map.y(corner),
        l * map.px_per_m,
        l * map.px_per_m,
        style::hex(style::ARENA)
    );
    for &edge in &s.edges {
        let on_path = s.on_path(edge);
        let (rgb, width) = if on_path {
            (style::PATH, 3.0)
        } else {
            (style::RADIO, 1.0)
        };
        let stroke = format!(r#"stroke="{}" stroke-width="{width}""#, style::hex(rgb));
        segment(svg, map, s.entity(edge[0]), s.entity(edge[1]), &stroke);
    }
    let n = s.uavs.len();
    for (i, trail) in panel.trails.iter().enumerate() {
        let (rgb, dash) = if i < n {
            (style::uav(i), "")
        } else {
            (style::TARGET, r#" stroke-dasharray="1 2""#)
        };
        let _ = writeln!(
            svg,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.3" stroke-opacity="0.75"{dash}/>"#,
            map.points(trail),
            style::hex(rgb)
        );
    }
    let marker = 4.0;
    for k in 0..2 {
        let (at, to) = (s.targets[k], s.waypoints[k]);
        let target = style::hex(style::TARGET);
        let stroke = format!(r#"stroke="{target}" stroke-width="0.8" stroke-dasharray="4 3""#);
        segment(svg, map, at, to, &stroke);
        let _ = writeln!(
            svg,
            r#"<rect x="{:.2}" y="{:.2}" width="{:.1}" height="{:.1}" fill="white" stroke="{target}" stroke-width="1.2"/>"#,
            map.x(to) - marker,
            map.y(to) - marker,
            2.0 * marker,
            2.0 * marker
        );
    }
    for (i, uav) in s.uavs.iter().enumerate() {
        let rgb = style::hex(style::uav(i));
        let (stroke, width) = if uav.blocked {
            (style::hex(style::BLOCKED), 2.0)
        } else {
            (rgb.clone(), 1.0)
        };
        let _ = writeln!(
            svg,
            r#"<polygon points="{}" fill="{rgb}" fill-opacity="0.12" stroke="{stroke}" stroke-width="{width}"/>"#,
            map.points(&uav.outline)
        );
        let (sp, tp) = (uav.setpoint, uav.target_point);
        let stroke = format!(r#"stroke="{rgb}" stroke-width="0.8" stroke-dasharray="2 2""#);
        segment(svg, map, sp, tp, &stroke);
        cross(svg, map.x(sp), map.y(sp), 3.5, &rgb, true);
        cross(svg, map.x(tp), map.y(tp), 3.0, &rgb, false);
        let r = (view.body_radius_m * map.px_per_m).max(2.0);
        let p = uav.position;
        let _ = writeln!(
            svg,
            r#"<circle cx="{:.2}" cy="{:.2}" r="{r:.2}" fill="{rgb}" stroke="black" stroke-width="0.5"/>"#,
            map.x(p),
            map.y(p)
        );
        let _ = writeln!(
            svg,
            r#"<text x="{:.2}" y="{:.2}" font-size="10" fill="{rgb}">{i}</text>"#,
            map.x(p) + r + 1.5,
            map.y(p) - r - 1.0
        );
    }
    for k in 0..2 {
        let at = s.targets[k];
        let _ = writeln!(
            svg,
            r#"<rect x="{:.2}" y="{:.2}" width="{:.1}" height="{:.1}" fill="{}"/>"#,
            map.x(at) - marker,
            map.y(at) - marker,
            2.0 * marker,
            2.0 * marker,
            style::hex(style::TARGET)
        );
        let _ = writeln!(
            svg,
            r#"<text x="{:.2}" y="{:.2}" font-size="11" font-weight="bold">T{}</text>"#,
            map.x(at) + marker + 2.0,
            map.y(at) + marker + 6.0,
            k + 1
        );
    }
    if first {
        let x0 = map.left + 8.0;
        let y0 = map.top + h - 8.0;
        let len = SCALE_BAR_M * map.px_per_m;
        let _ = writeln!(
            svg,
            r#"<line x1="{x0:.2}" y1="{y0:.2}" x2="{:.2}" y2="{y0:.2}" stroke="black" stroke-width="2"/><text x="{x0:.2}" y="{:.2}" font-size="10">{SCALE_BAR_M} m</text>"#,
            x0 + len,
            y0 - 4.0
        );
    }
}

/// A line from `a` to `b` with these stroke attributes.
fn segment(svg: &mut String, map: &Map, a: Vector2<f64>, b: Vector2<f64>, stroke: &str) {
    let _ = writeln!(
        svg,
        r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" {stroke}/>"#,
        map.x(a),
        map.y(a),
        map.x(b),
        map.y(b)
    );
}

/// A `+` (setpoint) or `×` (target point) of half-size `r` at `(x, y)`.
fn cross(svg: &mut String, x: f64, y: f64, r: f64, rgb: &str, upright: bool) {
    let (a, b) = if upright {
        ((r, 0.0), (0.0, r))
    } else {
        ((r, r), (r, -r))
    };
    let _ = writeln!(
        svg,
        r#"<path d="M{:.2},{:.2}L{:.2},{:.2}M{:.2},{:.2}L{:.2},{:.2}" stroke="{rgb}" stroke-width="1.5"/>"#,
        x - a.0,
        y - a.1,
        x + a.0,
        y + a.1,
        x - b.0,
        y - b.1,
        x + b.0,
        y + b.1
    );
}

/// Legend entries per row.
const LEGEND_COLUMNS: usize = 5;
/// A legend label's width per character, px (12 px sans-serif, generously).
const CHAR_PX: f64 = 6.6;

/// The legend's entries: an SVG glyph about 12 px wide around (6, 0), and its label.
fn legend_items(view: &View) -> Vec<(String, String)> {
    let uav = style::hex(style::uav(0));
    let target = style::hex(style::TARGET);
    let blocked = style::hex(style::BLOCKED);
    let path = style::hex(style::PATH);
    let radio = style::hex(style::RADIO);
    vec![
        (
            format!(
                r#"<polyline points="-6,3 2,1 6,0" fill="none" stroke="{uav}" stroke-width="1.3"/><circle cx="6" cy="0" r="3" fill="{uav}" stroke="black" stroke-width="0.5"/>"#
            ),
            "UAV, and its trail since the previous frame".to_owned(),
        ),
        (
            format!(r#"<path d="M2.5,0L9.5,0M6,-3.5L6,3.5" stroke="{uav}" stroke-width="1.5"/>"#),
            "setpoint".to_owned(),
        ),
        (
            format!(r#"<path d="M3,-3L9,3M3,3L9,-3" stroke="{uav}" stroke-width="1.5"/>"#),
            "target point (its action)".to_owned(),
        ),
        (
            format!(
                r#"<ellipse cx="6" cy="0" rx="7" ry="5" fill="{uav}" fill-opacity="0.12" stroke="{uav}"/>"#
            ),
            format!("E_c projected, inflated by ρ = {:.2} m", view.body_radius_m),
        ),
        (
            format!(
                r#"<ellipse cx="6" cy="0" rx="7" ry="5" fill="none" stroke="{blocked}" stroke-width="2"/>"#
            ),
            "blocked by the filter this step".to_owned(),
        ),
        (
            format!(r#"<line x1="0" y1="0" x2="12" y2="0" stroke="{radio}"/>"#),
            format!("radio link (≤ {:.1} m)", view.radio_range_m),
        ),
        (
            format!(r#"<line x1="0" y1="0" x2="12" y2="0" stroke="{path}" stroke-width="3"/>"#),
            "T1–T2 path".to_owned(),
        ),
        (
            format!(r#"<rect x="2" y="-4" width="8" height="8" fill="{target}"/>"#),
            "target".to_owned(),
        ),
        (
            format!(
                r#"<rect x="2" y="-4" width="8" height="8" fill="white" stroke="{target}" stroke-width="1.2"/>"#
            ),
            "its waypoint".to_owned(),
        ),
        (
            format!(
                r#"<polyline points="0,2 12,-2" fill="none" stroke="{target}" stroke-width="1.3" stroke-dasharray="1 2"/>"#
            ),
            "a target's trail".to_owned(),
        ),
    ]
}

/// Each legend entry's x offset from the margin, and the legend's width, px.
fn legend_layout(items: &[(String, String)]) -> (Vec<f64>, f64) {
    let mut offsets = Vec::with_capacity(items.len());
    let mut widest: f64 = 0.0;
    for row in items.chunks(LEGEND_COLUMNS) {
        let mut x = 0.0;
        for (_, label) in row {
            offsets.push(x);
            x += 18.0 + label.chars().count() as f64 * CHAR_PX + 18.0;
        }
        widest = widest.max(x);
    }
    (offsets, widest)
}

fn legend(svg: &mut String, view: &View, top: f64) {
    let items = legend_items(view);
    let (offsets, _) = legend_layout(&items);
    for (k, ((glyph, text), dx)) in items.iter().zip(offsets).enumerate() {
        let x = MARGIN + dx;
        let y = top + 10.0 + (k / LEGEND_COLUMNS) as f64 * 22.0;
        let _ = writeln!(
            svg,
            r#"<g transform="translate({x:.1},{y:.1})">{glyph}<text x="18" y="4">{}</text></g>"#,
            escape(text)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::recorded;
    use crate::strip::{StripBuilder, Wanted};
    use swarmbridge_sim::recording::RecordEvery;

    fn panels(steps: Vec<usize>) -> (View, Vec<Panel>) {
        let (header, frames) = recorded(RecordEvery::Decision, 1, 12);
        let view = View::new(&header).unwrap();
        let mut strip = StripBuilder::new(Wanted::Steps(steps));
        for f in &frames {
            strip.push(&view, f);
        }
        let panels = strip.finish(&view).unwrap();
        (view, panels)
    }

    /// The numbers of the `points` attribute of every `<polygon>`, as (x, y) pairs.
    fn polygons(svg: &str) -> Vec<Vec<(f64, f64)>> {
        svg.split("<polygon points=\"")
            .skip(1)
            .map(|rest| {
                rest.split('"')
                    .next()
                    .unwrap()
                    .split(' ')
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_strip_is_to_scale_with_one_panel_per_step() {
        let (view, panels) = panels(vec![0, 5, 11]);
        let svg = strip(&view, "test <&>", &panels);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("test &lt;&amp;&gt;"));
        assert_eq!(
            svg.matches("<polygon").count(),
            3 * 3,
            "one set per UAV per panel"
        );
        assert_eq!(svg.matches("step ").count(), 3);
        // Equal aspect: an outline's width and height on paper are in the ratio of the set's, and
        // its size in px is its size in m times one scale for the whole strip.
        let outline = &panels[0].snapshot.uavs[0].outline;
        let span = |f: &dyn Fn(&Vector2<f64>) -> f64| {
            let v: Vec<f64> = outline.iter().map(f).collect();
            v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
        };
        let (wm, hm) = (span(&|p| p.x), span(&|p| p.y));
        for poly in polygons(&svg) {
            let xs: Vec<f64> = poly.iter().map(|p| p.0).collect();
            let ys: Vec<f64> = poly.iter().map(|p| p.1).collect();
            let wp = xs.iter().copied().fold(f64::MIN, f64::max)
                - xs.iter().copied().fold(f64::MAX, f64::min);
            let hp = ys.iter().copied().fold(f64::MIN, f64::max)
                - ys.iter().copied().fold(f64::MAX, f64::min);
            assert!(
                ((wp / hp) - (wm / hm)).abs() < 0.02,
                "{wp}/{hp} vs {wm}/{hm}"
            );
        }
    }

    #[test]
    fn blocked_uavs_are_drawn_in_the_block_colour() {
        let (view, panels) = panels(vec![3]);
        let svg = strip(&view, "t", &panels);
        let blocked = format!(
            r#"stroke="{}" stroke-width="2""#,
            style::hex(style::BLOCKED)
        );
        // Agent 1 of the fixture is blocked in every frame: one set in the panel, one in the legend.
        assert_eq!(svg.matches(&blocked).count(), 2);
    }
}
