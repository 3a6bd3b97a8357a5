//! SVG pictures of a world and of a run in it: cells filled by colour with a
//! legend, mapped walls and furniture, unmapped obstacles in another colour,
//! people's paths, the true and estimated trajectories, the planned path,
//! labelled markers for events (modality switches, failures), start, goal
//! and a scale bar. Plain text output; no dependency.
//!
//! ```no_run
//! use robel::sim::{plot, World};
//! let world = World::load("config/worlds/building.toml".as_ref()).unwrap();
//! let data = plot::PlotData { start: Some([2.0, 11.0]), goal: Some([25.0, 5.0]), ..Default::default() };
//! plot::write_svg(&world, &data, "building.svg".as_ref()).unwrap();
//! ```

use std::fmt::Write;
use std::path::Path;

use crate::error::{Error, Result};
use crate::map::CellColour;

use super::shape::Shape;
use super::world::World;

/// What to draw over the world; every part may be empty.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotData {
    /// A title; the world's name when empty.
    pub title: String,
    pub trajectory_true: Vec<[f64; 2]>,
    pub trajectory_est: Vec<[f64; 2]>,
    pub planned: Vec<[f64; 2]>,
    /// Labelled markers: (x, y, label), map frame.
    pub events: Vec<(f64, f64, String)>,
    pub start: Option<[f64; 2]>,
    pub goal: Option<[f64; 2]>,
}

/// The fill colour of a cell colour.
pub fn cell_fill(c: CellColour) -> &'static str {
    match c {
        CellColour::Corridor => "#8ecae6",
        CellColour::CorridorWithLandmarks => "#3a86ff",
        CellColour::LargeDoor => "#ffb703",
        CellColour::NarrowDoor => "#fb5607",
        CellColour::ConfinedArea => "#b5e48c",
        CellColour::OpenArea => "#e9f5db",
    }
}

const WALL: &str = "#222222";
const UNMAPPED: &str = "#d00000";
const PERSON: &str = "#8338ec";
const TRUE_PATH: &str = "#1d3557";
const EST_PATH: &str = "#e76f51";
const PLANNED: &str = "#2a9d8f";
const LEGEND_W: f64 = 250.0;
const MARGIN_M: f64 = 1.0;

/// Maps the world's frame onto the picture (y up becomes y down).
struct View {
    scale: f64,
    x0: f64,
    y1: f64,
}

impl View {
    fn x(&self, x: f64) -> f64 {
        (x - self.x0 + MARGIN_M) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        (self.y1 - y + MARGIN_M) * self.scale + 30.0
    }
    fn points(&self, pts: &[[f64; 2]]) -> String {
        pts.iter().map(|p| format!("{:.1},{:.1}", self.x(p[0]), self.y(p[1]))).collect::<Vec<_>>().join(" ")
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Splits a path at non-finite points into drawable runs.
fn finite_runs(pts: &[[f64; 2]]) -> Vec<&[[f64; 2]]> {
    pts.split(|p| !p[0].is_finite() || !p[1].is_finite()).filter(|r| r.len() >= 2).collect()
}

fn shape_svg(out: &mut String, v: &View, shape: &Shape, fill: &str, stroke: &str, width: f64) {
    match shape {
        Shape::Polyline(p) => {
            let _ = writeln!(
                out,
                r#"<polyline points="{}" fill="none" stroke="{stroke}" stroke-width="{width}" stroke-linecap="round"/>"#,
                v.points(p)
            );
        }
        Shape::Polygon(p) => {
            let _ = writeln!(
                out,
                r#"<polygon points="{}" fill="{fill}" stroke="{stroke}" stroke-width="{width}"/>"#,
                v.points(p)
            );
        }
        Shape::Circle { centre, radius_m } => {
            let r = (radius_m * v.scale).max(1.5);
            let _ = writeln!(
                out,
                r#"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="{fill}" stroke="{stroke}" stroke-width="{width}"/>"#,
                v.x(centre[0]),
                v.y(centre[1])
            );
        }
    }
}

fn path_svg(out: &mut String, v: &View, pts: &[[f64; 2]], colour: &str, width: f64, dash: &str) {
    for run in finite_runs(pts) {
        let _ = writeln!(
            out,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="{width}" stroke-dasharray="{dash}" stroke-linejoin="round"/>"#,
            v.points(run)
        );
    }
}

/// The SVG text of a world and a run.
pub fn svg(world: &World, data: &PlotData) -> String {
    let b = world.map.bounds_m;
    let (w_m, h_m) = ((b[2] - b[0]).max(1.0) + 2.0 * MARGIN_M, (b[3] - b[1]).max(1.0) + 2.0 * MARGIN_M);
    let scale = (1100.0 / w_m).min(800.0 / h_m);
    let v = View { scale, x0: b[0], y1: b[3] };
    let (width, height) = (w_m * scale + LEGEND_W, (h_m * scale + 30.0).max(420.0));
    let mut o = String::new();
    let _ = writeln!(o, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let title = if data.title.is_empty() { world.name.as_str() } else { data.title.as_str() };
    let _ = writeln!(o, r#"<text x="10" y="20" font-size="16" font-weight="bold">{}</text>"#, escape(title));

    let _ = writeln!(o, r#"<g id="cells">"#);
    for c in &world.map.topology.cells {
        let _ = writeln!(
            o,
            r##"<polygon points="{}" fill="{}" fill-opacity="0.8" stroke="#999999" stroke-width="0.5"><title>{} ({})</title></polygon>"##,
            v.points(&c.polygon),
            cell_fill(c.colour),
            escape(&c.name),
            c.colour
        );
    }
    let _ = writeln!(o, "</g>\n<g id=\"people\">");
    for p in &world.people {
        if p.path.len() >= 2 {
            path_svg(&mut o, &v, &p.path, PERSON, 1.0, "2,3");
        }
        let start = p.path.first().copied().unwrap_or([0.0, 0.0]);
        let _ = writeln!(
            o,
            r#"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="none" stroke="{PERSON}" stroke-width="1.5"/>"#,
            v.x(start[0]),
            v.y(start[1]),
            p.radius_m * scale
        );
    }
    let _ = writeln!(o, "</g>\n<g id=\"mapped\">");
    for s in &world.mapped {
        shape_svg(&mut o, &v, s, "#666666", WALL, 2.0);
    }
    let _ = writeln!(o, "</g>\n<g id=\"unmapped\">");
    for ob in &world.obstacles {
        shape_svg(&mut o, &v, &ob.shape, UNMAPPED, UNMAPPED, 1.0);
    }
    let _ = writeln!(o, "</g>\n<g id=\"run\">");
    path_svg(&mut o, &v, &data.planned, PLANNED, 2.0, "6,4");
    for p in data.planned.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
        let _ = writeln!(o, r#"<circle cx="{:.1}" cy="{:.1}" r="2.5" fill="{PLANNED}"/>"#, v.x(p[0]), v.y(p[1]));
    }
    path_svg(&mut o, &v, &data.trajectory_est, EST_PATH, 1.5, "4,2");
    path_svg(&mut o, &v, &data.trajectory_true, TRUE_PATH, 2.0, "none");
    for (x, y, label) in data.events.iter().filter(|(x, y, _)| x.is_finite() && y.is_finite()) {
        let (px, py) = (v.x(*x), v.y(*y));
        let _ = writeln!(
            o,
            r##"<path d="M{:.1},{:.1} l5,-9 l-10,0 z" fill="#ff006e" stroke="black" stroke-width="0.5"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#ff006e">{}</text>"##,
            px,
            py,
            px + 6.0,
            py - 10.0,
            escape(label)
        );
    }
    if let Some(s) = data.start.filter(|s| s[0].is_finite() && s[1].is_finite()) {
        let (px, py) = (v.x(s[0]), v.y(s[1]));
        let _ = writeln!(
            o,
            r##"<circle cx="{px:.1}" cy="{py:.1}" r="7" fill="#38b000" stroke="black"/><text x="{:.1}" y="{:.1}" font-size="12" font-weight="bold">start</text>"##,
            px + 9.0,
            py + 4.0
        );
    }
    if let Some(g) = data.goal.filter(|g| g[0].is_finite() && g[1].is_finite()) {
        let (px, py) = (v.x(g[0]), v.y(g[1]));
        let _ = writeln!(
            o,
            r##"<path d="M{:.1},{:.1} l14,14 m0,-14 l-14,14" stroke="#d00000" stroke-width="3"/><text x="{:.1}" y="{:.1}" font-size="12" font-weight="bold">goal</text>"##,
            px - 7.0,
            py - 7.0,
            px + 9.0,
            py + 4.0
        );
    }
    let _ = writeln!(o, "</g>");

    // scale bar: the largest of 1, 2, 5, 10 m that fits in a fifth of the width
    let bar_m = [10.0, 5.0, 2.0, 1.0].into_iter().find(|m| m * scale <= 0.2 * w_m * scale).unwrap_or(1.0);
    let (sx, sy) = (v.x(b[0]), v.y(b[1]) + 0.6 * scale);
    let _ = writeln!(
        o,
        r#"<g id="scale"><line x1="{sx:.1}" y1="{sy:.1}" x2="{:.1}" y2="{sy:.1}" stroke="black" stroke-width="3"/><text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{bar_m} m</text></g>"#,
        sx + bar_m * scale,
        sx + 0.5 * bar_m * scale,
        sy - 5.0
    );

    // legend
    let lx = w_m * scale + 10.0;
    let mut ly = 50.0;
    let _ = writeln!(
        o,
        r#"<g id="legend" font-size="12"><text x="{lx:.0}" y="{:.0}" font-weight="bold">cells</text>"#,
        ly - 15.0
    );
    for c in CellColour::ALL {
        let _ = writeln!(
            o,
            r##"<rect x="{lx:.0}" y="{:.0}" width="18" height="12" fill="{}" stroke="#999999"/><text x="{:.0}" y="{ly:.0}">{}</text>"##,
            ly - 10.0,
            cell_fill(c),
            lx + 24.0,
            c.as_str().replace('_', " ")
        );
        ly += 18.0;
    }
    ly += 10.0;
    for (colour, dash, width, label) in [
        (WALL, "none", 3.0, "mapped walls and furniture"),
        (UNMAPPED, "none", 6.0, "obstacles not in the map"),
        (PERSON, "2,3", 1.5, "people's walks"),
        (TRUE_PATH, "none", 2.0, "true trajectory"),
        (EST_PATH, "4,2", 1.5, "estimated trajectory"),
        (PLANNED, "6,4", 2.0, "planned path"),
    ] {
        let _ = writeln!(
            o,
            r#"<line x1="{lx:.0}" y1="{:.0}" x2="{:.0}" y2="{:.0}" stroke="{colour}" stroke-width="{width}" stroke-dasharray="{dash}"/><text x="{:.0}" y="{ly:.0}">{label}</text>"#,
            ly - 4.0,
            lx + 18.0,
            ly - 4.0,
            lx + 24.0
        );
        ly += 18.0;
    }
    let _ = writeln!(
        o,
        r##"<path d="M{:.0},{:.0} l5,-9 l-10,0 z" fill="#ff006e"/><text x="{:.0}" y="{ly:.0}">event (switch, failure)</text>"##,
        lx + 9.0,
        ly,
        lx + 24.0
    );
    let _ = writeln!(o, "</g>\n</svg>");
    o
}

/// Writes the SVG of a world and a run to `path`.
pub fn write_svg(world: &World, data: &PlotData, path: &Path) -> Result<()> {
    std::fs::write(path, svg(world, data)).map_err(|e| Error::file(path, format!("cannot write SVG: {e}")))
}
