//! `conformal print`: a whole print file onto a part already on the bed, from the printer's Cura
//! definition, checked against CuraEngine's own start and end code for that definition, against
//! the filter's layers for the same part, and by an outside reading of the file.

mod common;

use common::slices::{cura_machine, public_mesh};
use common::{Move, Oracle, conformal, moves, repo};
use std::f64::consts::PI;
use std::path::Path;

/// The settings both CuraEngine and `conformal print` are given: CuraEngine's command line reads
/// no formulas, so the first layer's temperatures are set as well.
const TEMPERATURES: [&str; 5] = [
    "material_print_temperature=205",
    "material_print_temperature_layer_0=205",
    "material_bed_temperature=55",
    "material_bed_temperature_layer_0=55",
    "layer_height=0.2",
];

/// A public mesh (assimp's sphere, 30 mm across), and CuraEngine's slice of it for the Ender-3.
fn sphere_sliced() -> (std::path::PathBuf, std::path::PathBuf) {
    let stl = public_mesh("sphere_on_its_pole", "sphereWithHole.stl", &["scale=10"]);
    let gcode = cura_machine("sphere_print_temperatures", "creality_ender3", &[(0, &stl)], &TEMPERATURES);
    (stl, gcode)
}

/// `conformal print` with `args`, its file as text.
fn print(args: &[&str]) -> String {
    let out = conformal().arg("print").args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The lines between CuraEngine's `;Generated with` line and `;LAYER_COUNT:`: the heating, the
/// machine's start code, and what CuraEngine adds after it (the extruder's start, E zeroed, the
/// first retraction).
fn start_block(file: &str) -> Vec<&str> {
    let lines: Vec<&str> = file.lines().collect();
    let from = lines.iter().position(|l| l.starts_with(";Generated with")).unwrap() + 1;
    let to = lines.iter().position(|l| l.starts_with(";LAYER_COUNT:")).unwrap();
    lines[from..to].to_vec()
}

/// From the bed's `M140 S0` after the last layer to the end: CuraEngine's finalize and the
/// machine's end code.
fn end_block(file: &str) -> Vec<&str> {
    let lines: Vec<&str> = file.lines().collect();
    let last = lines.iter().rposition(|l| l.starts_with(";TIME_ELAPSED:")).unwrap();
    let from = last + lines[last..].iter().position(|l| *l == "M140 S0").unwrap();
    lines[from..].to_vec()
}

fn print_on(stl: &Path, offset: &str, extra: &[&str]) -> String {
    let mut args = vec!["--printer", "creality_ender3", "--temp", "205", "--bed-temp", "55", "--layer-height", "0.2"];
    args.extend(["--mesh", stl.to_str().unwrap(), "--offset", offset, "--pattern", "hilbert:order=4,size=12"]);
    args.extend(extra);
    print(&args)
}

#[test]
fn the_start_and_end_code_are_what_curaengine_writes_for_the_same_definition() {
    let (stl, gcode) = sphere_sliced();
    let cura = std::fs::read_to_string(gcode).unwrap();
    let ours = print_on(&stl, "117.5,117.5,0", &[]);
    let (theirs, mine) = (start_block(&cura), start_block(&ours));
    assert!(theirs.iter().any(|l| l.starts_with("M109 S205")) && theirs.contains(&"G28 ; Home all axes"));
    assert_eq!(mine, theirs, "the start block, line by line");
    // CuraEngine's command line leaves the end code's placeholder as it is; Cura's front end, and
    // this tool, expand it.
    let (theirs, mine) = (end_block(&cura), end_block(&ours));
    assert_eq!(mine.len(), theirs.len());
    let differ: Vec<(&str, &str)> = theirs.iter().zip(&mine).filter(|(a, b)| a != b).map(|(a, b)| (*a, *b)).collect();
    assert_eq!(differ, [("G1 X0 Y{machine_depth} ;Present print", "G1 X0 Y235 ;Present print")]);
    assert_eq!(mine.last(), Some(&";End of Gcode"));
}

/// The block's extrusions: where each ends and the filament it feeds.
fn extrusions(file: &str) -> Vec<([f64; 3], f64)> {
    let lines: Vec<&str> = file.lines().collect();
    let start = lines.iter().position(|l| l.starts_with(";CONFORMAL:")).unwrap();
    moves(file).into_iter().filter(|m| m.line > start && m.extrudes()).map(|m| (m.to, m.de)).collect()
}

#[test]
fn the_pattern_is_what_the_filter_prints_on_the_same_part() {
    // A public figure (assimp's Wuson), which stands on the bed (CuraEngine drops the sphere's
    // pole, so its slice sits lower than a sphere put on the bed).
    let stl = public_mesh("wuson", "Wuson.stl", &["scale=25", "rx=90"]);
    let gcode = cura_machine("wuson_print_temperatures", "creality_ender3", &[(0, &stl)], &TEMPERATURES);
    // Paths in the order given (the nearest-first order starts from where the head stands, which
    // differs), and no raising over the sliced part's printed steps, which a part not printed
    // from this file does not have. Where the head would meet the figure, both leave the point out.
    let same = ["--order", "given", "--speed", "25", "--min-gap", "0.001", "--on-collision", "skip", "--layers", "2"];
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let mut filter = vec!["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=4,size=12"];
    filter.extend(same);
    filter.extend(["--report", report.to_str().unwrap()]);
    let out = conformal().args(&filter).arg(&gcode).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let filtered = String::from_utf8(out.stdout).unwrap();
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(report["gap"]["raised"], 0, "the filter raised no point");
    let offset: Vec<String> = report["offset"].as_array().unwrap().iter().map(|v| v.to_string()).collect();
    let offset = offset.join(",");
    assert!(report["collision_count"].as_u64().unwrap() > 0, "points were left out");
    let printed = print_on(&stl, &offset, &[&same[..4], &same[6..]].concat());
    let (a, b) = (extrusions(&filtered), extrusions(&printed));
    assert!(a.len() > 400, "{} extrusions", a.len());
    assert_eq!(a.len(), b.len());
    for (i, ((p, de), (q, dq))) in a.iter().zip(&b).enumerate() {
        assert_eq!(p, q, "extrusion {i}");
        assert!((de - dq).abs() <= 2e-5, "extrusion {i}: E {de} against {dq}");
    }
    // Both number the new layers after what was printed before: the filter after the slice's.
    let layers = |file: &str| file.lines().filter(|l| l.starts_with(";LAYER:")).map(str::to_string).collect::<Vec<_>>();
    assert_eq!(layers(&printed), [";LAYER:0", ";LAYER:1"]);
    assert!(printed.contains("\n;LAYER_COUNT:2\n"));
    assert!(layers(&filtered).len() > 100);
}

/// Every move of a print file, read by the tests' own interpreter, with the lines around them.
fn outside_reading(file: &str, oracle: &Oracle, offset: [f64; 3], layer_height: f64, top: f64) {
    let lines: Vec<&str> = file.lines().collect();
    let find = |prefix: &str| lines.iter().position(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("{prefix}"));
    let all = moves(file);
    let first_move = all[0].line;
    // Heated, then homed, before anything moves.
    assert!(find("M190 S") < find("G28") && find("M109 S") < find("G28") && find("G28") < first_move);
    let block = find(";CONFORMAL:");
    let end = lines.iter().rposition(|l| l.starts_with(";TIME_ELAPSED:")).unwrap();
    let in_block: Vec<&Move> = all.iter().filter(|m| m.line > block && m.line < end).collect();
    let area = PI * (1.75f64 / 2.0).powi(2);
    let ratio = 0.4 * layer_height / area;
    let layer_of = |line: usize| lines[..=line].iter().filter(|l| l.starts_with(";LAYER:")).count() as f64;
    let extruded: Vec<&&Move> = in_block.iter().filter(|m| m.extrudes()).collect();
    assert!(extruded.len() > 200, "{} extrusions", extruded.len());
    for m in &extruded {
        let [x, y, z] = m.to;
        let surface = oracle.top_z(x - offset[0], y - offset[1]).expect("over the part") + offset[2];
        let k = layer_of(m.line);
        assert!((z - surface - k * layer_height).abs() <= 0.03, "line {}: {:.3} above", m.line + 1, z - surface);
        assert!((m.de - ratio * m.length()).abs() <= 2e-5, "line {}: E {} for {:.4} mm", m.line + 1, m.de, m.length());
    }
    // Travels across the bed run above the part's top and the clearance; only straight up and
    // down do they pass lower.
    for t in in_block.iter().filter(|m| m.rapid && m.xy_length() > 1e-9) {
        assert!(t.from[2].min(t.to[2]) >= top + 1.0 - 1e-3, "travel at line {} at Z{:.3}", t.line + 1, t.to[2]);
    }
}

#[test]
fn an_outside_reading_of_the_file_finds_it_heated_homed_and_on_the_part() {
    let (stl, _) = sphere_sliced();
    let oracle = Oracle::load(stl.to_str().unwrap());
    let file = print_on(&stl, "117.5,117.5,0", &["--layers", "2"]);
    outside_reading(&file, &oracle, [117.5, 117.5, 0.0], 0.2, 30.0);
    // Aslant, and moved: the head's axis stays vertical, the layers stand off along the rays.
    let file = print(&[
        "--printer",
        "creality_ender3",
        "--layer-height",
        "0.2",
        "--mesh",
        stl.to_str().unwrap(),
        "--offset",
        "60,150,0",
        "--direction",
        "0.2,0,-1",
        "--pattern",
        "hilbert:order=4,size=10",
    ]);
    assert!(file.contains("\nM109 S215\n"), "the definition's first-layer temperature");
    // The definition's print speed (fdmprinter's speed_print, 60 mm/s: its child's 50 is a
    // formula, which CuraEngine reads none of), unless --speed says otherwise.
    let feeds = |file: &str| {
        let block = &file[file.find(";CONFORMAL:").unwrap()..];
        block.lines().filter_map(|l| l.strip_prefix("G1 F")?.split(' ').next()?.parse::<f64>().ok()).collect::<Vec<_>>()
    };
    assert!(feeds(&file).contains(&3600.0), "{:?}", feeds(&file));
    let lines: Vec<&str> = file.lines().collect();
    let block = lines.iter().position(|l| l.starts_with(";CONFORMAL:")).unwrap();
    let dir = glam::DVec3::new(0.2, 0.0, -1.0).normalize();
    for m in moves(&file).into_iter().filter(|m| m.line > block && m.extrudes()) {
        let p = glam::DVec3::from(m.to) - glam::DVec3::new(60.0, 150.0, 0.0);
        // One layer height back along the ray from the first surface it meets.
        let hit = p + dir * 0.2;
        let surface = oracle.top_z(hit.x, hit.y).expect("over the part");
        assert!((hit.z - surface).abs() <= 0.03, "line {}: {:.3} off the surface", m.line + 1, hit.z - surface);
    }
}

#[test]
fn flags_override_the_definition_and_the_clock_fills_its_placeholders() {
    let (stl, _) = sphere_sliced();
    let start = "machine_start_gcode=G28 ; printed on {date} at {time} ({day}), {machine_width} wide";
    let file = print_on(&stl, "117.5,117.5,0", &["--speed", "20", "--setting", start]);
    let block = &file[file.find(";CONFORMAL:").unwrap()..];
    assert!(block.lines().any(|l| l.starts_with("G1 F1200 X")), "--speed 20");
    let line = file.lines().find(|l| l.starts_with("G28 ; printed on ")).expect("the start code set");
    // `25-12-2026 at 14:49:39 (Fri), 235 wide`, as Cura's front end fills them.
    let rest = &line["G28 ; printed on ".len()..];
    let shape: String = rest.chars().map(|c| if c.is_ascii_digit() { '9' } else { c }).collect();
    assert!(shape.starts_with("99-99-9999 at 99:99:99 (") && shape.ends_with("), 999 wide"), "{line}");
    let day = &rest[24..27];
    assert!(["Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun"].contains(&day), "{line}");
    // CuraEngine's heating comes first, as the start code names no temperature.
    assert!(file.contains("M104 S205\nM105\nM109 S205\nM82 ;absolute extrusion mode\nG28 ; printed on"));
}

#[test]
fn a_two_extruder_printer_prints_with_the_nozzle_chosen() {
    let dome = repo("tests/fixtures/dome_small.stl");
    // CuraEngine's slice with the part, and its skirt, on the second extruder; the start code
    // heats the nozzle and the bed itself, so Cura's front end would tell CuraEngine not to.
    let settings = [
        "layer_height=0.2",
        "adhesion_extruder_nr=1",
        "material_bed_temp_prepend=False",
        "material_print_temp_prepend=False",
    ];
    let gcode = cura_machine("crx_tool_1_start_heats", "creality_cr-x", &[(1, &dome)], &settings);
    let cura = std::fs::read_to_string(gcode).unwrap();
    let args = |tool: &'static str| {
        vec!["--printer", "creality_cr-x", "--tool", tool, "--layer-height", "0.2", "--mesh", dome.to_str().unwrap()]
            .into_iter()
            .chain(["--offset", "150,150,0", "--pattern", "zigzag:width=10,height=10,spacing=2"])
            .collect::<Vec<_>>()
    };
    let second = print(&args("1"));
    let (theirs, mine) = (start_block(&cura), start_block(&second));
    assert_eq!(mine.len(), theirs.len(), "{mine:#?}");
    // Line by line, but that CuraEngine's command line leaves the placeholders, which Cura's
    // front end expands: extruder 1's print temperature (the definitions' 210) and the bed's (60).
    let expanded =
        |l: &str| l.replace("{material_print_temperature}", "210").replace("{material_bed_temperature}", "60");
    for (a, b) in theirs.iter().zip(&mine) {
        assert_eq!(*b, expanded(a));
    }
    assert_eq!(theirs.iter().filter(|l| l.contains('{')).count(), 3);
    assert_eq!(mine[0], "T1", "CuraEngine names the extruder it starts with first");
    let first = print(&args("0"));
    assert_eq!(start_block(&first)[0], "T0");
    assert!(start_block(&first).contains(&"T0 ;switch to extruder 1"), "extruder 0's own start code");
    // The block is printed by the nozzle its start chose, and switches to no other.
    let block = |file: &str| file[file.find(";CONFORMAL:").unwrap()..].lines().any(|l| l.starts_with('T'));
    assert!(!block(&second) && !block(&first));
    let block_start = second.lines().position(|l| l.starts_with(";CONFORMAL:")).unwrap();
    let drawn: Vec<Move> = moves(&second).into_iter().filter(|m| m.line > block_start && m.extrudes()).collect();
    assert!(drawn.len() > 20 && drawn.iter().all(|m| m.tool == 1));
}

/// `conformal print` with `args` refused: its message, after checking nothing was written.
fn refused(args: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("print.gcode");
    let out = conformal().arg("print").args(args).arg("-o").arg(&out_path).output().unwrap();
    assert!(!out.status.success());
    assert!(out.stdout.is_empty() && !out_path.exists(), "nothing written");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn bad_printers_and_placements_are_refused_with_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let stl = repo("examples/saddle.stl");
    let stl = stl.to_str().unwrap();
    let base = ["--mesh", stl, "--pattern", "hilbert:order=3,size=10", "--layer-height", "0.2"];
    fn with<'a>(printer: &'a str, offset: &'a str, base: &[&'a str]) -> Vec<&'a str> {
        [&["--printer", printer, "--offset", offset][..], base].concat()
    }
    let message = refused(&with("creality_ender33", "117.5,117.5,0", &base));
    assert!(
        message.contains("no printer `creality_ender33`") && message.contains("did you mean creality_ender3"),
        "{message}"
    );
    // A user's own machine whose parent is missing.
    let orphan = dir.path().join("my_printer.def.json");
    std::fs::write(&orphan, r#"{"version": 2, "name": "Mine", "inherits": "my_base", "overrides": {}}"#).unwrap();
    let message = refused(&with(orphan.to_str().unwrap(), "117.5,117.5,0", &base));
    assert!(
        message.contains("my_printer.def.json inherits `my_base`, which is in none of the definition folders"),
        "{message}"
    );
    let broken = dir.path().join("broken.def.json");
    std::fs::write(&broken, "{\"name\": \"Broken\",\n \"inherits\": \"creality_base\"\n \"overrides\": {}}").unwrap();
    let message = refused(&with(broken.to_str().unwrap(), "117.5,117.5,0", &base));
    assert!(message.contains("broken.def.json: not a Cura definition") && message.contains("line 3"), "{message}");
    // PrusaSlicer's macro language is refused, not guessed at.
    let ini = dir.path().join("macro.ini");
    let text = "nozzle_diameter = 0.4\ngcode_flavor = marlin2\nlayer_height = 0.2\nfirst_layer_temperature = 210\n\
        start_gcode = G28\\n{if first_layer_temperature[0] > 200}M104 S200{endif}\n";
    std::fs::write(&ini, text).unwrap();
    let message = refused(&with(ini.to_str().unwrap(), "117.5,117.5,0", &base));
    assert!(
        message.contains(
            "its start_gcode: `{if first_layer_temperature[0] > 200}` is not a placeholder this tool expands"
        ),
        "{message}"
    );
    let message = refused(&with("creality_ender3", "227.5,117.5,0", &base));
    assert!(
        message.contains("the part, placed, spans X212.500..242.500") && message.contains("printer's definition"),
        "{message}"
    );
    let message = refused(&with("ultimaker_s5", "117.5,117.5,0", &base));
    assert!(message.contains("flavour `Griffin`"), "{message}");
    let message = refused(
        &[&["--printer", "creality_ender3", "--tool", "1", "--offset", "117.5,117.5,0"][..], &base[..]].concat(),
    );
    assert!(message.contains("has 1 extruder(s), so there is no extruder 1"), "{message}");
    let message = refused(&[&["--printer", "creality_ender3"][..], &base[..]].concat());
    assert!(message.contains("give its --offset"), "{message}");
    let message = refused(&[&with("creality_ender3", "117.5,117.5,0", &base)[..], &["--temp", "900"]].concat());
    assert!(message.contains("--temp must be from 1 to 500 °C, not 900"), "{message}");
    // A probe plan for a part placed off the bed.
    let out = conformal()
        .args(["probe-plan", "--mesh", stl, "--near", "500,500", "--printer", "creality_ender3"])
        .output()
        .unwrap();
    let message = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success() && out.stdout.is_empty());
    assert!(
        message.contains("the part placed there spans X485.0..515.0") && message.contains("check --near"),
        "{message}"
    );
    let message = refused(
        &[
            &["--printer", "creality_ender3", "--setting", "machine_end_gcode=G1 Y{bed_size}"][..],
            &with("creality_ender3", "117.5,117.5,0", &base)[2..],
        ]
        .concat(),
    );
    assert!(message.contains("machine_end_gcode: `{bed_size}` is not a placeholder this tool expands"), "{message}");
}

#[test]
fn the_printers_found_are_listed() {
    let out = conformal().args(["print", "--printer", "list"]).output().unwrap();
    assert!(out.status.success());
    let list = String::from_utf8(out.stdout).unwrap();
    let ender = list.lines().find(|l| l.starts_with("creality_ender3 ")).expect("the Ender-3");
    assert!(ender.ends_with("Creality Ender-3"), "{ender}");
    // Bases and extruders are not printers one can pick.
    assert!(
        !list
            .lines()
            .any(|l| l.starts_with("creality_base ") || l.starts_with("fdmprinter ") || l.contains("extruder_0"))
    );
    assert!(list.lines().count() > 300);
}

#[test]
fn a_prusaslicer_config_gives_the_start_and_end_prusaslicer_writes() {
    let dome = repo("tests/fixtures/dome_small.stl");
    // PrusaSlicer's own slice, and the configuration it was sliced with (--save), its start code a Klipper macro's call.
    let start = "PRINT_START BED=[first_layer_bed_temperature] EXTRUDER={first_layer_temperature[0]}\nG1 X{nozzle_diameter[0]} Z5 F5000 ; lift\nG1 Y[max_print_height]";
    let config = common::slices::made("dome_macro_config.ini", |out| {
        let slice = out.with_extension("gcode");
        let status = std::process::Command::new("prusa-slicer")
            .args(["--export-gcode", "--bed-shape", "0x0,235x0,235x235,0x235", "--center", "117.5,117.5"])
            .args(["--nozzle-diameter", "0.4", "--filament-diameter", "1.75", "--layer-height", "0.2"])
            .args(["--first-layer-height", "0.2", "--gcode-flavor", "marlin2", "--first-layer-bed-temperature", "65"])
            .args(["--bed-temperature", "60", "--first-layer-temperature", "212", "--start-gcode", start, "--save"])
            .arg(out)
            .arg("-o")
            .arg(&slice)
            .arg(&dome)
            .status()
            .unwrap();
        assert!(status.success());
        std::fs::rename(&slice, out.with_file_name("dome_macro_config_slice.gcode")).unwrap();
    });
    let slice = std::fs::read_to_string(config.with_file_name("dome_macro_config_slice.gcode")).unwrap();
    let ours = print(&[
        "--printer",
        config.to_str().unwrap(),
        "--mesh",
        dome.to_str().unwrap(),
        "--offset",
        "117.5,117.5,0",
        "--pattern",
        "zigzag:width=8,height=8,spacing=1",
    ]);
    let lines = |file: &str| file.lines().filter(|l| !l.starts_with("M73 ")).map(str::to_string).collect::<Vec<_>>();
    let (theirs, mine) = (lines(&slice), lines(&ours));
    let first_layer = |l: &[String]| l.iter().position(|l| l == ";LAYER_CHANGE").unwrap();
    let from = |l: &[String]| l.iter().position(|l| l == "M107").unwrap();
    // PrusaSlicer turns the fan off for its first layer, after the start: the pattern's own
    // first layer has no such line.
    assert_eq!(theirs[first_layer(&theirs) - 1], "M107");
    let their_start = &theirs[from(&theirs)..first_layer(&theirs) - 1];
    let my_start = &mine[from(&mine)..first_layer(&mine)];
    assert_eq!(my_start, their_start, "the start, line by line");
    assert!(
        my_start.contains(&"PRINT_START BED=65 EXTRUDER=212".to_string()) && my_start.contains(&"G1 Y200".to_string())
    );
    // The end: the fan off, the filament's and the printer's end code.
    let end = |l: &[String]| {
        let stats = l.iter().position(|l| l.starts_with("; filament used [mm]")).unwrap();
        let last_fan = l[..stats].iter().rposition(|l| l == "M107").unwrap();
        l[last_fan..stats].to_vec()
    };
    assert_eq!(end(&mine), end(&theirs), "the end, line by line");
    // The new layer is marked PrusaSlicer's way, and its statistics count it.
    assert!(ours.contains("\n;LAYER_CHANGE\n;Z:") && ours.contains("\n;TYPE:Top solid infill\n"));
    let used = ours.lines().find_map(|l| l.strip_prefix("; filament used [mm] = ")).unwrap();
    assert!(used.parse::<f64>().unwrap() > 1.0, "{used}");
    // Every extrusion a layer height above the dome.
    let oracle = Oracle::load(dome.to_str().unwrap());
    let block = ours.lines().position(|l| l.starts_with(";CONFORMAL:")).unwrap();
    let drawn: Vec<Move> = moves(&ours).into_iter().filter(|m| m.line > block && m.extrudes()).collect();
    assert!(drawn.len() > 50);
    for m in drawn {
        let surface = oracle.top_z(m.to[0] - 117.5, m.to[1] - 117.5).unwrap();
        assert!((m.to[2] - surface - 0.2).abs() <= 0.03, "line {}", m.line + 1);
    }
}

#[test]
fn a_users_own_machine_in_curas_folder_is_found() {
    let home = tempfile::tempdir().unwrap();
    let folder = home.path().join(".local/share/cura/5.11/definitions");
    std::fs::create_dir_all(&folder).unwrap();
    let mine = r#"{"version": 2, "name": "My Ender", "inherits": "creality_ender3", "metadata": {"visible": true},
        "overrides": {"machine_start_gcode": {"default_value": "G28 ; my own start, {machine_width} wide"}}}"#;
    std::fs::write(folder.join("my_ender.def.json"), mine).unwrap();
    let run = |args: &[&str]| {
        let out = conformal()
            .env("HOME", home.path())
            .env_remove("CURA_ENGINE_SEARCH_PATH")
            .env_remove("XDG_DATA_HOME")
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    assert!(
        run(&["print", "--printer", "list"]).lines().any(|l| l.starts_with("my_ender ") && l.ends_with("My Ender"))
    );
    let stl = repo("examples/saddle.stl");
    let file = run(&[
        "print",
        "--printer",
        "my_ender",
        "--layer-height",
        "0.2",
        "--mesh",
        stl.to_str().unwrap(),
        "--offset",
        "117.5,117.5,0",
        "--pattern",
        "hilbert:order=3,size=10",
    ]);
    assert!(file.contains("\nG28 ; my own start, 235 wide\n"), "its parent, Debian's Ender-3, gives the width");
}
