//! Real slices, made on demand by the slicers users run (Debian's CuraEngine 4.13 and
//! PrusaSlicer 2.5, which .ci/run installs), of public meshes from Debian's assimp-testmodels
//! and of the repo's own fixtures. Each is made once into target/slices and reused; a slice is
//! written under a temporary name and renamed, so tests running side by side never read half of
//! one.

use std::path::{Path, PathBuf};
use std::process::Command;

fn slices_dir() -> PathBuf {
    let dir = super::repo("target/slices");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Makes `target` by `make(temporary path)` unless it is there already.
fn once(target: &Path, make: impl FnOnce(&Path)) -> PathBuf {
    if !target.exists() {
        // Named for this process and call: two tests of one binary may make the same slice at once.
        static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let name = target.file_name().unwrap().to_string_lossy();
        let partial = target.with_file_name(format!("partial-{}-{call}-{name}", std::process::id()));
        make(&partial);
        // The first made wins: a test that has read it never sees it replaced by another's.
        match std::fs::hard_link(&partial, target) {
            Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => panic!("{}: {e}", target.display()),
            _ => std::fs::remove_file(&partial).unwrap(),
        }
    }
    target.to_path_buf()
}

fn run(command: &mut Command, what: &str) {
    let out = command.output().unwrap_or_else(|e| panic!("{what}: {e} (bash .ci/run installs the slicers)"));
    assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
}

/// A public mesh from Debian's assimp-testmodels (/usr/share/assimp/models/STL), scaled and
/// turned by tests/fixtures/transform_stl.py and set down on the bed's centre, as a user places
/// a part: `transform` is that script's `scale=`, `rx=`… arguments.
pub fn public_mesh(name: &str, file: &str, transform: &[&str]) -> PathBuf {
    let source = Path::new("/usr/share/assimp/models/STL").join(file);
    assert!(source.exists(), "{} is missing: apt-get install assimp-testmodels (.ci/run does)", source.display());
    once(&slices_dir().join(format!("{name}.stl")), |out| {
        let script = super::repo("tests/fixtures/transform_stl.py");
        run(Command::new("python3").arg(script).arg(&source).arg(out).args(transform), "transform_stl.py");
    })
}

/// `stl` sliced by CuraEngine for the Ender-3 with `settings` (`key=value`, global: CuraEngine's
/// command line reads no profile formulas, so each is the leaf setting itself).
pub fn cura(name: &str, stl: &Path, settings: &[&str]) -> PathBuf {
    cura_machine(name, "creality_ender3", &[(0, stl)], settings)
}

/// `meshes` sliced by CuraEngine for Debian's Cura definition `machine`, each on its extruder
/// (`-e N` before its `-l`), with `settings`.
pub fn cura_machine(name: &str, machine: &str, meshes: &[(u8, &Path)], settings: &[&str]) -> PathBuf {
    once(&slices_dir().join(format!("{name}.gcode")), |out| {
        let defs = "/usr/share/cura/resources/definitions";
        let mut command = Command::new("CuraEngine");
        command.env("CURA_ENGINE_SEARCH_PATH", format!("{defs}:/usr/share/cura/resources/extruders")).args([
            "slice",
            "-j",
            &format!("{defs}/{machine}.def.json"),
        ]);
        for s in settings {
            command.args(["-s", s]);
        }
        command.arg("-o").arg(out);
        // From the meshes' folder, so that each `;MESH:` comment names only its file.
        command.current_dir(meshes[0].1.parent().unwrap());
        for (extruder, stl) in meshes {
            command.arg(format!("-e{extruder}")).arg("-l").arg(stl.file_name().unwrap());
        }
        run(&mut command, "CuraEngine");
    })
}

/// `stl` sliced by PrusaSlicer on a 235 mm bed, its box centred there, with `options` added.
pub fn prusa(name: &str, stl: &Path, options: &[&str]) -> PathBuf {
    once(&slices_dir().join(format!("{name}.gcode")), |out| {
        let mut command = Command::new("prusa-slicer");
        command.args(["--export-gcode", "--bed-shape", "0x0,235x0,235x235,0x235", "--center", "117.5,117.5"]);
        // PrusaSlicer appends a list option given twice: these only where `options` leave them.
        for (key, value) in [("--nozzle-diameter", "0.4"), ("--filament-diameter", "1.75")] {
            if !options.contains(&key) {
                command.args([key, value]);
            }
        }
        command.args(options).arg("-o").arg(out).arg(stl);
        run(&mut command, "prusa-slicer");
    })
}

/// A file of the tests' own making in target/slices, made once by `make(temporary path)`.
pub fn made(name: &str, make: impl FnOnce(&Path)) -> PathBuf {
    once(&slices_dir().join(name), make)
}

/// The Python that has the readers the tests check against (pybgcode and trimesh, from PyPI):
/// .ci/run makes it in target/pyenv; TOOLS_PYTHON names another.
pub fn tools_python(script: &str) -> Command {
    let python = std::env::var_os("TOOLS_PYTHON").map_or_else(|| super::repo("target/pyenv/bin/python"), PathBuf::from);
    let mut command = Command::new(python);
    command.arg(super::repo(script));
    command
}

/// That Python running `code`.
pub fn tools_python_code(code: &str) -> Command {
    let python = std::env::var_os("TOOLS_PYTHON").map_or_else(|| super::repo("target/pyenv/bin/python"), PathBuf::from);
    let mut command = Command::new(python);
    command.args(["-c", code]);
    command
}

fn pybgcode() -> Command {
    tools_python("tests/fixtures/bgcode.py")
}

/// A 3MF's plate as trimesh reads it (build transforms applied), written as an STL.
pub fn trimesh_stl(threemf: &Path) -> PathBuf {
    let stem = threemf.file_stem().unwrap().to_string_lossy();
    made(&format!("{stem}_by_trimesh.stl"), |out| {
        run(tools_python("tests/fixtures/plate_stl.py").arg(threemf).arg(out), "trimesh");
    })
}

/// A 3MF sliced by PrusaSlicer as its objects are placed in it, on a 235 mm bed.
pub fn prusa_3mf(name: &str, threemf: &Path) -> PathBuf {
    once(&slices_dir().join(format!("{name}.gcode")), |out| {
        let mut command = Command::new("prusa-slicer");
        command.args(["--export-gcode", "--dont-arrange", "--bed-shape", "0x0,235x0,235x235,0x235"]);
        command.args(["--nozzle-diameter", "0.4", "--filament-diameter", "1.75", "--layer-height", "0.2"]);
        command.arg("-o").arg(out).arg(threemf);
        run(&mut command, "prusa-slicer");
    })
}

/// STLs arranged by PrusaSlicer on one plate around X,Y `center`, saved as its 3MF project.
pub fn prusa_plate(name: &str, stls: &[&Path], options: &[&str]) -> PathBuf {
    once(&slices_dir().join(format!("{name}.3mf")), |out| {
        let mut command = Command::new("prusa-slicer");
        command.arg("--export-3mf").args(options).arg("-o").arg(out).args(stls);
        run(&mut command, "prusa-slicer");
    })
}

/// `gcode` made binary by libbgcode, its G-code blocks compressed by `compression` and encoded
/// by `encoding` (libbgcode's names: tests/fixtures/bgcode.py).
pub fn libbgcode_binary(gcode: &Path, compression: &str, encoding: &str) -> PathBuf {
    let stem = gcode.file_stem().unwrap().to_string_lossy();
    made(&format!("{stem}_{compression}_{encoding}.bgcode"), |out| libbgcode_convert(gcode, out, compression, encoding))
}

/// The same, into `out`, made afresh.
pub fn libbgcode_convert(gcode: &Path, out: &Path, compression: &str, encoding: &str) {
    run(pybgcode().arg("binary").arg(gcode).arg(out).args([compression, encoding]), "libbgcode (pybgcode)");
}

/// A binary file as libbgcode's converter makes it text, checksums verified; Err holds what
/// libbgcode says of it.
pub fn libbgcode_ascii(bgcode: &Path) -> Result<String, String> {
    let out = tempfile::NamedTempFile::new().unwrap();
    let ran = pybgcode().arg("ascii").arg(bgcode).arg(out.path()).output().expect("pybgcode: bash .ci/run installs it");
    match ran.status.success() {
        true => Ok(std::fs::read_to_string(out.path()).unwrap()),
        false => Err(String::from_utf8_lossy(&ran.stderr).into_owned()),
    }
}
