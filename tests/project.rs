//! `conformal project`: the projected points, in the mesh's coordinates, lie on the mesh.

mod common;
use common::*;

/// A saddle z = 10 + (x² − y²)/30 over −15..15, tessellated on an n × n grid whose diagonals
/// alternate, written as binary STL (top surface only: rays from above meet nothing else).
fn saddle_stl(path: &std::path::Path, n: usize) {
    let f = |x: f32, y: f32| 10.0 + (x * x - y * y) / 30.0;
    let at = |i: usize, j: usize| {
        let (x, y) = (-15.0 + 30.0 * i as f32 / n as f32, -15.0 + 30.0 * j as f32 / n as f32);
        stl_io::Vertex::new([x, y, f(x, y)])
    };
    let mut triangles = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            let pairs = if (i + j) % 2 == 0 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] };
            for vertices in pairs {
                triangles.push(stl_io::Triangle { normal: stl_io::Normal::new([0.0, 0.0, 1.0]), vertices });
            }
        }
    }
    let mut file = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut file, triangles.iter()).unwrap();
}

/// The saddle written to a temporary folder (kept alive by the returned guard), and its oracle.
fn tessellated_saddle(n: usize) -> (tempfile::TempDir, std::path::PathBuf, Oracle) {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("saddle.stl");
    saddle_stl(&stl, n);
    let oracle = Oracle::load(stl.to_str().unwrap());
    (dir, stl, oracle)
}

/// Inside the ±15 mm saddle however it is turned: 11 × (cos 17° + sin 17°) < 15.
const ROTATED: &str = "hilbert:order=5,size=22,rotate=17";

fn project_csv(stl: &std::path::Path, pattern: &str, extra: &[&str]) -> Vec<Vec<f64>> {
    let out = conformal()
        .args(["project", "--mesh", stl.to_str().unwrap(), "--pattern", pattern])
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("path,x,y,z,nx,ny,nz"));
    lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

#[test]
fn every_projected_point_lies_on_the_tessellated_saddle() {
    let (_dir, stl, oracle) = tessellated_saddle(60);
    let rows = project_csv(&stl, ROTATED, &[]);
    assert!(rows.len() > 1900, "{} points", rows.len());
    let mut worst: f64 = 0.0;
    for row in &rows {
        let (x, y, z) = (row[1], row[2], row[3]);
        worst = worst.max((z - oracle.top_z(x, y).expect("over the mesh")).abs());
        let n = (row[4] * row[4] + row[5] * row[5] + row[6] * row[6]).sqrt();
        assert!((n - 1.0).abs() < 1e-5 && row[6] > 0.0, "normal {row:?}");
    }
    assert!(worst <= 2e-4, "a point lies {worst} mm off the mesh");
    assert!(rows.iter().all(|r| r[0] == 0.0), "one continuous path");
}

#[test]
fn a_slanted_direction_lands_on_the_first_surface_it_meets() {
    let (_dir, stl, oracle) = tessellated_saddle(30);
    let rows = project_csv(&stl, ROTATED, &["--direction", "0.3,-0.2,-1"]);
    assert!(rows.len() > 1000);
    for row in &rows {
        // On the surface, and the normal faces back against the ray.
        let (x, y, z) = (row[1], row[2], row[3]);
        assert!((z - oracle.top_z(x, y).unwrap()).abs() <= 2e-4, "{row:?}");
        assert!(0.3 * row[4] - 0.2 * row[5] - row[6] < 0.0);
    }
}

#[test]
fn misses_split_the_path() {
    // A pattern larger than the saddle: the parts off the mesh are dropped, and the runs over it
    // become separate paths.
    let rows = project_csv(&repo(SADDLE_STL), "hilbert:order=3,size=40", &[]);
    let paths = rows.iter().map(|r| r[0] as usize).max().unwrap() + 1;
    assert!(paths > 1, "{paths} paths");
    assert!(rows.iter().all(|r| r[1].abs() <= 15.0 && r[2].abs() <= 15.0));
    // Within a path, neighbours are one subdivision step apart: nothing bridges a gap.
    for w in rows.windows(2).filter(|w| w[0][0] == w[1][0]) {
        assert!((w[0][1] - w[1][1]).hypot(w[0][2] - w[1][2]) <= 0.5 + 1e-6);
    }
}
