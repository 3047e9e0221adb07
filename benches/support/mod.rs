//! Inputs the benchmarks make for themselves: saddles of any size, Hilbert paths over them, a big
//! G-code from a real slice, and the paper's brute-force projection as the baseline; and peak
//! memory as GNU time measures it. The tests of huge inputs use them too.
#![allow(dead_code)]

use conformal::mesh::{Mesh, Triangle};
use glam::{DVec2, Vec3};

/// The example mandrel's top: z = 10 + (x² − y²) / 56.25 over −15..15 (examples/saddle.stl).
pub fn surface(x: f64, y: f64) -> f64 {
    10.0 + (x * x - y * y) / 56.25
}

/// The saddle on an n × n grid with alternating diagonals; `closed` adds a bottom at z = 0 and
/// walls, as the example's STL has (4n² + 8n triangles), else the top alone (2n²).
pub fn saddle(n: usize, closed: bool) -> Mesh {
    height_field(n, 30.0, surface, closed)
}

/// The surface `top` over the square of `side` mm centred on the origin, on an n × n grid with
/// alternating diagonals; `closed` adds a bottom at z = 0 and walls (4n² + 8n triangles), else
/// it is the top alone (2n²).
pub fn height_field(n: usize, side: f64, top: impl Fn(f64, f64) -> f64, closed: bool) -> Mesh {
    let at = |i: usize, j: usize, on_top: bool| {
        let (x, y) = (side * (i as f64 / n as f64 - 0.5), side * (j as f64 / n as f64 - 0.5));
        Vec3::new(x as f32, y as f32, if on_top { top(x, y) as f32 } else { 0.0 })
    };
    let mut triangles = Vec::with_capacity(if closed { 4 * n * n + 8 * n } else { 2 * n * n });
    let mut quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3, diagonal: bool| {
        let pair = if diagonal { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] };
        triangles.extend(pair.map(Triangle));
    };
    for i in 0..n {
        for j in 0..n {
            let d = (i + j) % 2 == 0;
            quad(at(i, j, true), at(i + 1, j, true), at(i + 1, j + 1, true), at(i, j + 1, true), d);
            if closed {
                quad(at(i, j, false), at(i, j + 1, false), at(i + 1, j + 1, false), at(i + 1, j, false), d);
            }
        }
    }
    if closed {
        for k in 0..n {
            let side = [((k, 0), (k + 1, 0)), ((n, k), (n, k + 1)), ((k + 1, n), (k, n)), ((0, k + 1), (0, k))];
            for ((i0, j0), (i1, j1)) in side {
                quad(at(i0, j0, false), at(i1, j1, false), at(i1, j1, true), at(i0, j0, true), true);
            }
        }
    }
    Mesh { triangles, degenerate_dropped: 0 }
}

/// The Stanford bunny, a real scan (69,451 triangles, holes and slivers as scanned), stood up
/// (its y is up) and scaled from metres to `width` mm across, on the bed; each triangle split
/// `splits` times into four at its edges' midpoints, which keeps the scan's uneven shapes at 4^k
/// times the count.
pub fn bunny(width: f64, splits: u32) -> Mesh {
    use std::io::Read;
    let packed = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/bench/meshes/stanford_bunny.stl.gz")).unwrap();
    let mut stl = Vec::new();
    flate2::read::GzDecoder::new(&packed[..]).read_to_end(&mut stl).unwrap();
    let scan = conformal::mesh::read_stl(&stl).unwrap();
    let corners = || scan.triangles.iter().flat_map(|t| t.0);
    let (lo, hi) = corners().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
    let scale = width as f32 / (hi.x - lo.x);
    let place = |p: Vec3| Vec3::new(p.x - (lo.x + hi.x) / 2.0, (lo.z + hi.z) / 2.0 - p.z, p.y - lo.y) * scale;
    let mut triangles: Vec<Triangle> = scan.triangles.iter().map(|t| Triangle(t.0.map(place))).collect();
    for _ in 0..splits {
        triangles = triangles
            .iter()
            .flat_map(|Triangle([a, b, c])| {
                let (ab, bc, ca) = ((*a + *b) / 2.0, (*b + *c) / 2.0, (*c + *a) / 2.0);
                [[*a, ab, ca], [ab, *b, bc], [ca, bc, *c], [ab, bc, ca]].map(Triangle)
            })
            .collect();
    }
    Mesh { triangles, degenerate_dropped: 0 }
}

/// How long one call of `f` takes, in seconds.
pub fn secs(mut f: impl FnMut()) -> f64 {
    let clock = std::time::Instant::now();
    f();
    clock.elapsed().as_secs_f64()
}

/// The middle of `values`, which it sorts.
pub fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// The median time of `runs` calls of `f`, in seconds.
pub fn median_secs(runs: usize, mut f: impl FnMut()) -> f64 {
    median(&mut (0..runs).map(|_| secs(&mut f)).collect::<Vec<_>>())
}

/// `f` run on a pool of one thread: the figures "on one core".
pub fn one_core<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(f)
}

/// The smallest n whose closed saddle has at least `triangles` triangles.
pub fn closed_side_for(triangles: usize) -> usize {
    (1..).find(|n| 4 * n * n + 8 * n >= triangles).unwrap()
}

pub fn binary_stl(mesh: &Mesh) -> Vec<u8> {
    let mut bytes = vec![b' '; 80];
    bytes.extend((mesh.triangles.len() as u32).to_le_bytes());
    for t in &mesh.triangles {
        bytes.extend([0u8; 12]);
        for v in t.0 {
            for c in v.to_array() {
                bytes.extend(c.to_le_bytes());
            }
        }
        bytes.extend([0u8; 2]);
    }
    bytes
}

/// A Hilbert curve of 4^order points spanning the saddle's middle 28 mm, in path order.
pub fn hilbert_points(order: u32) -> Vec<DVec2> {
    hilbert_spec(&format!("hilbert:order={order},size=28,center=0,0"))
}

/// The one path of a Hilbert curve spec, straight down, in path order.
pub fn hilbert_spec(spec: &str) -> Vec<DVec2> {
    let pattern = conformal::pattern::Pattern::parse(spec).unwrap();
    let footprint = conformal::pattern::Footprint { min: DVec2::splat(-15.0), max: DVec2::splat(15.0) };
    let frame = conformal::mesh::Frame::new(glam::DVec3::NEG_Z).unwrap();
    pattern.paths(&footprint, &frame, 0.0).unwrap().remove(0)
}

/// The same points in a fixed pseudo-random order (no locality between neighbours).
pub fn shuffled(points: &[DVec2]) -> Vec<DVec2> {
    let mut out = points.to_vec();
    let mut state = 0x9e3779b97f4a7c15u64;
    for i in (1..out.len()).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        out.swap(i, (state % (i as u64 + 1)) as usize);
    }
    out
}

/// The paper's method: every point against every triangle; the highest hit along −Z.
pub fn brute_force_z(mesh: &Mesh, q: DVec2) -> Option<f64> {
    let mut best: Option<f64> = None;
    for t in &mesh.triangles {
        let [a, b, c] = t.corners();
        let (v0, v1, v2) = (b - a, c - a, glam::DVec3::new(q.x, q.y, 0.0) - a);
        let d00 = v0.truncate().dot(v0.truncate());
        let d01 = v0.truncate().dot(v1.truncate());
        let d11 = v1.truncate().dot(v1.truncate());
        let d20 = v2.truncate().dot(v0.truncate());
        let d21 = v2.truncate().dot(v1.truncate());
        let denom = d00 * d11 - d01 * d01;
        if denom == 0.0 {
            continue;
        }
        let v = (d11 * d20 - d01 * d21) / denom;
        let w = (d00 * d21 - d01 * d20) / denom;
        if v >= 0.0 && w >= 0.0 && v + w <= 1.0 {
            let z = a.z + v * (b.z - a.z) + w * (c.z - a.z);
            if best.is_none_or(|z0| z > z0) {
                best = Some(z);
            }
        }
    }
    best
}

/// A Cura G-code of at least `bytes`, made from examples/saddle.gcode by repeating its layers
/// (renumbered), so it still reads as one print of the saddle.
pub fn big_gcode(bytes: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.gcode")).unwrap();
    let first = text.find("\n;LAYER:0\n").unwrap() + 1;
    let end = text.rfind(";TIME_ELAPSED:").unwrap();
    let end = end + text[end..].find('\n').unwrap() + 1;
    let (head, layers, tail) = (&text[..first], &text[first..end], &text[end..]);
    let per_copy = layers.matches("\n;LAYER:").count() + 1;
    let copies = bytes.div_ceil(layers.len()).max(1);
    let mut out = String::with_capacity(copies * layers.len() + head.len() + tail.len());
    out.push_str(&head.replace(";LAYER_COUNT:70", &format!(";LAYER_COUNT:{}", copies * per_copy + 2)));
    for copy in 0..copies {
        let mut n = copy * per_copy;
        for line in layers.split_inclusive('\n') {
            if line.starts_with(";LAYER:") {
                out.push_str(&format!(";LAYER:{n}\n"));
                n += 1;
            } else {
                out.push_str(line);
            }
        }
    }
    out.push_str(tail);
    out.into_bytes()
}

/// A PrusaSlicer G-code of at least `bytes`, made from tests/fixtures/saddle_prusa.gcode by
/// repeating its layers, so it still reads as one print of the saddle.
pub fn big_prusa_gcode(bytes: usize) -> Vec<u8> {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/saddle_prusa.gcode")).unwrap();
    let first = text.find("\n;LAYER_CHANGE\n").unwrap() + 1;
    let end = text.rfind(";TYPE:Custom").unwrap();
    let (head, layers, tail) = (&text[..first], &text[first..end], &text[end..]);
    let copies = bytes.div_ceil(layers.len()).max(1);
    [head, &layers.repeat(copies), tail].concat().into_bytes()
}

/// Native Embree's rays down through `points` onto the STL at `stl` (bench/embree_rays.cpp, which
/// bench/run builds and names in $EMBREE_RAYS), `width` rays at a time (1, or 16 in coherent
/// packets), on one core, the median of three runs: rays per second and how many met the mesh.
/// `None` where it is not built.
pub fn embree(stl: &std::path::Path, points: &[DVec2], width: u32, dir: &std::path::Path) -> Option<(f64, f64)> {
    let program = std::env::var("EMBREE_RAYS").ok()?;
    let points_path = dir.join("embree_points.bin");
    let bytes: Vec<u8> = points.iter().flat_map(|q| [q.x.to_le_bytes(), q.y.to_le_bytes()]).flatten().collect();
    std::fs::write(&points_path, bytes).unwrap();
    let out =
        std::process::Command::new(program).arg(stl).arg(&points_path).arg("3").arg(width.to_string()).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut words = text.split_whitespace().map(|w| w.parse::<f64>().ok());
    words.next().flatten().zip(words.next().flatten())
}

/// A command's peak resident memory in MB, from GNU time; its stderr if it failed.
pub fn peak_mb(args: &[&std::ffi::OsStr]) -> Result<f64, String> {
    let out = std::process::Command::new("/usr/bin/time")
        .arg("-f")
        .arg("%M")
        .args(args)
        .output()
        .map_err(|e| format!("GNU time (apt-get install time): {e}"))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        return Err(stderr.into_owned());
    }
    let kb = stderr.lines().last().and_then(|kb| kb.trim().parse::<f64>().ok());
    kb.map(|kb| kb / 1024.0).ok_or_else(|| format!("no figure from GNU time in: {stderr}"))
}
