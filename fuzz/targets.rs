//! The fuzz targets' bodies, shared by cargo-fuzz (fuzz_targets/, nightly and libFuzzer) and by
//! the stable harness that runs them over the committed corpus and damaged copies of the
//! fixtures in `cargo test` (tests/damaged.rs). Each must return, never panic, on any bytes;
//! where the input is accepted, what comes out must hold up.
#![allow(dead_code)]

use conformal::gcode::Mandrel;
use conformal::gcode::placement::{Layering, check_fit, check_z, detect_offset};
use conformal::mesh::{Frame, Mesh, PlanarIndex, read_stl};
use conformal::pattern::{Footprint, Pattern};
use glam::{DVec2, DVec3};
use std::path::PathBuf;
use std::sync::OnceLock;

/// The checkout's root, from either crate.
fn repo(path: &str) -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let root = if here.join("examples").is_dir() { here } else { here.join("..") };
    root.join(path)
}

/// The example saddle and its index straight down, read and built once: the fuzzer's time goes
/// to the input.
fn saddle() -> (&'static Mesh, &'static PlanarIndex) {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    static INDEX: OnceLock<PlanarIndex> = OnceLock::new();
    let mesh = MESH.get_or_init(|| read_stl(&std::fs::read(repo("examples/saddle.stl")).unwrap()).unwrap());
    (mesh, INDEX.get_or_init(|| PlanarIndex::build(mesh, Frame::new(DVec3::NEG_Z).unwrap())))
}

/// The mandrel reader, and placement against the example saddle's box and index; and the text
/// made binary, which must read back.
pub fn gcode(data: &[u8]) {
    // Small inputs only: the conversion compresses the whole file, and the real slices in the
    // corpus would slow every run of the reader.
    if let Some(binary) = (data.len() < 100_000).then(|| conformal::gcode::binary::from_text(data).ok()).flatten() {
        conformal::gcode::binary::BinaryGcode::read(&binary).expect("text made binary reads back");
    }
    let Ok(mandrel) = Mandrel::read(data) else { return };
    let _ = (mandrel.bed(), mandrel.defaults(), mandrel.setting("layer_height"));
    assert!(mandrel.insertion <= data.len(), "the insertion point lies in the file");
    let (mesh, index) = saddle();
    let layering = Layering { layer_height: 0.2, initial_layer_height: 0.2, line_width: 0.4 };
    if let Ok(placed) = detect_offset(&mandrel, index, mesh, &layering) {
        let _ = check_fit(&mandrel, index, placed.offset, 0.4, 0.2);
        let _ = check_z(&mandrel, index, mesh, placed.offset, &layering);
    }
}

/// The STL reader, then the index over what it read and rays across its footprint.
pub fn stl(data: &[u8]) {
    let Ok(mesh) = read_stl(data) else { return };
    for direction in [DVec3::NEG_Z, DVec3::new(0.3, -0.2, -1.0)] {
        let index = PlanarIndex::build(&mesh, Frame::new(direction).unwrap());
        let (lo, hi) = index.footprint();
        for i in 0..=8 {
            for j in 0..=8 {
                let q = DVec2::new(lo.x + (hi.x - lo.x) * i as f64 / 8.0, lo.y + (hi.y - lo.y) * j as f64 / 8.0);
                if let Some(hit) = index.first_hit(q) {
                    assert!((hit.triangle as usize) < mesh.triangles.len());
                    assert!(hit.point.is_finite() && hit.normal.is_finite(), "{hit:?}");
                }
            }
        }
    }
}

/// A pattern spec, drawn over a 40 mm footprint.
pub fn pattern_spec(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // Files are the next target's; here a spec naming one only gets as far as opening it.
    let Ok(pattern) = Pattern::parse(text) else { return };
    // Hilbert curves of order 9 to 12 (262k to 16.8M points) are valid and only big: drawn under
    // the sanitizer they take seconds each, time the fuzzer spends better elsewhere. (Big
    // L-systems are left in: a walk that never ends is what the fuzzer's timeout is for.)
    let spec = conformal::pattern::Spec::parse(text).unwrap();
    if spec.name == "hilbert" && spec.get("order").and_then(|o| o.trim().parse::<u32>().ok()).is_some_and(|o| o > 8) {
        return;
    }
    draw(&pattern);
}

fn draw(pattern: &Pattern) {
    let footprint = Footprint { min: DVec2::splat(-20.0), max: DVec2::splat(20.0) };
    if let Ok(paths) = pattern.paths(&footprint, &Frame::new(DVec3::NEG_Z).unwrap(), 30.0) {
        assert!(paths.iter().flatten().all(|p| p.is_finite()), "a drawn point is not finite");
    }
}

/// A points file, an SVG or a planar G-code (the first byte chooses), read as a pattern.
pub fn pattern_files(data: &[u8]) {
    let Some((&kind, bytes)) = data.split_first() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (name, spec) = match kind % 4 {
        0 => ("p.csv", "points:file={}"),
        1 => ("p.svg", "svg:file={}"),
        2 => ("p.gcode", "gcode:file={},layer=all"),
        _ => ("p.gcode", "gcode:file={},layer=1"),
    };
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    let spec = spec.replace("{}", path.to_str().unwrap());
    if let Ok(pattern) = Pattern::parse(&spec) {
        draw(&pattern);
    }
}

/// The whole job on the small dome, bytes in and bytes out, on any extruder: an error, or a file
/// that reads back as G-code with the new layer.
pub fn filter(data: &[u8]) {
    static MESH: OnceLock<Mesh> = OnceLock::new();
    let mesh = MESH.get_or_init(|| read_stl(&std::fs::read(repo("tests/fixtures/dome_small.stl")).unwrap()).unwrap());
    let patterns = [Pattern::parse("hilbert:order=3,size=6").unwrap()];
    // The first byte picks the extruder, and whether it preheats: a file's T commands, settings and
    // switch codes are inputs too.
    let Some((&pick, data)) = data.split_first() else { return };
    let options = conformal::Options {
        on_collision: conformal::OnCollision::Warn,
        tool: (pick & 3 != 0).then_some(pick & 3),
        tool_temp: (pick & 4 != 0).then_some(215.0),
        preheat_s: (pick & 8 != 0).then_some(f64::from(pick >> 4) * 10.0),
        ..conformal::Options::default()
    };
    let Ok(job) = conformal::Job::new(data, mesh, &patterns, &options) else { return };
    let mut written = Vec::new();
    job.write_to(data, &mut written).expect("an accepted job writes");
    let before = Mandrel::read(data).expect("the job read it");
    let after = Mandrel::read(&written).expect("the output reads back as G-code");
    assert_eq!(after.layers, before.layers + 1, "one layer added");
}

/// The binary G-code reader; a file it reads is written back as its own bytes, and with a line
/// put into its G-code it writes a file that reads again, with that line in its text.
pub fn bgcode(data: &[u8]) {
    use conformal::gcode::binary::BinaryGcode;
    let Ok(read) = BinaryGcode::read(data) else { return };
    let mut same = Vec::new();
    read.blocks.write(data, &read.text, &[], &mut same).unwrap();
    assert!(same == data, "an unchanged file is written back as its bytes");
    let _ = Mandrel::read(&read.text);
    // At the start of a line in the G-code (after the `; prusaslicer_config` block, if any, as
    // the G-code lies before the print metadata in the text).
    let text = &read.text;
    let Some(at) = text.windows(3).position(|w| w == b"\nG1").map(|p| p + 1) else { return };
    let line: &[u8] = b";CONFORMAL: a line\n";
    let mut changed = Vec::new();
    if read.blocks.write(data, text, &[(at..at, line)], &mut changed).is_err() {
        return; // the line fell outside the G-code: refused, not written
    }
    let again = BinaryGcode::read(&changed).expect("a file written reads again");
    assert!(again.text.windows(line.len()).any(|w| w == line), "the line is in the text");
}

/// The 3MF reader, and the index over the plate it read.
pub fn threemf(data: &[u8]) {
    let Ok(plate) = conformal::mesh::read_3mf(data, None) else { return };
    assert!(!plate.mesh.triangles.is_empty() && !plate.objects.is_empty());
    let index = PlanarIndex::build(&plate.mesh, Frame::new(DVec3::NEG_Z).unwrap());
    let (lo, hi) = index.footprint();
    if let Some(hit) = index.first_hit((lo + hi) * 0.5) {
        assert!((hit.triangle as usize) < plate.mesh.triangles.len());
    }
}

/// A printer's definition (as a Cura `.def.json` that is its own parent, and as a PrusaSlicer
/// configuration), its frame, and the bytes as a probes file registered against the saddle.
pub fn printer(data: &[u8]) {
    use conformal::gcode::printer::{Definition, Printer, frame::Clock};
    let text = String::from_utf8_lossy(data);
    let lookup = |_: &str| Some(Definition { origin: "fuzz.def.json".into(), text: text.to_string() });
    for printer in
        [Printer::from_cura("fuzz", &lookup), Printer::from_prusa_ini("fuzz.ini", &text)].into_iter().flatten()
    {
        for tool in 0..2 {
            if let Ok(frame) = printer.frame(tool, &Clock::default()) {
                assert!(frame.insertion <= frame.text.len() && frame.header_end <= frame.insertion);
                assert_eq!(frame.mandrel.last_layer, -1);
            }
        }
    }
    let Ok(probes) = conformal::mesh::register::parse_probes(&text) else { return };
    let probes: Vec<DVec3> = probes.into_iter().take(64).collect();
    let options = conformal::mesh::register::RegisterOptions { max_residual_mm: 0.1, near: None };
    if let Ok(found) = conformal::mesh::register::register(saddle().1, &probes, &options) {
        assert!(found.residual_mm <= 0.1 && found.pose.offset.is_finite());
    }
}
