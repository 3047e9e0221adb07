//! The `{placeholders}` of a Cura machine's start and end code, expanded as Cura's front end
//! expands them before it hands the code to CuraEngine (StartSliceJob's GcodeStartEndFormatter):
//! `{key}` takes the setting from the default extruder's stack, `{key, N}` from extruder N's, and
//! `{{` and `}}` stand for braces.

use super::Printer;

/// What the front end adds to the settings a placeholder may name: the clock's (given by the
/// caller, for the library reads none), and renamed settings.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Clock {
    /// `%H:%M:%S`, `%d-%m-%Y` and the day's three letters, as Cura writes them.
    pub time: String,
    pub date: String,
    pub day: String,
}

/// A placeholder that names no setting, or a brace left open: Cura would leave the code as it is,
/// and a printer would read the braces as garbage.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{placeholder}` is not a placeholder this tool expands (a setting's name, `{{key, N}}` in Cura's code, `[key]` and `{{key[N]}}` in PrusaSlicer's, whose conditions and arithmetic are not read): write its value out, or give the setting with --setting KEY=VALUE"
)]
pub struct Unexpanded {
    pub placeholder: String,
}

/// `code` with its placeholders replaced by extruder `tool`'s settings (the global ones where the
/// extruder has none).
///
/// ```
/// # use conformal::gcode::printer::{Definition, Printer};
/// # let files = [("fdmprinter", r#"{"name": "FFF", "settings": {"m": {"children": {"machine_depth": {"default_value": 235},
/// #     "machine_extruder_count": {"default_value": 1}, "material_print_temperature": {"default_value": 210.0}}}},
/// #     "metadata": {"machine_extruder_trains": {"0": "fdmextruder"}}}"#), ("fdmextruder", r#"{"name": "E"}"#)];
/// # let lookup = |id: &str| files.iter().find(|f| f.0 == id).map(|f| Definition { origin: id.into(), text: f.1.into() });
/// let printer = Printer::from_cura("fdmprinter", &lookup).unwrap();
/// let clock = conformal::gcode::printer::frame::Clock::default();
/// let code = conformal::gcode::printer::frame::expand("G1 Y{machine_depth} ; {{ {print_temperature, 0} }}", &printer, 0, &clock);
/// assert_eq!(code.unwrap(), "G1 Y235 ; { 210.0 }");
/// ```
pub fn expand(code: &str, printer: &Printer, tool: u8, clock: &Clock) -> Result<String, Unexpanded> {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find(['{', '}']) {
        out.push_str(&rest[..at]);
        let brace = rest.as_bytes()[at];
        let after = &rest[at + 1..];
        if after.as_bytes().first() == Some(&brace) {
            out.push(brace as char);
            rest = &after[1..];
            continue;
        }
        let open_error = || Unexpanded { placeholder: rest[at..].lines().next().unwrap_or_default().to_string() };
        if brace == b'}' {
            return Err(open_error());
        }
        let end = after.find('}').ok_or_else(open_error)?;
        let field = &after[..end];
        let value =
            token(field, printer, tool, clock).ok_or_else(|| Unexpanded { placeholder: format!("{{{field}}}") })?;
        out.push_str(&value);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// One placeholder's value: `key` or `key, N`.
fn token(field: &str, printer: &Printer, tool: u8, clock: &Clock) -> Option<String> {
    let (key, extruder) = match field.split_once(',') {
        Some((key, n)) => (key.trim(), n.trim().parse::<u8>().ok()?),
        None => (field.trim(), tool),
    };
    let renamed = match key {
        "print_bed_temperature" => "material_bed_temperature",
        "print_temperature" => "material_print_temperature",
        "travel_speed" => "speed_travel",
        "initial_extruder_nr" => return Some(tool.to_string()),
        "time" => return Some(clock.time.clone()),
        "date" => return Some(clock.date.clone()),
        "day" => return Some(clock.day.clone()),
        other => other,
    };
    printer.value(Some(extruder), renamed).map(super::python_text)
}

/// Whether the start code (its comments left out) names one of `settings` in a placeholder, as
/// Cura's front end asks before it lets CuraEngine heat the bed or the nozzle ahead of it.
pub fn names_any(start_code: &str, settings: &[&str]) -> bool {
    start_code.lines().map(|line| line.split(';').next().unwrap_or_default()).any(|code| {
        let mut rest = code;
        while let Some(at) = rest.find('{') {
            rest = &rest[at + 1..];
            let Some(end) = rest.find('}') else { break };
            let field = &rest[..end];
            let (key, extruder) = field.split_once(',').map_or((field, None), |(k, n)| (k, Some(n)));
            // `\{(name)(,\s?\w+)?\}`: no space before the comma or inside the name.
            let extruder_ok = extruder.is_none_or(|n| {
                let n = n.strip_prefix(char::is_whitespace).unwrap_or(n);
                !n.is_empty() && n.chars().all(|c| c.is_alphanumeric() || c == '_')
            });
            if settings.contains(&key) && extruder_ok {
                return true;
            }
        }
        false
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_code_outside_comments_counts_for_the_prepend_rule() {
        let bed = ["material_bed_temperature", "material_bed_temperature_layer_0"];
        assert!(names_any("M190 S{material_bed_temperature_layer_0}\n", &bed));
        assert!(names_any("M190 S{material_bed_temperature, 0}\n", &bed));
        assert!(names_any("M190 S{material_bed_temperature,initial_extruder_nr}", &bed));
        assert!(!names_any("G28 ; heats to {material_bed_temperature}\n", &bed));
        assert!(!names_any("M190 S{material_bed_temperature , 0}\n", &bed));
        assert!(!names_any("M104 S{material_print_temperature}\n", &bed));
    }
}
