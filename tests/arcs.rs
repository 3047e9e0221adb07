//! A mandrel whose walls are arcs. No slicer on this machine writes G2/G3 (CuraEngine has no arc
//! fitting, PrusaSlicer gained it in 2.6, Debian has 2.5), so the test welds arcs into a real
//! CuraEngine slice of a round mandrel the way ArcWelder does: runs of wall segments whose
//! vertices lie on one circle become one G2/G3 with the same end point and E.

mod common;
use common::*;

const DOME_STL: &str = "tests/fixtures/dome.stl";
const DOME_GCODE: &str = "tests/fixtures/dome.gcode";
const PATTERN: &str = "hilbert:order=4,size=16";

fn number(line: &str, axis: char) -> Option<f64> {
    line.split_whitespace().find_map(|w| w.strip_prefix(axis)).and_then(|v| v.parse().ok())
}

/// The circle through three points, if they are not collinear.
fn circle(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<([f64; 2], f64)> {
    let d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]));
    if d.abs() < 1e-9 {
        return None;
    }
    let sq = |p: [f64; 2]| p[0] * p[0] + p[1] * p[1];
    let x = (sq(a) * (b[1] - c[1]) + sq(b) * (c[1] - a[1]) + sq(c) * (a[1] - b[1])) / d;
    let y = (sq(a) * (c[0] - b[0]) + sq(b) * (a[0] - c[0]) + sq(c) * (b[0] - a[0])) / d;
    Some(([x, y], (a[0] - x).hypot(a[1] - y)))
}

/// The slice with each outer wall's runs of co-circular extrusions (within 0.01 mm, at most a
/// quarter turn) replaced by G2/G3 arcs; returns the text and the number of arcs.
fn weld(gcode: &str) -> (String, usize) {
    let lines: Vec<&str> = gcode.lines().collect();
    let mut out: Vec<String> = Vec::with_capacity(lines.len());
    let mut at = [0.0f64; 2];
    let mut in_wall = false;
    let mut arcs = 0;
    let mut i = 0;
    let is_extrusion = |l: &str| l.starts_with("G1 ") && number(l, 'E').is_some() && number(l, 'X').is_some();
    let xy = |l: &str, from: [f64; 2]| [number(l, 'X').unwrap_or(from[0]), number(l, 'Y').unwrap_or(from[1])];
    while i < lines.len() {
        let line = lines[i];
        if line.starts_with(";TYPE:") {
            in_wall = line == ";TYPE:WALL-OUTER";
        }
        if in_wall && is_extrusion(line) {
            // The longest run from here whose points all lie on the circle through its ends and middle.
            let mut points = vec![at];
            let mut j = i;
            while j < lines.len() && is_extrusion(lines[j]) {
                points.push(xy(lines[j], *points.last().unwrap()));
                j += 1;
            }
            let mut best = None;
            for end in (3..points.len().min(25)).rev() {
                let run = &points[..=end];
                if let Some((centre, radius)) = circle(run[0], run[end / 2], run[end]) {
                    let on = run.iter().all(|p| ((p[0] - centre[0]).hypot(p[1] - centre[1]) - radius).abs() <= 0.01);
                    if on && radius < 100.0 {
                        best = Some((end, centre));
                        break;
                    }
                }
            }
            if let Some((end, centre)) = best {
                let (a, m, b) = (points[0], points[end / 2], points[end]);
                let turn = (m[0] - a[0]) * (b[1] - m[1]) - (m[1] - a[1]) * (b[0] - m[0]);
                let last = lines[i + end - 1];
                let feed = number(line, 'F').map(|f| format!(" F{f}")).unwrap_or_default();
                out.push(format!(
                    "{}{feed} X{:.3} Y{:.3} I{:.3} J{:.3} E{:.5}",
                    if turn > 0.0 { "G3" } else { "G2" },
                    b[0],
                    b[1],
                    centre[0] - a[0],
                    centre[1] - a[1],
                    number(last, 'E').unwrap()
                ));
                arcs += 1;
                at = b;
                i += end;
                continue;
            }
        }
        if line.starts_with("G0 ") || line.starts_with("G1 ") {
            at = xy(line, at);
        }
        out.push(line.to_string());
        i += 1;
    }
    (out.join("\n") + "\n", arcs)
}

#[test]
fn a_mandrel_with_arcs_is_read_as_the_walls_it_prints_and_passes_through_untouched() {
    let original = std::fs::read_to_string(repo(DOME_GCODE)).unwrap();
    let (welded, arcs) = weld(&original);
    assert!(arcs >= 100, "the weld made only {arcs} arcs");
    let dir = tempfile::tempdir().unwrap();
    let welded_path = dir.path().join("dome_arcs.gcode");
    std::fs::write(&welded_path, &welded).unwrap();

    let args = ["--mesh", DOME_STL, "--pattern", PATTERN];
    let (plain_out, plain) = report_of(&args, DOME_GCODE);
    let (arc_out, arc) = report_of(&args, welded_path.to_str().unwrap());

    // Placement was found from the arcs as from the segments they replace: the same offset, as
    // many wall samples, the same residual (arcs read as chords would cut 0.1 mm+ inside the
    // wall; arcs left unread would leave a fraction of the samples).
    assert_eq!(arc["offset_source"], "detected");
    for k in 0..3 {
        let (a, b) = (arc["offset"][k].as_f64().unwrap(), plain["offset"][k].as_f64().unwrap());
        assert!((a - b).abs() <= 0.002, "offset {k}: {a} with arcs, {b} without");
    }
    assert_eq!(arc["fit_misfit"], 0);
    let samples = |r: &serde_json::Value| r["fit_samples"].as_f64().unwrap();
    assert!(
        samples(&arc) >= 0.8 * samples(&plain),
        "{} wall samples with arcs, {} without",
        samples(&arc),
        samples(&plain)
    );
    let residual = |r: &serde_json::Value| r["fit_residual_mm"].as_f64().unwrap();
    assert!(
        (residual(&arc) - residual(&plain)).abs() <= 0.02,
        "residual {} with arcs, {}",
        residual(&arc),
        residual(&plain)
    );

    // Every arc passes through byte for byte; the pattern appended is the same as without arcs.
    let oracle = Oracle::load(DOME_STL);
    check_combined(&welded, &arc_out, &oracle, &CURA_DEFAULTS);
    let block = |input: &str, output: &str| {
        let lines: Vec<&str> = output.lines().collect();
        lines[block_lines(input, output)].join("\n")
    };
    // The same pattern, to within what the tiny difference in the fitted offset moves it.
    let (with_arcs, without) = (block(&welded, &arc_out), block(&original, &plain_out));
    assert_eq!(with_arcs.lines().count(), without.lines().count());
    for (a, b) in with_arcs.lines().zip(without.lines()) {
        for axis in ['X', 'Y', 'Z', 'E'] {
            let (p, q) = (number(a, axis), number(b, axis));
            assert!(p.is_some() == q.is_some() && (p.unwrap_or(0.0) - q.unwrap_or(0.0)).abs() <= 0.003, "{a} vs {b}");
        }
    }
    assert_eq!(plain["points"], arc["points"]);
}
