//! The deterministic scene generator: a floor plan (rooms, doors, open sides), walls derived
//! from it, and seeded furniture. The same (layout, seed) always gives the same scene file.

mod furnish;
pub mod layouts;
pub mod plan;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::scene::{Category, Provenance, SCENE_FORMAT, SCENE_FORMAT_VERSION, SceneFile};

pub use plan::{Join, Plan, PlanRoom, RoomId};

/// A named layout the generator knows.
#[derive(Clone, Copy, Debug)]
pub struct LayoutSpec {
    pub name: &'static str,
    pub description: &'static str,
    pub targets: &'static [Category],
    pub ceiling_height_m: f32,
    pub plan: fn(&mut ChaCha8Rng) -> Plan,
}

/// The five benchmark layouts.
pub const LAYOUTS: [LayoutSpec; 5] = [
    LayoutSpec {
        name: "studio",
        description: "one room with a kitchenette (analog of Matterport3D GdvgFV5R1Z5)",
        targets: &[Category::Picture],
        ceiling_height_m: 2.6,
        plan: layouts::studio,
    },
    LayoutSpec {
        name: "corridor",
        description: "a long passage joining two areas (analog of ac26ZMwG7aT)",
        targets: &[Category::Sink],
        ceiling_height_m: 2.8,
        plan: layouts::corridor,
    },
    LayoutSpec {
        name: "apartment",
        description: "bedroom, two bathrooms, open kitchen/living (analog of 17DRP5sb8fy)",
        targets: &[Category::Bed, Category::Counter],
        ceiling_height_m: 2.6,
        plan: layouts::apartment,
    },
    LayoutSpec {
        name: "ranch",
        description: "five bedrooms, two bathrooms, open dining room (analog of JeFG25nYj2p)",
        targets: &[Category::Picture, Category::Table],
        ceiling_height_m: 2.7,
        plan: layouts::ranch,
    },
    LayoutSpec {
        name: "maze",
        description: "large building of corridors and rooms, some sealed (analog of B6ByNegPMKs)",
        targets: &[Category::Chair, Category::Table, Category::ChestOfDrawers],
        ceiling_height_m: 3.0,
        plan: layouts::maze,
    },
];

/// Looks up a layout by name.
pub fn layout(name: &str) -> Option<&'static LayoutSpec> {
    LAYOUTS.iter().find(|l| l.name == name)
}

/// Generates the scene file of a layout from a seed.
pub fn generate(spec: &LayoutSpec, seed: u64) -> SceneFile {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let plan = (spec.plan)(&mut rng);
    let walls = plan.build_walls(&mut rng);
    let objects = furnish::furnish(&plan, &walls, &mut rng);
    SceneFile {
        format: SCENE_FORMAT.to_string(),
        version: SCENE_FORMAT_VERSION,
        name: spec.name.to_string(),
        description: spec.description.to_string(),
        ceiling_height_m: spec.ceiling_height_m,
        floor_material: crate::scene::Material::Carpet,
        ceiling_material: crate::scene::Material::AcousticTile,
        grid_origin_m: [0.5, 0.5],
        targets: spec.targets.to_vec(),
        rooms: plan.scene_rooms(),
        walls: walls.walls,
        objects,
        sound_sources: Vec::new(),
        provenance: Some(Provenance {
            generator: format!("crona-sim layout {}", spec.name),
            seed,
        }),
    }
}
