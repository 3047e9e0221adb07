//! The 2-D patterns that get draped over the mandrel, drawn in the projection frame's plane.
//!
//! A pattern is parsed from a spec (`NAME:key=value,...`), makes its paths in its own units, and is
//! then placed (scaled, rotated, centred) over the mandrel's footprint.

mod hilbert;
mod placement;
mod spec;
mod turtle;

pub use placement::{Footprint, Placement};
pub use spec::{Spec, SpecError};

use glam::DVec2;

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
    Hilbert { order: u32 },
}

/// The patterns this build knows, for error messages.
const NAMES: &[&str] = &["hilbert"];

impl Pattern {
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        let spec = Spec::parse(text)?;
        let (shape, rest) = match spec.name.as_str() {
            "hilbert" => hilbert::from_spec(&spec)?,
            other => return Err(SpecError::UnknownPattern { name: other.to_string(), accepted: NAMES.join(", ") }),
        };
        let placement = Placement::from_params(&spec, &rest)?;
        Ok(Self { shape, placement, spec: text.to_string() })
    }

    /// The spec as the user wrote it, for reports and G-code comments.
    pub fn spec(&self) -> &str {
        &self.spec
    }

    /// The pattern's paths in plane coordinates, placed over `footprint`.
    pub fn paths(&self, footprint: &Footprint) -> Vec<Path2> {
        let raw = match self.shape {
            Shape::Hilbert { order } => vec![hilbert::points(order)],
        };
        self.placement.apply(raw, footprint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_pattern_lists_the_known_ones() {
        let err = Pattern::parse("peano:order=2").unwrap_err().to_string();
        assert!(err.contains("peano") && err.contains("hilbert"), "{err}");
    }
}
