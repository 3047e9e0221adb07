//! Finding a part already on the bed from probes of its top (`print --register`), and the probe
//! programs that make them (`probe-plan`). Probes are made here from the mesh as the tests' own
//! brute-force oracle reads it, moved and turned by a known pose, with noise.

mod common;

use common::slices::public_mesh;
use common::{Oracle, conformal, moves, repo};
use std::path::Path;

/// A known pose: bed = turn(mesh) + offset.
#[derive(Clone, Copy, Debug)]
struct Pose {
    turn_deg: f64,
    offset: [f64; 3],
}

impl Pose {
    fn place(&self, [x, y, z]: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.turn_deg.to_radians().sin_cos();
        [c * x - s * y + self.offset[0], s * x + c * y + self.offset[1], z + self.offset[2]]
    }
}

/// A small deterministic noise source, ±`amplitude`.
fn noise(seed: &mut u64, amplitude: f64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * amplitude
}

/// `count` points of the mesh's top (its own coordinates) on a gentle slope, spread over the
/// footprint by taking each next the farthest from those taken.
fn top_points(oracle: &Oracle, lo: [f64; 2], hi: [f64; 2], count: usize) -> Vec<[f64; 3]> {
    let mut grid = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            let (x, y) =
                (lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.5) / 40.0, lo[1] + (hi[1] - lo[1]) * (j as f64 + 0.5) / 40.0);
            let around =
                [(0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5)].map(|(dx, dy)| oracle.top_z(x + dx, y + dy));
            if let (Some(z), true) = (oracle.top_z(x, y), around.iter().all(Option::is_some)) {
                let steep = around.iter().flatten().any(|h| (h - z).abs() > 0.5 * 0.6);
                if !steep {
                    grid.push([x, y, z]);
                }
            }
        }
    }
    let mut chosen = vec![grid[grid.len() / 2]];
    while chosen.len() < count {
        let d = |p: &[f64; 3]| chosen.iter().map(|c| (c[0] - p[0]).hypot(c[1] - p[1])).fold(f64::INFINITY, f64::min);
        chosen.push(*grid.iter().max_by(|a, b| d(a).total_cmp(&d(b))).unwrap());
    }
    chosen
}

/// The probes of `points` with the part at `pose`, as a CSV file's text.
fn probes_csv(points: &[[f64; 3]], pose: Pose, seed: u64) -> String {
    let mut seed = seed;
    let mut csv = "x,y,z\n".to_string();
    for p in points {
        let [x, y, z] = pose.place(*p);
        csv.push_str(&format!("{x:.4},{y:.4},{:.4}\n", z + noise(&mut seed, 0.02)));
    }
    csv
}

fn print_args<'a>(stl: &'a str, pattern: &'a str) -> Vec<&'a str> {
    vec!["print", "--printer", "creality_ender3", "--layer-height", "0.2", "--mesh", stl, "--pattern", pattern]
}

/// The registered file, its report, and what the command said.
fn registered(stl: &str, probes: &str, extra: &[&str]) -> Result<(String, serde_json::Value, String), String> {
    let dir = tempfile::tempdir().unwrap();
    let (file, report) = (dir.path().join("probes.csv"), dir.path().join("report.json"));
    std::fs::write(&file, probes).unwrap();
    let out = conformal()
        .args(print_args(stl, "hilbert:order=4,size=8"))
        .args(["--register", file.to_str().unwrap(), "--report", report.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    if !out.status.success() {
        assert!(out.stdout.is_empty());
        return Err(stderr);
    }
    let report = serde_json::from_slice(&std::fs::read(report).unwrap()).unwrap();
    Ok((String::from_utf8(out.stdout).unwrap(), report, stderr))
}

fn extrusion_points(file: &str) -> Vec<[f64; 3]> {
    let block = file.lines().position(|l| l.starts_with(";CONFORMAL:")).unwrap();
    moves(file).into_iter().filter(|m| m.line > block && m.extrudes()).map(|m| m.to).collect()
}

/// The probes of a plan's points: the true top there (the oracle's, at the inverse of `truth`)
/// with noise, as a CSV file's text.
fn probed_at(plan_points: &[[f64; 2]], oracle: &Oracle, truth: Pose, seed: u64) -> String {
    let (s, c) = (-truth.turn_deg.to_radians()).sin_cos();
    let mesh_points: Vec<[f64; 3]> = plan_points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - truth.offset[0], p[1] - truth.offset[1]);
            let (x, y) = (c * dx - s * dy, s * dx + c * dy);
            [x, y, oracle.top_z(x, y).unwrap_or_else(|| panic!("the plan's {p:?} is off the part"))]
        })
        .collect();
    probes_csv(&mesh_points, truth, seed)
}

#[test]
fn the_pose_comes_back_from_noisy_probes_of_a_moved_and_turned_part() {
    let stl_path = public_mesh("wuson", "Wuson.stl", &["scale=25", "rx=90"]);
    let oracle = Oracle::load(stl_path.to_str().unwrap());
    let stl = stl_path.to_str().unwrap();
    for (k, truth) in [
        Pose { turn_deg: 137.0, offset: [120.0, 95.0, 0.0] },
        Pose { turn_deg: -178.5, offset: [70.0, 160.0, 0.0] },
        Pose { turn_deg: 12.25, offset: [175.0, 60.0, 0.0] },
    ]
    .into_iter()
    .enumerate()
    {
        // The plan for where the part is (the figure's footprint centre is its origin), probed.
        let count = 8 + k;
        let near = format!("{},{},{}", truth.offset[0], truth.offset[1], truth.turn_deg);
        let (_, planned) = read_plan(&plan(&stl_path, &near, "marlin", count), "marlin");
        let (file, report, said) = registered(stl, &probed_at(&planned, &oracle, truth, 7 + k as u64), &[]).unwrap();
        let turn = report["turn_deg"].as_f64().unwrap();
        let off = |i: usize| report["offset"][i].as_f64().unwrap() - truth.offset[i];
        let turn_error = ((turn - truth.turn_deg + 180.0).rem_euclid(360.0) - 180.0).abs();
        assert!(turn_error <= 0.1, "pose {k}: turned {turn}, not {}: {}", truth.turn_deg, report["registration"]);
        assert!(off(0).hypot(off(1)) <= 0.05 && off(2).abs() <= 0.05, "pose {k}: {:?}", report["offset"]);
        assert_eq!(report["offset_source"], "registered");
        assert_eq!(report["registration"]["probes"], count);
        assert!(report["registration"]["residual_mm"].as_f64().unwrap() < 0.02);
        assert!(said.contains("the part is turned") && said.contains(&format!("the {count} probes fit")), "{said}");
        // The pattern lands where the true pose puts it.
        let truth_file = conformal()
            .args(print_args(stl, "hilbert:order=4,size=8"))
            .args(["--turn", &truth.turn_deg.to_string(), "--offset", &truth.offset.map(|v| v.to_string()).join(",")])
            .output()
            .unwrap();
        assert!(truth_file.status.success(), "{}", String::from_utf8_lossy(&truth_file.stderr));
        let (a, b) = (extrusion_points(&file), extrusion_points(&String::from_utf8(truth_file.stdout).unwrap()));
        assert!(a.len() > 100 && a.len() == b.len(), "{} and {} extrusions", a.len(), b.len());
        let worst =
            a.iter().zip(&b).map(|(p, q)| (0..3).map(|i| (p[i] - q[i]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
        assert!(worst <= 0.05, "pose {k}: the pattern lands {worst:.3} mm from where the true pose puts it");
    }
}

#[test]
fn probes_that_fix_no_pose_are_refused_with_why() {
    let wuson = public_mesh("wuson", "Wuson.stl", &["scale=25", "rx=90"]);
    let oracle = Oracle::load(wuson.to_str().unwrap());
    let points = top_points(&oracle, [-11.5, -40.5], [11.5, 40.5], 10);
    let truth = Pose { turn_deg: 40.0, offset: [117.5, 117.5, 0.0] };
    let wuson = wuson.to_str().unwrap();
    // Three probes, and probes along one line.
    let three = probes_csv(&points[..3], truth, 1);
    let message = registered(wuson, &three, &[]).unwrap_err();
    assert!(message.contains("3 probe(s): a pose has four unknowns"), "{message}");
    let line: Vec<[f64; 3]> =
        (0..6).map(|i| [0.0, -30.0 + 12.0 * i as f64, oracle.top_z(0.0, -30.0 + 12.0 * i as f64).unwrap()]).collect();
    let message = registered(wuson, &probes_csv(&line, truth, 2), &[]).unwrap_err();
    assert!(message.contains("the probes lie along one line"), "{message}");
    // A wrong part: the dome's probes on the saddle, and the figure's on the small dome.
    let dome = repo("tests/fixtures/dome_small.stl");
    let dome_oracle = Oracle::load(dome.to_str().unwrap());
    let dome_points = top_points(&dome_oracle, [-4.5, -4.5], [4.5, 4.5], 8);
    let saddle = repo("examples/saddle.stl");
    let message = registered(saddle.to_str().unwrap(), &probes_csv(&dome_points, truth, 3), &[]).unwrap_err();
    assert!(message.contains("no pose of the part puts its top through the probes: the best leaves"), "{message}");
    assert!(message.contains("--max-residual"), "{message}");
    let message = registered(dome.to_str().unwrap(), &probes_csv(&points, truth, 4), &[]).unwrap_err();
    assert!(message.contains("no pose puts every probe over the part"), "{message}");
    // A probe that missed the top (on the bed beside it) is named as the worst.
    let mut csv = probes_csv(&points, truth, 5);
    csv.push_str(&format!("{:.3},{:.3},0.000\n", 117.5 + 30.0, 117.5 - 30.0));
    let message = registered(wuson, &csv, &[]).unwrap_err();
    assert!(message.contains("no pose"), "{message}");
    // A malformed file is named with its line.
    let message = registered(wuson, "x,y,z\n1,2,3\n4,5\n", &[]).unwrap_err();
    assert!(message.contains("probes.csv: line 3: expected three numbers X,Y,Z, found 2 field(s)"), "{message}");
}

#[test]
fn a_part_symmetric_under_a_turn_needs_near_to_say_which_pose() {
    // The saddle is the same turned half a turn.
    let saddle = repo("examples/saddle.stl");
    let oracle = Oracle::load(saddle.to_str().unwrap());
    let points = top_points(&oracle, [-14.0, -14.0], [14.0, 14.0], 10);
    let truth = Pose { turn_deg: 25.0, offset: [100.0, 130.0, 0.0] };
    let csv = probes_csv(&points, truth, 9);
    let stl = saddle.to_str().unwrap();
    let message = registered(stl, &csv, &[]).unwrap_err();
    assert!(message.contains("the probes fit two poses as well") && message.contains("--near X,Y,DEG"), "{message}");
    assert!(message.contains("turned 25.0°") && message.contains("turned -155.0°"), "{message}");
    // Roughly where it is and how it is turned is enough.
    let (_, report, _) = registered(stl, &csv, &["--near", "101,129,20"]).unwrap();
    let turn = report["turn_deg"].as_f64().unwrap();
    assert!((turn - 25.0).abs() <= 0.1, "{turn}");
    let (_, report, _) = registered(stl, &csv, &["--near", "101,129,-150"]).unwrap();
    assert!((report["turn_deg"].as_f64().unwrap() + 155.0).abs() <= 0.1);
    // A round part's turn is the one `--near` gives; without it, the pose is loose.
    let dome = repo("tests/fixtures/dome_small.stl");
    let dome_oracle = Oracle::load(dome.to_str().unwrap());
    let csv = probes_csv(
        &top_points(&dome_oracle, [-4.5, -4.5], [4.5, 4.5], 8),
        Pose { turn_deg: 0.0, offset: [90.0, 80.0, 0.0] },
        11,
    );
    let message = registered(dome.to_str().unwrap(), &csv, &[]).unwrap_err();
    assert!(message.contains("the probes leave the pose loose"), "{message}");
    let (_, report, _) = registered(dome.to_str().unwrap(), &csv, &["--near", "90,80,0"]).unwrap();
    let off = |i: usize, v: f64| (report["offset"][i].as_f64().unwrap() - v).abs();
    assert!(off(0, 90.0) <= 0.05 && off(1, 80.0) <= 0.05, "{:?}", report["offset"]);
}

/// A probe plan read back by the library's own G-code reader: where the head goes between points,
/// and the points it probes.
fn read_plan(gcode: &str, firmware: &str) -> (Vec<conformal::gcode::machine::Move>, Vec<[f64; 2]>) {
    use conformal::gcode::machine::{MachineState, moves};
    let travels: Vec<_> = moves(gcode.as_bytes(), MachineState::default()).collect();
    let mut probed = Vec::new();
    let mut at = [0.0; 2];
    for line in gcode.lines() {
        let word = |c: char| line.split_whitespace().find_map(|w| w.strip_prefix(c)?.parse::<f64>().ok());
        if line.starts_with("G0") {
            at = [word('X').unwrap_or(at[0]), word('Y').unwrap_or(at[1])];
        }
        match firmware {
            "marlin" if line.starts_with("G30") => probed.push([word('X').unwrap(), word('Y').unwrap()]),
            "klipper" if line == "PROBE" => probed.push(at),
            _ => {}
        }
    }
    (travels, probed)
}

fn plan(stl: &Path, near: &str, firmware: &str, points: usize) -> String {
    let out = conformal()
        .args([
            "probe-plan",
            "--mesh",
            stl.to_str().unwrap(),
            "--near",
            near,
            "--printer",
            "creality_ender3",
            "--firmware",
            firmware,
        ])
        .args(["--points", &points.to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn probe_plans_stay_above_the_part_and_spread_their_points() {
    let stl = public_mesh("wuson", "Wuson.stl", &["scale=25", "rx=90"]);
    let oracle = Oracle::load(stl.to_str().unwrap());
    // The figure's footprint centre is its origin: near 120,95 turned 137° is that pose.
    let truth = Pose { turn_deg: 137.0, offset: [120.0, 95.0, 0.0] };
    let top = 37.895;
    for firmware in ["marlin", "klipper"] {
        let gcode = plan(&stl, "120,95,137", firmware, 10);
        let (travels, probed) = read_plan(&gcode, firmware);
        assert_eq!(probed.len(), 10, "{firmware}");
        // The first move is straight up; every move across the bed is above the top and the clearance.
        assert!(travels[0].from.truncate() == travels[0].to.truncate());
        for m in travels.iter().filter(|m| m.from.truncate() != m.to.truncate()) {
            assert!(m.from.z.min(m.to.z) >= top + 5.0 - 1e-3, "{firmware}: a move at Z{}", m.to.z);
        }
        // Each point is on the part's top where the pose puts it, and no three are in a line.
        let (s, c) = (-truth.turn_deg.to_radians()).sin_cos();
        for p in &probed {
            let (dx, dy) = (p[0] - truth.offset[0], p[1] - truth.offset[1]);
            assert!(oracle.top_z(c * dx - s * dy, s * dx + c * dy).is_some(), "{firmware}: {p:?} is off the part");
        }
        for (i, a) in probed.iter().enumerate() {
            for (j, b) in probed.iter().enumerate().skip(i + 1) {
                for (k, p) in probed.iter().enumerate().filter(|(k, _)| *k != i && *k != j) {
                    let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
                    let off = ((p[0] - a[0]) * uy - (p[1] - a[1]) * ux).abs() / ux.hypot(uy);
                    assert!(off >= 0.5, "{firmware}: points {i}, {j} and {k} are in a line ({off:.3} mm off it)");
                }
            }
        }
        // Covering the footprint: the points reach across most of the figure's 81 mm length.
        let along: Vec<f64> = probed
            .iter()
            .map(|p| {
                let (dx, dy) = (p[0] - truth.offset[0], p[1] - truth.offset[1]);
                s * dx + c * dy
            })
            .collect();
        let reach = along.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - along.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(reach > 50.0, "{firmware}: the points span {reach:.1} mm of the figure's length");
    }
    // The Klipper plan's console output, read as the probes file, registers the part.
    let gcode = plan(&stl, "120,95,137", "klipper", 10);
    let (_, probed) = read_plan(&gcode, "klipper");
    let csv = probed_at(&probed, &oracle, truth, 3);
    let log: String = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            format!("// probe at {},{} is z={}\nok\n", v[0], v[1], v[2])
        })
        .collect();
    let (_, report, _) = registered(stl.to_str().unwrap(), &log, &[]).unwrap();
    assert!((report["turn_deg"].as_f64().unwrap() - 137.0).abs() <= 0.1);
    // `inspect` says what the print would do there, and writes no G-code.
    let dir = tempfile::tempdir().unwrap();
    let probes = dir.path().join("console.log");
    std::fs::write(&probes, &log).unwrap();
    let out = conformal()
        .args(["inspect", "--printer", "creality_ender3", "--layer-height", "0.2", "--mesh", stl.to_str().unwrap()])
        .args(["--pattern", "hilbert:order=4,size=8", "--register", probes.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let said = String::from_utf8(out.stdout).unwrap();
    assert!(
        said.contains("printer    creality_ender3 (Creality Ender-3): flavor Marlin, bed 235 × 235 × 250 mm"),
        "{said}"
    );
    assert!(
        said.contains("turned 13") && said.contains("(registered)") && said.contains("the 10 probes fit"),
        "{said}"
    );
    assert!(!said.contains("G1 "), "{said}");
}
