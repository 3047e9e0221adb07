//! The head never meets the mandrel: on a ridge with 50° slopes, and on the gentle example.

mod common;
use common::*;

const RIDGE_STL: &str = "tests/fixtures/ridge.stl";
const RIDGE_GCODE: &str = "tests/fixtures/ridge.gcode";

/// The ridge's surface sampled every half millimetre or so, in STL coordinates.
fn surface_samples(stl: &str) -> Vec<[f64; 3]> {
    let mut file = std::fs::File::open(repo(stl)).unwrap();
    let mesh = stl_io::read_stl(&mut file).unwrap();
    let mut samples = Vec::new();
    for face in &mesh.faces {
        let [a, b, c] = face.vertices.map(|i| mesh.vertices[i].0.map(f64::from));
        let edge = |p: [f64; 3], q: [f64; 3]| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt();
        let n = ((edge(a, b).max(edge(b, c)).max(edge(c, a))) / 0.5).ceil() as usize;
        for i in 0..=n {
            for j in 0..=n - i {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                samples.push([0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k])));
            }
        }
    }
    samples
}

/// The default head's underside at plane distance r from the nozzle: a 45° cone to 5 mm, then
/// 12 mm of radius up to 20 mm (and, conservatively, anything above it).
fn head_floor(r: f64) -> f64 {
    if r <= 5.0 {
        r
    } else if r <= 12.0 {
        5.0
    } else {
        f64::INFINITY
    }
}

#[test]
fn on_fifty_degree_slopes_the_default_refuses_naming_the_worst_collision() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.gcode");
    std::fs::write(&target, b"old").unwrap();
    let out = conformal()
        .args(["--mesh", repo(RIDGE_STL).to_str().unwrap(), "--pattern", "zigzag:spacing=1", "-o"])
        .arg(&target)
        .arg(repo(RIDGE_GCODE))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("would put the head into the mandrel"), "{err}");
    assert!(err.contains("the worst: the mandrel reaches") && err.contains("mm into the head's"), "{err}");
    assert!(err.contains("with the nozzle at X") && err.contains("--on-collision skip"), "{err}");
    assert!(out.stdout.is_empty());
    assert_eq!(std::fs::read(&target).unwrap(), b"old");
}

#[test]
fn skip_prints_only_where_an_outside_check_finds_the_head_clear() {
    let stl = repo(RIDGE_STL);
    let args = ["--mesh", stl.to_str().unwrap(), "--pattern", "zigzag:spacing=1", "--on-collision", "skip"];
    let (output, report) = report_of(&args, RIDGE_GCODE);
    let input = std::fs::read_to_string(repo(RIDGE_GCODE)).unwrap();
    let offset: Vec<f64> = report["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(report["collision_count"].as_u64().unwrap() > 100, "the slopes are left out");
    assert!(report["slope"]["max_deg"].as_f64().unwrap() > 49.9);
    let block = block_lines(&input, &output);
    let tips: Vec<[f64; 3]> =
        moves(&output).into_iter().filter(|m| block.contains(&m.line) && m.extrudes()).map(|m| m.to).collect();
    assert!(tips.len() > 100, "the flat top is printed: {} extrusions", tips.len());
    let samples = surface_samples(RIDGE_STL);
    assert!(samples.len() > 5000);
    for tip in &tips {
        for s in &samples {
            let x = [s[0] + offset[0], s[1] + offset[1], s[2] + offset[2]];
            let r = (x[0] - tip[0]).hypot(x[1] - tip[1]);
            let h = x[2] - tip[2];
            assert!(
                h <= head_floor(r) + 0.01,
                "with the nozzle at {tip:?} the mandrel at {x:?} is {:.3} mm inside the head",
                h - head_floor(r)
            );
        }
    }
}

#[test]
fn under_thirty_degrees_nothing_is_reported_and_the_output_is_unchanged() {
    let stl = repo(SADDLE_STL);
    let args = ["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=4,size=20"];
    let (output, report) = report_of(&args, SADDLE_GCODE);
    assert_eq!(report["collision_count"], 0);
    assert!(report["slope"]["max_deg"].as_f64().unwrap() < 30.0);
    // The check only ever removes points or refuses: with it set to warn, the bytes are the same.
    let warned: Vec<&str> = args.iter().copied().chain(["--on-collision", "warn"]).collect();
    let out = conformal().args(&warned).arg(repo(SADDLE_GCODE)).output().unwrap();
    assert!(out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8(out.stdout).unwrap(), output);
}
