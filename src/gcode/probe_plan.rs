//! A program that probes a part already on the bed at well-spread points of its top, whose
//! console output is the probes file `print --register` fits the part's pose to.

use crate::mesh::register::{Near, Pose};
use crate::mesh::{Frame, Mesh, PlanarIndex};
use glam::{DVec2, DVec3};

/// The firmware's probing command: Marlin's `G30 X Y` probes there and prints
/// `Bed X: … Y: … Z: …`; Klipper's `PROBE` probes where the probe stands and prints
/// `probe at X,Y is z=Z`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Firmware {
    Marlin,
    Klipper,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    pub near: Near,
    pub points: usize,
    /// How far above the part's highest point the head travels between points, mm.
    pub clearance: f64,
    pub firmware: Firmware,
    /// Where the probe's tip is from the nozzle (Klipper's `[probe] x_offset, y_offset`): the
    /// nozzle goes there less it. Marlin's G30 allows for its own.
    pub probe_offset: DVec2,
    /// mm/s between points.
    pub travel_speed: f64,
    /// The build volume's X and Y, from the origin, where known: every point must lie inside.
    pub bed: Option<([f64; 3], [f64; 3])>,
    /// Home first (`G28`): where a probe homes Z at the bed's centre, only with the part off it.
    pub home: bool,
}

/// The plan: its points (bed coordinates, Z where the part's top is as placed near `near`), and
/// the program.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbePlan {
    pub points: Vec<DVec3>,
    /// The height every move between points keeps to.
    pub travel_z: f64,
    pub gcode: String,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("only {found} point(s) of the part's top, placed there, are level enough to probe (under 30°) and away from its edges: a pose needs 4")]
    TooFewPoints { found: usize },
    #[error("--points must be from 4 to 64, not {0}")]
    PointCount(usize),
}

/// Steepest top a probe is sent to: a touch probe slides on steeper ones.
const MAX_SLOPE_DEG: f64 = 30.0;
/// How far from a point its neighbours must be on the top too: the probe is not sent to edges.
const EDGE_MARGIN: f64 = 1.0;

/// The plan for `mesh` resting on the bed with its footprint's centre at `options.near`.
///
/// ```
/// use conformal::gcode::probe_plan::{Firmware, PlanOptions, plan};
/// let root = env!("CARGO_MANIFEST_DIR");
/// let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
/// let near = conformal::mesh::register::Near { centre: glam::DVec2::new(117.5, 117.5), turn_deg: Some(30.0) };
/// let options = PlanOptions { near, points: 10, clearance: 5.0, firmware: Firmware::Klipper,
///     probe_offset: glam::DVec2::ZERO, travel_speed: 100.0, bed: None, home: false };
/// let plan = plan(&mesh, &options).unwrap();
/// assert_eq!((plan.points.len(), plan.gcode.matches("\nPROBE\n").count()), (10, 10));
/// assert!(plan.travel_z >= 14.0 + 5.0);
/// ```
pub fn plan(mesh: &Mesh, options: &PlanOptions) -> Result<ProbePlan, PlanError> {
    if !(4..=64).contains(&options.points) {
        return Err(PlanError::PointCount(options.points));
    }
    let turn_deg = options.near.turn_deg.unwrap_or(0.0);
    let turned = mesh.turned(turn_deg);
    let Some(bounds) = turned.bounds() else { return Err(PlanError::TooFewPoints { found: 0 }) };
    let shift = options.near.centre - bounds.center().truncate();
    let pose = Pose { turn_deg, offset: shift.extend(-bounds.min.z) };
    let index = PlanarIndex::build(&turned, Frame::new(DVec3::NEG_Z).expect("a unit axis"));
    let candidates = candidates(&index, bounds.min.truncate(), bounds.max.truncate(), pose.offset, options);
    let size = (bounds.max - bounds.min).truncate().max_element();
    let points = spread(&candidates, options.points, (0.05 * size).max(2.0), (0.01 * size).max(0.5));
    if points.len() < 4 {
        return Err(PlanError::TooFewPoints { found: points.len() });
    }
    let travel_z = bounds.max.z + pose.offset.z + options.clearance;
    let gcode = program(&points, travel_z, options);
    Ok(ProbePlan { points, travel_z, gcode })
}

/// Points of the top worth probing, bed coordinates: on a gentle slope, their neighbours a
/// margin away on it too, inside the bed.
fn candidates(index: &PlanarIndex, lo: DVec2, hi: DVec2, offset: DVec3, options: &PlanOptions) -> Vec<DVec3> {
    let step = ((hi - lo).max_element() / 48.0).max(0.5);
    let level = MAX_SLOPE_DEG.to_radians().cos();
    let (nx, ny) = (((hi.x - lo.x) / step) as usize + 1, ((hi.y - lo.y) / step) as usize + 1);
    let mut found = Vec::new();
    for k in 0..nx * ny {
        let q = lo + DVec2::new((k % nx) as f64 + 0.5, (k / nx) as f64 + 0.5) * step;
        let Some(hit) = index.first_hit(q) else { continue };
        if f64::from(hit.normal.z) < level {
            continue;
        }
        let around = [DVec2::X, DVec2::NEG_X, DVec2::Y, DVec2::NEG_Y].map(|d| index.first_hit(q + d * EDGE_MARGIN));
        let smooth = around.iter().all(|h| h.is_some_and(|h| (h.point.z - hit.point.z).abs() <= EDGE_MARGIN));
        let at = hit.point + offset;
        let inside = options.bed.is_none_or(|(min, max)| (0..2).all(|i| at[i] >= min[i] && at[i] <= max[i]));
        if smooth && inside {
            found.push(at);
        }
    }
    found
}

/// `count` of `candidates`, each next the farthest from those chosen, none within `apart` of
/// another or `off_line` of the line through two others: spread over the footprint, no three
/// in a line.
fn spread(candidates: &[DVec3], count: usize, apart: f64, off_line: f64) -> Vec<DVec3> {
    let Some(mean) = (!candidates.is_empty()).then(|| candidates.iter().sum::<DVec3>() / candidates.len() as f64) else {
        return Vec::new();
    };
    let xy = |p: &DVec3| p.truncate();
    let first = candidates.iter().max_by(|a, b| xy(a).distance(xy(&mean)).total_cmp(&xy(b).distance(xy(&mean))));
    let mut chosen: Vec<DVec3> = first.copied().into_iter().collect();
    while chosen.len() < count {
        let in_line = |p: &DVec3| {
            chosen.iter().enumerate().any(|(i, a)| {
                chosen[i + 1..].iter().any(|b| {
                    let (a, b, p) = (xy(a), xy(b), xy(p));
                    let along = b - a;
                    along.length() > 0.0 && (p - a).perp_dot(along).abs() / along.length() < off_line
                })
            })
        };
        let next = candidates
            .iter()
            .filter(|p| chosen.iter().all(|c| xy(c).distance(xy(p)) >= apart) && !in_line(p))
            .max_by(|a, b| {
                let nearest = |p: &DVec3| chosen.iter().map(|c| xy(c).distance(xy(p))).fold(f64::INFINITY, f64::min);
                nearest(a).total_cmp(&nearest(b))
            });
        match next {
            Some(p) => chosen.push(*p),
            None => break,
        }
    }
    chosen
}

/// The program: up to the travel height first, then each point in turn.
fn program(points: &[DVec3], travel_z: f64, options: &PlanOptions) -> String {
    let feed = options.travel_speed * 60.0;
    let mut g = String::new();
    let firmware = match options.firmware {
        Firmware::Marlin => "Marlin (G30)",
        Firmware::Klipper => "Klipper (PROBE)",
    };
    g.push_str(&format!(
        "; conformal probe-plan: {} points on the part's top, for {firmware}\n\
         ; Run it with the part on the bed; save the printer's console output: it is the probes file\n\
         ; for `conformal print --register`.\n",
        points.len()
    ));
    for (i, p) in points.iter().enumerate() {
        g.push_str(&format!("; point {}: X{:.3} Y{:.3}, the top expected at Z{:.3}\n", i + 1, p.x, p.y, p.z));
    }
    if options.home {
        g.push_str("G28 ; home, with the part off the bed if the probe homes Z at its centre\n");
    } else {
        g.push_str("; the printer must be homed (G28) before the part goes on the bed: a probe homing Z at the bed's centre would touch the part\n");
    }
    g.push_str("G90\n");
    g.push_str(&format!("G0 Z{travel_z:.3} F600 ; above the part before any move across it\n"));
    for p in points {
        let nozzle = p.truncate() - options.probe_offset;
        g.push_str(&format!("G0 X{:.3} Y{:.3} F{feed:.0}\n", nozzle.x, nozzle.y));
        match options.firmware {
            Firmware::Marlin => g.push_str(&format!("G30 X{:.3} Y{:.3}\n", p.x, p.y)),
            Firmware::Klipper => g.push_str("PROBE\n"),
        }
        g.push_str(&format!("G0 Z{travel_z:.3} F600\n"));
    }
    g
}
