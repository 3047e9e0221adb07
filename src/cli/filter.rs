//! The filter: mandrel G-code in, mandrel plus conformal layers out.

use super::args::{FilterArgs, JobFlags, OnCollision, OutputFormat};
use super::copy_ahead::{self, LayersAhead};
use super::inputs::{Bytes, display, parse_patterns, read_gcode, read_mesh};
use super::output::{PendingFile, write_output};
use super::preview;
use crate::gcode::Mandrel;
use crate::gcode::binary::{self, BinaryGcode};
use crate::job::report::Laps;
use crate::mesh::Frame;
use crate::{Error, Job};
use std::fs::File;
use std::path::Path;
use std::time::Instant;

/// The job and the G-code's text it was worked out on (and a binary file's own bytes and blocks).
pub struct Prepared {
    pub file: Bytes,
    pub binary: Option<(Bytes, BinaryGcode)>,
    pub job: Job,
}

pub fn run(args: &FilterArgs) -> Result<(), Error> {
    let target = match (args.in_place, args.input.as_deref(), args.job.projection.output.as_deref()) {
        (false, _, output) => output,
        (true, Some(input), None) if input != Path::new("-") => Some(input),
        (true, _, Some(_)) => return Err(Error::Usage("--in-place rewrites INPUT, so it takes no --output".into())),
        (true, _, None) => return Err(Error::Usage("--in-place needs the G-code file to rewrite as INPUT".into())),
    };
    if args.job.projection.pattern.is_empty() {
        return Err(Error::Usage("give at least one --pattern SPEC (`conformal patterns` lists them)".into()));
    }
    let started = Instant::now();
    // From a file to a file, the mandrel's layers are written into the output by the G-code
    // reader as it finishes each stretch of them (see `copy_ahead`), and the rest around them
    // once the job is worked out; otherwise the whole file is written from the bytes read.
    let target = target.filter(|t| *t != Path::new("-"));
    // Only a regular file (or none yet) is written beside and renamed over; `write_output`
    // writes straight into a device or a pipe.
    let regular_target = target.filter(|t| std::fs::metadata(t).map_or(true, |m| m.is_file()));
    let input = args.input.as_deref().filter(|p| *p != Path::new("-"));
    // A pipe named as the input (`<(…)`) is read once, by the job, into memory, and written from
    // there: only a regular file can give its bytes again for the rest of the output.
    let input = input.filter(|p| std::fs::metadata(p).is_ok_and(|m| m.is_file()));
    // Binary G-code is decoded whole before the job starts, and written block by block after it.
    let input = input.filter(|p| !starts_binary(p) && args.output_format != Some(OutputFormat::Binary));
    let file_to_file = regular_target.zip(input).and_then(|(target, input)| {
        let pending = PendingFile::create(target).ok()?; // a target that cannot be made is reported below
        Some((pending, input))
    });
    // Writing is timed from the end of the preparation (the layers written ahead are part of
    // reading the G-code).
    let (job, copied, mut laps) = match file_to_file {
        Some((mut pending, input)) => {
            let replaces = pending.replaces_a_file();
            let ahead = LayersAhead::new(pending.file(), replaces);
            let job = prepare(args, args.job.on_collision, &|file, range| ahead.pass(file, range))?;
            let in_place = ahead.in_place();
            (job, Some((pending, input, in_place)), Laps::start())
        }
        None => (prepare(args, args.job.on_collision, &|_, _| {})?, None, Laps::start()),
    };
    let Prepared { file, binary, mut job } = job;
    let combined = job.combined().expect("patterns were given");
    let binary_out = args.output_format.map_or(binary.is_some(), |f| f == OutputFormat::Binary);
    let written = match copied {
        Some((mut pending, input, ahead)) => {
            let mut source = File::open(input).map_err(|source| Error::Io { path: display(Some(input)), source })?;
            if !source.metadata().is_ok_and(|m| m.len() == file.len() as u64) {
                return Err(pending.error(std::io::Error::other("the G-code changed while it was read")));
            }
            copy_ahead::write_combined(pending.file(), &mut source, &file, combined, ahead)
                .map_err(|e| pending.error(e))?;
            pending.persist()
        }
        None => match &binary {
            Some((original, blocks)) if binary_out => {
                write_output(target, |w| blocks.write_combined(original, &file, combined, w))
            }
            None if binary_out => write_output(target, |w| {
                // Made whole, as libbgcode's converter makes a text file binary.
                let mut text = Vec::with_capacity(file.len() + (1 << 20));
                combined.write_to(&file, &mut text)?;
                w.write_all(&binary::from_text(&text).map_err(std::io::Error::other)?)
            }),
            _ => write_output(target, |w| combined.write_to(&file, w)),
        },
    };
    let t = &mut job.report_mut().timings;
    laps.lap(&mut t.write_s);
    written?;
    t.total_s = started.elapsed().as_secs_f64();
    if args.job.verbose {
        eprintln!("conformal: {}", t.line());
    }
    if let Some(path) = &args.job.projection.report {
        write_output(Some(path), |w| w.write_all(job.report().to_json().as_bytes()))?;
    }
    Ok(())
}

/// Whether the file starts as binary G-code does (an unreadable one is reported when it is read).
fn starts_binary(path: &Path) -> bool {
    let mut magic = [0; 4];
    File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok_and(|()| BinaryGcode::is_binary(&magic))
}

/// Reads the inputs and works the job out, handing on each stretch of the G-code to `pass` as
/// soon as it is read (the filter writes the mandrel's layers out from there); prints the job's
/// warnings, draws the preview if asked, and refuses a refused job once its report is written.
pub fn prepare(
    args: &FilterArgs,
    on_collision: OnCollision,
    pass: &(dyn Fn(&[u8], std::ops::Range<usize>) + Sync),
) -> Result<Prepared, Error> {
    let started = Instant::now();
    let p = &args.job.projection;
    let patterns = parse_patterns(&p.pattern)?;
    Frame::new(p.direction)?;
    let input = args.input.as_deref();
    let decoding = Instant::now();
    let gcode = read_gcode(input)?;
    // A binary file's decoding is part of reading its G-code (a text file's is mapped).
    let decode_s = if gcode.binary.is_some() { decoding.elapsed().as_secs_f64() } else { 0.0 };
    let file = gcode.text;
    let mut laps = Laps::start();
    let mut read_mesh_s = 0.0;
    let mesh = read_mesh(&p.mesh, p.object.as_deref()).map_err(|mesh_error| {
        // Told G-code first: a file that is no mandrel says so before its mesh does.
        match Mandrel::read(&file) {
            Err(source) => Error::Gcode { path: display(input), source },
            Ok(_) => mesh_error,
        }
    })?;
    laps.lap(&mut read_mesh_s);
    let mut options = args.options(on_collision);
    options.mesh_on_bed = mesh.on_bed;
    let mesh = mesh.mesh;
    let mut job = Job::new_passing(&file, &mesh, &patterns, &options, &|range| pass(&file, range))?;
    job.report_mut().timings.read_mesh_s = read_mesh_s;
    job.report_mut().timings.read_gcode_s += decode_s;
    let job = tell(job, &args.job, started)?;
    Ok(Prepared { file, binary: gcode.binary, job })
}

/// Prints the job's warnings, draws the preview if asked, and refuses a refused job once its
/// report is written.
pub fn tell(mut job: Job, args: &JobFlags, started: Instant) -> Result<Job, Error> {
    let p = &args.projection;
    for warning in job.warnings().iter().filter(|w| args.verbose || !w.is_detail()) {
        eprintln!("conformal: {}: {warning}", warning.kind());
    }
    if let Some(path) = &p.preview {
        let mut report = std::mem::take(job.report_mut());
        let drawn = preview::write(path, &job.scene(), &mut report);
        *job.report_mut() = report;
        drawn?;
    }
    if let Some(refusal) = job.refusal() {
        // The report holds the full list the message points to: a refused job still writes it,
        // with the time its stages took up to the refusal.
        let refusal = Error::Collision(refusal.to_string());
        if let Some(path) = &p.report {
            job.report_mut().timings.total_s = started.elapsed().as_secs_f64();
            write_output(Some(path), |w| w.write_all(job.report().to_json().as_bytes()))?;
        }
        return Err(refusal);
    }
    Ok(job)
}
