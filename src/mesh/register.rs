//! Where a part already on the bed lies, from points touched on its top (with the printer's probe
//! or a feeler gauge): the turn about Z and the shift that put the mesh's top through them.
//!
//! Each probe gives one height, so the fit asks of every pose: how far is each probe above or
//! below the mesh's top, straight down, where that pose puts it. A coarse search over every turn
//! and every shift that keeps the probes over the part finds the basins; each is then refined by
//! Gauss–Newton steps (the top's slope at each probe, from its facet's normal, gives the
//! derivatives). Two distinct poses that both fit, or one the probes leave loose, are refused.

use super::{Mesh, PlanarIndex, Triangle};
use glam::{DMat2, DVec2, DVec3, Vec3};

/// A turn about Z, then a shift: bed = turn(mesh) + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub turn_deg: f64,
    pub offset: DVec3,
}

impl Pose {
    /// Where the pose puts mesh point `p` on the bed.
    pub fn place(&self, p: DVec3) -> DVec3 {
        (DMat2::from_angle(self.turn_deg.to_radians()) * p.truncate()).extend(p.z) + self.offset
    }
}

impl Mesh {
    /// The mesh turned `deg` degrees about Z (counter-clockwise seen from above), around its own
    /// origin: with an offset, a pose's placing of it.
    pub fn turned(&self, deg: f64) -> Mesh {
        let turn = DMat2::from_angle(deg.to_radians());
        let corner = |v: Vec3| {
            let q = turn * v.as_dvec3().truncate();
            Vec3::new(q.x as f32, q.y as f32, v.z)
        };
        Mesh {
            triangles: self.triangles.iter().map(|t| Triangle(t.0.map(corner))).collect(),
            degenerate_dropped: self.degenerate_dropped,
        }
    }
}

/// Roughly where the part is, to choose among poses the probes fit equally: where the middle of
/// the mesh's own box lands on the bed and, if known, its turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Near {
    pub centre: DVec2,
    pub turn_deg: Option<f64>,
}

/// How a fit is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegisterOptions {
    /// The root-mean-square of the probes' misfit above which no pose is taken.
    pub max_residual_mm: f64,
    pub near: Option<Near>,
}

/// The pose found, and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    pub pose: Pose,
    /// Root mean square of the probes' heights less the placed top's.
    pub residual_mm: f64,
    /// The probe (from 0, in the file's order) that fits worst, and by how much.
    pub worst: (usize, f64),
    /// Each probe's misfit, in their order.
    pub misfits: Vec<f64>,
    /// One standard deviation of the pose's shift and turn, from the probes' spread and misfit.
    pub shift_sd_mm: f64,
    pub turn_sd_deg: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegisterError {
    #[error(
        "{count} probe(s): a pose has four unknowns (a turn and three shifts), so at least 4 are needed, 8 to 12 for a good fit"
    )]
    TooFew { count: usize },
    #[error(
        "no pose puts every probe over the part: the probes span {probes_mm:.1} mm, the part's footprint {part_mm:.1} mm across; is it the right part?"
    )]
    Outside { probes_mm: f64, part_mm: f64 },
    #[error(
        "the probes lie along one line (they stray {spread:.3} mm from it): a turn about it would fit them as well, so spread them over the part's top"
    )]
    Collinear { spread: f64 },
    #[error("no pose of the part puts its top through the probes: the best leaves {residual:.3} mm (root mean square), probe {} off by {worst_mm:.3} mm, above the {bound} mm allowed (--max-residual); is it the right part, or did a probe miss its top?", worst + 1)]
    NoFit { residual: f64, worst: usize, worst_mm: f64, bound: f64 },
    #[error("the probes fit two poses as well: turned {:.1}° with its centre at X{:.2} Y{:.2} ({:.3} mm), and turned {:.1}° at X{:.2} Y{:.2} ({:.3} mm); say which with --near X,Y,DEG", a.0, a.1.x, a.1.y, a.2, b.0, b.1.x, b.1.y, b.2)]
    Ambiguous { a: (f64, DVec2, f64), b: (f64, DVec2, f64) },
    #[error(
        "the probes leave the pose loose: it could shift {shift_sd_mm:.2} mm or turn {turn_sd_deg:.2}° (one standard deviation) and fit them as well; probe where the top slopes in several directions, or give --near X,Y,DEG to fix the turn"
    )]
    Loose { shift_sd_mm: f64, turn_sd_deg: f64 },
}

/// The pose's parameters while fitting: the turn (radians) and the shift.
#[derive(Debug, Clone, Copy)]
struct Params {
    turn: f64,
    shift: DVec3,
}

/// What a pose makes of the probes: each misfit, and the row of derivatives of each by the turn
/// and the shift, or `None` where a probe is over no part of the mesh.
fn misfits(index: &PlanarIndex, probes: &[DVec3], x: Params) -> Option<(Vec<f64>, Vec<[f64; 4]>)> {
    let back = DMat2::from_angle(-x.turn);
    // d(back)/d(turn), applied to the probe less the shift.
    let (s, c) = x.turn.sin_cos();
    let d_back = DMat2::from_cols_array(&[-s, -c, c, -s]);
    let mut r = Vec::with_capacity(probes.len());
    let mut rows = Vec::with_capacity(probes.len());
    for p in probes {
        let d = p.truncate() - x.shift.truncate();
        let m = back * d;
        let hit = index.first_hit(m)?;
        let n = hit.normal.as_dvec3();
        if n.z <= 1e-3 {
            return None;
        }
        let slope = DVec2::new(-n.x / n.z, -n.y / n.z);
        r.push(p.z - x.shift.z - hit.point.z);
        // r = p.z − shift.z − H(back (p − shift)).
        let by_turn = -slope.dot(d_back * d);
        let by_shift = back.transpose() * slope;
        rows.push([by_turn, by_shift.x, by_shift.y, -1.0]);
    }
    Some((r, rows))
}

fn sum_of_squares(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Gauss–Newton steps, damped (Levenberg–Marquardt), from `x`; with `turn_fixed`, the turn stays.
fn refine(
    index: &PlanarIndex,
    probes: &[DVec3],
    mut x: Params,
    turn_fixed: bool,
) -> Option<(Params, Vec<f64>, Vec<[f64; 4]>)> {
    let (mut r, mut rows) = misfits(index, probes, x)?;
    let mut cost = sum_of_squares(&r);
    let mut damping = 1e-3;
    for _ in 0..100 {
        let (jtj, jtr) = normal_equations(&rows, &r, turn_fixed);
        let mut damped = jtj;
        for k in 0..4 {
            damped[k][k] += damping * jtj[k][k].max(1e-9);
        }
        let Some(step) = solve4(damped, jtr.map(|v| -v)) else { break };
        let next = Params { turn: x.turn + step[0], shift: x.shift + DVec3::new(step[1], step[2], step[3]) };
        match misfits(index, probes, next) {
            Some((r2, rows2)) if sum_of_squares(&r2) < cost => {
                let gain = cost - sum_of_squares(&r2);
                (x, r, rows, cost) = (next, r2, rows2, cost - gain);
                damping = (damping / 3.0).max(1e-9);
                if gain <= 1e-14 * (1.0 + cost) && step.iter().map(|v| v.abs()).fold(0.0, f64::max) < 1e-9 {
                    break;
                }
            }
            _ => {
                damping *= 4.0;
                if damping > 1e8 {
                    break;
                }
            }
        }
    }
    Some((x, r, rows))
}

/// From `x`, steps of the turn and the shift in each direction in turn, taking any that lowers the
/// misfit (the height's shift each time the mean that fits best), halving them when none does.
fn polish(index: &PlanarIndex, probes: &[DVec3], mut x: Params, turn_fixed: bool) -> Params {
    let cost = |x: Params| {
        let (r, _) = misfits(index, probes, x)?;
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        Some((r.iter().map(|v| (v - mean).powi(2)).sum::<f64>(), mean))
    };
    let Some((mut best, mean)) = cost(x) else { return x };
    x.shift.z += mean;
    let (mut turn_step, mut shift_step) = (0.5f64.to_radians(), 0.5);
    while shift_step > 1e-5 {
        let mut moved = false;
        for k in (if turn_fixed { 1 } else { 0 })..3 {
            for sign in [1.0, -1.0] {
                let mut y = x;
                match k {
                    0 => y.turn += sign * turn_step,
                    1 => y.shift.x += sign * shift_step,
                    _ => y.shift.y += sign * shift_step,
                }
                if let Some((c, mean)) = cost(y).filter(|(c, _)| *c < best) {
                    (best, x) = (c, y);
                    x.shift.z += mean;
                    moved = true;
                }
            }
        }
        if !moved {
            (turn_step, shift_step) = (turn_step / 2.0, shift_step / 2.0);
        }
    }
    x
}

/// JᵀJ and Jᵀr; a fixed turn's row and column are the identity's and zero.
fn normal_equations(rows: &[[f64; 4]], r: &[f64], turn_fixed: bool) -> ([[f64; 4]; 4], [f64; 4]) {
    let mut jtj = [[0.0; 4]; 4];
    let mut jtr = [0.0; 4];
    for (row, ri) in rows.iter().zip(r) {
        let row = if turn_fixed { [0.0, row[1], row[2], row[3]] } else { *row };
        for a in 0..4 {
            jtr[a] += row[a] * ri;
            for b in 0..4 {
                jtj[a][b] += row[a] * row[b];
            }
        }
    }
    if turn_fixed {
        jtj[0][0] = 1.0;
    }
    (jtj, jtr)
}

/// `a x = b` by Gaussian elimination with partial pivoting; `None` if `a` is singular.
pub(crate) fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    let scale = a.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    for col in 0..4 {
        let pivot = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-13 * scale {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..4 {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (value, above) in a[row].iter_mut().zip(pivot_row).skip(col) {
                *value -= f * above;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 4];
    for row in (0..4).rev() {
        let s: f64 = (row + 1..4).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// The inverse's diagonal of a symmetric 4 × 4, by solving for each unit vector.
fn inverse_diagonal(a: [[f64; 4]; 4]) -> Option<[f64; 4]> {
    let mut d = [0.0; 4];
    for (k, dk) in d.iter_mut().enumerate() {
        let mut e = [0.0; 4];
        e[k] = 1.0;
        *dk = solve4(a, e)?[k];
    }
    Some(d)
}

/// Turns in the coarse search: every 2°.
const TURN_STEP_DEG: f64 = 2.0;

/// Finds the pose of the mesh (indexed straight down by `index`, its box `lo..hi`) whose top goes
/// through `probes`, bed coordinates.
///
/// ```
/// use conformal::mesh::register::{Pose, RegisterOptions, register};
/// use conformal::mesh::{Frame, PlanarIndex, read_stl};
/// use glam::DVec3;
/// let root = env!("CARGO_MANIFEST_DIR");
/// let mesh = read_stl(&std::fs::read(format!("{root}/tests/fixtures/dome_small.stl")).unwrap()).unwrap();
/// let index = PlanarIndex::build(&mesh, Frame::new(DVec3::NEG_Z).unwrap());
/// let truth = Pose { turn_deg: 0.0, offset: DVec3::new(100.0, 80.0, 0.0) };
/// // The dome is round: any turn fits, so the turn is taken from `near`.
/// let probes: Vec<DVec3> = [(0.0, 0.0), (3.0, 1.0), (-2.0, 3.0), (1.0, -3.5), (-3.0, -1.0), (2.5, 2.5)]
///     .iter()
///     .map(|&(x, y)| truth.place(index.first_hit(glam::DVec2::new(x, y)).unwrap().point))
///     .collect();
/// let near = conformal::mesh::register::Near { centre: glam::DVec2::new(101.0, 79.0), turn_deg: Some(0.0) };
/// let options = RegisterOptions { max_residual_mm: 0.1, near: Some(near) };
/// let found = register(&index, &probes, &options).unwrap();
/// assert!((found.pose.offset - truth.offset).length() < 0.01 && found.residual_mm < 1e-6);
/// ```
pub fn register(
    index: &PlanarIndex,
    probes: &[DVec3],
    options: &RegisterOptions,
) -> Result<Registration, RegisterError> {
    if probes.len() < 4 {
        return Err(RegisterError::TooFew { count: probes.len() });
    }
    let spread = across_spread(probes);
    if spread < 0.5 {
        return Err(RegisterError::Collinear { spread });
    }
    let (lo, hi) = index.footprint();
    let centre = (lo + hi) * 0.5;
    let bound = options.max_residual_mm;
    // Where a pose puts the footprint's centre, and its turn in degrees from −180 to 180.
    let seen = |x: &Params| {
        let turn = (x.turn.to_degrees() + 180.0).rem_euclid(360.0) - 180.0;
        (turn, DMat2::from_angle(x.turn) * centre + x.shift.truncate())
    };
    let fits = fit_all(index, probes, lo, hi, None, &seen);
    let Some(best) = fits.first() else {
        let span = |a: DVec2, b: DVec2| (b - a).length();
        let (p_lo, p_hi) = probes
            .iter()
            .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(a, b), p| (a.min(p.truncate()), b.max(p.truncate())));
        return Err(RegisterError::Outside { probes_mm: span(p_lo, p_hi), part_mm: span(lo, hi) });
    };
    if best.rms() > bound {
        let (worst, worst_mm) = best.worst();
        return Err(RegisterError::NoFit { residual: best.rms(), worst, worst_mm, bound });
    }
    let near_turn = options.near.and_then(|n| n.turn_deg);
    let chosen = if best.spread(false).1 > LOOSE_TURN_DEG {
        // Turning the part does not move its top under the probes (a round part): the turn is
        // the one `near` gives, and the fit is for the shift alone.
        let Some(turn) = near_turn else {
            let (shift_sd_mm, turn_sd_deg) = best.spread(false);
            return Err(RegisterError::Loose { shift_sd_mm, turn_sd_deg });
        };
        let fixed = fit_all(index, probes, lo, hi, Some(turn), &seen);
        let near = options.near.map_or(centre, |n| n.centre);
        let fixed = fixed.into_iter().filter(|f| f.rms() <= 1.5 * best.rms() + 0.005);
        fixed
            .min_by(|a, b| (seen(&a.x).1 - near).length().total_cmp(&(seen(&b.x).1 - near).length()))
            .ok_or(RegisterError::Loose { shift_sd_mm: f64::INFINITY, turn_sd_deg: f64::INFINITY })?
    } else {
        // Fits the probes cannot tell from the best: within half as much again, and their noise.
        let acceptable: Vec<&Fit> = fits.iter().filter(|f| f.rms() <= 1.5 * best.rms() + 0.005).collect();
        match (options.near, acceptable.len()) {
            (_, 1) => acceptable[0].clone(),
            (Some(near), _) => {
                let distance = |x: &Params| {
                    let (turn, at) = seen(x);
                    let turn_off = near.turn_deg.map_or(0.0, |t| ((turn - t + 180.0).rem_euclid(360.0) - 180.0).abs());
                    (at - near.centre).length() + turn_off
                };
                let mut by_nearness = acceptable.clone();
                by_nearness.sort_by(|a, b| distance(&a.x).total_cmp(&distance(&b.x)));
                let (first, second) = (by_nearness[0], by_nearness[1]);
                // `near` must tell them apart by a clear margin.
                if distance(&second.x) - distance(&first.x) < 2.0 {
                    return Err(ambiguous(first, second, &seen));
                }
                first.clone()
            }
            (None, _) => return Err(ambiguous(acceptable[0], acceptable[1], &seen)),
        }
    };
    let (shift_sd_mm, turn_sd_deg) = chosen.spread(chosen.turn_fixed);
    if shift_sd_mm > LOOSE_SHIFT_MM || turn_sd_deg > LOOSE_TURN_DEG {
        return Err(RegisterError::Loose { shift_sd_mm, turn_sd_deg });
    }
    Ok(Registration {
        pose: Pose { turn_deg: seen(&chosen.x).0, offset: chosen.x.shift },
        residual_mm: chosen.rms(),
        worst: chosen.worst(),
        misfits: chosen.r.clone(),
        shift_sd_mm,
        turn_sd_deg,
    })
}

/// Past these spreads (one standard deviation) the probes leave a pose loose.
const LOOSE_SHIFT_MM: f64 = 0.25;
const LOOSE_TURN_DEG: f64 = 0.5;

/// A refined pose, what it makes of the probes, and whether its turn was held.
#[derive(Debug, Clone)]
struct Fit {
    x: Params,
    r: Vec<f64>,
    rows: Vec<[f64; 4]>,
    turn_fixed: bool,
}

impl Fit {
    fn rms(&self) -> f64 {
        (sum_of_squares(&self.r) / self.r.len() as f64).sqrt()
    }

    /// The probe that fits worst, and by how much.
    fn worst(&self) -> (usize, f64) {
        self.r.iter().enumerate().map(|(i, v)| (i, v.abs())).max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0, 0.0))
    }

    /// One standard deviation of the shift and the turn: (JᵀJ)⁻¹ σ², with σ no less than a probe's
    /// usual 0.01 mm noise; infinite where the probes do not fix them.
    fn spread(&self, turn_fixed: bool) -> (f64, f64) {
        let (jtj, _) = normal_equations(&self.rows, &self.r, turn_fixed);
        let sigma2 = self.rms().max(0.01).powi(2);
        match inverse_diagonal(jtj) {
            Some(d) if d.iter().all(|v| v.is_finite() && *v >= 0.0) => {
                let turn = if turn_fixed { 0.0 } else { (d[0] * sigma2).sqrt().to_degrees() };
                (((d[1] + d[2]) * sigma2).sqrt(), turn)
            }
            _ => (f64::INFINITY, f64::INFINITY),
        }
    }
}

/// Every distinct pose the refinement reaches from the coarse search's starts (at `turn_deg`
/// alone, held, if given), the best first.
fn fit_all(
    index: &PlanarIndex,
    probes: &[DVec3],
    lo: DVec2,
    hi: DVec2,
    turn_deg: Option<f64>,
    seen: &dyn Fn(&Params) -> (f64, DVec2),
) -> Vec<Fit> {
    let turn_fixed = turn_deg.is_some();
    let mut fits: Vec<Fit> = Vec::new();
    // The coarse search's cost grows with the probes, and two dozen find the basins as well as
    // any more: every k-th of a long list.
    let every = probes.len().div_ceil(24);
    let coarse: Vec<DVec3> = probes.iter().step_by(every).copied().collect();
    for start in coarse_starts(index, &coarse, lo, hi, turn_deg) {
        let Some((x, _, _)) = refine(index, probes, start, turn_fixed) else { continue };
        // The top is facets: where a probe crosses an edge the steps' linear picture breaks, and
        // they can stall short of the bottom. A compass search, which needs no derivatives, goes
        // on from there; the steps then give the derivatives at the end.
        let x = polish(index, probes, x, turn_fixed);
        let Some((x, r, rows)) = refine(index, probes, x, turn_fixed) else { continue };
        let fit = Fit { x, r, rows, turn_fixed };
        let (turn, at) = seen(&x);
        let same = fits.iter_mut().find(|f| {
            let (t, a) = seen(&f.x);
            (a - at).length() < 0.5 && ((t - turn + 180.0).rem_euclid(360.0) - 180.0).abs() < 1.0
        });
        match same {
            Some(other) if other.rms() > fit.rms() => *other = fit,
            Some(_) => {}
            None => fits.push(fit),
        }
    }
    fits.sort_by(|a, b| a.rms().total_cmp(&b.rms()));
    fits
}

fn ambiguous(a: &Fit, b: &Fit, seen: &dyn Fn(&Params) -> (f64, DVec2)) -> RegisterError {
    let told = |f: &Fit| {
        let (turn, at) = seen(&f.x);
        (turn, at, f.rms())
    };
    RegisterError::Ambiguous { a: told(a), b: told(b) }
}

/// How far the probes stray across the line that fits them best (the smaller principal spread).
fn across_spread(probes: &[DVec3]) -> f64 {
    let n = probes.len() as f64;
    let mean = probes.iter().map(|p| p.truncate()).sum::<DVec2>() / n;
    let (mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0);
    for p in probes {
        let d = p.truncate() - mean;
        (xx, xy, yy) = (xx + d.x * d.x, xy + d.x * d.y, yy + d.y * d.y);
    }
    let (xx, xy, yy) = (xx / n, xy / n, yy / n);
    let smaller = 0.5 * (xx + yy) - (0.25 * (xx - yy).powi(2) + xy * xy).sqrt();
    // The largest distance from the line is what a user can picture; the deviation stands for it.
    smaller.max(0.0).sqrt() * 2.0
}

/// The starts the refinement tries: the best of a grid over every turn (or `turn_deg`'s alone)
/// and every shift that keeps the probes over the part's box, one per basin.
fn coarse_starts(index: &PlanarIndex, probes: &[DVec3], lo: DVec2, hi: DVec2, turn_deg: Option<f64>) -> Vec<Params> {
    use rayon::prelude::*;
    let size = (hi - lo).max_element();
    let step = (size / 60.0).clamp(0.25, 3.0);
    let turns: Vec<f64> = match turn_deg {
        Some(t) => vec![t.to_radians()],
        None => (0..(360.0 / TURN_STEP_DEG) as usize).map(|k| (k as f64 * TURN_STEP_DEG).to_radians()).collect(),
    };
    let corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
    let (p_lo, p_hi) = probes
        .iter()
        .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(a, b), p| (a.min(p.truncate()), b.max(p.truncate())));
    let mut scored: Vec<(f64, Params)> = turns
        .par_iter()
        .flat_map_iter(|&turn| {
            let rotate = DMat2::from_angle(turn);
            let (r_lo, r_hi) = corners
                .iter()
                .map(|c| rotate * *c)
                .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(a, b), c| (a.min(c), b.max(c)));
            // Every probe over the turned box: shift in p − box.
            let (s_lo, s_hi) = (p_hi - r_hi, p_lo - r_lo);
            let counts = ((s_hi - s_lo) / step).max(DVec2::ZERO).floor();
            let (nx, ny) = (counts.x as usize + 1, counts.y as usize + 1);
            (0..nx * ny).filter_map(move |k| {
                let shift = s_lo + DVec2::new((k % nx) as f64, (k / nx) as f64) * step;
                let heights: Option<Vec<f64>> = probes
                    .iter()
                    .map(|p| index.first_hit(rotate.transpose() * (p.truncate() - shift)).map(|h| p.z - h.point.z))
                    .collect();
                let heights = heights?;
                let dz = heights.iter().sum::<f64>() / heights.len() as f64;
                let cost: f64 = heights.iter().map(|h| (h - dz).powi(2)).sum();
                Some((cost, Params { turn, shift: shift.extend(dz) }))
            })
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    // One start per basin: none within two steps and 6° of a better one.
    let mut starts: Vec<Params> = Vec::new();
    for (_, x) in scored {
        let apart = |s: &Params| {
            let turn = ((s.turn - x.turn).to_degrees() + 180.0).rem_euclid(360.0) - 180.0;
            (s.shift.truncate() - x.shift.truncate()).length() > 2.0 * step || turn.abs() > 6.0
        };
        if starts.iter().all(apart) {
            starts.push(x);
            if starts.len() == 24 {
                break;
            }
        }
    }
    starts
}

/// The probes of a file: `X,Y,Z` lines (a header and `#` comments allowed), or a printer's own
/// console output of them (Marlin's `Bed X: … Y: … Z: …` after G30, Klipper's
/// `probe at X,Y is z=Z` after PROBE), other console lines passed over.
///
/// ```
/// let text = "x,y,z\n10,20,1.5\nRecv: Bed X: 30.00 Y: 40.00 Z: 2.25\n// probe at 5.000,6.000 is z=0.750000\nok\n";
/// let probes = conformal::mesh::register::parse_probes(text).unwrap();
/// assert_eq!(probes.len(), 3);
/// assert_eq!(probes[2], glam::DVec3::new(5.0, 6.0, 0.75));
/// assert!(conformal::mesh::register::parse_probes("1,2\n").unwrap_err().contains("line 1"));
/// ```
pub fn parse_probes(text: &str) -> Result<Vec<DVec3>, String> {
    let number = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let mut probes = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let bad = |what: &str| format!("line {}: {what}: `{}`", i + 1, line.trim());
        let line_trim = line.trim();
        if let Some(at) = line.find("Bed X:") {
            let rest = &line[at + 4..];
            let value =
                |key: &str| rest.split(key).nth(1).and_then(|v| number(v.split_whitespace().next().unwrap_or("")));
            match (value("X:"), value("Y:"), value("Z:")) {
                (Some(x), Some(y), Some(z)) => probes.push(DVec3::new(x, y, z)),
                _ => return Err(bad("a Marlin probe line without three numbers")),
            }
        } else if let Some(at) = line.find("probe at ") {
            let rest = &line[at + 9..];
            let parsed = rest.split_once(" is z=").and_then(|(xy, z)| {
                let (x, y) = xy.split_once(',')?;
                Some(DVec3::new(number(x)?, number(y)?, number(z.split_whitespace().next()?)?))
            });
            probes.push(parsed.ok_or_else(|| bad("a Klipper probe line without X,Y and z"))?);
        } else if line_trim.starts_with(|c: char| c.is_ascii_digit() || "+-.".contains(c)) {
            let values: Vec<&str> = line_trim.split(',').collect();
            match values[..] {
                [x, y, z] => match (number(x), number(y), number(z)) {
                    (Some(x), Some(y), Some(z)) => probes.push(DVec3::new(x, y, z)),
                    _ => return Err(bad("expected three numbers X,Y,Z")),
                },
                _ => return Err(bad(&format!("expected three numbers X,Y,Z, found {} field(s)", values.len()))),
            }
        }
    }
    Ok(probes)
}
