//! The machine's extruders as the file tells of them: how many there are, and each one's figures
//! for printing and for switching to it, from the slicer's own settings (Cura's `;SETTING_3`
//! stacks, one per extruder; PrusaSlicer's config block, whose per-extruder values are lists).

use super::emit::Wipe;
use super::mandrel::{Dialect, Mandrel, Retraction};
use glam::DVec2;

/// Retraction when the mandrel's file shows none.
const FALLBACK_RETRACTION: Retraction = Retraction { length: 5.0, feed: 2700.0, firmware: false };

/// Cura's default `material_standby_temperature` (fdmprinter.def.json), for a file whose settings
/// do not change it.
const CURA_STANDBY_C: f64 = 150.0;
/// Cura's default switch retraction: `machine_heat_zone_length`, 16 mm, at 20 mm/s.
const CURA_SWITCH_RETRACTION: (f64, f64) = (16.0, 20.0);
/// PrusaSlicer's default `retract_length_toolchange` and `retract_speed`.
const PRUSA_SWITCH_RETRACTION: (f64, f64) = (10.0, 40.0);

/// How many extruders the machine has, as far as the file shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ToolCount {
    pub count: usize,
    /// The file states the count; otherwise it only shows at least `count`.
    pub exact: bool,
    /// What says so, for messages.
    pub told_by: &'static str,
}

impl std::fmt::Display for ToolCount {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let (n, last) = (self.count, self.count - 1);
        match (self.exact, n) {
            (false, 1) => write!(f, "{} name no extruder but T0", self.told_by),
            (true, _) => write!(f, "{} gives {n} extruder{} (T0–T{last})", self.told_by, if n == 1 { "" } else { "s" }),
            (false, _) => {
                write!(f, "{} show at least {n} extruders (T0–T{last}), and nothing gives more", self.told_by)
            }
        }
    }
}

/// One extruder's figures, as the slicer set them; `None` where the file does not say.
#[derive(Debug, Clone, PartialEq)]
pub struct Extruder {
    pub tool: u8,
    /// Its settings' print temperature, else Griffin's `;EXTRUDER_TRAIN.n.INITIAL_TEMPERATURE:`,
    /// else the highest the mandrel's own `M104`/`M109` set it to.
    pub print_temperature: Option<f64>,
    /// What the slicer leaves it at while another prints; `None` where it keeps it hot.
    pub standby_temperature: Option<f64>,
    pub filament_diameter: Option<f64>,
    /// The nozzle's offset from the first, as the slicer subtracts it from the coordinates (zero
    /// where the firmware applies it).
    pub nozzle_offset: DVec2,
    /// How far it retracts before a switch away from it, and at what feed (mm/min).
    pub switch_retraction: (f64, f64),
    /// Pushed beyond the switch retraction when it primes again.
    pub extra_prime: f64,
    /// Its own retraction between paths, where the settings give it.
    pub retraction: Option<Retraction>,
    /// PrusaSlicer's `wipe`: the retraction is made moving back along the path just printed,
    /// the share `retract_before_wipe` of it first, in place.
    pub wipe: Option<f64>,
    /// The slicer's code for switching to it and away from it (Cura's extruder start and end
    /// code, PrusaSlicer's filament start and end code), placeholders not yet filled.
    pub start_code: Option<String>,
    pub end_code: Option<String>,
}

impl Mandrel {
    /// Takes `settings` of each extruder, `(extruder, key, value)` in Cura's names, over the
    /// file's; a stack the file lacks starts from its global settings.
    pub fn take_extruder_settings(&mut self, settings: &[(u8, String, String)]) {
        if self.dialect != Dialect::Cura {
            return;
        }
        for (tool, key, value) in settings {
            while self.extruder_settings.len() <= *tool as usize {
                self.extruder_settings.push(self.settings.clone());
            }
            self.extruder_settings[*tool as usize].insert(key.clone(), value.clone());
        }
        if !settings.is_empty() {
            self.extruder_settings_told_by = "its settings with those given";
        }
    }

    /// How extruder `tool` retracts between paths: the mandrel's own extruder as the file does,
    /// another by its settings where they give its figures; and whether it wipes, as
    /// PrusaSlicer's `wipe`.
    pub fn retracts(&self, tool: u8) -> (Retraction, Option<Wipe>) {
        let observed = self.retraction.filter(|r| r.firmware || r.length > 0.0);
        let own = self.extruder(tool);
        // The file's own retractions for the tool it ran; its settings where it made none (a
        // print's frame, with nothing printed yet) or for another tool.
        let retraction =
            if tool == self.state.tool { observed.or(own.retraction) } else { own.retraction.or(observed) };
        // PrusaSlicer wipes at 0.8 of its travel speed.
        let wipe = own.wipe.map(|before| Wipe { before, feed: 0.8 * self.state.travel_feed });
        (retraction.unwrap_or(FALLBACK_RETRACTION), wipe)
    }

    /// The machine's extruders: stated by the settings where the file has them, else at least
    /// those its `T` commands name (CuraEngine writes a `T` only for a machine of several).
    ///
    /// ```
    /// let root = env!("CARGO_MANIFEST_DIR");
    /// let file = std::fs::read(format!("{root}/examples/saddle.gcode")).unwrap();
    /// let tools = conformal::gcode::Mandrel::read(&file).unwrap().tool_count();
    /// assert_eq!((tools.count, tools.exact), (1, false));
    /// ```
    pub fn tool_count(&self) -> ToolCount {
        let named = 64 - self.tools.seen.leading_zeros() as usize;
        // Bambu Studio's and OrcaSlicer's `T` picks a filament, of which a nozzle may feed
        // several (from an AMS), so their filament list counts the tools; PrusaSlicer's lists
        // have a value for each extruder.
        let listed = [
            ("filament_diameter", "its filament_diameter setting"),
            ("nozzle_diameter", "its nozzle_diameter setting"),
        ]
        .into_iter()
        .find_map(|(key, told_by)| Some((self.settings.get(key)?, told_by)));
        match self.dialect {
            Dialect::Cura if !self.extruder_settings.is_empty() => {
                ToolCount { count: self.extruder_settings.len(), exact: true, told_by: self.extruder_settings_told_by }
            }
            Dialect::PrusaSlicer if let Some((list, told_by)) = listed => {
                ToolCount { count: list.split(',').count(), exact: true, told_by }
            }
            Dialect::Cura if named > 0 => ToolCount { count: named.max(2), exact: false, told_by: "its T commands" },
            _ => ToolCount { count: named.max(1), exact: false, told_by: "its T commands and settings" },
        }
    }

    /// A value for one extruder: its own Cura stack, or its place in a PrusaSlicer list (the
    /// first where the list is shorter, as PrusaSlicer reads it).
    pub fn extruder_value(&self, tool: u8, key: &str) -> Option<String> {
        match self.dialect {
            Dialect::Cura => self.extruder_settings.get(tool as usize).and_then(|s| s.get(key)).cloned(),
            Dialect::PrusaSlicer => {
                let list = self.settings.get(key)?;
                let values = if list.trim_start().starts_with('"') { quoted_list(list) } else { plain_list(list) };
                values.get(tool as usize).or(values.first()).cloned()
            }
        }
    }

    fn extruder_number(&self, tool: u8, key: &str) -> Option<f64> {
        self.extruder_value(tool, key)?.trim().parse::<f64>().ok().filter(|v| v.is_finite())
    }

    /// Extruder `tool`'s figures.
    pub fn extruder(&self, tool: u8) -> Extruder {
        let number = |key: &str| self.extruder_number(tool, key);
        let hottest = self.tools.hottest.get(&tool).copied().filter(|&c| c > 0.0);
        let firmware = self.retraction.is_some_and(|r| r.firmware);
        let retraction = |length: Option<f64>, speed: Option<f64>| {
            Some(Retraction { length: length?, feed: speed? * 60.0, firmware })
                .filter(|r| r.length > 0.0 && r.feed > 0.0)
        };
        let (print, standby, diameter, offset, switch, extra, start, end, own, wipe) = match self.dialect {
            Dialect::Cura => {
                let offsets_in_coords = self
                    .extruder_value(tool, "machine_use_extruder_offset_to_offset_coords")
                    .or_else(|| self.settings.get("machine_use_extruder_offset_to_offset_coords").cloned());
                let offset = match offsets_in_coords.as_deref() {
                    Some("False" | "false") => DVec2::ZERO,
                    _ => DVec2::new(
                        number("machine_nozzle_offset_x").unwrap_or(0.0),
                        number("machine_nozzle_offset_y").unwrap_or(0.0),
                    ),
                };
                let amount = number("switch_extruder_retraction_amount").unwrap_or(CURA_SWITCH_RETRACTION.0);
                let speed = number("switch_extruder_retraction_speed")
                    .or(number("switch_extruder_retraction_speeds"))
                    .unwrap_or(CURA_SWITCH_RETRACTION.1);
                (
                    number("material_print_temperature"),
                    Some(number("material_standby_temperature").unwrap_or(CURA_STANDBY_C)),
                    number("material_diameter"),
                    offset,
                    (amount, speed * 60.0),
                    number("switch_extruder_extra_prime_amount").unwrap_or(0.0),
                    self.extruder_value(tool, "machine_extruder_start_code"),
                    self.extruder_value(tool, "machine_extruder_end_code"),
                    retraction(
                        number("retraction_amount"),
                        number("retraction_retract_speed").or(number("retraction_speed")),
                    ),
                    None,
                )
            }
            Dialect::PrusaSlicer => {
                let temperature = number("temperature");
                let ooze = self.settings.get("ooze_prevention").is_some_and(|v| v == "1");
                let delta = number("standby_temperature_delta").unwrap_or(-5.0);
                let offset = self.extruder_value(tool, "extruder_offset").and_then(|o| {
                    let (x, y) = o.split_once('x')?;
                    Some(DVec2::new(x.trim().parse().ok()?, y.trim().parse().ok()?))
                });
                let amount = number("retract_length_toolchange").unwrap_or(PRUSA_SWITCH_RETRACTION.0);
                let speed = number("retract_speed").unwrap_or(PRUSA_SWITCH_RETRACTION.1);
                (
                    temperature,
                    ooze.then(|| temperature.map(|t| t + delta)).flatten(),
                    number("filament_diameter"),
                    offset.unwrap_or(DVec2::ZERO),
                    (amount, speed * 60.0),
                    number("retract_restart_extra_toolchange").unwrap_or(0.0),
                    self.extruder_value(tool, "start_filament_gcode"),
                    self.extruder_value(tool, "end_filament_gcode"),
                    retraction(number("retract_length"), number("retract_speed")),
                    (self.extruder_value(tool, "wipe").as_deref() == Some("1")).then(|| {
                        let before = self.extruder_value(tool, "retract_before_wipe").unwrap_or_default();
                        before.trim().trim_end_matches('%').parse::<f64>().map_or(0.0, |p| (p / 100.0).clamp(0.0, 1.0))
                    }),
                )
            }
        };
        let header = self
            .extruder_trains
            .iter()
            .find(|t| t.tool == tool && t.key == "INITIAL_TEMPERATURE")
            .map(|t| t.value.value)
            .filter(|c| *c > 0.0);
        Extruder {
            tool,
            print_temperature: print.or(header).or(hottest),
            standby_temperature: standby,
            filament_diameter: diameter,
            nozzle_offset: offset,
            switch_retraction: switch,
            extra_prime: extra,
            retraction: own,
            wipe,
            start_code: start.filter(|c| !c.trim().is_empty()),
            end_code: end.filter(|c| !c.trim().is_empty()),
        }
    }
}

fn plain_list(list: &str) -> Vec<String> {
    list.split(',').map(|v| v.trim().to_string()).collect()
}

/// PrusaSlicer's list of strings, `"a";"b"`, each with `\n`, `\"` and `\\` escaped.
fn quoted_list(list: &str) -> Vec<String> {
    let mut values = Vec::new();
    let mut chars = list.trim().chars();
    while let Some(c) = chars.next() {
        if c != '"' {
            continue;
        }
        let mut value = String::new();
        while let Some(c) = chars.next() {
            match c {
                '"' => break,
                '\\' => match chars.next() {
                    Some('n') => value.push('\n'),
                    Some('r') => value.push('\r'),
                    Some(other) => value.push(other),
                    None => {}
                },
                c => value.push(c),
            }
        }
        values.push(value);
    }
    values
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prusa_lists_are_read_per_extruder_and_fall_back_to_the_first() {
        assert_eq!(quoted_list(r#""; one\nG1 E1";"two \"q\"""#), ["; one\nG1 E1", "two \"q\""]);
        assert_eq!(plain_list("210, 235"), ["210", "235"]);
    }
}
