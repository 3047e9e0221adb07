//! The README's speed table: `bench/run` (or `cargo bench --bench table`).
//!
//! Makes its own inputs (closed saddles of 100k, 1M and 4M triangles shaped like the example's
//! mandrel; a 100 MB G-code made by repeating the example slice's layers), times each figure as
//! the median of several runs, and prints one Markdown table, each figure beside its baseline
//! measured in the same run and its target. Native Embree is measured when bench/run has built
//! `embree_rays` (its path in $EMBREE_RAYS).

mod support;

use conformal::gcode::Mandrel;
use conformal::mesh::{Frame, PlanarIndex, read_stl};
use conformal::projection::project;
use glam::{DVec2, DVec3};
use std::path::Path;
use std::process::Command;
use std::time::Instant;
use support::*;

fn row(figure: &str, measured: String, baseline: String, target: &str) {
    println!("| {figure} | {measured} | {baseline} | {target} |");
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let path = hilbert_points(10);
    let random = shuffled(&path);
    let mps = |points: usize, secs: f64| format!("{:.1} M points/s", points as f64 / secs / 1e6);
    let no_split = 1e9; // the points are already dense: cast them as they are
    println!("| figure | measured | baseline, same run | target |");
    println!("|---|---|---|---|");
    let mut big_stl = None;
    for target in [100_000, 1_000_000, 4_000_000] {
        let mesh = saddle(closed_side_for(target), true);
        let n = mesh.triangles.len();
        let m = n as f64 / 1e6;
        let stl = binary_stl(&mesh);
        let stl_path = dir.path().join(format!("saddle{target}.stl"));
        std::fs::write(&stl_path, &stl).unwrap();
        let read = median_secs(3, || drop(read_stl(&stl).unwrap()));
        row(
            &format!("STL read, binary, {n} triangles"),
            format!("{read:.3} s = {:.3} s/M", read / m),
            String::new(),
            "≤ 0.1 s/M",
        );
        // The first build of a size runs on memory fresh from the system, faulted in page by page,
        // as the filter's one build does; later builds reuse what the earlier ones freed.
        let (first, build1) = one_core(|| {
            let first = secs(|| drop(PlanarIndex::build(&mesh, frame)));
            (first, median_secs(3, || drop(PlanarIndex::build(&mesh, frame))))
        });
        let build2 = median_secs(3, || drop(PlanarIndex::build(&mesh, frame)));
        row(
            &format!("index build, {n} triangles"),
            format!(
                "{:.3} s/M on one core (the first build of this size: {:.3}), {:.3} s/M on two",
                build1 / m,
                first / m,
                build2 / m
            ),
            String::new(),
            "≤ 0.3 s/M",
        );
        let index = PlanarIndex::build(&mesh, frame);
        // One path each, made before the clock starts.
        let (path_job, random_job) = ([path.clone()], [random.clone()]);
        let cast = |points: &[Vec<DVec2>]| {
            let p = project(points, &index, no_split).unwrap();
            assert_eq!(p.missed, 0, "every point is over the saddle");
        };
        let mut hits = Vec::with_capacity(path.len());
        // Medians of five: on this project's virtual machine single runs move by a third.
        let rays1 = one_core(|| {
            median_secs(5, || {
                hits.clear();
                assert!(index.cast_onto(&path, &mut hits).is_empty())
            })
        });
        let ordered1 = one_core(|| median_secs(5, || cast(&path_job)));
        let ordered2 = median_secs(5, || cast(&path_job));
        let random1 = one_core(|| median_secs(3, || cast(&random_job)));
        let goal = if target == 1_000_000 {
            "≥ 20 M/s"
        } else if target == 4_000_000 {
            "≥ 10 M/s"
        } else {
            ""
        };
        let mut baseline = String::new();
        // Rays per second and rays that met the mesh, one at a time and in packets of 16.
        let embree_run = |width| embree(&stl_path, &path, width, dir.path());
        if let (Some((single, single_hits)), Some((packets, packet_hits))) = (embree_run(1), embree_run(16)) {
            let ours = path.len() as f64 / rays1;
            let slipped = |hits: f64| path.len() - hits as usize;
            baseline = format!(
                "Embree 3, one core: single rays {:.1} M rays/s, ours ×{:.2}; coherent 16-ray packets {:.1} M rays/s, ours ×{:.2}; rays let through the mesh (all over it): Embree's {} and {}, ours none (asserted above)",
                single / 1e6,
                ours / single,
                packets / 1e6,
                ours / packets,
                slipped(single_hits),
                slipped(packet_hits),
            );
        }
        row(
            &format!("rays alone, path order, {n} triangles (each hit's point, normal and triangle, into one buffer)"),
            format!("{} on one core", mps(path.len(), rays1)),
            baseline,
            "",
        );
        row(
            &format!("projection, path order, {} points, {n} triangles (every hit kept, in runs)", path.len()),
            format!("{} on one core, {} on two", mps(path.len(), ordered1), mps(path.len(), ordered2)),
            String::new(),
            goal,
        );
        row(
            &format!("projection, random order, {n} triangles"),
            format!("{} on one core", mps(path.len(), random1)),
            String::new(),
            "",
        );
        if target == 100_000 {
            let sample = &path[..2000];
            let brute = median_secs(1, || {
                sample.iter().for_each(|q| {
                    std::hint::black_box(brute_force_z(&mesh, *q));
                })
            });
            let rate = sample.len() as f64 / brute;
            row(
                &format!("the paper's method (every point against every triangle), {n} triangles"),
                format!("{rate:.0} points/s"),
                format!("ours ×{:.0} faster", path.len() as f64 / ordered1 / rate),
                "the paper: 59 points/s",
            );
        }
        if target == 4_000_000 {
            big_stl = Some(stl_path);
        }
    }

    let gcode = big_gcode(100_000_000);
    let gcode_path = dir.path().join("big.gcode");
    std::fs::write(&gcode_path, &gcode).unwrap();
    let mb = gcode.len() as f64 / 1e6;
    let scan1 = one_core(|| median_secs(3, || drop(Mandrel::read(&gcode).unwrap())));
    let scan2 = median_secs(3, || drop(Mandrel::read(&gcode).unwrap()));
    let rate = |secs: f64| format!("{secs:.3} s = {:.0} MB/s", mb / secs);
    row(
        &format!("G-code scan, {mb:.0} MB"),
        format!("{} on one core, {} on two", rate(scan1), rate(scan2)),
        String::new(),
        "",
    );
    let copy_to = dir.path().join("copy.gcode");
    let cp = || assert!(Command::new("cp").arg(&gcode_path).arg(&copy_to).status().unwrap().success());
    let out = dir.path().join("out.gcode");
    let example_stl = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/saddle.stl");
    let filter_args = |stl: &Path| -> Vec<std::ffi::OsString> {
        vec![
            "--mesh".into(),
            stl.into(),
            "--pattern".into(),
            "hilbert:order=4,size=20".into(),
            gcode_path.clone().into(),
            "-o".into(),
            out.clone().into(),
        ]
    };
    let binary = env!("CARGO_BIN_EXE_conformal");
    let run = |stl: &Path| {
        let status = Command::new(binary).args(filter_args(stl)).status().unwrap();
        assert!(status.success());
    };
    // The copy and the filter in turn, seven times each way: on this project's virtual machine a
    // phase of the host can slow one of two back-to-back medians and not the other. Each way is
    // a condition of the page cache: writing a new file, with the previous outputs removed and
    // everything written back first (untimed), and writing over the previous output, which the
    // kernel must drop (as an in-place post-processor does, and as a `cp` over a file does).
    let fresh = || {
        for old in [&copy_to, &out] {
            let _ = std::fs::remove_file(old);
        }
        assert!(Command::new("sync").status().unwrap().success());
    };
    for (way, clear) in [("to a new file", true), ("over its previous output", false)] {
        let (mut copies, mut filters, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..7 {
            if clear {
                fresh();
            }
            let copy = secs(cp);
            if clear {
                fresh();
            }
            let filter = secs(|| run(&example_stl));
            copies.push(copy);
            filters.push(filter);
            ratios.push(filter / copy);
        }
        // The ratios sorted by their median, so the range is their ends.
        let (copy, filter, ratio) = (median(&mut copies), median(&mut filters), median(&mut ratios));
        row(
            &format!("the whole filter, {mb:.0} MB Cura G-code, small pattern, {way}"),
            format!("{filter:.3} s"),
            format!(
                "`cp` of the file, {way}: {copy:.3} s; ratio {ratio:.2} (the median of seven runs of each in turn, {:.2}–{:.2})",
                ratios[0], ratios[6]
            ),
            "≤ 2 × cp",
        );
    }
    let mut args: Vec<std::ffi::OsString> = vec![binary.into()];
    args.extend(filter_args(&example_stl));
    let os: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    if let Ok(peak) = peak_mb(&os) {
        let bound = mb + 150.0 * 2496.0 / 1e6 + 100.0;
        row(
            "peak memory, that run (2,496 triangles)",
            format!("{peak:.0} MB"),
            String::new(),
            &format!("≤ {bound:.0} MB"),
        );
    }
    binary_gcode_in_place(dir.path(), binary);
    dome_under_a_big_pattern(dir.path(), binary);
    if let Some(stl) = big_stl {
        let mut args: Vec<std::ffi::OsString> = vec![binary.into()];
        args.extend(filter_args(&stl));
        let os: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let clock = Instant::now();
        if let Ok(peak) = peak_mb(&os) {
            let bound = mb + 150.0 * 4.008 + 100.0;
            row(
                "the whole filter and its peak memory, with the 4,008,000-triangle saddle",
                format!("{:.2} s, {peak:.0} MB", clock.elapsed().as_secs_f64()),
                String::new(),
                &format!("≤ {bound:.0} MB"),
            );
        }
    }
}

/// A tall real slice under a big pattern that runs into the head: a CuraEngine slice (as
/// tests/fixtures/make.sh slices) of a dome 60 mm in radius and 45 mm tall, 224 layers, under a
/// 100 mm Hilbert curve whose points near the steep rim mostly collide and are left out. The
/// head checks of those points and the printed top of every layer are what a user waits for
/// here. Left out when CuraEngine or Cura's machine definitions are not installed.
/// `--in-place` on a 100 MB PrusaSlicer print as binary G-code (made by libbgcode with
/// PrusaSlicer's own compression, heatshrink 12,4 and MeatPack) against the same print as text,
/// in turn, seven times each: the cost of decoding and re-encoding. Needs target/pyenv (.ci/run).
fn binary_gcode_in_place(dir: &Path, binary: &str) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join("target/pyenv/bin/python");
    if !python.exists() {
        eprintln!("(target/pyenv is missing: the table leaves out binary G-code; .ci/run makes it)");
        return;
    }
    let text = big_prusa_gcode(100_000_000);
    let (text_path, bgcode_path) = (dir.join("big_prusa.gcode"), dir.join("big_prusa.bgcode"));
    std::fs::write(&text_path, &text).unwrap();
    let made = Command::new(&python)
        .arg(root.join("tests/fixtures/bgcode.py"))
        .args(["binary".as_ref(), text_path.as_os_str(), bgcode_path.as_os_str()])
        .status()
        .unwrap();
    assert!(made.success(), "libbgcode could not make the binary file");
    let mb = text.len() as f64 / 1e6;
    let binary_mb = std::fs::metadata(&bgcode_path).unwrap().len() as f64 / 1e6;
    let mesh = root.join("examples/saddle.stl");
    let in_place = |source: &Path| {
        let target = dir.join("in_place").with_extension(source.extension().unwrap());
        std::fs::copy(source, &target).unwrap();
        let args = ["--mesh", mesh.to_str().unwrap(), "--pattern", "hilbert:order=4,size=20", "--in-place"];
        secs(|| assert!(Command::new(binary).args(args).arg(&target).status().unwrap().success()))
    };
    let (mut texts, mut binaries, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..7 {
        let (t, b) = (in_place(&text_path), in_place(&bgcode_path));
        texts.push(t);
        binaries.push(b);
        ratios.push(b / t);
    }
    let (t, b, ratio) = (median(&mut texts), median(&mut binaries), median(&mut ratios));
    row(
        &format!(
            "`--in-place`, the {mb:.0} MB PrusaSlicer print as binary G-code ({binary_mb:.0} MB, heatshrink 12,4 + MeatPack)"
        ),
        format!("{b:.3} s"),
        format!(
            "the same print as text: {t:.3} s; ratio {ratio:.2} (the median of seven runs of each in turn, {:.2}–{:.2})",
            ratios[0], ratios[6]
        ),
        "≤ 3 × text",
    );
}

fn dome_under_a_big_pattern(dir: &Path, binary: &str) {
    let defs = Path::new("/usr/share/cura/resources/definitions");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (stl, gcode) = (dir.join("dome.stl"), dir.join("dome.gcode"));
    let made = Command::new("python3")
        .arg(root.join("tests/fixtures/dome_stl.py"))
        .arg(&stl)
        .args(["60", "5", "40"])
        .status()
        .is_ok_and(|s| s.success());
    let sliced = made
        && Command::new("CuraEngine")
            .env("CURA_ENGINE_SEARCH_PATH", format!("{}:/usr/share/cura/resources/extruders", defs.display()))
            .arg("slice")
            .arg("-j")
            .arg(defs.join("creality_ender3.def.json"))
            .args(["-s", "layer_height=0.2", "-o"])
            .arg(&gcode)
            .arg("-l")
            .arg(&stl)
            .output()
            .is_ok_and(|o| o.status.success());
    if !sliced {
        eprintln!("(CuraEngine or Cura's definitions are not installed: the table leaves out the dome)");
        return;
    }
    let out = dir.join("dome-out.gcode");
    let run = || {
        let status = Command::new(binary)
            .arg("--mesh")
            .arg(&stl)
            .args(["--pattern", "hilbert:order=6,size=100", "--on-collision", "skip"])
            .arg(&gcode)
            .arg("-o")
            .arg(&out)
            .stderr(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
    };
    let filter = median_secs(3, run);
    let mb = std::fs::metadata(&gcode).unwrap().len() as f64 / 1e6;
    row(
        &format!(
            "the whole filter, a {mb:.1} MB CuraEngine slice of a 45 mm dome under a 100 mm Hilbert curve of order 6, most of whose points near the steep rim go into the head and are left out"
        ),
        format!("{filter:.2} s"),
        String::new(),
        "",
    );
}
