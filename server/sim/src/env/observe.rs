//! Observation and state layout, and writing one env's rows.

use crona_lang::Embedding;

use crate::scene::TARGET_CATEGORIES;
use crate::sensors::depth::{DepthConfig, ImageCache};
use crate::sensors::{Sensor, SensorSet};
use crate::task::EpisodeRunner;
use crate::task::runner::{AgentPose, MAX_TARGETS};

use super::tensor::{DType, TensorSpec};

/// Length of the instruction embedding.
pub const INSTRUCTION_DIM: usize = crona_lang::EMBEDDING_DIM;

/// The observation specs of a team, in [`Sensor::ALL`] order (keys no agent carries are
/// left out).
pub fn observation_specs(
    num_envs: usize,
    agents: &[SensorSet],
    depth: &DepthConfig,
) -> Vec<TensorSpec> {
    let r = depth.resolution;
    let mut specs = Vec::new();
    for sensor in Sensor::ALL {
        let carriers: Vec<usize> = (0..agents.len())
            .filter(|&a| agents[a].has(sensor))
            .collect();
        if carriers.is_empty() {
            continue;
        }
        let (dtype, tail, low, high, description): (DType, Vec<usize>, f32, f32, &str) =
            match sensor {
                Sensor::Pose => (
                    DType::F32,
                    vec![4],
                    f32::MIN,
                    f32::MAX,
                    "x m, y m, heading rad (counter-clockwise from +x), t steps; scene frame",
                ),
                Sensor::Depth => (
                    DType::F32,
                    vec![r, r],
                    0.0,
                    1.0,
                    "planar depth / max depth; row 0 top, column 0 left",
                ),
                Sensor::Rgb => (
                    DType::U8,
                    vec![r, r, 3],
                    0.0,
                    255.0,
                    "sRGB, flat-shaded by semantic category",
                ),
                Sensor::Audio => (
                    DType::F32,
                    vec![2, 65, 26],
                    0.0,
                    f32::MAX,
                    "binaural log1p magnitude spectrogram (left, right)",
                ),
                Sensor::AudioWave => (
                    DType::F32,
                    vec![2, crona_acoustics::BLOCK_LEN],
                    f32::MIN,
                    f32::MAX,
                    "binaural waveform of the step's second (left, right), 16 kHz",
                ),
                Sensor::Instruction => (
                    DType::F32,
                    vec![INSTRUCTION_DIM],
                    -1.0,
                    1.0,
                    "all-MiniLM-L6-v2 embedding of the agent's instruction (unit norm)",
                ),
            };
        let mut shape = vec![num_envs, carriers.len()];
        shape.extend(tail);
        specs.push(TensorSpec {
            name: sensor.name().to_string(),
            dtype,
            shape,
            agents: Some(carriers),
            low,
            high,
            description: description.to_string(),
        });
    }
    specs
}

/// The centralized-training state specs.
pub fn state_specs(num_envs: usize, agents: usize) -> Vec<TensorSpec> {
    let c = TARGET_CATEGORIES.len();
    let spec = |name: &str, tail: Vec<usize>, low: f32, high: f32, description: &str| {
        let mut shape = vec![num_envs];
        shape.extend(tail);
        TensorSpec {
            name: name.to_string(),
            dtype: DType::F32,
            shape,
            agents: None,
            low,
            high,
            description: description.to_string(),
        }
    };
    vec![
        spec(
            "agent_pose",
            vec![agents, 4],
            f32::MIN,
            f32::MAX,
            "every agent's x m, y m, heading rad, t",
        ),
        spec(
            "target_position",
            vec![MAX_TARGETS, 2],
            f32::MIN,
            f32::MAX,
            "target object centres x, y m (zero rows past the episode's targets)",
        ),
        spec(
            "target_category",
            vec![MAX_TARGETS, c],
            0.0,
            1.0,
            "one-hot target category per slot, in TARGET_CATEGORIES order",
        ),
        spec(
            "target_found",
            vec![MAX_TARGETS],
            0.0,
            1.0,
            "1 once the target is found",
        ),
        spec(
            "target_mask",
            vec![MAX_TARGETS],
            0.0,
            1.0,
            "1 for the episode's target slots",
        ),
        spec("progress", vec![1], 0.0, 1.0, "t / horizon"),
        spec(
            "belief_goal",
            vec![agents, 2],
            f32::MIN,
            f32::MAX,
            "per agent: centre x, y m of its geodesically closest unfound target (belief label)",
        ),
        spec(
            "belief_category",
            vec![agents, c],
            0.0,
            1.0,
            "per agent: multi-hot categories of all the episode's targets (belief label)",
        ),
    ]
}

/// What the observation writers read of one env at this step.
pub struct Snapshot<'a> {
    pub poses: &'a [AgentPose],
    pub t: u32,
    pub instructions: &'a [Option<&'static Embedding>],
}

/// Writes the pose rows `(x, y, θ, t)` of `agents`.
pub fn write_pose(runner: &EpisodeRunner, view: &Snapshot<'_>, agents: &[usize], out: &mut [f32]) {
    for (row, &a) in out.chunks_exact_mut(4).zip(agents) {
        let pose = view.poses[a];
        let [x, y] = runner.world().grid().position_m(pose.node);
        row.copy_from_slice(&[x, y, heading_rad(pose.heading), view.t as f32]);
    }
}

/// Writes cached camera images of `agents`.
pub fn write_images<T: Copy>(
    cache: &ImageCache<T>,
    view: &Snapshot<'_>,
    agents: &[usize],
    out: &mut [T],
) {
    for (row, &a) in out.chunks_exact_mut(cache.per_image()).zip(agents) {
        let pose = view.poses[a];
        row.copy_from_slice(cache.image(pose.node, pose.heading));
    }
}

/// Writes instruction embeddings of `agents`.
pub fn write_instructions(view: &Snapshot<'_>, agents: &[usize], out: &mut [f32]) {
    for (row, &a) in out.chunks_exact_mut(INSTRUCTION_DIM).zip(agents) {
        match view.instructions[a] {
            Some(e) => row.copy_from_slice(e),
            None => row.fill(0.0),
        }
    }
}

/// Heading index to radians.
pub fn heading_rad(heading: u8) -> f32 {
    heading as f32 * std::f32::consts::FRAC_PI_2
}

/// Writes one env's state rows into the state tensors' per-env slices (spec order).
pub fn write_state(runner: &EpisodeRunner, out: &mut [&mut [f32]]) {
    let world = runner.world();
    let objects = world.target_objects();
    let scene = world.scene().file();
    let poses = runner.poses();
    let c = TARGET_CATEGORIES.len();
    for o in out.iter_mut() {
        o.fill(0.0);
    }
    for (a, pose) in poses.iter().enumerate() {
        let [x, y] = world.grid().position_m(pose.node);
        out[0][a * 4..a * 4 + 4].copy_from_slice(&[
            x,
            y,
            heading_rad(pose.heading),
            runner.t() as f32,
        ]);
    }
    let mut categories = [0.0f32; TARGET_CATEGORIES.len()];
    for (k, (t, found)) in runner.targets().enumerate() {
        let object = &scene.objects[objects[t].object];
        out[1][k * 2..k * 2 + 2].copy_from_slice(&object.center_m[..2]);
        if let Some(ci) = object.category.target_index() {
            out[2][k * c + ci] = 1.0;
            categories[ci] = 1.0;
        }
        out[3][k] = found as u8 as f32;
        out[4][k] = 1.0;
    }
    out[5][0] = runner.t() as f32 / runner.horizon().max(1) as f32;
    for (a, pose) in poses.iter().enumerate() {
        let closest = runner
            .targets()
            .filter(|&(_, found)| !found)
            .min_by_key(|&(t, _)| objects[t].distance[pose.node as usize])
            .map(|(t, _)| &scene.objects[objects[t].object]);
        if let Some(object) = closest {
            out[6][a * 2..a * 2 + 2].copy_from_slice(&object.center_m[..2]);
        }
        out[7][a * c..a * c + c].copy_from_slice(&categories);
    }
}
