//! The `;SETTING_3` block that Cura's GUI appends to a saved file: JSON holding the user's and the
//! quality's overrides as INI text. Only literal values are taken; `=formula` values are left out,
//! since evaluating them needs Cura's whole definition stack.

use std::collections::HashMap;

/// The settings a `;SETTING_3` block gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CuraSettings {
    /// Global, with the first extruder's overrides winning.
    pub merged: HashMap<String, String>,
    /// For each of the machine's extruders (Cura writes one stack each), global with that
    /// extruder's overrides winning.
    pub per_extruder: Vec<HashMap<String, String>>,
}

/// `joined` is the text of the `;SETTING_3 ` lines run together, still in Cura's escaping.
pub fn parse(joined: &str) -> CuraSettings {
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&unescape(joined)) else { return CuraSettings::default() };
    let global = json.get("global_quality").and_then(|v| v.as_str()).unwrap_or("");
    let extruders: Vec<&str> = json
        .get("extruder_quality")
        .and_then(|v| v.as_array())
        .map_or(Vec::new(), |e| e.iter().filter_map(|v| v.as_str()).collect());
    let stacked = |extruder: Option<&str>| {
        let mut settings = HashMap::new();
        for ini in [Some(global), extruder].into_iter().flatten() {
            read_values(ini, &mut settings);
        }
        settings
    };
    CuraSettings {
        merged: stacked(extruders.first().copied()),
        per_extruder: extruders.iter().map(|&ini| stacked(Some(ini))).collect(),
    }
}

/// The literal `[values]` of one INI stack into `settings`, over what is there. As Python's
/// configparser writes them, a value's further lines (a start code's) are indented.
fn read_values(ini: &str, settings: &mut HashMap<String, String>) {
    let mut in_values = false;
    let mut last: Option<String> = None;
    for raw in ini.lines() {
        let line = raw.trim();
        if let (true, Some(key)) = (raw.starts_with([' ', '\t']) && !line.is_empty(), &last) {
            if let Some(value) = settings.get_mut(key) {
                value.push('\n');
                value.push_str(line);
            }
            continue;
        }
        last = None;
        if line.starts_with('[') {
            in_values = line == "[values]";
        } else if let (true, Some((key, value))) = (in_values, line.split_once('=')) {
            let value = value.trim();
            if !value.starts_with('=') {
                settings.insert(key.trim().to_string(), value.to_string());
                last = Some(key.trim().to_string());
            }
        }
    }
}

/// Undoes GCodeWriter's escaping of backslash, newline and carriage return.
fn unescape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('r') => out.push('\r'),
            Some(other) => out.push(other),
            None => out.push('\\'),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn extruder_values_override_global_and_formulas_are_skipped() {
        let json = r#"{"global_quality": "[general]\\nversion = 4\\n[values]\\nlayer_height = 0.2\\nline_width = 0.5\\n", "extruder_quality": ["[values]\\nline_width = 0.4\\nspeed_print = =speed_wall * 2\\n", "[values]\\nmaterial_print_temperature = 230\\n"]}"#;
        let parsed = super::parse(json);
        let s = &parsed.merged;
        assert_eq!(s.get("layer_height").map(String::as_str), Some("0.2"));
        assert_eq!(s.get("line_width").map(String::as_str), Some("0.4"));
        assert!(!s.contains_key("speed_print") && !s.contains_key("version"));
        // Each extruder's stack: the global values under its own.
        let second = &parsed.per_extruder[1];
        assert_eq!(second.get("material_print_temperature").map(String::as_str), Some("230"));
        assert_eq!(second.get("line_width").map(String::as_str), Some("0.5"));
        assert!(!s.contains_key("material_print_temperature"));
    }
}
