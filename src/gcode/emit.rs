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

/// Fixed decimals, and never `-0.000`.
fn fixed(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    if text.starts_with('-') && text[1..].bytes().all(|b| b == b'0' || b == b'.') {
        text[1..].to_string()
    } else {
        text
    }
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
        self.text.push_str(&self.eol);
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

    fn feed_word(&mut self, feed: f64) -> String {
        if feed == self.feed {
            String::new()
        } else {
            self.feed = feed;
            format!(" F{}", fixed(feed, 0))
        }
    }

    fn e_word(&mut self, delta: f64) -> String {
        self.e += delta;
        let value = if self.setup.relative_e { delta } else { self.e };
        format!(" E{}", fixed(value, 5))
    }

    /// Moves to `to` as written (3 decimals), extruding `e_per_mm` for each mm of the written
    /// move, so that the file's E always agrees with the file's own geometry.
    fn go(&mut self, code: &str, to: DVec3, feed: f64, e_per_mm: Option<f64>) -> f64 {
        let to = (to * 1000.0).round() / 1000.0;
        let length = self.position.distance(to);
        let extrude = e_per_mm.map(|r| r * length);
        let mut text = code.to_string();
        text.push_str(&self.feed_word(feed));
        let _ = write!(text, " X{} Y{} Z{}", fixed(to.x, 3), fixed(to.y, 3), fixed(to.z, 3));
        if let Some(delta) = extrude {
            text.push_str(&self.e_word(delta));
        }
        self.seconds += length / (feed / 60.0);
        self.position = to;
        self.line(&text);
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
        let delta = if retract { -length } else { length };
        let mut text = "G1".to_string();
        text.push_str(&self.feed_word(feed));
        text.push_str(&self.e_word(delta));
        self.seconds += length / (feed / 60.0);
        self.line(&text);
    }

    /// Declares the extruder's position as `e` (absolute mode) without moving it.
    pub fn set_e(&mut self, e: f64) {
        self.e = e;
        let text = format!("G92 E{}", fixed(e, 5));
        self.line(&text);
    }

    /// Restores the modal feed rate without moving.
    pub fn set_feed(&mut self, feed: f64) {
        if feed != self.feed {
            let word = self.feed_word(feed);
            self.line(&format!("G0{word}"));
        }
    }

    pub fn into_text(self) -> String {
        self.text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_fixed_decimals_and_no_negative_zero() {
        assert_eq!(fixed(1.0, 3), "1.000");
        assert_eq!(fixed(-0.0001, 3), "0.000");
        assert_eq!(fixed(-1.23456789, 5), "-1.23457");
        assert_eq!(fixed(1500.0, 0), "1500");
    }
}
