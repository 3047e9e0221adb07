//! Writing results without ever leaving a half-written file: a named path is written to a
//! temporary file beside it and renamed over it; stdout gets the bytes only once they all exist.

use crate::Error;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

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
    // A device or a pipe (`/dev/null`, `/dev/stdout`, a FIFO) is written to, not replaced: a
    // file renamed over /dev/null would take its place for every program on the machine.
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        let io = |source| Error::Io { path: path.display().to_string(), source };
        let mut out = BufWriter::with_capacity(1 << 16, File::options().write(true).open(path).map_err(io)?);
        return write(&mut out).and_then(|()| out.flush()).map_err(io);
    }
    let mut pending = PendingFile::create(path)?;
    let written = {
        let mut out = BufWriter::with_capacity(1 << 16, pending.file());
        write(&mut out).and_then(|()| out.flush())
    };
    written.map_err(|source| pending.error(source))?;
    pending.persist()
}

/// A file being written: a temporary file beside its path, renamed over it once whole. Dropped
/// before that, it is deleted, and the path keeps what it had.
pub struct PendingFile {
    temp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl PendingFile {
    pub fn create(path: &Path) -> Result<Self, Error> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        // Told in the system's words, about the folder when it is not there. Tempfile's words end
        // with the name of the temporary file (`… at path "dir/.conformal-8zSTFy"`), which the
        // user never gave, and its error keeps the system's only inside that text.
        let temp = tempfile::Builder::new().prefix(".conformal-").tempfile_in(dir).map_err(|source| {
            let without_name = |e: io::Error| match e.to_string().rsplit_once(" at path ") {
                Some((system, _)) => io::Error::new(e.kind(), system.to_string()),
                None => e,
            };
            let source = std::fs::metadata(dir).err().unwrap_or_else(|| without_name(source));
            Error::Io { path: path.display().to_string(), source }
        })?;
        Ok(Self { temp, path: path.to_path_buf() })
    }

    /// Whether the rename at the end will replace a file that is there now.
    pub fn replaces_a_file(&self) -> bool {
        self.path.is_file()
    }

    pub fn file(&mut self) -> &mut File {
        self.temp.as_file_mut()
    }

    pub fn error(&self, source: io::Error) -> Error {
        Error::Io { path: self.path.display().to_string(), source }
    }

    pub fn persist(self) -> Result<(), Error> {
        // Keep an existing file's permissions; a new one gets the usual 0644, not the temp file's 0600.
        let permissions = match std::fs::metadata(&self.path) {
            Ok(meta) => meta.permissions(),
            Err(_) => new_file_permissions(),
        };
        self.temp.as_file().set_permissions(permissions).map_err(|e| self.error(e))?;
        // No fsync: the rename is atomic for every other process, a killed run leaves the old file,
        // and waiting for the disk would double the time of a run on a big file (as `cp` does not).
        let path = self.path.clone();
        self.temp.persist(&path).map_err(|e| Error::Io { path: path.display().to_string(), source: e.error })?;
        Ok(())
    }
}

#[cfg(unix)]
fn new_file_permissions() -> std::fs::Permissions {
    std::os::unix::fs::PermissionsExt::from_mode(0o644)
}

#[cfg(not(unix))]
fn new_file_permissions() -> std::fs::Permissions {
    std::fs::metadata(".").map(|m| m.permissions()).unwrap_or_else(|_| unreachable!())
}
