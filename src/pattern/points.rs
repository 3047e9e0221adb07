//! A points file: `x,y[,z]` per line (commas or whitespace), a blank line between paths, `#`
//! comments, and an optional first line of column names.

use super::PatternError;
use glam::DVec3;

pub fn read(path: &str, bytes: &[u8]) -> Result<Vec<Vec<DVec3>>, PatternError> {
    let mut paths: Vec<Vec<DVec3>> = Vec::new();
    let mut current: Vec<DVec3> = Vec::new();
    let mut seen_data = false;
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i + 1;
        let problem = |problem: String| PatternError::File { path: path.to_string(), line: Some(line_no), problem };
        let text = std::str::from_utf8(raw).map_err(|_| problem("is not UTF-8 text".into()))?;
        let text = text.trim_start_matches('\u{feff}').trim();
        if text.starts_with('#') {
            continue;
        }
        if text.is_empty() {
            if !current.is_empty() {
                paths.push(std::mem::take(&mut current));
            }
            continue;
        }
        let fields: Vec<&str> = text.split(|c: char| c == ',' || c.is_whitespace()).filter(|f| !f.is_empty()).collect();
        let numbers: Vec<Option<f64>> =
            fields.iter().map(|f| f.parse::<f64>().ok().filter(|v| v.is_finite())).collect();
        if !seen_data && numbers.iter().all(Option::is_none) {
            seen_data = true; // column names
            continue;
        }
        seen_data = true;
        if !(2..=3).contains(&fields.len()) {
            return Err(problem(format!("`{text}` has {} columns; a point is x,y or x,y,z", fields.len())));
        }
        if let Some(bad) = numbers.iter().position(Option::is_none) {
            return Err(problem(format!("`{}` (column {}) is not a finite number", fields[bad], bad + 1)));
        }
        let v: Vec<f64> = numbers.into_iter().flatten().collect();
        current.push(DVec3::new(v[0], v[1], v.get(2).copied().unwrap_or(0.0)));
    }
    if !current.is_empty() {
        paths.push(current);
    }
    if paths.iter().all(|p| p.len() < 2) {
        return Err(PatternError::File {
            path: path.to_string(),
            line: None,
            problem: "holds no path of two or more points".into(),
        });
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blank_lines_split_paths_and_comments_and_headers_are_skipped() {
        let text = b"# a square and a line\nx y z\n0 0\n1,0\n1 1 2\n\n\n5\t5\n6,6\r\n";
        let paths = read("p.txt", text).unwrap();
        assert_eq!(paths.len(), 2);
        assert_eq!(paths[0], vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 2.0)]);
        assert_eq!(paths[1], vec![DVec3::new(5.0, 5.0, 0.0), DVec3::new(6.0, 6.0, 0.0)]);
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let cases: [(&[u8], &str); 4] = [
            (b"0 0\n1 1\n2 x\n", "p.txt:3: `x` (column 2) is not a finite number"),
            (b"0 0\n1 1 1 1\n", "p.txt:2: `1 1 1 1` has 4 columns"),
            (b"0 0\n1 nan\n", "p.txt:2: `nan` (column 2)"),
            (b"# nothing\n0 0\n", "p.txt: holds no path"),
        ];
        for (text, expected) in cases {
            let err = read("p.txt", text).unwrap_err().to_string();
            assert!(err.starts_with(expected), "{err}");
        }
    }
}
