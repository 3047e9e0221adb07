//! Writing results without ever leaving a half-written file: a named path is written to a
//! temporary file beside it and renamed over it; stdout gets the bytes only once they all exist.

use conformal::Error;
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
    let io = |source| Error::Io { path: path.display().to_string(), source };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let temp = tempfile::Builder::new().prefix(".conformal-").tempfile_in(dir).map_err(io)?;
    let mut out = BufWriter::with_capacity(1 << 16, temp);
    write(&mut out).and_then(|()| out.flush()).map_err(io)?;
    let temp = out.into_inner().map_err(|e| io(e.into_error()))?;
    // Keep an existing file's permissions; a new one gets the usual 0644, not the temp file's 0600.
    let permissions = match std::fs::metadata(path) {
        Ok(meta) => meta.permissions(),
        Err(_) => new_file_permissions(),
    };
    temp.as_file().set_permissions(permissions).map_err(io)?;
    temp.as_file().sync_all().map_err(io)?;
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
