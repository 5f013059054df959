//! The bridge to crona-acoustics: a scene's geometry as acoustic boxes, and the sound sources
//! of its target objects (the `audio` sensor that uses them is [`crate::sensors::audio`]).

use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, AcousticsError, Materials, Sound,
};

use crate::world::World;

/// Height of the listener's ears above the floor, metres (the camera height: one head).
pub const EAR_HEIGHT_M: f32 = 1.25;

/// Every part of the scene (wall pieces, lintels, floor and ceiling slabs, objects) as an
/// acoustic box with its material.
pub fn acoustic_geometry(world: &World) -> Result<AcousticGeometry, AcousticsError> {
    let materials = Materials::builtin();
    let boxes = world
        .geometry()
        .parts()
        .iter()
        .map(|p| {
            Ok(AcousticBox::new(
                p.center_m,
                p.half_extents_m,
                p.yaw_rad,
                materials.by_name(p.material.name())?,
            ))
        })
        .collect::<Result<Vec<_>, AcousticsError>>()?;
    Ok(AcousticGeometry::new(boxes))
}

/// The acoustic scene of a world (validated boxes and their ray-casting structure).
pub fn acoustic_scene(world: &World) -> Result<AcousticScene, AcousticsError> {
    AcousticScene::new(&acoustic_geometry(world)?, Materials::builtin())
}

/// The source point of scene object `object`: its centre, lifted out of its own box.
pub fn source_point(scene: &AcousticScene, world: &World, object: usize) -> [f32; 3] {
    scene.lift_out_of_solids(world.scene().file().objects[object].center_m)
}

/// The built-in sound of a target category (the paper's seven).
pub fn sound_of(category: crate::scene::Category) -> Result<Sound, AcousticsError> {
    Sound::for_category(category.name())
}

/// The scene hash as the 32 bytes the response cache keys on.
pub fn scene_hash_bytes(world: &World) -> [u8; 32] {
    *blake3::hash(world.scene().content_hash().as_bytes()).as_bytes()
}
