//! The one place that formats G-code numbers and tracks the extruder while writing new moves:
//! X/Y/Z with 3 decimals, E with 5, in the file's own extrusion mode and line ending.

use super::machine::MachineState;
use super::mandrel::Retraction;
use super::tool_switch::Step;
use crate::fixed::push_fixed;
use glam::DVec3;

/// How the new moves extrude and retract.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtruderSetup {
    pub relative_e: bool,
    pub retraction: Retraction,
    pub wipe: Option<Wipe>,
}

/// PrusaSlicer's wipe: a retraction made moving back along the path just printed, so that what
/// oozes while it pulls lands on the bead rather than beside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wipe {
    /// The share of the retraction made in place first (`retract_before_wipe`).
    pub before: f64,
    /// The wipe's feed (mm/min): PrusaSlicer's, 0.8 of the travel speed.
    pub feed: f64,
}

pub struct GcodeWriter {
    text: String,
    eol: String,
    setup: ExtruderSetup,
    position: DVec3,
    /// The path being printed, as written, for a wipe to go back along.
    path: Vec<DVec3>,
    /// False once a switch's own code has run, which may move the head anywhere.
    position_known: bool,
    e: f64,
    retracted: bool,
    feed: f64,
    /// Estimated seconds spent on the moves written so far.
    seconds: f64,
}

impl GcodeWriter {
    pub fn new(state: &MachineState, setup: ExtruderSetup, eol: &[u8]) -> Self {
        Self {
            text: String::new(),
            eol: String::from_utf8_lossy(eol).into_owned(),
            setup,
            position: state.position,
            path: Vec::new(),
            position_known: true,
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
        let from = self.position;
        let length = self.write_move(code, to, feed, |length| e_per_mm.map(|r| r * length));
        match e_per_mm {
            Some(_) if self.path.is_empty() => self.path.extend([from, self.position]),
            Some(_) => self.path.push(self.position),
            None => self.path.clear(),
        }
        length
    }

    /// Writes a move to `to` as written (3 decimals), with the E that `extrude` gives for the
    /// written length, and returns that length.
    fn write_move(&mut self, code: &str, to: DVec3, feed: f64, extrude: impl FnOnce(f64) -> Option<f64>) -> f64 {
        let to = (to * 1000.0).round() / 1000.0;
        let length = self.position.distance(to);
        self.text.push_str(code);
        self.feed_word(feed);
        for (word, value) in [" X", " Y", " Z"].into_iter().zip(to.to_array()) {
            self.text.push_str(word);
            push_fixed(&mut self.text, value, 3);
        }
        if let Some(delta) = extrude(length) {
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
        if let (true, Some(wipe)) = (retract && self.path.len() >= 2, self.setup.wipe) {
            self.wipe(wipe, length, feed);
            return;
        }
        self.text.push_str("G1");
        self.feed_word(feed);
        self.e_word(if retract { -length } else { length });
        self.end_line();
        self.seconds += length / (feed / 60.0);
    }

    /// A switch's step: its lines as they are, its filament moves counted in E.
    pub fn switch_step(&mut self, step: &Step, travel_z: f64, travel_feed: f64) {
        match *step {
            Step::Line(ref text) => {
                self.line(text);
                self.position_known = false;
            }
            Step::RetractTo(amount, feed) => {
                // The usual retraction first, as before any travel, then on to the switch's.
                self.retract();
                let Retraction { length, firmware, .. } = self.setup.retraction;
                if !firmware && amount > length {
                    self.filament_move(length - amount, feed);
                }
            }
            Step::Prime { undo, extra, feed } => {
                // Firmware retraction undoes its own pull; the switch's is the firmware's then.
                let push = if self.setup.retraction.firmware {
                    self.line("G11");
                    extra
                } else {
                    undo + extra
                };
                if push > 0.0 {
                    self.filament_move(push, feed);
                }
                self.retracted = false;
            }
            Step::ResetE => {
                if !self.setup.relative_e {
                    self.set_e(0.0);
                }
                self.e = 0.0;
            }
            Step::Lift => self.lift(travel_z, travel_feed),
            Step::Retracts(retraction, wipe) => (self.setup.retraction, self.setup.wipe) = (retraction, wipe),
        }
    }

    /// Straight up to `z` where the head is below it. Where a switch's code has moved the head
    /// to a place unknown, straight to `z` by Z alone: above everything, that way is clear.
    pub fn lift(&mut self, z: f64, feed: f64) {
        let z = (z * 1000.0).round() / 1000.0;
        if !self.position_known {
            self.text.push_str("G0");
            self.feed_word(feed);
            self.text.push_str(" Z");
            push_fixed(&mut self.text, z, 3);
            self.end_line();
            self.position.z = z;
            self.position_known = true;
        } else if self.position.z < z {
            let here = self.position;
            self.travel(DVec3::new(here.x, here.y, z), feed);
        }
    }

    /// Retracts `length` as PrusaSlicer wipes: `before` of it in place, the rest moving back along
    /// the path just printed for as long as the retraction takes at `feed`, each segment pulling
    /// its share (0.95 of it, as PrusaSlicer keeps the pull under the set speed), and what is left
    /// in place at the end.
    fn wipe(&mut self, wipe: Wipe, length: f64, feed: f64) {
        let in_place = length * wipe.before;
        if in_place > 0.0 {
            self.filament_move(-in_place, feed);
        }
        let rest = length - in_place;
        let distance = rest / feed * wipe.feed;
        let back: Vec<DVec3> = std::mem::take(&mut self.path).into_iter().rev().collect();
        let (mut left, mut pulled) = (distance, 0.0);
        // PrusaSlicer's markers, which its preview reads.
        self.line(";WIPE_START");
        for pair in back.windows(2) {
            let (from, to) = (pair[0], pair[1]);
            let step = from.distance(to);
            if left <= 0.0 {
                break;
            }
            if step == 0.0 {
                continue;
            }
            let part = step.min(left);
            let pull = rest * part / distance * 0.95;
            self.write_move("G1", from.lerp(to, part / step), wipe.feed, |_| Some(-pull));
            (left, pulled) = (left - part, pulled + pull);
        }
        self.line(";WIPE_END");
        if rest - pulled > 1e-9 {
            self.filament_move(pulled - rest, feed);
        }
    }

    /// Pushes (or, negative, pulls back) the filament without moving the head.
    fn filament_move(&mut self, delta: f64, feed: f64) {
        self.text.push_str("G1");
        self.feed_word(feed);
        self.e_word(delta);
        self.end_line();
        self.seconds += delta.abs() / (feed / 60.0);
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

    /// How much text is written so far: a place to put a line into later.
    pub fn written(&self) -> usize {
        self.text.len()
    }

    pub fn into_text(self) -> String {
        self.text
    }
}
