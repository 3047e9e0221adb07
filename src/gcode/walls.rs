//! The outer walls' segments, which place the mesh on the bed: their extent over the whole print,
//! and an evenly spread sample of them for the fit, so that a gigabyte of G-code holds a few
//! hundred kilobytes of walls rather than hundreds of megabytes.

use glam::DVec3;

/// The sample is halved, every other segment dropped, when it reaches this many: it keeps
/// between half of it and all of it, every `stride`-th segment of the print. Files with fewer
/// segments keep them all.
const MOST_KEPT: usize = 8192;

#[derive(Debug, Clone, PartialEq)]
pub struct OuterWalls {
    /// The box around every wall point of the print, in G-code coordinates.
    pub bounds: Option<(DVec3, DVec3)>,
    /// Every `stride`-th segment, in print order.
    pub sample: Vec<[DVec3; 2]>,
    /// Segments seen.
    pub count: usize,
    stride: usize,
}

impl Default for OuterWalls {
    fn default() -> Self {
        OuterWalls { bounds: None, sample: Vec::new(), count: 0, stride: 1 }
    }
}

impl OuterWalls {
    pub fn push(&mut self, segment: [DVec3; 2]) {
        for p in segment {
            let (lo, hi) = self.bounds.get_or_insert((p, p));
            *lo = lo.min(p);
            *hi = hi.max(p);
        }
        if self.count.is_multiple_of(self.stride) {
            self.sample.push(segment);
            if self.sample.len() == MOST_KEPT {
                let mut index = 0;
                self.sample.retain(|_| {
                    index += 1;
                    index % 2 == 1
                });
                self.stride *= 2;
            }
        }
        self.count += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_stays_small_even_and_the_bounds_whole() {
        let mut walls = OuterWalls::default();
        let at = |i: usize| DVec3::new(i as f64, 0.0, 0.0);
        for i in 0..100_000 {
            walls.push([at(i), at(i + 1)]);
        }
        assert_eq!(walls.count, 100_000);
        assert_eq!(walls.bounds, Some((at(0), at(100_000))));
        assert!((MOST_KEPT / 2..MOST_KEPT).contains(&walls.sample.len()), "{}", walls.sample.len());
        // Evenly spread: every stride-th segment from the first.
        let stride = walls.stride;
        assert!(walls.sample.iter().enumerate().all(|(k, s)| s[0] == at(k * stride)));
        assert!(walls.sample.last().unwrap()[0].x > 100_000.0 - 2.0 * stride as f64);
    }
}
