//! The three places users run conformal: inside Cura's post-processing, as PrusaSlicer's in-place
//! post-processor, and `inspect` before either.

mod common;
use common::*;
use std::process::Command as Process;

const PRUSA_GCODE: &str = "tests/fixtures/saddle_prusa.gcode";

/// Runs plugin/ConformalPattern.py in Cura's own Script machinery (plugin/tests/run_in_cura.py,
/// Debian's python with cura and python3-uranium) on a Cura-shaped list of the file.
fn through_cura(gcode: &str, pattern: &str, layers: u32) -> (String, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.gcode");
    let run = Process::new("/usr/bin/python3")
        .arg("-W")
        .arg("ignore")
        .arg(repo("plugin/tests/run_in_cura.py"))
        .args([repo(gcode), repo(SADDLE_STL)])
        .args([pattern, &layers.to_string()])
        .arg(&out)
        .env("CONFORMAL_BIN", env!("CARGO_BIN_EXE_conformal"))
        .output()
        .expect("Debian's /usr/bin/python3, with cura and python3-uranium");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let firsts = String::from_utf8(run.stdout).unwrap().lines().map(String::from).collect();
    (std::fs::read_to_string(out).unwrap(), firsts)
}

#[test]
fn the_cura_script_joins_into_a_file_that_passes_the_filters_checks_with_its_layers_as_elements() {
    let (output, firsts) = through_cura(SADDLE_GCODE, "hilbert:order=4,size=20", 2);
    let input = std::fs::read_to_string(repo(SADDLE_GCODE)).unwrap();
    check_combined(&input, &output, &Oracle::load(SADDLE_STL), &Expect { layers: 2, ..CURA_DEFAULTS });
    // Header, start code, 68 mandrel layers, the 2 new ones, the final retraction, the end code.
    assert_eq!(firsts.len(), 2 + 68 + 2 + 2);
    assert_eq!(firsts[70..72], [";LAYER:68", ";LAYER:69"]);
    assert!(firsts[72].starts_with("G1 F1500 E"), "{}", firsts[72]);
}

fn prusa_copy(dir: &tempfile::TempDir) -> std::path::PathBuf {
    let file = dir.path().join("saddle.gcode");
    std::fs::copy(repo(PRUSA_GCODE), &file).unwrap();
    file
}

/// PrusaSlicer runs `conformal --in-place ... FILE` with its settings as SLIC3R_* variables.
fn in_place(file: &std::path::Path, mesh: &str, extra: &[&str]) -> std::process::Output {
    conformal()
        .args(["--in-place", "--mesh", repo(mesh).to_str().unwrap(), "--pattern", "hilbert:order=4,size=20"])
        .args(extra)
        .arg(file)
        .env("SLIC3R_LAYER_HEIGHT", "0.2")
        .env("SLIC3R_NOZZLE_DIAMETER", "0.4")
        .env("SLIC3R_FILAMENT_DIAMETER", "1.75")
        .env("SLIC3R_EXTRUSION_WIDTH", "0")
        .env("SLIC3R_EXTERNAL_PERIMETER_EXTRUSION_WIDTH", "0")
        .output()
        .unwrap()
}

#[test]
fn in_place_on_a_prusaslicer_slice_drapes_one_layer_above_the_mesh_with_no_offset_given() {
    let dir = tempfile::tempdir().unwrap();
    let file = prusa_copy(&dir);
    let out = in_place(&file, SADDLE_STL, &["--layers", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stdout.is_empty(), "in place writes nothing to stdout");
    let input = std::fs::read_to_string(repo(PRUSA_GCODE)).unwrap();
    let output = std::fs::read_to_string(&file).unwrap();
    // The header's resolved width (0.45 mm, PrusaSlicer's automatic width) sets the extrusion.
    let expect = Expect { layers: 2, line_width: 0.45, ..CURA_DEFAULTS };
    check_combined(&input, &output, &Oracle::load(SADDLE_STL), &expect);
    // PrusaSlicer's markers for the new layers, before its end code and statistics.
    let block = block_lines(&input, &output);
    let lines: Vec<&str> = output.lines().collect();
    assert_eq!(lines[block.start..block.start + 3][0], ";LAYER_CHANGE");
    assert!(lines[block.start + 1].starts_with(";Z:") && lines[block.start + 2] == ";HEIGHT:0.2");
    assert_eq!(lines[block.end], "M107", "the fan goes off after the pattern, with the end code");
    let used = |text: &str| -> f64 {
        text.lines().find_map(|l| l.strip_prefix("; filament used [mm] = ")).unwrap().parse().unwrap()
    };
    assert!(used(&output) > used(&input) + 10.0);
    let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(leftovers, 1, "no temporary file is left beside it");
}

#[test]
fn a_failed_in_place_run_leaves_the_file_as_it_was_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let file = prusa_copy(&dir);
    let out = in_place(&file, "tests/fixtures/cube20.stl", &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("does not match") && err.contains("saddle.gcode"), "{err}");
    assert_eq!(std::fs::read(&file).unwrap(), std::fs::read(repo(PRUSA_GCODE)).unwrap());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    let out = conformal().args(["--in-place", "--mesh", "m.stl", "--pattern", "hilbert"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--in-place needs the G-code file"));
}

#[test]
fn prusaslicers_environment_sets_the_defaults_and_flags_win_over_it() {
    let stl = repo(SADDLE_STL);
    let inspect = |env: &[(&str, &str)], extra: &[&str]| {
        let mut cmd = conformal();
        cmd.args(["inspect", repo(PRUSA_GCODE).to_str().unwrap(), "--mesh", stl.to_str().unwrap()]).args(extra);
        for (k, v) in env {
            cmd.env(k, v);
        }
        String::from_utf8(cmd.output().unwrap().stdout).unwrap()
    };
    assert!(inspect(&[], &[]).contains("line width 0.45 mm"), "the file's header");
    let env = [("SLIC3R_EXTRUSION_WIDTH", "150%"), ("SLIC3R_NOZZLE_DIAMETER", "0.4")];
    assert!(inspect(&env, &[]).contains("line width 0.6"), "150% of the nozzle");
    assert!(inspect(&env, &["--line-width", "0.5"]).contains("line width 0.5 mm"), "the flag");
}

#[test]
fn inspect_reports_the_placement_and_fit_the_filter_then_uses() {
    let stl = repo(SADDLE_STL);
    let moved = "tests/fixtures/saddle_moved.gcode";
    let args = ["--mesh", stl.to_str().unwrap(), "--pattern", "hexagonal:cell=4"];
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("inspect.json");
    let out = conformal()
        .arg("inspect")
        .arg(repo(moved))
        .args(args)
        .args(["--report", report.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let inspected: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let (output, filtered) = report_of(&args, moved);
    for key in ["offset", "offset_source", "fit_residual_mm", "fit_samples", "fit_misfit", "points", "missed", "travel"]
    {
        assert_eq!(inspected[key], filtered[key], "{key}");
    }
    assert!(text.contains("offset 137.500,107.500,0.000 (detected)"), "{text}");
    let fit = format!("{} of {} outer-wall points off the mesh", filtered["fit_misfit"], filtered["fit_samples"]);
    assert!(text.contains(&fit), "{text}");
    assert!(text.contains("Cura conventions, flavor Marlin, absolute extrusion, 68 layers"), "{text}");
    // The insertion it names is where the filter puts the new layers.
    let line = inspected["mandrel"]["insertion_line"].as_u64().unwrap() as usize;
    assert_eq!(output.lines().nth(line - 1), Some(";LAYER:68"));
    assert!(text.contains(&format!("before line {line} ")), "{text}");
}
