//! The navigation grid: navigable points on a 1 m lattice, edges where the agent can pass,
//! connected components and all-pairs geodesic distances (BFS, in edges = metres).
//!
//! The agent is a vertical cylinder of radius [`AGENT_RADIUS_M`] from [`STEP_HEIGHT_M`] (lower
//! obstacles such as mats are stepped over) up to [`AGENT_HEIGHT_M`]. A lattice point is
//! navigable when it lies on a room's floor and the cylinder there touches nothing; an edge
//! joins two 4-neighbours when the box the cylinder sweeps between them touches nothing.

use rayon::prelude::*;

use crate::geometry::SceneGeometry;
use crate::scene::SceneFile;

pub use crate::body::{AGENT_HEIGHT_M, AGENT_RADIUS_M, STEP_HEIGHT_M};
/// Lattice spacing, metres.
pub const GRID_SPACING_M: f32 = 1.0;
/// Marks "no node" in [`NavGrid::neighbour`] tables and "unreachable" in distances.
pub const NONE: u32 = u32::MAX;
/// Geodesic distance value for unreachable pairs.
pub const UNREACHABLE: u16 = u16::MAX;

/// Unit step of each heading index: 0 → +x (0°), 1 → +y (90°), 2 → −x, 3 → −y.
pub const HEADING_STEPS: [[i32; 2]; 4] = [[1, 0], [0, 1], [-1, 0], [0, -1]];

/// The navigation graph of one scene.
#[derive(Clone, Debug)]
pub struct NavGrid {
    /// Lattice coordinate (column, row) of each node; position = origin + coordinate metres.
    cells: Vec<[i32; 2]>,
    origin_m: [f32; 2],
    /// Per node and heading: the neighbour reached by moving forward, or [`NONE`].
    neighbours: Vec<[u32; 4]>,
    component: Vec<u32>,
    component_sizes: Vec<u32>,
    /// Row-major `n × n` hop counts, [`UNREACHABLE`] across components.
    distances: Vec<u16>,
}

impl NavGrid {
    /// Builds the grid of a scene. Nodes are ordered by row (y), then column (x).
    pub fn build(scene: &SceneFile, geometry: &SceneGeometry) -> NavGrid {
        let origin = scene.grid_origin_m;
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for room in &scene.rooms {
            for k in 0..2 {
                lo[k] = lo[k].min(room.min_m[k]);
                hi[k] = hi[k].max(room.max_m[k]);
            }
        }
        let range = |k: usize| {
            let first = ((lo[k] - origin[k]) / GRID_SPACING_M).floor() as i32;
            let last = ((hi[k] - origin[k]) / GRID_SPACING_M).ceil() as i32;
            first..=last
        };
        let mut candidates = Vec::new();
        for row in range(1) {
            for col in range(0) {
                candidates.push([col, row]);
            }
        }
        let position = |c: [i32; 2]| {
            [
                origin[0] + c[0] as f32 * GRID_SPACING_M,
                origin[1] + c[1] as f32 * GRID_SPACING_M,
            ]
        };
        let cells: Vec<[i32; 2]> = candidates
            .into_par_iter()
            .filter(|&c| {
                let p = position(c);
                let on_floor = scene.rooms.iter().any(|r| {
                    p[0] > r.min_m[0] && p[0] < r.max_m[0] && p[1] > r.min_m[1] && p[1] < r.max_m[1]
                });
                on_floor
                    && !geometry.cylinder_blocked(p, AGENT_RADIUS_M, STEP_HEIGHT_M, AGENT_HEIGHT_M)
            })
            .collect();

        let index: std::collections::HashMap<[i32; 2], u32> = cells
            .iter()
            .enumerate()
            .map(|(i, &c)| (c, i as u32))
            .collect();
        let neighbours: Vec<[u32; 4]> = cells
            .par_iter()
            .map(|&c| {
                HEADING_STEPS.map(|[dx, dy]| {
                    let next = [c[0] + dx, c[1] + dy];
                    match index.get(&next) {
                        Some(&j)
                            if !geometry.sweep_blocked(
                                position(c),
                                position(next),
                                AGENT_RADIUS_M,
                                STEP_HEIGHT_M,
                                AGENT_HEIGHT_M,
                            ) =>
                        {
                            j
                        }
                        _ => NONE,
                    }
                })
            })
            .collect();
        // The sweep is symmetric, but make the graph exactly undirected regardless of
        // floating-point asymmetry: keep an edge only when both directions passed.
        let neighbours: Vec<[u32; 4]> = neighbours
            .iter()
            .enumerate()
            .map(|(i, edges)| {
                let mut out = *edges;
                for (h, e) in out.iter_mut().enumerate() {
                    if *e != NONE && neighbours[*e as usize][(h + 2) % 4] != i as u32 {
                        *e = NONE;
                    }
                }
                out
            })
            .collect();

        let (component, component_sizes) = components(&neighbours);
        let n = cells.len();
        let mut distances = vec![UNREACHABLE; n * n];
        distances
            .par_chunks_mut(n.max(1))
            .enumerate()
            .for_each(|(source, row)| bfs_into(&neighbours, &[source as u32], row));
        NavGrid {
            cells,
            origin_m: origin,
            neighbours,
            component,
            component_sizes,
            distances,
        }
    }

    /// Number of navigable points.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the grid has no navigable point.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Position of a node on the floor plane, metres.
    pub fn position_m(&self, node: u32) -> [f32; 2] {
        let c = self.cells[node as usize];
        [
            self.origin_m[0] + c[0] as f32 * GRID_SPACING_M,
            self.origin_m[1] + c[1] as f32 * GRID_SPACING_M,
        ]
    }

    /// The node reached by moving forward from `node` at heading index `heading`, if any.
    pub fn neighbour(&self, node: u32, heading: u8) -> Option<u32> {
        let n = self.neighbours[node as usize][heading as usize & 3];
        (n != NONE).then_some(n)
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.neighbours
            .iter()
            .map(|e| e.iter().filter(|&&x| x != NONE).count())
            .sum::<usize>()
            / 2
    }

    /// Connected-component id of a node (components sorted by size, largest is 0).
    pub fn component(&self, node: u32) -> u32 {
        self.component[node as usize]
    }

    /// Sizes of the connected components, largest first.
    pub fn component_sizes(&self) -> &[u32] {
        &self.component_sizes
    }

    /// Geodesic distance between two nodes in edges (= metres), or `None` if unreachable.
    pub fn distance(&self, a: u32, b: u32) -> Option<u16> {
        let d = self.distances[a as usize * self.len() + b as usize];
        (d != UNREACHABLE).then_some(d)
    }

    /// The node at a lattice position (metres), if it is navigable and within 0.5 m.
    pub fn node_at(&self, xy_m: [f32; 2]) -> Option<u32> {
        let col = ((xy_m[0] - self.origin_m[0]) / GRID_SPACING_M).round() as i32;
        let row = ((xy_m[1] - self.origin_m[1]) / GRID_SPACING_M).round() as i32;
        self.cells
            .binary_search_by(|c| (c[1], c[0]).cmp(&(row, col)))
            .ok()
            .map(|i| i as u32)
    }

    /// Multi-source BFS hop counts from `sources` to every node ([`UNREACHABLE`] elsewhere).
    pub fn distance_field(&self, sources: &[u32]) -> Vec<u16> {
        let mut out = vec![UNREACHABLE; self.len()];
        bfs_into(&self.neighbours, sources, &mut out);
        out
    }
}

fn bfs_into(neighbours: &[[u32; 4]], sources: &[u32], out: &mut [u16]) {
    let mut queue = std::collections::VecDeque::with_capacity(neighbours.len());
    for &s in sources {
        if out[s as usize] != 0 {
            out[s as usize] = 0;
            queue.push_back(s);
        }
    }
    while let Some(node) = queue.pop_front() {
        let d = out[node as usize] + 1;
        for &next in &neighbours[node as usize] {
            if next != NONE && out[next as usize] == UNREACHABLE {
                out[next as usize] = d;
                queue.push_back(next);
            }
        }
    }
}

fn components(neighbours: &[[u32; 4]]) -> (Vec<u32>, Vec<u32>) {
    let n = neighbours.len();
    let mut raw = vec![NONE; n];
    let mut sizes = Vec::new();
    for start in 0..n {
        if raw[start] != NONE {
            continue;
        }
        let id = sizes.len() as u32;
        let mut stack = vec![start as u32];
        raw[start] = id;
        let mut size = 0;
        while let Some(node) = stack.pop() {
            size += 1;
            for &next in &neighbours[node as usize] {
                if next != NONE && raw[next as usize] == NONE {
                    raw[next as usize] = id;
                    stack.push(next);
                }
            }
        }
        sizes.push(size);
    }
    // Renumber by decreasing size (ties by first node), so component 0 is the largest.
    let mut order: Vec<u32> = (0..sizes.len() as u32).collect();
    order.sort_by_key(|&c| std::cmp::Reverse(sizes[c as usize]));
    let mut rank = vec![0u32; sizes.len()];
    for (r, &c) in order.iter().enumerate() {
        rank[c as usize] = r as u32;
    }
    let component = raw.iter().map(|&c| rank[c as usize]).collect();
    let sorted_sizes = order.iter().map(|&c| sizes[c as usize]).collect();
    (component, sorted_sizes)
}
