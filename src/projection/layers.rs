use crate::mesh::{Frame, Hit};
use glam::DVec3;

/// One conformal layer: nozzle positions in bed coordinates, path by path.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub paths: Vec<Vec<DVec3>>,
}

/// Layer k (from 1) puts the nozzle k layer heights above the surface, measured against the
/// projection direction. Even layers run the paths backwards, as the paper does, so each layer
/// starts where the last one ended.
pub fn stack_layers(runs: &[Vec<Hit>], frame: &Frame, offset: DVec3, layer_height: f64, layers: usize) -> Vec<Layer> {
    (1..=layers)
        .map(|k| {
            let lift = offset - frame.dir * (k as f64 * layer_height);
            let place = |run: &Vec<Hit>| -> Vec<DVec3> { run.iter().map(|h| h.point + lift).collect() };
            let paths = if k % 2 == 1 {
                runs.iter().map(place).collect()
            } else {
                runs.iter().rev().map(|r| place(r).into_iter().rev().collect()).collect()
            };
            Layer { paths }
        })
        .collect()
}
