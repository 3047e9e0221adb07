//! Test helpers: the binary, the repo's files, and checks that are independent of the library:
//! an STL oracle read with `stl_io` and cast by brute force, and a small G-code interpreter.
#![allow(dead_code)]

use assert_cmd::Command;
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
                out.push(Move { line, rapid: *g == 0.0, from, to: pos, de });
            }
            Some(('G', g)) if *g == 90.0 => rel_xyz = false,
            Some(('G', g)) if *g == 91.0 => rel_xyz = true,
            Some(('G', g)) if *g == 92.0 => e = get('E').unwrap_or(e),
            Some(('M', m)) if *m == 82.0 => rel_e = false,
            Some(('M', m)) if *m == 83.0 => rel_e = true,
            _ => {}
        }
    }
    out
}

/// The lines the tool inserted: from its `;CONFORMAL:` line, as many as the output gained.
pub fn block_lines(input: &str, output: &str) -> std::ops::Range<usize> {
    let out_lines: Vec<&str> = output.lines().collect();
    let start = out_lines.iter().position(|l| l.starts_with(";CONFORMAL:")).expect("a conformal block");
    start..start + out_lines.len() - input.lines().count()
}
