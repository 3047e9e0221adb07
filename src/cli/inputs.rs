//! Reading the job's inputs, each error naming the file.

use crate::Error;
use crate::gcode::binary::BinaryGcode;
use crate::mesh::{Mesh, read_3mf, read_stl};
use crate::pattern::Pattern;
use std::io::Read;
use std::path::Path;

pub fn display(path: Option<&Path>) -> String {
    match path {
        Some(p) if p != Path::new("-") => p.display().to_string(),
        _ => "<stdin>".to_string(),
    }
}

/// The G-code's bytes: a regular file is mapped rather than read (a 100 MB file is then in
/// memory without a copy), stdin is read.
pub enum Bytes {
    Mapped(memmap2::Mmap),
    Read(Vec<u8>),
}

impl std::ops::Deref for Bytes {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        match self {
            Bytes::Mapped(map) => map,
            Bytes::Read(bytes) => bytes,
        }
    }
}

/// Maps a regular file (unless it is empty, which cannot be mapped), else reads it.
///
/// A mapped file that another program truncates while conformal runs would fault; conformal
/// itself only ever replaces files by renaming, which leaves a mapping intact.
pub fn map_or_read(path: Option<&Path>) -> Result<Bytes, Error> {
    let name = display(path);
    let io = |source| Error::Io { path: name.clone(), source };
    if let Some(p) = path.filter(|p| *p != Path::new("-")) {
        let file = std::fs::File::open(p).map_err(io)?;
        let meta = file.metadata().map_err(io)?;
        if meta.is_file() && meta.len() > 0 {
            // SAFETY: the mapping is only read; see above for what a concurrent truncation does.
            return unsafe { memmap2::Mmap::map(&file) }.map(Bytes::Mapped).map_err(io);
        }
    }
    read_bytes(path).map(Bytes::Read)
}

/// A file's bytes, or stdin's for `-` or no path.
pub fn read_bytes(path: Option<&Path>) -> Result<Vec<u8>, Error> {
    let name = display(path);
    let io = |source| Error::Io { path: name.clone(), source };
    match path {
        Some(p) if p != Path::new("-") => std::fs::read(p).map_err(io),
        _ => {
            let mut bytes = Vec::new();
            std::io::stdin().lock().read_to_end(&mut bytes).map_err(io)?;
            Ok(bytes)
        }
    }
}

/// The mandrel's G-code as the job reads it: a text file's bytes, or a binary file's text, with
/// the file and its blocks kept for writing it back block by block.
pub struct Gcode {
    pub text: Bytes,
    pub binary: Option<(Bytes, BinaryGcode)>,
}

pub fn read_gcode(path: Option<&Path>) -> Result<Gcode, Error> {
    let file = map_or_read(path)?;
    if !BinaryGcode::is_binary(&file) {
        return Ok(Gcode { text: file, binary: None });
    }
    let read = BinaryGcode::read(&file).map_err(|e| Error::Gcode { path: display(path), source: e.into() })?;
    Ok(Gcode { text: Bytes::Read(read.text), binary: Some((file, read.blocks)) })
}

/// The mesh, and whether it is already in the bed's coordinates (a 3MF's build placed it).
pub struct MeshInput {
    pub mesh: Mesh,
    pub on_bed: bool,
}

/// An STL, or a 3MF (a zip archive), told by its first bytes; `object` picks one of a 3MF's.
pub fn read_mesh(path: &Path, object: Option<&str>) -> Result<MeshInput, Error> {
    let bytes = map_or_read(Some(path))?;
    let name = || path.display().to_string();
    if bytes.starts_with(b"PK\x03\x04") {
        let plate = read_3mf(&bytes, object).map_err(|source| Error::ThreeMf { path: name(), source })?;
        return Ok(MeshInput { mesh: plate.mesh, on_bed: true });
    }
    if let Some(object) = object {
        return Err(Error::Usage(format!("--object {object} picks an object of a 3MF; {} is an STL", name())));
    }
    let mesh = read_stl(&bytes).map_err(|source| Error::Mesh { path: name(), source })?;
    Ok(MeshInput { mesh, on_bed: false })
}

pub fn parse_patterns(specs: &[String]) -> Result<Vec<Pattern>, Error> {
    specs
        .iter()
        .map(|spec| Pattern::parse(spec).map_err(|source| Error::Pattern { spec: spec.clone(), source }))
        .collect()
}
