//! G-code from the slicers of PrusaSlicer's family that mark their files their own way: real
//! Bambu Studio and OrcaSlicer slices (tests/fixtures/make_other_tools.sh says where they come from).

mod common;
use common::*;

const BAMBU: &str = "tests/fixtures/bambu_studio_cube20.gcode";
const ORCA: &str = "tests/fixtures/orcaslicer_plate.gcode";
const ORCA_PLATE: &str = "tests/fixtures/orcaslicer_plate.stl";
/// A raster on the top of the plate's second cube (`cube_1.stl id:1`), fine enough for the
/// filter's checks to have a hundred extrusions to look at.
const ON_ORCAS_CUBE: [&str; 6] = [
    "--mesh",
    ORCA_PLATE,
    "--pattern",
    "zigzag:spacing=0.5,width=4,height=4,center=129.45,125.11",
    "--max-segment",
    "0.2",
];

#[test]
fn a_bambu_studio_slice_is_placed_and_extended_in_its_own_markers() {
    let args = ["--mesh", "tests/fixtures/bambu_studio_cube20.stl", "--pattern", "spiral:radius=5", "--layers", "2"];
    let (output, report) = report_of(&args, BAMBU);
    let input = std::fs::read_to_string(repo(BAMBU)).unwrap();
    // Its outer walls (`; FEATURE: Outer wall`) place the cube where Bambu Studio put it.
    assert_eq!(report["offset_source"], "detected");
    let offset: Vec<f64> = report["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((offset[0] - 90.0).abs() < 0.05 && (offset[1] - 90.0).abs() < 0.05 && offset[2].abs() < 0.05, "{offset:?}");
    assert_eq!(report["fit_misfit"], 0);
    // Its layers (`; CHANGE_LAYER`) are counted, and the new ones go after the last, before the
    // end code (`; FEATURE: Custom`), marked as Bambu Studio marks them.
    assert_eq!(report["mandrel"]["layers"], 100);
    let block = &output[output.find(";CONFORMAL").unwrap()..];
    let end_code = input.rfind("; FEATURE: Custom").unwrap();
    assert_eq!(&output[output.len() - (input.len() - end_code)..], &input[end_code..]);
    assert_eq!(output.matches("; CHANGE_LAYER").count(), 102);
    assert!(!output.contains(";LAYER_CHANGE"), "PrusaSlicer's markers in a Bambu file");
    assert!(block.contains("; FEATURE: Top surface"));
    // The header's figures count the new layers, their filament (its `[cm^3]` is mm³) and time.
    let header = |text: &str, key: &str| text.lines().find_map(|l| l.strip_prefix(key)).unwrap().trim().to_string();
    assert_eq!(header(&output, "; total layer number:"), "102");
    let length = |t: &str| header(t, "; total filament length [mm] :").parse::<f64>().unwrap();
    let volume = |t: &str| header(t, "; total filament volume [cm^3] :").parse::<f64>().unwrap();
    let added = length(&output) - length(&input);
    assert!(added > 1.0, "{added}");
    let area = std::f64::consts::PI * 0.875f64.powi(2);
    assert!((volume(&output) - volume(&input) - added * area).abs() < 0.05, "the volume grows by the length's mm³");
    assert_ne!(
        header(&output, "; estimated printing time (normal mode) ="),
        header(&input, "; estimated printing time (normal mode) =")
    );
    // Everything else is the file's own.
    let changed = similar::TextDiff::from_lines(&input, &output);
    let removed: Vec<_> = changed
        .iter_all_changes()
        .filter(|c| c.tag() == similar::ChangeTag::Delete)
        .map(|c| c.value().to_string())
        .collect();
    assert!(
        removed.iter().all(|l| l.starts_with("; total") || l.starts_with("; estimated") || l.starts_with("M73 ")),
        "{removed:?}"
    );
}

/// PrusaSlicer's slice of a plate of two objects, labelled, made ready for Klipper's
/// `exclude_object` by Moonraker's own preprocessor (preprocess_cancellation, from PyPI), as
/// Klipper users' files are. Its start and layer code tell Klipper the layers, as the Klipper
/// profiles of PrusaSlicer and OrcaSlicer do.
fn klipper_plate() -> (std::path::PathBuf, std::path::PathBuf) {
    let stls = [repo("tests/fixtures/dome_small.stl"), repo("tests/fixtures/cube20.stl")];
    let plate =
        common::slices::prusa_plate("dome_and_cube", &[&stls[0], &stls[1]], &["--merge", "--center", "117,117"]);
    let gcode = common::slices::made("dome_and_cube_klipper.gcode", |out| {
        let status = std::process::Command::new("prusa-slicer")
            .args([
                "--export-gcode",
                "--dont-arrange",
                "--gcode-label-objects",
                "--bed-shape",
                "0x0,235x0,235x235,0x235",
            ])
            .args(["--nozzle-diameter", "0.4", "--filament-diameter", "1.75", "--layer-height", "0.2"])
            .args(["--start-gcode", "SET_PRINT_STATS_INFO TOTAL_LAYER=[total_layer_count]"])
            .args(["--layer-gcode", "SET_PRINT_STATS_INFO CURRENT_LAYER={layer_num + 1}", "-o"])
            .arg(out)
            .arg(&plate)
            .output()
            .unwrap();
        assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
        let script = "import sys, preprocess_cancellation as p; p.process_file_for_cancellation(sys.argv[1])";
        let ran = common::slices::tools_python_code(script).arg(out).output().unwrap();
        assert!(ran.status.success(), "preprocess_cancellation: {}", String::from_utf8_lossy(&ran.stderr));
    });
    (plate, gcode)
}

/// For each extruding line that starts with `needle`, the object open around it (`""` for none);
/// every START closed by its own END before another opens. Retractions and wipes are left out:
/// the slicers themselves put them after an object's END.
fn objects_around(gcode: &str, needle: &str) -> Vec<String> {
    let mut open: Option<String> = None;
    let mut found = Vec::new();
    for line in gcode.lines() {
        if let Some(name) = line.strip_prefix("EXCLUDE_OBJECT_START NAME=") {
            assert!(open.is_none(), "an object opened inside {open:?}");
            open = Some(name.to_string());
        } else if let Some(name) = line.strip_prefix("EXCLUDE_OBJECT_END NAME=") {
            assert_eq!(open.take().as_deref(), Some(name), "an END for an object not open");
        } else if line.starts_with(needle) && line.contains(" E") && !line.contains(" E-") {
            found.push(open.clone().unwrap_or_default());
        }
    }
    found
}

#[test]
fn on_klipper_the_pattern_belongs_to_the_object_it_drapes_or_to_its_own() {
    let (plate, gcode) = klipper_plate();
    let input = std::fs::read_to_string(&gcode).unwrap();
    let defines =
        |g: &str| g.lines().filter(|l| l.starts_with("EXCLUDE_OBJECT_DEFINE")).map(str::to_string).collect::<Vec<_>>();
    assert_eq!(defines(&input).len(), 2, "the preprocessor defined both objects");
    let cube = defines(&input).into_iter().find(|d| d.contains("cube20")).unwrap();
    let cube_name = cube.split_whitespace().find_map(|w| w.strip_prefix("NAME=")).unwrap().to_string();
    let mesh = plate.to_str().unwrap();
    // On the cube's top: the block is the cube's, between its START and END lines.
    let on_cube = run_filter(
        &["--mesh", mesh, "--object", "cube20.stl", "--pattern", "spiral:radius=4", "--on-collision", "warn"],
        gcode.to_str().unwrap(),
    );
    let block_of = |g: &str| {
        let start = g.find(";CONFORMAL").unwrap();
        g[start..start + g[start..].find(";TYPE:Custom").unwrap()].to_string()
    };
    let block = block_of(&on_cube);
    let owners = objects_around(&block, "G1 X");
    assert!(!owners.is_empty() && owners.iter().all(|o| *o == cube_name), "{owners:?}");
    assert_eq!(defines(&on_cube), defines(&input), "no object of its own");
    // Over both: an object of its own, defined with the others, its box around the pattern.
    let over_both =
        run_filter(&["--mesh", mesh, "--pattern", "zigzag:size=30", "--on-collision", "warn"], gcode.to_str().unwrap());
    let added: Vec<_> = defines(&over_both).into_iter().filter(|d| !defines(&input).contains(d)).collect();
    assert_eq!(added.len(), 1, "{added:?}");
    assert!(added[0].starts_with("EXCLUDE_OBJECT_DEFINE NAME=conformal_pattern "), "{added:?}");
    assert!(added[0].ends_with("]]"), "a line of its own: {added:?}");
    let after = over_both.lines().skip_while(|l| *l != added[0]).nth(1);
    let input_after = input.lines().skip_while(|l| *l != defines(&input)[1]).nth(1);
    assert_eq!(after, input_after, "the line after the defines is the file's own, whole");
    let last_define = over_both.find(&defines(&input)[1]).unwrap();
    assert!(over_both.find(&added[0]).unwrap() > last_define, "defined after the file's own");
    let owners = objects_around(&block_of(&over_both), "G1 X");
    assert!(!owners.is_empty() && owners.iter().all(|o| o == "conformal_pattern"), "{owners:?}");
    // The mandrel's own object lines are all still there, in order, and none is left open.
    objects_around(&over_both, "G1 X");
    let starts = |g: &str| g.lines().filter(|l| l.starts_with("EXCLUDE_OBJECT_")).count();
    assert_eq!(starts(&over_both), starts(&input) + 1 + 2, "one define, one START and END for the one layer");
}

#[test]
fn an_orcaslicer_slice_is_placed_and_extended_in_its_own_markers_and_statistics() {
    let (output, report) = report_of(&ON_ORCAS_CUBE, ORCA);
    let input = std::fs::read_to_string(repo(ORCA)).unwrap();
    // Its outer walls (`;TYPE:Outer wall`) place the plate where OrcaSlicer put it: the plate's
    // mesh is in bed coordinates.
    assert_eq!(report["offset_source"], "detected");
    let offset: Vec<f64> = report["offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(offset.iter().all(|v| v.abs() < 0.05), "{offset:?}");
    assert_eq!(report["mandrel"]["flavor"], "klipper");
    assert_eq!(report["mandrel"]["layers"], 25);
    // Every property the filter promises: one layer height over the cube, E by volume, the
    // mandrel's lines as they were but for the statistics.
    let expect = Expect { offset: [0.0; 3], ..CURA_DEFAULTS };
    check_combined(&input, &output, &Oracle::load(ORCA_PLATE), &expect);
    // The new layer goes before the end code, whose Klipper macro is still there, and names its
    // feature as OrcaSlicer names it.
    let block = block_lines(&input, &output);
    let lines: Vec<&str> = output.lines().collect();
    let end = input.lines().position(|l| l == "PRINT_END").unwrap();
    assert_eq!(lines[block.end + end - block.start], "PRINT_END");
    assert_eq!(output.matches("PRINT_START EXTRUDER=260 BED=105").count(), 1);
    assert!(lines[block.clone()].contains(&";TYPE:Top surface"), "OrcaSlicer's name for the feature");
    // Both of its layer counts, the header's and the closing one, count the new layer.
    for key in ["; total layer number: ", "; total layers count = "] {
        let count = |t: &str| t.lines().find_map(|l| l.strip_prefix(key)).unwrap().to_string();
        assert_eq!((count(&input).as_str(), count(&output).as_str()), ("25", "26"), "{key}");
    }
    // OrcaSlicer's post-processing runs the tool on its file in place: the same bytes.
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("plate.gcode");
    std::fs::copy(repo(ORCA), &target).unwrap();
    let ran = conformal().args(ON_ORCAS_CUBE).arg("--in-place").arg(&target).output().unwrap();
    assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    assert!(std::fs::read_to_string(&target).unwrap() == output, "--in-place wrote other bytes");
}

#[test]
fn on_klipper_an_orcaslicer_slice_keeps_its_macros_and_the_block_is_the_cubes() {
    // As a Klipper user's Moonraker makes the file ready for `exclude_object`.
    let gcode = common::slices::made("orcaslicer_plate_klipper.gcode", |out| {
        std::fs::copy(repo(ORCA), out).unwrap();
        let script = "import sys, preprocess_cancellation as p; p.process_file_for_cancellation(sys.argv[1])";
        let ran = common::slices::tools_python_code(script).arg(out).output().unwrap();
        assert!(ran.status.success(), "preprocess_cancellation: {}", String::from_utf8_lossy(&ran.stderr));
    });
    let input = std::fs::read_to_string(&gcode).unwrap();
    let output = run_filter(&ON_ORCAS_CUBE, gcode.to_str().unwrap());
    let block = block_lines(&input, &output);
    let lines: Vec<&str> = output.lines().collect();
    let owners = objects_around(&lines[block.clone()].join("\n"), "G1 X");
    assert!(!owners.is_empty() && owners.iter().all(|o| o == "cube_1_stl_id_1_copy_0"), "{owners:?}");
    // Every macro and object line of the file is there, in its order, and none is left open.
    let klipper = |lines: &[&str]| {
        lines
            .iter()
            .filter(|l| l.starts_with("PRINT_") || l.starts_with("EXCLUDE_OBJECT"))
            .map(|l| l.to_string())
            .collect::<Vec<_>>()
    };
    let mandrels = [&lines[..block.start], &lines[block.end..]].concat();
    assert!(klipper(&mandrels) == klipper(&input.lines().collect::<Vec<_>>()), "a macro or object line lost or moved");
    assert_eq!(klipper(&lines).len(), klipper(&mandrels).len() + 2, "the block's START and END");
    objects_around(&output, "G1 X");
}

#[test]
fn on_klipper_the_print_stats_count_the_new_layers() {
    let (plate, gcode) = klipper_plate();
    let input = std::fs::read_to_string(&gcode).unwrap();
    let args = ["--mesh", plate.to_str().unwrap(), "--object", "cube20.stl", "--pattern", "spiral:radius=4"];
    let output =
        run_filter(&[&args[..], &["--layers", "2", "--on-collision", "warn"]].concat(), gcode.to_str().unwrap());
    let values = |g: &str, key: &str| -> Vec<i64> {
        g.lines().filter_map(|l| l.strip_prefix(key)).map(|v| v.trim().parse().unwrap()).collect()
    };
    let total = |g: &str| values(g, "SET_PRINT_STATS_INFO TOTAL_LAYER=");
    let layers = input.matches("\n;LAYER_CHANGE").count() as i64;
    assert_eq!((total(&input), total(&output)), (vec![layers], vec![layers + 2]));
    // Every layer says which it is, the new ones after the mandrel's.
    let current = values(&output, "SET_PRINT_STATS_INFO CURRENT_LAYER=");
    assert_eq!(current, (1..=layers + 2).collect::<Vec<_>>());
    let block = block_lines(&input, &output);
    let in_block = output.lines().skip(block.start).take(block.len());
    assert_eq!(in_block.filter(|l| l.starts_with("SET_PRINT_STATS_INFO CURRENT_LAYER=")).count(), 2);
}
