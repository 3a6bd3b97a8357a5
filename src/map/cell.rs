//! Topological cells: polygons of the free space with a navigation colour.

use std::fmt;
use std::str::FromStr;

/// The navigation features of a cell, as in the paper (section 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellColour {
    Corridor,
    CorridorWithLandmarks,
    LargeDoor,
    NarrowDoor,
    ConfinedArea,
    OpenArea,
}

impl CellColour {
    pub const ALL: [CellColour; 6] = [
        CellColour::Corridor,
        CellColour::CorridorWithLandmarks,
        CellColour::LargeDoor,
        CellColour::NarrowDoor,
        CellColour::ConfinedArea,
        CellColour::OpenArea,
    ];

    /// The name used in world files and automaton exports.
    pub fn as_str(&self) -> &'static str {
        match self {
            CellColour::Corridor => "corridor",
            CellColour::CorridorWithLandmarks => "corridor_with_landmarks",
            CellColour::LargeDoor => "large_door",
            CellColour::NarrowDoor => "narrow_door",
            CellColour::ConfinedArea => "confined_area",
            CellColour::OpenArea => "open_area",
        }
    }
}

impl fmt::Display for CellColour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for CellColour {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        CellColour::ALL.iter().copied().find(|c| c.as_str() == s).ok_or_else(|| {
            let names: Vec<&str> = CellColour::ALL.iter().map(|c| c.as_str()).collect();
            format!("expected one of {}, found \"{s}\"", names.join(", "))
        })
    }
}

/// Crossing-number point-in-polygon test (vertices in either orientation;
/// boundary points may go either way).
pub fn polygon_contains(p: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let mut j = p.len().wrapping_sub(1);
    for i in 0..p.len() {
        let (xi, yi, xj, yj) = (p[i][0], p[i][1], p[j][0], p[j][1]);
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// A named convex or concave polygon of the free space.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub name: String,
    pub colour: CellColour,
    /// Vertices in order (either orientation), map frame, metres.
    pub polygon: Vec<[f64; 2]>,
}

impl Cell {
    /// Point-in-polygon (crossing number; boundary points may go either way).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        polygon_contains(&self.polygon, x, y)
    }

    /// The centroid of the polygon's vertices (a point to aim at), metres.
    pub fn centre(&self) -> [f64; 2] {
        let n = self.polygon.len().max(1) as f64;
        let (sx, sy) = self.polygon.iter().fold((0.0, 0.0), |(sx, sy), v| (sx + v[0], sy + v[1]));
        [sx / n, sy / n]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_names_round_trip_and_bad_ones_are_named() {
        for c in CellColour::ALL {
            assert_eq!(c.as_str().parse::<CellColour>().unwrap(), c);
        }
        let err = "hallway".parse::<CellColour>().unwrap_err();
        assert!(err.contains("hallway") && err.contains("open_area"));
    }

    #[test]
    fn point_in_square() {
        let c = Cell {
            name: "a".into(),
            colour: CellColour::OpenArea,
            polygon: vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]],
        };
        assert!(c.contains(1.0, 1.0));
        assert!(!c.contains(3.0, 1.0));
    }
}
