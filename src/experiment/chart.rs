//! Small SVG charts for experiment figures: line series over navigations,
//! with phase separators, and bar charts. No dependency; the SVG renders in
//! any browser and converts to PNG with `rsvg-convert`.

use std::fmt::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// One line of a chart.
pub struct Series {
    pub label: String,
    pub colour: &'static str,
    /// (x, y) points; a `None` y leaves a gap.
    pub points: Vec<(f64, Option<f64>)>,
}

/// A line chart.
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical lines with labels (e.g. phase boundaries).
    pub markers: Vec<(f64, String)>,
    /// Fixed y range, or None for 0..max.
    pub y_range: Option<(f64, f64)>,
}

const W: f64 = 900.0;
const H: f64 = 480.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 170.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 60.0;

fn nice_step(span: f64) -> f64 {
    let raw = span / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(raw)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl LineChart {
    pub fn to_svg(&self) -> String {
        let xs = self.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let (x0, x1) = if x0.is_finite() && x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
        let ymax = self.series.iter().flat_map(|s| s.points.iter().filter_map(|p| p.1)).fold(0.0, f64::max);
        let (y0, y1) = self.y_range.unwrap_or((0.0, if ymax > 0.0 { ymax * 1.05 } else { 1.0 }));
        let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * (W - LEFT - RIGHT);
        let py = |y: f64| H - BOTTOM - (y - y0) / (y1 - y0) * (H - TOP - BOTTOM);
        let mut svg = String::new();
        let _ = write!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="{LEFT}" y="28" font-size="16" font-weight="bold">{}</text>"#,
            escape(&self.title)
        );
        let ystep = nice_step(y1 - y0);
        let mut y = (y0 / ystep).ceil() * ystep;
        while y <= y1 + 1e-9 {
            let _ = write!(
                svg,
                r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#e0e0e0"/><text x="{2:.1}" y="{3:.1}" text-anchor="end">{4}</text>"##,
                py(y),
                W - RIGHT,
                LEFT - 6.0,
                py(y) + 4.0,
                if ystep < 1.0 { format!("{y:.2}") } else { format!("{y:.0}") }
            );
            y += ystep;
        }
        let xstep = nice_step(x1 - x0);
        let mut x = (x0 / xstep).ceil() * xstep;
        while x <= x1 + 1e-9 {
            let _ = write!(
                svg,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{x:.0}</text>"#,
                px(x),
                H - BOTTOM + 18.0
            );
            x += xstep;
        }
        let _ = write!(
            svg,
            r##"<rect x="{LEFT}" y="{TOP}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text><text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"##,
            W - LEFT - RIGHT,
            H - TOP - BOTTOM,
            (LEFT + W - RIGHT) / 2.0,
            H - 18.0,
            escape(&self.x_label),
            (TOP + H - BOTTOM) / 2.0,
            escape(&self.y_label)
        );
        for (mx, label) in &self.markers {
            let _ = write!(
                svg,
                r##"<line x1="{0:.1}" y1="{TOP}" x2="{0:.1}" y2="{1:.1}" stroke="#888" stroke-dasharray="4 3"/><text x="{2:.1}" y="{3:.1}" fill="#555">{4}</text>"##,
                px(*mx),
                H - BOTTOM,
                px(*mx) + 4.0,
                TOP + 14.0,
                escape(label)
            );
        }
        for (k, s) in self.series.iter().enumerate() {
            let mut d = String::new();
            let mut pen_down = false;
            for &(x, y) in &s.points {
                match y {
                    Some(y) => {
                        let _ = write!(d, "{}{:.1},{:.1} ", if pen_down { "L" } else { "M" }, px(x), py(y));
                        pen_down = true;
                    }
                    None => pen_down = false,
                }
            }
            let ly = TOP + 10.0 + 20.0 * k as f64;
            let _ = write!(
                svg,
                r#"<path d="{d}" fill="none" stroke="{c}" stroke-width="1.8"/><line x1="{lx:.1}" y1="{ly:.1}" x2="{lx2:.1}" y2="{ly:.1}" stroke="{c}" stroke-width="3"/><text x="{tx:.1}" y="{ty:.1}">{label}</text>"#,
                c = s.colour,
                lx = W - RIGHT + 12.0,
                lx2 = W - RIGHT + 32.0,
                tx = W - RIGHT + 38.0,
                ty = ly + 4.0,
                label = escape(&s.label)
            );
        }
        svg.push_str("</svg>\n");
        svg
    }
}

/// Bars with labels (e.g. failures per phase).
pub fn bar_chart_svg(title: &str, y_label: &str, bars: &[(String, f64)]) -> String {
    let chart = LineChart {
        title: title.to_string(),
        x_label: String::new(),
        y_label: y_label.to_string(),
        series: Vec::new(),
        markers: Vec::new(),
        y_range: None,
    };
    let ymax = bars.iter().map(|b| b.1).fold(1.0, f64::max) * 1.15;
    let mut svg = chart.to_svg().replace("</svg>\n", "");
    let n = bars.len().max(1) as f64;
    let width = (W - LEFT - RIGHT) / n;
    let py = |y: f64| H - BOTTOM - y / ymax * (H - TOP - BOTTOM);
    for (i, (label, v)) in bars.iter().enumerate() {
        let x = LEFT + width * (i as f64 + 0.2);
        let _ = write!(
            svg,
            r##"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#d62828"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{v:.0}</text><text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            py(*v),
            width * 0.6,
            H - BOTTOM - py(*v),
            x + width * 0.3,
            py(*v) - 5.0,
            x + width * 0.3,
            H - BOTTOM + 18.0,
            escape(label)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

pub fn write(path: &Path, svg: &str) -> Result<()> {
    std::fs::write(path, svg).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_well_formed_svg_with_its_series() {
        let c = LineChart {
            title: "t".into(),
            x_label: "n".into(),
            y_label: "y".into(),
            series: vec![Series {
                label: "a<b".into(),
                colour: "red",
                points: vec![(0.0, Some(1.0)), (1.0, None), (2.0, Some(3.0))],
            }],
            markers: vec![(1.0, "phase 2".into())],
            y_range: None,
        };
        let svg = c.to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("a&lt;b") && svg.contains("phase 2"));
        assert_eq!(svg.matches(" M").count() + svg.matches("\"M").count(), 2, "the gap splits the line: {svg}");
    }
}
