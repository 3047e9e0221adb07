//! The 2-D patterns that get draped over the mandrel, drawn in the projection frame's plane.
//!
//! A pattern is parsed from a spec (`NAME:key=value,...`) checked against the catalog, makes its
//! paths (built in, or read from the user's file), and is then placed over the mandrel's footprint.

pub mod catalog;
mod honeycomb;
mod lsystem;
mod placement;
mod planar_gcode;
mod points;
mod sine;
mod spec;
mod spiral;
mod svg;
mod trails;
mod zigzag;

pub use placement::{Footprint, Placement, Scale};
pub use spec::{PatternError, Spec};

use crate::mesh::Frame;
use glam::{DVec2, DVec3};
use honeycomb::Honeycomb;
use lsystem::LSystem;
use sine::Sine;
use spiral::Spiral;
use zigzag::Zigzag;

/// The most points a built-in pattern draws before subdivision: far beyond a print, within memory.
/// Each checks its count before drawing.
pub const MAX_POINTS: usize = 20_000_000;

/// A continuous run of the pattern: the nozzle extrudes from each point to the next.
pub type Path2 = Vec<DVec2>;

/// A parsed, validated pattern, ready to be placed.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    shape: Shape,
    placement: Placement,
    spec: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Shape {
    /// With the length of a step in mm, if it has one.
    LSystem(LSystem, Option<f64>),
    Honeycomb(Honeycomb),
    Sine(Sine),
    Zigzag(Zigzag),
    Spiral(Spiral),
    /// A file's paths in its own coordinates, read when the spec is parsed.
    Drawing(Vec<Vec<DVec3>>),
}

impl Pattern {
    /// A pattern from its spec, `name:key=value,…`, checked whole: an unknown name or key, or a
    /// value out of range, is refused with what is accepted.
    ///
    /// ```
    /// use conformal::mesh::Frame;
    /// use conformal::pattern::{Footprint, Pattern};
    /// use glam::{DVec2, DVec3};
    /// let hilbert = Pattern::parse("hilbert:order=2,size=9").unwrap();
    /// let over = Footprint { min: DVec2::new(-10.0, -10.0), max: DVec2::new(10.0, 10.0) };
    /// let paths = hilbert.paths(&over, &Frame::new(DVec3::NEG_Z).unwrap(), 0.0).unwrap();
    /// // One path of 4² points, 9 mm across, centred on the footprint.
    /// assert_eq!((paths.len(), paths[0].len()), (1, 16));
    /// let xs = paths[0].iter().map(|p| p.x);
    /// assert_eq!(xs.clone().fold(f64::MAX, f64::min) + xs.fold(f64::MIN, f64::max), 0.0);
    /// assert!(Pattern::parse("hilbert:order=99").unwrap_err().to_string().contains("order"));
    /// ```
    pub fn parse(text: &str) -> Result<Self, PatternError> {
        let mut spec = Spec::parse(text)?;
        let kind = catalog::kind(&spec.name)?;
        kind.complete(&mut spec)?;
        let shape = match kind.name {
            "hilbert" => Shape::LSystem(LSystem::hilbert(spec.whole("order", 1..=12)?.unwrap_or(4)), None),
            "lsystem" => Shape::LSystem(LSystem::from_spec(&spec)?, spec.positive("step", "mm")?),
            "hexagonal" => Shape::Honeycomb(Honeycomb::hexagonal(&spec)?),
            "reentrant" => Shape::Honeycomb(Honeycomb::reentrant(&spec)?),
            "sine" => Shape::Sine(Sine::from_spec(&spec)?),
            "zigzag" => Shape::Zigzag(Zigzag::from_spec(&spec)?),
            "spiral" => Shape::Spiral(Spiral::from_spec(&spec)?),
            _ => Shape::Drawing(read_drawing(&spec)?),
        };
        let placement = Placement::from_spec(&spec)?;
        Ok(Self { shape, placement, spec: text.to_string() })
    }

    /// The spec as the user wrote it, for reports and G-code comments.
    pub fn spec(&self) -> &str {
        &self.spec
    }

    /// The pattern's paths in plane coordinates, placed over `footprint` and turned a further
    /// `turn_deg` about their centre (a layer strategy's turn).
    ///
    /// A file's x,y are the plane's u,v, as seen looking along the rays; with `keep=true` its
    /// points are positions in space (z defaults to 0) and go where the rays through them go.
    pub fn paths(&self, footprint: &Footprint, frame: &Frame, turn_deg: f64) -> Result<Vec<Path2>, PatternError> {
        let area = || self.placement.area(footprint);
        let (raw, scale) = match &self.shape {
            Shape::LSystem(system, None) => (system.walk(), Scale::Unitless),
            Shape::LSystem(system, Some(step)) => {
                let mut paths = system.walk();
                paths.iter_mut().flatten().for_each(|p| *p *= *step);
                (paths, Scale::Millimetres)
            }
            Shape::Honeycomb(comb) => (comb.paths(area()?)?, Scale::Millimetres),
            Shape::Sine(sine) => (sine.paths(area()?)?, Scale::Millimetres),
            Shape::Zigzag(zigzag) => (zigzag.paths(area()?), Scale::Millimetres),
            Shape::Spiral(spiral) => (spiral.paths(area()?)?, Scale::Millimetres),
            Shape::Drawing(paths) => {
                let keep = self.placement.keeps_coordinates();
                let flat = |p: &DVec3| if keep { frame.to_plane(*p) } else { p.truncate() };
                (paths.iter().map(|path| path.iter().map(flat).collect()).collect(), Scale::Millimetres)
            }
        };
        self.placement.apply(raw, scale, footprint, turn_deg)
    }
}

fn read_drawing(spec: &Spec) -> Result<Vec<Vec<DVec3>>, PatternError> {
    let path =
        spec.get("file").ok_or_else(|| spec.invalid(format!("needs file=PATH: the {} file to read", spec.name)))?;
    let bytes = std::fs::read(path).map_err(|e| PatternError::File {
        path: path.to_string(),
        line: None,
        problem: e.to_string(),
    })?;
    match spec.name.as_str() {
        "points" => points::read(path, &bytes),
        "svg" => {
            let tolerance = spec.positive("tolerance", "mm")?.unwrap_or_default();
            if tolerance < 1e-4 {
                return Err(spec.bad_value("tolerance", "at least 0.0001 mm"));
            }
            svg::read(path, &bytes, tolerance)
        }
        _ => {
            let layer = match spec.get("layer") {
                Some("all") => planar_gcode::Layer::All,
                _ => planar_gcode::Layer::Nth(spec.whole("layer", 1..=100_000)?.unwrap_or(1) as usize),
            };
            planar_gcode::read(path, &bytes, layer)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_pattern_lists_the_known_ones() {
        let err = Pattern::parse("peano:order=2").unwrap_err().to_string();
        assert!(err.contains("peano") && err.contains("hilbert, hexagonal"), "{err}");
    }

    #[test]
    fn runaway_patterns_are_refused_before_they_are_drawn() {
        let foot = Footprint { min: DVec2::ZERO, max: DVec2::new(1e4, 1e4) };
        let frame = Frame::new(DVec3::NEG_Z).unwrap();
        for spec in ["sine:wavelength=0.001", "spiral:spacing=0.05", "hexagonal:cell=0.01"] {
            let err = Pattern::parse(spec).unwrap().paths(&foot, &frame, 0.0).unwrap_err().to_string();
            assert!(err.contains("this tool draws"), "{spec}: {err}");
        }
    }

    #[test]
    fn every_catalogued_default_parses() {
        let foot = Footprint { min: DVec2::ZERO, max: DVec2::new(40.0, 30.0) };
        let frame = Frame::new(DVec3::NEG_Z).unwrap();
        for kind in catalog::KINDS.iter().filter(|k| !k.from_file) {
            let spec = if kind.name == "lsystem" { "lsystem:axiom=F+F+F+F".to_string() } else { kind.name.to_string() };
            let pattern = Pattern::parse(&spec).unwrap_or_else(|e| panic!("{spec}: {e}"));
            let paths = pattern.paths(&foot, &frame, 0.0).unwrap();
            assert!(paths.iter().all(|p| p.len() >= 2), "{spec}");
            let inside = paths
                .iter()
                .flatten()
                .all(|p| p.x >= -1e-9 && p.y >= -1e-9 && p.x <= 40.0 + 1e-9 && p.y <= 30.0 + 1e-9);
            assert!(inside, "{spec} fills beyond the footprint");
        }
    }
}
