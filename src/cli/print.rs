//! `conformal print`: a whole print file onto a part already on the bed, its printer from a
//! Cura machine definition.

use super::args::{Definitions, Firmware, OnCollision, PrintArgs, PrinterListArgs, ProbePlanArgs};
use super::filter::tell;
use super::inputs::{parse_patterns, read_bytes, read_mesh};
use super::output::write_output;
use crate::gcode::printer::{Definition, Listing, Printer, frame::Clock, listing};
use crate::job::OnBed;
use crate::mesh::Frame;
use crate::mesh::register::{RegisterOptions, parse_probes};
use crate::{Error, Job};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Debian's cura package puts them here.
const DEBIAN_DEFINITIONS: [&str; 2] = ["/usr/share/cura/resources/definitions", "/usr/share/cura/resources/extruders"];

/// The folders to look in: `--definitions`', then CURA_ENGINE_SEARCH_PATH's (as CuraEngine
/// looks), else the definitions Cura keeps in the user's folder (the newest version's first:
/// where a printer's own definition, or a plugin's, is put) and Debian's.
fn folders(args: &Definitions) -> Vec<PathBuf> {
    let mut folders = args.definitions.clone();
    match std::env::var_os("CURA_ENGINE_SEARCH_PATH").filter(|v| !v.is_empty()) {
        Some(path) => folders.extend(std::env::split_paths(&path)),
        None => {
            let data = std::env::var_os("XDG_DATA_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")));
            let mut versions: Vec<PathBuf> = data
                .and_then(|d| std::fs::read_dir(d.join("cura")).ok())
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.path().join("definitions"))
                .filter(|p| p.is_dir())
                .collect();
            versions.sort_by_key(|v| std::cmp::Reverse(version_of(v)));
            folders.extend(versions);
            folders.extend(DEBIAN_DEFINITIONS.iter().map(PathBuf::from));
        }
    }
    folders
}

/// A Cura user folder's version (`…/cura/5.11/definitions`), as numbers for ordering.
fn version_of(definitions: &Path) -> Vec<u32> {
    let name =
        definitions.parent().and_then(Path::file_name).map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    name.split('.').map(|p| p.parse().unwrap_or(0)).collect()
}

/// Definition `id`'s file, from the first of `folders` that has it (an unreadable one counts, and
/// says so when it is parsed).
fn find(folders: &[PathBuf], id: &str) -> Option<Definition> {
    let path = folders.iter().map(|f| f.join(format!("{id}.def.json"))).find(|p| p.is_file())?;
    let origin = path.display().to_string();
    Some(match std::fs::read_to_string(&path) {
        Ok(text) => Definition { origin, text },
        Err(e) => Definition { origin: format!("{origin} ({e})"), text: String::new() },
    })
}

/// Every machine Cura offers in `folders`, by name; the first folder's where two have an id.
fn machines(folders: &[PathBuf]) -> Vec<Listing> {
    let mut seen = std::collections::BTreeMap::new();
    for folder in folders {
        let Ok(entries) = std::fs::read_dir(folder) else { continue };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(id) = name.strip_suffix(".def.json") else { continue };
            if seen.contains_key(id) {
                continue;
            }
            let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
            seen.insert(id.to_string(), listing(id, &text));
        }
    }
    let mut list: Vec<Listing> = seen.into_values().flatten().collect();
    list.sort_by(|a, b| a.name.to_lowercase().cmp(&b.name.to_lowercase()).then(a.id.cmp(&b.id)));
    list
}

/// `--printer list`.
pub fn list(args: &PrinterListArgs) -> Result<(), Error> {
    if args.printer != "list" {
        return Err(Error::Usage("--printer list takes no other flags but --definitions".into()));
    }
    let folders = folders(&args.definitions);
    let list = machines(&folders);
    if list.is_empty() {
        return Err(Error::Usage(format!("no Cura machine definitions in {}", shown(&folders))));
    }
    let width = list.iter().map(|l| l.id.len()).max().unwrap_or(0);
    let text: String = list.iter().map(|l| format!("{:width$}  {}\n", l.id, l.name)).collect();
    write_output(None, |w| w.write_all(text.as_bytes()))
}

fn shown(folders: &[PathBuf]) -> String {
    folders.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
}

/// The printer `--printer` names: a definition's file, or an id in the folders.
fn printer(name: &str, args: &Definitions) -> Result<Printer, Error> {
    let file = Path::new(name);
    if name.ends_with(".ini") {
        let text = std::fs::read_to_string(file).map_err(|source| Error::Io { path: name.to_string(), source })?;
        return Ok(Printer::from_prusa_ini(name, &text)?);
    }
    let mut folders = folders(args);
    let id = if name.ends_with(".json") || name.contains(std::path::MAIN_SEPARATOR) {
        if !file.is_file() {
            return Err(Error::Io { path: name.to_string(), source: std::io::ErrorKind::NotFound.into() });
        }
        // Its parents may sit beside it, as a user's own machine's do in Cura's folder.
        folders.insert(0, file.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf));
        let file_name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        file_name.strip_suffix(".def.json").unwrap_or(&file_name).to_string()
    } else {
        name.to_string()
    };
    if find(&folders, &id).is_none() {
        let asked = id.to_lowercase();
        let near: Vec<String> = machines(&folders)
            .into_iter()
            .filter(|l| l.id.contains(&asked) || asked.contains(&l.id) || l.name.to_lowercase().contains(&asked))
            .map(|l| l.id)
            .take(8)
            .collect();
        let hint = match near.is_empty() {
            true => "`conformal print --printer list` names those found".to_string(),
            false => format!("did you mean {}?", near.join(", ")),
        };
        return Err(Error::Usage(format!("no printer `{id}` in {}: {hint}", shown(&folders))));
    }
    Ok(Printer::from_cura(&id, &|id| find(&folders, id))?)
}

/// The clock's figures for `{time}`, `{date}` and `{day}`, in local time, as Cura's front end
/// fills them.
fn clock() -> Clock {
    let now = jiff::Zoned::now();
    Clock {
        time: now.strftime("%H:%M:%S").to_string(),
        date: now.strftime("%d-%m-%Y").to_string(),
        day: now.strftime("%a").to_string(),
    }
}

/// A print worked out: the job, the frame it goes in, and the printer.
pub struct PreparedPrint {
    pub job: Job,
    pub frame: crate::gcode::printer::PrintFrame,
    pub printer: Printer,
}

/// Reads the printer, the mesh and the probes, and works the print out, collisions handled as
/// `on_collision` says; prints the warnings and refuses a refused job as the filter does.
pub fn prepare(args: &PrintArgs, on_collision: OnCollision) -> Result<PreparedPrint, Error> {
    let started = Instant::now();
    let p = &args.job.projection;
    let patterns = parse_patterns(&p.pattern)?;
    if patterns.is_empty() {
        return Err(Error::Usage("give at least one --pattern SPEC (`conformal patterns` lists them)".into()));
    }
    Frame::new(p.direction)?;
    for (flag, celsius, least) in [("--temp", args.temp, 1.0), ("--bed-temp", args.bed_temp, 0.0)] {
        if let Some(c) = celsius.filter(|c| !(*c >= least && *c <= 500.0)) {
            return Err(Error::Usage(format!("{flag} must be from {least} to 500 °C, not {c}")));
        }
    }
    let mut printer = printer(&args.printer, &args.definitions)?;
    let tool = args.job.tool.unwrap_or(0);
    for (key, value) in &args.setting {
        printer.set(key, value);
    }
    if let Some(celsius) = args.temp {
        for key in ["material_print_temperature", "material_print_temperature_layer_0"] {
            printer.set_for(tool, key, &celsius.to_string())?;
        }
    }
    if let Some(celsius) = args.bed_temp {
        for key in ["material_bed_temperature", "material_bed_temperature_layer_0"] {
            printer.set(key, &celsius.to_string());
        }
    }
    if let Some(height) = args.job.layer_height {
        printer.set("layer_height", &height.to_string());
    }
    let frame = printer.frame(tool, &clock())?;
    let mesh = read_mesh(&p.mesh, p.object.as_deref())?;
    let mut options = args.job.options(format!("printer {}", printer.id), on_collision);
    options.mesh_on_bed = mesh.on_bed;
    options.tool = Some(tool);
    // The printer's own speed and line width, where the flags give none.
    let (speed, width) = printer.print_speed_and_width(tool);
    options.speed = args.job.speed.or(speed).unwrap_or(options.speed);
    options.line_width = options.line_width.or(width);
    let placed = match &args.register {
        Some(path) => {
            options.names.probes = path.display().to_string();
            let text = read_bytes(Some(path))?;
            let text = String::from_utf8_lossy(&text);
            let probes = parse_probes(&text).map_err(|e| Error::Usage(format!("probes {}: {e}", path.display())))?;
            OnBed::Probed { probes, fit: RegisterOptions { max_residual_mm: args.max_residual, near: args.near } }
        }
        None => OnBed::Turned(args.turn.unwrap_or(0.0)),
    };
    let job = Job::on_part(&frame, &mesh.mesh, &patterns, &options, &placed)?;
    let job = tell(job, &args.job, started)?;
    Ok(PreparedPrint { job, frame, printer })
}

/// How the probes fitted, in a line.
pub fn registration_line(report: &crate::job::Report) -> Option<String> {
    let fit = report.registration.as_ref()?;
    let [x, y, z] = report.offset;
    Some(format!(
        "the part is turned {:.2}° and offset X{x:.3} Y{y:.3} Z{z:.3} (±{:.3} mm, ±{:.2}°); the {} probes fit to {:.3} mm (root mean square), the worst, probe {}, to {:.3} mm",
        report.turn_deg.unwrap_or(0.0),
        fit.shift_sd_mm,
        fit.turn_sd_deg,
        fit.probes,
        fit.residual_mm,
        fit.worst_probe,
        fit.worst_mm
    ))
}

pub fn run(args: &PrintArgs) -> Result<(), Error> {
    let PreparedPrint { job, frame, .. } = prepare(args, args.job.on_collision)?;
    if let Some(line) = registration_line(job.report()) {
        eprintln!("conformal: {line}");
    }
    let mut file = Vec::new();
    job.write_print(&frame, &mut file)?;
    let p = &args.job.projection;
    write_output(p.output.as_deref(), |w| w.write_all(&file))?;
    if let Some(path) = &p.report {
        write_output(Some(path), |w| w.write_all(job.report().to_json().as_bytes()))?;
    }
    Ok(())
}

/// `conformal probe-plan`.
pub fn probe_plan(args: &ProbePlanArgs) -> Result<(), Error> {
    use crate::gcode::probe_plan::{self, PlanOptions};
    let printer = printer(&args.printer, &args.definitions)?;
    let mesh = read_mesh(&args.mesh, None)?.mesh;
    let options = PlanOptions {
        near: args.near,
        points: args.points,
        clearance: args.clearance,
        firmware: match args.firmware {
            Firmware::Marlin => probe_plan::Firmware::Marlin,
            Firmware::Klipper => probe_plan::Firmware::Klipper,
        },
        probe_offset: args.probe_offset,
        travel_speed: printer.number(None, "speed_travel").unwrap_or(120.0),
        bed: printer.bed(),
        home: args.home,
    };
    let plan = probe_plan::plan(&mesh, &options).map_err(|e| match e {
        probe_plan::PlanError::PointCount(_) => Error::Usage(e.to_string()),
        e => Error::Usage(format!("mesh {}: {e}", args.mesh.display())),
    })?;
    write_output(args.output.as_deref(), |w| w.write_all(plan.gcode.as_bytes()))
}
