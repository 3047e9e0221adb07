//! Drawing a lattice, given as walls between vertices, in the fewest continuous paths.
//!
//! A connected graph with 2k odd-degree vertices needs exactly k trails (one when k = 0). Pairing
//! the odd vertices with joins, walking an Euler circuit of the joined graph (Hierholzer), and
//! cutting it at the joins reaches that bound. Pairs are taken in the order of the vertices'
//! keys, so on a lattice a pair is usually one wall apart and the cut leaves a short travel.
//! With `retrace`, each join is a shortest walk along existing walls instead of a cut: one path,
//! with those walls printed twice.

use glam::DVec2;
use std::collections::VecDeque;

pub struct Lattice {
    pub vertices: Vec<DVec2>,
    /// Each wall once, as a pair of vertex indices.
    pub walls: Vec<[usize; 2]>,
}

#[derive(Clone, Copy)]
struct Edge {
    ends: [usize; 2],
    /// A join added to pair odd vertices: cut here, or walked along real walls when retracing.
    join: bool,
}

impl Lattice {
    /// Each path is a list of vertex positions; every wall is in exactly one path, once, unless
    /// `retrace`, which returns one path per connected part.
    pub fn trails(&self, retrace: bool) -> Vec<Vec<DVec2>> {
        let n = self.vertices.len();
        let mut edges: Vec<Edge> = self.walls.iter().map(|&ends| Edge { ends, join: false }).collect();
        let mut adjacency: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, e) in edges.iter().enumerate() {
            adjacency[e.ends[0]].push(i);
            adjacency[e.ends[1]].push(i);
        }
        let walls_only = adjacency.clone();
        let component = components(n, &walls_only, &edges);
        // Odd vertices in key order (vertex order), paired within their own part.
        let mut open: Vec<Option<usize>> = vec![None; n.max(1)];
        for v in (0..n).filter(|&v| walls_only[v].len() % 2 == 1) {
            let c = component[v];
            match open[c].take() {
                Some(u) => {
                    adjacency[u].push(edges.len());
                    adjacency[v].push(edges.len());
                    edges.push(Edge { ends: [u, v], join: true });
                }
                None => open[c] = Some(v),
            }
        }
        let mut used = vec![false; edges.len()];
        let mut next = vec![0usize; n];
        let mut paths = Vec::new();
        for start in 0..n {
            if adjacency[start].iter().all(|&e| used[e]) {
                continue;
            }
            let circuit = euler_circuit(start, &edges, &adjacency, &mut used, &mut next);
            paths.extend(self.cut(&circuit, &edges, &walls_only, retrace));
        }
        paths
    }

    /// Splits a circuit (vertices, with the edge taken to reach each) at its joins.
    fn cut(
        &self,
        circuit: &[(usize, Option<usize>)],
        edges: &[Edge],
        walls: &[Vec<usize>],
        retrace: bool,
    ) -> Vec<Vec<DVec2>> {
        let mut paths = Vec::new();
        let mut path: Vec<usize> = Vec::new();
        // Rotate the closed circuit to begin just after a join, when it has one, and leave out
        // the return along that join.
        let first_join = circuit.iter().position(|(_, e)| e.is_some_and(|e| edges[e].join));
        let order: Vec<(usize, Option<usize>)> = match first_join {
            Some(j) => circuit[j..].iter().chain(&circuit[1..j]).copied().collect(),
            None => circuit.to_vec(),
        };
        for (i, &(v, via)) in order.iter().enumerate() {
            match via {
                Some(e) if edges[e].join && i > 0 => {
                    if retrace {
                        let from = *path.last().expect("a circuit step follows a vertex");
                        path.extend(shortest_walk(from, v, edges, walls).into_iter().skip(1));
                    } else {
                        paths.push(std::mem::take(&mut path));
                        path.push(v);
                    }
                }
                _ => path.push(v),
            }
        }
        paths.push(path);
        paths.retain(|p| p.len() >= 2);
        paths.into_iter().map(|p| p.into_iter().map(|v| self.vertices[v]).collect()).collect()
    }
}

/// Hierholzer's algorithm, iteratively: the vertices of an Euler circuit from `start`, each with
/// the edge that reached it.
fn euler_circuit(
    start: usize,
    edges: &[Edge],
    adjacency: &[Vec<usize>],
    used: &mut [bool],
    next: &mut [usize],
) -> Vec<(usize, Option<usize>)> {
    let mut stack: Vec<(usize, Option<usize>)> = vec![(start, None)];
    let mut circuit = Vec::new();
    while let Some(&(v, _)) = stack.last() {
        while next[v] < adjacency[v].len() && used[adjacency[v][next[v]]] {
            next[v] += 1;
        }
        match adjacency[v].get(next[v]) {
            Some(&e) => {
                used[e] = true;
                let [a, b] = edges[e].ends;
                stack.push((if a == v { b } else { a }, Some(e)));
            }
            None => circuit.push(stack.pop().expect("the stack is not empty")),
        }
    }
    // Each vertex is popped just before the one it was reached from, so reversed, every vertex's
    // edge joins it to the vertex before it: the walk forwards.
    circuit.reverse();
    circuit
}

/// Breadth-first search over walls: the vertices from `from` to `to`.
fn shortest_walk(from: usize, to: usize, edges: &[Edge], walls: &[Vec<usize>]) -> Vec<usize> {
    let mut came_from = vec![usize::MAX; walls.len()];
    came_from[from] = from;
    let mut queue = VecDeque::from([from]);
    while let Some(v) = queue.pop_front() {
        if v == to {
            break;
        }
        for &e in &walls[v] {
            let [a, b] = edges[e].ends;
            let w = if a == v { b } else { a };
            if came_from[w] == usize::MAX {
                came_from[w] = v;
                queue.push_back(w);
            }
        }
    }
    let mut walk = vec![to];
    while let Some(&v) = walk.last().filter(|&&v| v != from) {
        walk.push(came_from[v]);
    }
    walk.reverse();
    walk
}

fn components(n: usize, walls: &[Vec<usize>], edges: &[Edge]) -> Vec<usize> {
    let mut part = vec![usize::MAX; n];
    let mut count = 0;
    for root in 0..n {
        if part[root] != usize::MAX {
            continue;
        }
        let mut stack = vec![root];
        part[root] = count;
        while let Some(v) = stack.pop() {
            for &e in &walls[v] {
                for w in edges[e].ends {
                    if part[w] == usize::MAX {
                        part[w] = count;
                        stack.push(w);
                    }
                }
            }
        }
        count += 1;
    }
    part
}
