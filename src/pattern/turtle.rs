//! A turtle that walks an L-system's expansion without building the expanded string (order 12 of
//! Hilbert's curve is 4^12 moves).

use glam::DVec2;
use std::collections::HashMap;

pub struct LSystem<'a> {
    pub axiom: &'a str,
    pub rules: HashMap<char, &'a str>,
    /// The turn of `+` (left) and `-` (right), in quarter turns: this turtle only walks grids, so
    /// its points are exact integers.
    pub quarter_turns: i32,
}

impl LSystem<'_> {
    /// Points visited by `F` moves of unit length, starting at the origin heading +X.
    pub fn walk(&self, iterations: u32) -> Vec<DVec2> {
        let mut state = Turtle { at: (0, 0), heading: 0, points: vec![DVec2::ZERO] };
        for symbol in self.axiom.chars() {
            self.expand(symbol, iterations, &mut state);
        }
        state.points
    }

    fn expand(&self, symbol: char, depth: u32, turtle: &mut Turtle) {
        match (self.rules.get(&symbol), depth) {
            (Some(body), d) if d > 0 => {
                for s in body.chars() {
                    self.expand(s, d - 1, turtle);
                }
            }
            _ => turtle.act(symbol, self.quarter_turns),
        }
    }
}

struct Turtle {
    at: (i64, i64),
    heading: i32,
    points: Vec<DVec2>,
}

impl Turtle {
    fn act(&mut self, symbol: char, quarter_turns: i32) {
        match symbol {
            'F' => {
                let (dx, dy) = [(1, 0), (0, 1), (-1, 0), (0, -1)][self.heading.rem_euclid(4) as usize];
                self.at = (self.at.0 + dx, self.at.1 + dy);
                self.points.push(DVec2::new(self.at.0 as f64, self.at.1 as f64));
            }
            '+' => self.heading += quarter_turns,
            '-' => self.heading -= quarter_turns,
            _ => {}
        }
    }
}
