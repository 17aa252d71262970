//! Line plots over the unit square as hand-written SVG.
//!
//! A [`Plot`] is plain curve data: a title, two axis labels and [`Curve`]s,
//! each a series of (x, y) points with a legend label. Both axes span
//! [0, 1] with ticks every 0.2 and a light grid; each curve is the polyline
//! through its points. Curves sharing a colour key share a colour and curves
//! sharing a dash key share a dash pattern, so two groupings can be read at
//! once (the evaluation report, which converts its precision-recall curves
//! into this data, colours by query sequence and dashes by detector). The
//! legend, right of the plot, lists the curves' labels.
//!
//! Text is emitted as SVG `<text>` elements (escaped) and rendered by the
//! viewer; coordinates are printed with two decimals so the file is the same
//! on every platform.

use std::fmt::Write as _;

/// One curve of a [`Plot`].
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Curve {
    /// Legend text.
    pub label: String,
    /// Curves with equal colour keys are drawn in one colour.
    pub colour_key: String,
    /// Curves with equal dash keys are drawn with one dash pattern.
    pub dash_key: String,
    /// The (x, y) points, in drawing order; values outside [0, 1] are clamped.
    pub points: Vec<(f64, f64)>,
}

/// A plot: title, axis labels and curves, drawn in order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Plot {
    /// Title above the plot area.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The curves; the legend lists them in this order.
    pub curves: Vec<Curve>,
}

/// Canvas width, px.
const WIDTH: f64 = 760.0;
/// Canvas height, px.
const HEIGHT: f64 = 520.0;
/// Left edge of the plot area, px (room for the y labels).
const LEFT: f64 = 70.0;
/// Top edge of the plot area, px (room for the title).
const TOP: f64 = 40.0;
/// Side of the square plot area, px.
const SIDE: f64 = 420.0;
/// Left edge of the legend, px.
const LEGEND_X: f64 = LEFT + SIDE + 30.0;
/// Line spacing of the legend, px.
const LEGEND_STEP: f64 = 20.0;
/// Tick spacing on both axes.
const TICK: f64 = 0.2;
/// Colours for the query sequences (Okabe-Ito, distinguishable with colour blindness).
const COLOURS: [&str; 8] = [
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000",
];
/// Dash patterns for the detectors.
const DASHES: [&str; 5] = ["", "6 3", "2 3", "8 3 2 3", "1 2"];

fn x_of(x: f64) -> f64 {
    LEFT + x.clamp(0.0, 1.0) * SIDE
}

fn y_of(y: f64) -> f64 {
    TOP + (1.0 - y.clamp(0.0, 1.0)) * SIDE
}

/// Escapes text for an SVG element or attribute.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Index of `item` in `seen`, appending it the first time (first-seen order, not hashing).
fn index_of(seen: &mut Vec<String>, item: &str) -> usize {
    match seen.iter().position(|s| s == item) {
        Some(i) => i,
        None => {
            seen.push(item.to_string());
            seen.len() - 1
        }
    }
}

/// The SVG text of `plot`.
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

pub(crate) fn svg(plot: &Plot) -> String {
    let legend_bottom = TOP + LEGEND_STEP * (plot.curves.len() as f64 + 1.0);
    let height = HEIGHT.max(legend_bottom + 20.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{:.2}" y="24" text-anchor="middle" font-size="15">{}</text>"#,
        LEFT + SIDE / 2.0,
        escape(&plot.title)
    );
    let ticks = (1.0 / TICK).round() as usize;
    for k in 0..=ticks {
        let v = k as f64 * TICK;
        let (x, y) = (x_of(v), y_of(v));
        let _ = writeln!(
            s,
            r##"<line x1="{x:.2}" y1="{TOP:.2}" x2="{x:.2}" y2="{:.2}" stroke="#e0e0e0"/><line x1="{LEFT:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#e0e0e0"/>"##,
            TOP + SIDE,
            LEFT + SIDE
        );
        let _ = writeln!(
            s,
            r##"<line x1="{x:.2}" y1="{b:.2}" x2="{x:.2}" y2="{:.2}" stroke="black"/><text x="{x:.2}" y="{:.2}" text-anchor="middle">{v:.1}</text>"##,
            TOP + SIDE + 5.0,
            TOP + SIDE + 19.0,
            b = TOP + SIDE
        );
        let _ = writeln!(
            s,
            r##"<line x1="{:.2}" y1="{y:.2}" x2="{LEFT:.2}" y2="{y:.2}" stroke="black"/><text x="{:.2}" y="{:.2}" text-anchor="end">{v:.1}</text>"##,
            LEFT - 5.0,
            LEFT - 8.0,
            y + 4.0
        );
    }
    frame(
        &mut s,
        (LEFT, TOP, SIDE),
        (&plot.x_label, 42.0),
        (&plot.y_label, 48.0),
    );
    let mut colour_keys = Vec::new();
    let mut dash_keys = Vec::new();
    for (i, c) in plot.curves.iter().enumerate() {
        let colour = COLOURS[index_of(&mut colour_keys, &c.colour_key) % COLOURS.len()];
        let dash = DASHES[index_of(&mut dash_keys, &c.dash_key) % DASHES.len()];
        let dash_attr = if dash.is_empty() {
            String::new()
        } else {
            format!(r#" stroke-dasharray="{dash}""#)
        };
        let points: Vec<String> = c
            .points
            .iter()
            .map(|&(x, y)| format!("{:.2},{:.2}", x_of(x), y_of(y)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2"{dash_attr}/>"#,
            points.join(" ")
        );
        let y = TOP + LEGEND_STEP * (i as f64 + 0.5);
        let _ = writeln!(
            s,
            r#"<line x1="{LEGEND_X:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="{colour}" stroke-width="2"{dash_attr}/><text x="{:.2}" y="{:.2}">{}</text>"#,
            LEGEND_X + 28.0,
            LEGEND_X + 34.0,
            y + 4.0,
            escape(&c.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(label: &str, colour_key: &str, dash_key: &str) -> Curve {
        Curve {
            label: label.into(),
            colour_key: colour_key.into(),
            dash_key: dash_key.into(),
            points: vec![(0.0, 1.0), (0.5, 1.0), (0.5, 0.5)],
        }
    }

    fn sample() -> Plot {
        Plot {
            title: "a<b&c".into(),
            x_label: "Recall".into(),
            y_label: "Precision".into(),
            curves: vec![curve("first", "q1", "d1")],
        }
    }

    #[test]
    fn plot_has_axes_curves_and_legend() {
        let svg = svg(&sample());
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(">a&lt;b&amp;c</text>"));
        assert!(svg.contains(">Recall</text>") && svg.contains(">Precision</text>"));
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert!(svg.contains(">first</text>"), "{svg}");
        // Six ticks per axis, each labelled.
        for label in ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"] {
            assert_eq!(
                svg.matches(&format!(">{label}</text>")).count(),
                2,
                "{label}"
            );
        }
        // The curve starts at (0, 1), the plot's top-left corner, and ends at
        // the centre of the plot area.
        let centre = format!("{:.2},{:.2}", LEFT + SIDE / 2.0, TOP + SIDE / 2.0);
        assert!(
            svg.contains(&format!(r#"points="{LEFT:.2},{TOP:.2} "#))
                && svg.contains(&format!(r#" {centre}" fill="none""#)),
            "{svg}"
        );
    }

    #[test]
    fn keys_pick_colours_and_dashes_in_first_seen_order() {
        let mut plot = sample();
        plot.curves = vec![
            curve("a", "q1", "d1"),
            curve("b", "q2", "d1"),
            curve("c", "q1", "d2"),
        ];
        let svg = svg(&plot);
        let lines: Vec<&str> = svg.lines().filter(|l| l.starts_with("<polyline")).collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].contains(COLOURS[0]) && !lines[0].contains("dasharray"));
        assert!(lines[1].contains(COLOURS[1]) && !lines[1].contains("dasharray"));
        assert!(lines[2].contains(COLOURS[0]) && lines[2].contains(DASHES[1]));
    }

    #[test]
    fn escape_covers_markup() {
        assert_eq!(
            escape(r#"<a href="x">&'"#),
            "&lt;a href=&quot;x&quot;&gt;&amp;&apos;"
        );
    }
}
