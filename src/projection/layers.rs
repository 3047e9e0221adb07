//! Stacking the projected runs into layers, in the order the nozzle takes them.

use super::order::{PathOrder, Step, tour};
use super::split::pieces;
use super::strategy::Course;
use crate::mesh::{Frame, Hit, PlanarIndex};
use glam::DVec3;

/// One conformal layer: nozzle positions in bed coordinates, path by path.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub paths: Vec<Vec<DVec3>>,
    /// The bead height laid on the way to each point, where it is not the layer height
    /// (`--fill-steps` on the first layer, from the real gap beneath).
    pub bead_heights: Option<Vec<Vec<f64>>>,
}

/// The moves between paths: how far they go, end to start in a straight line, and how many need
/// a retraction (all but those that go straight up, where one layer ends under the next's start).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Travel {
    pub length_mm: f64,
    pub retractions: usize,
}

/// Below the G-code's 3-decimal resolution: positions this close are one position on the printer.
const SAME_POSITION_MM: f64 = 1e-3;

/// Whether the nozzle can go from `from` to `to` without a travel: the same point, or straight up.
pub fn joins(from: DVec3, to: DVec3) -> bool {
    from.truncate().distance(to.truncate()) < SAME_POSITION_MM && to.z > from.z - SAME_POSITION_MM
}

impl Travel {
    fn add(&mut self, from: DVec3, to: DVec3) {
        self.length_mm += from.distance(to);
        self.retractions += usize::from(!joins(from, to));
    }
}

/// How layer k (from 1) stands off the surface: k layer heights against the projection direction
/// (the paper's way), or along the surface's normal, so a lattice keeps its thickness on slopes.
#[derive(Clone, Copy)]
pub enum Stacking<'a> {
    Direction,
    /// The index finds where an offset point comes nearer to some other part of the surface
    /// than its offset (a concave region tighter than it): there the layer is clipped.
    Normal(&'a PlanarIndex),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Stack {
    pub layers: Vec<Layer>,
    /// Points left out where a normal offset would cross itself.
    pub clipped: usize,
    /// Of the layers as ordered, from the nozzle's position before the first.
    pub travel: Travel,
    /// Of the patterns' own order, for comparison.
    pub naive_travel: Travel,
}

/// Layer k (from 1) puts the nozzle k layer heights above the surface, against the projection
/// direction. `sources[i]` holds the runs that `Course::Fresh(i)` lays down; each fresh layer is
/// ordered from where the nozzle stands.
#[allow(clippy::too_many_arguments)]
pub fn stack_layers(
    sources: &[Vec<Vec<Hit>>],
    courses: &[Course],
    frame: &Frame,
    offset: DVec3,
    layer_height: f64,
    start: DVec3,
    order: PathOrder,
    stacking: Stacking,
) -> Stack {
    let mut stack =
        Stack { layers: Vec::new(), clipped: 0, travel: Travel::default(), naive_travel: Travel::default() };
    let lift = |k: usize| offset - frame.dir * ((k + 1) as f64 * layer_height);
    let stand_off = |hit: &Hit, k: usize| -> DVec3 {
        match stacking {
            Stacking::Direction => hit.point + lift(k),
            Stacking::Normal(_) => hit.point + hit.normal.as_dvec3() * ((k + 1) as f64 * layer_height) + offset,
        }
    };
    // Whether a normal offset stays at least its own distance from every part of the surface.
    let clear = |hit: &Hit, k: usize| -> bool {
        let Stacking::Normal(index) = stacking else { return true };
        let distance = (k + 1) as f64 * layer_height;
        let p = hit.point + hit.normal.as_dvec3() * distance;
        index.distance_within(p, distance).is_none_or(|d| d >= distance - 0.01)
    };
    // (source, steps) of the previous layer, as ordered and as given.
    let mut previous: Option<(usize, Vec<Step>, Vec<Step>)> = None;
    let (mut here, mut naive_here) = (start, start);
    for (k, course) in courses.iter().enumerate() {
        let fresh = |s: usize| (s, tour(&sources[s], here - lift(k), order), tour(&sources[s], here, PathOrder::Given));
        // A plan starts with a fresh layer; one that does not starts with the first source.
        let (source, steps, naive) = match (*course, previous.take()) {
            (Course::Repeat, Some(last)) => last,
            (Course::Retrace, Some((s, steps, naive))) => (s, retrace(&steps), retrace(&naive)),
            (Course::Fresh(s), _) => fresh(s),
            (_, None) => fresh(0),
        };
        let runs = &sources[source];
        let mut paths: Vec<Vec<DVec3>> = Vec::with_capacity(steps.len());
        for step in &steps {
            let run = &runs[step.run];
            let hits: Vec<&Hit> = if step.reversed { run.iter().rev().collect() } else { run.iter().collect() };
            // Split where the offset is clipped, as at a miss.
            let placed = hits.into_iter().map(|hit| {
                let kept = clear(hit, k).then(|| stand_off(hit, k));
                stack.clipped += usize::from(kept.is_none());
                kept
            });
            pieces(placed, &mut paths);
        }
        for path in &paths {
            stack.travel.add(here, path[0]);
            here = path[path.len() - 1];
        }
        for step in &naive {
            let run = &runs[step.run];
            let (first, last) = (stand_off(&run[0], k), stand_off(&run[run.len() - 1], k));
            let (first, last) = if step.reversed { (last, first) } else { (first, last) };
            stack.naive_travel.add(naive_here, first);
            naive_here = last;
        }
        stack.layers.push(Layer { paths, bead_heights: None });
        previous = Some((source, steps, naive));
    }
    stack
}

fn retrace(steps: &[Step]) -> Vec<Step> {
    steps.iter().rev().map(|s| Step { run: s.run, reversed: !s.reversed }).collect()
}
