//! The paper's evaluation (examples/saddle_accuracy.rs): what its table and plot claim holds.

#[path = "../examples/saddle_accuracy.rs"]
mod example;

#[test]
fn the_error_is_the_tessellations_and_falls_with_the_triangle_count() {
    let results = example::measure();
    let (coarse, fine) = (&results[0], &results[1]);
    assert!(coarse.triangles > 33_000 && coarse.triangles < 34_000);
    assert!(fine.triangles > 99_000 && fine.triangles < 100_500);
    // The algorithm adds no error: every hit is on its own triangle's plane to a few f64 ulps.
    for r in &results {
        assert!(example::max(&r.mesh) < 8.0 * f64::EPSILON, "{:e}", example::max(&r.mesh));
    }
    // The mesh's own error, against the analytic saddle, falls as the triangles rise: 3× for 3×.
    let fall = example::mean(&coarse.analytic) / example::mean(&fine.analytic);
    let rise = fine.triangles as f64 / coarse.triangles as f64;
    assert!((fall / rise - 1.0).abs() < 0.1, "the error fell {fall:.2}× for {rise:.2}× the triangles");
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("plot.png");
    example::plot(png.to_str().unwrap(), &results).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000, "a PNG with a plot in it");
}
