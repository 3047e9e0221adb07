//! A planar G-code as a pattern: each uninterrupted run of extruding moves is a path, so a flat
//! lattice sliced in any slicer can be draped. Travels, retractions and changes of height end a
//! path; skirt and brim, and anything before the first layer marker, are not the design.

use super::PatternError;
use crate::gcode::machine::{Action, MachineState};
use crate::gcode::scan;
use glam::DVec3;

/// Which printed height to take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Layer {
    /// The n-th distinct height that extrudes, from 1, lowest first.
    Nth(usize),
    All,
}

/// `;TYPE:` values of Cura, PrusaSlicer and OrcaSlicer that surround the design rather than form it.
const NOT_THE_DESIGN: &[&[u8]] =
    &[b"SKIRT", b"Skirt", b"Brim", b"Skirt/Brim", b"PRIME-TOWER", b"Wipe tower", b"Prime tower"];

pub fn read(path: &str, bytes: &[u8], layer: Layer) -> Result<Vec<Vec<DVec3>>, PatternError> {
    let problem = |line: Option<usize>, problem: String| PatternError::File { path: path.to_string(), line, problem };
    let has_markers = scan::lines(bytes).any(|l| is_layer_marker(l.text));
    let mut in_layers = !has_markers;
    let mut skipping = false;
    let mut state = MachineState::default();
    let mut paths: Vec<Vec<DVec3>> = Vec::new();
    let mut current: Vec<DVec3> = Vec::new();
    for (i, line) in scan::lines(bytes).enumerate() {
        if is_layer_marker(line.text) {
            in_layers = true;
        }
        if let Some(kind) = scan::meta(&line, b"TYPE:") {
            skipping = NOT_THE_DESIGN.contains(&kind.trim_ascii());
        }
        let action = state.execute(line.code());
        let extruding = match action {
            Action::Move(m) if m.lays_bead() && m.from.z == m.to.z => Some(m),
            _ => None,
        };
        match extruding.filter(|_| in_layers && !skipping) {
            Some(m) => {
                if current.last() != Some(&m.from) {
                    close(&mut paths, &mut current);
                    current.push(m.from);
                }
                current.extend(m.path().map_err(|e| problem(Some(i + 1), e))?);
            }
            // A travel, retraction, change of height or excluded move ends the path; comments
            // and settings do not.
            None if matches!(action, Action::Move(_) | Action::FirmwareRetract) => close(&mut paths, &mut current),
            None => {}
        }
    }
    close(&mut paths, &mut current);
    if paths.is_empty() {
        return Err(problem(None, "has no extruding moves in its layers".into()));
    }
    let mut heights: Vec<f64> = Vec::new();
    for p in &paths {
        if !heights.contains(&p[0].z) {
            heights.push(p[0].z);
        }
    }
    heights.sort_by(f64::total_cmp);
    match layer {
        Layer::All => Ok(paths),
        Layer::Nth(n) => {
            let z = *heights.get(n - 1).ok_or_else(|| {
                problem(None, format!("has {} printed heights, so it has no layer {n}", heights.len()))
            })?;
            Ok(paths.into_iter().filter(|p| p[0].z == z).collect())
        }
    }
}

fn is_layer_marker(text: &[u8]) -> bool {
    text.starts_with(b";LAYER:") || text.starts_with(b";LAYER_CHANGE")
}

fn close(paths: &mut Vec<Vec<DVec3>>, current: &mut Vec<DVec3>) {
    let done = std::mem::take(current);
    if done.len() >= 2 {
        paths.push(done);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &[u8] = b"G1 X0 Y0 E5 ; prime, before the layers\n;LAYER:0\n;TYPE:SKIRT\nG0 X1 Y1\nG1 X9 Y1 E1\n\
;TYPE:WALL-OUTER\nG0 F3000 X2 Y2 Z0.2\nG1 X3 Y2 E2\n; a comment\nG1 X3 Y3 E3\nG1 E1\nG1 X4 Y3\nG1 E3\nG1 X5 Y3 E4\n\
;LAYER:1\nG1 Z0.4\nG1 X6 Y3 E5\n";

    #[test]
    fn extrusions_between_travels_and_retractions_are_the_paths() {
        let paths = read("lattice.gcode", FILE, Layer::Nth(1)).unwrap();
        let p = |x, y| DVec3::new(x, y, 0.2);
        assert_eq!(paths, vec![vec![p(2.0, 2.0), p(3.0, 2.0), p(3.0, 3.0)], vec![p(4.0, 3.0), p(5.0, 3.0)]]);
        let all = read("lattice.gcode", FILE, Layer::All).unwrap();
        assert_eq!(all.len(), 3);
        assert_eq!(all[2], vec![DVec3::new(5.0, 3.0, 0.4), DVec3::new(6.0, 3.0, 0.4)]);
    }

    #[test]
    fn a_missing_layer_or_an_impossible_arc_is_refused() {
        let err = read("l.gcode", FILE, Layer::Nth(3)).unwrap_err().to_string();
        assert_eq!(err, "l.gcode: has 2 printed heights, so it has no layer 3");
        let err = read("l.gcode", b";LAYER:0\nG1 X0 Y0 Z0.2\nG2 X4 Y0 R1 E1\n", Layer::All).unwrap_err().to_string();
        assert!(err.starts_with("l.gcode:3: the arc's radius 1 cannot span"), "{err}");
    }

    #[test]
    fn arcs_are_flattened_on_their_circle_the_right_way_round() {
        // From (0,0) to (2,0) about (1,0): G2 (clockwise) passes over the top, G3 below; R=1 is
        // the same half circle; a full circle with I alone.
        let cases: [(&[u8], f64, f64); 4] = [
            (b"G2 X2 Y0 I1 J0 E1", 1.0, std::f64::consts::PI),
            (b"G3 X2 Y0 I1 J0 E1", -1.0, std::f64::consts::PI),
            (b"G2 X2 Y0 R1 E1", 1.0, std::f64::consts::PI),
            (b"G3 X0 Y0 I1 J0 E1", -1.0, std::f64::consts::TAU),
        ];
        for (line, side, sweep) in cases {
            let file = [b";LAYER:0\nG1 X0 Y0 Z0.2\n".as_slice(), line, b"\n"].concat();
            let path = &read("a.gcode", &file, Layer::All).unwrap()[0];
            let length: f64 = path.windows(2).map(|w| w[0].distance(w[1])).sum();
            assert!((length - sweep).abs() < 0.02, "{}: {length}", String::from_utf8_lossy(line));
            let mid = path[path.len() / 2];
            assert!(mid.y * side > 0.0 || sweep > 4.0, "{}: passes {mid}", String::from_utf8_lossy(line));
            for p in path {
                assert!((p.truncate().distance(glam::DVec2::new(1.0, 0.0)) - 1.0).abs() < 1e-9);
            }
        }
    }
}
