//! The paper's evaluation, redone: a Hilbert curve projected along −Z onto a saddle
//! z = c + (x² − y²)/k tessellated at about 33k and 100k triangles (the paper's 33,240 and
//! 99,816), each point's error measured two ways:
//! - against the analytic surface, |z − z_analytic| / |z_analytic|, the paper's measure: the
//!   tessellation's error, which should fall about as fast as the triangle count rises;
//! - against the plane of the mesh triangle hit, solved here independently of the library: the
//!   algorithm's own error, which must be at f64 rounding.
//!
//! `cargo run --release --example saddle_accuracy [PNG]` prints the table and writes the plot
//! (default saddle_accuracy.png).

use conformal::mesh::{Frame, Mesh, PlanarIndex, Triangle};
use conformal::projection::project;
use glam::{DVec2, DVec3, Vec3};
use plotters::prelude::*;

const C: f64 = 10.0;
const K: f64 = 56.25;

fn analytic(x: f64, y: f64) -> f64 {
    C + (x * x - y * y) / K
}

/// The saddle's surface over −15..15 on an n × n grid, diagonals alternating: 2n² triangles.
fn saddle(n: usize) -> Mesh {
    let at = |i: usize, j: usize| {
        let (x, y) = (-15.0 + 30.0 * i as f64 / n as f64, -15.0 + 30.0 * j as f64 / n as f64);
        Vec3::new(x as f32, y as f32, analytic(x, y) as f32)
    };
    let mut triangles = Vec::with_capacity(2 * n * n);
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            let pair = if (i + j) % 2 == 0 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] };
            triangles.extend(pair.map(Triangle));
        }
    }
    Mesh { triangles, degenerate_dropped: 0 }
}

/// z of the triangle's plane above (x, y), from its corners, by Cramer's rule.
fn plane_z(t: &Triangle, x: f64, y: f64) -> f64 {
    let [a, b, c] = t.corners();
    let (u, v) = (b - a, c - a);
    let n = u.cross(v);
    a.z - (n.x * (x - a.x) + n.y * (y - a.y)) / n.z
}

pub struct Errors {
    pub triangles: usize,
    /// Per point, in path order.
    pub analytic: Vec<f64>,
    pub mesh: Vec<f64>,
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

pub fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// The two resolutions' errors, coarse first.
pub fn measure() -> Vec<Errors> {
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    // The paper's curve: Hilbert's, over most of the saddle, split into segments of at most 0.5 mm.
    let pattern = conformal::pattern::Pattern::parse("hilbert:order=5,size=28,center=0,0").unwrap();
    let footprint = conformal::pattern::Footprint { min: DVec2::splat(-15.0), max: DVec2::splat(15.0) };
    let paths = pattern.paths(&footprint, &frame, 0.0).unwrap();
    let mut results = Vec::new();
    for n in [129, 223] {
        let mesh = saddle(n);
        let index = PlanarIndex::build(&mesh, frame);
        let projection = project(&paths, &index, 0.5).unwrap();
        assert_eq!(projection.missed, 0);
        let mut errors = Errors { triangles: mesh.triangles.len(), analytic: Vec::new(), mesh: Vec::new() };
        for hit in projection.runs.iter().flatten() {
            let p = hit.point;
            let exact = analytic(p.x, p.y);
            errors.analytic.push((p.z - exact).abs() / exact.abs());
            let own = plane_z(&mesh.triangles[hit.triangle as usize], p.x, p.y);
            errors.mesh.push((p.z - own).abs() / own.abs());
        }
        results.push(errors);
    }
    results
}

#[allow(dead_code)]
fn main() {
    let png = std::env::args().nth(1).unwrap_or_else(|| "saddle_accuracy.png".into());
    let results = measure();
    let points = results[0].analytic.len();
    println!("Hilbert order 5, {points} points after subdivision to 0.5 mm, on z = {C} + (x² − y²)/{K} over ±15 mm\n");
    println!(
        "| triangles | mean relative error vs analytic | max | mean relative error vs the mesh's own triangle | max |"
    );
    println!("|---|---|---|---|---|");
    for r in &results {
        println!(
            "| {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
            r.triangles,
            mean(&r.analytic),
            max(&r.analytic),
            mean(&r.mesh),
            max(&r.mesh)
        );
    }
    let (a, b) = (&results[0], &results[1]);
    println!(
        "\n{:.2}× the triangles: the mean error against the analytic surface fell {:.2}×, the maximum {:.2}×.",
        b.triangles as f64 / a.triangles as f64,
        mean(&a.analytic) / mean(&b.analytic),
        max(&a.analytic) / max(&b.analytic)
    );
    println!(
        "Against the mesh, the largest error is {:.1} f64 ulps (2.2e-16 each).",
        max(&a.mesh).max(max(&b.mesh)) / f64::EPSILON
    );
    plot(&png, &results).unwrap();
    println!("Plot: {png}");
}

pub fn plot(path: &str, results: &[Errors]) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1200, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = results[0].analytic.len();
    let top = results.iter().map(|r| max(&r.analytic)).fold(0.0, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption("Relative error |z - z_analytic| / |z_analytic| per point along the Hilbert curve", ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(0..n, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("point along the path")
        .y_desc("relative error")
        .y_label_formatter(&|v| format!("{v:.1e}"))
        .draw()?;
    for (r, color) in results.iter().zip([RED, BLUE]) {
        chart
            .draw_series(LineSeries::new(r.analytic.iter().copied().enumerate(), color.stroke_width(1)))?
            .label(format!("{} triangles (mean {:.2e})", r.triangles, mean(&r.analytic)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 25, y)], color.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 20))
        .draw()?;
    root.present()?;
    Ok(())
}
