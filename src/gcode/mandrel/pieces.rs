//! A big file's layers read in pieces on every core, and joined on to each other exactly.
//!
//! Each piece's reader must start from the machine as the layers before leave it, which only
//! reading them tells. It starts instead from a guess: what reading the last few layers before
//! its seam, from nothing, arrives at. Slicers restate everything that matters in every layer
//! (absolute positions and E, feed rates), so the guess is nearly always the truth. As the
//! pieces are read, each guess is compared, in file order, with what the reading up to its seam
//! really left: when they agree, the piece's reading is the one a single pass makes, and it is
//! joined on; when not (relative E, say), its layers are read again, in turn.
//!
//! Pieces rather than halves, taken by the cores in file order, the big ones first: a core that
//! starts late (the filter's mesh goes first on one) still finds pieces left, the cores finish
//! within a small piece of each other, and the joins are made while the reading goes on.

use super::{LAYER_PREFIX, MachineState, Reader, first_layer_marker, last_layer_marker, scan};
use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// Files smaller than this are read in one pass: a second core would save less than it costs.
const SPLIT_BYTES: usize = 8 << 20;

/// The smallest piece cut: the last pieces read are this small, so that the cores finish nearly
/// together, and each piece's guess (below) stays a small part of it.
pub(super) const LEAST_PIECE_BYTES: usize = 2 << 20;

/// How far before its seam a guess starts reading: a few layers of any real print.
const GUESS_BYTES: usize = 64 << 10;

/// Where a file big enough is cut, if there are cores to read its pieces on: at the first layer
/// marker after each share. Each piece takes a share of the layers still after it, 1 / (2 × the
/// cores), down to [`LEAST_PIECE_BYTES`]: the cores take the pieces in file order, so the big
/// ones go first and the small ones even out the end. Empty means one pass.
pub(super) fn seams(file: &[u8]) -> Vec<usize> {
    let threads = rayon::current_num_threads();
    if file.len() < SPLIT_BYTES || threads < 2 {
        return Vec::new();
    }
    let Some(first) = first_layer_marker(file).map(|m| m + 1) else { return Vec::new() };
    let last = last_layer_marker(file) + 1;
    let mut seams = Vec::new();
    let mut at = first;
    loop {
        let from = at + (last.saturating_sub(at) / (2 * threads)).max(LEAST_PIECE_BYTES) - 1;
        let Some(seam) = file.get(from..last).and_then(|rest| {
            memchr::memmem::find_iter(rest, LAYER_PREFIX).map(|i| from + i + 1).find(|at| opens_a_layer(file, *at))
        }) else {
            return seams;
        };
        seams.push(seam);
        at = seam;
    }
}

/// Whether the reader opens a layer at the line starting at `at`: every seam and the last layer's
/// marker must, so that each piece begins, and the one before it ends, where a single pass turns
/// a layer.
fn opens_a_layer(file: &[u8], at: usize) -> bool {
    let text = scan::line_at(file, at).text;
    text.starts_with(b";LAYER_CHANGE")
        || text
            .strip_prefix(b";LAYER:")
            .is_some_and(|n| std::str::from_utf8(n).is_ok_and(|n| n.trim().parse::<i64>().is_ok()))
}

/// Whether each of the first few layers from `first` (a layer marker's line) sets E with a `G92`,
/// as PrusaSlicer's profiles for Prusa printers do before each layer in relative E (Cura's
/// relative extrusion never does). Then E counts from there in every layer: a piece's guess,
/// read from a layer before its seam, sums the same Es as one pass does, and the pieces join.
/// A file that stops doing so later is still read exactly, its pieces read again where a guess
/// was wrong.
fn sets_e_in_each_layer(file: &[u8], first: usize) -> bool {
    const LAYERS: usize = 3;
    let mut markers = memchr::memmem::find_iter(&file[first..], LAYER_PREFIX)
        .map(|i| first + i + 1)
        .filter(|&at| opens_a_layer(file, at));
    let mut at = first;
    (0..LAYERS).all(|_| {
        let Some(next) = markers.next() else { return false };
        let sets = memchr::memmem::find(&file[at..next], b"\nG92 E").is_some();
        at = next;
        sets
    })
}

/// What a reader carries from line to line that changes what later lines mean or make.
#[derive(PartialEq)]
pub(super) struct Carried {
    /// Past the header: a layer marker has been read.
    in_layers: bool,
    state: Option<super::MachineState>,
    outer_wall: bool,
    want_first_z: bool,
    prusa: bool,
    in_prusa_config: bool,
    fan_off_at: Option<usize>,
}

impl<'f> Reader<'f> {
    fn carried(&self) -> Carried {
        Carried {
            in_layers: self.last_layer.is_some(),
            state: self.state,
            outer_wall: self.outer_wall,
            want_first_z: self.want_first_z,
            prusa: self.prusa,
            in_prusa_config: self.in_prusa_config,
            fan_off_at: self.fan_off_at,
        }
    }

    /// A reader that starts at a layer marker past the header, with a layer before it, carrying
    /// `carried` from the lines before.
    fn within_layers(full_from: usize, carried: Carried) -> Self {
        let Carried { in_layers: _, state, outer_wall, want_first_z, prusa, in_prusa_config, fan_off_at } = carried;
        Reader {
            full_from,
            last_layer: Some(0),
            layers: 1,
            state,
            outer_wall,
            want_first_z,
            prusa,
            in_prusa_config,
            fan_off_at,
            ..Reader::default()
        }
    }

    /// Reads the lines from `start` on, those from each seam (a layer marker) to the next, or to
    /// the last layer's marker, on every core, handing each stretch read to `pass`; says how many
    /// of those pieces were joined on.
    pub(super) fn read_in_pieces(
        &mut self,
        file: &'f [u8],
        start: usize,
        seams: &[usize],
        pass: &(dyn Fn(Range<usize>) + Sync),
    ) -> usize {
        let last = self.full_from + 1;
        let first = first_layer_marker(file).map_or(usize::MAX, |m| m + 1);
        let mut seams: Vec<usize> =
            seams.iter().copied().filter(|at| first < *at && *at < last && opens_a_layer(file, *at)).collect();
        seams.sort_unstable();
        seams.dedup();
        if seams.is_empty() || !opens_a_layer(file, last) {
            self.read_then_pass(file, start..file.len(), true, pass);
            return 0;
        }
        // The header first: a file that starts its layers in relative E sums E over every line,
        // so unless each layer sets E afresh no piece of it would join, and reading them would
        // only come before reading them all again.
        // It is read in one pass, each stretch up to a seam handed on to another core as soon as
        // it is read, so that the filter's writing of it goes on beside the reading.
        self.read_then_pass(file, start..first, true, pass);
        if self.state().e_is_relative() && !sets_e_in_each_layer(file, first) {
            rayon::scope(|scope| {
                let mut at = first;
                for end in seams.iter().copied().chain([file.len()]) {
                    self.read(file, at..end, true);
                    let stretch = at..end;
                    scope.spawn(move |_| pass(stretch));
                    at = end;
                }
            });
            return 0;
        }
        let ends: Vec<usize> = seams[1..].iter().copied().chain([last]).collect();
        let full_from = self.full_from;
        // A guess starts from the machine at power-on, but in the modes the header set: a
        // relative-E file's guess must add its Es up as one pass does.
        let modes = self.state.map(|s| MachineState {
            relative_xyz: s.relative_xyz,
            relative_e: s.relative_e,
            ..MachineState::default()
        });
        // Every core takes the next piece no core has taken, and whichever finishes one joins on
        // all those whose turn has come: most joins are made while the other cores still read.
        let taken = AtomicUsize::new(0);
        // Each piece's reading starts its walls' sample afresh, and would read every wall line in
        // full until its own sample's level rose: instead each raises its level to the highest
        // any has reached.
        let shared_level = Arc::new(AtomicU8::new(0));
        self.shared_level = Some(shared_level.clone());
        let joining =
            Mutex::new(Joining { reader: None, read: (0..seams.len()).map(|_| None).collect(), next: 0, joined: 0 });
        let read_pieces = || {
            loop {
                let k = taken.fetch_add(1, Ordering::Relaxed);
                let Some((&seam, &end)) = seams.get(k).zip(ends.get(k)) else { return };
                let piece = read_piece(file, full_from, first, modes, &shared_level, seam..end, pass);
                let mut joining = joining.lock().unwrap_or_else(PoisonError::into_inner);
                joining.read[k] = Some(piece);
                joining.join_ready(file, &seams, &ends);
            }
        };
        let reader = &mut *self;
        rayon::scope(|scope| {
            for _ in 1..rayon::current_num_threads() {
                scope.spawn(|_| read_pieces());
            }
            reader.read_then_pass(file, first..seams[0], true, pass);
            let mut joining = joining.lock().unwrap_or_else(PoisonError::into_inner);
            joining.reader = Some(reader);
            joining.join_ready(file, &seams, &ends);
            drop(joining);
            read_pieces();
        });
        let joined = joining.into_inner().unwrap_or_else(PoisonError::into_inner).joined;
        self.read_then_pass(file, last..file.len(), true, pass);
        joined
    }

    /// Whether every field the join does not carry over is as a reader starts it: statistics and
    /// widths are written where a later write replaces an earlier, and are left to one pass.
    fn holds_only_what_joins(&self) -> bool {
        self.prusa_stats.filament_mm.is_empty()
            && self.prusa_stats.filament_cm3.is_empty()
            && self.prusa_stats.volume_mm3.is_empty()
            && self.external_perimeter_width.is_none()
    }

    /// Takes on the reading of the layers from `seam`, made from the state this reader is in.
    fn join(&mut self, mut later: Reader<'f>, seam: usize) {
        let z = self.state().position.z;
        if let Some(span) = self.layer_spans.last_mut() {
            (span.bytes.end, span.z) = (seam, z);
        }
        let layers = self.layers + later.layers - 1;
        let (raft, first_layer_z) = (self.raft || later.raft, later.first_layer_z.or(self.first_layer_z));
        let (mut spans, walls) = (std::mem::take(&mut later.layer_spans), std::mem::take(&mut later.outer_walls));
        self.layer_spans.append(&mut spans);
        self.outer_walls.append(walls);
        self.tools.append(std::mem::take(&mut later.tools));
        self.time.append(&mut later.time);
        self.layer_counts.append(&mut later.layer_counts);
        self.bambu_feature_names |= later.bambu_feature_names;
        self.progress.append(&mut later.progress);
        self.klipper_objects.append(&mut later.klipper_objects);
        self.klipper_defines_end = later.klipper_defines_end.or(self.klipper_defines_end);
        self.print_stats_total = later.print_stats_total.take().or(self.print_stats_total.take());
        self.print_stats_current = later.print_stats_current.or(self.print_stats_current);
        self.settings_text.push_str(&later.settings_text);
        self.prusa_stats.times.append(&mut later.prusa_stats.times);
        self.prusa_settings.extend(later.prusa_settings.drain());
        self.retractions.append(std::mem::take(&mut later.retractions));
        let Carried { in_layers: _, state, outer_wall, want_first_z, prusa, in_prusa_config, fan_off_at } =
            later.carried();
        (self.state, self.outer_wall, self.want_first_z) = (state, outer_wall, want_first_z);
        (self.prusa, self.in_prusa_config, self.fan_off_at) = (prusa, in_prusa_config, fan_off_at);
        (self.deferred, self.last_layer, self.layer_end) = (later.deferred, later.last_layer, later.layer_end);
        // Within the later piece's bounds is within these, which now take them in.
        self.head_within_walls = later.head_within_walls;
        (self.layers, self.raft, self.first_layer_z) = (layers, raft, first_layer_z);
    }
}

/// The pieces read so far, joined on to the reading from the file's start in file order.
struct Joining<'r, 'f> {
    /// The reading from the start, once it has read up to the first seam.
    reader: Option<&'r mut Reader<'f>>,
    /// Each piece's guess and reading, from when it is read until it is joined on.
    read: Vec<Option<(Carried, Reader<'f>)>>,
    /// The next piece to join on.
    next: usize,
    joined: usize,
}

impl<'f> Joining<'_, 'f> {
    /// Joins on each piece whose turn has come: when its guess is what the reading before its
    /// seam really left, its reading is the one a single pass makes; when not (relative E, say),
    /// its layers are read again, in turn.
    fn join_ready(&mut self, file: &'f [u8], seams: &[usize], ends: &[usize]) {
        let Some(reader) = self.reader.as_deref_mut() else { return };
        while let Some((guess, piece)) = self.read.get_mut(self.next).and_then(Option::take) {
            let (seam, end) = (seams[self.next], ends[self.next]);
            // As the seam's marker would, before it opens its layer.
            reader.settle();
            if reader.carried() == guess && piece.holds_only_what_joins() {
                reader.join(piece, seam);
                self.joined += 1;
            } else {
                reader.read(file, seam..end, true);
            }
            self.next += 1;
        }
    }
}

/// The layers in `piece`, read from a guess of the machine at its start: what reading from a
/// layer marker some way before it (not before `first`, the first layer's), from `modes`,
/// arrives at, and handed on to `pass`. Returns the guess with the reading.
fn read_piece<'f>(
    file: &'f [u8],
    full_from: usize,
    first: usize,
    modes: Option<MachineState>,
    shared_level: &Arc<AtomicU8>,
    piece: Range<usize>,
    pass: &(dyn Fn(Range<usize>) + Sync),
) -> (Carried, Reader<'f>) {
    let seam = piece.start;
    let limit = seam.saturating_sub(GUESS_BYTES).max(first);
    let from = memchr::memmem::rfind(&file[first..limit], LAYER_PREFIX).map_or(first, |i| first + i + 1);
    let mut guess = Reader::within_layers(full_from, Carried { state: modes, ..Reader::default().carried() });
    guess.read(file, from..seam, true);
    guess.settle();
    let mut later = Reader::within_layers(full_from, guess.carried());
    later.shared_level = Some(shared_level.clone());
    later.read_then_pass(file, piece, true, pass);
    (guess.carried(), later)
}
