//! A program that probes a part already on the bed at well-spread points of its top, whose
//! console output is the probes file `print --register` fits the part's pose to.

use crate::gcode::mandrel::Bed;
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
    /// The build volume, where known: every point must lie inside.
    pub bed: Option<Bed>,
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
    #[error(
        "only {found} point(s) of the part's top, placed there, are level enough to probe (under 30°) and away from its edges: a pose needs 4"
    )]
    TooFewPoints { found: usize },
    #[error("--points must be from 4 to 64, not {0}")]
    PointCount(usize),
    #[error("the part placed there spans X{:.1}..{:.1} Y{:.1}..{:.1}, off the bed's X{:.1}..{:.1} Y{:.1}..{:.1}: check --near", lo[0], hi[0], lo[1], hi[1], bed.min[0], bed.max[0], bed.min[1], bed.max[1])]
    OutsideBed { lo: [f64; 2], hi: [f64; 2], bed: Bed },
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
    let (Some(own), turned) = (mesh.bounds(), mesh.turned(turn_deg)) else {
        return Err(PlanError::TooFewPoints { found: 0 });
    };
    let bounds = turned.bounds().expect("the same triangles");
    // `near` is where the middle of the mesh's own box lands, as registration reads it.
    let middle = glam::DMat2::from_angle(turn_deg.to_radians()) * own.center().truncate();
    let pose = Pose { turn_deg, offset: (options.near.centre - middle).extend(-bounds.min.z) };
    let (lo, hi) = ((bounds.min + pose.offset).truncate(), (bounds.max + pose.offset).truncate());
    if let Some(bed) = options.bed.filter(|b| lo.x < b.min[0] || lo.y < b.min[1] || hi.x > b.max[0] || hi.y > b.max[1])
    {
        return Err(PlanError::OutsideBed { lo: lo.to_array(), hi: hi.to_array(), bed });
    }
    let index = PlanarIndex::build(&turned, Frame::new(DVec3::NEG_Z).expect("a unit axis"));
    let candidates = candidates(&index, bounds.min.truncate(), bounds.max.truncate(), pose.offset, options);
    // Apart by a twentieth of the part's length, off each other's lines by a fiftieth of its
    // width: a long thin top still takes its points.
    let extent = (own.max - own.min).truncate();
    let (apart, off_line) = ((0.05 * extent.max_element()).max(2.0), (0.02 * extent.min_element()).max(0.5));
    let points = spread(&candidates, options.points, apart, off_line);
    if points.len() < 4 {
        return Err(PlanError::TooFewPoints { found: points.len() });
    }
    let travel_z = bounds.max.z + pose.offset.z + options.clearance;
    let gcode = program(&points, travel_z, options);
    Ok(ProbePlan { points, travel_z, gcode })
}

/// A point of the top worth probing, bed coordinates, and the top's slope there.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    at: DVec3,
    slope: DVec2,
}

/// Points of the top worth probing: on a gentle slope, their neighbours a margin away on it too,
/// inside the bed.
fn candidates(index: &PlanarIndex, lo: DVec2, hi: DVec2, offset: DVec3, options: &PlanOptions) -> Vec<Candidate> {
    let step = ((hi - lo).max_element() / 120.0).max(0.25);
    let level = MAX_SLOPE_DEG.to_radians().cos();
    let (nx, ny) = (((hi.x - lo.x) / step) as usize + 1, ((hi.y - lo.y) / step) as usize + 1);
    let mut found = Vec::new();
    for k in 0..nx * ny {
        let q = lo + DVec2::new((k % nx) as f64 + 0.5, (k / nx) as f64 + 0.5) * step;
        let Some(hit) = index.first_hit(q) else { continue };
        let n = hit.normal.as_dvec3();
        if n.z < level {
            continue;
        }
        let around = [DVec2::X, DVec2::NEG_X, DVec2::Y, DVec2::NEG_Y].map(|d| index.first_hit(q + d * EDGE_MARGIN));
        let smooth = around.iter().all(|h| h.is_some_and(|h| (h.point.z - hit.point.z).abs() <= EDGE_MARGIN));
        let at = hit.point + offset;
        let inside = options.bed.is_none_or(|b| (0..2).all(|i| at[i] >= b.min[i] && at[i] <= b.max[i]));
        if smooth && inside {
            found.push(Candidate { at, slope: DVec2::new(-n.x / n.z, -n.y / n.z) });
        }
    }
    found
}

/// What a probe at `c` tells of the pose: how its height changes with a turn about `centre` and
/// with each shift (the row of the fit's derivatives).
fn row(c: &Candidate, centre: DVec2) -> [f64; 4] {
    let arm = c.at.truncate() - centre;
    [c.slope.dot(arm.perp()), c.slope.x, c.slope.y, 1.0]
}

/// `count` of `candidates`, none within `apart` of another or `off_line` of the line through two
/// others (no three in a line), the first the farthest from their middle, each next the one
/// farthest from the others that tells most of the pose they leave loose (its distance times the
/// root of its leverage, rᵀ(Σ rrᵀ)⁻¹r): spread over the top, and pinning the turn and the shift.
fn spread(candidates: &[Candidate], count: usize, apart: f64, off_line: f64) -> Vec<DVec3> {
    let Some(mean) =
        (!candidates.is_empty()).then(|| candidates.iter().map(|c| c.at).sum::<DVec3>() / candidates.len() as f64)
    else {
        return Vec::new();
    };
    let xy = |c: &Candidate| c.at.truncate();
    let centre = mean.truncate();
    let first = candidates.iter().max_by(|a, b| xy(a).distance(centre).total_cmp(&xy(b).distance(centre)));
    let mut chosen: Vec<Candidate> = first.copied().into_iter().collect();
    // The scale of the turn's column, so that the small ridge added to make the sum invertible
    // weighs alike on every column.
    let reach = candidates.iter().map(|c| xy(c).distance(centre)).fold(1.0, f64::max);
    while chosen.len() < count {
        // A triangle's least height, twice its area over its longest side: how far the nearest
        // of the three is from the line through the other two.
        let in_line = |p: DVec2| {
            chosen.iter().enumerate().any(|(i, a)| {
                chosen[i + 1..].iter().any(|b| {
                    let (a, b) = (xy(a), xy(b));
                    let longest = a.distance(b).max(a.distance(p)).max(b.distance(p));
                    (b - a).perp_dot(p - a).abs() / longest < off_line
                })
            })
        };
        let mut sum = [[0.0; 4]; 4];
        for c in &chosen {
            let r = row(c, centre);
            for a in 0..4 {
                for b in 0..4 {
                    sum[a][b] += r[a] * r[b];
                }
            }
        }
        let ridge = [reach * reach, 1.0, 1.0, 1.0].map(|w| 1e-3 * w);
        for (k, w) in ridge.iter().enumerate() {
            sum[k][k] += w;
        }
        let leverage = |c: &Candidate| {
            let r = row(c, centre);
            crate::mesh::register::solve4(sum, r).map_or(0.0, |x| (0..4).map(|k| r[k] * x[k]).sum::<f64>())
        };
        let nearest = |c: &Candidate| chosen.iter().map(|o| xy(o).distance(xy(c))).fold(f64::INFINITY, f64::min);
        let score = |c: &Candidate| nearest(c) * leverage(c).max(0.0).sqrt();
        let next = candidates
            .iter()
            .filter(|c| nearest(c) >= apart && !in_line(xy(c)))
            .max_by(|a, b| score(a).total_cmp(&score(b)));
        match next {
            Some(c) => chosen.push(*c),
            None => break,
        }
    }
    chosen.iter().map(|c| c.at).collect()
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
