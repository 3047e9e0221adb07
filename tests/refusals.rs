//! Bad input is refused: a message naming it, exit status 1 (not a panic's 101), nothing on
//! stdout, and an existing `-o` file left exactly as it was.

mod common;
use common::*;
use std::path::Path;

const OLD: &[u8] = b"an earlier result\n";

/// Runs the filter with `-o` over an existing file and checks the refusal.
fn refused(args: &[&str], stdin: Option<&[u8]>, names: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("combined.gcode");
    std::fs::write(&target, OLD).unwrap();
    let mut cmd = conformal();
    cmd.args(args).arg("-o").arg(&target);
    if let Some(bytes) = stdin {
        cmd.write_stdin(bytes.to_vec());
    }
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(out.stdout.is_empty(), "{args:?} wrote to stdout");
    assert!(!err.contains("panicked"), "{err}");
    for name in names {
        assert!(err.contains(name), "{args:?}: the message {err:?} does not name {name:?}");
    }
    assert_eq!(std::fs::read(&target).unwrap(), OLD, "{args:?} touched the -o file");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(leftovers.len(), 1, "a temporary file was left behind");
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A filter run over the saddle's G-code with `mesh` and `pattern`.
fn with(mesh: &str, pattern: &str) -> Vec<String> {
    vec!["--mesh".into(), mesh.into(), "--pattern".into(), pattern.into(), path(&repo(SADDLE_GCODE)).into()]
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn broken_or_missing_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let saddle = std::fs::read(repo(SADDLE_STL)).unwrap();
    let truncated = dir.path().join("truncated.stl");
    std::fs::write(&truncated, &saddle[..saddle.len() - 30]).unwrap();
    let empty = dir.path().join("empty.stl");
    std::fs::write(&empty, b"").unwrap();
    let nan = dir.path().join("nan.stl");
    let mut bytes = saddle.clone();
    bytes[84 + 50 * 7 + 16..84 + 50 * 7 + 20].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&nan, bytes).unwrap();
    let missing = dir.path().join("missing.stl");
    let cases = [
        (&truncated, vec!["truncated.stl", "truncated"]),
        (&empty, vec!["empty.stl", "empty"]),
        (&nan, vec!["nan.stl", "triangle 7", "non-finite"]),
        (&missing, vec!["missing.stl", "No such file"]),
    ];
    for (mesh, names) in cases {
        refused(&strs(&with(path(mesh), "hilbert")), None, &names);
    }
}

#[test]
fn gcode_that_is_not_a_sliced_print() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    let mut noise = Vec::new();
    let mut x: u32 = 12345;
    for _ in 0..50_000 {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
        noise.push((x >> 16) as u8);
    }
    let args = ["--mesh", &stl, "--pattern", "hilbert"];
    refused(&args, Some(&noise), &["<stdin>", "no layers"]);
    let layerless = b";FLAVOR:Marlin\nG28\nG1 X10 Y10 Z0.2 E1\nM104 S0\n";
    refused(&args, Some(layerless), &["<stdin>", "no layers"]);
    refused(&args, Some(b"GCDE\x01\x00\x00\x00"), &["<stdin>", "binary G-code", "cut short"]);
    refused(&args, Some(b""), &["<stdin>", "empty"]);
}

#[test]
fn unknown_patterns_and_parameters_list_what_is_accepted() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    refused(&strs(&with(&stl, "peano:order=3")), None, &["peano", "hilbert"]);
    refused(&strs(&with(&stl, "hilbert:ordr=3")), None, &["ordr", "order, center, rotate, size, fit, margin"]);
    refused(&strs(&with(&stl, "hilbert:order=13")), None, &["order=13", "1 to 12"]);
    refused(&strs(&with(&stl, "hilbert:size=-5")), None, &["size=-5", "above 0"]);
}

#[test]
fn a_pattern_beside_the_mandrel() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    // Told in the bed's coordinates, in which the user placed it: the saddle is 30 mm square,
    // centred on the Ender-3's bed.
    refused(
        &strs(&with(&stl, "hilbert:order=3,size=20,center=20,20")),
        None,
        &["misses the mandrel", "center=20,20", "spans 10.00..30.00 by 10.00..30.00", "the mesh 102.50..132.50"],
    );
}

#[test]
fn a_zero_or_malformed_direction() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    let mut args = with(&stl, "hilbert");
    args.extend(["--direction".into(), "0,0,0".into()]);
    refused(&strs(&args), None, &["direction", "non-zero"]);
}

#[test]
fn patterns_too_fine_to_cast_are_refused_before_any_work() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    for (max, names) in
        [("1e-9", &["--max-segment", "points"][..]), ("0", &["--max-segment must be a positive length"])]
    {
        let mut args = with(&stl, "hilbert:order=4,size=20");
        args.extend(["--max-segment".into(), max.into()]);
        refused(&strs(&args), None, names);
    }
}

#[test]
fn gcode_cut_short_mid_layer() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    let whole = std::fs::read(repo(SADDLE_GCODE)).unwrap();
    let cut = &whole[..whole.len() / 2];
    refused(&["--mesh", &stl, "--pattern", "hilbert"], Some(cut), &["<stdin>", "TIME_ELAPSED", "cut short"]);
}

#[test]
fn malformed_pattern_files_are_refused_with_the_file_and_line_or_element() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let points = write("track.txt", "# x y\n110 110\n112 110\n112 1l2\n");
    refused(&strs(&with(&stl, &format!("points:file={points}"))), None, &[&format!("{points}:4:"), "`1l2`"]);
    let svg = write(
        "bad.svg",
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"50mm\" height=\"50mm\">\n<path id=\"track\" d=\"M 10 10 L 20 q\"/>\n</svg>",
    );
    refused(&strs(&with(&stl, &format!("svg:file={svg}"))), None, &[&format!("{svg}:2:"), "<path id=\"track\">"]);
    let text = write("text.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\">\n\n<text id=\"label\">5V</text></svg>");
    refused(
        &strs(&with(&stl, &format!("svg:file={text}"))),
        None,
        &[&format!("{text}:3:"), "<text id=\"label\">", "Object to Path"],
    );
    let broken =
        write("broken.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\">\n<g>\n<path d=\"M0 0 L1 1\"/>\n</svg>");
    refused(&strs(&with(&stl, &format!("svg:file={broken}"))), None, &[&format!("{broken}:4:"), "not well-formed"]);
    let rules = write("bad.lsys", "axiom = X\nX => F\n");
    refused(&strs(&with(&stl, &format!("lsystem:file={rules}"))), None, &[&format!("{rules}:2:"), "X => F"]);
    let flat = write("travel.gcode", ";LAYER:0\nG0 X1 Y1\nG0 X2 Y2\n");
    refused(&strs(&with(&stl, &format!("gcode:file={flat}"))), None, &[&flat, "no extruding moves"]);
    let missing = dir.path().join("nowhere.csv").display().to_string();
    refused(&strs(&with(&stl, &format!("points:file={missing}"))), None, &[&missing, "No such file"]);
    refused(&strs(&with(&stl, &format!("points:file={points},keep=true,rotate=5"))), None, &["keep=true", "rotate"]);
}

#[test]
fn a_move_outside_the_build_volume_is_refused() {
    let stl = path(&repo(SADDLE_STL)).to_string();
    let prusa = path(&repo("tests/fixtures/saddle_prusa.gcode")).to_string();
    // The travels run 1 mm above the pattern's top, at Z 15: above a 14 mm bed.
    let mut args = with(&stl, "hilbert:order=4,size=20");
    let last = args.len() - 1;
    args[last] = prusa;
    let too_low: Vec<String> = args.iter().cloned().chain(["--bed".to_string(), "235,235,14".to_string()]).collect();
    refused(&strs(&too_low), None, &["Z15.000", "outside the build volume", "0.0..14.0", "--bed"]);
    // The pattern reaches X 127.5: past a 120 mm wide bed.
    let narrow: Vec<String> = args.iter().cloned().chain(["--bed".to_string(), "120,235,250".to_string()]).collect();
    refused(&strs(&narrow), None, &["outside the build volume", "0.0..120.0"]);
}

/// An output in a folder that is not there, or under a file as if it were a folder: the message
/// names the output as given and says why, in the system's words, and not the temporary file's
/// name beside it, which the user never gave.
#[test]
fn an_output_where_no_file_can_be_made() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a file");
    std::fs::write(&file, OLD).unwrap();
    for (target, why) in [
        (dir.path().join("no such folder").join("combined.gcode"), "No such file or directory"),
        (file.join("combined.gcode"), "Not a directory"),
    ] {
        let out = conformal()
            .args(strs(&with(SADDLE_STL, "hilbert:order=2,size=6")))
            .arg("-o")
            .arg(&target)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(out.stdout.is_empty());
        assert!(err.contains(path(&target)) && err.contains(why), "{err}");
        assert!(!err.contains(".conformal-"), "{err}");
    }
    assert_eq!(std::fs::read(&file).unwrap(), OLD, "the file taken for a folder is left as it was");
}
