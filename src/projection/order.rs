//! The order of a layer's paths: nearest next, each run from whichever end is nearer, then
//! improved by 2-opt.
//!
//! The paths' ends sit in an R*-tree (rstar); each step takes the nearest end left and removes the
//! path's two ends, so a layer of n paths orders in O(n log n). Greedy tours can stray (a lattice's
//! own trails often come in a better order than nearest-next finds), so 2-opt then reverses
//! stretches of the tour while that shortens it, starting from both the greedy and the given order,
//! and the shorter result is kept: the order is never worse than the given one.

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
        PathOrder::Nearest => {
            let given = (0..runs.len()).map(|run| Step { run, reversed: false }).collect();
            let candidates = [nearest_tour(runs, from), given];
            let improved = candidates.map(|t| if t.len() <= TWO_OPT_LIMIT { two_opt(runs, from, t) } else { t });
            let [a, b] = improved;
            if travel(runs, from, &a) <= travel(runs, from, &b) { a } else { b }
        }
    }
}

/// 2-opt costs O(n²) a pass; past this many paths the greedy tour stands alone.
const TWO_OPT_LIMIT: usize = 2000;

fn entry(runs: &[Vec<Hit>], step: Step) -> DVec3 {
    let r = &runs[step.run];
    if step.reversed { r[r.len() - 1].point } else { r[0].point }
}

fn exit(runs: &[Vec<Hit>], step: Step) -> DVec3 {
    let r = &runs[step.run];
    if step.reversed { r[0].point } else { r[r.len() - 1].point }
}

/// The straight-line travel of a tour from `from`.
fn travel(runs: &[Vec<Hit>], from: DVec3, steps: &[Step]) -> f64 {
    let mut here = from;
    let mut total = 0.0;
    for &s in steps {
        total += here.distance(entry(runs, s));
        here = exit(runs, s);
    }
    total
}

/// Reverses stretches i..=j of the tour (each path in it turned round) while any such move
/// shortens the travel; the start stays at `from` and the end is free.
fn two_opt(runs: &[Vec<Hit>], from: DVec3, mut steps: Vec<Step>) -> Vec<Step> {
    let n = steps.len();
    for _pass in 0..50 {
        let mut improved = false;
        for i in 0..n {
            let before = if i == 0 { from } else { exit(runs, steps[i - 1]) };
            for j in i + 1..n {
                let (first, last) = (steps[i], steps[j]);
                let old_in = before.distance(entry(runs, first));
                let new_in = before.distance(exit(runs, last));
                let (old_out, new_out) = match steps.get(j + 1) {
                    Some(&next) => {
                        (exit(runs, last).distance(entry(runs, next)), entry(runs, first).distance(entry(runs, next)))
                    }
                    None => (0.0, 0.0),
                };
                if new_in + new_out < old_in + old_out - 1e-9 {
                    steps[i..=j].reverse();
                    steps[i..=j].iter_mut().for_each(|s| s.reversed = !s.reversed);
                    improved = true;
                }
            }
        }
        if !improved {
            break;
        }
    }
    steps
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
        points.iter().map(|p| Hit { point: DVec3::new(p[0], p[1], 0.0), normal: glam::Vec3::Z, triangle: 0 }).collect()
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
    fn two_opt_untangles_a_crossed_tour() {
        // Four unit segments on a line, given out of order: 0..1, 2..3, 1..2, 3..4.
        let runs = vec![
            run(&[[0.0, 0.0], [1.0, 0.0]]),
            run(&[[2.0, 0.0], [3.0, 0.0]]),
            run(&[[1.0, 0.0], [2.0, 0.0]]),
            run(&[[3.0, 0.0], [4.0, 0.0]]),
        ];
        let given: Vec<Step> = (0..4).map(|run| Step { run, reversed: false }).collect();
        assert_eq!(travel(&runs, DVec3::ZERO, &given), 4.0);
        let steps = tour(&runs, DVec3::ZERO, PathOrder::Nearest);
        assert_eq!(travel(&runs, DVec3::ZERO, &steps), 0.0, "{steps:?}");
    }

    #[test]
    fn closed_loops_are_taken_once() {
        let runs = vec![run(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), run(&[[5.0, 0.0], [6.0, 0.0]])];
        let steps = tour(&runs, DVec3::ZERO, PathOrder::Nearest);
        assert_eq!(steps.iter().map(|s| s.run).collect::<Vec<_>>(), [0, 1]);
    }
}
