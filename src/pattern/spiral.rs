//! An Archimedean spiral, r = spacing × θ / 2π, from the centre out.

use super::{MAX_POINTS, Path2, PatternError, Spec};
use glam::DVec2;
use std::f64::consts::TAU;

#[derive(Debug, Clone, PartialEq)]
pub struct Spiral {
    pub spacing: f64,
    pub radius: Option<f64>,
}

/// The largest gap between the curve and its chords, in mm.
const TOLERANCE_MM: f64 = 0.005;

impl Spiral {
    pub fn from_spec(spec: &Spec) -> Result<Self, PatternError> {
        let spiral = Spiral {
            spacing: spec.positive("spacing", "mm")?.unwrap_or_default(),
            radius: spec.positive("radius", "mm")?,
        };
        if let Some(r) = spiral.radius.filter(|r| r / spiral.spacing > 1e5) {
            return Err(
                spec.invalid(format!("a radius of {r} mm at {} mm spacing is more than 100,000 turns", spiral.spacing))
            );
        }
        Ok(spiral)
    }

    pub fn paths(&self, area: DVec2) -> Result<Vec<Path2>, PatternError> {
        let radius = self.radius.unwrap_or(0.5 * area.min_element()).min(self.spacing * 1e5);
        let end = TAU * radius / self.spacing;
        let mut path = vec![DVec2::ZERO];
        let mut theta: f64 = 0.0;
        while theta < end {
            let r = (self.spacing * theta / TAU).max(self.spacing / 8.0);
            // A chord of angle dθ on radius r strays r(1 − cos(dθ/2)) ≈ r dθ²/8 from the arc.
            theta = (theta + (8.0 * TOLERANCE_MM / r).sqrt().min(0.5)).min(end);
            path.push(DVec2::from_angle(theta) * (self.spacing * theta / TAU));
            if path.len() > MAX_POINTS {
                return Err(PatternError::Invalid {
                    pattern: "spiral".into(),
                    problem: format!(
                        "a radius of {radius} mm at {} mm spacing takes more than the {MAX_POINTS} points this tool draws",
                        self.spacing
                    ),
                });
            }
        }
        Ok(vec![path])
    }
}
