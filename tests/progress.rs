//! `M73` progress lines, as PrusaSlicer writes them for Marlin 2 and Prusa's firmware (normal
//! and silent mode): told of the pattern's time before it, and given in its layers.

mod common;
use common::slices::prusa;
use common::*;

/// Each M73 line's (percent, minutes left) in `mode` (`P`/`R`, or silent `Q`/`S`), in file order.
fn progress(gcode: &str, letters: [char; 2]) -> Vec<(i64, i64)> {
    let word =
        |line: &str, c: char| line.split_whitespace().find_map(|w| w.strip_prefix(c)).and_then(|v| v.parse().ok());
    gcode
        .lines()
        .filter(|l| l.starts_with("M73 "))
        .filter_map(|l| Some((word(l, letters[0])?, word(l, letters[1])?)))
        .collect()
}

#[test]
fn progress_counts_the_pattern_before_it_and_through_it() {
    let stl = repo("tests/fixtures/dome_small.stl");
    let slice = prusa("dome_small_prusa_m73", &stl, &["--remaining-times", "--gcode-flavor", "marlin2"]);
    let input = std::fs::read_to_string(&slice).unwrap();
    let output = run_filter(
        &[
            "--mesh",
            stl.to_str().unwrap(),
            "--pattern",
            "hilbert:order=4,size=8",
            "--layers",
            "3",
            "--on-collision",
            "warn",
        ],
        slice.to_str().unwrap(),
    );
    let block_start = output.find(";CONFORMAL").unwrap();
    for letters in [['P', 'R'], ['Q', 'S']] {
        let (before, after) = (progress(&input, letters), progress(&output, letters));
        assert!(before.len() > 20, "{letters:?}: the slice has progress lines");
        // Done never goes back, and ends at 100 %.
        assert!(after.windows(2).all(|w| w[1].0 >= w[0].0), "{letters:?}: progress goes back: {after:?}");
        assert_eq!(after.last().unwrap().0, 100);
        // The block has its own, one a layer.
        assert_eq!(after.len(), before.len() + 3, "{letters:?}");
        // The mandrel's own, at the block's start, now say less is done than they did: the
        // pattern's time is still to come.
        let mandrels_last = before.iter().rev().find(|(p, _)| *p < 100).unwrap().0;
        let now = progress(&output[..block_start], letters).last().unwrap().0;
        assert!(now < mandrels_last, "{letters:?}: {now} % before the block, as before ({mandrels_last} %)");
    }
}
