//! Switching to the pattern's extruder before the block and back after it, the way the mandrel's
//! slicer switches: Cura's `T`, extruder end and start code, standby temperature and switch
//! retraction; PrusaSlicer's `toolchange_gcode`, filament end and start code and toolchange
//! retraction. The slicers' placeholders are filled here, and any this cannot fill is refused, since
//! a printer reads `S{material_print_temperature}` as `S0`.

use super::emit::Wipe;
use super::extruders::{Extruder, ToolCount};
use super::mandrel::{Dialect, Mandrel, Retraction};
use glam::DVec2;

/// One step of a switch, for the writer, which keeps E and the retraction.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    Line(String),
    /// Retract the active extruder until its filament is this far back, at this feed (mm/min).
    RetractTo(f64, f64),
    /// Push the active extruder's filament forward by `undo`, the retraction it stands at, and
    /// `extra` (mm), at `feed` (mm/min): unretracted after.
    Prime {
        undo: f64,
        extra: f64,
        feed: f64,
    },
    /// The new extruder counts E afresh (`G92 E0` in absolute mode).
    ResetE,
    /// Up to the travel height, where the switch can move the head freely.
    Lift,
    /// The extruder now active retracts so between paths.
    Retracts(Retraction, Option<Wipe>),
}

/// The switch to the pattern's extruder and, where the end code expects the mandrel's, back.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolSwitch {
    pub from: u8,
    pub to: u8,
    pub to_temperature: f64,
    /// Added to the block's coordinates: the walls' nozzle offset less the pattern's, where the
    /// slicer offsets coordinates per extruder.
    pub shift: DVec2,
    pub switch_in: Vec<Step>,
    /// Empty where the mandrel's end code does not use the active extruder.
    pub switch_out: Vec<Step>,
    /// A line put into the mandrel where its elapsed time is the preheat's before the block: the
    /// new extruder heats while the mandrel prints.
    pub preheat: Option<(usize, String)>,
}

/// Why a switch cannot be written.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SwitchError {
    #[error("it has no extruder T{tool}: {tools}")]
    NoSuchTool { tool: u8, tools: ToolCount },
    #[error("it does not say T{0}'s print temperature: give --tool-temp")]
    NoTemperature(u8),
    #[error("its {code} uses `{placeholder}`, which conformal cannot fill")]
    Placeholder { code: &'static str, placeholder: String },
    #[error("--preheat must be a positive number of seconds, not {0}")]
    BadPreheat(f64),
    #[error(
        "--preheat needs the print's elapsed time, which Cura writes as `;TIME_ELAPSED:` at each layer's end, and it has none"
    )]
    NoElapsedTime,
}

/// The figures a switch is made from.
pub struct SwitchPlan<'a> {
    pub mandrel: &'a Mandrel,
    pub to: u8,
    pub to_temperature: Option<f64>,
    /// The height the block's first layer prints at, for `[layer_z]`.
    pub layer_z: f64,
    /// The mandrel's bytes.
    pub gcode: &'a [u8],
    /// Start heating the new extruder this long before the block (s).
    pub preheat_s: Option<f64>,
}

impl SwitchPlan<'_> {
    /// The switch, or `None` when the pattern prints with the mandrel's own extruder.
    pub fn make(&self) -> Result<Option<ToolSwitch>, SwitchError> {
        let mandrel = self.mandrel;
        let count = mandrel.tool_count();
        if self.to as usize >= count.count {
            return Err(SwitchError::NoSuchTool { tool: self.to, tools: count });
        }
        let from = mandrel.state.tool;
        if self.to == from {
            return Ok(None);
        }
        let (old, new) = (mandrel.extruder(from), mandrel.extruder(self.to));
        let temperature = self.to_temperature.or(new.print_temperature).ok_or(SwitchError::NoTemperature(self.to))?;
        let walls = mandrel.extruder(mandrel.tools.walls.unwrap_or(from));
        let fill = |code: &'static str, text: &str, previous: u8, next: u8| {
            fill_placeholders(mandrel, code, text, previous, next, self.layer_z)
        };
        let (start_code, end_code) = code_names(mandrel.dialect);
        let codes = |old: &Extruder, new: &Extruder| -> Result<Vec<Step>, SwitchError> {
            let mut steps = Vec::new();
            let (previous, next) = (old.tool, new.tool);
            if let Some(code) = &old.end_code {
                steps.extend(lines(&fill(end_code, code, previous, next)?));
            }
            match mandrel.dialect {
                Dialect::Cura => steps.push(Step::Line(format!("T{next}"))),
                Dialect::PrusaSlicer => {
                    let custom = mandrel.settings.get("toolchange_gcode").map(|c| prusa_string(c)).unwrap_or_default();
                    let filled = fill("toolchange_gcode", &custom, previous, next)?;
                    let switches =
                        filled.lines().any(|l| l.split(';').next().unwrap_or("").trim() == format!("T{next}"));
                    steps.extend(lines(&filled));
                    if !switches {
                        steps.push(Step::Line(format!("T{next}")));
                    }
                }
            }
            if let Some(code) = &new.start_code {
                steps.extend(lines(&fill(start_code, code, previous, next)?));
            }
            let (retraction, wipe) = mandrel.retracts(next);
            steps.push(Step::Retracts(retraction, wipe));
            steps.push(Step::ResetE);
            Ok(steps)
        };
        let prime_feed = |e: &Extruder| e.switch_retraction.1;
        let mut switch_in = vec![
            Step::Line(format!("M104 T{} S{}", self.to, celsius(temperature))),
            Step::RetractTo(old.switch_retraction.0, old.switch_retraction.1),
            Step::Lift,
        ];
        if let Some(standby) = old.standby_temperature {
            switch_in.push(Step::Line(format!("M104 T{from} S{}", celsius(standby))));
        }
        switch_in.extend(codes(&old, &new)?);
        switch_in.push(Step::Line(format!("M109 T{} S{}", self.to, celsius(temperature))));
        // A tool the mandrel switched away from was retracted by its switch retraction; one it
        // never used is loaded to the nozzle.
        let used = mandrel.tools.seen & (1 << self.to) != 0;
        let undo = if used { new.switch_retraction.0 } else { 0.0 };
        switch_in.push(Step::Prime { undo, extra: new.extra_prime, feed: prime_feed(&new) });
        let mandrel_end = &String::from_utf8_lossy(&self.gcode[mandrel.insertion..]);
        let mut switch_out = Vec::new();
        if uses_the_active_tool(mandrel_end) {
            switch_out.push(Step::RetractTo(new.switch_retraction.0, new.switch_retraction.1));
            switch_out.push(Step::Lift);
            switch_out.push(Step::Line(format!("M104 T{} S0", self.to)));
            switch_out.extend(codes(&new, &old)?);
            if let (Some(_), Some(celsius_back)) = (old.standby_temperature, old.print_temperature) {
                let wait = if moves_filament(mandrel_end) { "M109" } else { "M104" };
                switch_out.push(Step::Line(format!("{wait} T{from} S{}", celsius(celsius_back))));
            }
            switch_out.push(Step::Prime { undo: old.switch_retraction.0, extra: 0.0, feed: prime_feed(&old) });
        }
        let preheat = match self.preheat_s {
            Some(seconds) if !(seconds > 0.0 && seconds.is_finite()) => return Err(SwitchError::BadPreheat(seconds)),
            Some(seconds) => {
                let at = preheat_at(self.gcode, mandrel, mandrel.elapsed_s - seconds)?;
                Some((at, format!("M104 T{} S{} ; conformal: preheat for the pattern", self.to, celsius(temperature))))
            }
            None => None,
        };
        Ok(Some(ToolSwitch {
            from,
            to: self.to,
            to_temperature: temperature,
            shift: walls.nozzle_offset - new.nozzle_offset,
            switch_in,
            switch_out,
            preheat,
        }))
    }
}

/// Where the mandrel has printed until `elapsed` seconds, by its `;TIME_ELAPSED:` lines: just
/// after the last that is no later, as Cura's own preheating starts; at the first layer where even
/// the first is later.
fn preheat_at(gcode: &[u8], mandrel: &Mandrel, elapsed: f64) -> Result<usize, SwitchError> {
    const MARK: &[u8] = b";TIME_ELAPSED:";
    let before = &gcode[..mandrel.insertion];
    let mut found = false;
    for at in memchr::memmem::rfind_iter(before, MARK) {
        found = true;
        let end = memchr::memchr(b'\n', &before[at..]).map_or(before.len(), |n| at + n + 1);
        let value = std::str::from_utf8(&before[at + MARK.len()..end]).ok().and_then(|v| v.trim().parse::<f64>().ok());
        if value.is_some_and(|v| v <= elapsed) {
            return Ok(end);
        }
    }
    match (found, super::mandrel::first_layer_marker(gcode)) {
        (true, Some(marker)) => Ok(marker + 1),
        _ => Err(SwitchError::NoElapsedTime),
    }
}

/// What the slicer calls an extruder's start and end code, for messages and placeholders.
fn code_names(dialect: Dialect) -> (&'static str, &'static str) {
    match dialect {
        Dialect::Cura => ("machine_extruder_start_code", "machine_extruder_end_code"),
        Dialect::PrusaSlicer => ("start_filament_gcode", "end_filament_gcode"),
    }
}

fn celsius(value: f64) -> String {
    format!("{}", (value * 10.0).round() / 10.0)
}

fn lines(code: &str) -> Vec<Step> {
    code.lines().map(|l| Step::Line(l.trim_end().to_string())).collect()
}

/// A PrusaSlicer config string as the printer gets it: `\n` a newline, `\\` a backslash.
pub fn prusa_string(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    let mut chars = value.chars();
    while let Some(c) = chars.next() {
        match (c, c == '\\') {
            (_, true) => match chars.next() {
                Some('n') => out.push('\n'),
                Some('r') => out.push('\r'),
                Some(other) => out.push(other),
                None => out.push('\\'),
            },
            (c, false) => out.push(c),
        }
    }
    out
}

/// Whether an end code acts on the active extruder: moves its filament, or sets a temperature or
/// flow without naming the extruder.
fn uses_the_active_tool(code: &str) -> bool {
    moves_filament(code)
        || commands(code).any(|words| {
            matches!(words.first().map(String::as_str), Some("M104" | "M109" | "M221" | "M900"))
                && !words.iter().any(|w| w.starts_with('T'))
        })
}

fn moves_filament(code: &str) -> bool {
    commands(code).any(|words| match words[0].as_str() {
        "G10" | "G11" => true,
        "G0" | "G1" | "G2" | "G3" => words.iter().any(|w| w.starts_with('E')),
        _ => false,
    })
}

/// Each line's words, upper-cased, without its comment.
fn commands(code: &str) -> impl Iterator<Item = Vec<String>> + '_ {
    code.lines()
        .map(|l| l.split(';').next().unwrap_or("").split_whitespace().map(str::to_ascii_uppercase).collect::<Vec<_>>())
        .filter(|w| !w.is_empty())
}

/// The slicer's placeholders in `text`: PrusaSlicer's `[name]` and `{name}` (with an index,
/// `{temperature[next_extruder]}`, and a sum, `{layer_z+2}`) and Cura's `{name}`, filled from
/// the switch's figures and the file's settings.
fn fill_placeholders(
    mandrel: &Mandrel,
    code: &'static str,
    text: &str,
    previous: u8,
    next: u8,
    layer_z: f64,
) -> Result<String, SwitchError> {
    // An extruder's own code is about that extruder; the toolchange code's current one is
    // the one it leaves.
    let own = if code.ends_with("start_code") || code.starts_with("start_") { next } else { previous };
    let variable = |name: &str| -> Option<String> {
        let name = name.trim();
        let (base, index) = match name.split_once('[') {
            Some((base, rest)) => (base.trim(), Some(rest.strip_suffix(']')?.trim())),
            None => (name, None),
        };
        let tool_of = |index: &str| match index {
            "next_extruder" => Some(next),
            "current_extruder" => Some(own),
            "previous_extruder" => Some(previous),
            n => n.parse().ok(),
        };
        let scalar = match base {
            "next_extruder" => Some(next.to_string()),
            "current_extruder" | "extruder_nr" => Some(own.to_string()),
            "previous_extruder" => Some(previous.to_string()),
            "layer_z" | "toolchange_z" | "max_layer_z" => Some(format!("{layer_z:.3}")),
            _ => None,
        };
        match (scalar, index) {
            (Some(value), None) => Some(value),
            (None, Some(index)) => mandrel.extruder_value(tool_of(index)?, base),
            // Cura's extruder code reads its own extruder's settings.
            (None, None) => mandrel
                .extruder_value(own, base)
                .filter(|_| mandrel.dialect == Dialect::Cura)
                .or_else(|| mandrel.settings.get(base).filter(|v| !v.contains(',')).cloned()),
            (Some(_), Some(_)) => None,
        }
    };
    let evaluate = |inside: &str| -> Option<String> {
        let split = inside.rfind(['+', '-', '*', '/']).filter(|&i| i > 0);
        match split {
            Some(i) => {
                let (left, right) = (variable(&inside[..i])?, inside[i + 1..].trim().parse::<f64>().ok()?);
                let left: f64 = left.trim().parse().ok()?;
                let value = match &inside[i..=i] {
                    "+" => left + right,
                    "-" => left - right,
                    "*" => left * right,
                    _ => left / right,
                };
                Some(format!("{}", (value * 1000.0).round() / 1000.0))
            }
            None => variable(inside),
        }
    };
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(open) = rest.find(['{', '[']) {
        out.push_str(&rest[..open]);
        let close = if rest.as_bytes()[open] == b'{' { '}' } else { ']' };
        let Some(length) = rest[open + 1..].find(close) else {
            out.push_str(&rest[open..]);
            rest = "";
            break;
        };
        let inside = &rest[open + 1..open + 1 + length];
        // A `[` inside braces belongs to an index; a bracket in a comment is no placeholder.
        let whole = &rest[open..open + 2 + length];
        let in_comment = out.rsplit('\n').next().unwrap_or("").contains(';');
        match evaluate(inside) {
            Some(value) => out.push_str(&value),
            None if in_comment && close == ']' => out.push_str(whole),
            None => return Err(SwitchError::Placeholder { code, placeholder: whole.to_string() }),
        }
        rest = &rest[open + 2 + length..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_end_code_uses_the_active_tool_when_it_moves_filament_or_heats_unnamed() {
        assert!(uses_the_active_tool("G1 E-2 F2700 ; retract"));
        assert!(uses_the_active_tool("M104 S0 ;hotend off"));
        assert!(!uses_the_active_tool("M104 T0 S0\nM104 T1 S0\nG28 X0\nM84"));
        assert!(!uses_the_active_tool("; M104 S0 in a comment\nG1 X0 Y200 F3000"));
        assert!(moves_filament("G10"));
    }

    #[test]
    fn prusa_strings_unescape() {
        assert_eq!(prusa_string(r"; a\nG1 Z{layer_z+2}\\n"), "; a\nG1 Z{layer_z+2}\\n");
    }
}
