//! Huge inputs, measured: a 1 GB mandrel G-code and a 10M-triangle STL run within the memory
//! bound of the speed issue (the G-code's size + 150 bytes per triangle + 100 MB), as GNU time
//! reports the run's peak resident memory.

#[path = "../benches/support/mod.rs"]
mod support;

use std::path::Path;

/// The filter's peak resident memory in MB, run under GNU time.
fn peak_mb(mesh: &Path, gcode: &Path, out: &Path) -> f64 {
    let args = [
        env!("CARGO_BIN_EXE_conformal").as_ref(),
        "--mesh".as_ref(),
        mesh.as_os_str(),
        "--pattern".as_ref(),
        "hilbert:order=4,size=20".as_ref(),
        gcode.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ];
    support::peak_mb(&args).unwrap_or_else(|e| panic!("{e}"))
}

fn check(label: &str, gcode_bytes: usize, triangles: usize, peak: f64) {
    let bound = gcode_bytes as f64 / 1048576.0 + 150.0 * triangles as f64 / 1048576.0 + 100.0;
    eprintln!("{label}: peak {peak:.0} MB, bound {bound:.0} MB");
    assert!(peak <= bound, "{label}: peak {peak:.0} MB over the bound of {bound:.0} MB");
}

#[test]
fn a_gigabyte_of_gcode_runs_within_the_memory_bound() {
    let dir = tempfile::tempdir().unwrap();
    let gcode = dir.path().join("big.gcode");
    let bytes = support::big_gcode(1 << 30);
    std::fs::write(&gcode, &bytes).unwrap();
    let (size, mesh) = (bytes.len(), Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/saddle.stl"));
    drop(bytes);
    let out = dir.path().join("out.gcode");
    let peak = peak_mb(&mesh, &gcode, &out);
    let written = std::fs::metadata(&out).unwrap().len() as usize;
    assert!(written > size, "the output holds the mandrel and the pattern");
    check("1 GB G-code", size, 2496, peak);
}

#[test]
fn ten_million_triangles_run_within_the_memory_bound() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = support::saddle(support::closed_side_for(10_000_000), true);
    let triangles = mesh.triangles.len();
    let stl = dir.path().join("saddle10m.stl");
    std::fs::write(&stl, support::binary_stl(&mesh)).unwrap();
    drop(mesh);
    // The example's slice is of this same saddle shape (30 × 30 mm, rims 8 mm up), at 2,496 facets.
    let gcode = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/saddle.gcode");
    let peak = peak_mb(&stl, &gcode, &dir.path().join("out.gcode"));
    check("10M triangles", std::fs::metadata(&gcode).unwrap().len() as usize, triangles, peak);
}
