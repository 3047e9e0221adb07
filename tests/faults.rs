//! Faults a printer's unattended workflow meets: runs killed mid-write, two runs writing one file,
//! a reader that goes away (`| head`), and the same job run again or on another number of cores.

#[path = "../benches/support/mod.rs"]
mod support;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BINARY: &str = env!("CARGO_BIN_EXE_conformal");

fn saddle_stl() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.stl").to_string()
}

fn filter(pattern: &str) -> Command {
    let mut command = Command::new(BINARY);
    command.args(["--mesh", &saddle_stl(), "--pattern", pattern]);
    command
}

/// xorshift64: the same moments every run.
fn moments(seed: u64, n: usize, span: Duration) -> Vec<Duration> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            span.mul_f64((state % 10_000) as f64 / 10_000.0)
        })
        .collect()
}

/// Runs `command` and kills it with SIGKILL after `delay` (if it is still running).
fn kill_after(mut command: Command, delay: Duration) {
    let mut child = command.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    std::thread::sleep(delay);
    let _ = child.kill();
    child.wait().unwrap();
}

#[test]
fn kill_9_at_any_moment_leaves_the_old_file_or_the_whole_new_one() {
    let dir = tempfile::tempdir().unwrap();
    let original = support::big_gcode(40_000_000);
    let (source, expected_path) = (dir.path().join("original.gcode"), dir.path().join("expected.gcode"));
    std::fs::write(&source, &original).unwrap();
    let pattern = "hilbert:order=4,size=20";
    let started = Instant::now();
    assert!(filter(pattern).arg(&source).arg("-o").arg(&expected_path).status().unwrap().success());
    let whole_run = started.elapsed();
    let expected = std::fs::read(&expected_path).unwrap();
    assert_ne!(expected, original);

    // 20 runs of --in-place killed at moments spread over 1.5 runs' time, and 20 of -o over an
    // existing file; a few late ones let runs finish, so both outcomes are seen.
    let mut delays = moments(0x9e37_79b9, 17, whole_run.mul_f64(1.5));
    delays.extend([whole_run * 4; 3]);
    let (mut old, mut new) = (0, 0);
    for (k, delay) in delays.iter().enumerate() {
        for in_place in [true, false] {
            let target = dir.path().join(format!("run{k}.gcode"));
            let mut command = filter(pattern);
            if in_place {
                std::fs::copy(&source, &target).unwrap();
                command.arg("--in-place").arg(&target);
            } else {
                std::fs::write(&target, b"the previous output\n").unwrap();
                command.arg(&source).arg("-o").arg(&target);
            }
            kill_after(command, *delay);
            let after = std::fs::read(&target).unwrap();
            let before: &[u8] = if in_place { &original } else { b"the previous output\n" };
            if after == before {
                old += 1;
            } else {
                assert!(
                    after == expected,
                    "run {k} (in place: {in_place}), killed after {delay:?}: a mix or a truncation"
                );
                new += 1;
            }
            std::fs::remove_file(&target).unwrap();
        }
    }
    assert_eq!(old + new, 40);
    assert!(old > 0 && new > 0, "{old} killed before the rename, {new} after: both must be seen");
    eprintln!("{old} runs left the old file, {new} the new one (a run takes {whole_run:?})");
}

#[test]
fn two_runs_writing_one_file_leave_one_whole_result() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("original.gcode");
    std::fs::write(&source, support::big_gcode(20_000_000)).unwrap();
    let patterns = ["hilbert:order=4,size=20", "spiral:spacing=2,radius=9"];
    let alone: Vec<Vec<u8>> = patterns
        .iter()
        .map(|p| {
            let out = dir.path().join("alone.gcode");
            assert!(filter(p).arg(&source).arg("-o").arg(&out).status().unwrap().success());
            std::fs::read(&out).unwrap()
        })
        .collect();
    assert_ne!(alone[0], alone[1]);
    let shared = dir.path().join("shared.gcode");
    for round in 0..5 {
        let children: Vec<_> =
            patterns.iter().map(|p| filter(p).arg(&source).arg("-o").arg(&shared).spawn().unwrap()).collect();
        for mut child in children {
            assert!(child.wait().unwrap().success());
        }
        let result = std::fs::read(&shared).unwrap();
        assert!(result == alone[0] || result == alone[1], "round {round}: neither run's whole output");
    }
}

#[test]
fn a_closed_pipe_ends_every_command_quietly() {
    let gcode = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.gcode");
    let stl = saddle_stl();
    let commands: [Vec<&str>; 4] = [
        vec!["--mesh", &stl, "--pattern", "hilbert:order=4,size=20", gcode],
        vec!["project", "--mesh", &stl, "--pattern", "hilbert:order=6,size=20"],
        vec!["inspect", "--mesh", &stl, gcode],
        vec!["patterns"],
    ];
    for args in commands {
        let mut child = Command::new(BINARY).args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // The reader goes away before anything is written, as `| head -0` does.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success() && stderr.is_empty(), "{args:?}: {:?} {stderr}", out.status);
    }
}

#[test]
fn the_same_job_gives_the_same_bytes_every_run_and_on_any_number_of_cores() {
    let gcode = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.gcode");
    // Many paths (ordering, 2-opt), three layers turned each time, the mandrel's printed top and
    // the head checks: every stage that runs on rayon.
    let args = [
        "--pattern",
        "hexagonal:cell=1.5",
        "--pattern",
        "hilbert:order=5,size=18",
        "--layers",
        "3",
        "--layer-strategy",
        "rotate=30",
        "--on-collision",
        "skip",
        "--fill-steps",
    ];
    let run = |threads: &str| {
        let out = Command::new(BINARY)
            .env("RAYON_NUM_THREADS", threads)
            .args(["--mesh", &saddle_stl()])
            .args(args)
            .arg(gcode)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    };
    let first = run("2");
    assert!(first.len() > std::fs::metadata(Path::new(gcode)).unwrap().len() as usize);
    for threads in ["2", "1", "1", "2"] {
        assert!(run(threads) == first, "a run on {threads} thread(s) differs");
    }
}
