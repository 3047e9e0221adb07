//! Test helpers: the binary, the repo's files, and checks that are independent of the library:
//! an STL oracle read with `stl_io` and cast by brute force, and a small G-code interpreter.
#![allow(dead_code)]

pub mod slices;

use assert_cmd::Command;
use std::f64::consts::PI;
use std::path::PathBuf;

pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

pub fn conformal() -> Command {
    Command::cargo_bin("conformal").unwrap()
}

pub const SADDLE_STL: &str = "examples/saddle.stl";
pub const SADDLE_GCODE: &str = "examples/saddle.gcode";

/// The mesh read by another reader, for checking the tool's output against.
pub struct Oracle {
    triangles: Vec<[[f64; 3]; 3]>,
}

impl Oracle {
    pub fn load(path: &str) -> Self {
        let mut file = std::fs::File::open(repo(path)).unwrap();
        let mesh = stl_io::read_stl(&mut file).unwrap();
        let v = |i: usize| mesh.vertices[i].0.map(f64::from);
        let triangles = mesh.faces.iter().map(|f| f.vertices.map(v)).collect();
        Self { triangles }
    }

    /// The highest surface above (x, y), in the mesh's coordinates, by testing every triangle.
    pub fn top_z(&self, x: f64, y: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        for [a, b, c] in &self.triangles {
            let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            if det.abs() < 1e-12 {
                continue;
            }
            let l1 = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
            let l2 = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
            let l0 = 1.0 - l1 - l2;
            let eps = 1e-9;
            if l0 >= -eps && l1 >= -eps && l2 >= -eps {
                let z = l0 * a[2] + l1 * b[2] + l2 * c[2];
                best = Some(best.map_or(z, |m: f64| m.max(z)));
            }
        }
        best
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// 0-based line number in the file.
    pub line: usize,
    /// The extruder that made it, as the last `T<n>` chose.
    pub tool: u8,
    pub rapid: bool,
    pub from: [f64; 3],
    pub to: [f64; 3],
    /// Filament fed (mm); negative for retraction.
    pub de: f64,
}

impl Move {
    pub fn xy_length(&self) -> f64 {
        (self.to[0] - self.from[0]).hypot(self.to[1] - self.from[1])
    }

    pub fn length(&self) -> f64 {
        let d: Vec<f64> = (0..3).map(|i| self.to[i] - self.from[i]).collect();
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    pub fn extrudes(&self) -> bool {
        self.de > 0.0 && self.xy_length() > 0.0
    }
}

/// Every G0/G1 of a file, interpreted with G90/G91, M82/M83 and G92.
pub fn moves(text: &str) -> Vec<Move> {
    let (mut pos, mut e) = ([0.0f64; 3], 0.0f64);
    let (mut rel_xyz, mut rel_e) = (false, false);
    let mut tool = 0u8;
    let mut out = Vec::new();
    for (line, raw) in text.lines().enumerate() {
        let code = raw.split(';').next().unwrap().trim();
        let words: Vec<(char, f64)> = code
            .split_whitespace()
            .filter_map(|w| {
                let c = w.chars().next()?.to_ascii_uppercase();
                Some((c, w[1..].parse::<f64>().ok()?))
            })
            .collect();
        let get = |c: char| words.iter().find(|(l, _)| *l == c).map(|(_, v)| *v);
        match words.first() {
            Some(('G', g)) if *g == 0.0 || *g == 1.0 => {
                let from = pos;
                for (i, axis) in ['X', 'Y', 'Z'].into_iter().enumerate() {
                    if let Some(v) = get(axis) {
                        pos[i] = if rel_xyz { pos[i] + v } else { v };
                    }
                }
                let de = match get('E') {
                    Some(v) if rel_e || rel_xyz => v,
                    Some(v) => v - e,
                    None => 0.0,
                };
                e += de;
                out.push(Move { line, tool, rapid: *g == 0.0, from, to: pos, de });
            }
            Some(('G', g)) if *g == 90.0 => rel_xyz = false,
            Some(('G', g)) if *g == 91.0 => rel_xyz = true,
            Some(('G', g)) if *g == 92.0 => e = get('E').unwrap_or(e),
            Some(('M', m)) if *m == 82.0 => rel_e = false,
            Some(('M', m)) if *m == 83.0 => rel_e = true,
            Some(('T', t)) => tool = *t as u8,
            _ => {}
        }
    }
    out
}

/// The lines the tool inserted: from the layer markers before its `;CONFORMAL:` line, as many as
/// the output gained.
pub fn block_lines(input: &str, output: &str) -> std::ops::Range<usize> {
    let out_lines: Vec<&str> = output.lines().collect();
    let mut start = out_lines.iter().position(|l| l.starts_with(";CONFORMAL:")).expect("a conformal block");
    // The new layer's markers and its progress line come before the `;CONFORMAL:` line.
    let markers = [";LAYER:", ";TYPE:", ";LAYER_CHANGE", ";Z:", ";HEIGHT:", "M73 "];
    while markers.iter().any(|m| out_lines[start - 1].starts_with(m)) {
        start -= 1;
    }
    start..start + out_lines.len() - input.lines().count()
}

/// Header lines the tool may rewrite (README: "Lines the tool rewrites").
pub const REWRITTEN: [&str; 4] = [";LAYER_COUNT:", ";TIME:", ";Filament used:", ";M"];

pub struct Expect {
    pub offset: [f64; 3],
    pub layer_height: f64,
    pub line_width: f64,
    pub filament_diameter: f64,
    pub layers: usize,
}

pub const CURA_DEFAULTS: Expect =
    Expect { offset: [117.5, 117.5, 0.0], layer_height: 0.2, line_width: 0.4, filament_diameter: 1.75, layers: 1 };

/// The statistics lines of PrusaSlicer and its forks that the tool rewrites (README: "What the
/// combined file holds"): filament, time, OrcaSlicer's layer counts and the progress lines.
pub const PRUSA_REWRITTEN: [&str; 5] =
    ["; filament used [mm] =", "; filament used [cm3] =", "; estimated printing time", "; total layer", "M73 "];

/// Every property of must-show 1, checked on the bytes the tool wrote.
pub fn check_combined(input: &str, output: &str, oracle: &Oracle, expect: &Expect) {
    let block = block_lines(input, output);
    let in_lines: Vec<&str> = input.lines().collect();
    let out_lines: Vec<&str> = output.lines().collect();
    let prusa = input.contains("\n;LAYER_CHANGE");
    let (rewritten, marker): (&[&str], &str) =
        if prusa { (&PRUSA_REWRITTEN, ";LAYER_CHANGE") } else { (&REWRITTEN, ";LAYER:") };

    // The mandrel's lines are unchanged, but for the listed header rewrites.
    let outside = (0..block.start).chain(block.end..out_lines.len());
    for (i, o) in outside.enumerate() {
        let (a, b) = (in_lines[i], out_lines[o]);
        if a != b {
            assert!(rewritten.iter().any(|p| a.starts_with(p)), "mandrel line {} changed: {a:?} -> {b:?}", i + 1);
        }
    }
    if !prusa {
        let count = |text: &[&str]| -> i64 {
            text.iter().find_map(|l| l.strip_prefix(";LAYER_COUNT:")).unwrap().parse().unwrap()
        };
        assert_eq!(count(&out_lines), count(&in_lines) + expect.layers as i64);
    }
    let new_layers = out_lines[block.clone()].iter().filter(|l| l.starts_with(marker)).count();
    assert_eq!(new_layers, expect.layers);

    let all = moves(output);
    let in_block: Vec<&Move> = all.iter().filter(|m| block.contains(&m.line)).collect();
    let layer_of = |line: usize| out_lines[block.start..=line].iter().filter(|l| l.starts_with(marker)).count();
    let filament_per_mm3 = 1.0 / (PI * (expect.filament_diameter / 2.0).powi(2));
    let ratio = expect.line_width * expect.layer_height * filament_per_mm3;
    let [ox, oy, oz] = expect.offset;
    let extrusions: Vec<&&Move> = in_block.iter().filter(|m| m.extrudes()).collect();
    assert!(extrusions.len() > 100, "only {} extrusions", extrusions.len());
    for m in &extrusions {
        let [x, y, z] = m.to;
        let surface = oracle.top_z(x - ox, y - oy).expect("an extrusion point above the mesh") + oz;
        let k = layer_of(m.line) as f64;
        let above = z - surface;
        assert!(
            (above - k * expect.layer_height).abs() <= 0.03,
            "line {}: {above:.4} mm above the mesh in layer {k}",
            m.line + 1
        );
        assert!(m.xy_length() <= 1.0, "line {}: extrusion of {:.3} mm in XY", m.line + 1, m.xy_length());
        assert!((m.de - ratio * m.length()).abs() <= 2e-5, "line {}: E {} for {:.4} mm", m.line + 1, m.de, m.length());
    }
    // Travels clear every printed point near their path by 0.2 mm.
    for t in in_block.iter().filter(|m| m.rapid && m.xy_length() > 0.0) {
        for p in &extrusions {
            let (a, b, q) = (t.from, t.to, p.to);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let s = (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            let near = (a[0] + s * dx - q[0]).hypot(a[1] + s * dy - q[1]) <= 1.0;
            let z = a[2] + s * (b[2] - a[2]);
            assert!(
                !near || z >= q[2] + 0.2,
                "travel at line {} passes {:.3} mm over the pattern",
                t.line + 1,
                z - q[2]
            );
        }
    }
    // The end code's retraction still retracts by what it did.
    if in_lines[block.start] == "G10" {
        let block_text = &out_lines[block.clone()];
        let last = block_text.iter().rposition(|l| *l == "G10" || *l == "G11");
        assert!(last.is_none_or(|i| block_text[i] == "G11"), "the block leaves the filament retracted");
        return;
    }
    // The first extruder move after the block (Cura's final retraction) does what it did before.
    let shift = block.end - block.start;
    let final_in = moves(input).into_iter().find(|m| m.line >= block.start && m.de != 0.0);
    match final_in {
        Some(a) => {
            let b = all.iter().find(|m| m.line == a.line + shift).expect("it is still there");
            assert!((a.de - b.de).abs() < 1e-9, "the first E move after the block, {}, became {}", a.de, b.de);
            assert!(prusa || a.de < 0.0, "Cura's final retraction");
        }
        None => assert!(prusa, "Cura's file ends with a retraction"),
    }
}

pub fn run_filter(args: &[&str], gcode: &str) -> String {
    let out = conformal().args(args).arg(repo(gcode)).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

pub fn report_of(args: &[&str], gcode: &str) -> (String, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--report", report.to_str().unwrap()]);
    let output = run_filter(&all, gcode);
    (output, serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap())
}

/// The extruded paths of each conformal layer, as the output's own moves give them: a path is a
/// run of extrusions each starting where the last ended.
pub fn printed_paths(input: &str, output: &str) -> Vec<Vec<Vec<[f64; 3]>>> {
    let block = block_lines(input, output);
    let lines: Vec<&str> = output.lines().collect();
    let mut layers: Vec<Vec<Vec<[f64; 3]>>> = Vec::new();
    let all = moves(output);
    let mut next_move = all.iter().peekable();
    for i in block {
        if lines[i].starts_with(";LAYER:") || lines[i] == ";LAYER_CHANGE" {
            layers.push(Vec::new());
        }
        while let Some(m) = next_move.next_if(|m| m.line <= i) {
            if m.line != i || layers.is_empty() {
                continue;
            }
            let layer = layers.last_mut().unwrap();
            if m.extrudes() {
                match layer.last_mut() {
                    Some(path) if path.last() == Some(&m.from) => path.push(m.to),
                    _ => layer.push(vec![m.from, m.to]),
                }
            } else if m.xy_length() > 0.0 || m.de < 0.0 {
                // A travel or a retraction: the next extrusion starts a new path.
                layer.push(Vec::new());
            }
        }
    }
    for layer in &mut layers {
        layer.retain(|p| !p.is_empty());
    }
    layers
}

fn near(a: [f64; 2], b: [f64; 2], tolerance: f64) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) <= tolerance
}

fn off_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a[0] + s * dx - p[0]).hypot(a[1] + s * dy - p[1])
}

/// Whether `printed` is `source` subdivided: it starts and ends on the source's ends, passes every
/// source vertex in order, and every point between lies on the source segment it is on.
pub fn traces(source: &[[f64; 2]], printed: &[[f64; 2]], tolerance: f64) -> bool {
    let (Some(&first), Some(&last)) = (printed.first(), printed.last()) else { return false };
    if !near(first, source[0], tolerance) || !near(last, source[source.len() - 1], tolerance) {
        return false;
    }
    let mut at = 0;
    for &p in &printed[1..] {
        if at + 1 < source.len() && near(p, source[at + 1], tolerance) {
            at += 1;
        }
        if at + 1 < source.len() && off_segment(p, source[at], source[at + 1]) > tolerance {
            return false;
        }
        if at + 1 == source.len() && !near(p, source[at], tolerance) {
            return false;
        }
    }
    at == source.len() - 1
}

/// Every source path is printed once (either way round) and nothing else is printed.
pub fn assert_prints_the_paths(sources: &[Vec<[f64; 2]>], printed: &[Vec<[f64; 2]>], tolerance: f64) {
    assert_eq!(printed.len(), sources.len(), "printed {} paths for {} in the file", printed.len(), sources.len());
    let mut used = vec![false; sources.len()];
    for path in printed {
        let reversed: Vec<[f64; 2]> = path.iter().rev().copied().collect();
        let found = (0..sources.len())
            .find(|&i| !used[i] && (traces(&sources[i], path, tolerance) || traces(&sources[i], &reversed, tolerance)));
        let i = found.unwrap_or_else(|| {
            panic!("printed path from {:?} to {:?} traces no path of the file", path[0], path[path.len() - 1])
        });
        used[i] = true;
    }
}

/// A bead of the mandrel's, by this file's reading of its G-code: an extrusion's segment in XY
/// and the nozzle height that laid it.
pub type Bead = ([f64; 2], [f64; 2], f64);

/// Every extrusion from the first layer marker on (Cura's `;LAYER:`, a raft's included, or
/// PrusaSlicer's `;LAYER_CHANGE`), read with [`moves`], not the library.
pub fn printed_beads(gcode: &str) -> Vec<Bead> {
    let start = gcode.lines().position(|l| l.starts_with(";LAYER:") || l == ";LAYER_CHANGE").unwrap();
    moves(gcode)
        .into_iter()
        .filter(|m| m.line > start && m.extrudes())
        .map(|m| ([m.from[0], m.from[1]], [m.to[0], m.to[1]], m.to[2].max(m.from[2])))
        .collect()
}

pub fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    off_segment(p, a, b)
}

/// The top of the highest bead whose centre line passes within `reach` of `p` in XY.
pub fn top_within(beads: &[Bead], p: [f64; 2], reach: f64) -> Option<f64> {
    beads.iter().filter(|(a, b, _)| off_segment(p, *a, *b) <= reach).map(|(_, _, z)| *z).reduce(f64::max)
}

/// What the tool changes of `gcode`: a unified diff of its output against the file, so that a
/// snapshot shows every line added or rewritten, and nothing else.
pub fn changes(args: &[&str], gcode: &str) -> String {
    let input = std::fs::read_to_string(repo(gcode)).unwrap();
    let out = conformal().args(args).arg(repo(gcode)).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let output = String::from_utf8(out.stdout).unwrap();
    similar::TextDiff::from_lines(&input, &output).unified_diff().context_radius(2).to_string()
}

/// An insta snapshot in snapshots/, read and understood before it is accepted.
pub fn snapshot(name: &str, value: String) {
    insta::with_settings!({snapshot_path => "../../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!(name, value);
    });
}
