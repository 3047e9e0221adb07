//! The head against the mandrel at every point, and against the pattern printed before each
//! point once the print order is known: what is refused, said, or left out.

use super::options::OnCollision;
use super::report::{CollisionReport, Part, Report, Timings};
use super::{Options, Warning};
use crate::Error;
use crate::mesh::{Hit, Mesh, PlanarIndex};
use crate::projection::head::{self, PatternCollision, SlopeStats};
use crate::projection::{Layer, pieces};
use glam::DVec3;

/// Collisions listed in the report; the count covers them all.
const MAX_LISTED: usize = 10_000;

/// What the checks leave: the runs to print, and the reason to refuse the job, if any.
pub struct Checked {
    pub sources: Vec<Vec<Vec<Hit>>>,
    pub refusal: Option<Error>,
}

/// Each source's runs against the head along `vertical`'s axis, the nozzle a layer height back
/// along `dir` from each hit. A job none of whose points is left is an error whatever the mode.
#[allow(clippy::too_many_arguments)]
pub fn against_the_mandrel(
    cast: Vec<Vec<Vec<Hit>>>,
    dir: DVec3,
    vertical: &PlanarIndex,
    mesh: &Mesh,
    offset: DVec3,
    (options, max_slope, layer_height): (&Options, f64, f64),
    idle_nozzle: Option<DVec3>,
    report: &mut Report,
    warnings: &mut Vec<Warning>,
) -> Result<Checked, Error> {
    let mut sources = Vec::with_capacity(cast.len());
    let (mut problems, mut count, mut slope) = (Vec::new(), 0, None::<SlopeStats>);
    for runs in cast {
        let (mut found, stats) = Timings::time(&mut report.timings.head_s, || {
            head::check(&runs, dir, vertical, mesh, &options.head, max_slope, layer_height)
        });
        let idle = idle_nozzle.map(|at| {
            Timings::time(&mut report.timings.head_s, || {
                idle_nozzle_problems(&runs, at, dir, vertical, mesh, options, layer_height)
            })
        });
        slope = Some(slope.map_or(stats, |s| s.and(stats)));
        let listed = |p: &head::Problem, part: Option<Part>| CollisionReport {
            position: (p.tip + offset).to_array(),
            depth_mm: p.intrusion.map_or(0.0, |i| i.depth),
            part: part.unwrap_or(p.intrusion.map_or(Part::Slope, |i| Part::of(i.part))),
            slope_deg: p.slope_deg,
        };
        let idle = idle.unwrap_or_default();
        // A point the active nozzle already meets is listed once, for it.
        let met: std::collections::HashSet<(usize, usize)> = found.iter().map(|p| (p.run, p.point)).collect();
        let idle: Vec<head::Problem> = idle.into_iter().filter(|p| !met.contains(&(p.run, p.point))).collect();
        count += found.len() + idle.len();
        let reports =
            found.iter().map(|p| listed(p, None)).chain(idle.iter().map(|p| listed(p, Some(Part::IdleNozzle))));
        problems.extend(reports.take(MAX_LISTED.saturating_sub(problems.len())));
        found.extend(idle);
        let runs = if options.on_collision == OnCollision::Skip { head::without(runs, &found) } else { runs };
        if runs.is_empty() && !found.is_empty() {
            return Err(Error::Collision("every point of the pattern meets the head or too steep a slope; nothing is left to print (see --head, --max-slope)".to_string()));
        }
        sources.push(runs);
    }
    report.head = Some(options.head);
    report.slope = slope;
    report.collision_count = count;
    let mut refusal = None;
    if count > 0 {
        let worst = problems.iter().max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm)).expect("problems were found");
        let [x, y, z] = worst.position;
        let what = if worst.depth_mm > 0.0 {
            format!(
                "the mandrel reaches {:.2} mm into the head's {} with the nozzle at X{x:.3} Y{y:.3} Z{z:.3}",
                worst.depth_mm, worst.part
            )
        } else {
            format!("a slope of {:.1}° at X{x:.3} Y{y:.3} Z{z:.3}", worst.slope_deg)
        };
        let steep = slope.map_or(0, |s| s.over_limit);
        let summary = format!(
            "{count} points of the pattern would put the head into the mandrel or over a slope steeper than {max_slope}° ({steep} of them for the slope); the worst: {what}. {}",
            match &options.names.report {
                Some(path) => format!("The full list is in the report, {path}."),
                None => "--report FILE lists them all.".to_string(),
            }
        );
        match options.on_collision {
            // Refused once the caller has shown where, if it draws a preview.
            OnCollision::Error => {
                refusal = Some(Error::Collision(format!(
                    "{summary} Change the pattern or the head model (--head, --max-slope), or use --on-collision skip to leave those points out"
                )))
            }
            OnCollision::Warn => warnings.push(Warning::Collisions(summary)),
            OnCollision::Skip => warnings.push(Warning::LeftOut(summary)),
        }
    }
    report.collisions = problems;
    Ok(Checked { sources, refusal })
}

/// Where the idle nozzle, `at` from the active one's tip, would meet the mandrel: its cone, as
/// the head's, at every point of `runs`. Listed where the active nozzle stands.
fn idle_nozzle_problems(
    runs: &[Vec<Hit>],
    at: DVec3,
    dir: DVec3,
    vertical: &PlanarIndex,
    mesh: &Mesh,
    options: &Options,
    layer_height: f64,
) -> Vec<head::Problem> {
    let moved: Vec<Vec<Hit>> =
        runs.iter().map(|run| run.iter().map(|h| Hit { point: h.point + at, ..*h }).collect()).collect();
    // The slope under the idle nozzle is no matter: only where it stands.
    let (found, _) = head::check(&moved, dir, vertical, mesh, &options.head.nozzle_cone(), 90.0, layer_height);
    found.into_iter().filter(|p| p.intrusion.is_some()).map(|p| head::Problem { tip: p.tip - at, ..p }).collect()
}

/// The new layers against the pattern printed before each of their points: listed in `report`,
/// and refused (into `refusal`, unless a refusal is there already), said, or left out.
#[allow(clippy::too_many_arguments)]
pub fn against_the_pattern(
    layers: Vec<Layer>,
    vertical: &PlanarIndex,
    options: &Options,
    report: &mut Report,
    warnings: &mut Vec<Warning>,
    refusal: &mut Option<Error>,
) -> Vec<Layer> {
    let over_pattern = Timings::time(&mut report.timings.head_s, || {
        head::pattern_collisions(&layers, vertical.frame(), &options.head)
    });
    if over_pattern.is_empty() {
        return layers;
    }
    let n = over_pattern.len();
    report.collision_count += n;
    let listed = |c: &PatternCollision| CollisionReport {
        position: layers[c.layer].paths[c.path][c.point].to_array(),
        depth_mm: c.intrusion.depth,
        part: Part::over_the_pattern(c.intrusion.part),
        slope_deg: 0.0,
    };
    let worst = over_pattern.iter().max_by(|a, b| a.intrusion.depth.total_cmp(&b.intrusion.depth)).map(listed);
    let worst = worst.expect("found some");
    let room = MAX_LISTED.saturating_sub(report.collisions.len());
    report.collisions.extend(over_pattern.iter().take(room).map(listed));
    let [x, y, z] = worst.position;
    let summary = format!(
        "{n} points of the new layers would put the head into the pattern printed before them; the worst: {:.2} mm into the head's {} at X{x:.3} Y{y:.3} Z{z:.3}.",
        worst.depth_mm, worst.part
    );
    match options.on_collision {
        OnCollision::Error => {
            refusal.get_or_insert(Error::Collision(format!(
                "{summary} Change the pattern, the layers or the head model (--head), or use --on-collision skip to leave those points out"
            )));
            layers
        }
        OnCollision::Warn => {
            warnings.push(Warning::Collisions(summary));
            layers
        }
        OnCollision::Skip => {
            warnings.push(Warning::LeftOut(summary));
            without_points(layers, &over_pattern)
        }
    }
}

/// The layers without the listed points, paths split there.
fn without_points(layers: Vec<Layer>, points: &[PatternCollision]) -> Vec<Layer> {
    let mut drop: std::collections::HashSet<(usize, usize, usize)> =
        points.iter().map(|p| (p.layer, p.path, p.point)).collect();
    layers
        .into_iter()
        .enumerate()
        .map(|(k, layer)| {
            let before = drop.len();
            let mut paths = Vec::new();
            for (p, path) in layer.paths.into_iter().enumerate() {
                let kept = path.into_iter().enumerate().map(|(i, point)| (!drop.remove(&(k, p, i))).then_some(point));
                pieces(kept, &mut paths);
            }
            // Split paths no longer line up with the bead heights: a layer keeps its own only
            // when nothing was dropped from it.
            let bead_heights = if drop.len() == before { layer.bead_heights } else { None };
            Layer { paths, bead_heights }
        })
        .collect()
}
