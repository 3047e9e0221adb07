//! Reading the job's inputs, each error naming the file.

use conformal::Error;
use conformal::mesh::{Mesh, read_stl};
use conformal::pattern::Pattern;
use std::io::Read;
use std::path::Path;

pub fn display(path: Option<&Path>) -> String {
    match path {
        Some(p) if p != Path::new("-") => p.display().to_string(),
        _ => "<stdin>".to_string(),
    }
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

pub fn read_mesh(path: &Path) -> Result<Mesh, Error> {
    let bytes = read_bytes(Some(path))?;
    read_stl(&bytes).map_err(|source| Error::Mesh { path: path.display().to_string(), source })
}

pub fn parse_patterns(specs: &[String]) -> Result<Vec<Pattern>, Error> {
    specs
        .iter()
        .map(|spec| Pattern::parse(spec).map_err(|source| Error::Pattern { spec: spec.clone(), source }))
        .collect()
}
