//! 3MF projects as the mesh: PrusaSlicer 2.5's own files, with the object moved and turned on the
//! plate, and a plate of two objects; the plate checked against trimesh's reading of the same file;
//! a Bambu Studio project of parts in files of their own, with its own slice; and damaged archives
//! refused.

mod common;
use common::slices::{prusa_3mf, prusa_plate, trimesh_stl};
use common::*;
use std::path::Path;

/// The filter's output and report on `gcode`, a slice made in target/slices.
fn report(args: &[&str], gcode: &Path) -> (String, serde_json::Value) {
    report_of(args, gcode.to_str().unwrap())
}

const PATTERN: [&str; 4] = ["--pattern", "hilbert:order=3,size=10", "--on-collision", "warn"];

#[test]
fn a_prusaslicer_project_places_the_turned_part_without_detection() {
    let threemf = repo("tests/fixtures/ridge_turned_prusa.3mf");
    let gcode = prusa_3mf("ridge_turned_prusa", &threemf);
    let (with_3mf, r) = report(&[&PATTERN[..], &["--mesh", threemf.to_str().unwrap()]].concat(), &gcode);
    assert_eq!(r["offset_source"], "3mf", "{r}");
    assert_eq!(r["offset"], serde_json::json!([0.0, 0.0, 0.0]));
    // The walls, read independently, put it within 0.05 mm of where the project does.
    let walls: Vec<f64> = r["walls_offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(walls[0].hypot(walls[1]) < 0.05 && walls[2].abs() < 0.05, "walls say {walls:?}");
    assert_eq!(r["fit_misfit"], 0, "{r}");
    // The plate as trimesh reads the project, given as an STL at no offset, gives the same file:
    // the build's transform was applied as another reader applies it.
    let stl = trimesh_stl(&threemf);
    let (with_stl, _) =
        report(&[&PATTERN[..], &["--mesh", stl.to_str().unwrap(), "--offset", "0,0,0"]].concat(), &gcode);
    assert!(with_3mf == with_stl, "the 3MF's plate is not trimesh's");
    // The source STL, untouched, is not where the project put it: detection refuses it.
    let out = conformal()
        .args(PATTERN)
        .args(["--mesh", "tests/fixtures/ridge.stl"])
        .arg(&gcode)
        .current_dir(repo(""))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "the unturned ridge fitted the turned one's walls");
}

#[test]
fn object_picks_one_of_a_plate_of_two() {
    let stls = [repo("tests/fixtures/dome_small.stl"), repo("tests/fixtures/cube20.stl")];
    let plate = prusa_plate("dome_and_cube", &[&stls[0], &stls[1]], &["--merge", "--center", "117,117"]);
    let gcode = prusa_3mf("dome_and_cube", &plate);
    let mesh = plate.to_str().unwrap();
    for (object, z_top) in [("dome_small.stl", 2.0), ("2", 20.0)] {
        let (text, r) = report(
            &["--pattern", "spiral:radius=3", "--mesh", mesh, "--object", object, "--on-collision", "warn"],
            &gcode,
        );
        assert_eq!(r["offset_source"], "3mf");
        let block = &text[text.find(";CONFORMAL").unwrap()..];
        let zs: Vec<f64> = block
            .lines()
            .filter(|l| l.starts_with("G1 ") && l.contains(" E"))
            .filter_map(|l| l.split(' ').find_map(|w| w.strip_prefix('Z')))
            .map(|z| z.parse().unwrap())
            .collect();
        let top = zs.iter().copied().fold(f64::MIN, f64::max);
        assert!(
            (top - z_top).abs() < 1.0,
            "--object {object}: the pattern tops out at Z{top}, not on that object's top near Z{z_top}"
        );
    }
    let out = conformal().args(PATTERN).args(["--mesh", mesh, "--object", "sphere"]).arg(&gcode).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("`sphere`") && err.contains("dome_small.stl") && err.contains("cube20.stl"), "{err}");
}

#[test]
fn damaged_projects_are_refused_by_name() {
    let threemf = std::fs::read(repo("tests/fixtures/ridge_turned_prusa.3mf")).unwrap();
    let gcode = repo("tests/fixtures/ridge.gcode");
    let dir = tempfile::tempdir().unwrap();
    let zip_named = |name: &str, model: &[u8], declared: Option<u32>| {
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        zip.start_file(name, zip::write::SimpleFileOptions::default()).unwrap();
        std::io::Write::write_all(&mut zip, model).unwrap();
        let mut bytes = zip.finish().unwrap().into_inner();
        if let Some(size) = declared {
            // The uncompressed size, in the local header (byte 22) and the central directory's.
            bytes[22..26].copy_from_slice(&size.to_le_bytes());
            let central = bytes.windows(4).rposition(|w| w == b"PK\x01\x02").unwrap();
            bytes[central + 24..central + 28].copy_from_slice(&size.to_le_bytes());
        }
        bytes
    };
    let zip_of = |model: &[u8], declared: Option<u32>| zip_named("3D/3dmodel.model", model, declared);
    let empty_model = br#"<?xml version="1.0"?><model unit="millimeter" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"><resources><object id="1" type="model"><mesh><vertices/><triangles/></mesh></object></resources><build><item objectid="1"/></build></model>"#;
    let cases: [(&str, Vec<u8>, &str); 5] = [
        ("cut short", threemf[..threemf.len() / 2].to_vec(), "not a readable 3MF"),
        ("no mesh", zip_of(empty_model, None), "hold no triangles"),
        ("no model part", zip_named("readme.txt", b"hello", None), "no 3D model part"),
        ("4 GiB declared", zip_of(empty_model, Some(u32::MAX)), "far more than its"),
        ("not XML", zip_of(b"<model><resources>", None), "not well-formed XML"),
    ];
    for (what, bytes, message) in cases {
        let path = dir.path().join("part.3mf");
        std::fs::write(&path, &bytes).unwrap();
        let out = conformal().args(PATTERN).arg("--mesh").arg(&path).arg(&gcode).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{what}: {err}");
        assert!(out.stdout.is_empty(), "{what}");
        assert!(err.contains("part.3mf") && err.contains(message), "{what}: {err}");
    }
}

#[test]
fn a_project_written_by_curas_own_3mf_writer_places_the_part() {
    // The ridge moved 20 mm right and 10 mm forward and turned 30° on an Ender-3's plate, saved
    // by Cura 4.13's 3MF writer (run headless in Cura's own code: tests/fixtures/cura_3mf.py).
    let threemf = common::slices::made("ridge_cura.3mf", |out| {
        let ran = std::process::Command::new("/usr/bin/python3")
            .arg(repo("tests/fixtures/cura_3mf.py"))
            .arg(repo("tests/fixtures/ridge.stl"))
            .arg(out)
            .args(["20", "-10", "30"])
            .output()
            .unwrap();
        assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    });
    // Sliced by CuraEngine where Cura put it: the plate as trimesh reads the project, in the
    // bed-centred coordinates Cura's front end hands the engine.
    let plate = trimesh_stl(&threemf);
    let gcode = common::slices::cura("ridge_cura_3mf", &plate, &["mesh_position_x=-117.5", "mesh_position_y=-117.5"]);
    let (_, r) = report(&[&PATTERN[..], &["--mesh", threemf.to_str().unwrap()]].concat(), &gcode);
    assert_eq!(r["offset_source"], "3mf", "{r}");
    let walls: Vec<f64> = r["walls_offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(walls[0].hypot(walls[1]) < 0.05 && walls[2].abs() < 0.05, "walls say {walls:?}");
    assert_eq!(r["fit_misfit"], 0, "{r}");
}

/// Bambu Studio's sliced project (`.gcode.3mf`, what it sends to the printer) holds its G-code.
fn bambu_slice() -> std::path::PathBuf {
    common::slices::made("bambu_studio_pudding.gcode", |out| {
        let file = std::fs::File::open(repo("tests/fixtures/bambu_studio_pudding.gcode.3mf")).unwrap();
        let mut archive = zip::ZipArchive::new(file).unwrap();
        let mut gcode = archive.by_name("Metadata/plate_1.gcode").unwrap();
        std::io::copy(&mut gcode, &mut std::fs::File::create(out).unwrap()).unwrap();
    })
}

#[test]
fn a_bambu_studio_project_places_its_parts_where_its_printer_prints_them() {
    // Four parts of one object, each in the project's own file for it (`p:path`), printed in
    // four filaments of the AMS (T0, T1, T2, T9) through one nozzle.
    let threemf = repo("tests/fixtures/bambu_studio_pudding.3mf");
    let gcode = bambu_slice();
    let args = ["--mesh", threemf.to_str().unwrap(), "--pattern", "spiral:radius=3", "--on-collision", "warn"];
    let (output, r) = report(&args, &gcode);
    assert_eq!(r["offset_source"], "3mf", "{r}");
    assert_eq!(r["triangles"], 8896 + 3672 + 17674 + 1490, "every part, once");
    // The X1 Carbon's G-code is the nozzle's position less its extruder_offset (0x2): the plate
    // is there, and the walls, read independently, put it there too.
    assert!(std::fs::read_to_string(&gcode).unwrap().contains("\n; extruder_offset = 0x2\n"));
    assert_eq!(r["offset"], serde_json::json!([0.0, -2.0, 0.0]));
    let walls: Vec<f64> = r["walls_offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(walls[0].hypot(walls[1] + 2.0) < 0.05 && walls[2].abs() < 0.05, "walls say {walls:?}");
    assert_eq!(r["fit_misfit"], 0, "{r}");
    // The new layer is Bambu Studio's, on the last filament the mandrel used.
    let block = &output[output.find(";CONFORMAL").unwrap()..];
    assert!(output[..output.find(";CONFORMAL").unwrap()].ends_with("; FEATURE: Top surface\nM73 P99 R2\n"));
    assert!(!block[..block.find("; FEATURE: Custom").unwrap()].lines().any(|l| l.starts_with('T')));
}
