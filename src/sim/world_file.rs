//! The world file format (TOML, documented in docs/world.md): its serde
//! schema, validation with errors that name the file, line and column, key
//! and what was expected, and `base` inheritance (a world that reuses
//! another world's map and adds obstacles or people).

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::device::RobotSpec;
use crate::error::{line_col, parse_toml, read_file, Error, Result};
use crate::map::{Cell, CellColour, Edge, Map, Segment, Topology};

use super::encoders::EncoderSpec;
use super::laser::LaserSpec;
use super::person::PersonSpec;
use super::shape::{bounds_of, polygon_area, polygon_centroid, Shape};
use super::world::{Obstacle, World};

/// How many `base` links a world may follow (a longer chain is a cycle or a mistake).
const MAX_BASE_DEPTH: usize = 8;

/// Largest gap between two cells an edge may join, metres.
const EDGE_TOUCH_TOLERANCE_M: f64 = 0.05;

type Points = Vec<[f64; 2]>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    name: String,
    base: Option<Spanned<String>>,
    robot: Option<Spanned<RobotSpec>>,
    laser: Option<Spanned<LaserSpec>>,
    encoders: Option<Spanned<EncoderSpec>>,
    walls: Option<Spanned<Vec<Spanned<ShapeFile>>>>,
    #[serde(default)]
    obstacles: Vec<Spanned<ShapeFile>>,
    #[serde(default)]
    people: Vec<Spanned<PersonFile>>,
    cells: Option<Spanned<Vec<Spanned<CellFile>>>>,
    edges: Option<Spanned<Vec<Spanned<EdgeFile>>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShapeFile {
    #[serde(default)]
    label: String,
    polyline: Option<Points>,
    polygon: Option<Points>,
    #[serde(rename = "box")]
    rect: Option<BoxFile>,
    circle: Option<CircleFile>,
    row: Option<RowFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxFile {
    centre: [f64; 2],
    size: [f64; 2],
    #[serde(default)]
    angle_deg: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CircleFile {
    centre: [f64; 2],
    radius_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RowFile {
    from: [f64; 2],
    to: [f64; 2],
    count: usize,
    size: [f64; 2],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PersonFile {
    path: Points,
    #[serde(default = "default_person_speed")]
    speed_mps: f64,
    #[serde(default = "default_person_radius")]
    radius_m: f64,
    #[serde(default = "default_person_pause")]
    pause_s: f64,
    #[serde(default)]
    start_m: f64,
}

fn default_person_speed() -> f64 {
    1.0
}
fn default_person_radius() -> f64 {
    0.25
}
fn default_person_pause() -> f64 {
    2.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CellFile {
    name: String,
    colour: Spanned<String>,
    polygon: Spanned<Points>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EdgeFile {
    between: [String; 2],
    length_m: Option<f64>,
    #[serde(default = "default_ease")]
    ease: f64,
}

fn default_ease() -> f64 {
    1.0
}

/// Builds errors located in one file's text.
struct Locator<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Locator<'_> {
    fn err(&self, span: Range<usize>, key: &str, message: impl std::fmt::Display) -> Error {
        let (line, col) = line_col(self.text, span.start);
        Error::file(self.path, format!("line {line}, column {col}: key `{key}`: {message}"))
    }
}

fn finite_points(loc: &Locator, span: &Range<usize>, key: &str, pts: &[[f64; 2]]) -> Result<()> {
    match pts.iter().find(|p| !p[0].is_finite() || !p[1].is_finite()) {
        Some(p) => Err(loc.err(span.clone(), key, format!("expected finite coordinates, found {p:?}"))),
        None => Ok(()),
    }
}

fn positive(loc: &Locator, span: &Range<usize>, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(loc.err(span.clone(), key, format!("expected a positive number, found {v}")))
    }
}

fn non_negative(loc: &Locator, span: &Range<usize>, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(loc.err(span.clone(), key, format!("expected a number >= 0, found {v}")))
    }
}

/// The shapes one `[[walls]]` or `[[obstacles]]` entry stands for.
fn shapes_of(loc: &Locator, entry: &Spanned<ShapeFile>, key: &str) -> Result<Vec<Shape>> {
    let span = entry.span();
    let f = entry.get_ref();
    let given: Vec<&str> = [
        (f.polyline.is_some(), "polyline"),
        (f.polygon.is_some(), "polygon"),
        (f.rect.is_some(), "box"),
        (f.circle.is_some(), "circle"),
        (f.row.is_some(), "row"),
    ]
    .iter()
    .filter(|(g, _)| *g)
    .map(|(_, n)| *n)
    .collect();
    if given.len() != 1 {
        return Err(loc.err(
            span,
            key,
            format!("expected exactly one of polyline, polygon, box, circle, row; found {}", given_list(&given)),
        ));
    }
    let sub = |k: &str| format!("{key}.{k}");
    if let Some(p) = &f.polyline {
        finite_points(loc, &span, &sub("polyline"), p)?;
        if p.len() < 2 {
            return Err(loc.err(span, &sub("polyline"), format!("expected at least 2 points, found {}", p.len())));
        }
        return Ok(vec![Shape::Polyline(p.clone())]);
    }
    if let Some(p) = &f.polygon {
        return polygon(loc, &span, &sub("polygon"), p).map(|p| vec![Shape::Polygon(p)]);
    }
    if let Some(b) = &f.rect {
        finite_points(loc, &span, &sub("box.centre"), &[b.centre])?;
        positive(loc, &span, &sub("box.size"), b.size[0])?;
        positive(loc, &span, &sub("box.size"), b.size[1])?;
        if !b.angle_deg.is_finite() {
            return Err(loc.err(span, &sub("box.angle_deg"), "expected a finite angle in degrees"));
        }
        return Ok(vec![Shape::rectangle(b.centre, b.size, b.angle_deg.to_radians())]);
    }
    if let Some(c) = &f.circle {
        finite_points(loc, &span, &sub("circle.centre"), &[c.centre])?;
        positive(loc, &span, &sub("circle.radius_m"), c.radius_m)?;
        return Ok(vec![Shape::Circle { centre: c.centre, radius_m: c.radius_m }]);
    }
    let r = f.row.as_ref().expect("one shape key is given");
    finite_points(loc, &span, &sub("row"), &[r.from, r.to])?;
    positive(loc, &span, &sub("row.size"), r.size[0])?;
    positive(loc, &span, &sub("row.size"), r.size[1])?;
    if r.count == 0 {
        return Err(loc.err(span, &sub("row.count"), "expected at least 1 box"));
    }
    let angle = (r.to[1] - r.from[1]).atan2(r.to[0] - r.from[0]);
    Ok((0..r.count)
        .map(|i| {
            let t = if r.count == 1 { 0.0 } else { i as f64 / (r.count - 1) as f64 };
            let c = [r.from[0] + t * (r.to[0] - r.from[0]), r.from[1] + t * (r.to[1] - r.from[1])];
            Shape::rectangle(c, r.size, angle)
        })
        .collect())
}

fn given_list(given: &[&str]) -> String {
    if given.is_empty() {
        "none".to_string()
    } else {
        given.join(" and ")
    }
}

/// A validated polygon: at least 3 finite points, not repeating its first, with an area.
fn polygon(loc: &Locator, span: &Range<usize>, key: &str, p: &[[f64; 2]]) -> Result<Points> {
    finite_points(loc, span, key, p)?;
    let mut v = p.to_vec();
    if v.len() > 1 && v.first() == v.last() {
        v.pop();
    }
    if v.len() < 3 {
        return Err(loc.err(span.clone(), key, format!("expected a polygon of at least 3 points, found {}", v.len())));
    }
    if polygon_area(&v).abs() < 1e-9 {
        return Err(loc.err(span.clone(), key, "expected a polygon with a non-zero area"));
    }
    Ok(v)
}

fn check_robot(loc: &Locator, r: &Spanned<RobotSpec>) -> Result<()> {
    let s = r.get_ref();
    let span = r.span();
    for (k, v) in [
        ("radius_m", s.radius_m),
        ("wheel_base_m", s.wheel_base_m),
        ("max_v_mps", s.max_v_mps),
        ("max_omega_radps", s.max_omega_radps),
        ("max_accel_mps2", s.max_accel_mps2),
        ("max_angular_accel_radps2", s.max_angular_accel_radps2),
        ("laser_range_max_m", s.laser_range_max_m),
    ] {
        positive(loc, &span, &format!("robot.{k}"), v)?;
    }
    Ok(())
}

fn check_laser(loc: &Locator, l: &Spanned<LaserSpec>) -> Result<()> {
    let (s, span) = (l.get_ref(), l.span());
    non_negative(loc, &span, "laser.range_sigma_m", s.range_sigma_m)?;
    positive(loc, &span, "laser.scan_rate_hz", s.scan_rate_hz)?;
    if !(0.0..1.0).contains(&s.dropout_probability) {
        return Err(loc.err(
            span,
            "laser.dropout_probability",
            format!("expected a probability in [0, 1), found {}", s.dropout_probability),
        ));
    }
    Ok(())
}

fn check_encoders(loc: &Locator, e: &Spanned<EncoderSpec>) -> Result<()> {
    let (s, span) = (e.get_ref(), e.span());
    for (k, v) in [("left_scale_error", s.left_scale_error), ("right_scale_error", s.right_scale_error)] {
        if !(v.is_finite() && v.abs() < 0.5) {
            return Err(loc.err(
                span.clone(),
                &format!("encoders.{k}"),
                format!("expected a relative error in (-0.5, 0.5), found {v}"),
            ));
        }
    }
    non_negative(loc, &span, "encoders.slip_sigma_m_per_sqrt_m", s.slip_sigma_m_per_sqrt_m)?;
    non_negative(loc, &span, "encoders.turn_slip_sigma_m_per_sqrt_rad", s.turn_slip_sigma_m_per_sqrt_rad)?;
    Ok(())
}

fn person(loc: &Locator, entry: &Spanned<PersonFile>, key: &str) -> Result<PersonSpec> {
    let (f, span) = (entry.get_ref(), entry.span());
    finite_points(loc, &span, &format!("{key}.path"), &f.path)?;
    if f.path.is_empty() {
        return Err(loc.err(span, &format!("{key}.path"), "expected at least 1 point"));
    }
    positive(loc, &span, &format!("{key}.speed_mps"), f.speed_mps)?;
    positive(loc, &span, &format!("{key}.radius_m"), f.radius_m)?;
    non_negative(loc, &span, &format!("{key}.pause_s"), f.pause_s)?;
    non_negative(loc, &span, &format!("{key}.start_m"), f.start_m)?;
    Ok(PersonSpec {
        path: f.path.clone(),
        speed_mps: f.speed_mps,
        radius_m: f.radius_m,
        pause_s: f.pause_s,
        start_m: f.start_m,
    })
}

/// The smallest distance between the boundaries of two polygons, metres.
fn polygon_gap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let edges =
        |p: &[[f64; 2]]| -> Vec<Segment> { (0..p.len()).map(|i| Segment::new(p[i], p[(i + 1) % p.len()])).collect() };
    let (ea, eb) = (edges(a), edges(b));
    let from_a = a.iter().flat_map(|v| eb.iter().map(move |s| s.distance_to(v[0], v[1])));
    let from_b = b.iter().flat_map(|v| ea.iter().map(move |s| s.distance_to(v[0], v[1])));
    from_a.chain(from_b).fold(f64::INFINITY, f64::min)
}

fn topology(
    loc: &Locator,
    cells: &Spanned<Vec<Spanned<CellFile>>>,
    edges: Option<&Spanned<Vec<Spanned<EdgeFile>>>>,
) -> Result<Topology> {
    if cells.get_ref().is_empty() {
        return Err(loc.err(cells.span(), "cells", "expected at least one cell"));
    }
    let mut topo = Topology::default();
    for (i, c) in cells.get_ref().iter().enumerate() {
        let f = c.get_ref();
        let key = format!("cells[{i}]");
        let colour: CellColour =
            f.colour.get_ref().parse().map_err(|m| loc.err(f.colour.span(), &format!("{key}.colour"), m))?;
        let poly = polygon(loc, &f.polygon.span(), &format!("{key}.polygon"), f.polygon.get_ref())?;
        if topo.cell_index(&f.name).is_some() {
            return Err(loc.err(
                c.span(),
                &format!("{key}.name"),
                format!("expected a unique cell name, found \"{}\" twice", f.name),
            ));
        }
        topo.cells.push(Cell { name: f.name.clone(), colour, polygon: poly });
    }
    for (i, e) in edges.map(|e| e.get_ref().as_slice()).unwrap_or_default().iter().enumerate() {
        let (f, span) = (e.get_ref(), e.span());
        let key = format!("edges[{i}]");
        let index = |name: &str| {
            topo.cell_index(name).ok_or_else(|| {
                loc.err(
                    span.clone(),
                    &format!("{key}.between"),
                    format!("expected the name of a cell, found \"{name}\""),
                )
            })
        };
        let (a, b) = (index(&f.between[0])?, index(&f.between[1])?);
        if a == b {
            return Err(loc.err(span, &format!("{key}.between"), "expected two different cells"));
        }
        let (pa, pb) = (&topo.cells[a].polygon, &topo.cells[b].polygon);
        let gap = polygon_gap(pa, pb);
        if gap > EDGE_TOUCH_TOLERANCE_M {
            return Err(loc.err(
                span,
                &format!("{key}.between"),
                format!(
                    "expected cells that touch; \"{}\" and \"{}\" are {gap:.2} m apart",
                    f.between[0], f.between[1]
                ),
            ));
        }
        let length_m = match f.length_m {
            Some(l) => {
                positive(loc, &span, &format!("{key}.length_m"), l)?;
                l
            }
            None => {
                let (ca, cb) = (polygon_centroid(pa), polygon_centroid(pb));
                (ca[0] - cb[0]).hypot(ca[1] - cb[1])
            }
        };
        if !(f.ease.is_finite() && f.ease > 0.0 && f.ease <= 1.0) {
            return Err(loc.err(
                span,
                &format!("{key}.ease"),
                format!("expected a number in (0, 1], found {}", f.ease),
            ));
        }
        topo.edges.push(Edge { a, b, length_m, ease: f.ease });
    }
    Ok(topo)
}

/// Parses a world file's text; `depth` counts the `base` links followed so far.
pub(super) fn parse(path: &Path, text: &str, depth: usize) -> Result<World> {
    let loc = Locator { path, text };
    let file: WorldFile = parse_toml(path, text)?;

    let mut obstacles = Vec::new();
    for (i, o) in file.obstacles.iter().enumerate() {
        let label = o.get_ref().label.clone();
        for shape in shapes_of(&loc, o, &format!("obstacles[{i}]"))? {
            obstacles.push(Obstacle { label: label.clone(), shape });
        }
    }
    let people = file
        .people
        .iter()
        .enumerate()
        .map(|(i, p)| person(&loc, p, &format!("people[{i}]")))
        .collect::<Result<Vec<_>>>()?;
    if let Some(r) = &file.robot {
        check_robot(&loc, r)?;
    }
    if let Some(l) = &file.laser {
        check_laser(&loc, l)?;
    }
    if let Some(e) = &file.encoders {
        check_encoders(&loc, e)?;
    }
    let robot = file.robot.map(|r| r.into_inner());
    let laser = file.laser.map(|l| l.into_inner());
    let encoders = file.encoders.map(|e| e.into_inner());

    if let Some(base) = &file.base {
        for (given, key) in [
            (file.walls.as_ref().map(|w| w.span()), "walls"),
            (file.cells.as_ref().map(|c| c.span()), "cells"),
            (file.edges.as_ref().map(|e| e.span()), "edges"),
        ] {
            if let Some(span) = given {
                return Err(loc.err(span, key, "expected none: a world with `base` takes its map from the base world"));
            }
        }
        if depth >= MAX_BASE_DEPTH {
            return Err(loc.err(
                base.span(),
                "base",
                format!("expected at most {MAX_BASE_DEPTH} nested bases (is there a cycle?)"),
            ));
        }
        let base_path = path.parent().unwrap_or(Path::new(".")).join(base.get_ref());
        let base_text = read_file(&base_path)
            .map_err(|e| loc.err(base.span(), "base", format!("expected a readable world file: {e}")))?;
        let b = parse(&base_path, &base_text, depth + 1)?;
        let mut all_obstacles = b.obstacles;
        all_obstacles.extend(obstacles);
        let mut all_people = b.people;
        all_people.extend(people);
        let settings = (robot.unwrap_or(b.robot), laser.unwrap_or(b.laser), encoders.unwrap_or(b.encoders));
        return Ok(World::assemble(
            file.name,
            path.to_path_buf(),
            b.map,
            settings,
            b.mapped,
            all_obstacles,
            all_people,
        ));
    }

    let walls = file
        .walls
        .as_ref()
        .ok_or_else(|| Error::file(path, "key `walls`: expected [[walls]] entries (or a `base` world)"))?;
    let cells = file
        .cells
        .as_ref()
        .ok_or_else(|| Error::file(path, "key `cells`: expected [[cells]] entries (or a `base` world)"))?;
    let mut mapped = Vec::new();
    for (i, w) in walls.get_ref().iter().enumerate() {
        mapped.extend(shapes_of(&loc, w, &format!("walls[{i}]"))?);
    }
    let topology = topology(&loc, cells, file.edges.as_ref())?;
    let segments: Vec<Segment> = mapped.iter().flat_map(|s| s.segments()).map(|(a, b)| Segment::new(a, b)).collect();
    let mut points: Vec<[f64; 2]> = segments.iter().flat_map(|s| [s.a, s.b]).collect();
    points.extend(topology.cells.iter().flat_map(|c| c.polygon.iter().copied()));
    let map = Map { walls: segments, topology, bounds_m: bounds_of(&points) };
    let settings = (robot.unwrap_or_default(), laser.unwrap_or_default(), encoders.unwrap_or_default());
    Ok(World::assemble(file.name, path.to_path_buf(), map, settings, mapped, obstacles, people))
}
