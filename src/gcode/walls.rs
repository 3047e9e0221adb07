//! The outer walls' segments, which place the mesh on the bed: their extent over the whole print,
//! and an evenly spread sample of them for the fit, so that a gigabyte of G-code holds a few
//! hundred kilobytes of walls rather than hundreds of megabytes.

use glam::DVec3;

/// The sample is thinned, its windows doubled, when it reaches this many segments: it keeps
/// between about half of it and all of it. Files with fewer wall lines keep them all.
const MOST_KEPT: usize = 8192;

/// The sample is the first wall line (all its segments: an arc has several) in each window of
/// `2^window_bits` bytes of the file. Windows are where lines are, not how many came before, so
/// two halves of a file read apart sample as the whole file read at once does: the first line of
/// a doubled window is the first of its first non-empty half, which the finer sample holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OuterWalls {
    /// The box around every wall point of the print, in G-code coordinates.
    pub bounds: Option<(DVec3, DVec3)>,
    /// In print order.
    pub sample: Vec<[DVec3; 2]>,
    /// Where the line of each sampled segment starts in the file.
    lines: Vec<usize>,
    /// Segments seen.
    pub count: usize,
    window_bits: u32,
}

impl OuterWalls {
    /// A segment of the wall line that starts at byte `line` of the file.
    pub fn push(&mut self, segment: [DVec3; 2], line: usize) {
        for p in segment {
            let (lo, hi) = self.bounds.get_or_insert((p, p));
            *lo = lo.min(p);
            *hi = hi.max(p);
        }
        self.count += 1;
        if self.keeps(self.lines.last().copied(), line) {
            self.sample.push(segment);
            self.lines.push(line);
            self.thin();
        }
    }

    /// The walls of a file's later part, read apart, after these of its earlier part.
    pub fn append(&mut self, later: OuterWalls) {
        self.bounds = match (self.bounds, later.bounds) {
            (Some((lo, hi)), Some((l, h))) => Some((lo.min(l), hi.max(h))),
            (a, b) => a.or(b),
        };
        self.count += later.count;
        self.window_bits = self.window_bits.max(later.window_bits);
        self.sample.extend(later.sample);
        self.lines.extend(later.lines);
        self.rethin();
        self.thin();
    }

    /// Whether a segment of the line at `line` joins a sample whose last line is `last`.
    fn keeps(&self, last: Option<usize>, line: usize) -> bool {
        last.is_none_or(|last| last == line || last >> self.window_bits != line >> self.window_bits)
    }

    /// Widens the windows to the narrowest that leave the sample under its bound, and thins it
    /// once. A line stays at width `2^b` when it is the first or its start differs from the
    /// previous line's at bit `b` or above, so the highest differing bit of each pair of lines
    /// tells how many segments every width keeps (doubling a step at a time, each piece of a
    /// file climbed a dozen widths, reading its sample a dozen times).
    fn thin(&mut self) {
        if self.sample.len() < MOST_KEPT {
            return;
        }
        // Segments by the highest bit where their line's start differs from the line before
        // (an arc's chords share their line's); the first line's stay at every width.
        let mut by_bit = [0usize; 64];
        let mut bit = None;
        for (i, &line) in self.lines.iter().enumerate() {
            if i > 0 && self.lines[i - 1] != line {
                bit = Some(63 - (self.lines[i - 1] ^ line).leading_zeros() as usize);
            }
            if let Some(bit) = bit {
                by_bit[bit] += 1;
            }
        }
        let (mut bits, mut kept) = (0, self.sample.len());
        while bits < 63 && (bits <= self.window_bits as usize || kept >= MOST_KEPT) {
            kept -= by_bit[bits];
            bits += 1;
        }
        self.window_bits = bits as u32;
        self.rethin();
    }

    /// Keeps the first line of each window, in place.
    fn rethin(&mut self) {
        let mut kept: usize = 0;
        for i in 0..self.lines.len() {
            if self.keeps(kept.checked_sub(1).map(|k| self.lines[k]), self.lines[i]) {
                self.lines[kept] = self.lines[i];
                self.sample[kept] = self.sample[i];
                kept += 1;
            }
        }
        self.lines.truncate(kept);
        self.sample.truncate(kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walls(lines: std::ops::Range<usize>) -> OuterWalls {
        let mut walls = OuterWalls::default();
        for i in lines {
            walls.push([at(i), at(i + 1)], 30 * i);
        }
        walls
    }

    fn at(i: usize) -> DVec3 {
        DVec3::new(i as f64, 0.0, 0.0)
    }

    #[test]
    fn the_sample_stays_small_even_and_the_bounds_whole() {
        let walls = walls(0..100_000);
        assert_eq!(walls.count, 100_000);
        assert_eq!(walls.bounds, Some((at(0), at(100_000))));
        assert!((MOST_KEPT / 2..MOST_KEPT).contains(&walls.sample.len()), "{}", walls.sample.len());
        // Evenly spread: the first line of every window, lines 30 bytes apart.
        let lines_a_window = (1usize << walls.window_bits).div_ceil(30);
        let gaps: Vec<f64> = walls.sample.windows(2).map(|w| w[1][0].x - w[0][0].x).collect();
        assert!(gaps.iter().all(|g| (*g - lines_a_window as f64).abs() <= 1.0), "{gaps:?}");
        assert!(walls.sample.last().unwrap()[0].x > 100_000.0 - 2.0 * lines_a_window as f64);
    }

    #[test]
    fn the_windows_are_the_narrowest_that_keep_the_sample_under_its_bound() {
        // Walls come in clusters, a few kilobytes of every layer, some lines arcs of chords.
        let mut walls = OuterWalls::default();
        let mut starts = Vec::new();
        for layer in 0..3000 {
            for k in 0..100 {
                let line = layer * 34_000 + k * 31;
                for _ in 0..1 + usize::from(k % 17 == 0) * 5 {
                    walls.push([at(k), at(k + 1)], line);
                    starts.push(line);
                }
            }
        }
        // The first line of each window, with all its segments, counted from every segment.
        let segments_kept = |bits: u32| {
            let mut last = None;
            let mut kept = 0;
            for &line in &starts {
                if last.is_none_or(|l: usize| l == line || l >> bits != line >> bits) {
                    kept += 1;
                    last = Some(line);
                }
            }
            kept
        };
        let bits = walls.window_bits;
        assert_eq!(walls.sample.len(), segments_kept(bits));
        assert!(walls.sample.len() < MOST_KEPT);
        assert!(segments_kept(bits - 1) >= MOST_KEPT, "one step narrower keeps {}", segments_kept(bits - 1));
    }

    #[test]
    fn halves_sampled_apart_append_to_the_whole_sample() {
        for split in [0, 1, 5_000, 33_333, 70_001, 99_999, 100_000] {
            let mut first = walls(0..split);
            first.append(walls(split..100_000));
            assert_eq!(first, walls(0..100_000), "split at line {split}");
        }
    }
}
