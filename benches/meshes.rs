//! Speed on any mandrel: the index build and the projection on meshes unlike one another, at
//! each size, beside native Embree's single rays on the same mesh and points, and `conformal
//! project` run as users run it, a whole process on one core. `bench/run` runs it after the table.
//!
//! The meshes, and why each:
//! - the saddle: the table's own, the example mandrel's shape;
//! - a coarse height field: triangles larger than the pattern's spacing, so several points fall
//!   in each (80 mm square, the curve over 70 mm);
//! - a fine height field: triangles much smaller than the spacing, so each point lands among
//!   records no point before it read (30 mm square, a curve of order 7 over 28 mm);
//! - a scan: the Stanford bunny (holes, slivers, triangles of every size), split to the size;
//! - a plate: most triangles outside the pattern's footprint (300 mm square, the curve over 20 mm).

mod support;

use conformal::mesh::{Frame, Mesh, PlanarIndex};
use conformal::projection::project;
use glam::{DVec2, DVec3};
use std::process::Command;
use std::time::Instant;
use support::*;

/// A gentle surface of hills, unlike the saddle's one curve.
fn hills(x: f64, y: f64) -> f64 {
    10.0 + 2.0 * (x / 6.0).sin() * (y / 9.0).cos() + 0.5 * (x / 2.3 + y / 3.1).sin()
}

/// The n whose closed height field has about `triangles` triangles.
fn side_for(triangles: usize) -> usize {
    ((triangles as f64 / 4.0).sqrt().round() as usize).max(2)
}

struct Case {
    mesh: &'static str,
    built: Mesh,
    /// The pattern, as a user gives it, and its one path.
    spec: String,
    path: Vec<DVec2>,
    /// The spacing of the curve's points, in mm.
    spacing: f64,
}

fn case(mesh: &'static str, built: Mesh, order: u32, size: f64) -> Case {
    let spec = format!("hilbert:order={order},size={size},center=0,0");
    let path = hilbert_spec(&spec);
    Case { mesh, built, spec, path, spacing: size / ((1u32 << order) - 1) as f64 }
}

/// The mean length of the triangles' edges as the rays see them (edge-on walls left out).
fn mean_edge(mesh: &Mesh) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for t in &mesh.triangles {
        let [a, b, c] = t.corners().map(|p| p.truncate());
        if (b - a).perp_dot(c - a).abs() > 1e-12 {
            sum += (b - a).length() + (c - b).length() + (a - c).length();
            count += 3;
        }
    }
    sum / count as f64
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let binary = env!("CARGO_BIN_EXE_conformal");
    println!(
        "| mesh | triangles | spacing / edge | index build, one core | projection, one core | Embree 3 single rays, one core | `conformal project`, one core: its project_s, and the whole process |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (target, splits) in [(100_000, 0), (1_000_000, 2), (4_000_000, 3)] {
        let n = side_for(target);
        let cases = [
            case("saddle", saddle(closed_side_for(target), true), 10, 28.0),
            case("coarse height field", height_field(n, 80.0, hills, true), 10, 70.0),
            case("fine height field", height_field(n, 30.0, hills, true), 7, 28.0),
            case("scan (Stanford bunny)", bunny(80.0, splits), 10, 40.0),
            case("plate", height_field(n, 300.0, hills, true), 10, 20.0),
        ];
        for Case { mesh, built, spec, path, spacing } in cases {
            let triangles = built.triangles.len();
            let m = triangles as f64 / 1e6;
            let build = one_core(|| median_secs(3, || drop(PlanarIndex::build(&built, frame))));
            let index = PlanarIndex::build(&built, frame);
            let missed = project(std::slice::from_ref(&path), &index, 1e9).unwrap().missed;
            let cast = one_core(|| median_secs(5, || drop(project(std::slice::from_ref(&path), &index, 1e9).unwrap())));
            let rate = |secs: f64| path.len() as f64 / secs / 1e6;
            let stl = dir.path().join("mesh.stl");
            std::fs::write(&stl, binary_stl(&built)).unwrap();
            let embree_rays = embree(&stl, &path, 1, dir.path()).map_or("—".into(), |(rays, _)| {
                format!("{:.1} M rays/s, ours ×{:.2}", rays / 1e6, rate(cast) / (rays / 1e6))
            });
            let report = dir.path().join("report.json");
            let clock = Instant::now();
            let ran = Command::new(binary)
                .args(["project", "--mesh"])
                .arg(&stl)
                .args(["--pattern", &spec, "-o", "/dev/null", "--report"])
                .arg(&report)
                .env("RAYON_NUM_THREADS", "1")
                .status()
                .unwrap();
            let whole = clock.elapsed().as_secs_f64();
            assert!(ran.success());
            let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
            let project_s = report["timings"]["project_s"].as_f64().unwrap();
            println!(
                "| {mesh} | {triangles} | {:.2} ({spacing:.3} mm / {:.3} mm) | {:.3} s/M | {:.1} M points/s ({} points, {missed} missed) | {embree_rays} | {:.1} M points/s; {whole:.2} s |",
                spacing / mean_edge(&built),
                mean_edge(&built),
                build / m,
                rate(cast),
                path.len(),
                rate(project_s),
            );
        }
    }
}
