//! The `;SETTING_3` block that Cura's GUI appends to a saved file: JSON holding the user's and the
//! quality's overrides as INI text. Only literal values are taken; `=formula` values are left out,
//! since evaluating them needs Cura's whole definition stack.

use std::collections::HashMap;

/// Settings by key, extruder overrides winning over global ones. `joined` is the text of the
/// `;SETTING_3 ` lines run together, still in Cura's escaping.
pub fn parse(joined: &str) -> HashMap<String, String> {
    let mut settings = HashMap::new();
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&unescape(joined)) else { return settings };
    let global = json.get("global_quality").and_then(|v| v.as_str());
    let extruders = json.get("extruder_quality").and_then(|v| v.as_array());
    let first_extruder = extruders.and_then(|e| e.first()).and_then(|v| v.as_str());
    for ini in [global, first_extruder].into_iter().flatten() {
        let mut in_values = false;
        for line in ini.lines() {
            let line = line.trim();
            if line.starts_with('[') {
                in_values = line == "[values]";
            } else if let (true, Some((key, value))) = (in_values, line.split_once('=')) {
                let value = value.trim();
                if !value.starts_with('=') {
                    settings.insert(key.trim().to_string(), value.to_string());
                }
            }
        }
    }
    settings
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
        let json = r#"{"global_quality": "[general]\\nversion = 4\\n[values]\\nlayer_height = 0.2\\nline_width = 0.5\\n", "extruder_quality": ["[values]\\nline_width = 0.4\\nspeed_print = =speed_wall * 2\\n"]}"#;
        let s = super::parse(json);
        assert_eq!(s.get("layer_height").map(String::as_str), Some("0.2"));
        assert_eq!(s.get("line_width").map(String::as_str), Some("0.4"));
        assert!(!s.contains_key("speed_print") && !s.contains_key("version"));
    }
}
