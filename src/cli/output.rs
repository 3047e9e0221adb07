//! Writing results without ever leaving a half-written file: a named path is written to a
//! temporary file beside it and renamed over it; stdout gets the bytes only once they all exist.

use crate::Error;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Writes to `path` atomically, or to stdout when there is none. A closed pipe (`| head`) ends
/// the output quietly.
pub fn write_output(path: Option<&Path>, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<(), Error> {
    match path {
        Some(path) if path != Path::new("-") => write_file(path, write),
        _ => {
            let mut out = BufWriter::with_capacity(1 << 16, io::stdout().lock());
            match write(&mut out).and_then(|()| out.flush()) {
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
                other => other.map_err(|source| Error::Io { path: "<stdout>".into(), source }),
            }
        }
    }
}

fn write_file(path: &Path, write: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<(), Error> {
    write_file_with(path, |file| {
        let mut out = BufWriter::with_capacity(1 << 16, file);
        write(&mut out).and_then(|()| out.flush())
    })
}

/// Writes the file `path` atomically through `write`, which gets the temporary file itself (so it
/// can have the kernel copy into it).
pub fn write_file_with(path: &Path, write: impl FnOnce(&mut File) -> io::Result<()>) -> Result<(), Error> {
    let io = |source| Error::Io { path: path.display().to_string(), source };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut temp = tempfile::Builder::new().prefix(".conformal-").tempfile_in(dir).map_err(io)?;
    write(temp.as_file_mut()).map_err(io)?;
    // Keep an existing file's permissions; a new one gets the usual 0644, not the temp file's 0600.
    let permissions = match std::fs::metadata(path) {
        Ok(meta) => meta.permissions(),
        Err(_) => new_file_permissions(),
    };
    temp.as_file().set_permissions(permissions).map_err(io)?;
    // No fsync: the rename is atomic for every other process, a killed run leaves the old file,
    // and waiting for the disk would double the time of a run on a big file (as `cp` does not).
    temp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

#[cfg(unix)]
fn new_file_permissions() -> std::fs::Permissions {
    std::os::unix::fs::PermissionsExt::from_mode(0o644)
}

#[cfg(not(unix))]
fn new_file_permissions() -> std::fs::Permissions {
    std::fs::metadata(".").map(|m| m.permissions()).unwrap_or_else(|_| unreachable!())
}
