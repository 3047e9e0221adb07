//! Binary G-code, checked against Prusa's own libbgcode (its Python bindings, from PyPI): a
//! PrusaSlicer 2.5 slice made binary by libbgcode with each compression and encoding, read here
//! as libbgcode reads it, and the combined file written back binary, which libbgcode verifies and
//! reads as the text conformal made.

mod common;
use common::slices::{libbgcode_ascii, libbgcode_binary, libbgcode_convert, prusa};
use common::*;
use conformal::gcode::binary::BinaryGcode;
use std::path::{Path, PathBuf};

/// The G-code blocks' compressions and encodings libbgcode writes; PrusaSlicer's own is
/// heatshrink 12,4 with MeatPack that keeps comments.
const VARIANTS: [(&str, &str); 6] = [
    ("Heatshrink_12_4", "MeatPackComments"),
    ("Heatshrink_11_4", "MeatPackComments"),
    ("Deflate", "MeatPackComments"),
    ("none", "MeatPackComments"),
    ("Heatshrink_12_4", "none"),
    ("Deflate", "none"),
];

fn lattice() -> PathBuf {
    repo("tests/fixtures/lattice_prusa.gcode")
}

const JOB: [&str; 6] = ["--pattern", "hilbert:order=4", "--layers", "2", "--mesh", "tests/fixtures/lattice.stl"];

/// Each block's type and compression, and where it lies, from the file's own framing.
fn blocks(file: &[u8]) -> Vec<(u16, u16, std::ops::Range<usize>)> {
    let word = |at: usize| u16::from_le_bytes([file[at], file[at + 1]]) as usize;
    let long = |at: usize| u32::from_le_bytes(file[at..at + 4].try_into().unwrap()) as usize;
    let mut found = Vec::new();
    let mut at = 10;
    while at < file.len() {
        let (kind, compression) = (word(at), word(at + 2));
        let (header, stored) = if compression == 0 { (8, long(at + 4)) } else { (12, long(at + 8)) };
        let params = if kind == 5 { 6 } else { 2 };
        let end = at + header + params + stored + 4;
        found.push((kind as u16, compression as u16, at..end));
        at = end;
    }
    found
}

/// The new block's lines: from its `;CONFORMAL` line to the end code's `;TYPE:Custom`.
fn block(gcode: &str) -> Vec<String> {
    gcode
        .lines()
        .skip_while(|l| !l.starts_with(";CONFORMAL"))
        .take_while(|l| !l.starts_with(";TYPE:Custom"))
        .map(str::to_string)
        .collect()
}

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    conformal().current_dir(repo("")).args(args).arg(dir).output().unwrap()
}

#[test]
fn the_text_is_the_one_libbgcode_makes() {
    for (compression, encoding) in VARIANTS {
        let binary = libbgcode_binary(&lattice(), compression, encoding);
        let file = std::fs::read(&binary).unwrap();
        let read = BinaryGcode::read(&file).unwrap();
        let theirs = libbgcode_ascii(&binary).unwrap();
        assert!(read.text == theirs.as_bytes(), "{compression} {encoding}: the text differs from libbgcode's");
        // Told nothing to change, the writer gives the file back as it was.
        let mut again = Vec::new();
        read.blocks.write(&file, &read.text, &[], &mut again).unwrap();
        assert!(again == file, "{compression} {encoding}: an unchanged file was not written back as its bytes");
    }
}

#[test]
fn in_place_keeps_it_binary_with_its_compression_and_libbgcode_reads_it() {
    let ascii_job = run_filter(&JOB, "tests/fixtures/lattice_prusa.gcode");
    for (compression, encoding) in VARIANTS {
        let binary = libbgcode_binary(&lattice(), compression, encoding);
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("lattice.bgcode");
        std::fs::copy(&binary, &target).unwrap();
        let out = run_in(&target, &[&JOB[..], &["--in-place"]].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let (before, after) = (std::fs::read(&binary).unwrap(), std::fs::read(&target).unwrap());
        assert!(BinaryGcode::is_binary(&after), "{compression} {encoding}: --in-place did not keep it binary");
        let theirs =
            libbgcode_ascii(&target).unwrap_or_else(|e| panic!("{compression} {encoding}: libbgcode refuses it: {e}"));
        // The same job asked for text gives what libbgcode reads in the binary file.
        let text = conformal()
            .current_dir(repo(""))
            .args(JOB)
            .args(["--output-format", "ascii"])
            .arg(&binary)
            .output()
            .unwrap();
        assert!(text.status.success());
        assert!(
            theirs.as_bytes() == text.stdout,
            "{compression} {encoding}: libbgcode reads other text than conformal's"
        );
        // The pattern's lines are the text job's, apart from what MeatPack drops of G lines
        // (their comments: the new block has none).
        assert!(block(&theirs).len() > 100);
        assert_eq!(block(&theirs), block(&ascii_job), "{compression} {encoding}");
        // Every block keeps its compression, and the G-code blocks the pattern does not go in
        // are the mandrel's own bytes.
        let (old, new) = (blocks(&before), blocks(&after));
        let kinds = |b: &[(u16, u16, std::ops::Range<usize>)]| {
            b.iter().map(|(k, c, _)| (*k, *c)).collect::<std::collections::BTreeSet<_>>()
        };
        assert_eq!(kinds(&old), kinds(&new), "{compression} {encoding}: block types and compressions");
        let gcode = |b: &[(u16, u16, std::ops::Range<usize>)], f: &[u8]| {
            b.iter().filter(|(k, ..)| *k == 1).map(|(.., r)| f[r.clone()].to_vec()).collect::<Vec<_>>()
        };
        let (old_gcode, new_gcode) = (gcode(&old, &before), gcode(&new, &after));
        let kept = old_gcode.iter().filter(|b| new_gcode.contains(b)).count();
        assert_eq!(
            kept,
            old_gcode.len() - 1,
            "{compression} {encoding}: only the block the pattern goes in is written anew"
        );
    }
}

#[test]
fn the_statistics_count_the_pattern_in_both_metadata_blocks() {
    let binary = libbgcode_binary(&lattice(), "Heatshrink_12_4", "MeatPackComments");
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.bgcode");
    let out = run_in(&binary, &[&JOB[..], &["-o", target.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let before = libbgcode_ascii(&binary).unwrap();
    let after = libbgcode_ascii(&target).unwrap();
    let values = |text: &str, key: &str| {
        text.lines()
            .filter_map(|l| l.strip_prefix(&format!("; {key} = ")))
            .map(|v| v.parse::<f64>().unwrap())
            .collect::<Vec<_>>()
    };
    let (old, new) = (values(&before, "filament used [mm]"), values(&after, "filament used [mm]"));
    assert_eq!(old.len(), 2, "printer and print metadata both give it");
    assert_eq!(new.len(), 2);
    assert!(new[0] > old[0] + 1.0 && new[0] == new[1], "{old:?} → {new:?}");
}

#[test]
fn a_real_prusaslicer_slice_with_a_raft_goes_through_binary() {
    let stl = repo("tests/fixtures/dome_small.stl");
    let slice = prusa("dome_small_prusa_raft", &stl, &["--raft-layers", "2", "--layer-height", "0.1"]);
    let binary = libbgcode_binary(&slice, "Heatshrink_12_4", "MeatPackComments");
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.bgcode");
    let args = ["--mesh", "tests/fixtures/dome_small.stl", "--pattern", "spiral", "--report"];
    let report = dir.path().join("report.json");
    let out = run_in(&binary, &[&args[..], &[report.to_str().unwrap(), "-o", target.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let text = libbgcode_ascii(&target).unwrap();
    let text_report = dir.path().join("text_report.json");
    let from_text = conformal().current_dir(repo("")).args(args).arg(&text_report).arg(&slice).output().unwrap();
    assert!(from_text.status.success(), "{}", String::from_utf8_lossy(&from_text.stderr));
    let text_block = block(std::str::from_utf8(&from_text.stdout).unwrap());
    assert!(text_block.len() > 50);
    assert_eq!(block(&text), text_block, "the binary file's pattern is the text file's");
    assert_eq!(report["offset_source"], "detected", "{report}");
}

#[test]
fn plain_meatpack_without_comments_is_refused_by_name() {
    let binary = libbgcode_binary(&lattice(), "Heatshrink_12_4", "MeatPack");
    let out = run_in(&binary, &JOB);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(out.stdout.is_empty());
    assert!(err.contains("MeatPack without comments") && err.contains(binary.to_str().unwrap()), "{err}");
}

#[test]
fn text_made_binary_reads_in_libbgcode_as_its_own_conversion_does() {
    let stl = repo("tests/fixtures/dome_small.stl");
    let raft = prusa("dome_small_prusa_raft", &stl, &["--raft-layers", "2", "--layer-height", "0.1"]);
    let jobs = [(lattice(), &JOB[..]), (raft, &["--mesh", "tests/fixtures/dome_small.stl", "--pattern", "spiral"][..])];
    for (slice, job) in jobs {
        let dir = tempfile::tempdir().unwrap();
        let (ours, text) = (dir.path().join("ours.bgcode"), dir.path().join("ours.gcode"));
        for (path, format) in [(&ours, "binary"), (&text, "ascii")] {
            let out = run_in(&slice, &[job, &["--output-format", format, "-o", path.to_str().unwrap()]].concat());
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        }
        assert!(BinaryGcode::is_binary(&std::fs::read(&ours).unwrap()));
        // libbgcode's own conversion of the same text, read back by libbgcode beside ours.
        let theirs = dir.path().join("theirs.bgcode");
        libbgcode_convert(&text, &theirs, "Heatshrink_12_4", "MeatPackComments");
        assert!(
            libbgcode_ascii(&ours).unwrap() == libbgcode_ascii(&theirs).unwrap(),
            "{}: ours reads otherwise than libbgcode's",
            slice.display()
        );
    }
    // A Cura file has none of the metadata binary G-code holds: refused, nothing written.
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out.bgcode");
    let out = conformal()
        .current_dir(repo(""))
        .args([
            "--mesh",
            "examples/saddle.stl",
            "--pattern",
            "spiral",
            "--output-format",
            "binary",
            "-o",
            target.to_str().unwrap(),
            "examples/saddle.gcode",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("generated by PrusaSlicer") && err.contains("out.bgcode"), "{err}");
    assert!(!target.exists());
}
