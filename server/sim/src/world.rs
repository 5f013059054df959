//! A loaded scene ready to simulate: geometry, navigation grid, and per target object the
//! nodes from which it counts as found, the geodesic distance field to them, and the
//! geodesic distance to the object itself; and the benchmark scenes' worlds, built once per
//! process ([`benchmark_world`]).

use std::sync::{Arc, OnceLock};

use crate::geometry::SceneGeometry;
use crate::grid::{NavGrid, UNREACHABLE};
use crate::scene::benchmark::{BENCHMARK_SCENES, benchmark_scene};
use crate::scene::footprint::Footprint;
use crate::scene::{Category, Scene, SceneError};

/// An agent that calls STOP within this distance of a target object finds it, metres.
pub const SUCCESS_DISTANCE_M: f32 = 1.0;
/// Height at which "is a wall between" is tested for success, metres.
const VISIBILITY_Z_M: f32 = 1.0;

/// A scene object of a sounding target category.
#[derive(Clone, Debug)]
pub struct TargetObject {
    /// Index into the scene's `objects`.
    pub object: usize,
    pub category: Category,
    /// Nodes within [`SUCCESS_DISTANCE_M`] of the object's footprint, with no wall between.
    pub goal_nodes: Vec<u32>,
    /// Geodesic hop count from every node to the nearest goal node ([`UNREACHABLE`] if none).
    pub distance: Vec<u16>,
    /// Per node, metres to the object itself: the shortest walk along the grid to a goal node
    /// plus the straight line from that node to the object's footprint (`f32::INFINITY` if
    /// no goal node is reachable). This is the paper's "distance to the target object" (the
    /// `dist` metric); `distance` is to the success region, up to 1 m nearer.
    pub object_distance_m: Vec<f32>,
}

impl TargetObject {
    /// Geodesic distance from a node to this object's goal nodes, metres (None: unreachable).
    pub fn distance_m(&self, node: u32) -> Option<f32> {
        let d = self.distance[node as usize];
        (d != UNREACHABLE).then_some(d as f32)
    }

    /// Metres from `node` to the object ([`Self::object_distance_m`]; None: unreachable).
    pub fn distance_to_object_m(&self, node: u32) -> Option<f32> {
        let d = self.object_distance_m[node as usize];
        d.is_finite().then_some(d)
    }

    /// Whether an agent at `node` is close enough to find this object.
    pub fn is_goal(&self, node: u32) -> bool {
        self.distance[node as usize] == 0
    }
}

/// A validated scene with everything derived from it.
pub struct World {
    scene: Scene,
    geometry: SceneGeometry,
    grid: NavGrid,
    targets: Vec<TargetObject>,
    /// Row-major `targets × targets` hop counts between goal regions.
    target_distances: Vec<u16>,
}

impl World {
    /// Builds geometry, grid and target fields; fails when no point is navigable or a target
    /// category has no object reachable from the largest component.
    pub fn build(scene: Scene) -> Result<World, SceneError> {
        let file = scene.file();
        let geometry = SceneGeometry::build(file);
        let grid = NavGrid::build(file, &geometry);
        if grid.is_empty() {
            return Err(SceneError::NoNavigablePoint);
        }
        let mut targets = Vec::new();
        for (i, object) in file.objects.iter().enumerate() {
            if object.category.target_index().is_none() {
                continue;
            }
            let footprint = Footprint::of(object);
            let goal_nodes: Vec<u32> = (0..grid.len() as u32)
                .filter(|&n| {
                    let p = grid.position_m(n);
                    let q = footprint.closest_point(p);
                    footprint.distance_m(p) <= SUCCESS_DISTANCE_M + 1e-4
                        && !geometry.wall_between(p, shorten(p, q, 0.02), VISIBILITY_Z_M)
                })
                .collect();
            let distance = grid.distance_field(&goal_nodes);
            let object_distance_m = object_distances_m(&grid, &footprint, &goal_nodes);
            targets.push(TargetObject {
                object: i,
                category: object.category,
                goal_nodes,
                distance,
                object_distance_m,
            });
        }
        let target_distances = targets
            .iter()
            .flat_map(|a| {
                targets.iter().map(move |b| {
                    a.goal_nodes
                        .iter()
                        .map(|&n| b.distance[n as usize])
                        .min()
                        .unwrap_or(UNREACHABLE)
                })
            })
            .collect();
        let world = World {
            scene,
            geometry,
            grid,
            targets,
            target_distances,
        };
        for &category in &world.scene.file().targets {
            if world.reachable_targets(category).next().is_none() {
                return Err(SceneError::TargetUnreachable { category });
            }
        }
        Ok(world)
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The geometry.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// The navigation grid.
    pub fn grid(&self) -> &NavGrid {
        &self.grid
    }

    /// Every object of a sounding category, with its goal nodes and distance field.
    pub fn target_objects(&self) -> &[TargetObject] {
        &self.targets
    }

    /// Geodesic distance between the goal regions of target objects `a` and `b` (indices
    /// into [`Self::target_objects`]), metres; `None` if unreachable.
    pub fn target_distance_m(&self, a: usize, b: usize) -> Option<f32> {
        let d = self.target_distances[a * self.targets.len() + b];
        (d != UNREACHABLE).then_some(d as f32)
    }

    /// Objects of `category` with a goal node in the largest component.
    pub fn reachable_targets(&self, category: Category) -> impl Iterator<Item = &TargetObject> {
        self.targets.iter().filter(move |t| {
            t.category == category && t.goal_nodes.iter().any(|&n| self.grid.component(n) == 0)
        })
    }

    /// The target object record of scene object `object`, if it is of a sounding category.
    pub fn target_object(&self, object: usize) -> Option<&TargetObject> {
        self.targets.iter().find(|t| t.object == object)
    }

    /// Free floor area, m²: room floor not covered by an obstacle footprint (objects that
    /// block the agent and walls), sampled on a 0.1 m raster.
    pub fn free_area_m2(&self) -> f32 {
        let file = self.scene.file();
        let blockers: Vec<Footprint> = file
            .objects
            .iter()
            .filter(|o| o.center_m[2] - o.size_m[2] / 2.0 < crate::body::AGENT_HEIGHT_M)
            .filter(|o| o.center_m[2] + o.size_m[2] / 2.0 > crate::body::STEP_HEIGHT_M)
            .map(Footprint::of)
            .collect();
        let step = 0.1;
        let mut free = 0usize;
        for room in &file.rooms {
            let nx = ((room.max_m[0] - room.min_m[0]) / step).round() as usize;
            let ny = ((room.max_m[1] - room.min_m[1]) / step).round() as usize;
            for j in 0..ny {
                for i in 0..nx {
                    let p = [
                        room.min_m[0] + (i as f32 + 0.5) * step,
                        room.min_m[1] + (j as f32 + 0.5) * step,
                    ];
                    let in_wall = p[0] - room.min_m[0] < 0.05
                        || room.max_m[0] - p[0] < 0.05
                        || p[1] - room.min_m[1] < 0.05
                        || room.max_m[1] - p[1] < 0.05;
                    if !in_wall && blockers.iter().all(|b| b.distance_m(p) > 0.0) {
                        free += 1;
                    }
                }
            }
        }
        free as f32 * step * step
    }
}

/// The point `margin_m` short of `q` on the segment from `p`.
fn shorten(p: [f32; 2], q: [f32; 2], margin_m: f32) -> [f32; 2] {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if len <= margin_m {
        return p;
    }
    let k = (len - margin_m) / len;
    [p[0] + dx * k, p[1] + dy * k]
}

/// Per node, the shortest walk to the object: grid hops (1 m each) to a goal node plus that
/// node's straight-line clearance to the footprint, minimised over goal nodes. Goal nodes see
/// the object with no wall between (that is what makes them goal nodes), so the last leg is
/// a straight line.
fn object_distances_m(grid: &NavGrid, footprint: &Footprint, goal_nodes: &[u32]) -> Vec<f32> {
    let clearance: Vec<(u32, f32)> = goal_nodes
        .iter()
        .map(|&g| (g, footprint.distance_m(grid.position_m(g))))
        .collect();
    (0..grid.len() as u32)
        .map(|n| {
            clearance
                .iter()
                .filter_map(|&(g, c)| grid.distance(n, g).map(|hops| f32::from(hops) + c))
                .fold(f32::INFINITY, f32::min)
        })
        .collect()
}

/// The loaded world of a benchmark scene, built once per process and shared.
pub fn benchmark_world(name: &str) -> Result<Arc<World>, SceneError> {
    static WORLDS: [OnceLock<Result<Arc<World>, String>>; BENCHMARK_SCENES.len()] =
        [const { OnceLock::new() }; BENCHMARK_SCENES.len()];
    let spec = benchmark_scene(name)?;
    WORLDS[spec.index()]
        .get_or_init(|| {
            Scene::from_json(spec.json())
                .and_then(World::build)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|problem| SceneError::Field {
            path: format!("data/scenes/{}.json", spec.name),
            problem,
        })
}
