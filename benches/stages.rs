//! Criterion benches of each stage, on inputs small enough to sample many times: STL read, index
//! build, projection in path and random order (beside the paper's brute force on a few points),
//! the G-code scan, and the whole filter in memory (beside a plain copy of the G-code). The
//! README's table of the big cases comes from `bench/run` (benches/table.rs).

mod support;

use conformal::gcode::Mandrel;
use conformal::gcode::assemble::{PrintSettings, combine};
use conformal::mesh::{Frame, PlanarIndex, read_stl};
use conformal::projection::{LayerStrategy, PathOrder, Stacking, project, stack_layers};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use std::hint::black_box;
use support::*;

fn mesh_stages(c: &mut Criterion) {
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let mesh = saddle(closed_side_for(100_000), true);
    let stl = binary_stl(&mesh);
    let mut group = c.benchmark_group("mesh, 100k triangles");
    group.throughput(Throughput::Elements(mesh.triangles.len() as u64));
    group.bench_function("STL read", |b| b.iter(|| read_stl(black_box(&stl)).unwrap()));
    group.bench_function("index build", |b| b.iter(|| PlanarIndex::build(black_box(&mesh), frame)));
    group.finish();

    let index = PlanarIndex::build(&mesh, frame);
    let path = hilbert_points(8);
    let random = shuffled(&path);
    let mut group = c.benchmark_group("projection, 65k points on 100k triangles");
    group.throughput(Throughput::Elements(path.len() as u64));
    for (name, points) in [("path order", &path), ("random order", &random)] {
        group.bench_with_input(BenchmarkId::new("project", name), points, |b, points| {
            b.iter(|| project(std::slice::from_ref(points), &index, 1e9).unwrap())
        });
    }
    group.finish();
    let mut group = c.benchmark_group("baseline: the paper's brute force, 100k triangles");
    group.sample_size(10);
    group.throughput(Throughput::Elements(16));
    group.bench_function("16 points", |b| {
        b.iter(|| path[..16].iter().map(|q| brute_force_z(&mesh, *q).unwrap_or(0.0)).sum::<f64>())
    });
    group.finish();
}

/// Drawing a pattern is part of a projection's stage: a million-point Hilbert curve, and a Koch
/// curve turning by 60° (whose steps are not whole numbers), each drawn and placed.
fn pattern_stages(c: &mut Criterion) {
    let footprint = conformal::pattern::Footprint { min: glam::DVec2::splat(-15.0), max: glam::DVec2::splat(15.0) };
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let mut group = c.benchmark_group("patterns, drawn and placed");
    group.sample_size(20);
    for (name, spec) in [
        ("hilbert, order 10", "hilbert:order=10,size=28,center=0,0"),
        ("koch, 60°, 9 iterations", "lsystem:axiom=F,rules=F->F+F--F+F,angle=60,iterations=9,size=28,center=0,0"),
    ] {
        let pattern = conformal::pattern::Pattern::parse(spec).unwrap();
        let points: usize = pattern.paths(&footprint, &frame, 0.0).unwrap().iter().map(Vec::len).sum();
        group.throughput(Throughput::Elements(points as u64));
        group.bench_function(name, |b| b.iter(|| pattern.paths(&footprint, &frame, 0.0).unwrap()));
    }
    group.finish();
}

fn gcode_stages(c: &mut Criterion) {
    let gcode = big_gcode(10_000_000);
    let mesh =
        conformal::mesh::read_stl(&std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/saddle.stl")).unwrap())
            .unwrap();
    let frame = Frame::new(DVec3::NEG_Z).unwrap();
    let mut group = c.benchmark_group("G-code, 10 MB");
    group.sample_size(20);
    group.throughput(Throughput::Bytes(gcode.len() as u64));
    group.bench_function("baseline: copy", |b| b.iter(|| black_box(&gcode).to_vec()));
    group.bench_function("scan", |b| b.iter(|| Mandrel::read(black_box(&gcode)).unwrap()));
    group.bench_function("whole filter, in memory", |b| {
        b.iter(|| {
            let mandrel = Mandrel::read(&gcode).unwrap();
            let index = PlanarIndex::build(&mesh, frame);
            let layering =
                conformal::gcode::placement::Layering { layer_height: 0.2, initial_layer_height: 0.2, line_width: 0.4 };
            let offset = conformal::gcode::placement::detect_offset(&mandrel, &index, &mesh, &layering).unwrap().offset;
            conformal::gcode::placement::check_fit(&mandrel, &index, offset, 0.4, 0.2).unwrap();
            let path = hilbert_points(4);
            let shifted: Vec<_> = path.iter().map(|q| *q * (24.0 / 28.0)).collect();
            let runs = project(&[shifted], &index, 0.5).unwrap().runs;
            let plan = LayerStrategy::Reverse.plan(1, 1);
            let stack = stack_layers(
                &[runs],
                &plan.courses,
                &frame,
                offset,
                0.2,
                mandrel.state.position,
                PathOrder::Nearest,
                Stacking::Direction,
            );
            let settings = PrintSettings {
                layer_height: 0.2,
                line_width: 0.4,
                filament_diameter: 1.75,
                speed_mm_s: 25.0,
                travel_z: 20.0,
                max_flow_mm3_s: 12.0,
            };
            let combined = combine(&mandrel, &stack.layers, &settings, "bench", None);
            let mut out = Vec::with_capacity(gcode.len() + 100_000);
            combined.write_to(&gcode, &mut out).unwrap();
            out
        })
    });
    group.finish();
}

criterion_group!(benches, mesh_stages, pattern_stages, gcode_stages);
criterion_main!(benches);
