//! Route matching with repetition factors (paper section 3.3.1): a path's
//! colour sequence matches σ_r = ⟨c1 … ck⟩ when it is ⟨c1^i1 … ck^ik⟩ with
//! every i ≥ 1.
//!
//! Both sequences are run-length encoded (equal neighbours merged). They
//! match when the runs have the same colours in the same order and each path
//! run is at least as long as the route's: a route that crosses two
//! neighbouring cells of the same colour needs at least two states of that
//! colour. The check is incremental ([`MatchProgress`]), so the goal
//! projection extends it along the shortest-path tree in O(1) per state.

use crate::map::CellColour;

/// A run of equal colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColourRun {
    pub colour: CellColour,
    pub len: usize,
}

/// Run-length encoding of a colour sequence.
pub fn colour_runs(colours: &[CellColour]) -> Vec<ColourRun> {
    let mut runs: Vec<ColourRun> = Vec::new();
    for &c in colours {
        match runs.last_mut() {
            Some(r) if r.colour == c => r.len += 1,
            _ => runs.push(ColourRun { colour: c, len: 1 }),
        }
    }
    runs
}

/// How far a path prefix has followed the route: inside run `run`, with `len`
/// states of that colour so far. `None` (from [`MatchProgress::extend`]) means
/// the prefix can no longer match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MatchProgress {
    pub run: usize,
    pub len: usize,
}

impl MatchProgress {
    /// The progress of a one-state path of colour `c`.
    pub fn start(route: &[ColourRun], c: Option<CellColour>) -> Option<Self> {
        match (route.first(), c) {
            (Some(first), Some(c)) if first.colour == c => Some(Self { run: 0, len: 1 }),
            _ => None,
        }
    }

    /// The progress after appending a state of colour `c`.
    pub fn extend(self, route: &[ColourRun], c: Option<CellColour>) -> Option<Self> {
        let c = c?;
        if route[self.run].colour == c {
            return Some(Self { run: self.run, len: self.len + 1 });
        }
        let next = route.get(self.run + 1)?;
        (self.len >= route[self.run].len && next.colour == c).then_some(Self { run: self.run + 1, len: 1 })
    }

    /// Whether the prefix is a complete match of the route.
    pub fn complete(&self, route: &[ColourRun]) -> bool {
        self.run + 1 == route.len() && self.len >= route[self.run].len
    }
}

/// Whether a whole colour sequence matches the route σ_r with repetition factors.
pub fn matches_route(path: &[Option<CellColour>], route: &[CellColour]) -> bool {
    let runs = colour_runs(route);
    let mut iter = path.iter();
    let Some(mut p) = iter.next().and_then(|&c| MatchProgress::start(&runs, c)) else { return false };
    for &c in iter {
        match p.extend(&runs, c) {
            Some(next) => p = next,
            None => return false,
        }
    }
    p.complete(&runs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use CellColour::*;

    #[test]
    fn repetition_factors_and_repeated_route_colours() {
        let route = [OpenArea, LargeDoor, Corridor];
        let ok = |p: &[CellColour]| matches_route(&p.iter().map(|&c| Some(c)).collect::<Vec<_>>(), &route);
        assert!(ok(&[OpenArea, LargeDoor, Corridor]));
        assert!(ok(&[OpenArea, OpenArea, OpenArea, LargeDoor, Corridor, Corridor]));
        assert!(!ok(&[OpenArea, Corridor]), "a colour of the route skipped");
        assert!(!ok(&[OpenArea, LargeDoor]), "incomplete");
        assert!(!ok(&[LargeDoor, Corridor]), "wrong start");
        assert!(!ok(&[OpenArea, LargeDoor, OpenArea, LargeDoor, Corridor]), "order broken");
        assert!(!matches_route(&[Some(OpenArea), None, Some(LargeDoor), Some(Corridor)], &route));
        // a route through two neighbouring corridor cells needs two corridor states
        let repeated = [Corridor, Corridor, NarrowDoor];
        let ok2 = |p: &[CellColour]| matches_route(&p.iter().map(|&c| Some(c)).collect::<Vec<_>>(), &repeated);
        assert!(!ok2(&[Corridor, NarrowDoor]));
        assert!(ok2(&[Corridor, Corridor, NarrowDoor]));
        assert!(ok2(&[Corridor, Corridor, Corridor, NarrowDoor, NarrowDoor]));
        // a route returning to a colour after another one
        let back = [OpenArea, LargeDoor, OpenArea];
        let ok3 = |p: &[CellColour]| matches_route(&p.iter().map(|&c| Some(c)).collect::<Vec<_>>(), &back);
        assert!(ok3(&[OpenArea, LargeDoor, LargeDoor, OpenArea]));
        assert!(!ok3(&[OpenArea, LargeDoor]));
        assert!(!ok3(&[OpenArea, OpenArea]));
        assert_eq!(
            colour_runs(&repeated),
            vec![ColourRun { colour: Corridor, len: 2 }, ColourRun { colour: NarrowDoor, len: 1 }]
        );
    }
}
