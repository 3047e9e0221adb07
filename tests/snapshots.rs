//! The emitted G-code of small cases, whole, as a diff against the mandrel's file: the snapshot
//! shows every line the tool added or rewrote, and nothing else.

mod common;
use common::*;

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
