//! A raster: lines along X at a spacing, each joined to the next at alternate ends, so the
//! whole field is one path.

use super::{Path2, PatternError, Spec};
use glam::DVec2;

#[derive(Debug, Clone, PartialEq)]
pub struct Zigzag {
    pub spacing: f64,
    pub width: Option<f64>,
    pub height: Option<f64>,
}

impl Zigzag {
    pub fn from_spec(spec: &Spec) -> Result<Self, PatternError> {
        let zigzag = Zigzag {
            spacing: spec.positive("spacing", "mm")?.unwrap_or_default(),
            width: spec.positive("width", "mm")?,
            height: spec.positive("height", "mm")?,
        };
        if let Some(h) = zigzag.height.filter(|h| h / zigzag.spacing > 1e6) {
            return Err(
                spec.invalid(format!("{h} mm at a spacing of {} mm is more than a million lines", zigzag.spacing))
            );
        }
        Ok(zigzag)
    }

    pub fn paths(&self, area: DVec2) -> Vec<Path2> {
        let width = self.width.unwrap_or(area.x);
        let height = self.height.unwrap_or(area.y);
        let lines = ((height / self.spacing).floor() as usize).min(1_000_000) + 1;
        let mut path = Vec::with_capacity(2 * lines);
        for i in 0..lines {
            let y = i as f64 * self.spacing;
            let (a, b) = if i % 2 == 0 { (0.0, width) } else { (width, 0.0) };
            path.push(DVec2::new(a, y));
            path.push(DVec2::new(b, y));
        }
        vec![path]
    }
}
