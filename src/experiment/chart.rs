//! The experiment figures' charts: line series over navigations, with labelled
//! vertical markers (phase boundaries), and bar charts. Drawn by `plotters`
//! into an SVG string (`SVGBackend`), with no font backend: the SVG keeps its
//! text as `<text>` elements that the viewer renders, and plotters lays it out
//! with its built-in width estimate (no TTF is read). The SVG renders in any
//! browser and converts to PNG with `rsvg-convert`. The same chart gives the
//! same bytes: nothing here depends on time, fonts installed or hashing order.

use std::path::Path;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{Error, Result};

/// One line of a chart.
pub struct Series {
    pub label: String,
    /// `#rrggbb`.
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

const SIZE: (u32, u32) = (900, 480);
/// Room right of the plot for the legend.
const LEGEND_WIDTH: u32 = 170;
const MARGIN: u32 = 10;
const FONT: &str = "sans-serif";
/// plotters writes `font-size` as the size given / 1.24: these give 12 and 16 px.
const TEXT_SIZE: f64 = 15.0;
const TITLE_SIZE: f64 = 20.0;
const GRID: RGBColor = RGBColor(0xe0, 0xe0, 0xe0);
const FRAME: RGBColor = RGBColor(0x33, 0x33, 0x33);
const MARKER: RGBColor = RGBColor(0x88, 0x88, 0x88);
const MARKER_TEXT: RGBColor = RGBColor(0x55, 0x55, 0x55);
const BAR: RGBColor = RGBColor(0xd6, 0x28, 0x28);

/// Whole numbers on a y axis spanning 6 or more (its steps are 1 or larger), else two decimals.
fn y_format(span: f64) -> impl Fn(&f64) -> String {
    move |v| if span >= 6.0 { format!("{v:.0}") } else { format!("{v:.2}") }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
type Drawn = std::result::Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// A series colour, `#rrggbb` (the callers' constants).
fn rgb(hex: &str) -> RGBColor {
    let channel = |i: usize| hex.get(i..i + 2).and_then(|h| u8::from_str_radix(h, 16).ok());
    match (hex.len(), hex.strip_prefix('#'), channel(1), channel(3), channel(5)) {
        (7, Some(_), Some(r), Some(g), Some(b)) => RGBColor(r, g, b),
        _ => panic!("a chart colour is #rrggbb, not {hex:?}"),
    }
}

fn text(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font())
}

fn title_style() -> TextStyle<'static> {
    TextStyle::from((FONT, TITLE_SIZE).into_font().style(FontStyle::Bold))
}

/// Draws into an SVG string. Drawing into memory fails only on a layout
/// error (a margin larger than the figure), which these fixed sizes exclude.
fn render(draw: impl FnOnce(&Area) -> Drawn) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root).and_then(|()| root.present()).expect("a chart of fixed size draws into a string");
    }
    svg
}

/// The runs of consecutive defined points: a `None` ends a run.
fn runs(points: &[(f64, Option<f64>)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for &(x, y) in points {
        match y {
            Some(y) => runs.last_mut().expect("never empty").push((x, y)),
            None if runs.last().is_some_and(|r| !r.is_empty()) => runs.push(Vec::new()),
            None => {}
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

impl LineChart {
    pub fn to_svg(&self) -> String {
        let xs = self.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let (x0, x1) = if x0.is_finite() && x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
        let ymax = self.series.iter().flat_map(|s| s.points.iter().filter_map(|p| p.1)).fold(0.0, f64::max);
        let (y0, y1) = self.y_range.unwrap_or((0.0, if ymax > 0.0 { ymax * 1.05 } else { 1.0 }));
        render(|root| {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(root)
                .caption(&self.title, title_style())
                .margin(MARGIN)
                .margin_right(LEGEND_WIDTH)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            let integers = |v: &f64| format!("{v:.0}");
            let y_format = y_format(y1 - y0);
            chart
                .configure_mesh()
                .disable_x_mesh()
                .bold_line_style(GRID)
                .light_line_style(TRANSPARENT)
                .axis_style(FRAME)
                .label_style(text(TEXT_SIZE))
                .x_label_formatter(&integers)
                .y_label_formatter(&y_format)
                .x_desc(self.x_label.as_str())
                .y_desc(self.y_label.as_str())
                .draw()?;
            for (x, label) in &self.markers {
                chart.draw_series([DashedPathElement::new(vec![(*x, y0), (*x, y1)], 4, 3, MARKER)])?;
                chart
                    .draw_series([EmptyElement::at((*x, y1))
                        + Text::new(label.clone(), (4, 6), text(TEXT_SIZE).color(&MARKER_TEXT))])?;
            }
            for s in &self.series {
                let colour = rgb(s.colour);
                chart.draw_series(
                    runs(&s.points).into_iter().map(|run| PathElement::new(run, colour.stroke_width(2))),
                )?;
            }
            // The legend, right of the plot: a short line and the label per series.
            let (plot_right, plot_top) = {
                let (x, y) = chart.plotting_area().get_pixel_range();
                (x.end, y.start)
            };
            for (k, s) in self.series.iter().enumerate() {
                let (x, y) = (plot_right + 12, plot_top + 10 + 20 * k as i32);
                root.draw(&PathElement::new(vec![(x, y), (x + 20, y)], rgb(s.colour).stroke_width(3)))?;
                let style = text(TEXT_SIZE).pos(Pos::new(HPos::Left, VPos::Center));
                root.draw(&Text::new(s.label.as_str(), (x + 26, y), style))?;
            }
            Ok(())
        })
    }
}

/// Bars with labels (e.g. failures per phase), each with its value above it.
pub fn bar_chart_svg(title: &str, y_label: &str, bars: &[(String, f64)]) -> String {
    let ymax = bars.iter().map(|b| b.1).fold(1.0, f64::max) * 1.15;
    // Bar i spans the middle 60 % of [i, i + 1]; its label sits under the axis at i + 0.5.
    let n = bars.len().max(1) as f64;
    render(|root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, title_style())
            .margin(MARGIN)
            .margin_right(LEGEND_WIDTH)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..n, 0.0..ymax)?;
        let y_format = y_format(ymax);
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .bold_line_style(GRID)
            .light_line_style(TRANSPARENT)
            .axis_style(FRAME)
            .label_style(text(TEXT_SIZE))
            .y_label_formatter(&y_format)
            .y_desc(y_label)
            .draw()?;
        let centre = |i: usize| i as f64 + 0.5;
        chart.draw_series(
            bars.iter()
                .enumerate()
                .map(|(i, (_, v))| Rectangle::new([(centre(i) - 0.3, 0.0), (centre(i) + 0.3, *v)], BAR.filled())),
        )?;
        let above = text(TEXT_SIZE).pos(Pos::new(HPos::Center, VPos::Bottom));
        chart.draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
            EmptyElement::at((centre(i), *v)) + Text::new(format!("{v:.0}"), (0, -5), above.clone())
        }))?;
        let under = text(TEXT_SIZE).pos(Pos::new(HPos::Center, VPos::Top));
        chart.draw_series(bars.iter().enumerate().map(|(i, (label, _))| {
            EmptyElement::at((centre(i), 0.0)) + Text::new(label.clone(), (0, 8), under.clone())
        }))?;
        Ok(())
    })
}

pub fn write(path: &Path, svg: &str) -> Result<()> {
    std::fs::write(path, svg).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart() -> LineChart {
        LineChart {
            title: "Fig. 5 — size".into(),
            x_label: "navigation".into(),
            y_label: "count".into(),
            series: vec![
                Series {
                    label: "a<b".into(),
                    colour: "#1d3557",
                    points: vec![(0.0, Some(1.0)), (1.0, Some(2.0)), (2.0, None), (3.0, Some(3.0)), (4.0, Some(2.0))],
                },
                Series {
                    label: "transitions".into(),
                    colour: "#e63946",
                    points: vec![(0.0, Some(4.0)), (4.0, Some(5.0))],
                },
            ],
            markers: vec![(2.5, "phase 2".into())],
            y_range: None,
        }
    }

    /// The text elements' contents (plotters writes each on its own line).
    fn texts(svg: &str) -> Vec<&str> {
        let lines: Vec<&str> = svg.lines().collect();
        lines.windows(2).filter(|w| w[0].starts_with("<text")).map(|w| w[1]).collect()
    }

    fn polylines_stroked(svg: &str, colour: &str) -> usize {
        svg.lines().filter(|l| l.starts_with("<polyline") && l.contains(&format!("stroke=\"{colour}\""))).count()
    }

    #[test]
    fn a_line_chart_has_its_title_axes_legend_and_markers() {
        let svg = chart().to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{svg}");
        let texts = texts(&svg);
        for text in ["Fig. 5 — size", "navigation", "count", "a&lt;b", "transitions", "phase 2"] {
            assert!(texts.contains(&text), "{text} missing: {svg}");
        }
        // The marker is a dashed line: several short segments in its colour.
        assert!(polylines_stroked(&svg, "#888888") > 3, "{svg}");
    }

    #[test]
    fn a_gap_splits_a_line() {
        let svg = chart().to_svg();
        // Two runs of the first series, one line for the second; each legend line is a polyline too.
        assert_eq!(polylines_stroked(&svg, "#1D3557"), 2 + 1, "{svg}");
        assert_eq!(polylines_stroked(&svg, "#E63946"), 1 + 1, "{svg}");
    }

    #[test]
    fn runs_leave_out_undefined_points() {
        let points = [(0.0, None), (1.0, Some(1.0)), (2.0, None), (3.0, None), (4.0, Some(2.0)), (5.0, Some(3.0))];
        assert_eq!(runs(&points), vec![vec![(1.0, 1.0)], vec![(4.0, 2.0), (5.0, 3.0)]]);
        assert!(runs(&[(0.0, None)]).is_empty());
    }

    #[test]
    fn a_bar_chart_has_one_bar_and_label_per_value() {
        let bars =
            vec![("phase 1 M1".to_string(), 3.0), ("phase 1 M2".to_string(), 0.0), ("phase 2 M1".to_string(), 7.0)];
        let svg = bar_chart_svg("Failures per phase", "failures", &bars);
        let drawn = svg.lines().filter(|l| l.starts_with("<rect") && l.contains("fill=\"#D62828\"")).count();
        assert_eq!(drawn, 3, "{svg}");
        let texts = texts(&svg);
        for text in ["Failures per phase", "failures", "phase 1 M1", "phase 1 M2", "phase 2 M1", "7", "0"] {
            assert!(texts.contains(&text), "{text} missing: {svg}");
        }
    }

    #[test]
    fn one_bar_and_no_bars_draw_too() {
        let one = bar_chart_svg("t", "y", &[("only".to_string(), 2.0)]);
        assert!(texts(&one).contains(&"only"), "{one}");
        let none = bar_chart_svg("t", "y", &[]);
        assert!(none.trim_end().ends_with("</svg>") && !none.contains("#D62828"), "{none}");
    }

    #[test]
    fn the_same_chart_gives_the_same_bytes() {
        assert_eq!(chart().to_svg(), chart().to_svg());
        let bars = vec![("x".to_string(), 1.0)];
        assert_eq!(bar_chart_svg("t", "y", &bars), bar_chart_svg("t", "y", &bars));
    }

    #[test]
    fn colours_are_hex() {
        assert_eq!(rgb("#1d3557"), RGBColor(0x1d, 0x35, 0x57));
        assert!(std::panic::catch_unwind(|| rgb("red")).is_err());
    }
}
