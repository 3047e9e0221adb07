//! The outer walls' segments, which place the mesh on the bed: their extent over the whole print,
//! and an evenly spread sample of them for the fit, so that a gigabyte of G-code holds a few
//! hundred kilobytes of walls rather than hundreds of megabytes.

use glam::DVec3;

/// The sample is thinned, its level raised, when it reaches this many segments: it keeps about
/// half of it to all of it. Files with fewer wall lines keep them all.
const MOST_KEPT: usize = 8192;

/// The sample is every wall line (all its segments: an arc has several) whose level is at least
/// the sample's: a line's level is the number of leading zero bits of a hash of where it starts
/// in the file, so each level up keeps a random half of the lines, spread over every wall alike.
/// A line's level depends on nothing but its place, so pieces of a file read apart sample as the
/// whole file read at once does. (The first line of each window of the file, tried before, kept
/// mostly the first line of each layer's wall: its Z seam, the same spot on every layer.)
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OuterWalls {
    /// The box around every wall point of the print, in G-code coordinates.
    pub bounds: Option<(DVec3, DVec3)>,
    /// In print order.
    pub sample: Vec<[DVec3; 2]>,
    /// The level of each sampled segment's line.
    levels: Vec<u8>,
    level: u8,
}

/// The level of the line that starts at byte `line`: the leading zeros of its Fibonacci hash,
/// whose top bits are well mixed (one multiplication: it runs on every wall segment).
fn level_of(line: usize) -> u8 {
    (line as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15).leading_zeros().min(63) as u8
}

impl OuterWalls {
    /// A segment of the wall line that starts at byte `line` of the file.
    pub fn push(&mut self, segment: [DVec3; 2], line: usize) {
        for p in segment {
            let (lo, hi) = self.bounds.get_or_insert((p, p));
            *lo = lo.min(p);
            *hi = hi.max(p);
        }
        let level = level_of(line);
        if level >= self.level {
            self.sample.push(segment);
            self.levels.push(level);
            self.thin();
        }
    }

    /// The walls of a file's later part, read apart, after these of its earlier part.
    pub fn append(&mut self, later: OuterWalls) {
        self.bounds = match (self.bounds, later.bounds) {
            (Some((lo, hi)), Some((l, h))) => Some((lo.min(l), hi.max(h))),
            (a, b) => a.or(b),
        };
        self.level = self.level.max(later.level);
        self.sample.extend(later.sample);
        self.levels.extend(later.levels);
        self.keep_from(self.level);
        self.thin();
    }

    /// Whether the wall line that starts at byte `line` is sampled, as far as is known yet: the
    /// sample's level only rises, so a line this says no to is never sampled.
    pub fn samples(&self, line: usize) -> bool {
        level_of(line) >= self.level
    }

    /// The sample's level. A reading of part of a file finds a level no higher than the whole
    /// file's, for the lines it has seen are among the file's.
    pub fn level(&self) -> u8 {
        self.level
    }

    /// Raises the level to `level`, if that is higher: a level that a reading of another part of
    /// the same file reached, which the whole file's is at least.
    pub fn raise_to(&mut self, level: u8) {
        if level > self.level {
            self.keep_from(level);
        }
    }

    /// Whether `p` lies within the bounds.
    pub fn hold(&self, p: DVec3) -> bool {
        self.bounds.is_some_and(|(lo, hi)| lo.cmple(p).all() && p.cmple(hi).all())
    }

    /// Raises the level to the lowest that leaves the sample under its bound, counted at once
    /// from the levels it holds, and thins it to that.
    fn thin(&mut self) {
        if self.sample.len() < MOST_KEPT {
            return;
        }
        let mut at_level = [0usize; 64];
        self.levels.iter().for_each(|&l| at_level[l as usize] += 1);
        let (mut level, mut kept) = (0, self.sample.len());
        while level < 63 && (level <= self.level as usize || kept >= MOST_KEPT) {
            kept -= at_level[level];
            level += 1;
        }
        self.keep_from(level as u8);
    }

    /// Keeps the segments whose line's level is `level` or more, in order.
    fn keep_from(&mut self, level: u8) {
        self.level = level;
        let mut kept = 0;
        for i in 0..self.levels.len() {
            if self.levels[i] >= level {
                self.levels[kept] = self.levels[i];
                self.sample[kept] = self.sample[i];
                kept += 1;
            }
        }
        self.levels.truncate(kept);
        self.sample.truncate(kept);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(i: usize) -> DVec3 {
        DVec3::new(i as f64, 0.0, 0.0)
    }

    /// Walls as slicers write them, a cluster of lines in every layer, some lines arcs of chords:
    /// each segment's layer and place in its layer's wall (x), and where its line starts.
    fn layered_walls(layers: std::ops::Range<usize>) -> (OuterWalls, Vec<usize>) {
        let mut walls = OuterWalls::default();
        let mut starts = Vec::new();
        for layer in layers {
            for k in 0..100 {
                let line = layer * 34_000 + k * 31;
                for _ in 0..1 + usize::from(k % 17 == 0) * 5 {
                    walls.push([at(k), at(k + 1)], line);
                    starts.push(line);
                }
            }
        }
        (walls, starts)
    }

    #[test]
    fn the_sample_stays_small_and_spread_over_the_walls_and_the_bounds_whole() {
        let (walls, _) = layered_walls(0..3000);
        assert_eq!(walls.bounds, Some((at(0), at(100))));
        assert!((MOST_KEPT / 3..MOST_KEPT).contains(&walls.sample.len()), "{}", walls.sample.len());
        // Every place along a layer's wall is sampled about as often as any other: none of the
        // hundred holds more than three times its share, nor less than a third of it.
        let mut by_place = [0usize; 100];
        walls.sample.iter().for_each(|s| by_place[s[0].x as usize] += 1);
        let share = walls.sample.len() as f64 / 130.0; // arcs' lines have six segments
        for (k, n) in by_place.iter().enumerate() {
            let weight = if k % 17 == 0 { 6.0 } else { 1.0 };
            let ratio = *n as f64 / (share * weight);
            assert!((1.0 / 3.0..3.0).contains(&ratio), "place {k}: {n} sampled, {ratio:.2} of its share");
        }
    }

    #[test]
    fn the_level_is_the_lowest_that_keeps_the_sample_under_its_bound() {
        let (walls, starts) = layered_walls(0..3000);
        let kept = |level: u8| starts.iter().filter(|l| level_of(**l) >= level).count();
        assert_eq!(walls.sample.len(), kept(walls.level));
        assert!(walls.sample.len() < MOST_KEPT);
        assert!(kept(walls.level - 1) >= MOST_KEPT, "a level lower keeps {}", kept(walls.level - 1));
    }

    #[test]
    fn pieces_sampled_apart_append_to_the_whole_sample() {
        let (whole, _) = layered_walls(0..3000);
        for split in [0, 1, 5, 333, 1700, 2999, 3000] {
            let (mut first, _) = layered_walls(0..split);
            first.append(layered_walls(split..3000).0);
            assert_eq!(first, whole, "split at layer {split}");
        }
    }
}
