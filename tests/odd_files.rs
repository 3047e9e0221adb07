//! Odd but valid G-code passes through byte for byte: each variant is made from a real CuraEngine
//! slice the way other tools and editors leave files, filtered, and compared with its input.

mod common;
use common::*;

const MESH: &str = "tests/fixtures/dome_small.stl";
const SLICE: &str = "tests/fixtures/dome_small.gcode";

/// Lines with their endings, so that a changed ending shows.
fn lines(bytes: &[u8]) -> Vec<&[u8]> {
    bytes.split_inclusive(|b| *b == b'\n').collect()
}

fn ending(line: &[u8]) -> &[u8] {
    if line.ends_with(b"\r\n") {
        b"\r\n"
    } else if line.ends_with(b"\n") {
        b"\n"
    } else {
        b""
    }
}

/// Filters `input` and checks the output is the input with one block of new lines, every other
/// line byte for byte the same (the README's few header rewrites aside, which keep their
/// endings), and the block written with the line ending of the line before it. Returns the block.
fn filtered(name: &str, input: &[u8]) -> Vec<Vec<u8>> {
    let dir = tempfile::tempdir().unwrap();
    let (path, out, report) = (dir.path().join(name), dir.path().join("out.gcode"), dir.path().join("r.json"));
    std::fs::write(&path, input).unwrap();
    let run = conformal()
        .args(["--mesh", repo(MESH).to_str().unwrap(), "--pattern", "hilbert:order=3,size=6"])
        .arg(&path)
        .arg("-o")
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(run.status.success(), "{name}: {}", String::from_utf8_lossy(&run.stderr));
    let output = std::fs::read(&out).unwrap();
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let insertion = report["mandrel"]["insertion_byte"].as_u64().unwrap() as usize;
    let (ins, outs) = (lines(input), lines(&output));
    let before = lines(&input[..insertion]).len();
    let added = outs.len() - ins.len();
    for (i, (a, b)) in ins.iter().zip(outs.iter().take(before).chain(&outs[before + added..])).enumerate() {
        if a != b {
            let rewritten = REWRITTEN.iter().any(|p| a.starts_with(p.as_bytes()));
            assert!(rewritten && ending(a) == ending(b), "{name}: line {} changed: {a:?} -> {b:?}", i + 1);
        }
    }
    let eol = ending(ins[before - 1]);
    let block: Vec<Vec<u8>> = outs[before..before + added].iter().map(|l| l.to_vec()).collect();
    assert!(block.iter().all(|l| ending(l) == eol), "{name}: the block's lines do not end in {eol:?}");
    let extrusions = block.iter().filter(|l| l.starts_with(b"G1 X") && l.windows(2).any(|w| w == b" E")).count();
    assert!(extrusions >= 50, "{name}: {extrusions} extrusions");
    block
}

fn slice() -> Vec<u8> {
    std::fs::read(repo(SLICE)).unwrap()
}

#[test]
fn crlf_and_mixed_endings_keep_theirs() {
    let crlf: Vec<u8> = slice().split(|b| *b == b'\n').collect::<Vec<_>>().join(&b"\r\n"[..]);
    let block = filtered("crlf.gcode", &crlf);
    assert!(block.iter().all(|l| l.ends_with(b"\r\n")));
    // Every third line CRLF, the rest LF: each keeps its own, the block takes its neighbour's.
    let mixed: Vec<u8> = slice()
        .split_inclusive(|b| *b == b'\n')
        .enumerate()
        .flat_map(
            |(i, l)| if i % 3 == 0 && l.ends_with(b"\n") { [&l[..l.len() - 1], b"\r\n"].concat() } else { l.to_vec() },
        )
        .collect();
    filtered("mixed.gcode", &mixed);
}

#[test]
fn a_byte_order_mark_non_utf8_comments_tabs_and_no_final_newline_pass_through() {
    let mut bom = b"\xEF\xBB\xBF".to_vec();
    bom.extend(slice());
    filtered("bom.gcode", &bom);

    let text = slice();
    let mut latin1 = Vec::new();
    for line in text.split_inclusive(|b| *b == b'\n') {
        latin1.extend_from_slice(line);
        if line.starts_with(b";TYPE:WALL-OUTER") {
            latin1.extend_from_slice(b";caf\xe9 \xff\xfe note\n");
        }
    }
    filtered("latin1.gcode", &latin1);

    // Tabs between a command's words (comments keep theirs: Cura's header is read by its words).
    let tabs: Vec<u8> = text
        .split_inclusive(|b| *b == b'\n')
        .flat_map(|l| {
            if l.starts_with(b";") {
                l.to_vec()
            } else {
                l.iter().map(|&b| if b == b' ' { b'\t' } else { b }).collect()
            }
        })
        .collect();
    filtered("tabs.gcode", &tabs);

    let trimmed = text.strip_suffix(b"\n").unwrap();
    filtered("no_final_newline.gcode", trimmed);
}

#[test]
fn lowercase_commands_are_read() {
    let lower: Vec<u8> = slice()
        .split_inclusive(|b| *b == b'\n')
        .flat_map(|l| if l.starts_with(b";") { l.to_vec() } else { l.to_ascii_lowercase() })
        .collect();
    let block = filtered("lower.gcode", &lower);
    // Read, not only passed over: the pattern lands on the dome as in the original.
    assert_eq!(block, filtered("original.gcode", &slice()));
}

#[test]
fn numbered_lines_with_checksums_are_read_and_keep_their_numbers() {
    // As a host writes them: N<n> <command>*<xor of the bytes before the star>.
    let mut n = 0;
    let mut numbered = Vec::new();
    for line in slice().split_inclusive(|b| *b == b'\n') {
        let code = line.split(|b| *b == b';').next().unwrap().trim_ascii();
        if code.is_empty() {
            numbered.extend_from_slice(line);
            continue;
        }
        n += 1;
        let body = format!("N{n} {}", String::from_utf8_lossy(code));
        let checksum = body.bytes().fold(0u8, |a, b| a ^ b);
        numbered.extend_from_slice(format!("{body}*{checksum}\n").as_bytes());
    }
    let block = filtered("numbered.gcode", &numbered);
    assert_eq!(block, filtered("original.gcode", &slice()), "the same pattern as from the plain file");
    // The block is not numbered, so the numbers around it still run on (a host numbers what it
    // sends; unnumbered lines leave the firmware's count alone).
    assert!(block.iter().all(|l| !l.starts_with(b"N")));
}
