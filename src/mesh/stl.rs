//! STL reading, binary and ASCII.
//!
//! The format is decided here, not by `stl_io`: its guess reads ASCII files that start `solid\n`, in
//! capitals, or after a BOM as binary, and fails binary files whose header starts `solid `. The
//! test below is exact: a file is binary iff its length is 84 + 50 × the count in its header.
//! Binary facets are read straight from the bytes (`stl_io` needs `Seek`, is 2.5× slower, and
//! silently drops facets past a short count). ASCII solids go through `stl_io` one at a time,
//! because it reads only the first solid of a file.

use super::{Mesh, Triangle};
use glam::Vec3;
use std::io::Cursor;

/// Far past any mandrel (a 50M-facet binary STL is 2.5 GB) and still within this machine's memory.
pub const MAX_TRIANGLES: usize = 50_000_000;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StlError {
    #[error("the file is empty")]
    Empty,
    #[error(
        "not an STL file: it does not start with `solid`, and as binary STL its header promises \
         {promised} triangles ({expected} bytes) but the file has {actual} bytes{hint}"
    )]
    BadLength { promised: u64, expected: u64, actual: u64, hint: &'static str },
    #[error("it holds {0} triangles, more than the {MAX_TRIANGLES} this tool accepts")]
    TooLarge(u64),
    #[error("triangle {index} has a non-finite vertex {vertex:?}")]
    NonFinite { index: usize, vertex: [f32; 3] },
    #[error("ASCII solid {solid} (from line {line}): {message}")]
    Ascii { solid: usize, line: usize, message: String },
    #[error("ASCII STL: `solid` at line {0} has no `endsolid`")]
    Unterminated(usize),
    #[error("it holds no triangles{0}")]
    NoTriangles(String),
}

/// Reads an STL from its bytes, dropping (and counting) degenerate facets.
///
/// Binary or ASCII is told by the binary layout's exact length, not by a leading `solid`, which
/// binary headers often carry.
///
/// ```
/// let root = env!("CARGO_MANIFEST_DIR");
/// let mesh = conformal::mesh::read_stl(&std::fs::read(format!("{root}/examples/saddle.stl")).unwrap()).unwrap();
/// let bounds = mesh.bounds().unwrap();
/// assert_eq!((bounds.min.z, bounds.max.z), (0.0, 14.0));
/// let bad = conformal::mesh::read_stl(b"solid x\nfacet normal 0 0 1\n").unwrap_err();
/// assert!(bad.to_string().contains("endsolid"));
/// ```
pub fn read_stl(bytes: &[u8]) -> Result<Mesh, StlError> {
    if bytes.is_empty() {
        return Err(StlError::Empty);
    }
    let raw = if is_binary(bytes) {
        read_binary(bytes)?
    } else if starts_with_solid(bytes) {
        read_ascii(bytes)?
    } else {
        return Err(bad_length(bytes));
    };
    if let Some((index, vertex)) =
        raw.iter().enumerate().find_map(|(i, t)| t.0.iter().find(|v| !v.is_finite()).map(|v| (i, v)))
    {
        return Err(StlError::NonFinite { index, vertex: vertex.to_array() });
    }
    // Dropped in place rather than pushed into a second list grown as it filled.
    let mut triangles = raw;
    let read = triangles.len();
    triangles.retain(|t| !t.is_degenerate());
    let mesh = Mesh { degenerate_dropped: read - triangles.len(), triangles };
    if mesh.triangles.is_empty() {
        let why = match mesh.degenerate_dropped {
            0 => String::new(),
            n => format!(" (all {n} were degenerate)"),
        };
        return Err(StlError::NoTriangles(why));
    }
    Ok(mesh)
}

fn header_count(bytes: &[u8]) -> Option<u64> {
    let count = bytes.get(80..84)?;
    Some(u32::from_le_bytes(count.try_into().ok()?) as u64)
}

fn is_binary(bytes: &[u8]) -> bool {
    header_count(bytes).is_some_and(|n| bytes.len() as u64 == 84 + 50 * n)
}

fn bad_length(bytes: &[u8]) -> StlError {
    let promised = header_count(bytes).unwrap_or(0);
    let expected = 84 + 50 * promised;
    let actual = bytes.len() as u64;
    let hint = if actual < expected { " (truncated?)" } else { "" };
    StlError::BadLength { promised, expected, actual, hint }
}

fn starts_with_solid(bytes: &[u8]) -> bool {
    let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let start = text.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(text.len());
    text[start..].get(..5).is_some_and(|w| w.eq_ignore_ascii_case(b"solid"))
}

fn read_binary(bytes: &[u8]) -> Result<Vec<Triangle>, StlError> {
    let count = header_count(bytes).unwrap_or(0);
    if count as usize > MAX_TRIANGLES {
        return Err(StlError::TooLarge(count));
    }
    let f = |b: &[u8], at: usize| f32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let corner = |b: &[u8], at: usize| Vec3::new(f(b, at), f(b, at + 4), f(b, at + 8));
    Ok(bytes[84..]
        .chunks_exact(50)
        .map(|facet| Triangle([corner(facet, 12), corner(facet, 24), corner(facet, 36)]))
        .collect())
}

/// Splits the text into its solids and hands each to `stl_io`, which expects exactly one.
fn read_ascii(bytes: &[u8]) -> Result<Vec<Triangle>, StlError> {
    let mut triangles = Vec::new();
    let mut lines = bytes.split(|&b| b == b'\n').enumerate().peekable();
    let mut solid = 0;
    while let Some((start_index, first)) = lines.next() {
        let opening = first_word(first);
        if opening.is_empty() {
            continue;
        }
        let line = start_index + 1;
        if !opening.eq_ignore_ascii_case(b"solid") {
            let message = format!("expected `solid`, found {:?}", String::from_utf8_lossy(opening));
            return Err(StlError::Ascii { solid: solid + 1, line, message });
        }
        solid += 1;
        // stl_io wants the literal `solid ` opening and lowercase keywords.
        let mut body = b"solid conformal\n".to_vec();
        let mut closed = false;
        for (_, text) in lines.by_ref() {
            let word = first_word(text);
            let lowered = text.to_ascii_lowercase();
            body.extend_from_slice(&lowered);
            body.push(b'\n');
            if word.eq_ignore_ascii_case(b"endsolid") {
                closed = true;
                break;
            }
        }
        if !closed {
            return Err(StlError::Unterminated(line));
        }
        let mut reader = Cursor::new(body);
        let facets = stl_io::create_stl_reader(&mut reader).map_err(|e| StlError::Ascii {
            solid,
            line,
            message: e.to_string(),
        })?;
        for facet in facets {
            let facet = facet.map_err(|e| StlError::Ascii { solid, line, message: e.to_string() })?;
            let [a, b, c] = facet.vertices.map(|v| Vec3::from_array(v.0));
            triangles.push(Triangle([a, b, c]));
            if triangles.len() > MAX_TRIANGLES {
                return Err(StlError::TooLarge(triangles.len() as u64));
            }
        }
    }
    Ok(triangles)
}

fn first_word(line: &[u8]) -> &[u8] {
    let line = line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line);
    let start = line.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(line.len());
    let rest = &line[start..];
    let end = rest.iter().position(|b| b.is_ascii_whitespace()).unwrap_or(rest.len());
    &rest[..end]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facet(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> String {
        let v = |p: [f32; 3]| format!("      vertex {} {} {}\n", p[0], p[1], p[2]);
        format!("  facet normal 0 0 1\n    outer loop\n{}{}{}    endloop\n  endfacet\n", v(a), v(b), v(c))
    }

    fn binary(triangles: &[[[f32; 3]; 3]], header: &[u8]) -> Vec<u8> {
        let mut out = header.to_vec();
        out.resize(80, b' ');
        out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
        for t in triangles {
            out.extend_from_slice(&[0u8; 12]);
            for v in t {
                for c in v {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    const T: [[f32; 3]; 3] = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]];

    #[test]
    fn binary_whose_header_starts_with_solid_is_binary() {
        let mesh = read_stl(&binary(&[T, T], b"solid part\n")).unwrap();
        assert_eq!(mesh.triangles.len(), 2);
    }

    #[test]
    fn every_ascii_solid_is_read_whatever_its_opening() {
        let text = format!(
            "\u{feff}  SOLID\n{}ENDSOLID\nsolid second\n{}{}endsolid second\n",
            facet(T[0], T[1], T[2]),
            facet(T[0], T[1], T[2]),
            facet([5., 5., 5.], [6., 5., 5.], [5., 6., 5.])
        );
        let mesh = read_stl(text.as_bytes()).unwrap();
        assert_eq!(mesh.triangles.len(), 3);
        assert_eq!(mesh.triangles[2].0[0], Vec3::splat(5.0));
    }

    #[test]
    fn degenerate_facets_are_dropped_and_counted() {
        let flat = [[0., 0., 0.], [1., 1., 1.], [2., 2., 2.]];
        let mesh = read_stl(&binary(&[T, flat, T], b"")).unwrap();
        assert_eq!((mesh.triangles.len(), mesh.degenerate_dropped), (2, 1));
    }

    #[test]
    fn refusals_name_what_is_wrong() {
        assert_eq!(read_stl(b""), Err(StlError::Empty));
        let mut truncated = binary(&[T, T], b"");
        truncated.truncate(120);
        let err = read_stl(&truncated).unwrap_err().to_string();
        assert!(err.contains("promises 2 triangles") && err.contains("truncated"), "{err}");
        let nan = [[0., 0., 0.], [f32::NAN, 0., 0.], [0., 1., 0.]];
        let err = read_stl(&binary(&[T, nan], b"")).unwrap_err();
        assert!(matches!(err, StlError::NonFinite { index: 1, .. }), "{err}");
        let text = format!("solid a\n{}", facet(T[0], T[1], T[2]));
        assert_eq!(read_stl(text.as_bytes()), Err(StlError::Unterminated(1)));
        let broken = "solid a\n  facet normal 0 0 1\n    outer loop\n      vertex 1 2\nendsolid\n";
        assert!(matches!(read_stl(broken.as_bytes()), Err(StlError::Ascii { solid: 1, line: 1, .. })));
        let flat = [[0., 0., 0.], [1., 1., 1.], [2., 2., 2.]];
        assert_eq!(read_stl(&binary(&[flat], b"")), Err(StlError::NoTriangles(" (all 1 were degenerate)".into())));
    }
}
