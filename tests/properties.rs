//! Properties of the combined file over random jobs on the example saddle (proptest): whatever the
//! pattern, its placement, the layers and their strategy,
//! - the mandrel's lines outside the README's rewrites are byte for byte the input's;
//! - every new extrusion lies k layer heights above the mesh, with E from its length;
//! - travels clear the pattern, and absolute E runs backwards only at retractions;
//! - the output reads back as G-code with the layer count the report gives.
//!
//! (Hits on the mesh and subdivision in the plane are properties of the library, tested beside
//! their code: src/mesh/index.rs, src/projection/subdivide.rs.)

mod common;
use common::*;
use proptest::prelude::*;

/// A pattern centred within 2 mm of the saddle's middle (bed coordinates: Cura put it at 117.5, 117.5),
/// each long enough for the 100 extrusions check_combined asks of a job.
fn pattern() -> impl Strategy<Value = String> {
    prop_oneof![
        (3u32..=5, 10.0f64..20.0, 0.0f64..90.0)
            .prop_map(|(o, s, r)| format!("hilbert:order={o},size={s:.2},rotate={r:.1}")),
        (0.3f64..2.0, 4.0f64..12.0, 2.0f64..5.0)
            .prop_map(|(a, w, s)| format!("sine:amplitude={a:.2},wavelength={w:.2},spacing={s:.2},length=16,count=4")),
        (1.0f64..3.0).prop_map(|s| format!("zigzag:spacing={s:.2},width=16,height=14")),
        (1.0f64..2.0, 7.0f64..9.0).prop_map(|(s, r)| format!("spiral:spacing={s:.2},radius={r:.2}")),
        (2.0f64..4.0).prop_map(|c| format!("hexagonal:cell={c:.2},rows=3,cols=3")),
    ]
    .prop_flat_map(|p| (115.5f64..119.5, 115.5f64..119.5).prop_map(move |(x, y)| format!("{p},center={x:.2},{y:.2}")))
}

fn strategy() -> impl Strategy<Value = &'static str> {
    prop_oneof![Just("reverse"), Just("same"), Just("alternate"), Just("rotate=45")]
}

fn absolute_e_runs_backwards_only_at_retractions(output: &str) {
    for m in moves(output) {
        if m.de < 0.0 {
            // A retraction pulls filament in place (the end code's may lift Z as it does).
            assert!(m.xy_length() == 0.0, "line {}: E runs back during a move", m.line + 1);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn any_job_keeps_the_mandrel_and_prints_the_pattern_where_it_should(
        pattern in pattern(),
        layers in 1usize..=3,
        strategy in strategy(),
        order in prop_oneof![Just("nearest"), Just("given")],
    ) {
        let layers_arg = layers.to_string();
        let args = [
            "--mesh", SADDLE_STL, "--pattern", &pattern, "--layers", &layers_arg,
            "--layer-strategy", strategy, "--order", order, "--on-collision", "skip",
        ];
        let (output, report) = report_of(&args, SADDLE_GCODE);
        let input = std::fs::read_to_string(repo(SADDLE_GCODE)).unwrap();
        let oracle = Oracle::load(SADDLE_STL);
        check_combined(&input, &output, &oracle, &Expect { layers, ..CURA_DEFAULTS });
        absolute_e_runs_backwards_only_at_retractions(&output);
        let reread = conformal::gcode::Mandrel::read(output.as_bytes()).expect("the output reads as G-code");
        let before = report["mandrel"]["layers"].as_u64().unwrap() as usize;
        prop_assert_eq!(report["layers"].as_u64().unwrap() as usize, layers);
        prop_assert_eq!(reread.layers, before + layers);
    }
}
