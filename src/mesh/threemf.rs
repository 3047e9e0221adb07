//! 3MF, the project files slicers save: the plate's objects, each build item's transform
//! applied, so that the mesh comes out in the bed's coordinates, where the G-code prints it.
//!
//! A 3MF is a zip of XML parts. The model part (named by `_rels/.rels`, usually
//! `3D/3dmodel.model`) lists objects, each a mesh or components (other objects, perhaps in other
//! parts, as Bambu Studio and OrcaSlicer write them, with their own transforms), and the build:
//! the items on the plate, each an object and a transform. PrusaSlicer names its objects in
//! `Metadata/Slic3r_PE_model.config`; others with the object's `name`.

use super::{Mesh, Triangle};
use glam::{DMat4, DVec3, Vec3};
use std::collections::HashMap;
use std::io::Read;

/// No part of the archive is read beyond this, whatever its entry claims.
const MAX_PART_BYTES: u64 = 2 << 30;
/// Components nested deeper than this are a loop, or no real file's.
const MAX_DEPTH: usize = 32;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ThreeMfError {
    #[error("it is not a readable 3MF (zip) archive: {0}")]
    Zip(String),
    #[error("its part {part} says it holds {claimed} bytes, far more than its {stored} compressed bytes can make")]
    Oversized { part: String, claimed: u64, stored: u64 },
    #[error("its part {part} cannot be read: {why}")]
    Part { part: String, why: String },
    #[error("it has no 3D model part (no {0})")]
    NoModel(String),
    #[error("{part} is not well-formed XML: {why}")]
    Xml { part: String, why: String },
    #[error("{part}: {why}")]
    Model { part: String, why: String },
    #[error("its build has no items: nothing is on the plate")]
    EmptyBuild,
    #[error("no object on the plate is named or numbered `{wanted}`; it holds {found}")]
    NoSuchObject { wanted: String, found: String },
    #[error("its objects on the plate hold no triangles")]
    NoTriangles,
}

/// An object on the plate, as `--object` can name it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateObject {
    pub id: String,
    pub name: Option<String>,
}

/// What a 3MF holds on its plate.
#[derive(Debug, Clone, PartialEq)]
pub struct Plate {
    /// The chosen objects' triangles, in the bed's coordinates.
    pub mesh: Mesh,
    /// Every object on the plate, in build order.
    pub objects: Vec<PlateObject>,
}

fn model_error(part: &str, why: impl Into<String>) -> ThreeMfError {
    ThreeMfError::Model { part: part.to_string(), why: why.into() }
}

/// The archive's parts, read on demand, each within a bound.
struct Archive<'a> {
    zip: zip::ZipArchive<std::io::Cursor<&'a [u8]>>,
}

impl Archive<'_> {
    fn read(&mut self, name: &str) -> Result<Option<Vec<u8>>, ThreeMfError> {
        let name = name.trim_start_matches('/');
        let mut entry = match self.zip.by_name(name) {
            Ok(entry) => entry,
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => return Err(ThreeMfError::Part { part: name.to_string(), why: e.to_string() }),
        };
        let (claimed, stored) = (entry.size(), entry.compressed_size());
        // Deflate makes at most 1032 bytes of one.
        if claimed > stored.saturating_mul(1032).saturating_add(1024) || claimed > MAX_PART_BYTES {
            return Err(ThreeMfError::Oversized { part: name.to_string(), claimed, stored });
        }
        let mut bytes = Vec::with_capacity(claimed as usize);
        entry
            .by_ref()
            .take(claimed + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| ThreeMfError::Part { part: name.to_string(), why: e.to_string() })?;
        if bytes.len() as u64 != claimed {
            let why = format!("it gives {} bytes where its entry says {claimed}", bytes.len());
            return Err(ThreeMfError::Part { part: name.to_string(), why });
        }
        Ok(Some(bytes))
    }
}

/// A model part's objects by id: a mesh's triangles, or components.
#[derive(Default)]
struct Objects {
    meshes: HashMap<String, Vec<[DVec3; 3]>>,
    components: HashMap<String, Vec<Component>>,
    names: HashMap<String, String>,
}

struct Component {
    object: String,
    /// The part it lies in, if not the one that names it.
    path: Option<String>,
    transform: DMat4,
}

/// A 3MF transform, `m00 m01 m02 m10 m11 m12 m20 m21 m22 m30 m31 m32`: rows that a point's
/// row vector multiplies, the last one the translation.
fn transform(part: &str, text: Option<&str>) -> Result<DMat4, ThreeMfError> {
    let Some(text) = text else { return Ok(DMat4::IDENTITY) };
    let m: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| model_error(part, format!("a transform `{text}` is not 12 numbers")))?;
    if m.len() != 12 || m.iter().any(|v| !v.is_finite()) {
        return Err(model_error(part, format!("a transform `{text}` is not 12 finite numbers")));
    }
    Ok(DMat4::from_cols_array(&[
        m[0], m[1], m[2], 0.0, m[3], m[4], m[5], 0.0, m[6], m[7], m[8], 0.0, m[9], m[10], m[11], 1.0,
    ]))
}

fn unit_scale(part: &str, unit: Option<&str>) -> Result<f64, ThreeMfError> {
    Ok(match unit.unwrap_or("millimeter") {
        "micron" => 0.001,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "inch" => 25.4,
        "foot" => 304.8,
        "meter" => 1000.0,
        other => return Err(model_error(part, format!("its unit `{other}` is none of 3MF's"))),
    })
}

const PRODUCTION: &str = "http://schemas.microsoft.com/3dmanufacturing/production/2015/06";

/// A model part's objects, and its build items (object id, part, transform).
fn parse_model(part: &str, bytes: &[u8]) -> Result<(Objects, Vec<Component>), ThreeMfError> {
    let text =
        std::str::from_utf8(bytes).map_err(|e| ThreeMfError::Xml { part: part.to_string(), why: e.to_string() })?;
    let options = roxmltree::ParsingOptions { allow_dtd: false, nodes_limit: u32::MAX };
    let doc = roxmltree::Document::parse_with_options(text, options)
        .map_err(|e| ThreeMfError::Xml { part: part.to_string(), why: e.to_string() })?;
    let model = doc.root_element();
    if model.tag_name().name() != "model" {
        return Err(model_error(part, format!("its root is <{}>, not <model>", model.tag_name().name())));
    }
    let scale = unit_scale(part, model.attribute("unit"))?;
    let mut objects = Objects::default();
    let mut build = Vec::new();
    let number = |node: roxmltree::Node, name: &str| -> Result<f64, ThreeMfError> {
        let value = node.attribute(name).and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite());
        value.ok_or_else(|| {
            model_error(
                part,
                format!("a <{}> at byte {} has no number {name}", node.tag_name().name(), node.range().start),
            )
        })
    };
    for node in model.descendants().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "object" => {
                let id = node.attribute("id").ok_or_else(|| model_error(part, "an <object> has no id"))?.to_string();
                if let Some(name) = node.attribute("name") {
                    objects.names.insert(id.clone(), name.to_string());
                }
                let children = |tag: &'static str| node.descendants().filter(move |n| n.tag_name().name() == tag);
                if let Some(_mesh) = children("mesh").next() {
                    let vertices: Vec<DVec3> = children("vertex")
                        .map(|v| Ok(DVec3::new(number(v, "x")?, number(v, "y")?, number(v, "z")?) * scale))
                        .collect::<Result<_, ThreeMfError>>()?;
                    let corner = |t: roxmltree::Node, name: &str| -> Result<DVec3, ThreeMfError> {
                        let i = t.attribute(name).and_then(|v| v.parse::<usize>().ok());
                        i.and_then(|i| vertices.get(i).copied()).ok_or_else(|| {
                            model_error(
                                part,
                                format!(
                                    "a triangle at byte {} names vertex {name}={:?} of {}",
                                    t.range().start,
                                    t.attribute(name),
                                    vertices.len()
                                ),
                            )
                        })
                    };
                    let triangles = children("triangle")
                        .map(|t| Ok([corner(t, "v1")?, corner(t, "v2")?, corner(t, "v3")?]))
                        .collect::<Result<_, ThreeMfError>>()?;
                    objects.meshes.insert(id, triangles);
                } else {
                    let components = children("component")
                        .map(|c| {
                            let object = c
                                .attribute("objectid")
                                .ok_or_else(|| model_error(part, "a <component> has no objectid"))?
                                .to_string();
                            let path = c.attribute((PRODUCTION, "path")).map(str::to_string);
                            Ok(Component { object, path, transform: transform(part, c.attribute("transform"))? })
                        })
                        .collect::<Result<_, ThreeMfError>>()?;
                    objects.components.insert(id, components);
                }
            }
            "item" => {
                let object = node
                    .attribute("objectid")
                    .ok_or_else(|| model_error(part, "a build <item> has no objectid"))?
                    .to_string();
                let path = node.attribute((PRODUCTION, "path")).map(str::to_string);
                build.push(Component { object, path, transform: transform(part, node.attribute("transform"))? });
            }
            _ => {}
        }
    }
    Ok((objects, build))
}

/// The parts read so far, by name.
struct Parts<'a> {
    archive: Archive<'a>,
    parsed: HashMap<String, Objects>,
}

impl Parts<'_> {
    fn objects(&mut self, part: &str) -> Result<&Objects, ThreeMfError> {
        let part = part.trim_start_matches('/').to_string();
        if !self.parsed.contains_key(&part) {
            let bytes = self.archive.read(&part)?.ok_or_else(|| ThreeMfError::Part {
                part: part.clone(),
                why: "a component names it, and it is not in the archive".into(),
            })?;
            let (objects, _) = parse_model(&part, &bytes)?;
            self.parsed.insert(part.clone(), objects);
        }
        Ok(&self.parsed[&part])
    }

    /// `object` of `part`, its triangles put through `to_bed`, into `out`.
    fn gather(
        &mut self,
        part: &str,
        object: &str,
        to_bed: DMat4,
        depth: usize,
        out: &mut Vec<Triangle>,
    ) -> Result<(), ThreeMfError> {
        if depth > MAX_DEPTH {
            return Err(model_error(part, format!("its components nest more than {MAX_DEPTH} deep (a loop?)")));
        }
        let objects = self.objects(part)?;
        if let Some(triangles) = objects.meshes.get(object) {
            let bed = |p: DVec3| to_bed.transform_point3(p).as_vec3();
            out.extend(triangles.iter().map(|t| Triangle(t.map(bed))));
            return Ok(());
        }
        let Some(components) = objects.components.get(object) else {
            return Err(model_error(part, format!("no object has id {object}")));
        };
        let components: Vec<(String, String, DMat4)> = components
            .iter()
            .map(|c| (c.path.clone().unwrap_or_else(|| part.to_string()), c.object.clone(), c.transform))
            .collect();
        for (path, id, transform) in components {
            self.gather(&path, &id, to_bed * transform, depth + 1, out)?;
        }
        Ok(())
    }
}

/// The model part `_rels/.rels` names, or the usual one.
fn model_part(archive: &mut Archive) -> Result<String, ThreeMfError> {
    const USUAL: &str = "3D/3dmodel.model";
    let Some(rels) = archive.read("_rels/.rels")? else { return Ok(USUAL.into()) };
    let text = String::from_utf8_lossy(&rels);
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| ThreeMfError::Xml { part: "_rels/.rels".into(), why: e.to_string() })?;
    let target = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "Relationship")
        .find(|n| n.attribute("Type").is_some_and(|t| t.ends_with("/3dmodel")))
        .and_then(|n| n.attribute("Target"));
    Ok(target.unwrap_or(USUAL).trim_start_matches('/').to_string())
}

/// PrusaSlicer's object names, from its own config part.
fn prusa_names(archive: &mut Archive) -> HashMap<String, String> {
    let Ok(Some(config)) = archive.read("Metadata/Slic3r_PE_model.config") else { return HashMap::new() };
    let text = String::from_utf8_lossy(&config);
    let Ok(doc) = roxmltree::Document::parse(&text) else { return HashMap::new() };
    let objects = doc.descendants().filter(|n| n.tag_name().name() == "object");
    let name_of = |o: roxmltree::Node| {
        let name = o.children().find(|m| m.attribute("type") == Some("object") && m.attribute("key") == Some("name"));
        Some((o.attribute("id")?.to_string(), name?.attribute("value")?.to_string()))
    };
    objects.filter_map(name_of).collect()
}

/// Reads a 3MF's plate: every build item, or those of the object `wanted` names (its name or
/// its id), in the bed's coordinates.
///
/// ```
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let file = std::fs::read("tests/fixtures/ridge_turned_prusa.3mf")?;
/// let plate = conformal::mesh::read_3mf(&file, None)?;
/// assert_eq!(plate.objects[0].name.as_deref(), Some("ridge.stl"));
/// // PrusaSlicer set it down on the bed, its centre at X100 Y120.
/// let bounds = plate.mesh.bounds().unwrap();
/// assert!(bounds.min.z.abs() < 1e-4 && (bounds.center().x - 100.0).abs() < 1e-3);
/// # Ok(())
/// # }
/// ```
pub fn read_3mf(bytes: &[u8], wanted: Option<&str>) -> Result<Plate, ThreeMfError> {
    let zip = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| ThreeMfError::Zip(e.to_string()))?;
    let mut archive = Archive { zip };
    let main = model_part(&mut archive)?;
    let model = archive.read(&main)?.ok_or_else(|| ThreeMfError::NoModel(main.clone()))?;
    let (objects, build) = parse_model(&main, &model)?;
    if build.is_empty() {
        return Err(ThreeMfError::EmptyBuild);
    }
    let mut names = prusa_names(&mut archive);
    names.extend(objects.names.iter().map(|(k, v)| (k.clone(), v.clone())));
    let plate: Vec<PlateObject> = build
        .iter()
        .map(|item| PlateObject { id: item.object.clone(), name: names.get(&item.object).cloned() })
        .collect();
    let chosen: Vec<&Component> = match wanted {
        None => build.iter().collect(),
        Some(w) => build
            .iter()
            .zip(&plate)
            .filter(|(_, o)| o.id == w || o.name.as_deref() == Some(w))
            .map(|(item, _)| item)
            .collect(),
    };
    if chosen.is_empty() {
        let found = plate
            .iter()
            .map(|o| format!("{} ({})", o.id, o.name.as_deref().unwrap_or("no name")))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(ThreeMfError::NoSuchObject { wanted: wanted.unwrap_or_default().to_string(), found });
    }
    let mut parts = Parts { archive, parsed: HashMap::from([(main.clone(), objects)]) };
    let mut triangles = Vec::new();
    for item in chosen {
        let part = item.path.clone().unwrap_or_else(|| main.clone());
        parts.gather(&part, &item.object, item.transform, 0, &mut triangles)?;
    }
    let read = triangles.len();
    triangles.retain(|t| !t.is_degenerate() && t.0.iter().all(|v: &Vec3| v.is_finite()));
    if triangles.is_empty() {
        return Err(ThreeMfError::NoTriangles);
    }
    Ok(Plate { mesh: Mesh { degenerate_dropped: read - triangles.len(), triangles }, objects: plate })
}
