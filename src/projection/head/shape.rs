//! The head's shape: a solid of revolution around the nozzle's axis, and its underside.
//!
//! The head is a cone from the tip (half-angle `cone_deg`, `cone_height` tall), then a cylinder
//! (`radius`, up to `height` above the tip) for the heater block and fan duct. It is taken to
//! reach on upward past its top, as the carriage does. A mandrel point at plane distance r from
//! the nozzle's axis and h above the tip is inside when h exceeds the head's underside there.

use std::str::FromStr;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Head {
    pub cone_deg: f64,
    pub cone_height: f64,
    pub radius: f64,
    pub height: f64,
}

impl Default for Head {
    /// A conservative generic hotend: a 45° cone to 5 mm, then 12 mm of radius to 20 mm.
    fn default() -> Self {
        Head { cone_deg: 45.0, cone_height: 5.0, radius: 12.0, height: 20.0 }
    }
}

impl FromStr for Head {
    type Err = String;

    /// `CONE_DEG,CONE_HEIGHT,RADIUS,HEIGHT`, e.g. `45,5,12,20`.
    fn from_str(text: &str) -> Result<Self, String> {
        let v: Vec<f64> = text.split(',').map(|t| t.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| {
            format!("expected CONE_DEG,CONE_HEIGHT,RADIUS,HEIGHT in degrees and mm, like 45,5,12,20, not `{text}`")
        })?;
        let [cone_deg, cone_height, radius, height] = v[..] else {
            return Err(format!("expected four numbers CONE_DEG,CONE_HEIGHT,RADIUS,HEIGHT, not `{text}`"));
        };
        let head = Head { cone_deg, cone_height, radius, height };
        let cone_top = cone_height * cone_deg.to_radians().tan();
        if !(cone_deg > 0.0 && cone_deg < 90.0 && cone_height > 0.0 && height >= cone_height && radius >= cone_top) {
            return Err(format!(
                "a head needs a cone angle above 0° and below 90°, a positive cone height, a height no lower \
                 than the cone's, and a radius no smaller than the cone's top ({cone_top:.2} mm): `{text}`"
            ));
        }
        Ok(head)
    }
}

impl Head {
    /// The head's underside, with its trigonometry done once: the checks ask it at every point.
    pub fn underside(&self) -> Underside {
        let tan = self.cone_deg.to_radians().tan();
        Underside { tan, cone_radius: self.cone_height * tan, cone_height: self.cone_height, radius: self.radius }
    }

    /// The nozzle's cone alone, reaching on upward: a second nozzle that hangs beside the active
    /// one, whose heater block the head's cylinder does not hold.
    pub fn nozzle_cone(&self) -> Head {
        let top = self.cone_height * self.cone_deg.to_radians().tan();
        Head { radius: top, height: self.cone_height, ..*self }
    }

    /// The steepest surface the cone clears: beyond it, the mandrel rises into the cone.
    pub fn max_slope_deg(&self) -> f64 {
        90.0 - self.cone_deg
    }
}

/// The part of the head something reaches into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadPart {
    Cone,
    Cylinder,
}

/// How far something reaches into the head, and into which part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrusion {
    pub depth: f64,
    pub part: HeadPart,
}

#[derive(Debug, Clone, Copy)]
pub struct Underside {
    tan: f64,
    pub(super) cone_radius: f64,
    cone_height: f64,
    pub(super) radius: f64,
}

impl Underside {
    /// How high the head's underside is at plane distance r from its axis; infinite past it.
    pub fn floor(&self, r: f64) -> f64 {
        if r <= self.cone_radius {
            r / self.tan
        } else if r <= self.radius {
            self.cone_height
        } else {
            f64::INFINITY
        }
    }

    /// The underside taken `shift` narrower, at plane distance r from the axis: below both the
    /// near and the far check of a sweep that reaches `shift`, and not decreasing, for pruning.
    pub(super) fn envelope(&self, shift: f64, r: f64) -> f64 {
        self.floor((r - shift).max(0.0))
    }

    pub(super) fn part(&self, r: f64) -> HeadPart {
        if r <= self.cone_radius { HeadPart::Cone } else { HeadPart::Cylinder }
    }
}
