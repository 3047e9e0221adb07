//! From a file to a file, the mandrel's layers are written into the output as the G-code is
//! read, at the offsets they have in the input: a big file's in pieces, each by the core that
//! read it. The file must be the one the pipe gives, whether those offsets held (the header kept
//! its length) or not (it grew, and the layers written ahead were written over).

mod common;
#[path = "../benches/support/mod.rs"]
mod support;
use common::*;
use std::path::Path;

/// The same job three ways: `-o FILE`, `--in-place` on a copy, and stdout.
fn three_ways(mesh: &str, gcode: &str, args: &[&str]) -> [Vec<u8>; 3] {
    let dir = tempfile::tempdir().unwrap();
    let mesh = repo(mesh);
    let mut job: Vec<&str> = vec!["--mesh", mesh.to_str().unwrap()];
    job.extend(args);
    let run = |extra: &[&str], input: &Path| {
        let out = conformal().args(&job).args(extra).arg(input).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        out.stdout
    };
    let target = dir.path().join("out.gcode");
    // An older, longer file at the target: whatever of it the new one does not cover must go.
    std::fs::write(&target, vec![b';'; std::fs::metadata(repo(gcode)).unwrap().len() as usize * 2]).unwrap();
    assert!(run(&["-o", target.to_str().unwrap()], &repo(gcode)).is_empty());
    let in_place = dir.path().join("in_place.gcode");
    std::fs::copy(repo(gcode), &in_place).unwrap();
    assert!(run(&["--in-place"], &in_place).is_empty());
    let piped = run(&[], &repo(gcode));
    [std::fs::read(&target).unwrap(), std::fs::read(&in_place).unwrap(), piped]
}

fn header_value(file: &[u8], key: &str) -> String {
    let text = String::from_utf8_lossy(file);
    text.lines().find_map(|l| l.strip_prefix(key)).unwrap_or_else(|| panic!("no {key}")).to_string()
}

#[test]
fn when_the_header_keeps_its_length_the_file_is_the_pipes() {
    for (mesh, gcode) in [
        ("tests/fixtures/dome_small.stl", "tests/fixtures/dome_small.gcode"),
        (SADDLE_STL, SADDLE_GCODE),
        (SADDLE_STL, "tests/fixtures/saddle_prusa.gcode"),
    ] {
        let [to_file, in_place, piped] = three_ways(mesh, gcode, &["--pattern", "hilbert:order=3,size=10"]);
        assert!(piped.len() > std::fs::metadata(repo(gcode)).unwrap().len() as usize, "{gcode}: a layer was added");
        assert!(to_file == piped, "{gcode}: -o differs from stdout");
        assert!(in_place == piped, "{gcode}: --in-place differs from stdout");
    }
}

#[test]
fn when_the_header_grows_the_copy_is_written_over() {
    // Ten layers and ninety more: `;LAYER_COUNT:10` becomes `;LAYER_COUNT:100`, one byte longer,
    // so every byte after it sits one further on than the copy put it.
    let gcode = "tests/fixtures/dome_small.gcode";
    assert_eq!(header_value(&std::fs::read(repo(gcode)).unwrap(), ";LAYER_COUNT:"), "10");
    let args = ["--pattern", "hilbert:order=2,size=6", "--layers", "90"];
    let [to_file, in_place, piped] = three_ways("tests/fixtures/dome_small.stl", gcode, &args);
    assert_eq!(header_value(&piped, ";LAYER_COUNT:"), "100");
    assert!(to_file == piped, "-o differs from stdout");
    assert!(in_place == piped, "--in-place differs from stdout");
}

/// A file big enough to be read in pieces on every core (the example slice's layers, repeated to
/// 9 MB, past the 8 MB at which the reader cuts a file): each piece's layers are written by the
/// core that read it, and the file is the pipe's, whether the header keeps its length or grows
/// (its layer count reaches 1,000).
#[test]
fn a_file_read_in_pieces_is_the_pipes() {
    let dir = tempfile::tempdir().unwrap();
    let gcode = dir.path().join("big.gcode");
    std::fs::write(&gcode, support::big_gcode(9 << 20)).unwrap();
    let gcode = gcode.to_str().unwrap();
    let count: usize = header_value(&std::fs::read(gcode).unwrap(), ";LAYER_COUNT:").parse().unwrap();
    assert!(count < 1000, "{count} layers: the test adds up to 1,000");
    for (layers, grows) in [("1", false), (&*(10usize.pow(count.to_string().len() as u32) - count).to_string(), true)] {
        let args = ["--pattern", "hilbert:order=3,size=10", "--layers", layers];
        let [to_file, in_place, piped] = three_ways(SADDLE_STL, gcode, &args);
        let new_count = header_value(&piped, ";LAYER_COUNT:");
        assert_eq!(new_count.len() > count.to_string().len(), grows, "{new_count} layers");
        assert!(to_file == piped, "{layers} layers: -o differs from stdout");
        assert!(in_place == piped, "{layers} layers: --in-place differs from stdout");
    }
}

/// A print whose M73 progress lines are all rewritten: thousands of short stretches of the
/// mandrel between them, written from memory rather than copied each by the kernel, and a big
/// one copied, in the same file.
#[test]
fn a_file_of_many_rewritten_lines_is_the_pipes() {
    let stl = repo("tests/fixtures/dome_small.stl");
    let slice =
        common::slices::prusa("dome_small_prusa_m73", &stl, &["--remaining-times", "--gcode-flavor", "marlin2"]);
    let text = std::fs::read_to_string(&slice).unwrap();
    let first = text.find("\n;LAYER_CHANGE\n").unwrap() + 1;
    let end = text.rfind(";TYPE:Custom").unwrap();
    // Its layers four times over, and one M73-free stretch longer than the copy's threshold.
    let filler = format!(";{}\n", "x".repeat(70_000));
    let big = [&text[..first], &text[first..end].repeat(4), &filler, &text[end..]].concat();
    let dir = tempfile::tempdir().unwrap();
    let gcode = dir.path().join("m73.gcode");
    std::fs::write(&gcode, big).unwrap();
    let [to_file, in_place, piped] = three_ways(
        "tests/fixtures/dome_small.stl",
        gcode.to_str().unwrap(),
        &["--pattern", "spiral", "--on-collision", "warn"],
    );
    let rewritten = String::from_utf8_lossy(&piped).lines().filter(|l| l.starts_with("M73 ")).count();
    assert!(rewritten > 500, "{rewritten} progress lines");
    assert!(to_file == piped, "-o differs from stdout");
    assert!(in_place == piped, "--in-place differs from stdout");
}

/// A pipe or a device named as the output or the report (`-o /dev/null`, a FIFO) is written
/// into, never replaced by a file renamed over it.
#[test]
fn a_pipe_named_as_output_or_report_is_written_into_not_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let (out, report) = (dir.path().join("out.fifo"), dir.path().join("report.fifo"));
    for fifo in [&out, &report] {
        assert!(std::process::Command::new("mkfifo").arg(fifo).status().unwrap().success());
    }
    let readers: Vec<_> = [out.clone(), report.clone()]
        .into_iter()
        .map(|f| std::thread::spawn(move || std::fs::read(f).unwrap()))
        .collect();
    let run = conformal()
        .current_dir(repo(""))
        .args(["examples/saddle.gcode", "--mesh", "examples/saddle.stl", "--pattern", "spiral", "-o"])
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    // Checked before the readers are joined: a pipe replaced is never opened, and its reader
    // would wait for ever.
    for fifo in [&out, &report] {
        assert!(std::fs::metadata(fifo).unwrap().file_type().is_fifo(), "{} was replaced", fifo.display());
    }
    let read: Vec<Vec<u8>> = readers.into_iter().map(|r| r.join().unwrap()).collect();
    assert!(String::from_utf8_lossy(&read[0]).contains(";CONFORMAL"), "the G-code went through the pipe");
    assert!(serde_json::from_slice::<serde_json::Value>(&read[1]).is_ok(), "the report went through the pipe");
}
