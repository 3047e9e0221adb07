//! The pattern in its own material: `--tool N` prints it with another extruder, switching as the
//! mandrel's slicer switches. Real two-extruder slices, made on demand: CuraEngine 4.13 for
//! Debian's Creality CR-X (Marlin, two extruders) and Ultimaker S5 (Griffin), and PrusaSlicer 2.5
//! with two extruders and a `toolchange_gcode` of placeholders. Each output is read back here by
//! this file's own interpreter (tests/common's `moves`, which follows `T`), not by the library.

mod common;

use common::slices::{cura_machine, made, prusa};
use common::{Move, Oracle, PRUSA_REWRITTEN, REWRITTEN, block_lines, changes, conformal, moves, repo, snapshot};
use std::path::{Path, PathBuf};

const PATTERN: &str = "hilbert:order=3,size=8";

/// The dome sliced by PrusaSlicer for two extruders, the second with 2.85 mm filament, and a
/// `toolchange_gcode` of placeholders in both of PrusaSlicer's spellings and a sum. Committed
/// (tests/fixtures/make_other_tools.sh made it): PrusaSlicer's output varies from run to run, and
/// the snapshot needs one input.
fn prusa_two_extruders() -> PathBuf {
    repo("tests/fixtures/dome_small_prusa_two_extruders.gcode")
}

/// The dome the CR-X prints on extruder 0.
fn crx_dome() -> PathBuf {
    cura_machine("crx_dome", "creality_cr-x", &[(0, &repo("tests/fixtures/dome_small.stl"))], &[])
}

/// A 10 mm cube beside the dome, corner at (25, −5) in the dome's coordinates.
fn side_cube() -> PathBuf {
    made("side_cube.stl", |out| {
        let quad = |a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3]| [[a, b, c], [a, c, d]];
        let v = |i: f32, j: f32, k: f32| [25.0 + 10.0 * i, -5.0 + 10.0 * j, 10.0 * k];
        let faces = [
            quad(v(0., 0., 0.), v(0., 1., 0.), v(1., 1., 0.), v(1., 0., 0.)),
            quad(v(0., 0., 1.), v(1., 0., 1.), v(1., 1., 1.), v(0., 1., 1.)),
            quad(v(0., 0., 0.), v(1., 0., 0.), v(1., 0., 1.), v(0., 0., 1.)),
            quad(v(1., 0., 0.), v(1., 1., 0.), v(1., 1., 1.), v(1., 0., 1.)),
            quad(v(1., 1., 0.), v(0., 1., 0.), v(0., 1., 1.), v(1., 1., 1.)),
            quad(v(0., 1., 0.), v(0., 0., 0.), v(0., 0., 1.), v(0., 1., 1.)),
        ];
        write_stl(out, faces.iter().flatten().copied());
    })
}

fn write_stl(path: &Path, triangles: impl Iterator<Item = [[f32; 3]; 3]>) {
    let triangles: Vec<stl_io::Triangle> = triangles
        .map(|t| stl_io::Triangle { normal: stl_io::Normal::new([0.0; 3]), vertices: t.map(stl_io::Vertex::new) })
        .collect();
    stl_io::write_stl(&mut std::fs::File::create(path).unwrap(), triangles.iter()).unwrap();
}

/// The plate as one mesh: the dome and the cube, as the slicer placed them together.
fn plate() -> PathBuf {
    made("dome_and_cube.stl", |out| {
        let read = |p: &Path| {
            let mesh = stl_io::read_stl(&mut std::fs::File::open(p).unwrap()).unwrap();
            mesh.faces.iter().map(|f| f.vertices.map(|v| mesh.vertices[v].0)).collect::<Vec<_>>()
        };
        let (dome, cube) = (read(&repo("tests/fixtures/dome_small.stl")), read(&side_cube()));
        write_stl(out, dome.into_iter().chain(cube));
    })
}

/// The dome on extruder 0 and the cube on extruder 1: a mandrel that uses both.
fn crx_two_tools() -> PathBuf {
    let dome = made("dome_small.stl", |out| {
        std::fs::copy(repo("tests/fixtures/dome_small.stl"), out).unwrap();
    });
    cura_machine("crx_two_tools", "creality_cr-x", &[(0, &dome), (1, &side_cube())], &[])
}

struct Run {
    args: Vec<String>,
    stderr: String,
    input: String,
    output: String,
    report: serde_json::Value,
}

fn filter(gcode: &Path, mesh: &Path, args: &[&str]) -> Run {
    filter_with(PATTERN, gcode, mesh, args)
}

fn filter_with(pattern: &str, gcode: &Path, mesh: &Path, args: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let out = conformal()
        .args(["--mesh", mesh.to_str().unwrap(), "--pattern", pattern, "--report", report.to_str().unwrap()])
        .args(args)
        .arg(gcode)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    Run {
        args: args.iter().map(|a| a.to_string()).collect(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        input: std::fs::read_to_string(gcode).unwrap(),
        output: String::from_utf8(out.stdout).unwrap(),
        report: serde_json::from_slice(&std::fs::read(report).unwrap()).unwrap(),
    }
}

/// A line's code, upper-cased words without its comment.
fn words(line: &str) -> Vec<String> {
    line.split(';').next().unwrap().split_whitespace().map(str::to_ascii_uppercase).collect()
}

/// `M104`/`M109` for `tool` (named, or the active one): its S, and whether it waits.
fn temperature_for(line: &str, tool: u8, active: u8) -> Option<(f64, bool)> {
    let w = words(line);
    let code = w.first()?;
    if code != "M104" && code != "M109" {
        return None;
    }
    let named = w.iter().find_map(|x| x.strip_prefix('T')).map(|t| t.parse::<u8>().unwrap());
    let s = w.iter().find_map(|x| x.strip_prefix('S'))?.parse().ok()?;
    (named.unwrap_or(active) == tool).then_some((s, code == "M109"))
}

/// What must-show 1 asks of a two-tool block, read from the output alone: the switch to `tool`
/// first, its temperature reached before it extrudes, the mandrel's extruder set to `standby`,
/// every extrusion by `tool` with E counted afresh, the end code as before, and the pattern a
/// layer height above the mesh.
fn check_two_tool_block(run: &Run, mesh: &Path, tool: u8, temperature: f64, standby: Option<f64>) {
    let block = block_lines(&run.input, &run.output);
    let lines: Vec<&str> = run.output.lines().collect();
    let all = moves(&run.output);
    let from = all.iter().rfind(|m| m.line < block.start).map_or(0, |m| m.tool);
    assert_ne!(from, tool, "the mandrel ends on another extruder");
    let in_block: Vec<&Move> = all.iter().filter(|m| block.contains(&m.line)).collect();
    let extrusions: Vec<&&Move> = in_block.iter().filter(|m| m.de > 0.0 && m.xy_length() > 0.0).collect();
    assert!(extrusions.len() > 50, "only {} extrusions", extrusions.len());
    let first_extrusion = extrusions[0].line;
    // The switch comes first: the block's first T is the pattern's tool, before any extrusion.
    let switch = (block.start..first_extrusion)
        .find(|&i| words(lines[i]).first().is_some_and(|w| w.starts_with('T')))
        .expect("a T command before the block extrudes");
    assert_eq!(words(lines[switch])[0], format!("T{tool}"));
    // Heated and waited for, before its first extrusion.
    let waited = (block.start..first_extrusion)
        .filter_map(|i| temperature_for(lines[i], tool, if i > switch { tool } else { from }))
        .any(|(s, wait)| wait && s == temperature);
    assert!(waited, "no M109 for T{tool} at {temperature} before it extrudes");
    if let Some(standby) = standby {
        let set = (block.start..first_extrusion).filter_map(|i| temperature_for(lines[i], from, from));
        assert!(set.clone().any(|(s, _)| s == standby), "T{from} is not set to standby {standby}");
    }
    for m in &extrusions {
        assert_eq!(m.tool, tool, "line {}: extruded by T{}", m.line + 1, m.tool);
    }
    // E counted for the new tool alone: G92 E0 after the switch, so its extrusions count from 0.
    let reset =
        (switch..first_extrusion).any(|i| words(lines[i]) == ["G92", "E0.00000"] || words(lines[i]) == ["G92", "E0"]);
    assert!(reset || run.input.contains("\nM83"), "E is not reset for T{tool}");
    // The end code runs as before: its lines as they were, on the mandrel's extruder where it
    // moves filament, from the filament position it had.
    let in_lines: Vec<&str> = run.input.lines().collect();
    assert_eq!(lines.len() - block.end, in_lines.len() - block.start);
    for (a, b) in in_lines[block.start..].iter().zip(&lines[block.end..]) {
        let rewritten = REWRITTEN.iter().chain(&PRUSA_REWRITTEN).any(|p| a.starts_with(p));
        assert!(a == b || rewritten, "the end code's {a:?} became {b:?}");
    }
    // The mandrel's extruder is primed back to where the mandrel left its filament.
    let filament =
        |ms: &[Move], upto: usize, t: u8| ms.iter().filter(|m| m.line < upto && m.tool == t).map(|m| m.de).sum::<f64>();
    let (before, after) = (filament(&moves(&run.input), block.start, from), filament(&all, block.end, from));
    if run.report["tool"]["switches_back"] == true {
        assert!(
            (before - after).abs() < 1e-6,
            "T{from}'s filament stands {:.5} mm off where the mandrel left it",
            after - before
        );
    }
    let end_tool = all.iter().find(|m| m.line >= block.end && m.de != 0.0).map(|m| m.tool);
    if let Some(end_tool) = end_tool {
        assert_eq!(end_tool, from, "the end code's filament moves are not on T{from}");
    }
    // The pattern a layer height above the mesh, as for one tool.
    let oracle = Oracle::load(mesh.to_str().unwrap());
    let offset: Vec<f64> = run.report["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let shift: Vec<f64> = run.report["tool"]["shift"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let given = run.args.iter().position(|a| a == "--layer-height").map(|i| run.args[i + 1].clone());
    let stated =
        run.input.lines().find_map(|l| l.strip_prefix(";Layer height:").or(l.strip_prefix("; layer_height =")));
    let layer_height: f64 = given.as_deref().or(stated).expect("a layer height").trim().parse().unwrap();
    for m in &extrusions {
        let [x, y, z] = m.to;
        let surface =
            oracle.top_z(x - shift[0] - offset[0], y - shift[1] - offset[1]).expect("over the mesh") + offset[2];
        assert!(
            (z - surface - layer_height).abs() <= 0.03,
            "line {}: {:.3} mm above the mesh",
            m.line + 1,
            z - surface
        );
    }
}

#[test]
fn marlin_two_extruders_pattern_on_t1() {
    let gcode = crx_dome();
    let run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &["--tool", "1", "--tool-temp", "230"]);
    check_two_tool_block(&run, &repo("tests/fixtures/dome_small.stl"), 1, 230.0, Some(150.0));
    assert!(run.stderr.contains("no extruder start or end code"), "{}", run.stderr);
    assert_eq!(run.report["tool"]["from"], 0);
    assert_eq!(run.report["tool"]["switches_back"], true);
}

#[test]
fn a_mandrel_on_both_tools_takes_the_pattern_on_either() {
    let gcode = crx_two_tools();
    let input = std::fs::read_to_string(&gcode).unwrap();
    let last = moves(&input).last().unwrap().tool;
    // The slice ends on one extruder; the pattern goes on the other with a switch, and on the same
    // with none. Its temperature is the one the mandrel printed that extruder at.
    let other = 1 - last;
    // Over the dome, which CuraEngine stood at the bed's centre as it stands at the STL's origin.
    let over_the_dome = format!("{PATTERN},center=150,150");
    let run = filter_with(&over_the_dome, &gcode, &plate(), &["--tool", &other.to_string()]);
    let hottest = input
        .lines()
        .scan(0u8, |active, line| {
            if let Some(t) = words(line).first().and_then(|w| w.strip_prefix('T')).and_then(|t| t.parse().ok()) {
                *active = t;
            }
            Some(temperature_for(line, other, *active))
        })
        .flatten()
        .map(|(s, _)| s)
        .fold(0.0, f64::max);
    assert!(hottest > 0.0);
    check_two_tool_block(&run, &plate(), other, hottest, Some(150.0));
    let same = filter_with(&over_the_dome, &gcode, &plate(), &["--tool", &last.to_string()]);
    assert!(same.report.get("tool").is_none());
    let block = block_lines(&same.input, &same.output);
    assert!(
        same.output
            .lines()
            .skip(block.start)
            .take(block.len())
            .all(|l| !words(l).first().is_some_and(|w| w.starts_with('T')))
    );
}

#[test]
fn a_tool_the_machine_lacks_is_refused_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gcode");
    for (gcode, mesh, tool, says) in [
        (crx_dome(), repo("tests/fixtures/dome_small.stl"), "3", "no extruder T3"),
        (repo("examples/saddle.gcode"), repo("examples/saddle.stl"), "1", "no extruder T1"),
    ] {
        let result = conformal()
            .args(["--mesh", mesh.to_str().unwrap(), "--pattern", PATTERN, "--tool", tool, "--tool-temp", "230"])
            .arg(&gcode)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success() && result.stdout.is_empty() && !out.exists(), "{stderr}");
        assert!(stderr.contains(says) && stderr.contains(gcode.file_name().unwrap().to_str().unwrap()), "{stderr}");
    }
    // Without a temperature for a tool the file never heats, it asks for one.
    let result = conformal()
        .args(["--mesh", "tests/fixtures/dome_small.stl", "--pattern", PATTERN, "--tool", "1"])
        .arg(crx_dome())
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert!(!result.status.success() && String::from_utf8_lossy(&result.stderr).contains("--tool-temp"));
}

#[test]
fn prusaslicer_switches_through_its_own_toolchange_code() {
    let gcode = prusa_two_extruders();
    let run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &["--tool", "1"]);
    let block = block_lines(&run.input, &run.output);
    let text: Vec<&str> = run.output.lines().skip(block.start).take(block.len()).collect();
    let at = text.iter().position(|l| l.starts_with("; from 0 to 1 at ")).expect("the toolchange code, filled in");
    let layer_z: f64 = text[at].rsplit(' ').next().unwrap().parse().unwrap();
    let lifted = ((layer_z + 2.0) * 1000.0).round() / 1000.0;
    assert_eq!(text[at + 1], format!("G1 Z{lifted} F600"));
    assert_eq!(text[at + 2], "T1");
    assert_eq!(text.iter().filter(|l| **l == "T1").count(), 1, "the code's own T1, not a second");
    // Its temperature from the list; its filament, 2.85 mm, feeds (1.75/2.85)² of T0's E a mm.
    check_two_tool_block(&run, &repo("tests/fixtures/dome_small.stl"), 1, 235.0, None);
    let e_per_mm = |run: &Run| {
        let block = block_lines(&run.input, &run.output);
        let m = moves(&run.output)
            .into_iter()
            .find(|m| block.contains(&m.line) && m.de > 0.0 && m.xy_length() > 0.1)
            .unwrap();
        m.de / m.length()
    };
    let on_t0 = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &[]);
    let ratio = e_per_mm(&run) / e_per_mm(&on_t0);
    assert!((ratio - (1.75f64 / 2.85).powi(2)).abs() < 2e-3, "E per mm ratio {ratio}");
    let back = text.iter().position(|l| l.starts_with("; from 1 to 0 at "));
    assert!(back.is_some(), "switched back through the same code for the end code");
    // As PrusaSlicer runs it: --in-place, T1's figures from its SLIC3R_* lists, the same file.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("part.gcode");
    std::fs::copy(&gcode, &copy).unwrap();
    let in_place = conformal()
        .args(["--mesh", "tests/fixtures/dome_small.stl", "--pattern", PATTERN, "--tool", "1", "--in-place"])
        .arg(&copy)
        .env("SLIC3R_FILAMENT_DIAMETER", "1.75,2.85")
        .env("SLIC3R_LAYER_HEIGHT", "0.3")
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert!(in_place.status.success(), "{}", String::from_utf8_lossy(&in_place.stderr));
    assert_eq!(std::fs::read_to_string(&copy).unwrap(), run.output);
    // `inspect` lists the file's extruders, each with its figures.
    let inspect = conformal()
        .args(["inspect", "--mesh", "tests/fixtures/dome_small.stl", "--pattern", PATTERN, "--tool", "1"])
        .arg(&gcode)
        .current_dir(repo(""))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&inspect.stdout);
    assert!(said.contains("its filament_diameter setting gives 2 extruders (T0–T1)"), "{said}");
    assert!(said.contains("T0 210 °C, 1.75 mm filament, T1 235 °C, 2.85 mm filament"), "{said}");
    assert!(
        said.contains("the patterns print with T1 at 235 °C, switching from T0, and back for the end code"),
        "{said}"
    );
}

#[test]
fn griffin_gets_a_train_for_the_new_extruder() {
    let gcode =
        cura_machine("s5_dome", "ultimaker_s5", &[(0, &repo("tests/fixtures/dome_small.stl"))], &["layer_height=0.2"]);
    // The command line's Griffin header states no layer height.
    let args = ["--tool", "1", "--tool-temp", "225", "--layer-height", "0.2"];
    let mut run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &args);
    let header = |text: &str| -> Vec<String> {
        text.lines().take_while(|l| *l != ";END_OF_HEADER").map(str::to_string).collect()
    };
    let (before, after) = (header(&run.input), header(&run.output));
    // The header's lines as they were, and the new extruder's train after the last, with the
    // keys the mandrel's extruder has and figures of its own.
    let train_1: Vec<&String> = after.iter().filter(|l| l.starts_with(";EXTRUDER_TRAIN.1.")).collect();
    let last_train_0 = before.iter().rposition(|l| l.starts_with(";EXTRUDER_TRAIN.0.")).unwrap();
    assert_eq!(after[..=last_train_0], before[..=last_train_0]);
    assert_eq!(after[last_train_0 + 1..=last_train_0 + train_1.len()].iter().collect::<Vec<_>>(), train_1);
    assert_eq!(after[last_train_0 + 1 + train_1.len()..], before[last_train_0 + 1..]);
    assert!(train_1.iter().any(|l| *l == ";EXTRUDER_TRAIN.1.INITIAL_TEMPERATURE:225"), "{train_1:?}");
    assert!(train_1.iter().any(|l| *l == ";EXTRUDER_TRAIN.1.NOZZLE.DIAMETER:0.4"), "{train_1:?}");
    // Its volume is the block's: the filament the report counts, at the print's 1.75 mm.
    let volume: f64 = train_1
        .iter()
        .find_map(|l| l.strip_prefix(";EXTRUDER_TRAIN.1.MATERIAL.VOLUME_USED:"))
        .unwrap()
        .parse()
        .unwrap();
    let block_volume = run.report["filament_mm"].as_f64().unwrap() * std::f64::consts::PI * 0.875f64.powi(2);
    assert!((volume - block_volume).abs() < 0.006, "{volume} against {block_volume}");
    // The block itself, with those lines set aside.
    run.output =
        run.output.lines().filter(|l| !l.starts_with(";EXTRUDER_TRAIN.1.")).map(|l| format!("{l}\n")).collect();
    check_two_tool_block(&run, &repo("tests/fixtures/dome_small.stl"), 1, 225.0, Some(150.0));
}

#[test]
fn prusaslicer_statistics_count_each_extruder() {
    let gcode = prusa(
        "prusa_two_extruders_stats",
        &repo("tests/fixtures/dome_small.stl"),
        &["--nozzle-diameter", "0.4,0.4", "--filament-diameter", "1.75,1.75", "--temperature", "210,230"],
    );
    let run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &["--tool", "1"]);
    let stat = |text: &str, key: &str| -> Vec<f64> {
        let line = text.lines().find_map(|l| l.strip_prefix(key)).unwrap();
        line.split(',').map(|v| v.trim().parse().unwrap()).collect()
    };
    let (before, after) = (stat(&run.input, "; filament used [mm] ="), stat(&run.output, "; filament used [mm] ="));
    // T0's figure as it was, and T1's the block's filament.
    assert_eq!((before.len(), after.len()), (1, 2));
    assert_eq!(after[0], before[0]);
    let block_filament = run.report["filament_mm"].as_f64().unwrap();
    assert!((after[1] - block_filament).abs() < 0.006, "{after:?} against {block_filament}");
}

/// The CR-X slice as Cura's GUI saves it, with the extruders' own settings changed from the
/// profile in its `;SETTING_3` block (tests/fixtures/setting_3.py writes it as Cura does).
fn crx_dome_saved_by_cura() -> PathBuf {
    made("crx_dome_setting_3.gcode", |out| {
        let status = std::process::Command::new("python3")
            .arg(repo("tests/fixtures/setting_3.py"))
            .arg(crx_dome())
            .arg(out)
            .args([
                "g:machine_use_extruder_offset_to_offset_coords=True",
                "e0:material_print_temperature=205",
                "e0:material_standby_temperature=175",
                "e0:switch_extruder_retraction_amount=12",
                "e0:machine_extruder_end_code=;end of extruder {extruder_nr}\\nG91\\nG1 Z1 F600\\nG90",
                "e1:material_print_temperature=230",
                "e1:machine_nozzle_offset_x=10",
                "e1:machine_extruder_start_code=;start of extruder {extruder_nr} at {material_print_temperature}",
            ])
            .status()
            .unwrap();
        assert!(status.success());
    })
}

#[test]
fn cura_settings_give_each_extruder_its_codes_temperatures_and_offset() {
    let gcode = crx_dome_saved_by_cura();
    let run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &["--tool", "1"]);
    // T1's temperature and T0's standby from their stacks; the coordinates moved for T1's nozzle.
    check_two_tool_block(&run, &repo("tests/fixtures/dome_small.stl"), 1, 230.0, Some(175.0));
    assert_eq!(run.report["tool"]["shift"], serde_json::json!([-10.0, 0.0]));
    assert!(!run.stderr.contains("warning"), "{}", run.stderr);
    let block = block_lines(&run.input, &run.output);
    let text: Vec<&str> = run.output.lines().skip(block.start).take(block.len()).collect();
    let end_code = text.iter().position(|l| *l == ";end of extruder 0").expect("T0's end code, filled in");
    assert_eq!(text[end_code + 1..end_code + 4], ["G91", "G1 Z1 F600", "G90"]);
    let switch = text.iter().position(|l| *l == "T1").unwrap();
    assert!(end_code < switch && text[switch + 1] == ";start of extruder 1 at 230");
    // T0 pulled back by its own switch retraction before the switch.
    let moves = moves(&run.output);
    let pulled: f64 = moves
        .iter()
        .filter(|m| block.contains(&m.line) && m.line < block.start + switch && m.tool == 0)
        .map(|m| m.de)
        .sum();
    assert!((pulled + 12.0).abs() < 1e-6, "T0 pulled back {pulled}");
}

#[test]
fn the_idle_nozzle_is_part_of_the_head() {
    let (gcode, mesh) = (crx_dome(), repo("tests/fixtures/dome_small.stl"));
    // The other nozzle 4 mm along X at the same height: over the dome's summit while the pattern
    // runs down its near flank.
    let args = ["--mesh", mesh.to_str().unwrap(), "--pattern", PATTERN, "--tool", "1", "--tool-temp", "230"];
    let refused = conformal().args(args).args(["--idle-nozzle", "4,0,0"]).arg(&gcode).output().unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && refused.stdout.is_empty(), "{stderr}");
    assert!(stderr.contains("into the head's idle nozzle with the nozzle at X"), "{stderr}");
    // Raised 3 mm, or 20 mm aside, it clears.
    for clear in ["4,0,3", "20,0,0"] {
        let run = conformal().args(args).args(["--idle-nozzle", clear]).arg(&gcode).output().unwrap();
        assert!(run.status.success(), "{clear}: {}", String::from_utf8_lossy(&run.stderr));
    }
    // Left out where it would meet the mandrel: every point kept has the idle nozzle's cone (45°,
    // as the head's) clear of the mesh, sampled around its tip.
    let run = filter(
        &gcode,
        &mesh,
        &["--tool", "1", "--tool-temp", "230", "--idle-nozzle", "4,0,0", "--on-collision", "skip"],
    );
    assert!(run.report["collisions"].as_array().unwrap().iter().all(|c| c["part"] == "idle nozzle"));
    assert!(run.report["collision_count"].as_u64().unwrap() > 0);
    let oracle = Oracle::load(mesh.to_str().unwrap());
    let offset: Vec<f64> = run.report["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let block = block_lines(&run.input, &run.output);
    let kept: Vec<Move> = moves(&run.output)
        .into_iter()
        .filter(|m| block.contains(&m.line) && m.de > 0.0 && m.xy_length() > 0.0)
        .collect();
    assert!(kept.len() > 20);
    for m in &kept {
        let tip = [m.to[0] + 4.0 - offset[0], m.to[1] - offset[1], m.to[2] - offset[2]];
        for r in [0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0] {
            for k in 0..16 {
                let a = k as f64 * std::f64::consts::PI / 8.0;
                let (x, y) = (tip[0] + r * a.cos(), tip[1] + r * a.sin());
                if let Some(z) = oracle.top_z(x, y) {
                    assert!(
                        z <= tip[2] + r + 1e-6,
                        "line {}: the mesh {:.3} mm into the idle nozzle",
                        m.line + 1,
                        z - tip[2] - r
                    );
                }
            }
        }
    }
}

#[test]
fn two_tool_blocks_as_each_slicer_switches() {
    let dome = repo("tests/fixtures/dome_small.stl");
    let args = ["--mesh", dome.to_str().unwrap(), "--pattern", "hilbert:order=1,size=3", "--tool", "1"];
    let cura = crx_dome_saved_by_cura();
    snapshot("two_tools_cura_cr_x", changes(&args, cura.to_str().unwrap()));
    let prusa = prusa_two_extruders();
    snapshot("two_tools_prusaslicer", changes(&args, prusa.to_str().unwrap()));
}

#[test]
fn preheat_starts_heating_the_new_extruder_while_the_mandrel_prints() {
    let (gcode, mesh) = (crx_dome(), repo("tests/fixtures/dome_small.stl"));
    let args = ["--tool", "1", "--tool-temp", "230", "--preheat", "30"];
    let mut run = filter(&gcode, &mesh, &args);
    let lines: Vec<&str> = run.output.lines().collect();
    let preheat =
        lines.iter().position(|l| l.starts_with("M104 T1 S230 ; conformal: preheat")).expect("a preheat line");
    // Just after the last layer end at least 30 s before the mandrel's last.
    let elapsed = |l: &str| l.strip_prefix(";TIME_ELAPSED:").map(|v| v.trim().parse::<f64>().unwrap());
    let last = run.input.lines().rev().find_map(elapsed).unwrap();
    let before = elapsed(lines[preheat - 1]).expect("after a layer's end");
    let next = lines[preheat..].iter().find_map(|l| elapsed(l)).unwrap();
    assert!(before <= last - 30.0 && next > last - 30.0, "{before} {next} {last}");
    // Written to a file as to a pipe, and otherwise the same as without it.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gcode");
    let mut to_file = conformal();
    to_file.args(["--mesh", mesh.to_str().unwrap(), "--pattern", PATTERN]).args(args).arg(&gcode).arg("-o").arg(&out);
    assert!(to_file.output().unwrap().status.success());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), run.output);
    run.output = lines.iter().enumerate().filter(|(i, _)| *i != preheat).map(|(_, l)| format!("{l}\n")).collect();
    check_two_tool_block(&run, &mesh, 1, 230.0, Some(150.0));
    // PrusaSlicer's files give no elapsed time to preheat by.
    let prusa = conformal()
        .args(["--mesh", mesh.to_str().unwrap(), "--pattern", PATTERN, "--tool", "1", "--preheat", "30"])
        .arg(prusa_two_extruders())
        .output()
        .unwrap();
    assert!(!prusa.status.success() && String::from_utf8_lossy(&prusa.stderr).contains("TIME_ELAPSED"));
}

#[test]
fn a_prusaslicer_profile_that_wipes_wipes_in_the_block() {
    let gcode = prusa(
        "prusa_wipe",
        &repo("tests/fixtures/dome_small.stl"),
        &[
            "--wipe",
            "--retract-before-wipe",
            "20%",
            "--retract-length",
            "2",
            "--retract-speed",
            "40",
            "--travel-speed",
            "130",
        ],
    );
    let run = filter(&gcode, &repo("tests/fixtures/dome_small.stl"), &[]);
    let block = block_lines(&run.input, &run.output);
    let lines: Vec<&str> = run.output.lines().collect();
    let all: Vec<Move> = moves(&run.output).into_iter().filter(|m| block.contains(&m.line)).collect();
    let mut wipes = 0;
    let mut i = 0;
    while i < all.len() {
        // A path: extrusions each from where the last ended.
        let start = i;
        while i < all.len() && all[i].de > 0.0 && all[i].xy_length() > 0.0 {
            i += 1;
        }
        if i == start {
            i += 1;
            continue;
        }
        let path: Vec<[f64; 3]> = std::iter::once(all[start].from).chain(all[start..i].iter().map(|m| m.to)).collect();
        // Then the retraction: 20% in place, the rest moving back along the path at 0.8 × 130 mm/s.
        let mut pulled = 0.0;
        let first = &all[i];
        assert!(
            first.xy_length() == 0.0 && (first.de + 0.4).abs() < 1e-5,
            "line {}: {}",
            first.line + 1,
            lines[first.line]
        );
        pulled -= first.de;
        let mut j = i + 1;
        while j < all.len() && all[j].de < 0.0 {
            let m = &all[j];
            if m.xy_length() > 0.0 {
                assert!(lines[m.line].contains("F6240") || j > i + 1, "line {}: {}", m.line + 1, lines[m.line]);
                let xy = |p: [f64; 3]| [p[0], p[1]];
                let on_path = path.windows(2).any(|s| common::distance_to_segment(xy(m.to), xy(s[0]), xy(s[1])) < 2e-3);
                assert!(on_path, "line {}: the wipe leaves the path", m.line + 1);
                wipes += 1;
            }
            pulled -= m.de;
            j += 1;
        }
        assert!((pulled - 2.0).abs() < 1e-4, "line {}: retracted {pulled}", first.line + 1);
        i = j;
    }
    assert!(wipes > 0, "no wipe moves");
}

#[test]
fn extruder_settings_given_fill_in_what_the_file_leaves_to_curas_definition() {
    let args = [
        "--tool",
        "1",
        "--extruder-setting",
        "0:machine_extruder_end_code=;end of {extruder_nr}",
        "--extruder-setting",
        "0:material_standby_temperature=160",
        "--extruder-setting",
        "1:material_print_temperature=232",
        "--extruder-setting",
        "1:machine_extruder_start_code=;start of {extruder_nr} at {material_print_temperature}\nG92 E0",
    ];
    let run = filter(&crx_dome(), &repo("tests/fixtures/dome_small.stl"), &args);
    check_two_tool_block(&run, &repo("tests/fixtures/dome_small.stl"), 1, 232.0, Some(160.0));
    assert!(!run.stderr.contains("warning"), "{}", run.stderr);
    let block = block_lines(&run.input, &run.output);
    let text: Vec<&str> = run.output.lines().skip(block.start).take(block.len()).collect();
    let switch = text.iter().position(|l| *l == "T1").unwrap();
    assert_eq!(text[switch - 1], ";end of 0");
    assert_eq!(text[switch + 1..switch + 3], [";start of 1 at 232", "G92 E0"]);
    // A setting of an extruder the machine lacks, or not N:KEY=VALUE, is refused.
    let bad = conformal()
        .args(["--mesh", "x.stl", "--pattern", PATTERN, "--extruder-setting", "one=two", "in.gcode"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("N:KEY=VALUE"));
}
