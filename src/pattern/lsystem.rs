//! L-systems, walked by a turtle without building the expanded string (order 12 of Hilbert's
//! curve is 4^12 moves).

use super::{Path2, PatternError, Spec};
use glam::DVec2;
use std::collections::HashMap;

use super::MAX_POINTS;

/// The most symbols the turtle reads: Hilbert's curve of order 12 reads 61.5M; the bound takes
/// a couple of seconds.
const MAX_SYMBOLS: f64 = 8.0 * MAX_POINTS as f64;

/// What a walk costs: steps taken, and symbols read (every symbol of every expansion).
#[derive(Debug, Clone, Copy)]
struct Cost {
    moves: f64,
    symbols: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LSystem {
    pub axiom: String,
    pub rules: HashMap<char, String>,
    pub angle_deg: f64,
    pub iterations: u32,
    pub draw: String,
    pub skip: String,
}

impl LSystem {
    /// The paper's Hilbert curve: X → −YF+XFX+FY−, Y → +XF−YFY−FX+, turning 90°.
    pub fn hilbert(order: u32) -> Self {
        LSystem {
            axiom: "X".into(),
            rules: [('X', "-YF+XFX+FY-".into()), ('Y', "+XF-YFY-FX+".into())].into_iter().collect(),
            angle_deg: 90.0,
            iterations: order,
            draw: "F".into(),
            skip: "f".into(),
        }
    }

    /// Reads an L-system from the spec, over the file's lines when `file=` names one.
    pub fn from_spec(spec: &Spec) -> Result<Self, PatternError> {
        let mut keyed: HashMap<String, String> = HashMap::new();
        let mut rules = HashMap::new();
        if let Some(path) = spec.get("file") {
            let text = std::fs::read_to_string(path).map_err(|e| PatternError::File {
                path: path.to_string(),
                line: None,
                problem: e.to_string(),
            })?;
            read_file(path, &text, &mut keyed, &mut rules)?;
        }
        let from_file = |key: &str| keyed.get(key).map(String::as_str);
        // The spec's values win over the file's, except defaults the user did not write.
        let value = |key: &str| {
            if spec.is_default(key) { from_file(key).or(spec.get(key)) } else { spec.get(key).or(from_file(key)) }
        };
        if let Some(text) = spec.get("rules") {
            for rule in text.split([';', ' ']).filter(|r| !r.trim().is_empty()) {
                let (symbol, body) =
                    parse_rule(rule).ok_or_else(|| spec.bad_value("rules", "SYMBOL->BODY;SYMBOL->BODY"))?;
                rules.insert(symbol, body.to_string());
            }
        }
        let axiom =
            value("axiom").ok_or_else(|| spec.invalid("needs an axiom: axiom=... or a file with `axiom = ...`"))?;
        let number = |key: &str| -> Result<f64, PatternError> {
            let text = value(key).unwrap_or_default();
            text.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| spec.invalid(format!("`{key} = {text}` is not a finite number")))
        };
        let angle_deg = number("angle")?;
        let iterations = number("iterations")?;
        if iterations.fract() != 0.0 || !(0.0..=30.0).contains(&iterations) {
            return Err(spec.invalid(format!("iterations must be a whole number from 0 to 30, not {iterations}")));
        }
        let system = LSystem {
            axiom: axiom.trim().to_string(),
            rules,
            angle_deg,
            iterations: iterations as u32,
            draw: value("draw").unwrap_or("F").to_string(),
            skip: value("move").unwrap_or("f").to_string(),
        };
        // Counted before the turtle walks, so a runaway expansion costs nothing, whether it draws
        // (F -> FF) or only rewrites (X -> XX, with one F to draw).
        let Cost { moves, symbols } = system.cost();
        if moves > MAX_POINTS as f64 {
            return Err(spec.invalid(format!(
                "{} iterations make about {moves:.3e} moves, more than the {MAX_POINTS} this tool draws",
                system.iterations
            )));
        }
        if symbols > MAX_SYMBOLS {
            return Err(spec.invalid(format!(
                "{} iterations make about {symbols:.3e} symbols for the turtle to read, more than the \
                 {MAX_SYMBOLS:.0} this tool reads",
                system.iterations
            )));
        }
        if moves == 0.0 {
            return Err(spec.invalid(format!("the expansion has no step to draw (no `{}`)", system.draw)));
        }
        Ok(system)
    }

    /// How many steps the walk takes, and how many symbols it reads, counted symbol by symbol
    /// without expanding.
    fn cost(&self) -> Cost {
        let stepping = |c: char| self.draw.contains(c) || self.skip.contains(c);
        let symbols: Vec<char> = self.rules.keys().copied().collect();
        // costs[c] after depth d = the cost of c expanded d times; a symbol without a rule (or at
        // depth 0) is read once and steps once if it steps.
        let mut costs: HashMap<char, Cost> = HashMap::new();
        let cost_of = |c: char, costs: &HashMap<char, Cost>| {
            costs.get(&c).copied().unwrap_or(Cost { moves: if stepping(c) { 1.0 } else { 0.0 }, symbols: 1.0 })
        };
        let sum = |text: &str, costs: &HashMap<char, Cost>| {
            text.chars().map(|c| cost_of(c, costs)).fold(Cost { moves: 0.0, symbols: 0.0 }, |a, b| Cost {
                moves: a.moves + b.moves,
                symbols: a.symbols + b.symbols,
            })
        };
        for _ in 0..self.iterations {
            let next: HashMap<char, Cost> = symbols
                .iter()
                .map(|&s| {
                    let body = sum(&self.rules[&s], &costs);
                    (s, Cost { moves: body.moves, symbols: body.symbols + 1.0 })
                })
                .collect();
            costs = next;
        }
        sum(&self.axiom, &costs)
    }

    /// The drawn paths, in steps of length 1, starting at the origin heading +X. A move without
    /// drawing, or a `]` that returns the turtle elsewhere, starts a new path.
    pub fn walk(&self) -> Vec<Path2> {
        self.walk_with(true)
    }

    /// The walk, with `use_blocks` the expansions that only turn and draw stepped through from
    /// their [`Block`]s, else symbol by symbol: the same paths, to the bit.
    fn walk_with(&self, use_blocks: bool) -> Vec<Path2> {
        // Each symbol is read once into its rule and its action: looking its rule up by hashing,
        // for every symbol of a million-step curve, was most of the walk's time.
        let numbered: HashMap<char, usize> = self.rules.keys().enumerate().map(|(i, &c)| (c, i)).collect();
        let read = |text: &str| -> Vec<Symbol> {
            text.chars().map(|c| Symbol { rule: numbered.get(&c).copied(), act: Act::of(c, self) }).collect()
        };
        let mut bodies = vec![Vec::new(); numbered.len()];
        for (c, &i) in &numbered {
            bodies[i] = read(&self.rules[c]);
        }
        let compass = Compass::new(self.angle_deg);
        let blocks = match (use_blocks, compass.parts) {
            (true, Some(parts)) => Blocks::new(&bodies, self.iterations, parts),
            _ => Blocks::default(),
        };
        // A curve is usually one path: its room is reserved once, rather than copied over as it
        // doubles (a million-point path is 16 MB).
        let moves = (self.cost().moves as usize).min(MAX_POINTS);
        let mut path = Vec::with_capacity(moves + 1);
        crate::huge_pages::fault_in_spare(&mut path);
        let mut turtle = Turtle {
            at: DVec2::ZERO,
            heading: Heading::default(),
            compass,
            saved: Vec::new(),
            paths: Vec::new(),
            path,
        };
        for symbol in read(&self.axiom) {
            expand(&bodies, &blocks, symbol, self.iterations, &mut turtle);
        }
        turtle.finish_path();
        turtle.paths
    }
}

/// What a rule draws at a depth, where its expansion only turns and draws: the heading of each
/// step and the heading it ends on, both relative to the heading it starts at. The walk then
/// takes its steps by looking each up at the turtle's heading, rather than reading every symbol
/// of the expansion again (Hilbert's curve reads about six symbols a step).
struct Block {
    steps: Vec<Heading>,
    end: Heading,
}

/// The blocks of every rule at every depth whose expansion is one, up to [`Blocks::MOST`] steps:
/// `at[depth][rule]`.
#[derive(Default)]
struct Blocks {
    at: Vec<Vec<Option<Block>>>,
}

impl Blocks {
    /// Blocks of more steps are not kept: a walk steps through a few thousand at a time as
    /// quickly, and deeper expansions are made of shallower blocks.
    const MOST: usize = 4096;

    /// Built depth by depth, each block from those of its rule's symbols one depth down; `parts`
    /// turns make the circle.
    fn new(bodies: &[Vec<Symbol>], iterations: u32, parts: i64) -> Self {
        let mut at: Vec<Vec<Option<Block>>> = vec![Vec::new()];
        for depth in 1..=iterations as usize {
            let level = bodies
                .iter()
                .map(|body| {
                    let mut block = Block { steps: Vec::new(), end: Heading::default() };
                    for symbol in body {
                        match symbol.rule {
                            Some(rule) if depth > 1 => {
                                let inner = at[depth - 1][rule].as_ref()?;
                                if block.steps.len() + inner.steps.len() > Self::MOST {
                                    return None;
                                }
                                block.steps.extend(inner.steps.iter().map(|&h| block.end.then(h, parts)));
                                block.end = block.end.then(inner.end, parts);
                            }
                            _ => match symbol.act {
                                Act::Turn(by) => {
                                    block.end =
                                        block.end.then(Heading { turns: by.rem_euclid(parts), about: false }, parts)
                                }
                                Act::About => block.end.about = !block.end.about,
                                Act::Draw if block.steps.len() < Self::MOST => block.steps.push(block.end),
                                Act::Nothing => {}
                                Act::Draw | Act::Save | Act::Restore | Act::Skip => return None,
                            },
                        }
                    }
                    Some(block)
                })
                .collect();
            at.push(level);
        }
        Blocks { at }
    }

    fn get(&self, depth: u32, rule: usize) -> Option<&Block> {
        self.at.get(depth as usize)?.get(rule)?.as_ref()
    }
}

/// A symbol as the walk reads it: the rule that rewrites it, if any, and what the turtle does
/// with it where it is not rewritten.
#[derive(Debug, Clone, Copy)]
struct Symbol {
    rule: Option<usize>,
    act: Act,
}

#[derive(Debug, Clone, Copy)]
enum Act {
    Turn(i64),
    About,
    Save,
    Restore,
    Draw,
    Skip,
    Nothing,
}

impl Act {
    fn of(c: char, system: &LSystem) -> Self {
        match c {
            '+' => Act::Turn(1),
            '-' => Act::Turn(-1),
            '|' => Act::About,
            '[' => Act::Save,
            ']' => Act::Restore,
            c if system.draw.contains(c) => Act::Draw,
            c if system.skip.contains(c) => Act::Skip,
            _ => Act::Nothing,
        }
    }
}

fn expand(bodies: &[Vec<Symbol>], blocks: &Blocks, symbol: Symbol, depth: u32, turtle: &mut Turtle) {
    match symbol.rule {
        Some(rule) if depth > 0 => match blocks.get(depth, rule) {
            Some(block) => turtle.draw(block),
            None => bodies[rule].iter().for_each(|&s| expand(bodies, blocks, s, depth - 1, turtle)),
        },
        _ => turtle.act(symbol.act),
    }
}

fn parse_rule(rule: &str) -> Option<(char, &str)> {
    let (symbol, body) = rule.split_once("->")?;
    let mut chars = symbol.trim().chars();
    match (chars.next(), chars.next()) {
        (Some(c), None) => Some((c, body.trim())),
        _ => None,
    }
}

fn read_file(
    path: &str,
    text: &str,
    keyed: &mut HashMap<String, String>,
    rules: &mut HashMap<char, String>,
) -> Result<(), PatternError> {
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        let problem = |problem: String| PatternError::File { path: path.to_string(), line: Some(i + 1), problem };
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line.contains("->") {
            let (symbol, body) =
                parse_rule(line).ok_or_else(|| problem(format!("`{line}` is not a rule SYMBOL -> BODY")))?;
            rules.insert(symbol, body.to_string());
        } else if let Some((key, value)) = line.split_once('=') {
            let key = key.trim();
            if !["axiom", "angle", "iterations", "draw", "move"].contains(&key) {
                return Err(problem(format!(
                    "`{line}` sets an unknown key `{key}`; a file takes axiom, angle, iterations, draw and move, and rules written SYMBOL -> BODY"
                )));
            }
            keyed.insert(key.to_string(), value.trim().to_string());
        } else {
            return Err(problem(format!("`{line}` is neither `key = value` nor a rule `SYMBOL -> BODY`")));
        }
    }
    Ok(())
}

/// Turns counted, not summed, so that no rounding builds up over millions of them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Heading {
    /// Multiples of the angle.
    turns: i64,
    /// `|`: exactly 180°, whatever the angle.
    about: bool,
}

impl Heading {
    /// This heading turned further by `by`, as the turtle turns, with `parts` turns a circle;
    /// both counts below `parts`, as the result is (a division at every step was a third of the
    /// walk's time).
    fn then(self, by: Heading, parts: i64) -> Heading {
        let turns = self.turns + by.turns;
        Heading { turns: if turns >= parts { turns - parts } else { turns }, about: self.about != by.about }
    }

    fn degrees(self, angle_deg: f64) -> f64 {
        self.turns as f64 * angle_deg + if self.about { 180.0 } else { 0.0 }
    }
}

struct Turtle {
    at: DVec2,
    heading: Heading,
    compass: Compass,
    saved: Vec<(DVec2, Heading)>,
    paths: Vec<Path2>,
    path: Path2,
}

/// The unit vector at `degrees`, exact at multiples of 90° so that grid curves land on integers.
fn unit(degrees: f64) -> DVec2 {
    let d = degrees.rem_euclid(360.0);
    match d {
        0.0 => DVec2::X,
        90.0 => DVec2::Y,
        180.0 => DVec2::NEG_X,
        270.0 => DVec2::NEG_Y,
        _ => DVec2::from_angle(d.to_radians()),
    }
}

/// The step for each heading. Where `parts` turns make the circle and every heading's degrees
/// come out exact (the angle a multiple of 2^-20 degrees, as 90, 60, 45 or 22.5 are), the
/// headings repeat every `parts` turns, so their steps are worked out once, by the same function,
/// and the turn count is kept below `parts`: a step is then read, not computed (its `rem_euclid`
/// is a library call on baseline x86-64, and was most of drawing a Hilbert curve).
struct Compass {
    angle_deg: f64,
    /// The length of each table, where there are tables: kept beside them, since working it out
    /// from them at every turn and step drew 6–8% slower.
    parts: Option<i64>,
    /// Per `about`, then per turn count.
    steps: [Vec<DVec2>; 2],
}

impl Compass {
    fn new(angle_deg: f64) -> Self {
        let parts = 360.0 / angle_deg;
        let exact = parts.fract() == 0.0
            && (1.0..=4096.0).contains(&parts)
            && parts * angle_deg == 360.0
            && (angle_deg * 1048576.0).fract() == 0.0;
        let parts = exact.then_some(parts as i64);
        let table = |about: bool| {
            (0..parts.unwrap_or(0)).map(|turns| unit(Heading { turns, about }.degrees(angle_deg))).collect()
        };
        Compass { angle_deg, parts, steps: [table(false), table(true)] }
    }

    fn turn(&self, heading: &mut Heading, by: i64) {
        heading.turns += by;
        // A turn is one part either way, so one wrap keeps the count below `parts`.
        match self.parts {
            Some(parts) if heading.turns >= parts => heading.turns -= parts,
            Some(parts) if heading.turns < 0 => heading.turns += parts,
            _ => {}
        }
    }

    fn step(&self, heading: Heading) -> DVec2 {
        match self.parts {
            Some(_) => self.steps[usize::from(heading.about)][heading.turns as usize],
            None => unit(heading.degrees(self.angle_deg)),
        }
    }
}

impl Turtle {
    fn act(&mut self, act: Act) {
        match act {
            Act::Turn(by) => self.compass.turn(&mut self.heading, by),
            Act::About => self.heading.about = !self.heading.about,
            Act::Save => self.saved.push((self.at, self.heading)),
            Act::Restore => {
                if let Some((at, heading)) = self.saved.pop() {
                    if at != self.at {
                        self.finish_path();
                    }
                    (self.at, self.heading) = (at, heading);
                }
            }
            Act::Draw => {
                if self.path.is_empty() {
                    self.path.push(self.at);
                }
                self.at += self.compass.step(self.heading);
                self.path.push(self.at);
            }
            Act::Skip => {
                self.finish_path();
                self.at += self.compass.step(self.heading);
            }
            Act::Nothing => {}
        }
    }

    /// The block's steps from where the turtle stands, as its symbols would take them.
    fn draw(&mut self, block: &Block) {
        // Blocks are made only where the compass has its tables.
        let parts = self.compass.parts.unwrap_or(1);
        if !block.steps.is_empty() && self.path.is_empty() {
            self.path.push(self.at);
        }
        // Where the turtle stands, kept in a register: stored back at every step, each step
        // waited on the store of the one before.
        let (mut at, heading, compass) = (self.at, self.heading, &self.compass);
        self.path.extend(block.steps.iter().map(|&step| {
            at += compass.step(heading.then(step, parts));
            at
        }));
        self.at = at;
        self.heading = self.heading.then(block.end, parts);
    }

    fn finish_path(&mut self) {
        let mut path = std::mem::take(&mut self.path);
        // The first path's room was reserved for the whole walk: a branching system's is small.
        if path.capacity() > 2 * path.len() + 1024 {
            path.shrink_to_fit();
        }
        if path.len() >= 2 {
            self.paths.push(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hilbert_visits_every_grid_cell_once_in_unit_steps() {
        for order in 1..=5 {
            let paths = LSystem::hilbert(order).walk();
            assert_eq!(paths.len(), 1);
            let pts = &paths[0];
            let side = 1usize << order;
            assert_eq!(pts.len(), side * side);
            let lo = pts.iter().fold(DVec2::splat(f64::INFINITY), |m, p| m.min(*p));
            let mut seen = vec![false; side * side];
            for p in pts {
                let q = *p - lo;
                let i = q.y as usize * side + q.x as usize;
                assert!(!seen[i], "order {order} revisits {p}");
                seen[i] = true;
            }
            assert!(pts.windows(2).all(|w| w[0].distance(w[1]) == 1.0));
            assert_eq!(LSystem::hilbert(order).cost().moves, (side * side - 1) as f64);
        }
    }

    #[test]
    fn blocks_draw_what_the_symbols_draw() {
        let systems = [
            "lsystem:axiom=X,rules=X->-YF+XFX+FY-;Y->+XF-YFY-FX+,angle=90,iterations=9",
            "lsystem:axiom=F,rules=F->F+F--F+F,angle=60,iterations=7",
            "lsystem:axiom=FX,rules=X->X+YF+;Y->-FX-Y,angle=90,iterations=14",
            "lsystem:axiom=F,rules=F->F|F+F-F,angle=45,iterations=6",
            "lsystem:axiom=X,rules=X->F[+X][-X]FX;F->FF,angle=25.7,iterations=5",
            "lsystem:axiom=F,rules=F->F+fF-F,angle=72,iterations=6",
            "lsystem:axiom=F,rules=F->F+F-F,angle=37,iterations=6",
        ];
        for text in systems {
            let system = system(text).unwrap();
            let (blocked, by_symbol) = (system.walk_with(true), system.walk_with(false));
            assert!(blocked == by_symbol, "{text}: the paths differ");
            assert!(!blocked.is_empty(), "{text}");
        }
    }

    /// An L-system from its spec, with the catalog's defaults, as `Pattern::parse` makes it.
    fn system(text: &str) -> Result<LSystem, PatternError> {
        let mut spec = Spec::parse(text).unwrap();
        super::super::catalog::kind("lsystem").unwrap().complete(&mut spec).unwrap();
        LSystem::from_spec(&spec)
    }

    #[test]
    fn branches_and_moves_start_new_paths() {
        let paths = system("lsystem:axiom=F[+F]fF,angle=90,iterations=0").unwrap().walk();
        let expected =
            vec![vec![DVec2::ZERO, DVec2::X, DVec2::new(1.0, 1.0)], vec![DVec2::new(2.0, 0.0), DVec2::new(3.0, 0.0)]];
        assert_eq!(paths, expected);
    }

    #[test]
    fn runaway_expansions_are_refused_before_walking() {
        let err = system("lsystem:axiom=F,rules=F->FF,iterations=30").unwrap_err().to_string();
        assert!(err.contains("1.074e9 moves"), "{err}");
    }

    #[test]
    fn expansions_that_only_rewrite_are_refused_too() {
        // One step to draw, and 2^30 symbols for the turtle to read: this hung before it was counted.
        let err = system("lsystem:axiom=FX,rules=X->XX,iterations=30").unwrap_err().to_string();
        assert!(err.contains("2.147e9 symbols"), "{err}");
        // The largest Hilbert curve stays within the bound, and the count is the walk's.
        assert!(LSystem::hilbert(12).cost().symbols <= MAX_SYMBOLS);
        let small = LSystem::hilbert(2);
        let mut read = 0.0;
        fn visit(system: &LSystem, symbol: char, depth: u32, read: &mut f64) {
            *read += 1.0;
            if let Some(body) = system.rules.get(&symbol).filter(|_| depth > 0) {
                body.chars().for_each(|c| visit(system, c, depth - 1, read));
            }
        }
        small.axiom.chars().for_each(|c| visit(&small, c, small.iterations, &mut read));
        assert_eq!(small.cost().symbols, read);
    }

    #[test]
    fn a_heading_read_from_the_table_is_the_step_worked_out() {
        for angle in [90.0, 60.0, 45.0, 22.5, 120.0, 72.0, 0.5, 70.0, 360.0 / 7.0, 36.1] {
            let compass = Compass::new(angle);
            // The table serves angles that divide the circle exactly, and only those.
            assert_eq!(compass.parts.is_some(), [90.0, 60.0, 45.0, 22.5, 120.0, 72.0, 0.5].contains(&angle), "{angle}");
            let (mut kept, mut counted) = (Heading::default(), Heading::default());
            let mut state = 0x2545f4914f6cdd1du64;
            for i in 0..20_000 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let by = if state.is_multiple_of(3) { 1 } else { -1 };
                compass.turn(&mut kept, by);
                counted.turns += by;
                if i % 97 == 0 {
                    kept.about = !kept.about;
                    counted.about = kept.about;
                }
                assert_eq!(compass.step(kept), unit(counted.degrees(angle)), "{angle}° after {i} turns");
            }
        }
    }

    #[test]
    fn a_turn_back_is_half_a_turn_at_any_angle() {
        let path = &system("lsystem:axiom=FF|F,angle=70,iterations=0").unwrap().walk()[0];
        assert_eq!(path.last(), Some(&DVec2::X));
    }
}
