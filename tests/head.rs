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

/// The preview's pixels, RGB.
fn pixels(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buffer).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buffer[..info.buffer_size()].to_vec())
}

fn is_red(rgb: &[u8]) -> bool {
    rgb[0] > 200 && rgb[1] < 40 && rgb[2] < 40
}

#[test]
fn the_preview_marks_collisions_red_exactly_where_the_report_puts_them() {
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("preview.png");
    let report_path = dir.path().join("report.json");
    let out = conformal()
        .args(["--mesh", repo(RIDGE_STL).to_str().unwrap(), "--pattern", "zigzag:spacing=1", "--preview"])
        .arg(&png_path)
        .arg("--report")
        .arg(&report_path)
        .arg(repo(RIDGE_GCODE))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "refused, but the preview and the report are written to show why");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report_path).unwrap()).unwrap();
    // The stages run before the refusal are timed, the head's checks and the preview among them.
    let time = |k: &str| report["timings"][k].as_f64().unwrap();
    assert!(
        time("read_gcode_s") > 0.0 && time("head_s") > 0.0 && time("project_s") > time("head_s"),
        "{}",
        report["timings"]
    );
    assert!(time("total_s") >= time("project_s") && time("write_s") == 0.0, "{}", report["timings"]);
    let (width, height, rgb) = pixels(&png_path);
    assert_eq!((width, height), (1400, 800));
    let map = &report["preview"];
    let f = |k: &str| map[k].as_f64().unwrap();
    let at = |x: i64, y: i64| &rgb[(y as usize * width as usize + x as usize) * 3..][..3];
    let collisions = report["collisions"].as_array().unwrap();
    assert!(collisions.len() > 100);
    for c in collisions {
        let (u, v) = (c["position"][0].as_f64().unwrap(), c["position"][1].as_f64().unwrap());
        let x = (f("left") + (u - f("u_min")) * f("scale")) as i64;
        let y = (f("bottom") - (v - f("v_min")) * f("scale")) as i64;
        assert!(is_red(at(x, y)), "no red mark at the collision at ({u}, {v})");
    }
    // And red nowhere in the top view over the ridge's flat top, which is clear.
    let top_x = (f("left") + (117.5 - f("u_min")) * f("scale")) as i64;
    for y in (f("bottom") - (125.0 - f("v_min")) * f("scale")) as i64
        ..(f("bottom") - (110.0 - f("v_min")) * f("scale")) as i64
    {
        for x in top_x - 20..top_x + 20 {
            assert!(!is_red(at(x, y)), "red over the clear top at pixel ({x}, {y})");
        }
    }
    // With no collision, no red at all.
    let clear_png = dir.path().join("clear.png");
    let stl = repo(SADDLE_STL);
    let args = [
        "--mesh",
        stl.to_str().unwrap(),
        "--pattern",
        "hilbert:order=4,size=20",
        "--preview",
        clear_png.to_str().unwrap(),
    ];
    run_filter(&args, SADDLE_GCODE);
    let (_, _, rgb) = pixels(&clear_png);
    assert_eq!(rgb.chunks(3).filter(|p| is_red(p)).count(), 0);
    // The same drawing as SVG, by the file's extension.
    let svg = dir.path().join("clear.svg");
    let args =
        ["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=4,size=20", "--preview", svg.to_str().unwrap()];
    run_filter(&args, SADDLE_GCODE);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("conformal preview"), "{}", &text[..80.min(text.len())]);
}
