//! The README's speed table: `bench/run` (or `cargo bench --bench table`).
//!
//! Makes its own inputs (saddles of 100k, 1M and 4M triangles; a 100 MB G-code from the example's
//! slice), times each stage as the median of several runs, one core unless said, and prints one
//! Markdown table with each figure beside its baseline and target.

mod support;

use conformal::mesh::{Frame, PlanarIndex, read_stl};
use glam::{DVec2, DVec3};
use std::time::Instant;
use support::*;

fn median_secs(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let clock = Instant::now();
            f();
            clock.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[runs / 2]
}

fn cast_all(index: &PlanarIndex, points: &[DVec2]) -> usize {
    points.iter().filter(|q| index.first_hit(**q).is_some()).count()
}

fn main() {
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let path = hilbert_points(10);
    let random = shuffled(&path);
    println!("| figure | measured | baseline, same run | target |");
    println!("|---|---|---|---|");
    for target in [100_000, 1_000_000, 4_000_000] {
        let mesh = saddle(closed_side_for(target), true);
        let n = mesh.triangles.len();
        let millions = n as f64 / 1e6;
        let stl = binary_stl(&mesh);
        let read = median_secs(3, || {
            read_stl(&stl).unwrap();
        });
        let build = median_secs(3, || {
            PlanarIndex::build(&mesh, frame);
        });
        let index = PlanarIndex::build(&mesh, frame);
        let hits = cast_all(&index, &path);
        assert_eq!(hits, path.len(), "every point is over the saddle");
        let ordered = median_secs(3, || {
            cast_all(&index, &path);
        });
        let shuffled = median_secs(3, || {
            cast_all(&index, &random);
        });
        let mpts = |secs: f64| path.len() as f64 / secs / 1e6;
        println!("| STL read, binary, {n} triangles | {:.3} s ({:.3} s/M) | | ≤ 0.1 s/M |", read, read / millions);
        println!("| index build, {n} triangles | {:.3} s ({:.3} s/M) | | ≤ 0.3 s/M |", build, build / millions);
        println!("| projection, path order, {} points, {n} triangles | {:.1} M points/s | | ≥ 20 M/s (1M), ≥ 10 M/s (4M) |", path.len(), mpts(ordered));
        println!("| projection, random order, {n} triangles | {:.1} M points/s | | |", mpts(shuffled));
        if target == 100_000 {
            let sample = &path[..path.len().min(2000)];
            let brute = median_secs(1, || {
                sample.iter().for_each(|q| {
                    brute_force_z(&mesh, *q);
                })
            });
            let brute_rate = sample.len() as f64 / brute;
            println!("| brute force (the paper's method), {n} triangles | | {brute_rate:.0} points/s: ×{:.0} slower | 59 points/s in the paper |", mpts(ordered) * 1e6 / brute_rate);
        }
    }
}
