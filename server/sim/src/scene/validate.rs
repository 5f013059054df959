//! Structural validation of a scene file, reporting the field path of the first problem.
//!
//! Checks that need the navigation grid (a navigable point exists, targets are reachable)
//! are made by [`crate::world::World::build`].

use crate::body::AGENT_HEIGHT_M;

use super::error::SceneError;
use super::footprint::{Footprint, wall_solid_intervals};
use super::format::{SCENE_FORMAT, SCENE_FORMAT_VERSION, SceneFile, Wall};
use super::vocab::{Category, TARGET_CATEGORIES};

/// Smallest door width that lets a grid edge through, metres.
pub const MIN_DOOR_WIDTH_M: f32 = 1.0;

fn field(path: impl Into<String>, problem: impl Into<String>) -> SceneError {
    SceneError::Field {
        path: path.into(),
        problem: problem.into(),
    }
}

fn finite(path: &str, values: &[f32]) -> Result<(), SceneError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(field(path, "must be finite numbers"))
    }
}

/// Validates everything that can be checked on the file alone.
pub fn validate(scene: &SceneFile) -> Result<(), SceneError> {
    if scene.format != SCENE_FORMAT {
        return Err(field(
            "format",
            format!("must be \"{SCENE_FORMAT}\", found \"{}\"", scene.format),
        ));
    }
    if scene.version != SCENE_FORMAT_VERSION {
        return Err(SceneError::UnsupportedVersion {
            found: scene.version,
            supported: SCENE_FORMAT_VERSION,
        });
    }
    let name_ok = !scene.name.is_empty()
        && scene
            .name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
    if !name_ok {
        return Err(field(
            "name",
            "must be non-empty and use only a-z, 0-9, '_' and '-'",
        ));
    }
    finite("ceiling_height_m", &[scene.ceiling_height_m])?;
    if scene.ceiling_height_m <= AGENT_HEIGHT_M {
        return Err(field(
            "ceiling_height_m",
            format!("must be > {AGENT_HEIGHT_M} (the agent's height)"),
        ));
    }
    finite("grid_origin_m", &scene.grid_origin_m)?;
    validate_rooms(scene)?;
    for (i, wall) in scene.walls.iter().enumerate() {
        validate_wall(scene, i, wall)?;
    }
    validate_doors_open(scene)?;
    validate_objects(scene)?;
    validate_targets(scene)
}

fn validate_rooms(scene: &SceneFile) -> Result<(), SceneError> {
    if scene.rooms.is_empty() {
        return Err(field("rooms", "must list at least one room"));
    }
    for (i, room) in scene.rooms.iter().enumerate() {
        finite(&format!("rooms[{i}].min_m"), &room.min_m)?;
        finite(&format!("rooms[{i}].max_m"), &room.max_m)?;
        if room.max_m[0] <= room.min_m[0] || room.max_m[1] <= room.min_m[1] {
            return Err(field(
                format!("rooms[{i}].max_m"),
                "must be > min_m in both x and y",
            ));
        }
    }
    Ok(())
}

/// Length of a wall, metres.
pub fn wall_length_m(wall: &Wall) -> f32 {
    let (dx, dy) = (wall.to_m[0] - wall.from_m[0], wall.to_m[1] - wall.from_m[1]);
    (dx * dx + dy * dy).sqrt()
}

fn validate_wall(scene: &SceneFile, i: usize, wall: &Wall) -> Result<(), SceneError> {
    let path = format!("walls[{i}]");
    finite(&format!("{path}.from_m"), &wall.from_m)?;
    finite(&format!("{path}.to_m"), &wall.to_m)?;
    let length = wall_length_m(wall);
    if length <= 0.0 {
        return Err(field(format!("{path}.to_m"), "must differ from from_m"));
    }
    if !(wall.thickness_m.is_finite() && wall.thickness_m > 0.0) {
        return Err(field(format!("{path}.thickness_m"), "must be > 0"));
    }
    let mut spans = Vec::new();
    for (j, door) in wall.doors.iter().enumerate() {
        let dpath = format!("{path}.doors[{j}]");
        finite(&dpath, &[door.offset_m, door.width_m, door.height_m])?;
        if door.width_m < MIN_DOOR_WIDTH_M {
            return Err(field(
                format!("{dpath}.width_m"),
                format!("must be >= {MIN_DOOR_WIDTH_M} m so an agent can pass"),
            ));
        }
        if door.height_m <= AGENT_HEIGHT_M || door.height_m > scene.ceiling_height_m {
            return Err(field(
                format!("{dpath}.height_m"),
                format!(
                    "must be in ({AGENT_HEIGHT_M}, {}] m (agent height to ceiling)",
                    scene.ceiling_height_m
                ),
            ));
        }
        let (a, b) = (
            door.offset_m - door.width_m / 2.0,
            door.offset_m + door.width_m / 2.0,
        );
        if a < 0.0 || b > length {
            return Err(field(
                format!("{dpath}.offset_m"),
                format!("door [{a:.2}, {b:.2}] m must lie within the wall's length {length:.2} m"),
            ));
        }
        if let Some(k) = spans.iter().position(|&[c, d]: &[f32; 2]| a < d && c < b) {
            return Err(field(dpath, format!("overlaps {path}.doors[{k}]")));
        }
        spans.push([a, b]);
    }
    Ok(())
}

/// Footprints of a wall's solid pieces (with corner extension).
fn wall_pieces(wall: &Wall) -> Vec<Footprint> {
    let length = wall_length_m(wall);
    let (ux, uy) = (
        (wall.to_m[0] - wall.from_m[0]) / length,
        (wall.to_m[1] - wall.from_m[1]) / length,
    );
    let yaw = uy.atan2(ux);
    wall_solid_intervals(length, wall.thickness_m / 2.0, &wall.doors)
        .into_iter()
        .map(|[a, b]| {
            let mid = (a + b) / 2.0;
            Footprint {
                center_m: [wall.from_m[0] + ux * mid, wall.from_m[1] + uy * mid],
                half_m: [(b - a) / 2.0, wall.thickness_m / 2.0],
                yaw_rad: yaw,
            }
        })
        .collect()
}

fn validate_doors_open(scene: &SceneFile) -> Result<(), SceneError> {
    let pieces: Vec<Vec<Footprint>> = scene.walls.iter().map(wall_pieces).collect();
    for (i, wall) in scene.walls.iter().enumerate() {
        let length = wall_length_m(wall);
        let (ux, uy) = (
            (wall.to_m[0] - wall.from_m[0]) / length,
            (wall.to_m[1] - wall.from_m[1]) / length,
        );
        for (j, door) in wall.doors.iter().enumerate() {
            // The opening's central part: walls ending at its edges (corners, T-junctions,
            // their half-thickness corner extension) do not close it; one across it does.
            let opening = Footprint {
                center_m: [
                    wall.from_m[0] + ux * door.offset_m,
                    wall.from_m[1] + uy * door.offset_m,
                ],
                half_m: [door.width_m / 2.0 - 0.1, wall.thickness_m / 2.0 - 0.001],
                yaw_rad: uy.atan2(ux),
            };
            for (k, other) in pieces.iter().enumerate() {
                if k != i && other.iter().any(|p| p.overlaps(&opening, 0.0)) {
                    return Err(field(
                        format!("walls[{i}].doors[{j}]"),
                        format!("is closed by walls[{k}]"),
                    ));
                }
            }
        }
    }
    Ok(())
}

fn validate_objects(scene: &SceneFile) -> Result<(), SceneError> {
    for (i, object) in scene.objects.iter().enumerate() {
        let path = format!("objects[{i}]");
        finite(&format!("{path}.center_m"), &object.center_m)?;
        finite(&format!("{path}.size_m"), &object.size_m)?;
        finite(&format!("{path}.yaw_deg"), &[object.yaw_deg])?;
        if object.size_m.iter().any(|&s| s <= 0.0) {
            return Err(field(format!("{path}.size_m"), "must be > 0"));
        }
        let bottom = object.center_m[2] - object.size_m[2] / 2.0;
        let top = object.center_m[2] + object.size_m[2] / 2.0;
        if bottom < -0.01 || top > scene.ceiling_height_m + 0.01 {
            return Err(field(
                format!("{path}.center_m"),
                format!(
                    "box spans z [{bottom:.2}, {top:.2}] m, must stay within floor and ceiling [0, {}] m",
                    scene.ceiling_height_m
                ),
            ));
        }
    }
    for (i, source) in scene.sound_sources.iter().enumerate() {
        if source.object >= scene.objects.len() {
            return Err(field(
                format!("sound_sources[{i}].object"),
                format!(
                    "is {}, must be an index into objects (0..{})",
                    source.object,
                    scene.objects.len()
                ),
            ));
        }
        if source.sound.trim().is_empty() {
            return Err(field(
                format!("sound_sources[{i}].sound"),
                "must not be empty",
            ));
        }
    }
    Ok(())
}

fn validate_targets(scene: &SceneFile) -> Result<(), SceneError> {
    if scene.targets.is_empty() || scene.targets.len() > 3 {
        return Err(field("targets", "must list 1 to 3 target categories"));
    }
    for (i, &target) in scene.targets.iter().enumerate() {
        if target.target_index().is_none() {
            let allowed: Vec<&str> = TARGET_CATEGORIES.iter().map(|c| c.name()).collect();
            return Err(field(
                format!("targets[{i}]"),
                format!(
                    "`{target}` is not a sounding category; allowed: {}",
                    allowed.join(", ")
                ),
            ));
        }
        if scene.targets[..i].contains(&target) {
            return Err(field(
                format!("targets[{i}]"),
                format!("`{target}` is listed twice"),
            ));
        }
        if !scene.objects.iter().any(|o| o.category == target) {
            return Err(SceneError::TargetAbsent { category: target });
        }
    }
    Ok(())
}

/// The objects of a category, by index.
pub fn objects_of(scene: &SceneFile, category: Category) -> impl Iterator<Item = usize> + '_ {
    scene
        .objects
        .iter()
        .enumerate()
        .filter(move |(_, o)| o.category == category)
        .map(|(i, _)| i)
}
