//! G-code from the slicers of PrusaSlicer's family that mark their files their own way: a real
//! Bambu Studio slice (tests/fixtures/make_other_tools.sh says where it comes from).

mod common;
use common::*;

const BAMBU: &str = "tests/fixtures/bambu_studio_cube20.gcode";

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
