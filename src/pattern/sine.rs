//! Parallel sinusoids, the paper's wave pattern.

use super::{MAX_POINTS, Path2, PatternError, Spec};
use glam::DVec2;
use std::f64::consts::TAU;

#[derive(Debug, Clone, PartialEq)]
pub struct Sine {
    pub amplitude: f64,
    pub wavelength: f64,
    pub spacing: f64,
    pub count: Option<u32>,
    pub length: Option<f64>,
}

/// Chords per wavelength: the chord error is amplitude × (1 − cos(π/64)), 0.12% of it.
const SAMPLES_PER_WAVE: f64 = 64.0;

impl Sine {
    pub fn from_spec(spec: &Spec) -> Result<Self, PatternError> {
        let amplitude = spec.number("amplitude", "a length in mm, 0 or more")?.unwrap_or_default();
        if amplitude < 0.0 {
            return Err(spec.bad_value("amplitude", "a length in mm, 0 or more"));
        }
        Ok(Sine {
            amplitude,
            wavelength: spec.positive("wavelength", "mm")?.unwrap_or_default(),
            spacing: spec.positive("spacing", "mm")?.unwrap_or_default(),
            count: spec.whole("count", 1..=100_000)?,
            length: spec.positive("length", "mm")?,
        })
    }

    pub fn paths(&self, area: DVec2) -> Result<Vec<Path2>, PatternError> {
        let length = self.length.unwrap_or(area.x);
        let count = self.count.unwrap_or_else(|| {
            (((area.y - 2.0 * self.amplitude) / self.spacing).floor() + 1.0).clamp(1.0, 100_000.0) as u32
        });
        let steps = (length / self.wavelength * SAMPLES_PER_WAVE).ceil().max(1.0);
        if steps * count as f64 > MAX_POINTS as f64 {
            return Err(PatternError::Invalid {
                pattern: "sine".into(),
                problem: format!(
                    "{count} curves of {length} mm at a wavelength of {} mm make {:.3e} points, more than the {MAX_POINTS} this tool draws",
                    self.wavelength,
                    steps * count as f64
                ),
            });
        }
        let steps = steps as usize;
        Ok((0..count)
            .map(|i| {
                let axis = i as f64 * self.spacing;
                (0..=steps)
                    .map(|k| {
                        let x = length * k as f64 / steps as f64;
                        DVec2::new(x, axis + self.amplitude * (TAU * x / self.wavelength).sin())
                    })
                    .collect()
            })
            .collect())
    }
}
