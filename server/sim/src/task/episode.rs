//! Episodes: which objects sound and where the agents start. Generated deterministically per
//! the paper's dataset table, stored as versioned JSON files that name the scene version
//! (content hash) they belong to.

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::grid::UNREACHABLE;
use crate::scene::Category;
use crate::world::World;

use super::dataset::DatasetSpec;

/// The `format` tag of episode files.
pub const EPISODES_FORMAT: &str = "crona-episodes";
/// The episode file version this crate reads and writes.
pub const EPISODES_VERSION: u32 = 1;

/// Train or validation split (the val split is the leaderboard's test set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Val,
}

impl Split {
    /// The split's name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
        }
    }
}

/// One sounding target of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeTarget {
    pub category: Category,
    /// Index into the scene's objects.
    pub object: usize,
}

/// An agent's start pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// Grid node position (x, y), metres.
    pub position_m: [f32; 2],
    /// Heading, degrees counter-clockwise from +x: 0, 90, 180 or 270.
    pub heading_deg: u16,
}

/// One episode as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Episode {
    /// Unique within the file.
    pub id: u32,
    pub split: Split,
    /// Seeds what the episode samples (instructions, sound clip offsets).
    pub seed: u64,
    /// In the scene's target order.
    pub targets: Vec<EpisodeTarget>,
    pub starts: Vec<Start>,
}

/// An episode file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeFile {
    pub format: String,
    pub version: u32,
    /// Scene name.
    pub scene: String,
    /// Content hash of the scene version these episodes belong to.
    pub scene_hash: String,
    /// Generator seed.
    pub seed: u64,
    /// The constraints the episodes satisfy.
    pub dataset: DatasetSpec,
    pub episodes: Vec<Episode>,
}

/// What is wrong with an episode file or request.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("cannot read episode file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error(
        "version: episode file version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error(
        "scene_hash: these episodes belong to scene `{scene}` version {file_hash}, but the loaded scene is version {scene_hash}; regenerate them with `crona episodes generate {scene}`"
    )]
    SceneVersion {
        scene: String,
        file_hash: String,
        scene_hash: String,
    },
    #[error("{path}: {problem}")]
    Field { path: String, problem: String },
    #[error(
        "cannot generate {wanted} episodes for `{scene}` under its constraints: only {found} distinct episodes found"
    )]
    Infeasible {
        scene: String,
        wanted: usize,
        found: usize,
    },
}

/// An episode resolved against its world: nodes and headings instead of positions.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedEpisode {
    pub id: u32,
    pub split: Split,
    pub seed: u64,
    /// Per target: index into `World::target_objects()`.
    pub targets: Vec<usize>,
    /// Per start: (node, heading index 0..4).
    pub starts: Vec<(u32, u8)>,
}

/// A loaded, checked set of episodes of one scene.
#[derive(Clone, Debug)]
pub struct EpisodeSet {
    file: EpisodeFile,
    resolved: Vec<ResolvedEpisode>,
}

impl EpisodeSet {
    /// Parses episode JSON and checks it against the world it belongs to.
    pub fn from_json(text: &str, world: &World) -> Result<EpisodeSet, EpisodeError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: EpisodeFile =
            serde_path_to_error::deserialize(de).map_err(|e| EpisodeError::Parse {
                path: e.path().to_string(),
                message: e.inner().to_string(),
            })?;
        EpisodeSet::new(file, world)
    }

    /// Reads an episode file and checks it against its world.
    pub fn from_path(path: &std::path::Path, world: &World) -> Result<EpisodeSet, EpisodeError> {
        let text = std::fs::read_to_string(path).map_err(|source| EpisodeError::Io {
            path: path.display().to_string(),
            source,
        })?;
        EpisodeSet::from_json(&text, world)
    }

    /// Checks a file against its world: format, version, scene version, and every episode's
    /// objects, starts and constraints.
    pub fn new(file: EpisodeFile, world: &World) -> Result<EpisodeSet, EpisodeError> {
        let field = |path: String, problem: String| EpisodeError::Field { path, problem };
        if file.format != EPISODES_FORMAT {
            return Err(field(
                "format".into(),
                format!("must be \"{EPISODES_FORMAT}\", found \"{}\"", file.format),
            ));
        }
        if file.version != EPISODES_VERSION {
            return Err(EpisodeError::UnsupportedVersion {
                found: file.version,
                supported: EPISODES_VERSION,
            });
        }
        let scene = world.scene();
        if file.scene != scene.name() || file.scene_hash != scene.content_hash() {
            return Err(EpisodeError::SceneVersion {
                scene: file.scene.clone(),
                file_hash: file.scene_hash.clone(),
                scene_hash: format!("{} ({})", scene.content_hash(), scene.name()),
            });
        }
        let mut resolved = Vec::with_capacity(file.episodes.len());
        let mut ids = std::collections::HashSet::new();
        for (i, episode) in file.episodes.iter().enumerate() {
            let path = format!("episodes[{i}]");
            if !ids.insert(episode.id) {
                return Err(field(
                    format!("{path}.id"),
                    format!("{} is used twice", episode.id),
                ));
            }
            let r = resolve(episode, world)
                .map_err(|(p, problem)| field(format!("{path}.{p}"), problem))?;
            check_constraints(&r, world, &file.dataset)
                .map_err(|(p, problem)| field(format!("{path}.{p}"), problem))?;
            resolved.push(r);
        }
        Ok(EpisodeSet { file, resolved })
    }

    /// The file.
    pub fn file(&self) -> &EpisodeFile {
        &self.file
    }

    /// Every episode, resolved, in file order.
    pub fn episodes(&self) -> &[ResolvedEpisode] {
        &self.resolved
    }

    /// The episodes of one split, in file order.
    pub fn split(&self, split: Split) -> Vec<&ResolvedEpisode> {
        self.resolved.iter().filter(|e| e.split == split).collect()
    }

    /// Pretty JSON.
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(&self.file).unwrap_or_default() + "\n"
    }
}

fn resolve(episode: &Episode, world: &World) -> Result<ResolvedEpisode, (String, String)> {
    let scene = world.scene().file();
    if episode.targets.is_empty() {
        return Err(("targets".into(), "must list at least one target".into()));
    }
    if episode.targets.len() != scene.targets.len() {
        return Err((
            "targets".into(),
            format!(
                "lists {} targets, the scene's task has {} ({})",
                episode.targets.len(),
                scene.targets.len(),
                scene
                    .targets
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let mut targets = Vec::new();
    for (j, t) in episode.targets.iter().enumerate() {
        let object = scene.objects.get(t.object).ok_or_else(|| {
            (
                format!("targets[{j}].object"),
                format!(
                    "is {}, the scene has {} objects",
                    t.object,
                    scene.objects.len()
                ),
            )
        })?;
        if object.category != t.category {
            return Err((
                format!("targets[{j}].category"),
                format!(
                    "object {} is a {}, not a {}",
                    t.object, object.category, t.category
                ),
            ));
        }
        let index = world
            .target_objects()
            .iter()
            .position(|o| o.object == t.object)
            .ok_or_else(|| {
                (
                    format!("targets[{j}].category"),
                    "is not a sounding category".into(),
                )
            })?;
        if t.category != scene.targets[j] {
            return Err((
                format!("targets[{j}].category"),
                format!(
                    "is {}, the scene's target {j} is {}",
                    t.category, scene.targets[j]
                ),
            ));
        }
        targets.push(index);
    }
    let mut starts = Vec::new();
    for (j, s) in episode.starts.iter().enumerate() {
        let node = world
            .grid()
            .node_at(s.position_m)
            .filter(|&n| {
                let p = world.grid().position_m(n);
                (p[0] - s.position_m[0]).abs() < 1e-3 && (p[1] - s.position_m[1]).abs() < 1e-3
            })
            .ok_or_else(|| {
                (
                    format!("starts[{j}].position_m"),
                    format!("{:?} is not a navigable grid point", s.position_m),
                )
            })?;
        if s.heading_deg % 90 != 0 || s.heading_deg >= 360 {
            return Err((
                format!("starts[{j}].heading_deg"),
                format!("is {}, must be 0, 90, 180 or 270", s.heading_deg),
            ));
        }
        starts.push((node, (s.heading_deg / 90) as u8));
    }
    if starts.is_empty() {
        return Err(("starts".into(), "must list at least one start".into()));
    }
    Ok(ResolvedEpisode {
        id: episode.id,
        split: episode.split,
        seed: episode.seed,
        targets,
        starts,
    })
}

/// The scene objects (sorted, distinct) that sound in any of `episodes`: the acoustic sources
/// an env over them needs.
pub fn sounding_objects<'a>(
    episodes: impl IntoIterator<Item = &'a ResolvedEpisode>,
    world: &World,
) -> Vec<usize> {
    let mut objects: Vec<usize> = episodes
        .into_iter()
        .flat_map(|e| e.targets.iter().map(|&t| world.target_objects()[t].object))
        .collect();
    objects.sort_unstable();
    objects.dedup();
    objects
}

/// Checks an episode against a dataset spec; `Err((field, problem))`.
pub fn check_constraints(
    episode: &ResolvedEpisode,
    world: &World,
    spec: &DatasetSpec,
) -> Result<(), (String, String)> {
    let grid = world.grid();
    let objects = world.target_objects();
    let hops = |d: u16| (d != UNREACHABLE).then_some(d as f32);
    if let Some(range) = spec.target_distance {
        for (a, &ta) in episode.targets.iter().enumerate() {
            for &tb in &episode.targets[a + 1..] {
                let d = world.target_distance_m(ta, tb);
                if !d.is_some_and(|d| range.contains(d)) {
                    return Err((
                        format!("targets[{a}]"),
                        format!("target distance {d:?} m is outside {range}"),
                    ));
                }
            }
        }
    }
    for (i, &(node, _)) in episode.starts.iter().enumerate() {
        for &t in &episode.targets {
            let d = hops(objects[t].distance[node as usize]);
            if !d.is_some_and(|d| spec.start_goal_distance.contains(d)) {
                return Err((
                    format!("starts[{i}]"),
                    format!(
                        "start–goal distance {d:?} m to the {} is outside {}",
                        objects[t].category, spec.start_goal_distance
                    ),
                ));
            }
        }
        for (j, &(other, _)) in episode.starts.iter().enumerate().skip(i + 1) {
            let d = grid.distance(node, other).map(f32::from);
            if !d.is_some_and(|d| spec.agent_distance.contains(d)) {
                return Err((
                    format!("starts[{j}]"),
                    format!(
                        "agent distance {d:?} m to starts[{i}] is outside {}",
                        spec.agent_distance
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Generates a scene's episodes: `spec.train_episodes + spec.val_episodes` distinct episodes
/// with `agents` starts each, deterministic in `seed`, shuffled, then split train/val.
pub fn generate(
    world: &World,
    spec: &DatasetSpec,
    agents: usize,
    seed: u64,
) -> Result<EpisodeSet, EpisodeError> {
    let scene = world.scene();
    let categories = &scene.file().targets;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let per_category: Vec<Vec<usize>> = categories
        .iter()
        .map(|&c| {
            world
                .target_objects()
                .iter()
                .enumerate()
                .filter(|(_, o)| {
                    o.category == c && o.goal_nodes.iter().any(|&n| world.grid().component(n) == 0)
                })
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let wanted = (spec.train_episodes + spec.val_episodes) as usize;
    let mut seen = std::collections::HashSet::new();
    let mut episodes: Vec<ResolvedEpisode> = Vec::with_capacity(wanted);
    let max_tries = wanted * 400;
    for _ in 0..max_tries {
        if episodes.len() == wanted {
            break;
        }
        let Some(candidate) = sample_episode(world, spec, &per_category, agents, &mut rng) else {
            continue;
        };
        let key = (candidate.targets.clone(), candidate.starts.clone());
        if seen.insert(key) {
            episodes.push(candidate);
        }
    }
    if episodes.len() < wanted {
        return Err(EpisodeError::Infeasible {
            scene: scene.name().to_string(),
            wanted,
            found: episodes.len(),
        });
    }
    // Shuffle, then the first `train` are training episodes.
    for i in (1..episodes.len()).rev() {
        let j = rng.random_range(0..=i);
        episodes.swap(i, j);
    }
    let stored: Vec<Episode> = episodes
        .iter_mut()
        .enumerate()
        .map(|(i, e)| {
            e.id = i as u32;
            e.split = if i < spec.train_episodes as usize {
                Split::Train
            } else {
                Split::Val
            };
            e.seed = rng.random();
            Episode {
                id: e.id,
                split: e.split,
                seed: e.seed,
                targets: e
                    .targets
                    .iter()
                    .map(|&t| {
                        let o = &world.target_objects()[t];
                        EpisodeTarget {
                            category: o.category,
                            object: o.object,
                        }
                    })
                    .collect(),
                starts: e
                    .starts
                    .iter()
                    .map(|&(node, h)| Start {
                        position_m: world.grid().position_m(node),
                        heading_deg: h as u16 * 90,
                    })
                    .collect(),
            }
        })
        .collect();
    let file = EpisodeFile {
        format: EPISODES_FORMAT.to_string(),
        version: EPISODES_VERSION,
        scene: scene.name().to_string(),
        scene_hash: scene.content_hash().to_string(),
        seed,
        dataset: *spec,
        episodes: stored,
    };
    EpisodeSet::new(file, world)
}

fn sample_episode(
    world: &World,
    spec: &DatasetSpec,
    per_category: &[Vec<usize>],
    agents: usize,
    rng: &mut ChaCha8Rng,
) -> Option<ResolvedEpisode> {
    // Targets one category at a time, each among the objects within the target–target range
    // of those already chosen (so clustered constraints such as Maze's 3–10 m stay feasible).
    let mut targets: Vec<usize> = Vec::with_capacity(per_category.len());
    for options in per_category {
        let fitting: Vec<usize> = options
            .iter()
            .copied()
            .filter(|&o| {
                targets.iter().all(|&t| match spec.target_distance {
                    Some(range) => world
                        .target_distance_m(t, o)
                        .is_some_and(|d| range.contains(d)),
                    None => true,
                })
            })
            .collect();
        targets.push(*fitting.choose(rng)?);
    }
    let objects = world.target_objects();
    let grid = world.grid();
    // Start candidates: every node in the largest component within the start–goal range of
    // every target.
    let candidates: Vec<u32> = (0..grid.len() as u32)
        .filter(|&n| grid.component(n) == 0)
        .filter(|&n| {
            targets.iter().all(|&t| {
                let d = objects[t].distance[n as usize];
                d != UNREACHABLE && spec.start_goal_distance.contains(d as f32)
            })
        })
        .collect();
    let mut starts: Vec<(u32, u8)> = Vec::with_capacity(agents);
    for _ in 0..agents {
        let options: Vec<u32> = candidates
            .iter()
            .copied()
            .filter(|&n| {
                starts.iter().all(|&(s, _)| {
                    grid.distance(n, s)
                        .is_some_and(|d| spec.agent_distance.contains(d as f32))
                })
            })
            .collect();
        let node = *options.choose(rng)?;
        starts.push((node, rng.random_range(0..4u8)));
    }
    let episode = ResolvedEpisode {
        id: 0,
        split: Split::Train,
        seed: 0,
        targets,
        starts,
    };
    check_constraints(&episode, world, spec).ok()?;
    Some(episode)
}
