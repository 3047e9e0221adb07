//! `--stack normal`: each layer k layer heights from the surface along its normal.

mod common;
use common::*;

type V = [f64; 3];

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn along(a: V, d: V, t: f64) -> V {
    [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]]
}

/// The distance from `p` to triangle abc (Ericson's closest-point regions), written here apart
/// from the library's.
fn distance_to_triangle(p: V, a: V, b: V, c: V) -> f64 {
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let (d3, d4) = (dot(ab, bp), dot(ac, bp));
        let cp = sub(p, c);
        let (d5, d6) = (dot(ab, cp), dot(ac, cp));
        let (vc, vb, va) = (d1 * d4 - d3 * d2, d5 * d2 - d1 * d6, d3 * d6 - d5 * d4);
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else if d6 >= 0.0 && d5 <= d6 {
            c
        } else if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            along(a, ab, d1 / (d1 - d3))
        } else if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            along(a, ac, d2 / (d2 - d6))
        } else if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            along(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)))
        } else {
            let denom = 1.0 / (va + vb + vc);
            along(along(a, ab, vb * denom), ac, vc * denom)
        }
    };
    dot(sub(p, closest), sub(p, closest)).sqrt()
}

/// The distance from each layer's extrusion points to the saddle, layer by layer.
fn distances(stack: &str) -> Vec<Vec<f64>> {
    let stl = repo(SADDLE_STL);
    let args =
        ["--mesh", stl.to_str().unwrap(), "--pattern", "hilbert:order=4,size=20", "--layers", "3", "--stack", stack];
    let output = run_filter(&args, SADDLE_GCODE);
    let input = std::fs::read_to_string(repo(SADDLE_GCODE)).unwrap();
    let mut file = std::fs::File::open(&stl).unwrap();
    let mesh = stl_io::read_stl(&mut file).unwrap();
    let triangles: Vec<[V; 3]> =
        mesh.faces.iter().map(|f| f.vertices.map(|i| mesh.vertices[i].0.map(f64::from))).collect();
    printed_paths(&input, &output)
        .iter()
        .map(|layer| {
            layer
                .iter()
                .flatten()
                .map(|p| {
                    let q = [p[0] - 117.5, p[1] - 117.5, p[2]];
                    triangles.iter().map(|[a, b, c]| distance_to_triangle(q, *a, *b, *c)).fold(f64::INFINITY, f64::min)
                })
                .collect()
        })
        .collect()
}

#[test]
fn normal_stacking_keeps_each_layer_k_layer_heights_from_the_surface() {
    let normal = distances("normal");
    assert_eq!(normal.len(), 3);
    for (k, layer) in normal.iter().enumerate() {
        let want = 0.2 * (k + 1) as f64;
        assert!(layer.len() > 100);
        for d in layer {
            assert!((d - want).abs() <= 0.03, "layer {}: {d:.4} mm from the surface, not {want}", k + 1);
        }
    }
    // Stacked along the direction instead, the sloped parts come nearer than that.
    let vertical = distances("direction");
    let short = vertical[2].iter().filter(|d| (*d - 0.6).abs() > 0.03).count();
    assert!(short > 10, "on the saddle's slopes a vertical stack is thinner: {short} points");
}
