//! Where a pattern goes: scaled to `size`, turned by `rotate`, centred on `center` (by default the
//! centre of the mandrel's footprint).

use super::{Path2, Spec, SpecError};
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
}

#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The side of the square the pattern spans, in mm; by default 80% of the footprint's
    /// shorter side, so that an unsized pattern lands on the part rather than around it.
    size: Option<f64>,
    center: Option<DVec2>,
    rotate_deg: f64,
}

const DEFAULT_FILL: f64 = 0.8;

impl Placement {
    /// Reads the placement keys among `keys` from the spec.
    pub(super) fn from_params(spec: &Spec, keys: &[&str]) -> Result<Self, SpecError> {
        let mut placement = Placement { size: None, center: None, rotate_deg: 0.0 };
        if keys.contains(&"size") {
            let size = spec.number("size", "a positive length in mm")?;
            if size.is_some_and(|s| s <= 0.0) {
                return Err(spec.bad_value("size", "a positive length in mm"));
            }
            placement.size = size;
        }
        if keys.contains(&"center") {
            placement.center = spec.numbers("center", 2, "two numbers X,Y in mm")?.map(|c| DVec2::new(c[0], c[1]));
        }
        if keys.contains(&"rotate") {
            placement.rotate_deg = spec.number("rotate", "an angle in degrees")?.unwrap_or(0.0);
        }
        Ok(placement)
    }

    /// Scales the raw paths so their box's longer side is `size`, turns them about their centre
    /// and moves that centre to `center`.
    pub fn apply(&self, mut paths: Vec<Path2>, footprint: &Footprint) -> Vec<Path2> {
        let points = || paths.iter().flatten();
        let lo = points().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
        let hi = points().fold(DVec2::splat(f64::NEG_INFINITY), |m, p| m.max(*p));
        let raw_side = (hi - lo).max_element();
        let side = self.size.unwrap_or(DEFAULT_FILL * (footprint.max - footprint.min).min_element());
        let scale = if raw_side > 0.0 { side / raw_side } else { 1.0 };
        let mid = (lo + hi) * 0.5;
        let center = self.center.unwrap_or(footprint.center());
        let turn = DVec2::from_angle(self.rotate_deg.to_radians());
        for p in paths.iter_mut().flatten() {
            let local = (*p - mid) * scale;
            *p = center + if self.rotate_deg == 0.0 { local } else { turn.rotate(local) };
        }
        paths
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placed(spec: &str, footprint: Footprint) -> Vec<Path2> {
        let pattern = crate::pattern::Pattern::parse(spec).unwrap();
        pattern.paths(&footprint)
    }

    const FOOT: Footprint = Footprint { min: DVec2::new(100.0, 100.0), max: DVec2::new(140.0, 120.0) };

    #[test]
    fn size_is_the_side_spanned_by_the_vertices() {
        let paths = placed("hilbert:order=3,size=70,center=10,20", FOOT);
        let pts = &paths[0];
        let lo = pts.iter().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
        let hi = pts.iter().fold(DVec2::splat(f64::NEG_INFINITY), |m, p| m.max(*p));
        assert_eq!((lo, hi), (DVec2::new(-25.0, -15.0), DVec2::new(45.0, 55.0)));
        assert_eq!(pts[0].distance(pts[1]), 10.0, "step = size / (2^order - 1)");
    }

    #[test]
    fn defaults_centre_on_the_footprint_at_four_fifths_of_its_short_side() {
        let pts = &placed("hilbert:order=2", FOOT)[0];
        let lo = pts.iter().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
        assert_eq!(lo, DVec2::new(112.0, 102.0));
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
        for bad in ["size=-1", "size=abc", "center=1", "center=1,2,3", "rotate=inf"] {
            let err = crate::pattern::Pattern::parse(&format!("hilbert:{bad}")).unwrap_err();
            assert!(matches!(err, SpecError::BadValue { .. }), "{bad}: {err}");
        }
    }
}
