//! The one place that formats G-code numbers and tracks the extruder while writing new moves:
//! X/Y/Z with 3 decimals, E with 5, in the file's own extrusion mode and line ending.

use super::machine::MachineState;
use super::mandrel::Retraction;
use glam::DVec3;
use std::fmt::Write as _;

/// How the new moves extrude and retract.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtruderSetup {
    pub relative_e: bool,
    pub retraction: Retraction,
}

pub struct GcodeWriter {
    text: String,
    eol: String,
    setup: ExtruderSetup,
    position: DVec3,
    e: f64,
    retracted: bool,
    feed: f64,
    /// Estimated seconds spent on the moves written so far.
    seconds: f64,
}

/// Fixed decimals, and never `-0.000`: std's exact formatting, the reference for [`push_fixed`].
fn fixed(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    if text.starts_with('-') && text[1..].bytes().all(|b| b == b'0' || b == b'.') {
        text[1..].to_string()
    } else {
        text
    }
}

/// Appends what [`fixed`] gives, for up to 5 decimals, from integers: std's exact formatting took
/// 600 ns a written move (four numbers), most of the writing. The digits are the value scaled and
/// rounded to an integer. That is the exact value's rounding: below 2^52 every half is a double,
/// and rounding the product to a double never carries it across one, only onto it; a product
/// that lands on a half, and values too large for this, are left to std.
fn push_fixed(out: &mut String, value: f64, decimals: usize) {
    const SCALE: [f64; 6] = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5];
    const UNIT: [u64; 6] = [1, 10, 100, 1_000, 10_000, 100_000];
    let scaled = value * SCALE[decimals];
    if scaled.abs() < 1e15 {
        let whole = scaled as i64; // toward zero
        let fraction = (scaled - whole as f64).abs(); // exact at these magnitudes
        if fraction != 0.5 {
            let magnitude = whole.unsigned_abs() + u64::from(fraction > 0.5);
            if magnitude > 0 && scaled < 0.0 {
                out.push('-');
            }
            let unit = UNIT[decimals];
            let _ = write!(out, "{}", magnitude / unit);
            if decimals > 0 {
                let _ = write!(out, ".{:0width$}", magnitude % unit, width = decimals);
            }
            return;
        }
    }
    out.push_str(&fixed(value, decimals));
}

impl GcodeWriter {
    pub fn new(state: &MachineState, setup: ExtruderSetup, eol: &[u8]) -> Self {
        Self {
            text: String::new(),
            eol: String::from_utf8_lossy(eol).into_owned(),
            setup,
            position: state.position,
            e: state.e,
            retracted: state.retracted,
            feed: state.feed,
            seconds: 0.0,
        }
    }

    pub fn line(&mut self, text: &str) {
        self.text.push_str(text);
        self.end_line();
    }

    fn end_line(&mut self) {
        self.text.push_str(&self.eol);
    }

    /// ` F…` when the feed rate changes.
    fn feed_word(&mut self, feed: f64) {
        if feed != self.feed {
            self.feed = feed;
            self.text.push_str(" F");
            push_fixed(&mut self.text, feed, 0);
        }
    }

    /// ` E…` for pushing `delta` more, in the file's extrusion mode.
    fn e_word(&mut self, delta: f64) {
        self.e += delta;
        let value = if self.setup.relative_e { delta } else { self.e };
        self.text.push_str(" E");
        push_fixed(&mut self.text, value, 5);
    }

    pub fn seconds(&self) -> f64 {
        self.seconds
    }

    pub fn e(&self) -> f64 {
        self.e
    }

    pub fn position(&self) -> DVec3 {
        self.position
    }

    /// Moves to `to` as written (3 decimals), extruding `e_per_mm` for each mm of the written
    /// move, so that the file's E always agrees with the file's own geometry.
    fn go(&mut self, code: &str, to: DVec3, feed: f64, e_per_mm: Option<f64>) -> f64 {
        let to = (to * 1000.0).round() / 1000.0;
        let length = self.position.distance(to);
        let extrude = e_per_mm.map(|r| r * length);
        self.text.push_str(code);
        self.feed_word(feed);
        for (word, value) in [" X", " Y", " Z"].into_iter().zip(to.to_array()) {
            self.text.push_str(word);
            push_fixed(&mut self.text, value, 3);
        }
        if let Some(delta) = extrude {
            self.e_word(delta);
        }
        self.end_line();
        self.seconds += length / (feed / 60.0);
        self.position = to;
        length
    }

    pub fn travel(&mut self, to: DVec3, feed: f64) {
        self.go("G0", to, feed, None);
    }

    /// Returns the length of the move as written.
    pub fn extrude(&mut self, to: DVec3, feed: f64, e_per_mm: f64) -> f64 {
        self.go("G1", to, feed, Some(e_per_mm))
    }

    pub fn retract(&mut self) {
        self.retract_move(true);
    }

    pub fn unretract(&mut self) {
        self.retract_move(false);
    }

    fn retract_move(&mut self, retract: bool) {
        if self.retracted == retract {
            return;
        }
        self.retracted = retract;
        let Retraction { length, feed, firmware } = self.setup.retraction;
        if firmware {
            self.line(if retract { "G10" } else { "G11" });
            return;
        }
        self.text.push_str("G1");
        self.feed_word(feed);
        self.e_word(if retract { -length } else { length });
        self.end_line();
        self.seconds += length / (feed / 60.0);
    }

    /// Declares the extruder's position as `e` (absolute mode) without moving it.
    pub fn set_e(&mut self, e: f64) {
        self.e = e;
        self.text.push_str("G92 E");
        push_fixed(&mut self.text, e, 5);
        self.end_line();
    }

    /// Restores the modal feed rate without moving.
    pub fn set_feed(&mut self, feed: f64) {
        if feed != self.feed {
            self.text.push_str("G0");
            self.feed_word(feed);
            self.end_line();
        }
    }

    pub fn into_text(self) -> String {
        self.text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use proptest::prelude::*;

    fn pushed(value: f64, decimals: usize) -> String {
        let mut out = String::new();
        push_fixed(&mut out, value, decimals);
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        /// The integer way writes what std's exact formatting writes: on any value, and on the
        /// values nearest the halves where rounding turns (k + ½ units, a few ulps either side).
        #[test]
        fn fixed_decimals_from_integers_are_std_s(value in prop_oneof![any::<f64>(), -1e7f64..1e7, -2.0f64..2.0], k in -10_000_000i64..10_000_000, ulps in -3i64..=3, decimals in 0usize..=5) {
            prop_assert_eq!(pushed(value, decimals), fixed(value, decimals));
            let half = (k as f64 + 0.5) / [1.0, 10.0, 100.0, 1e3, 1e4, 1e5][decimals];
            let near = f64::from_bits((half.to_bits() as i64 + ulps) as u64);
            prop_assert_eq!(pushed(near, decimals), fixed(near, decimals), "{:e}", near);
        }
    }

    #[test]
    fn numbers_have_fixed_decimals_and_no_negative_zero() {
        assert_eq!(fixed(1.0, 3), "1.000");
        assert_eq!(fixed(-0.0001, 3), "0.000");
        assert_eq!(fixed(-1.23456789, 5), "-1.23457");
        assert_eq!(fixed(1500.0, 0), "1500");
    }
}
