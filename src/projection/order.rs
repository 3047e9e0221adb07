//! The order of a layer's paths: nearest next, each run from whichever end is nearer.
//!
//! The paths' ends sit in an R*-tree (rstar); each step takes the nearest end left and removes the
//! path's two ends, so a layer of n paths orders in O(n log n).

use crate::mesh::Hit;
use glam::DVec3;
use rstar::RTree;
use rstar::primitives::GeomWithData;

/// One path of a tour, and which way it runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub run: usize,
    pub reversed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathOrder {
    /// Nearest next path, each from its nearer end.
    Nearest,
    /// As the patterns and their files give them.
    Given,
}

impl std::str::FromStr for PathOrder {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "nearest" => Ok(Self::Nearest),
            "given" => Ok(Self::Given),
            _ => Err(format!("expected nearest or given, not `{text}`")),
        }
    }
}

type End = GeomWithData<[f64; 3], Step>;

pub fn tour(runs: &[Vec<Hit>], from: DVec3, order: PathOrder) -> Vec<Step> {
    match order {
        PathOrder::Given => (0..runs.len()).map(|run| Step { run, reversed: false }).collect(),
        PathOrder::Nearest => nearest_tour(runs, from),
    }
}

fn ends(runs: &[Vec<Hit>], run: usize) -> [End; 2] {
    let at = |h: &Hit| h.point.to_array();
    let r = &runs[run];
    [End::new(at(&r[0]), Step { run, reversed: false }), End::new(at(&r[r.len() - 1]), Step { run, reversed: true })]
}

fn nearest_tour(runs: &[Vec<Hit>], from: DVec3) -> Vec<Step> {
    let mut tree = RTree::bulk_load((0..runs.len()).flat_map(|r| ends(runs, r)).collect());
    let mut here = from.to_array();
    let mut steps = Vec::with_capacity(runs.len());
    while let Some(next) = tree.nearest_neighbor(here).copied() {
        let step = next.data;
        for end in ends(runs, step.run) {
            tree.remove(&end);
        }
        let run = &runs[step.run];
        here = if step.reversed { run[0].point } else { run[run.len() - 1].point }.to_array();
        steps.push(step);
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(points: &[[f64; 2]]) -> Vec<Hit> {
        points.iter().map(|p| Hit { point: DVec3::new(p[0], p[1], 0.0), normal: DVec3::Z, triangle: 0 }).collect()
    }

    #[test]
    fn takes_the_nearest_end_next() {
        let runs =
            vec![run(&[[10.0, 0.0], [20.0, 0.0]]), run(&[[3.0, 0.0], [1.0, 0.0]]), run(&[[21.0, 0.0], [30.0, 0.0]])];
        let steps = tour(&runs, DVec3::ZERO, PathOrder::Nearest);
        let expected = [(1, true), (0, false), (2, false)].map(|(run, reversed)| Step { run, reversed });
        assert_eq!(steps, expected);
        assert_eq!(tour(&runs, DVec3::ZERO, PathOrder::Given).len(), 3);
        assert_eq!("given".parse(), Ok(PathOrder::Given));
    }

    #[test]
    fn closed_loops_are_taken_once() {
        let runs = vec![run(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), run(&[[5.0, 0.0], [6.0, 0.0]])];
        let steps = tour(&runs, DVec3::ZERO, PathOrder::Nearest);
        assert_eq!(steps.iter().map(|s| s.run).collect::<Vec<_>>(), [0, 1]);
    }
}
