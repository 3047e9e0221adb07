//! An SVG's drawn geometry as paths, in millimetres on the bed.
//!
//! usvg resolves what makes SVG hard (transforms, `use`, CSS, units, the viewBox) and turns every
//! shape into a path; kurbo flattens its curves to a tolerance. Before usvg sees the file,
//! roxmltree finds what usvg would pass over in silence (text, images, path data with errors), so
//! the user hears about it with the element and its line instead of printing less than they drew.
//! usvg holds coordinates as f32: about 0.02 µm at 300 mm, far below any nozzle.

use super::PatternError;
use glam::DVec3;
use kurbo::{BezPath, PathEl, Point};

/// CSS pixels per inch, which usvg converts `mm`, `in` and unitless lengths through.
const DPI: f64 = 96.0;
const MM_PER_PX: f64 = 25.4 / DPI;

pub fn read(path: &str, bytes: &[u8], tolerance_mm: f64) -> Result<Vec<Vec<DVec3>>, PatternError> {
    let problem = |line: Option<usize>, problem: String| PatternError::File { path: path.to_string(), line, problem };
    let text = std::str::from_utf8(bytes).map_err(|e| problem(None, format!("is not UTF-8 text ({e})")))?;
    check_elements(text).map_err(|(line, what)| problem(line, what))?;
    let options = usvg::Options { dpi: DPI as f32, ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(text, &options).map_err(|e| problem(None, format!("is not a usable SVG: {e}")))?;
    let height_mm = tree.size().height() as f64 * MM_PER_PX;
    let mut paths = Vec::new();
    collect(tree.root(), height_mm, tolerance_mm, &mut paths);
    if paths.is_empty() {
        return Err(problem(
            None,
            "draws nothing: it has no visible path, line, polyline, polygon, rect, circle or ellipse".into(),
        ));
    }
    Ok(paths)
}

/// Refuses what would otherwise be dropped unseen: (line, problem).
fn check_elements(text: &str) -> Result<(), (Option<usize>, String)> {
    let options = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|e| {
        let pos = e.pos();
        (Some(pos.row as usize), format!("is not well-formed XML: {e}"))
    })?;
    for node in doc.descendants().filter(|n| n.is_element()) {
        let line = doc.text_pos_at(node.range().start).row as usize;
        let name = node.tag_name().name();
        let id = node.attribute("id").map(|id| format!(" id=\"{id}\"")).unwrap_or_default();
        match name {
            "text" => {
                return Err((
                    Some(line),
                    format!(
                        "element <text{id}> is text, which is not drawn; convert it to paths (Inkscape: Path ▸ Object to Path)"
                    ),
                ));
            }
            "image" => {
                return Err((
                    Some(line),
                    format!("element <image{id}> is a bitmap, which has no paths to print; remove or trace it"),
                ));
            }
            "path" => {
                let d = node.attribute("d").unwrap_or_default();
                if let Some(Err(e)) = svgtypes::PathParser::from(d).find(Result::is_err) {
                    return Err((Some(line), format!("element <path{id}> has bad path data: {e}")));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

fn collect(group: &usvg::Group, height_mm: f64, tolerance_mm: f64, out: &mut Vec<Vec<DVec3>>) {
    for node in group.children() {
        match node {
            usvg::Node::Group(g) => collect(g, height_mm, tolerance_mm, out),
            usvg::Node::Path(p) if p.is_visible() => {
                let t = p.abs_transform();
                // Page millimetres with y up from the bottom edge.
                let to_mm = |pt: usvg::tiny_skia_path::Point| {
                    let (x, y) = (pt.x as f64, pt.y as f64);
                    let px = (
                        t.sx as f64 * x + t.kx as f64 * y + t.tx as f64,
                        t.ky as f64 * x + t.sy as f64 * y + t.ty as f64,
                    );
                    Point::new(px.0 * MM_PER_PX, height_mm - px.1 * MM_PER_PX)
                };
                let mut bez = BezPath::new();
                for segment in p.data().segments() {
                    use usvg::tiny_skia_path::PathSegment as S;
                    match segment {
                        S::MoveTo(a) => bez.move_to(to_mm(a)),
                        S::LineTo(a) => bez.line_to(to_mm(a)),
                        S::QuadTo(a, b) => bez.quad_to(to_mm(a), to_mm(b)),
                        S::CubicTo(a, b, c) => bez.curve_to(to_mm(a), to_mm(b), to_mm(c)),
                        S::Close => bez.close_path(),
                    }
                }
                flatten(&bez, tolerance_mm, out);
            }
            _ => {}
        }
    }
}

fn flatten(bez: &BezPath, tolerance_mm: f64, out: &mut Vec<Vec<DVec3>>) {
    let mut current: Vec<DVec3> = Vec::new();
    let mut start = DVec3::ZERO;
    let point = |p: Point| DVec3::new(p.x, p.y, 0.0);
    let mut finish = |current: &mut Vec<DVec3>| {
        let done = std::mem::take(current);
        if done.len() >= 2 {
            out.push(done);
        }
    };
    kurbo::flatten(bez.iter(), tolerance_mm, |el| match el {
        PathEl::MoveTo(p) => {
            finish(&mut current);
            start = point(p);
            current.push(start);
        }
        PathEl::LineTo(p) => {
            if current.last() != Some(&point(p)) {
                current.push(point(p));
            }
        }
        PathEl::ClosePath => {
            if current.last() != Some(&start) {
                current.push(start);
            }
        }
        PathEl::QuadTo(..) | PathEl::CurveTo(..) => unreachable!("kurbo::flatten yields only lines"),
    });
    finish(&mut current);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn millimetres_through_the_viewbox_with_y_up_from_the_bottom() {
        let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" viewBox="0 0 200 100">
            <g transform="translate(10,0)"><line x1="0" y1="0" x2="20" y2="100" stroke="black"/></g>
            <rect x="100" y="40" width="20" height="20" fill="red"/></svg>"#;
        let paths = read("d.svg", svg, 0.01).unwrap();
        let close = |a: DVec3, b: [f64; 2]| (a.truncate() - glam::DVec2::from(b)).length() < 1e-4;
        assert_eq!(paths.len(), 2);
        assert!(close(paths[0][0], [5.0, 50.0]) && close(paths[0][1], [15.0, 0.0]), "{:?}", paths[0]);
        let rect = &paths[1];
        assert_eq!(rect.len(), 5, "closed: {rect:?}");
        assert!(close(rect[0], [50.0, 30.0]) && close(rect[2], [60.0, 20.0]), "{rect:?}");
    }

    #[test]
    fn circles_are_flattened_within_the_tolerance() {
        let svg = br#"<svg xmlns="http://www.w3.org/2000/svg" width="40mm" height="40mm" viewBox="0 0 40 40">
            <circle cx="20" cy="20" r="10" fill="none" stroke="black"/></svg>"#;
        let mut counts = Vec::new();
        for tolerance in [0.1, 0.001] {
            let ring = &read("c.svg", svg, tolerance).unwrap()[0];
            counts.push(ring.len());
            for w in ring.windows(2) {
                let mid = (w[0] + w[1]) * 0.5 - DVec3::new(20.0, 20.0, 0.0);
                // usvg draws a circle as four cubics, within 2.7e-4 of the radius of it.
                let bezier_error = 2.8e-4 * 10.0;
                assert!(10.0 - mid.length() <= tolerance + bezier_error, "sagitta over {tolerance}");
                assert!(((w[0] - DVec3::new(20.0, 20.0, 0.0)).length() - 10.0).abs() < bezier_error);
            }
        }
        assert!(counts[1] > 5 * counts[0], "a finer tolerance makes more chords: {counts:?}");
    }

    #[test]
    fn what_would_be_lost_is_refused_by_element_and_line() {
        let cases: [(&[u8], &str); 4] = [
            (
                b"<svg xmlns=\"http://www.w3.org/2000/svg\">\n<text id=\"t1\">Hi</text></svg>",
                "s.svg:2: element <text id=\"t1\">",
            ),
            (
                b"<svg xmlns=\"http://www.w3.org/2000/svg\">\n\n<path id=\"p\" d=\"M 0 0 L 1 x\"/></svg>",
                "s.svg:3: element <path id=\"p\"> has bad path data",
            ),
            (b"<svg xmlns=\"http://www.w3.org/2000/svg\">\n<g>\n</svg>", "s.svg:3: is not well-formed XML"),
            (b"<svg xmlns=\"http://www.w3.org/2000/svg\"><g/></svg>", "s.svg: draws nothing"),
        ];
        for (svg, expected) in cases {
            let err = read("s.svg", svg, 0.01).unwrap_err().to_string();
            assert!(err.starts_with(expected), "{err}");
        }
    }
}
