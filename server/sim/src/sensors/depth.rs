//! The depth camera (and the flat-shaded `rgb` camera that shares its rays).
//!
//! A pinhole camera at the agent's node, [`DepthConfig::camera_height_m`] above the floor,
//! looking along the heading. Pixel (row v, column u) looks along
//! `forward + a·left + b·up` with `a = tan(hfov/2)·(1 − 2(u + ½)/R)` and
//! `b = tan(vfov/2)·(1 − 2(v + ½)/R)`: row 0 is the top, column 0 the left. The value is the
//! planar depth (distance along the optical axis, as Habitat reports it) divided by the
//! maximum depth, clamped to [0, 1]; nothing within range reads 1. Poses are discrete, so
//! every (node, heading) image is computed once per scene and configuration and shared.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock, Weak};

use rayon::prelude::*;

use crate::geometry::PartKind;
use crate::world::World;

/// Depth resolutions the paper's ablation uses (any 1..=[`MAX_RESOLUTION`] is accepted).
pub const PAPER_RESOLUTIONS: [usize; 4] = [4, 8, 16, 32];
/// Largest accepted resolution.
pub const MAX_RESOLUTION: usize = 256;

/// Depth camera parameters; defaults are the paper's main-text values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthConfig {
    /// Image side R (R×R pixels).
    pub resolution: usize,
    /// Horizontal field of view, degrees (vertical is equal: square pixels, square image).
    pub hfov_deg: f32,
    /// Depth that maps to 1.0, metres (paper main text: 5 m; its hyper-parameter table: 3 m).
    pub max_depth_m: f32,
    /// Camera height above the floor, metres.
    pub camera_height_m: f32,
}

impl Default for DepthConfig {
    fn default() -> Self {
        DepthConfig {
            resolution: 16,
            hfov_deg: 10.0,
            max_depth_m: 5.0,
            camera_height_m: 1.25,
        }
    }
}

/// A depth configuration value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("depth.{field}: {problem}")]
pub struct DepthConfigError {
    pub field: &'static str,
    pub problem: String,
}

impl DepthConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DepthConfigError> {
        let bad = |field, problem: String| Err(DepthConfigError { field, problem });
        if self.resolution == 0 || self.resolution > MAX_RESOLUTION {
            return bad(
                "resolution",
                format!(
                    "is {}, must be in 1..={MAX_RESOLUTION} (paper: 4, 8, 16, 32)",
                    self.resolution
                ),
            );
        }
        if !(self.hfov_deg > 0.0 && self.hfov_deg < 180.0) {
            return bad(
                "hfov_deg",
                format!("is {}, must be in (0, 180)", self.hfov_deg),
            );
        }
        if !(self.max_depth_m > 0.0 && self.max_depth_m.is_finite()) {
            return bad(
                "max_depth_m",
                format!("is {}, must be > 0", self.max_depth_m),
            );
        }
        if !(self.camera_height_m > 0.0 && self.camera_height_m.is_finite()) {
            return bad(
                "camera_height_m",
                format!("is {}, must be > 0", self.camera_height_m),
            );
        }
        Ok(())
    }

    /// Pixels per image.
    pub fn pixels(&self) -> usize {
        self.resolution * self.resolution
    }
}

/// Ray direction of pixel (v, u) for heading `theta_rad` (unnormalised: forward component 1,
/// so the ray's time of impact is the planar depth).
pub fn pixel_direction(config: &DepthConfig, theta_rad: f32, v: usize, u: usize) -> [f32; 3] {
    let r = config.resolution as f32;
    let t = (config.hfov_deg.to_radians() / 2.0).tan();
    let a = t * (1.0 - 2.0 * (u as f32 + 0.5) / r);
    let b = t * (1.0 - 2.0 * (v as f32 + 0.5) / r);
    let (s, c) = theta_rad.sin_cos();
    // forward (c, s, 0) + a·left (−s, c, 0) + b·up (0, 0, 1)
    [c - a * s, s + a * c, b]
}

/// Renders one depth image (row-major R×R, values in [0, 1]) from an arbitrary pose.
pub fn render_depth(
    world: &World,
    config: &DepthConfig,
    xy_m: [f32; 2],
    theta_rad: f32,
    out: &mut [f32],
) {
    let origin = [xy_m[0], xy_m[1], config.camera_height_m];
    let r = config.resolution;
    for v in 0..r {
        for u in 0..r {
            let dir = pixel_direction(config, theta_rad, v, u);
            let depth = world
                .geometry()
                .cast_ray(origin, dir, config.max_depth_m)
                .map_or(config.max_depth_m, |hit| hit.toi);
            out[v * r + u] = (depth / config.max_depth_m).clamp(0.0, 1.0);
        }
    }
}

/// Renders one flat-shaded colour image (row-major R×R×3 sRGB) from an arbitrary pose.
pub fn render_rgb(
    world: &World,
    config: &DepthConfig,
    xy_m: [f32; 2],
    theta_rad: f32,
    out: &mut [u8],
) {
    const SKY: [u8; 3] = [20, 20, 24];
    const LIGHT: [f32; 3] = [0.32, 0.53, 0.78];
    let origin = [xy_m[0], xy_m[1], config.camera_height_m];
    let r = config.resolution;
    let parts = world.geometry().parts();
    for v in 0..r {
        for u in 0..r {
            let dir = pixel_direction(config, theta_rad, v, u);
            let colour = match world.geometry().cast_ray(origin, dir, 100.0) {
                None => SKY,
                Some(hit) => {
                    let part = &parts[hit.part];
                    let base = match (part.kind, part.category) {
                        (_, Some(category)) => category.colour(),
                        (PartKind::Floor, _) => [150, 128, 108],
                        (PartKind::Ceiling, _) => [232, 232, 228],
                        _ => [205, 203, 196],
                    };
                    let n = hit.normal;
                    let lambert = (n[0] * LIGHT[0] + n[1] * LIGHT[1] + n[2] * LIGHT[2]).abs();
                    let shade = 0.55 + 0.45 * lambert;
                    base.map(|c| (c as f32 * shade).round().clamp(0.0, 255.0) as u8)
                }
            };
            out[(v * r + u) * 3..(v * r + u) * 3 + 3].copy_from_slice(&colour);
        }
    }
}

/// Images of every (node, heading) of one scene for one configuration.
pub struct ImageCache<T> {
    per_image: usize,
    data: Vec<T>,
}

impl<T> ImageCache<T> {
    /// The image at `node` looking along heading index `heading` (0..4).
    pub fn image(&self, node: u32, heading: u8) -> &[T] {
        let i = (node as usize * 4 + (heading & 3) as usize) * self.per_image;
        &self.data[i..i + self.per_image]
    }

    /// Values per image.
    pub fn per_image(&self) -> usize {
        self.per_image
    }
}

type CacheKey = (String, [u32; 4]);

fn key(world: &World, config: &DepthConfig) -> CacheKey {
    (
        world.scene().content_hash().to_string(),
        [
            config.resolution as u32,
            config.hfov_deg.to_bits(),
            config.max_depth_m.to_bits(),
            config.camera_height_m.to_bits(),
        ],
    )
}

fn build<T: Default + Clone + Send>(
    world: &World,
    config: &DepthConfig,
    channels: usize,
    render: impl Fn(&World, &DepthConfig, [f32; 2], f32, &mut [T]) + Sync,
) -> ImageCache<T> {
    let per_image = config.pixels() * channels;
    let mut data = vec![T::default(); world.grid().len() * 4 * per_image];
    data.par_chunks_mut(per_image)
        .enumerate()
        .for_each(|(i, out)| {
            let node = (i / 4) as u32;
            let theta = (i % 4) as f32 * std::f32::consts::FRAC_PI_2;
            render(world, config, world.grid().position_m(node), theta, out);
        });
    ImageCache { per_image, data }
}

/// The process-wide depth cache of a scene and configuration (built on first use, shared by
/// every env of the process while any holds it).
pub fn depth_cache(world: &World, config: &DepthConfig) -> Arc<ImageCache<f32>> {
    static CACHES: OnceLock<Mutex<HashMap<CacheKey, Weak<ImageCache<f32>>>>> = OnceLock::new();
    shared(&CACHES, key(world, config), || {
        build(world, config, 1, render_depth)
    })
}

/// The process-wide rgb cache of a scene and configuration.
pub fn rgb_cache(world: &World, config: &DepthConfig) -> Arc<ImageCache<u8>> {
    static CACHES: OnceLock<Mutex<HashMap<CacheKey, Weak<ImageCache<u8>>>>> = OnceLock::new();
    shared(&CACHES, key(world, config), || {
        build(world, config, 3, render_rgb)
    })
}

fn shared<T>(
    caches: &OnceLock<Mutex<HashMap<CacheKey, Weak<T>>>>,
    key: CacheKey,
    make: impl FnOnce() -> T,
) -> Arc<T> {
    let map = caches.get_or_init(|| Mutex::new(HashMap::new()));
    // A poisoned lock only means another thread panicked while building; the map itself
    // stays consistent (entries are inserted whole), so keep using it.
    let mut map = map.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(existing) = map.get(&key).and_then(Weak::upgrade) {
        return existing;
    }
    let made = Arc::new(make());
    map.insert(key, Arc::downgrade(&made));
    made
}
