//! `conformal inspect`: what the filter would do with these arguments, computed the same way and
//! said in words, with nothing written but the optional report.

use super::args::{FilterArgs, OnCollision, PrintArgs};
use super::filter::prepare;
use super::inputs::display;
use super::output::write_output;
use super::print::PreparedPrint;
use crate::Error;
use crate::job::report::MandrelReport;
use std::fmt::Write as _;

pub fn run(args: &FilterArgs) -> Result<(), Error> {
    if args.in_place || args.job.projection.output.is_some() {
        return Err(Error::Usage("inspect writes no G-code: it takes neither --in-place nor --output".into()));
    }
    // Inspecting is for finding problems: collisions are reported, not refused (unless skipped).
    let mode = if args.job.on_collision == OnCollision::Skip { OnCollision::Skip } else { OnCollision::Warn };
    let prepared = prepare(args, mode, &|_, _| {})?;
    let job = &prepared.job;
    let (r, m) = (job.report(), job.mandrel());
    let mut out = String::new();
    let mut say = |label: &str, text: String| {
        let _ = writeln!(out, "{label:<10} {text}");
    };
    let mandrel = r.mandrel.clone().unwrap_or_else(|| MandrelReport::of(m, &prepared.file));
    say(
        "G-code",
        format!(
            "{}{}: {:?} conventions, flavor {}, {} extrusion{}, {} layers{}",
            display(args.input.as_deref()),
            if prepared.binary.is_some() { " (binary G-code)" } else { "" },
            m.dialect,
            if m.flavor.is_empty() { "unstated" } else { &m.flavor },
            mandrel.extrusion,
            if m.volumetric { " (volumetric, mm³)" } else { "" },
            mandrel.layers,
            if m.raft { " on a raft" } else { "" }
        ),
    );
    for (label, text) in extruders(m, r, "the mandrel ends on") {
        say(label, text);
    }
    say(
        "insertion",
        format!(
            "before line {} (byte {}{}): the end of the last layer",
            mandrel.insertion_line,
            mandrel.insertion_byte,
            if prepared.binary.is_some() { " of the text libbgcode's converter makes of it" } else { "" }
        ),
    );
    say(
        "mesh",
        format!(
            "{}: {} triangles ({} degenerate left out)",
            args.job.projection.mesh.display(),
            r.triangles,
            r.degenerate_triangles
        ),
    );
    let [x, y, z] = r.offset;
    say("placement", format!("offset {x:.3},{y:.3},{z:.3} ({})", r.offset_source));
    match (r.fit_misfit, r.fit_samples, r.fit_residual_mm) {
        (Some(misfit), Some(samples), Some(residual)) => {
            say("fit", format!("{misfit} of {samples} outer-wall points off the mesh; RMS residual {residual:.3} mm"))
        }
        _ => say("fit", "not checked: the G-code has no outer walls".into()),
    }
    the_job(job, &mut say);
    if let Some(path) = &args.job.projection.report {
        write_output(Some(path), |w| w.write_all(r.to_json().as_bytes()))?;
    }
    write_output(None, |w| w.write_all(out.as_bytes()))
}

/// `inspect --printer`: what `print` would do with these arguments, in words.
pub fn run_print(args: &PrintArgs) -> Result<(), Error> {
    if args.job.projection.output.is_some() {
        return Err(Error::Usage("inspect writes no G-code: it takes no --output".into()));
    }
    let mode = if args.job.on_collision == OnCollision::Skip { OnCollision::Skip } else { OnCollision::Warn };
    let PreparedPrint { job, frame, printer } = super::print::prepare(args, mode)?;
    let r = job.report();
    let m = job.mandrel();
    let mut out = String::new();
    let mut say = |label: &str, text: String| {
        let _ = writeln!(out, "{label:<10} {text}");
    };
    let bed = r.bed.map_or("unknown".to_string(), |b| {
        format!("{:.0} × {:.0} × {:.0} mm", b.max[0] - b.min[0], b.max[1] - b.min[1], b.max[2] - b.min[2])
    });
    say("printer", format!("{} ({}): flavor {}, bed {bed}", printer.id, printer.name, frame.flavor));
    for (label, text) in extruders(m, r, "the print starts on") {
        say(label, text);
    }
    let start = frame.text[..frame.insertion].lines().count();
    say("frame", format!("{start} lines of heating and start code before the pattern, the end code after it"));
    say("mesh", format!("{}: {} triangles", args.job.projection.mesh.display(), r.triangles));
    let [x, y, z] = r.offset;
    say(
        "placement",
        format!("offset {x:.3},{y:.3},{z:.3}, turned {:.2}° ({})", r.turn_deg.unwrap_or(0.0), r.offset_source),
    );
    if let Some(line) = super::print::registration_line(r) {
        say("fit", line);
    }
    the_job(&job, &mut say);
    if let Some(path) = &args.job.projection.report {
        write_output(Some(path), |w| w.write_all(r.to_json().as_bytes()))?;
    }
    write_output(None, |w| w.write_all(out.as_bytes()))
}

/// What the filter's and the print's inspections both say: the print's figures, the patterns,
/// the head and the layers.
fn the_job(job: &crate::Job, say: &mut impl FnMut(&str, String)) {
    let r = job.report();
    let s = job.settings().expect("inspect refuses nothing");
    say(
        "print",
        format!(
            "layer height {} mm, line width {} mm, filament {} mm, {} mm/s, travels at Z {:.3}",
            s.layer_height, s.line_width, s.filament_diameter, s.speed_mm_s, s.travel_z
        ),
    );
    if r.patterns.is_empty() {
        say("pattern", "none given (--pattern SPEC to see its projection)".into());
    }
    for spec in &r.patterns {
        say("pattern", spec.clone());
    }
    if !r.patterns.is_empty() {
        say("points", format!("{} cast, {} missed the mesh, {} paths printed", r.points, r.missed, r.paths));
    }
    if let (Some(head), Some(slope)) = (r.head, r.slope) {
        say(
            "head",
            format!(
                "cone {}° to {} mm, then {} mm of radius to {} mm: {} points meet the mandrel or too steep a slope; slopes up to {:.1}° (limit {:.1}°)",
                head.cone_deg,
                head.cone_height,
                head.radius,
                head.height,
                r.collision_count,
                slope.max_deg,
                slope.limit_deg
            ),
        );
    }
    if let (Some(layers), Some(extrusions), Some(filament), Some(time)) =
        (r.layers, r.extrusions, r.filament_mm, r.print_time_s)
    {
        say("layers", format!("{layers} new, {extrusions} extrusions, {filament:.1} mm of filament, {time:.0} s"));
    }
    if let (Some(t), Some(n), false) = (r.travel, r.naive_travel, r.patterns.is_empty()) {
        say(
            "travel",
            format!(
                "{:.1} mm and {} retractions ({:.1} mm and {} in the patterns' own order)",
                t.length_mm, t.retractions, n.length_mm, n.retractions
            ),
        );
    }
}

/// The file's extruders, each with its figures, and the switch to the pattern's, if any.
fn extruders(m: &crate::gcode::Mandrel, r: &crate::job::report::Report, on: &str) -> Vec<(&'static str, String)> {
    let tools = m.tool_count();
    let each: Vec<String> = (0..tools.count as u8)
        .map(|t| {
            let e = m.extruder(t);
            let heat = e.print_temperature.map_or("temperature unknown".to_string(), |c| format!("{c} °C"));
            let filament = e.filament_diameter.map_or(String::new(), |d| format!(", {d} mm filament"));
            format!("T{t} {heat}{filament}")
        })
        .collect();
    let mut lines = vec![("extruders", format!("{tools}; {on} T{}: {}", m.state.tool, each.join(", ")))];
    if let Some(tool) = &r.tool {
        let back = if tool.switches_back { ", and back for the end code" } else { "" };
        let text = format!(
            "the patterns print with T{} at {} °C, switching from T{}{back}",
            tool.tool, tool.temperature, tool.from
        );
        lines.push(("tool", text));
    }
    if let Some([dx, dy, dz]) = r.idle_nozzle {
        lines.push(("idle", format!("the other nozzle is checked {dx},{dy},{dz} mm from the printing one's tip")));
    }
    lines
}
