//! The emitted G-code of small cases, whole, as a diff against the mandrel's file: the snapshot
//! shows every line the tool added or rewrote, and nothing else.

mod common;
use common::*;

fn changes(args: &[&str], gcode: &str) -> String {
    let input = std::fs::read_to_string(repo(gcode)).unwrap();
    let out = conformal().args(args).arg(repo(gcode)).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let output = String::from_utf8(out.stdout).unwrap();
    similar::TextDiff::from_lines(&input, &output).unified_diff().context_radius(2).to_string()
}

fn snapshot(name: &str, value: String) {
    insta::with_settings!({snapshot_path => "../snapshots", prepend_module_to_snapshot => false}, {
        insta::assert_snapshot!(name, value);
    });
}

#[test]
fn order_one_hilbert_two_layers_on_the_saddle() {
    let stl = repo(SADDLE_STL);
    let args = ["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=1,size=2", "--layers", "2"];
    snapshot("hilbert_order1_two_layers", changes(&args, SADDLE_GCODE));
}

#[test]
fn a_pattern_split_by_the_mandrels_edge() {
    // Centred on the saddle's edge at x = 132.5, the curve leaves the mesh and comes back: two
    // paths, with a retracted travel between, and nothing extruded off the edge.
    let stl = repo(SADDLE_STL);
    let args = ["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=2,size=3,center=132.5,117.5,rotate=90"];
    snapshot("hilbert_split_at_the_edge", changes(&args, SADDLE_GCODE));
}
