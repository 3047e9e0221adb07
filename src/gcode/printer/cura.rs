//! Cura's machine and extruder definitions (`*.def.json`), resolved as CuraEngine resolves `-j`.

use super::{Printer, PrinterError};
use serde_json::{Map, Value};
use std::collections::HashMap;

/// One definition file's text, and what messages call it (its path).
#[derive(Debug, Clone)]
pub struct Definition {
    pub origin: String,
    pub text: String,
}

/// A machine as `conformal print --printer list` names it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Listing {
    pub id: String,
    pub name: String,
}

/// What definition `id`'s file says of itself for the list of printers: `None` for one Cura
/// does not offer (a base that printers inherit, an extruder, or an unreadable file).
///
/// ```
/// use conformal::gcode::printer::listing;
/// let ender = r#"{"name": "Creality Ender-3", "inherits": "creality_base", "metadata": {"visible": true}}"#;
/// assert_eq!(listing("creality_ender3", ender).unwrap().name, "Creality Ender-3");
/// assert!(listing("creality_base", r#"{"name": "Creawsome Base Printer", "metadata": {"visible": false}}"#).is_none());
/// ```
pub fn listing(id: &str, text: &str) -> Option<Listing> {
    let doc: Value = serde_json::from_str(text).ok()?;
    let metadata = doc.get("metadata");
    let visible = metadata.and_then(|m| m.get("visible")).and_then(Value::as_bool).unwrap_or(false);
    let machine = metadata.and_then(|m| m.get("type")).and_then(Value::as_str) != Some("extruder");
    (visible && machine).then(|| Listing {
        id: id.to_string(),
        name: doc.get("name").and_then(Value::as_str).unwrap_or(id).to_string(),
    })
}

/// The definitions from `id` up to the root, child first, each parsed.
fn chain(
    id: &str,
    lookup: &dyn Fn(&str) -> Option<Definition>,
    asked_by: &str,
) -> Result<Vec<(String, Value)>, PrinterError> {
    let mut chain: Vec<(String, Value)> = Vec::new();
    let mut next = id.to_string();
    loop {
        let Some(definition) = lookup(&next) else {
            return Err(match chain.last() {
                Some((origin, _)) => PrinterError::MissingParent { origin: origin.clone(), parent: next },
                None => PrinterError::MissingParent { origin: asked_by.to_string(), parent: next },
            });
        };
        let doc: Value = serde_json::from_str(&definition.text)
            .map_err(|e| PrinterError::Malformed { origin: definition.origin.clone(), detail: e.to_string() })?;
        if !doc.is_object() {
            return Err(PrinterError::Malformed {
                origin: definition.origin,
                detail: "it is not a JSON object".into(),
            });
        }
        let parent = match doc.get("inherits") {
            None => None,
            Some(Value::String(p)) => Some(p.clone()),
            Some(other) => {
                let detail = format!("its `inherits` is {other}, not a definition's id");
                return Err(PrinterError::Malformed { origin: definition.origin, detail });
            }
        };
        chain.push((definition.origin, doc));
        match parent {
            None => return Ok(chain),
            Some(p) if p == id || chain.len() > 64 => {
                let origin = chain.last().map(|(o, _)| o.clone()).unwrap_or_default();
                return Err(PrinterError::Cycle { origin, id: p });
            }
            Some(p) => next = p,
        }
    }
}

/// The settings down `chain` (child first): each file's setting tree's `default_value`s, then its
/// `overrides`' `default_value`s, the root's first so that each child's stand. A `value` formula
/// is Cura's front end's, and CuraEngine reads none.
fn settings(chain: &[(String, Value)]) -> HashMap<String, Value> {
    fn walk(tree: &Map<String, Value>, into: &mut HashMap<String, Value>) {
        for (key, node) in tree {
            if let Some(default) = node.get("default_value") {
                into.insert(key.clone(), default.clone());
            }
            if let Some(children) = node.get("children").and_then(Value::as_object) {
                walk(children, into);
            }
        }
    }
    let mut into = HashMap::new();
    for (_, doc) in chain.iter().rev() {
        if let Some(tree) = doc.get("settings").and_then(Value::as_object) {
            walk(tree, &mut into);
        }
        for (key, node) in doc.get("overrides").and_then(Value::as_object).into_iter().flatten() {
            if let Some(default) = node.get("default_value") {
                into.insert(key.clone(), default.clone());
            }
        }
    }
    into
}

/// A metadata entry, the child's over its parents'.
fn metadata<'a>(chain: &'a [(String, Value)], key: &str) -> Option<&'a Value> {
    chain.iter().find_map(|(_, doc)| doc.get("metadata")?.get(key))
}

impl Printer {
    /// Resolves machine definition `id`, and its extruders, by `lookup` (a definition's id to its
    /// file, from Cura's definition and extruder folders).
    ///
    /// ```
    /// use conformal::gcode::printer::{Definition, Printer};
    /// let files = [
    ///     ("fdmprinter", r#"{"name": "FFF", "settings": {"machine": {"children": {"machine_width": {"default_value": 100},
    ///         "machine_extruder_count": {"default_value": 1}}}}, "metadata": {"machine_extruder_trains": {"0": "fdmextruder"}}}"#),
    ///     ("fdmextruder", r#"{"name": "Extruder", "settings": {"machine": {"children": {"machine_nozzle_size": {"default_value": 0.4}}}}}"#),
    ///     ("my_printer", r#"{"name": "My Printer", "inherits": "fdmprinter", "overrides": {"machine_width": {"default_value": 235}}}"#),
    /// ];
    /// let lookup = |id: &str| files.iter().find(|f| f.0 == id).map(|f| Definition { origin: format!("{id}.def.json"), text: f.1.into() });
    /// let printer = Printer::from_cura("my_printer", &lookup).unwrap();
    /// assert_eq!((printer.name.as_str(), printer.number(None, "machine_width").unwrap()), ("My Printer", 235.0));
    /// assert_eq!(printer.number(Some(0), "machine_nozzle_size").unwrap(), 0.4);
    /// assert!(Printer::from_cura("not_there", &lookup).is_err());
    /// ```
    pub fn from_cura(id: &str, lookup: &dyn Fn(&str) -> Option<Definition>) -> Result<Printer, PrinterError> {
        let machine = chain(id, lookup, "--printer")?;
        let origin = machine[0].0.clone();
        let global = settings(&machine);
        let name = machine[0].1.get("name").and_then(Value::as_str).unwrap_or(id).to_string();
        let count_value = global.get("machine_extruder_count");
        let count = count_value.and_then(Value::as_u64).filter(|&c| (1..=16).contains(&c)).ok_or_else(|| {
            PrinterError::Setting {
                printer: id.to_string(),
                key: "machine_extruder_count".into(),
                value: count_value.map_or("missing".into(), |v| format!("`{v}`")),
                wanted: "a whole number of extruders from 1 to 16",
            }
        })?;
        let trains = metadata(&machine, "machine_extruder_trains").and_then(Value::as_object);
        let mut extruders = Vec::new();
        for position in 0..count as usize {
            let train = trains.and_then(|t| t.get(&position.to_string())).and_then(Value::as_str);
            let train = train.ok_or_else(|| PrinterError::MissingExtruder {
                origin: origin.clone(),
                position,
                id: "(none named in its machine_extruder_trains)".into(),
            })?;
            let extruder = chain(train, lookup, &origin).map_err(|e| match e {
                PrinterError::MissingParent { origin: o, parent } if parent == train => {
                    PrinterError::MissingExtruder { origin: o, position, id: parent }
                }
                other => other,
            })?;
            extruders.push(settings(&extruder));
        }
        Ok(Printer { id: id.to_string(), name, slicer: super::Slicer::Cura, global, extruders })
    }
}
