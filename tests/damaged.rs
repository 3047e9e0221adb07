//! Damaged copies of real slicer output and real meshes: every one gets a clear refusal or a good
//! file, never a panic, a signal or a hang, and a refusal writes nothing.
//!
//! The damage is the kind files really suffer (cut short, bytes flipped, lines lost, doubled or
//! swapped, numbers that overflow or are not numbers, stray NULs, mixed line endings), made by a
//! seeded generator so that every run tests the same files.

mod common;
use common::*;
use std::time::Duration;

/// xorshift64: the same damage every run.
struct Damage(u64);

impl Damage {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// Lines as byte ranges, for the line-wise kinds of damage.
    fn line_starts(bytes: &[u8]) -> Vec<usize> {
        std::iter::once(0).chain(bytes.iter().enumerate().filter(|(_, b)| **b == b'\n').map(|(i, _)| i + 1)).collect()
    }

    fn apply(&mut self, kind: usize, original: &[u8]) -> Vec<u8> {
        let mut b = original.to_vec();
        let starts = Self::line_starts(&b);
        let line = |d: &mut Self| {
            let i = d.below(starts.len() - 1);
            starts[i]..starts[i + 1]
        };
        match kind % 10 {
            0 => b.truncate(self.below(b.len())),
            1 => {
                for _ in 0..1 + self.below(8) {
                    let i = self.below(b.len());
                    b[i] ^= 1 << self.below(8);
                }
            }
            2 => {
                let (a, n) = (line(self), 1 + self.below(200));
                let end = starts.iter().copied().find(|&s| s >= a.start + n * 30).unwrap_or(b.len());
                b.drain(a.start..end.max(a.end).min(b.len()));
            }
            3 => {
                let a = line(self);
                let copy = b[a.clone()].repeat(1 + self.below(50));
                b.splice(a.start..a.start, copy);
            }
            4 => {
                let (x, y) = (line(self), line(self));
                let (first, second) = if x.start < y.start { (x, y) } else { (y, x) };
                if first.end <= second.start {
                    let (p, q) = (b[first.clone()].to_vec(), b[second.clone()].to_vec());
                    b.splice(second, p);
                    b.splice(first, q);
                }
            }
            5 => {
                // A number on a line made enormous, not a number, or empty.
                let a = line(self);
                let words = ["1e309", "NaN", "-inf", "", "99999999999999999999", "-0", "1e-320", "0x10", "."];
                if let Some(digit) = b[a.clone()].iter().position(u8::is_ascii_digit) {
                    let at = a.start + digit;
                    let end = (at..a.end).find(|&i| !(b[i].is_ascii_digit() || b[i] == b'.')).unwrap_or(a.end);
                    b.splice(at..end, words[self.below(words.len())].bytes());
                }
            }
            6 => {
                let at = self.below(b.len());
                let junk: Vec<u8> = (0..1 + self.below(64)).map(|_| self.next() as u8).collect();
                b.splice(at..at, junk);
            }
            7 => {
                for _ in 0..1 + self.below(16) {
                    let i = self.below(b.len());
                    b[i] = 0;
                }
            }
            8 => {
                // Part of the file turned to CRLF, part left LF, some lone CRs.
                let (from, to) = (self.below(b.len()), self.below(b.len()));
                let (from, to) = (from.min(to), from.max(to));
                let mut out = b[..from].to_vec();
                for &c in &b[from..to] {
                    if c == b'\n' {
                        out.extend_from_slice(if self.below(3) == 0 { b"\r" } else { b"\r\n" });
                    } else {
                        out.push(c);
                    }
                }
                out.extend_from_slice(&b[to..]);
                b = out;
            }
            _ => {
                // A block of the file overwritten by bytes from elsewhere in it.
                let (from, at, n) = (self.below(b.len()), self.below(b.len()), 1 + self.below(4096));
                let n = n.min(b.len() - from).min(b.len() - at);
                let block = b[from..from + n].to_vec();
                b[at..at + n].copy_from_slice(&block);
            }
        }
        b
    }
}

/// Runs the filter and checks the outcome is one of the two allowed: success with a file that
/// reads back, or a refusal with a message, nothing written and nothing on stdout.
fn survives(mesh: &std::path::Path, gcode: &std::path::Path, pattern: &str, what: &str) -> bool {
    let out = gcode.with_extension("out.gcode");
    let _ = std::fs::remove_file(&out);
    let run = conformal()
        .args(["--mesh", mesh.to_str().unwrap(), "--pattern", pattern, "--on-collision", "warn"])
        .arg(gcode)
        .arg("-o")
        .arg(&out)
        .timeout(Duration::from_secs(60))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    let code = run.status.code();
    assert!(code.is_some(), "{what}: killed by a signal or timed out; stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert!(run.stdout.is_empty(), "{what}: wrote to stdout");
    match code {
        Some(0) => {
            let mut written = std::fs::read(&out).unwrap();
            if conformal::gcode::binary::BinaryGcode::is_binary(&written) {
                let read = conformal::gcode::binary::BinaryGcode::read(&written);
                written = read.unwrap_or_else(|e| panic!("{what}: the binary output does not read back: {e}")).text;
            }
            assert!(conformal::gcode::Mandrel::read(&written).is_ok(), "{what}: the output does not read back");
            true
        }
        Some(1) => {
            assert!(stderr.starts_with("conformal: ") && stderr.len() > 20, "{what}: an unclear refusal: {stderr}");
            assert!(!out.exists(), "{what}: a refusal left a file");
            false
        }
        other => panic!("{what}: exit status {other:?}: {stderr}"),
    }
}

#[test]
fn damaged_gcode_is_refused_or_filtered_never_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = repo("tests/fixtures/dome_small.stl");
    let mut damage = Damage(0x5eed_0001);
    let sources = ["tests/fixtures/dome_small.gcode", "tests/fixtures/cube_ender3_relE_fwretract.gcode"];
    let (mut accepted, mut runs) = (0, 0);
    for (s, source) in sources.iter().enumerate() {
        let original = std::fs::read(repo(source)).unwrap();
        for k in 0..40 {
            let bytes = damage.apply(k, &original);
            let path = dir.path().join(format!("damaged_{s}_{k}.gcode"));
            std::fs::write(&path, &bytes).unwrap();
            // The cube's mesh is not this dome: its runs are refused on placement, after reading.
            accepted += usize::from(survives(&mesh, &path, "hilbert:order=3,size=6", &format!("{source} damage {k}")));
            conformal_fuzz_targets::gcode(&bytes);
            runs += 1;
        }
    }
    assert_eq!(runs, 80);
    // Much damage is harmless to a print (a flipped bit in a comment, a doubled travel): some
    // must get through, or the test only ever sees refusals.
    assert!(accepted >= 10, "only {accepted} damaged files were filtered");
}

/// libbgcode's binary G-code of a PrusaSlicer slice, damaged at random and in the three ways a
/// binary file's framing fails: cut short, a checksum that no longer holds, a size far beyond
/// the file's bytes.
#[test]
fn damaged_binary_gcode_is_refused_or_filtered_never_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = repo("tests/fixtures/lattice.stl");
    let original = std::fs::read(repo("tests/fixtures/lattice_prusa.bgcode")).unwrap();
    let mut damage = Damage(0x5eed_0003);
    for k in 0..30 {
        let bytes = damage.apply(k, &original);
        let path = dir.path().join(format!("damaged_{k}.bgcode"));
        std::fs::write(&path, &bytes).unwrap();
        survives(&mesh, &path, "hilbert:order=3,size=6", &format!("lattice_prusa.bgcode damage {k}"));
        conformal_fuzz_targets::bgcode(&bytes);
    }
    // The first G-code block (heatshrink-compressed), walked to from the file's framing.
    let word = |at: usize| u32::from_le_bytes(original[at..at + 4].try_into().unwrap()) as usize;
    let mut gcode_at = 10;
    while original[gcode_at] != 1 {
        let compressed = original[gcode_at + 2] != 0;
        let stored = if compressed { word(gcode_at + 8) } else { word(gcode_at + 4) };
        let params = if original[gcode_at] == 5 { 6 } else { 2 };
        gcode_at += if compressed { 12 } else { 8 } + params + stored + 4;
    }
    let mut crc_broken = original.clone();
    *crc_broken.last_mut().unwrap() ^= 0x20;
    let mut oversized = original.clone();
    oversized[gcode_at + 4..gcode_at + 8].copy_from_slice(&u32::MAX.to_le_bytes());
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("cut in its header", original[..7].to_vec(), "cut short"),
        ("cut in a G-code block", original[..original.len() - 100].to_vec(), "runs past the end of the file"),
        ("a flipped bit", crc_broken, "fails its CRC32 check"),
        ("a size of 4 GiB", oversized, "claims 4294967295 bytes"),
    ];
    for (what, bytes, message) in cases {
        let path = dir.path().join("part.bgcode");
        std::fs::write(&path, &bytes).unwrap();
        let run = conformal()
            .args(["--mesh", mesh.to_str().unwrap(), "--pattern", "spiral", "--in-place"])
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{what}: {stderr}");
        assert!(stderr.contains(message) && stderr.contains("part.bgcode"), "{what}: {stderr}");
        assert!(run.stdout.is_empty());
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "{what}: --in-place touched the file");
    }
}

#[test]
fn damaged_meshes_are_refused_or_used_never_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let gcode = dir.path().join("dome_small.gcode");
    std::fs::copy(repo("tests/fixtures/dome_small.gcode"), &gcode).unwrap();
    let mut damage = Damage(0x5eed_0002);
    let mut runs = 0;
    for source in ["tests/fixtures/dome_small.stl", "tests/fixtures/ridge.stl"] {
        let original = std::fs::read(repo(source)).unwrap();
        for k in 0..25 {
            let bytes = damage.apply(k, &original);
            let path = dir.path().join(format!("damaged_{runs}.stl"));
            std::fs::write(&path, &bytes).unwrap();
            survives(&path, &gcode, "hilbert:order=3,size=6", &format!("{source} damage {k}"));
            conformal_fuzz_targets::stl(&bytes);
            runs += 1;
        }
    }
    assert_eq!(runs, 50);
}

/// The same targets cargo-fuzz runs, over the committed corpus and every regression found.
#[path = "../fuzz/targets.rs"]
mod conformal_fuzz_targets;

#[test]
fn the_fuzz_corpus_and_regressions_run_clean() {
    type Target = fn(&[u8]);
    let targets: [(&str, Target); 8] = [
        ("bgcode", conformal_fuzz_targets::bgcode),
        ("threemf", conformal_fuzz_targets::threemf),
        ("gcode", conformal_fuzz_targets::gcode),
        ("stl", conformal_fuzz_targets::stl),
        ("pattern_spec", conformal_fuzz_targets::pattern_spec),
        ("pattern_files", conformal_fuzz_targets::pattern_files),
        ("filter", conformal_fuzz_targets::filter),
        ("printer", conformal_fuzz_targets::printer),
    ];
    let mut inputs = 0;
    for (name, target) in targets {
        for folder in ["corpus", "regressions"] {
            let Ok(entries) = std::fs::read_dir(repo(&format!("fuzz/{folder}/{name}"))) else { continue };
            for entry in entries {
                let path = entry.unwrap().path();
                target(&std::fs::read(&path).unwrap());
                inputs += 1;
            }
        }
    }
    assert!(inputs >= 30, "only {inputs} inputs");
}
