//! Where a pattern goes: its size (kept, given, or fitted to the footprint), its turn, and its
//! centre (by default the footprint's), or the file's own coordinates with `keep=true`.

use super::{Path2, PatternError, Spec};
use glam::DVec2;

/// The mandrel's outline as seen along the projection direction: its box in plane coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub min: DVec2,
    pub max: DVec2,
}

impl Footprint {
    pub fn center(&self) -> DVec2 {
        (self.min + self.max) * 0.5
    }

    pub fn size(&self) -> DVec2 {
        self.max - self.min
    }
}

/// Whether a shape's raw coordinates are millimetres or steps of no set length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    Millimetres,
    /// Fitted to the footprint unless `size` is given (Hilbert's curve, an L-system without `step`).
    Unitless,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    size: Option<f64>,
    fit: bool,
    margin: Option<f64>,
    center: Option<DVec2>,
    rotate_deg: f64,
    keep: bool,
}

/// The default margin, as a share of the footprint's shorter side: an unsized pattern lands on the
/// part rather than on its rim, where rays graze the surface.
const DEFAULT_MARGIN: f64 = 0.1;

impl Placement {
    pub(super) fn from_spec(spec: &Spec) -> Result<Self, PatternError> {
        let fit = match spec.get("fit") {
            None => false,
            Some("footprint") => true,
            Some(_) => return Err(spec.bad_value("fit", "`footprint`, the only thing to fit to")),
        };
        let margin = spec.number("margin", "a length in mm, 0 or more")?;
        if margin.is_some_and(|m| m < 0.0) {
            return Err(spec.bad_value("margin", "a length in mm, 0 or more"));
        }
        let placement = Placement {
            size: spec.positive("size", "mm")?,
            fit,
            margin,
            center: spec.numbers("center", 2, "two numbers X,Y in mm")?.map(|c| DVec2::new(c[0], c[1])),
            rotate_deg: spec.number("rotate", "an angle in degrees")?.unwrap_or(0.0),
            keep: spec.flag("keep")?.unwrap_or(false),
        };
        if placement.size.is_some() && placement.fit {
            return Err(spec.invalid("give size or fit=footprint, not both"));
        }
        if placement.keep {
            let moved = ["size", "fit", "center", "rotate", "margin"]
                .into_iter()
                .find(|k| spec.get(k).is_some() && !spec.is_default(k));
            if let Some(key) = moved {
                return Err(spec.invalid(format!("keep=true keeps the file's coordinates, so it cannot take `{key}`")));
            }
        }
        Ok(placement)
    }

    pub fn keeps_coordinates(&self) -> bool {
        self.keep
    }

    /// The room patterns fill and fit into: the footprint less the margin on every side.
    pub fn area(&self, footprint: &Footprint) -> Result<DVec2, PatternError> {
        let size = footprint.size();
        let margin = self.margin.unwrap_or(DEFAULT_MARGIN * size.min_element());
        let area = size - DVec2::splat(2.0 * margin);
        if area.min_element() <= 0.0 {
            return Err(PatternError::Invalid {
                pattern: "placement".into(),
                problem: format!(
                    "a margin of {margin} mm leaves no room in the mandrel's footprint of {:.3} × {:.3} mm",
                    size.x, size.y
                ),
            });
        }
        Ok(area)
    }

    /// Scales, turns (by `rotate` plus `turn_deg`, a layer's own turn) and centres the raw paths.
    pub fn apply(
        &self,
        mut paths: Vec<Path2>,
        scale: Scale,
        footprint: &Footprint,
        turn_deg: f64,
    ) -> Result<Vec<Path2>, PatternError> {
        let (lo, hi) =
            paths.iter().flatten().fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let extent = hi - lo;
        let mid = (lo + hi) * 0.5;
        let factor = if self.keep {
            1.0
        } else if let Some(size) = self.size {
            if extent.max_element() > 0.0 { size / extent.max_element() } else { 1.0 }
        } else if self.fit || scale == Scale::Unitless {
            let area = self.area(footprint)?;
            let fits = |room: f64, span: f64| if span > 0.0 { room / span } else { f64::INFINITY };
            let f = fits(area.x, extent.x).min(fits(area.y, extent.y));
            if f.is_finite() { f } else { 1.0 }
        } else {
            1.0
        };
        let center = if self.keep { mid } else { self.center.unwrap_or(footprint.center()) };
        let degrees = if self.keep { turn_deg } else { self.rotate_deg + turn_deg };
        let turn = DVec2::from_angle(degrees.to_radians());
        // The turn's test out of the loop: a million-point curve is placed in one pass.
        if degrees == 0.0 {
            paths.iter_mut().flatten().for_each(|p| *p = center + (*p - mid) * factor);
        } else {
            paths.iter_mut().flatten().for_each(|p| *p = center + turn.rotate((*p - mid) * factor));
        }
        Ok(paths)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Frame;

    fn placed(spec: &str, footprint: Footprint) -> Vec<Path2> {
        let pattern = crate::pattern::Pattern::parse(spec).unwrap();
        pattern.paths(&footprint, &Frame::new(glam::DVec3::NEG_Z).unwrap(), 0.0).unwrap()
    }

    fn bounds(paths: &[Path2]) -> (DVec2, DVec2) {
        let pts = || paths.iter().flatten();
        (
            pts().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p)),
            pts().fold(DVec2::splat(f64::NEG_INFINITY), |m, p| m.max(*p)),
        )
    }

    const FOOT: Footprint = Footprint { min: DVec2::new(100.0, 100.0), max: DVec2::new(140.0, 120.0) };

    #[test]
    fn size_is_the_side_spanned_by_the_vertices() {
        let paths = placed("hilbert:order=3,size=70,center=10,20", FOOT);
        assert_eq!(bounds(&paths), (DVec2::new(-25.0, -15.0), DVec2::new(45.0, 55.0)));
        assert_eq!(paths[0][0].distance(paths[0][1]), 10.0, "step = size / (2^order - 1)");
    }

    #[test]
    fn unitless_patterns_fit_the_footprint_less_a_tenth_of_its_short_side() {
        let (lo, hi) = bounds(&placed("hilbert:order=2", FOOT));
        assert_eq!((lo, hi), (DVec2::new(112.0, 102.0), DVec2::new(128.0, 118.0)));
        let (lo, hi) = bounds(&placed("hilbert:order=2,margin=0", FOOT));
        assert_eq!((lo, hi), (DVec2::new(110.0, 100.0), DVec2::new(130.0, 120.0)));
    }

    #[test]
    fn millimetre_patterns_keep_their_size_unless_fitted() {
        let (lo, hi) = bounds(&placed("zigzag:spacing=1,width=6,height=4", FOOT));
        assert_eq!(hi - lo, DVec2::new(6.0, 4.0));
        assert_eq!((lo + hi) * 0.5, FOOT.center());
        let (lo, hi) = bounds(&placed("zigzag:spacing=1,width=6,height=4,fit=footprint,margin=2", FOOT));
        assert!((hi - lo - DVec2::new(24.0, 16.0)).length() < 1e-9, "{:?}", hi - lo);
    }

    #[test]
    fn rotation_turns_about_the_centre() {
        let straight = &placed("hilbert:order=2,size=3,center=0,0", FOOT)[0];
        let turned = &placed("hilbert:order=2,size=3,center=0,0,rotate=90", FOOT)[0];
        for (a, b) in straight.iter().zip(turned) {
            assert!((DVec2::new(-a.y, a.x) - *b).length() < 1e-12);
        }
    }

    #[test]
    fn bad_placement_values_are_refused() {
        for bad in ["size=-1", "size=abc", "center=1", "center=1,2,3", "rotate=inf", "fit=mesh", "margin=-1"] {
            let err = crate::pattern::Pattern::parse(&format!("hilbert:{bad}")).unwrap_err();
            assert!(matches!(err, PatternError::BadValue { .. }), "{bad}: {err}");
        }
        let err = crate::pattern::Pattern::parse("hilbert:size=3,fit=footprint").unwrap_err();
        assert!(err.to_string().contains("not both"), "{err}");
        let foot = Footprint { min: DVec2::ZERO, max: DVec2::new(10.0, 4.0) };
        let pattern = crate::pattern::Pattern::parse("hilbert:margin=2").unwrap();
        let err = pattern.paths(&foot, &Frame::new(glam::DVec3::NEG_Z).unwrap(), 0.0).unwrap_err();
        assert!(err.to_string().contains("leaves no room"), "{err}");
    }
}
