//! The printer's modal state, advanced one line of code at a time. The mandrel reader and the
//! planar G-code pattern both follow a file through it, so they agree on what every move does.

use super::plain_move::plain_move;
use super::scan;
use glam::DVec3;

/// The highest extruder number a file may name: the tools' sets are kept as bits of a `u64`.
pub const MAX_TOOL: i64 = 63;

/// Where the print head and extruder stand at a point of the file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineState {
    pub position: DVec3,
    pub e: f64,
    pub relative_xyz: bool,
    /// Set by `M83`; `G91` makes E relative too, as in Marlin (see [`MachineState::e_is_relative`]).
    pub relative_e: bool,
    pub retracted: bool,
    /// The modal feed rate (mm/min) that the next move without `F` would use.
    pub feed: f64,
    /// The feed rate of the last `G0`, the slicer's travel speed.
    pub travel_feed: f64,
    /// The active extruder, as the last `T<n>` chose it.
    pub tool: u8,
}

/// How a `G2`/`G3` names its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ArcCenter {
    /// `I`, `J`: from the start point.
    Offset(glam::DVec2),
    /// `R`: the radius; negative for the longer of the two arcs.
    Radius(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    pub clockwise: bool,
    pub center: ArcCenter,
}

/// A `G0`–`G3` as executed: arcs end where they say, and [`Move::path`] flattens them for those
/// who need the way there (the outer walls that place the mesh, the planar G-code pattern).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub arc: Option<Arc>,
    pub from: DVec3,
    pub to: DVec3,
    /// Filament pushed (negative: pulled back) during the move.
    pub extruded: f64,
    pub xy_given: bool,
    pub z_given: bool,
}

impl Move {
    /// The points the nozzle passes after `from`: the end for a line; for an arc, chords within
    /// 5 µm of it (helical in Z if Z changes). An arc whose radius cannot span its chord is an error.
    pub fn path(&self) -> Result<Vec<DVec3>, String> {
        match self.arc {
            Some(arc) => flatten_arc(self, arc),
            None => Ok(vec![self.to]),
        }
    }

    /// The straight pieces the nozzle runs, from `from` on. An arc the firmware would refuse
    /// still ends where it says: it is taken as its chord.
    pub fn segments(&self) -> impl Iterator<Item = [DVec3; 2]> {
        let mut from = self.from;
        // A line, most moves, is its one segment, with nothing allocated.
        let chords = self.arc.map(|_| self.path().unwrap_or_else(|_| vec![self.to]));
        let line = self.arc.is_none().then_some(self.to);
        chords.into_iter().flatten().chain(line).map(move |to| [std::mem::replace(&mut from, to), to])
    }

    /// A pure E move that pulls filament back.
    pub fn is_retraction(&self) -> bool {
        !self.xy_given && !self.z_given && self.extruded < 0.0
    }

    /// Lays a bead: pushes filament while it moves across the bed.
    pub fn lays_bead(&self) -> bool {
        self.extruded > 0.0 && self.xy_given
    }
}

/// The moves of a stretch of G-code, run from the machine state where it begins: how a reader of
/// part of a file (the printed top) follows it.
///
/// A plain move is run from its words' text, as the mandrel's reader runs one, and only other
/// lines are read in full, through [`MachineState::execute`], which is slower.
pub fn moves(text: &[u8], mut state: MachineState) -> impl Iterator<Item = Move> + '_ {
    let mut at = scan::text_start(text);
    std::iter::from_fn(move || {
        while at < text.len() {
            let rest = &text[at..];
            let plain = plain_move(rest).and_then(|m| Some((m, m.numbers()?)));
            let action = match plain {
                Some((m, axes)) => {
                    at += m.next_line(rest);
                    Action::Move(state.go(m.rapid, axes, None))
                }
                None => {
                    let line = scan::line_at(text, at);
                    at = line.end;
                    state.execute(line.code())
                }
            };
            if let Action::Move(step) = action {
                return Some(step);
            }
        }
        None
    })
}

/// A command's words after its first, by letter: the last value of each. Slicers never write a
/// word twice, and firmware differ over it; the last is what the fast paths find, reading a run
/// of moves from its end.
struct Values([f64; 26]);

impl Default for Values {
    fn default() -> Self {
        Values([f64::NAN; 26])
    }
}

impl Values {
    /// Keeps `value` for `letter` (an upper-case ASCII letter), in place of any before it.
    fn set(&mut self, letter: u8, value: f64) {
        self.0[(letter - b'A') as usize] = value;
    }

    fn get(&self, letter: u8) -> Option<f64> {
        Some(self.0[(letter - b'A') as usize]).filter(|v| !v.is_nan())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    Move(Move),
    /// `G10`
    FirmwareRetract,
    /// `G11`
    FirmwareUnretract,
    /// `T<n>`: the extruder switched to.
    ToolChange(u8),
    /// `M104`/`M109` with a temperature: for the extruder its `T` names, else the active one.
    Temperature {
        tool: u8,
        celsius: f64,
    },
    Other,
}

impl Default for MachineState {
    /// Marlin's state at power-on: absolute, at the origin.
    fn default() -> Self {
        MachineState {
            position: DVec3::ZERO,
            e: 0.0,
            relative_xyz: false,
            relative_e: false,
            retracted: false,
            feed: 1500.0,
            travel_feed: 6000.0,
            tool: 0,
        }
    }
}

impl MachineState {
    pub fn e_is_relative(&self) -> bool {
        self.relative_e || self.relative_xyz
    }

    /// Runs the code part of one line (no comment) and says what it did.
    pub fn execute(&mut self, code: &[u8]) -> Action {
        let mut words = scan::words(code);
        let Some((letter, number)) = words.next() else { return Action::Other };
        // The last value of each letter (a move has a handful), without allocating.
        let mut values = Values::default();
        for (letter, value) in words.filter(|(_, v)| v.is_finite()) {
            values.set(letter, value);
        }
        self.perform(letter, number, &values)
    }

    /// Runs a command whose words are read (a reader that finds a plain move's words its own way
    /// runs it with [`MachineState::go`]).
    fn perform(&mut self, letter: u8, number: f64, values: &Values) -> Action {
        let get = |axis: u8| values.get(axis);
        match (letter, number as i64) {
            (b'G', 0..=3) if number.fract() == 0.0 => {
                let center = match (get(b'I'), get(b'J'), get(b'R')) {
                    (_, _, Some(r)) => Some(ArcCenter::Radius(r)),
                    (None, None, None) => None,
                    (i, j, None) => Some(ArcCenter::Offset(glam::DVec2::new(i.unwrap_or(0.0), j.unwrap_or(0.0)))),
                };
                let arc = match number as u8 {
                    2 | 3 => center.map(|center| Arc { clockwise: number == 2.0, center }),
                    _ => None,
                };
                Action::Move(self.go(number == 0.0, [b'X', b'Y', b'Z', b'E', b'F'].map(get), arc))
            }
            (b'G', 10) => {
                self.retracted = true;
                Action::FirmwareRetract
            }
            (b'G', 11) => {
                self.retracted = false;
                Action::FirmwareUnretract
            }
            (b'G', 90) => {
                self.relative_xyz = false;
                Action::Other
            }
            (b'G', 91) => {
                self.relative_xyz = true;
                Action::Other
            }
            (b'G', 92) => {
                let p = self.position;
                self.position =
                    DVec3::new(get(b'X').unwrap_or(p.x), get(b'Y').unwrap_or(p.y), get(b'Z').unwrap_or(p.z));
                self.e = get(b'E').unwrap_or(self.e);
                Action::Other
            }
            (b'M', 82) => {
                self.relative_e = false;
                Action::Other
            }
            (b'M', 83) => {
                self.relative_e = true;
                Action::Other
            }
            (b'T', 0..=MAX_TOOL) if number.fract() == 0.0 => {
                self.tool = number as u8;
                Action::ToolChange(self.tool)
            }
            (b'M', 104 | 109) => match (get(b'S'), get(b'T')) {
                (Some(celsius), Some(t)) if (0.0..=MAX_TOOL as f64).contains(&t) && t.fract() == 0.0 => {
                    Action::Temperature { tool: t as u8, celsius }
                }
                (Some(celsius), None) => Action::Temperature { tool: self.tool, celsius },
                _ => Action::Other,
            },
            _ => Action::Other,
        }
    }

    /// Runs a `G0`–`G3` (`rapid` for `G0`) with its X, Y, Z, E and F: the one account of what a
    /// move does, for readers that find its words their own way too.
    pub fn go(&mut self, rapid: bool, [x, y, z, e, f]: [Option<f64>; 5], arc: Option<Arc>) -> Move {
        let before = *self;
        let target = |axis: Option<f64>, current: f64| match axis {
            Some(v) if before.relative_xyz => current + v,
            Some(v) => v,
            None => current,
        };
        let p = before.position;
        self.position = DVec3::new(target(x, p.x), target(y, p.y), target(z, p.z));
        if let Some(f) = f {
            self.feed = f;
            if rapid {
                self.travel_feed = f;
            }
        }
        // Absolute E is kept as written: adding the difference back would round it.
        let (extruded, e) = match e {
            Some(e) if before.e_is_relative() => (e, before.e + e),
            Some(e) => (e - before.e, e),
            None => (0.0, before.e),
        };
        self.e = e;
        let step = Move {
            arc,
            from: p,
            to: self.position,
            extruded,
            xy_given: x.is_some() || y.is_some(),
            z_given: z.is_some(),
        };
        if step.is_retraction() {
            self.retracted = true;
        } else if extruded > 0.0 {
            self.retracted = false;
        }
        step
    }
}

/// The largest gap between an arc and its chords, in mm.
const ARC_TOLERANCE_MM: f64 = 0.005;

/// The points after the start of a `G2`/`G3` in the plane, as chords within the tolerance.
fn flatten_arc(m: &Move, arc: Arc) -> Result<Vec<DVec3>, String> {
    let (from, to) = (m.from.truncate(), m.to.truncate());
    let center = match arc.center {
        ArcCenter::Offset(offset) => from + offset,
        ArcCenter::Radius(r) => {
            let chord = to - from;
            let half = chord.length() / 2.0;
            if half == 0.0 || r.abs() < half - 1e-9 {
                return Err(format!("the arc's radius {r} cannot span its chord of {:.4} mm", 2.0 * half));
            }
            let rise = (r * r - half * half).max(0.0).sqrt();
            // Marlin's convention: a positive R takes the shorter arc.
            let left = chord.perp() / (2.0 * half);
            let side = if arc.clockwise == (r > 0.0) { -1.0 } else { 1.0 };
            (from + to) / 2.0 + left * rise * side
        }
    };
    let radius = from.distance(center);
    if !(radius > 0.0 && radius.is_finite()) {
        return Err("the arc has no radius".into());
    }
    let (a0, a1) = ((from - center).to_angle(), (to - center).to_angle());
    let tau = std::f64::consts::TAU;
    let mut sweep = if arc.clockwise { -(a0 - a1).rem_euclid(tau) } else { (a1 - a0).rem_euclid(tau) };
    if sweep == 0.0 {
        sweep = if arc.clockwise { -tau } else { tau }; // a full circle
    }
    let step = 2.0 * (1.0 - (ARC_TOLERANCE_MM / radius).min(1.0)).acos();
    let n = ((sweep.abs() / step).ceil() as usize).clamp(1, 100_000);
    let mut points: Vec<DVec3> = (1..n)
        .map(|k| {
            let t = k as f64 / n as f64;
            let p = center + glam::DVec2::from_angle(a0 + sweep * t) * radius;
            p.extend(m.from.z + (m.to.z - m.from.z) * t)
        })
        .collect();
    points.push(m.to);
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every line run through the full reading: the reference for `moves`' fast path.
    fn every_line_in_full(text: &[u8], mut state: MachineState) -> Vec<Move> {
        let actions = scan::lines(text).map(|line| state.execute(line.code()));
        actions.filter_map(|action| if let Action::Move(step) = action { Some(step) } else { None }).collect()
    }

    /// Real slices' moves, from Cura and PrusaSlicer (absolute and relative E, firmware
    /// retraction, a raft), with LF and CRLF endings: the same moves each way, bit for bit.
    #[test]
    fn plain_moves_run_from_their_words_as_in_full() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");
        let mut compared = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "gcode") {
                continue;
            }
            let lf = std::fs::read(&path).unwrap();
            let crlf: Vec<u8> =
                lf.iter().flat_map(|&b| if b == b'\n' { vec![b'\r', b'\n'] } else { vec![b] }).collect();
            for text in [&lf, &crlf] {
                let fast: Vec<Move> = moves(text, MachineState::default()).collect();
                assert_eq!(fast, every_line_in_full(text, MachineState::default()), "{}", path.display());
                compared += fast.len();
            }
        }
        assert!(compared > 100_000, "{compared} moves");
    }
}
