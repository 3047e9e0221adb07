//! Writing a file-to-file job's output while the job is still being worked out.
//!
//! Almost all of a combined file is the mandrel's layers, unchanged, at the same offset as in the
//! input whenever the header's rewritten values keep their lengths (a layer count of 151 for 150,
//! a time of 6,733 s for 6,666). So while the G-code is read and the pattern projected, a second
//! thread has the kernel copy the bytes from the first layer marker to the last into the
//! temporary output at their own offset, as `cp` would. The write then fills in the rest around
//! them, or, when the offsets turned out different, writes that part over: the file is the same
//! either way, and only the time differs.

use crate::gcode::assemble::{Combined, Piece};
use crate::gcode::mandrel::{first_layer_marker, last_layer_marker};
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// Copied a slice at a time, so that a job that fails early stops the copy soon.
const SLICE: u64 = 16 << 20;

/// Copies the input's layers, first marker to last, into `out` at their own offsets, unless
/// `stop` is raised first, starting their writeback when `out` will be renamed over a file (see
/// [`start_writeback`]). Returns the input range now in place, if any.
pub fn copy_layers(input: &Path, mut out: File, replaces: bool, stop: &AtomicBool) -> Option<Range<usize>> {
    let bytes = super::inputs::map_or_read(Some(input)).ok()?;
    let layers = first_layer_marker(&bytes)?..last_layer_marker(&bytes);
    if layers.is_empty() {
        return None;
    }
    let mut source = File::open(input).ok()?;
    let mut at = layers.start as u64;
    while at < layers.end as u64 {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        let want = SLICE.min(layers.end as u64 - at);
        if copy_range(&mut source, &mut out, at, at, want).ok()? != want {
            return None;
        }
        if replaces {
            start_writeback(&out, at, want);
        }
        at += want;
    }
    Some(layers)
}

/// Writes the combined file into `out`, mandrel bytes by the kernel from `source`, leaving in
/// place the input range `ahead` that [`copy_layers`] wrote, where it sits at the right offset.
pub fn write_combined(
    out: &mut File,
    source: &mut File,
    combined: &Combined,
    len: usize,
    ahead: Option<Range<usize>>,
) -> io::Result<()> {
    let mut at = 0u64;
    for piece in combined.pieces(len) {
        match piece {
            Piece::Mandrel(range) => {
                let in_place =
                    ahead.clone().filter(|a| at == range.start as u64 && a.start >= range.start && a.end <= range.end);
                let parts = match in_place {
                    Some(a) => [range.start..a.start, a.end..range.end],
                    None => [range.clone(), range.end..range.end],
                };
                for part in parts {
                    let want = part.len() as u64;
                    let to = at + (part.start - range.start) as u64;
                    if copy_range(source, out, part.start as u64, to, want)? != want {
                        return Err(io::Error::other("the G-code changed while it was read"));
                    }
                }
                at += range.len() as u64;
            }
            Piece::New(bytes) => {
                out.seek(SeekFrom::Start(at))?;
                out.write_all(bytes)?;
                at += bytes.len() as u64;
            }
        }
    }
    // Bytes copied ahead past the real end, when the offsets did not hold, are cut off.
    out.set_len(at)
}

/// `len` bytes from offset `from` of `source` to offset `to` of `out`, by `copy_file_range` on
/// Linux (std's `io::copy` between files); how many were copied.
fn copy_range(source: &mut File, out: &mut File, from: u64, to: u64, len: u64) -> io::Result<u64> {
    source.seek(SeekFrom::Start(from))?;
    out.seek(SeekFrom::Start(to))?;
    io::copy(&mut Read::take(source, len), out)
}

/// Starts writing the copied pages to disk now, from this thread, rather than when the rename
/// replaces the old file: there ext4 starts the writeback of a file renamed over another (its
/// `auto_da_alloc`), and allocating the blocks of 100 MB there took 0.06 s of the main thread.
/// A new file is left to the kernel's flusher, as `cp` leaves it: started here, its writeback
/// cost the run 3–10 ms of a core.
#[cfg(target_os = "linux")]
fn start_writeback(out: &File, offset: u64, len: u64) {
    use std::os::fd::AsRawFd;
    // SAFETY: a plain system call on an open descriptor, with no memory passed; it only asks the
    // kernel to start writing, and a failure changes nothing but the timing.
    unsafe {
        libc::sync_file_range(out.as_raw_fd(), offset as i64, len as i64, libc::SYNC_FILE_RANGE_WRITE);
    }
}

#[cfg(not(target_os = "linux"))]
fn start_writeback(_: &File, _: u64, _: u64) {}
