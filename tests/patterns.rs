//! The patterns, built in and the user's own, as they come out of the binary.

mod common;
use common::*;
use std::collections::{HashMap, HashSet};

/// `conformal project` on the saddle: the projected paths, x, y, z.
fn projected(pattern: &str) -> Vec<Vec<[f64; 3]>> {
    let stl = repo(SADDLE_STL);
    let out = conformal().args(["project", "--mesh", stl.to_str().unwrap(), "--pattern", pattern]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut paths: Vec<Vec<[f64; 3]>> = Vec::new();
    for line in String::from_utf8(out.stdout).unwrap().lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        if paths.len() <= v[0] as usize {
            paths.push(Vec::new());
        }
        paths[v[0] as usize].push([v[1], v[2], v[3]]);
    }
    paths
}

/// Direction of a segment in the plane, in degrees, 0 ≤ d < 180.
fn direction(a: [f64; 3], b: [f64; 3]) -> f64 {
    (b[1] - a[1]).atan2(b[0] - a[0]).to_degrees().rem_euclid(180.0)
}

/// The distinct directions of all segments, each within `tolerance` degrees of one of them.
fn directions(paths: &[Vec<[f64; 3]>], tolerance: f64) -> Vec<f64> {
    let mut found: Vec<f64> = Vec::new();
    for p in paths {
        for w in p.windows(2) {
            let d = direction(w[0], w[1]);
            let same = |f: &f64| (f - d).abs() <= tolerance || (180.0 - (f - d).abs()) <= tolerance;
            if !found.iter().any(same) {
                found.push(d);
            }
        }
    }
    found.sort_by(f64::total_cmp);
    found
}

fn key(p: [f64; 3]) -> (i64, i64) {
    ((p[0] * 1e4).round() as i64, (p[1] * 1e4).round() as i64)
}

/// Undirected segments as keys; panics if one is printed twice.
fn segments_once(paths: &[Vec<[f64; 3]>]) -> HashSet<((i64, i64), (i64, i64))> {
    let mut seen = HashSet::new();
    for p in paths {
        for w in p.windows(2) {
            let (a, b) = (key(w[0]), key(w[1]));
            assert!(seen.insert((a.min(b), a.max(b))), "the segment {:?}–{:?} is printed twice", w[0], w[1]);
        }
    }
    seen
}

/// A maximal straight run of a path: a lattice wall, through its subdivision points.
struct Wall {
    direction: f64,
    length: f64,
    ends: [(i64, i64); 2],
}

fn walls(paths: &[Vec<[f64; 3]>]) -> Vec<Wall> {
    let mut out = Vec::new();
    for p in paths {
        let mut start = 0;
        for i in 1..p.len() {
            let turns = i + 1 == p.len() || (direction(p[i - 1], p[i]) - direction(p[i], p[i + 1])).abs() > 1e-3;
            if turns {
                let length = (p[i][0] - p[start][0]).hypot(p[i][1] - p[start][1]);
                out.push(Wall { direction: direction(p[start], p[i]), length, ends: [key(p[start]), key(p[i])] });
                start = i;
            }
        }
    }
    out
}

#[test]
fn hexagonal_walls_run_three_ways_60_degrees_apart_each_printed_once_in_the_fewest_paths() {
    let paths = projected("hexagonal:cell=3,rows=4,cols=5");
    let dirs = directions(&paths, 1e-3);
    assert_eq!(dirs.len(), 3, "{dirs:?}");
    assert!((dirs[1] - dirs[0] - 60.0).abs() < 1e-3 && (dirs[2] - dirs[1] - 60.0).abs() < 1e-3, "{dirs:?}");
    let segments = segments_once(&paths);
    // Euler: a graph with 2k odd corners needs k paths, and no fewer.
    let mut degree: HashMap<(i64, i64), usize> = HashMap::new();
    for (a, b) in &segments {
        *degree.entry(*a).or_default() += 1;
        *degree.entry(*b).or_default() += 1;
    }
    let odd = degree.values().filter(|d| *d % 2 == 1).count();
    assert_eq!(paths.len(), odd / 2);
    // Every wall 3 mm, and shared: with 4 × 5 cells, V − E + F = 2 where F = 20 cells + the outside.
    let walls = walls(&paths);
    assert!(walls.iter().all(|w| (w.length - 3.0).abs() < 1e-3));
    let corners: HashSet<(i64, i64)> = walls.iter().flat_map(|w| w.ends).collect();
    assert_eq!(corners.len() as i64 - walls.len() as i64 + 21, 2);
}

#[test]
fn reentrant_struts_and_mirrored_legs_keep_their_lengths() {
    let paths = projected("reentrant:strut=4,leg=2.5,angle=25,rows=3,cols=4");
    let dirs = directions(&paths, 1e-3);
    assert_eq!(dirs.len(), 3, "{dirs:?}");
    assert!(
        (dirs[0] - 25.0).abs() < 1e-3 && (dirs[1] - 90.0).abs() < 1e-3 && (dirs[2] - 155.0).abs() < 1e-3,
        "{dirs:?}"
    );
    segments_once(&paths);
    for w in walls(&paths) {
        let expected = if (w.direction - 90.0).abs() < 1e-3 { 4.0 } else { 2.5 };
        assert!((w.length - expected).abs() < 1e-3, "a wall at {:.3}° is {:.4} mm", w.direction, w.length);
    }
}

#[test]
fn the_papers_hilbert_rules_as_an_lsystem_are_hilbert() {
    let hilbert = projected("hilbert:order=4,size=20");
    assert_eq!(hilbert[0].len(), 256 + 255 * 2, "20/15 mm steps split in two");
    let rules = projected("lsystem:axiom=X,rules=X->-YF+XFX+FY-;Y->+XF-YFY-FX+,angle=90,iterations=4,size=20");
    assert_eq!(rules, hilbert);
    let file = repo("tests/fixtures/hilbert.lsys");
    let from_file = projected(&format!("lsystem:file={},size=20", file.display()));
    assert_eq!(from_file, hilbert);
}

/// The filter with `patterns` on the saddle, then each conformal layer's printed paths in XY.
fn printed(patterns: &[&str], extra: &[&str]) -> (Vec<Vec<Vec<[f64; 2]>>>, serde_json::Value) {
    let stl = repo(SADDLE_STL);
    let mut args = vec!["--mesh", stl.to_str().unwrap()];
    for p in patterns {
        args.extend(["--pattern", p]);
    }
    args.extend(extra);
    let (output, report) = report_of(&args, SADDLE_GCODE);
    let input = std::fs::read_to_string(repo(SADDLE_GCODE)).unwrap();
    let layers = extra.iter().position(|a| *a == "--layers").map_or(1, |i| extra[i + 1].parse().unwrap());
    check_combined(&input, &output, &Oracle::load(SADDLE_STL), &Expect { layers, ..CURA_DEFAULTS });
    let flat = printed_paths(&input, &output)
        .into_iter()
        .map(|layer| layer.into_iter().map(|p| p.into_iter().map(|q| [q[0], q[1]]).collect()).collect())
        .collect();
    (flat, report)
}

/// These drawings reach the saddle's low rims, where the default head's cylinder meets the high
/// ridges beside them; what is tested here is where the paths go, so that is allowed.
const RIMS: &[&str] = &["--on-collision", "warn"];

/// Points are written with 3 decimals.
const WRITTEN: f64 = 1.5e-3;

#[test]
fn a_points_file_prints_its_paths_where_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("track.csv");
    std::fs::write(
        &file,
        "# a conductive track and a pad outline, in bed mm\nx,y\n108,110\n115,110\n115,118.5\n126.25,118.5\n\n\
         120,124\n124,124,0\n124,127\n120,127\n120,124\n",
    )
    .unwrap();
    let (layers, report) = printed(&[&format!("points:file={},keep=true", file.display())], &["--max-segment", "0.2"]);
    assert_eq!(report["missed"], 0);
    let sources = vec![
        vec![[108.0, 110.0], [115.0, 110.0], [115.0, 118.5], [126.25, 118.5]],
        vec![[120.0, 124.0], [124.0, 124.0], [124.0, 127.0], [120.0, 127.0], [120.0, 124.0]],
    ];
    assert_prints_the_paths(&sources, &layers[0], WRITTEN);
}

#[test]
fn an_inkscape_drawing_prints_as_drawn_in_bed_millimetres() {
    // tests/fixtures/drawing_source.svg, through Inkscape (make_drawings.sh): on a 235 mm page whose
    // bottom-left is the bed's origin, a layer moved by translate(1,-1) holds a rect, a circle and
    // a polyline. In bed coordinates, y up: (x_svg + 1, 235 − (y_svg − 1)).
    for file in ["tests/fixtures/inkscape.svg", "tests/fixtures/inkscape_plain.svg"] {
        let spec = format!("svg:file={},keep=true", repo(file).display());
        let (layers, _) = printed(&[&spec], RIMS);
        let paths = &layers[0];
        assert_eq!(paths.len(), 3, "{file}: rect, circle, polyline");
        let rect = vec![[108.0, 114.0], [116.0, 114.0], [116.0, 108.0], [108.0, 108.0], [108.0, 114.0]];
        let wave = vec![[108.0, 120.0], [112.0, 126.0], [116.0, 120.0], [120.0, 126.0], [124.0, 120.0], [128.0, 126.0]];
        let round_the_centre = |p: &&Vec<[f64; 2]>| p.iter().all(|q| (q[0] - 123.0).hypot(q[1] - 111.0) < 5.0);
        let ring: Vec<&Vec<[f64; 2]>> = paths.iter().filter(round_the_centre).collect();
        assert_eq!(ring.len(), 1, "{file}: one ring");
        let others: Vec<Vec<[f64; 2]>> = paths.iter().filter(|p| !std::ptr::eq(*p, ring[0])).cloned().collect();
        assert_prints_the_paths(&[rect, wave], &others, WRITTEN);
        // The circle: centre (123, 111), radius 4, closed, all the way round.
        let ring = ring[0];
        for q in ring {
            let r = (q[0] - 123.0).hypot(q[1] - 111.0);
            assert!((r - 4.0).abs() < 0.01 + WRITTEN, "{file}: a ring point {r} mm from the centre");
        }
        assert!((ring[0][0] - ring[ring.len() - 1][0]).abs() < WRITTEN);
        let turned: f64 = ring
            .windows(2)
            .map(|w| {
                let a = (w[0][1] - 111.0).atan2(w[0][0] - 123.0);
                let b = (w[1][1] - 111.0).atan2(w[1][0] - 123.0);
                (b - a + 3.0 * std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
            })
            .sum();
        assert!((turned.abs() - 2.0 * std::f64::consts::PI).abs() < 1e-6, "{file}: the ring turns {turned} rad");
    }
}

#[test]
fn a_kicad_plot_prints_its_track_joined_into_one_run_without_retractions() {
    // tests/fixtures/kicad_tracks.py lays one track through these board points (mm, y down) and
    // plots F.Cu on an A4 page 210.0072 mm high; KiCad writes each segment as its own <path>, out of order.
    const BOARD: [[f64; 2]; 10] = [
        [110.0, 100.0],
        [110.0, 84.0],
        [114.0, 84.0],
        [114.0, 100.0],
        [118.0, 100.0],
        [118.0, 84.0],
        [122.0, 84.0],
        [122.0, 100.0],
        [126.0, 100.0],
        [126.0, 80.0],
    ];
    let bed: Vec<[f64; 2]> = BOARD.iter().map(|p| [p[0], 210.0072 - p[1]]).collect();
    let spec = format!("svg:file={},keep=true", repo("tests/fixtures/kicad_tracks.svg").display());
    let (layers, report) = printed(&[&spec], RIMS);
    // Ordered end to start, the nine segments print as one run, the whole track: one travel, from
    // the mandrel.
    assert_prints_the_paths(&[bed], &layers[0], WRITTEN);
    assert_eq!(report["travel"]["retractions"], 1);
    assert!(report["naive_travel"]["retractions"].as_u64().unwrap() > 5, "{report}");
}

/// The extrusion paths of a slice's first layer, by this test's own reading: from the first layer
/// marker to the second, skirt left out.
fn first_layer_paths(text: &str, marker: &str, skirt: &str) -> Vec<Vec<[f64; 2]>> {
    let lines: Vec<&str> = text.lines().collect();
    let mut markers = lines.iter().enumerate().filter(|(_, l)| l.starts_with(marker)).map(|(i, _)| i);
    let (start, end) = (markers.next().unwrap(), markers.next().unwrap());
    let mut paths: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut in_skirt = false;
    let mut next = moves(text).into_iter().peekable();
    for (i, line) in lines.iter().enumerate().take(end).skip(start) {
        if let Some(kind) = line.strip_prefix(";TYPE:") {
            in_skirt = kind == skirt;
        }
        while let Some(m) = next.next_if(|m| m.line <= i) {
            if m.line != i {
                continue;
            }
            if m.extrudes() && !in_skirt {
                let (a, b) = ([m.from[0], m.from[1]], [m.to[0], m.to[1]]);
                match paths.last_mut() {
                    Some(p) if p.last() == Some(&a) => p.push(b),
                    _ => paths.push(vec![a, b]),
                }
            } else if m.xy_length() > 0.0 || m.de < 0.0 {
                paths.push(Vec::new());
            }
        }
    }
    paths.retain(|p| !p.is_empty());
    paths
}

#[test]
fn planar_slices_print_their_first_layer_extrusions_where_they_are() {
    // A flat window grid (tests/fixtures/lattice.stl) sliced at the bed centre, like the saddle, by
    // CuraEngine and by PrusaSlicer; the first layer's walls go onto the saddle in place.
    let slices = [
        ("tests/fixtures/lattice.gcode", ";LAYER:", "SKIRT"),
        ("tests/fixtures/lattice_prusa.gcode", ";LAYER_CHANGE", "Skirt/Brim"),
    ];
    for (file, marker, skirt) in slices {
        let file = repo(file);
        let sources = first_layer_paths(&std::fs::read_to_string(&file).unwrap(), marker, skirt);
        assert!(sources.len() >= 10, "{} paths", sources.len());
        let (layers, report) = printed(&[&format!("gcode:file={},keep=true", file.display())], RIMS);
        assert_eq!(report["missed"], 0);
        assert_prints_the_paths(&sources, &layers[0], WRITTEN);
    }
}

#[test]
fn rotate_90_lays_the_sinusoids_of_alternate_layers_across_each_other() {
    // Three sinusoids, amplitude 1.5, wavelength 8, 5 apart, 20 long, centred on the footprint's
    // centre (117.5, 117.5): axes at y = 112.5, 117.5, 122.5, starting at x = 107.5.
    let sine = "sine:amplitude=1.5,wavelength=8,spacing=5,count=3,length=20";
    let (layers, _) = printed(&[sine], &["--layers", "3", "--layer-strategy", "rotate=90"]);
    let c = [117.5, 117.5];
    let on_sine = |q: [f64; 2]| {
        [112.5, 117.5, 122.5].iter().any(|axis| {
            let wave = axis + 1.5 * (std::f64::consts::TAU * (q[0] - 107.5) / 8.0).sin();
            (q[1] - wave).abs() < 2e-3 + WRITTEN
        })
    };
    // Turned back a quarter, clockwise, about the centre.
    let back = |q: [f64; 2]| [c[0] + (q[1] - c[1]), c[1] - (q[0] - c[0])];
    for (k, layer) in layers.iter().enumerate() {
        assert_eq!(layer.len(), 3, "layer {}: three curves", k + 1);
        for path in layer {
            let (a, b) = (path[0], path[path.len() - 1]);
            let along_x = (b[0] - a[0]).abs() > 19.9 && (b[1] - a[1]).abs() < 1e-6 + WRITTEN;
            let along_y = (b[1] - a[1]).abs() > 19.9 && (b[0] - a[0]).abs() < 1e-6 + WRITTEN;
            // Layer k + 1 is layer 1 turned k quarters about the centre: across it on alternate layers.
            assert!(if k % 2 == 0 { along_x } else { along_y }, "layer {}: a curve from {a:?} to {b:?}", k + 1);
            for &q in path {
                let unturned = (0..k).fold(q, |q, _| back(q));
                assert!(on_sine(unturned), "layer {}: {q:?} is off the sinusoids", k + 1);
            }
        }
    }
}

/// Straight-line travel between the printed paths of the output, from the mandrel's last position.
fn measured_travel(input: &str, output: &str) -> f64 {
    let block = block_lines(input, output);
    let before = moves(output).into_iter().rfind(|m| m.line < block.start).unwrap().to;
    let mut here = [before[0], before[1], before[2]];
    let mut total = 0.0;
    for layer in printed_paths(input, output) {
        for path in layer {
            let d: f64 = (0..3).map(|i| (path[0][i] - here[i]).powi(2)).sum::<f64>().sqrt();
            total += d;
            here = path[path.len() - 1];
        }
    }
    total
}

#[test]
fn ordering_several_patterns_cuts_their_travel_and_the_report_says_how_much() {
    // Four small spirals at the corners, given in a criss-cross order.
    let corners = ["108,108", "127,127", "127,108", "108,127"];
    let specs: Vec<String> = corners.iter().map(|c| format!("spiral:spacing=1,radius=2,center={c}")).collect();
    let specs: Vec<&str> = specs.iter().map(String::as_str).collect();
    let stl = repo(SADDLE_STL);
    let input = std::fs::read_to_string(repo(SADDLE_GCODE)).unwrap();
    let run = |order: &str| {
        let mut args = vec!["--mesh", stl.to_str().unwrap(), "--layers", "2", "--order", order];
        for s in &specs {
            args.extend(["--pattern", s]);
        }
        report_of(&args, SADDLE_GCODE)
    };
    let (nearest, report) = run("nearest");
    let (given, given_report) = run("given");
    let travel = |r: &serde_json::Value, key: &str| r[key]["length_mm"].as_f64().unwrap();
    // The report's figures are what the files do.
    assert!((measured_travel(&input, &nearest) - travel(&report, "travel")).abs() < 0.01);
    assert!((measured_travel(&input, &given) - travel(&given_report, "travel")).abs() < 0.01);
    assert!((travel(&given_report, "travel") - travel(&given_report, "naive_travel")).abs() < 1e-9);
    assert!((travel(&report, "naive_travel") - travel(&given_report, "travel")).abs() < 1e-9);
    // And ordering cuts it by more than a third.
    assert!(travel(&report, "travel") < 0.67 * travel(&report, "naive_travel"), "{report}");
    // Eight paths, and the second layer starts right above the first's end: seven retractions.
    assert_eq!(report["travel"]["retractions"], 7);
    assert_eq!(given_report["travel"]["retractions"], 7);
}

#[test]
fn same_repeats_the_first_layer_and_alternate_takes_the_patterns_in_turn() {
    let a = "zigzag:spacing=2,width=10,height=4,center=110,110";
    let b = "spiral:spacing=1,radius=3,center=125,125";
    let (layers, _) = printed(&[a], &["--layers", "2", "--layer-strategy", "same"]);
    assert_eq!(layers[0], layers[1], "the same path, the same way round");
    let (reversed, _) = printed(&[a], &["--layers", "2"]);
    let back: Vec<[f64; 2]> = reversed[1][0].iter().rev().copied().collect();
    assert_eq!(back, reversed[0][0], "reverse, the default, runs it backwards");
    let (layers, _) = printed(&[a, b], &["--layers", "3", "--layer-strategy", "alternate"]);
    let near = |layer: &Vec<Vec<[f64; 2]>>, x: f64| layer.iter().flatten().all(|q| (q[0] - x).abs() < 6.0);
    assert!(near(&layers[0], 110.0) && near(&layers[1], 125.0) && near(&layers[2], 110.0));
}
