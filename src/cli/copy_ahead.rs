//! Writing a file-to-file job's output while the job is still being worked out.
//!
//! Almost all of a combined file is the mandrel's layers, unchanged, at the same offset as in the
//! input whenever the header's rewritten values keep their lengths (a layer count of 151 for 150,
//! a time of 6,733 s for 6,666). So as the G-code reader finishes each stretch of the file, on
//! whichever core read it, that stretch's part of the layers (first layer marker to last) is
//! written into the temporary output at its own offset, from the bytes just read: they are
//! mapped already and still in the caches, and writing them costs less than having the kernel
//! copy the file, as `cp` copies with `copy_file_range`. The
//! write then fills in the rest around them, or, when the offsets turned out different, writes
//! that part over: the file is the same either way, and only the time differs.

use crate::gcode::assemble::{Combined, Piece};
use crate::gcode::mandrel::{first_layer_marker, last_layer_marker};
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock, PoisonError};

/// The input's layers, written into `out` at their own offsets as the reader hands them on.
///
/// One core writes at a time. A core that hands on a stretch while the other is writing leaves
/// it to that one and goes back to reading: two `pwrite`s into one file wait on its lock in the
/// kernel, spinning, and that spinning was 5.6% of the whole filter's time on two cores (100 MB).
pub struct LayersAhead<'o> {
    out: &'o File,
    /// When the rename at the end will replace a file: see [`start_writeback`].
    replaces: bool,
    layers: OnceLock<Range<usize>>,
    /// Stretches handed on and not yet written.
    waiting: Mutex<Vec<Range<usize>>>,
    /// A core is writing, and will write what is waiting before it stops.
    writing: AtomicBool,
    written: AtomicUsize,
    failed: AtomicBool,
}

impl<'o> LayersAhead<'o> {
    pub fn new(out: &'o File, replaces: bool) -> Self {
        LayersAhead {
            out,
            replaces,
            layers: OnceLock::new(),
            waiting: Mutex::new(Vec::new()),
            writing: AtomicBool::new(false),
            written: AtomicUsize::new(0),
            failed: AtomicBool::new(false),
        }
    }

    /// Writes the layers' bytes among `file[range]`, a stretch just read, or leaves them to the
    /// core that is writing. Every stretch handed on is written before the last `pass` returns.
    pub fn pass(&self, file: &[u8], range: Range<usize>) {
        let layers = self.layers.get_or_init(|| {
            reserve(self.out, file.len());
            first_layer_marker(file).map_or(0..0, |first| first..last_layer_marker(file))
        });
        let part = range.start.max(layers.start)..range.end.min(layers.end);
        if part.is_empty() {
            return;
        }
        let waiting = || self.waiting.lock().unwrap_or_else(PoisonError::into_inner);
        waiting().push(part);
        // A stretch left just as the writer found nothing more to write is taken up here, by
        // whichever core then finds no one writing.
        while !waiting().is_empty() && !self.writing.swap(true, Ordering::Acquire) {
            while let Some(part) = waiting().pop() {
                self.write(&file[part.clone()], part.start);
            }
            self.writing.store(false, Ordering::Release);
        }
    }

    fn write(&self, bytes: &[u8], offset: usize) {
        if self.failed.load(Ordering::Relaxed) {
            return;
        }
        match write_at(self.out, bytes, offset as u64) {
            Ok(()) => {
                self.written.fetch_add(bytes.len(), Ordering::Relaxed);
                if self.replaces {
                    start_writeback(self.out, offset as u64, bytes.len() as u64);
                }
            }
            // The write at the end then writes every byte itself.
            Err(_) => self.failed.store(true, Ordering::Relaxed),
        }
    }

    /// The input range now in place, if every byte of the layers was written.
    pub fn in_place(self) -> Option<Range<usize>> {
        let layers = self.layers.into_inner().filter(|l| !l.is_empty())?;
        (!self.failed.into_inner() && self.written.into_inner() == layers.len()).then_some(layers)
    }
}

/// Written this much at a time: a piece's whole stretch in one `pwrite` stalled now and then
/// inside the kernel, and much less at a time was slower.
const WRITE_BYTES: usize = 1 << 20;

#[cfg(unix)]
fn write_at(out: &File, bytes: &[u8], offset: u64) -> io::Result<()> {
    let mut at = offset;
    for part in bytes.chunks(WRITE_BYTES) {
        std::os::unix::fs::FileExt::write_all_at(out, part, at)?;
        at += part.len() as u64;
    }
    Ok(())
}

#[cfg(not(unix))]
fn write_at(_: &File, _: &[u8], _: u64) -> io::Result<()> {
    Err(io::Error::other("written at the end"))
}

/// Writes the combined file into `out`, mandrel bytes by the kernel from `source`, leaving in
/// place the input range `ahead` that [`LayersAhead`] wrote, where it sits at the right offset.
pub fn write_combined(
    out: &mut File,
    source: &mut File,
    file: &[u8],
    combined: &Combined,
    ahead: Option<Range<usize>>,
) -> io::Result<()> {
    // Short stretches of the mandrel (between many small rewrites, such as a print's M73 lines)
    // are written from its mapped bytes through one buffer; only long ones are worth the kernel's
    // copy, whose seeks and calls a stretch cost seconds over a few hundred thousand of them.
    const FROM_MEMORY: usize = 1 << 16;
    let mut out = io::BufWriter::with_capacity(1 << 16, out);
    // Where the writer stands; nowhere known at first.
    let mut position = u64::MAX;
    let put = |out: &mut io::BufWriter<&mut File>, position: &mut u64, to: u64, bytes: &[u8]| {
        if *position != to {
            out.seek(SeekFrom::Start(to))?;
        }
        out.write_all(bytes)?;
        *position = to + bytes.len() as u64;
        io::Result::Ok(())
    };
    let mut at = 0u64;
    for piece in combined.pieces(file.len()) {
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
                    if part.len() <= FROM_MEMORY {
                        put(&mut out, &mut position, to, &file[part])?;
                        continue;
                    }
                    out.flush()?;
                    if copy_range(source, out.get_mut(), part.start as u64, to, want)? != want {
                        return Err(io::Error::other("the G-code changed while it was read"));
                    }
                    position = to + want;
                }
                at += range.len() as u64;
            }
            Piece::New(bytes) => {
                put(&mut out, &mut position, at, bytes)?;
                at += bytes.len() as u64;
            }
        }
    }
    // Bytes copied ahead past the real end, when the offsets did not hold, are cut off.
    let out = out.into_inner().map_err(io::IntoInnerError::into_error)?;
    out.set_len(at)
}

/// `len` bytes from offset `from` of `source` to offset `to` of `out`, by `copy_file_range` on
/// Linux (std's `io::copy` between files); how many were copied.
fn copy_range(source: &mut File, out: &mut File, from: u64, to: u64, len: u64) -> io::Result<u64> {
    source.seek(SeekFrom::Start(from))?;
    out.seek(SeekFrom::Start(to))?;
    io::copy(&mut Read::take(source, len), out)
}

/// Has the file system allocate the output's blocks, as many as the input has, before anything
/// is written: ext4 then writes into blocks it holds already, rather than reserving them page by
/// page and allocating them at writeback. A file system that cannot is simply written.
#[cfg(target_os = "linux")]
fn reserve(out: &File, len: usize) {
    use std::os::fd::AsRawFd;
    // SAFETY: a plain system call on an open descriptor, with no memory passed; the temporary
    // file's size becomes `len`, and the write at the end sets its real length.
    unsafe {
        libc::fallocate(out.as_raw_fd(), 0, 0, len as i64);
    }
}

#[cfg(not(target_os = "linux"))]
fn reserve(_: &File, _: usize) {}

/// Starts writing the pages just written to disk now, from the reader's thread, rather than when
/// the rename replaces the old file: there ext4 starts the writeback of a file renamed over
/// another (its `auto_da_alloc`), and allocating the blocks there held up the main thread. A new
/// file is left to the kernel's flusher, as `cp` leaves it: started here, its writeback cost the
/// run more than it saved.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Stretches handed on by two cores at once, many of them while the other core writes, are
    /// every one written, each at its own offset.
    #[test]
    fn every_stretch_handed_on_from_both_cores_is_written() {
        let mut file = b"; header\n".to_vec();
        for layer in 0..2000 {
            file.extend(format!(";LAYER:{layer}\nG1 X{layer}.5 Y1 E{layer}.25\n").as_bytes());
        }
        file.extend(b";LAYER:2000\nG1 X1 Y1\n; end\n");
        let mut out = tempfile::tempfile().unwrap();
        let ahead = LayersAhead::new(&out, false);
        let stretches: Vec<Range<usize>> = (0..file.len()).step_by(97).map(|a| a..(a + 97).min(file.len())).collect();
        let (even, odd): (Vec<_>, Vec<_>) = stretches.iter().cloned().enumerate().partition(|(i, _)| i % 2 == 0);
        std::thread::scope(|scope| {
            for half in [even, odd] {
                let (ahead, file) = (&ahead, &file);
                scope.spawn(move || half.into_iter().for_each(|(_, range)| ahead.pass(file, range)));
            }
        });
        let layers = first_layer_marker(&file).unwrap()..last_layer_marker(&file);
        assert_eq!(ahead.in_place(), Some(layers.clone()));
        let mut written = Vec::new();
        out.seek(SeekFrom::Start(0)).unwrap();
        out.read_to_end(&mut written).unwrap();
        assert_eq!(&written[layers.clone()], &file[layers]);
    }
}
