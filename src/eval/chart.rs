//! Multi-panel figures as hand-written SVG, for the study: precision-recall
//! panels and stacked timing bars, with one fixed colour per detector.
//!
//! It lays out unit-square panels on a grid ([`Panels`]) and draws bar
//! charts ([`Bars`]); the evaluation's `pr.svg` and the study's figures
//! are both drawn here. Every figure colours a detector by [`detector_colour`], so a
//! detector keeps its colour across figures. Legends sit below each panel
//! (never over the curves), one entry a line, and panels are spaced by the
//! height of their longest legend, so labels cannot overlap. Text is SVG
//! `<text>` (escaped), rendered by the viewer; coordinates are printed with
//! two decimals so the files are the same on every platform.
//!
//! # Example
//! ```
//! use vpr::eval::chart::{bars_svg, detector_colour, Bar, Bars, Group};
//!
//! let bar = |d: &str, ms: f64| Bar {
//!     colour: detector_colour(d).into(),
//!     segments: vec![ms, 1.0, 0.5],
//!     iqr: (ms, ms + 2.0),
//! };
//! let svg = bars_svg(&Bars {
//!     title: "Time per query".into(),
//!     y_label: "ms".into(),
//!     segments: vec!["extraction".into(), "VLAD".into(), "search".into()],
//!     colours: vec![("orb".into(), detector_colour("orb").into())],
//!     groups: vec![Group { label: "15deg".into(), bars: vec![bar("orb", 4.0)] }],
//! });
//! assert!(svg.starts_with("<svg") && svg.contains(detector_colour("orb")));
//! ```

use crate::features::registry::STUDY_DETECTORS;
use crate::util::escape_markup as escape;
use std::fmt::Write as _;

/// The colours of the study's detectors (Okabe-Ito, distinguishable with
/// colour blindness), in the registry's study order
/// ([`STUDY_DETECTORS`]: ORB, BRISK, AKAZE, SIFT, SURF).
pub const STUDY_COLOURS: [&str; STUDY_DETECTORS.len()] =
    ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7"];

/// Colour of detectors outside the study's five.
const OTHER_COLOUR: &str = "#555555";

/// The colour of a detector spec: its name (before any `:`) looked up in
/// the registry's study order.
pub fn detector_colour(spec: &str) -> &'static str {
    let name = spec.split(':').next().unwrap_or(spec).trim();
    STUDY_DETECTORS
        .iter()
        .position(|n| *n == name)
        .map_or(OTHER_COLOUR, |i| STUDY_COLOURS[i])
}

/// One curve of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Stroke colour (`#rrggbb`).
    pub colour: String,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// (x, y) points in [0, 1]², drawing order; clamped.
    pub points: Vec<(f64, f64)>,
}

/// One unit-square panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// The curves, listed in the legend in this order.
    pub series: Vec<Series>,
}

/// A grid of unit-square panels sharing axis labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Panels {
    /// Figure title.
    pub title: String,
    /// Label of every panel's x axis.
    pub x_label: String,
    /// Label of every panel's y axis.
    pub y_label: String,
    /// Panels per row.
    pub columns: usize,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
}

/// Side of a panel's plot area, px.
const SIDE: f64 = 250.0;
/// Room left of a panel for its y tick labels and axis label, px.
const PAD_LEFT: f64 = 62.0;
/// Room right of a panel, px.
const PAD_RIGHT: f64 = 24.0;
/// Room above a panel for its title, px.
const PAD_TOP: f64 = 30.0;
/// Room below a panel for ticks and the x label, px.
const PAD_AXIS: f64 = 46.0;
/// Legend line height, px.
const LINE: f64 = 16.0;
/// Height of the figure title band, px.
const TITLE_BAND: f64 = 36.0;
/// Approximate advance of a character at 11 px, for legend widths.
const CHAR_W: f64 = 6.4;

/// Writes the square frame of a plot (`left`, `top`, `side` in px) and its
/// two axis labels: the x label `x_gap` px below the frame, the y label
/// rotated, `y_gap` px left of it.
pub(crate) fn frame(
    s: &mut String,
    (left, top, side): (f64, f64, f64),
    (x_label, x_gap): (&str, f64),
    (y_label, y_gap): (&str, f64),
) {
    let _ = writeln!(
        s,
        r#"<rect x="{left:.2}" y="{top:.2}" width="{side:.2}" height="{side:.2}" fill="none" stroke="black"/>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle">{}</text>"#,
        left + side / 2.0,
        top + side + x_gap,
        escape(x_label)
    );
    let (lx, ly) = (left - y_gap, top + side / 2.0);
    let _ = writeln!(
        s,
        r#"<text x="{lx:.2}" y="{ly:.2}" text-anchor="middle" transform="rotate(-90 {lx:.2} {ly:.2})">{}</text>"#,
        escape(y_label)
    );
}

fn header(s: &mut String, width: f64, height: f64, title: &str) {
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{:.2}" y="24" text-anchor="middle" font-size="16" font-weight="bold">{}</text>"#,
        width / 2.0,
        escape(title)
    );
}

fn dash(dashed: bool) -> &'static str {
    if dashed {
        r#" stroke-dasharray="7 4""#
    } else {
        ""
    }
}

/// The SVG text of a grid of panels.
pub fn panels_svg(fig: &Panels) -> String {
    let columns = fig.columns.max(1);
    let rows = fig.panels.len().div_ceil(columns).max(1);
    let legend_lines = fig.panels.iter().map(|p| p.series.len()).max().unwrap_or(0);
    let longest = fig
        .panels
        .iter()
        .flat_map(|p| p.series.iter().map(|s| s.label.chars().count()))
        .max()
        .unwrap_or(0) as f64;
    let cell_w = (PAD_LEFT + SIDE + PAD_RIGHT).max(PAD_LEFT + 34.0 + longest * CHAR_W + 10.0);
    let cell_h = PAD_TOP + SIDE + PAD_AXIS + LINE * legend_lines as f64 + 12.0;
    let width = cell_w * columns as f64;
    let height = TITLE_BAND + cell_h * rows as f64;
    let mut s = String::new();
    header(&mut s, width, height, &fig.title);
    for (i, panel) in fig.panels.iter().enumerate() {
        let left = cell_w * (i % columns) as f64 + PAD_LEFT;
        let top = TITLE_BAND + cell_h * (i / columns) as f64 + PAD_TOP;
        let x_of = |x: f64| left + x.clamp(0.0, 1.0) * SIDE;
        let y_of = |y: f64| top + (1.0 - y.clamp(0.0, 1.0)) * SIDE;
        let _ = writeln!(
            s,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="13">{}</text>"#,
            left + SIDE / 2.0,
            top - 10.0,
            escape(&panel.title)
        );
        for k in 0..=5 {
            let v = k as f64 * 0.2;
            let (x, y) = (x_of(v), y_of(v));
            let bottom = top + SIDE;
            let _ = writeln!(
                s,
                r##"<line x1="{x:.2}" y1="{top:.2}" x2="{x:.2}" y2="{bottom:.2}" stroke="#e6e6e6"/><line x1="{left:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#e6e6e6"/>"##,
                left + SIDE
            );
            let _ = writeln!(
                s,
                r#"<text x="{x:.2}" y="{:.2}" text-anchor="middle" font-size="11">{v:.1}</text><text x="{:.2}" y="{:.2}" text-anchor="end" font-size="11">{v:.1}</text>"#,
                bottom + 15.0,
                left - 6.0,
                y + 4.0
            );
        }
        frame(
            &mut s,
            (left, top, SIDE),
            (&fig.x_label, 32.0),
            (&fig.y_label, 42.0),
        );
        for (j, c) in panel.series.iter().enumerate() {
            let points: Vec<String> = c
                .points
                .iter()
                .map(|&(x, y)| format!("{:.2},{:.2}", x_of(x), y_of(y)))
                .collect();
            let _ = writeln!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2"{}/>"#,
                points.join(" "),
                c.colour,
                dash(c.dashed)
            );
            let y = top + SIDE + PAD_AXIS + LINE * (j as f64 + 0.5);
            let _ = writeln!(
                s,
                r#"<line x1="{left:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="{}" stroke-width="2"{}/><text x="{:.2}" y="{:.2}" font-size="11">{}</text>"#,
                left + 28.0,
                c.colour,
                dash(c.dashed),
                left + 34.0,
                y + 4.0,
                escape(&c.label)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// One stacked bar.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    /// Fill colour (`#rrggbb`); stacked segments are shades of it.
    pub colour: String,
    /// Segment heights, bottom first (one per [`Bars::segments`] name).
    pub segments: Vec<f64>,
    /// The interquartile range of the bar's total, drawn as a whisker.
    pub iqr: (f64, f64),
}

/// A group of bars under one label.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// Label under the group.
    pub label: String,
    /// The bars, left to right.
    pub bars: Vec<Bar>,
}

/// A stacked bar chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Bars {
    /// Figure title.
    pub title: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Names of the stacked segments, bottom first.
    pub segments: Vec<String>,
    /// Legend entries (label, colour) for the bar colours.
    pub colours: Vec<(String, String)>,
    /// The groups, left to right.
    pub groups: Vec<Group>,
}

/// Opacity of each stacked segment, bottom first: solid, then lighter.
const SHADES: [f64; 4] = [1.0, 0.5, 0.2, 0.08];
/// Bar width, px.
const BAR_W: f64 = 30.0;
/// Gap between bars of a group, px.
const BAR_GAP: f64 = 8.0;
/// Gap between groups, px.
const GROUP_GAP: f64 = 40.0;
/// Height of the bars' plot area, px.
const BAR_AREA: f64 = 320.0;

/// A "nice" tick step (1, 2 or 5 × 10ⁿ) giving about five ticks up to `max`.
fn nice_step(max: f64) -> f64 {
    let raw = (max / 5.0).max(f64::MIN_POSITIVE);
    let mag = libm::pow(10.0, libm::floor(libm::log10(raw)));
    let r = raw / mag;
    let m = if r <= 1.0 {
        1.0
    } else if r <= 2.0 {
        2.0
    } else if r <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

fn value_label(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// The SVG text of a stacked bar chart.
pub fn bars_svg(fig: &Bars) -> String {
    let left = 80.0;
    let top = TITLE_BAND + 30.0;
    let max = fig
        .groups
        .iter()
        .flat_map(|g| g.bars.iter())
        .map(|b| b.iqr.1.max(b.segments.iter().sum()))
        .fold(0.0_f64, f64::max)
        .max(1e-9);
    let step = nice_step(max * 1.1);
    let y_max = libm::ceil(max * 1.12 / step) * step;
    let y_of = |v: f64| top + BAR_AREA * (1.0 - (v / y_max).clamp(0.0, 1.0));
    let groups_w: f64 = fig
        .groups
        .iter()
        .map(|g| g.bars.len() as f64 * (BAR_W + BAR_GAP) - BAR_GAP + GROUP_GAP)
        .sum();
    let legend_w = 190.0;
    let width = left + groups_w + legend_w;
    let height = top + BAR_AREA + 70.0;
    let mut s = String::new();
    header(&mut s, width, height, &fig.title);
    let area_right = left + groups_w;
    let mut v = 0.0;
    while v <= y_max + step * 1e-9 {
        let y = y_of(v);
        let _ = writeln!(
            s,
            r##"<line x1="{left:.2}" y1="{y:.2}" x2="{area_right:.2}" y2="{y:.2}" stroke="#e6e6e6"/><text x="{:.2}" y="{:.2}" text-anchor="end" font-size="11">{}</text>"##,
            left - 6.0,
            y + 4.0,
            trim_zeros(v, step)
        );
        v += step;
    }
    let bottom = top + BAR_AREA;
    let _ = writeln!(
        s,
        r#"<line x1="{left:.2}" y1="{top:.2}" x2="{left:.2}" y2="{bottom:.2}" stroke="black"/><line x1="{left:.2}" y1="{bottom:.2}" x2="{area_right:.2}" y2="{bottom:.2}" stroke="black"/>"#
    );
    let (lx, ly) = (left - 50.0, top + BAR_AREA / 2.0);
    let _ = writeln!(
        s,
        r#"<text x="{lx:.2}" y="{ly:.2}" text-anchor="middle" transform="rotate(-90 {lx:.2} {ly:.2})">{}</text>"#,
        escape(&fig.y_label)
    );
    let mut x = left + GROUP_GAP / 2.0;
    for g in &fig.groups {
        let group_w = g.bars.len() as f64 * (BAR_W + BAR_GAP) - BAR_GAP;
        for b in &g.bars {
            let mut base = 0.0;
            for (k, &h) in b.segments.iter().enumerate() {
                let (y0, y1) = (y_of(base), y_of(base + h));
                let _ = writeln!(
                    s,
                    r#"<rect x="{x:.2}" y="{y1:.2}" width="{BAR_W:.2}" height="{:.2}" fill="{}" fill-opacity="{}" stroke="{}" stroke-width="0.8"/>"#,
                    (y0 - y1).max(0.0),
                    b.colour,
                    SHADES[k.min(SHADES.len() - 1)],
                    b.colour
                );
                base += h;
            }
            let cx = x + BAR_W / 2.0;
            let (lo, hi) = (y_of(b.iqr.0), y_of(b.iqr.1));
            let _ = writeln!(
                s,
                r#"<line x1="{cx:.2}" y1="{lo:.2}" x2="{cx:.2}" y2="{hi:.2}" stroke="black" stroke-width="1.2"/><line x1="{:.2}" y1="{lo:.2}" x2="{:.2}" y2="{lo:.2}" stroke="black"/><line x1="{:.2}" y1="{hi:.2}" x2="{:.2}" y2="{hi:.2}" stroke="black"/>"#,
                cx - 5.0,
                cx + 5.0,
                cx - 5.0,
                cx + 5.0
            );
            let label_y = hi.min(y_of(base)) - 5.0;
            let _ = writeln!(
                s,
                r#"<text x="{cx:.2}" y="{label_y:.2}" text-anchor="middle" font-size="10">{}</text>"#,
                value_label(base)
            );
            x += BAR_W + BAR_GAP;
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="13">{}</text>"#,
            x - BAR_GAP - group_w / 2.0,
            bottom + 22.0,
            escape(&g.label)
        );
        x += GROUP_GAP - BAR_GAP;
    }
    let lx = area_right + 20.0;
    let mut ly = top + 8.0;
    for (label, colour) in &fig.colours {
        let _ = writeln!(
            s,
            r#"<rect x="{lx:.2}" y="{:.2}" width="14" height="14" fill="{colour}"/><text x="{:.2}" y="{:.2}">{}</text>"#,
            ly - 11.0,
            lx + 20.0,
            ly,
            escape(label)
        );
        ly += 20.0;
    }
    ly += 10.0;
    for (k, name) in fig.segments.iter().enumerate() {
        let _ = writeln!(
            s,
            r##"<rect x="{lx:.2}" y="{:.2}" width="14" height="14" fill="#333333" fill-opacity="{}" stroke="#333333" stroke-width="0.8"/><text x="{:.2}" y="{:.2}">{}</text>"##,
            ly - 11.0,
            SHADES[k.min(SHADES.len() - 1)],
            lx + 20.0,
            ly,
            escape(name)
        );
        ly += 20.0;
    }
    let _ = writeln!(
        s,
        r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="black" stroke-width="1.2"/><text x="{:.2}" y="{:.2}">interquartile range</text>"#,
        lx + 7.0,
        ly - 13.0,
        lx + 7.0,
        ly + 1.0,
        lx + 20.0,
        ly
    );
    s.push_str("</svg>\n");
    s
}

/// A tick value printed with as many decimals as its step needs.
fn trim_zeros(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-libm::floor(libm::log10(step))) as usize
    };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detectors_keep_their_colours() {
        assert_eq!(detector_colour("sift"), "#D55E00");
        assert_eq!(detector_colour("orb:nfeatures=1000"), "#0072B2");
        assert_eq!(detector_colour("fast"), OTHER_COLOUR);
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(10.0), 2.0);
        assert_eq!(nice_step(230.0), 50.0);
        assert_eq!(nice_step(0.7), 0.2);
        assert_eq!(trim_zeros(0.4, 0.2), "0.4");
        assert_eq!(trim_zeros(150.0, 50.0), "150");
    }

    #[test]
    fn figures_have_every_element() {
        let series = |l: &str| Series {
            label: l.into(),
            colour: "#000000".into(),
            dashed: l == "b",
            points: vec![(0.0, 1.0), (1.0, 0.0)],
        };
        let fig = Panels {
            title: "t".into(),
            x_label: "Recall".into(),
            y_label: "Precision".into(),
            columns: 2,
            panels: vec![
                Panel {
                    title: "p<1".into(),
                    series: vec![series("a"), series("b")],
                },
                Panel {
                    title: "p2".into(),
                    series: vec![series("c")],
                },
            ],
        };
        let svg = panels_svg(&fig);
        assert_eq!(svg.matches("<polyline").count(), 3);
        assert_eq!(svg.matches("stroke-dasharray").count(), 2);
        assert!(svg.contains(">p&lt;1</text>"));
        let bars = Bars {
            title: "t".into(),
            y_label: "ms".into(),
            segments: vec!["a".into(), "b".into()],
            colours: vec![("orb".into(), "#0072B2".into())],
            groups: vec![Group {
                label: "15deg".into(),
                bars: vec![Bar {
                    colour: "#0072B2".into(),
                    segments: vec![3.0, 1.0],
                    iqr: (3.5, 4.5),
                }],
            }],
        };
        let svg = bars_svg(&bars);
        assert_eq!(svg.matches("fill=\"#0072B2\" fill-opacity").count(), 2);
        assert!(svg.contains(">4.00</text>") && svg.contains(">15deg</text>"));
    }
}
