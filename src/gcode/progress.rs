//! `M73` progress: a printer shows the file's own percentages and minutes left, so lines before
//! the pattern are told of the time it adds, and the pattern's layers get lines of their own.

use super::mandrel::{HeaderField, Mandrel, Progress};

/// The letters of a mode's percent and minutes left, and where a line gives them.
type Mode = (char, char, fn(&Progress) -> (Option<&HeaderField>, Option<&HeaderField>));

/// Normal mode, and PrusaSlicer's silent mode.
const MODES: [Mode; 2] = [
    ('P', 'R', |p| (p.percent.as_ref(), p.remaining_min.as_ref())),
    ('Q', 'S', |p| (p.silent_percent.as_ref(), p.silent_remaining_min.as_ref())),
];

/// The whole print's seconds in each mode: the file's estimate where it states one
/// (PrusaSlicer's, Cura's), else what its first progress line says is left, in whole minutes.
fn total_s(mandrel: &Mandrel, mode: usize) -> Option<f64> {
    let stated = match mode {
        0 => mandrel.prusa_stats.times.first().or(mandrel.time.first()),
        _ => mandrel.prusa_stats.times.get(1),
    };
    let first_left = mandrel.progress.iter().find_map(|p| (MODES[mode].2)(p).1).map(|f| f.value * 60.0);
    stated.map(|f| f.value).or(first_left)
}

/// How the pattern's `block_s` seconds change the progress lines before the insertion: the
/// time done stays, so each percentage shrinks by total / (total + block), to the nearest; the minutes left
/// grow by the block's. Each is (range, new text).
pub fn rewritten(mandrel: &Mandrel, block_s: f64) -> Vec<(std::ops::Range<usize>, String)> {
    let mut changes = Vec::new();
    for (mode, (_, _, fields)) in MODES.iter().enumerate() {
        let Some(total) = total_s(mandrel, mode) else { continue };
        for line in mandrel.progress.iter().filter(|p| p.line_start < mandrel.insertion) {
            let (percent, remaining) = fields(line);
            if let Some(p) = percent {
                let scaled = (p.value * total / (total + block_s)).round();
                changes.push((p.value_range.clone(), format!("{}", scaled.clamp(0.0, 100.0) as i64)));
            }
            if let Some(r) = remaining {
                changes
                    .push((r.value_range.clone(), format!("{}", ((r.value * 60.0 + block_s) / 60.0).round() as i64)));
            }
        }
    }
    changes.sort_by_key(|(range, _)| range.start);
    changes
}

/// The progress line for `at_s` seconds into the pattern's block of `block_s`, if the file has
/// progress lines: percent done and minutes left in each mode it gives, counted from the last
/// percentage before the block.
pub fn line_in_block(mandrel: &Mandrel, at_s: f64, block_s: f64) -> Option<String> {
    let mut line = String::from("M73");
    for (mode, (p, r, fields)) in MODES.iter().enumerate() {
        let Some(total) = total_s(mandrel, mode) else { continue };
        let before = mandrel.progress.iter().filter(|l| l.line_start < mandrel.insertion);
        let Some(last) = before.filter_map(|l| fields(l).0).next_back() else { continue };
        let done_s = last.value / 100.0 * total + at_s;
        let percent = (100.0 * done_s / (total + block_s)).round().clamp(0.0, 100.0);
        line += &format!(" {p}{} {r}{}", percent as i64, ((total + block_s - done_s).max(0.0) / 60.0).round() as i64);
    }
    (line.len() > 3).then_some(line)
}
