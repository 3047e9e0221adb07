//! Hilbert's curve, made the way the paper made it: from the L-system
//! X → −YF+XFX+FY−, Y → +XF−YFY−FX+, turning 90°.

use super::turtle::LSystem;
use super::{Shape, Spec, SpecError};
use glam::DVec2;

pub const MAX_ORDER: u32 = 12;

/// Reads `order`; the placement keys are left to the placement.
pub(super) fn from_spec(spec: &Spec) -> Result<(Shape, Vec<&'static str>), SpecError> {
    spec.check_keys(&["order", "size", "center", "rotate"])?;
    let expected = "a whole number from 1 to 12";
    let order = match spec.get("order") {
        None => 4,
        Some(text) => text
            .parse::<u32>()
            .ok()
            .filter(|o| (1..=MAX_ORDER).contains(o))
            .ok_or_else(|| spec.bad_value("order", expected))?,
    };
    Ok((Shape::Hilbert { order }, vec!["size", "center", "rotate"]))
}

/// The curve's 4^order vertices on the integer grid 0..2^order − 1.
pub(super) fn points(order: u32) -> Vec<DVec2> {
    let system = LSystem {
        axiom: "X",
        rules: [('X', "-YF+XFX+FY-"), ('Y', "+XF-YFY-FX+")].into_iter().collect(),
        quarter_turns: 1,
    };
    let mut points = system.walk(order);
    let lo = points.iter().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
    points.iter_mut().for_each(|p| *p -= lo);
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visits_every_grid_cell_once_in_unit_steps() {
        for order in 1..=5 {
            let pts = points(order);
            let side = (1u32 << order) as usize;
            assert_eq!(pts.len(), side * side);
            let mut seen = vec![false; side * side];
            for p in &pts {
                let i = p.y as usize * side + p.x as usize;
                assert!(!seen[i], "order {order} revisits {p}");
                seen[i] = true;
            }
            assert!(pts.windows(2).all(|w| w[0].distance(w[1]) == 1.0));
        }
    }

    #[test]
    fn order_outside_one_to_twelve_is_refused() {
        for bad in ["0", "13", "2.5", "x"] {
            let spec = Spec::parse(&format!("hilbert:order={bad}")).unwrap();
            let err = from_spec(&spec).unwrap_err().to_string();
            assert!(err.contains("1 to 12"), "{err}");
        }
    }
}
