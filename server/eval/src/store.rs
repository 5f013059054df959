//! The SQLite store of results (feature `store`).
//!
//! One file (default [`default_path`]) holds every submission and evaluation:
//!
//! ```text
//! methods      (id, name UNIQUE)
//! runs         (id, method → methods, seed, checkpoint, checkpoint_hash, config JSON, source, created,
//!               budget_env_steps, budget_updates, budget_optimizer_steps, model_params)
//! curves       (run → runs, step, succ, ret)                       PRIMARY KEY (run, step)
//! evaluations  (id, run → runs, scene, scene_hash, episode_set, protocol_version, policy_mode,
//!               agent_sensors JSON, created)
//!               UNIQUE (run, scene, episode_set, policy_mode, agent_sensors, protocol_version)
//! episodes     (evaluation → evaluations, idx, episode_id, succ, detect, dist, steps, timeout,
//!               spl, soft_spl, early_stop)                          PRIMARY KEY (evaluation, idx)
//! aggregates   (evaluation → evaluations, metric, mean)             PRIMARY KEY (evaluation, metric)
//! ```
//!
//! **Identity.** A run is identified by its method, seed, checkpoint hash and training budget
//! (a missing seed, hash or budget is a value of its own; the three budget columns are all set
//! or all NULL): submitting the same run again updates its checkpoint path, config and source
//! (and its curve when the new submission has one, its model size when it gives one). An
//! evaluation is identified by its run, scene, episode set, policy mode, team (the agents'
//! sensors, `agent_sensors`) and protocol version: evaluating the same run again under all of
//! those replaces the earlier evaluation, and [`Store::insert`] says so ([`Inserted::replaced`]);
//! another team or protocol version is another evaluation beside it. Seeds, budgets and model
//! sizes are stored as the bits of a signed 64-bit integer (SQLite's integer), so every `u64`
//! round-trips.
//!
//! The file is marked with SQLite's `application_id` and versioned with `user_version`; opening
//! runs the migrations the file has not had, each once, in one transaction. A file that is not
//! SQLite, an SQLite database of something else, or a store from a newer crona is refused with
//! an error naming the file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crona_sim::task::{EpisodeMetrics, METRIC_NAMES};
use rusqlite::{Connection, OptionalExtension, Transaction, params};

use crate::record::{CurvePoint, EpisodeRecord, EvalRecord, PolicyMode, Submission, TrainBudget};

/// `PRAGMA application_id` of a crona store ("CRNA").
pub const APPLICATION_ID: i32 = 0x4352_4e41;

/// The schema migrations, in order: migration `i` takes `user_version` from `i` to `i + 1`.
const MIGRATIONS: &[&str] = &[
    // 1: the first schema.
    "
    CREATE TABLE methods (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL UNIQUE
    );
    CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        method INTEGER NOT NULL REFERENCES methods(id) ON DELETE CASCADE,
        seed INTEGER,
        checkpoint TEXT,
        checkpoint_hash TEXT,
        config TEXT,
        source TEXT NOT NULL,
        created TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
    );
    CREATE INDEX runs_by_method ON runs(method, seed);
    CREATE TABLE curves (
        run INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        step INTEGER NOT NULL,
        succ REAL NOT NULL,
        ret REAL NOT NULL,
        PRIMARY KEY (run, step)
    );
    CREATE TABLE evaluations (
        id INTEGER PRIMARY KEY,
        run INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        scene TEXT NOT NULL,
        scene_hash TEXT NOT NULL,
        episode_set TEXT NOT NULL,
        protocol_version INTEGER NOT NULL,
        policy_mode TEXT NOT NULL CHECK (policy_mode IN ('deterministic', 'sampled')),
        agent_sensors TEXT NOT NULL,
        created TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
        UNIQUE (run, scene, episode_set, policy_mode)
    );
    CREATE INDEX evaluations_by_scene ON evaluations(scene, policy_mode);
    CREATE TABLE episodes (
        evaluation INTEGER NOT NULL REFERENCES evaluations(id) ON DELETE CASCADE,
        idx INTEGER NOT NULL,
        episode_id INTEGER NOT NULL,
        succ REAL NOT NULL,
        detect REAL NOT NULL,
        dist REAL NOT NULL,
        steps REAL NOT NULL,
        timeout REAL NOT NULL,
        spl REAL NOT NULL,
        soft_spl REAL NOT NULL,
        early_stop REAL NOT NULL,
        PRIMARY KEY (evaluation, idx)
    ) WITHOUT ROWID;
    CREATE TABLE aggregates (
        evaluation INTEGER NOT NULL REFERENCES evaluations(id) ON DELETE CASCADE,
        metric TEXT NOT NULL,
        mean REAL NOT NULL,
        PRIMARY KEY (evaluation, metric)
    ) WITHOUT ROWID;
    ",
    // 2: the team and the protocol version are part of an evaluation's identity (an evaluation
    // of another team or under another protocol no longer replaces one); runs record their
    // training budget and model size. SQLite cannot change a UNIQUE constraint in place, so
    // `evaluations` is rebuilt with the same ids (foreign keys are off while migrating, so the
    // episodes and aggregates that point at those ids stay).
    "
    ALTER TABLE runs ADD COLUMN budget_env_steps INTEGER;
    ALTER TABLE runs ADD COLUMN budget_updates INTEGER;
    ALTER TABLE runs ADD COLUMN budget_optimizer_steps INTEGER;
    ALTER TABLE runs ADD COLUMN model_params INTEGER;
    CREATE TABLE evaluations_v2 (
        id INTEGER PRIMARY KEY,
        run INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        scene TEXT NOT NULL,
        scene_hash TEXT NOT NULL,
        episode_set TEXT NOT NULL,
        protocol_version INTEGER NOT NULL,
        policy_mode TEXT NOT NULL CHECK (policy_mode IN ('deterministic', 'sampled')),
        agent_sensors TEXT NOT NULL,
        created TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
        UNIQUE (run, scene, episode_set, policy_mode, agent_sensors, protocol_version)
    );
    INSERT INTO evaluations_v2
        (id, run, scene, scene_hash, episode_set, protocol_version, policy_mode, agent_sensors, created)
        SELECT id, run, scene, scene_hash, episode_set, protocol_version, policy_mode, agent_sensors, created
        FROM evaluations;
    DROP TABLE evaluations;
    ALTER TABLE evaluations_v2 RENAME TO evaluations;
    CREATE INDEX evaluations_by_scene ON evaluations(scene, policy_mode);
    ",
];

/// The schema version this crona writes.
pub const SCHEMA_VERSION: u32 = MIGRATIONS.len() as u32;

/// What went wrong with a store.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{}: not a crona result store ({reason}); pass another file with --store or $CRONA_STORE", path.display())]
    NotAStore { path: PathBuf, reason: String },
    #[error("{}: result store schema version {found}, newer than this crona's ({supported}); use a newer crona", path.display())]
    TooNew {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("creating the folder of {}: {source}", path.display())]
    Folder {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Sqlite {
        path: PathBuf,
        source: rusqlite::Error,
    },
    /// A value the store cannot hold (e.g. a step count past `i64::MAX`).
    #[error("{field}: {problem}")]
    Value {
        field: &'static str,
        problem: String,
    },
    /// A row that does not read back as what crona writes.
    #[error("{}: corrupt {what}: {problem}", path.display())]
    Corrupt {
        path: PathBuf,
        what: &'static str,
        problem: String,
    },
}

/// The store's default file: `$CRONA_STORE`, else `$XDG_DATA_HOME/crona/results.sqlite`, else
/// `~/.local/share/crona/results.sqlite` (`./crona-results.sqlite` without a home).
pub fn default_path() -> PathBuf {
    default_path_from(|k| std::env::var_os(k))
}

/// [`default_path`] with the environment read through `env` (empty values count as unset).
pub fn default_path_from(env: impl Fn(&str) -> Option<std::ffi::OsString>) -> PathBuf {
    let var = |k: &str| env(k).filter(|v| !v.is_empty());
    if let Some(p) = var("CRONA_STORE") {
        return PathBuf::from(p);
    }
    if let Some(d) = var("XDG_DATA_HOME") {
        return PathBuf::from(d).join("crona").join("results.sqlite");
    }
    match var("HOME") {
        Some(h) => PathBuf::from(h).join(".local/share/crona/results.sqlite"),
        None => PathBuf::from("crona-results.sqlite"),
    }
}

/// Which evaluations to read (every field `None`: all).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EvalFilter {
    pub method: Option<String>,
    pub scene: Option<String>,
    pub policy_mode: Option<PolicyMode>,
}

/// What [`Store::insert`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct Inserted {
    /// The new evaluation's row id.
    pub id: i64,
    /// The earlier evaluation it replaced (same run, scene, episode set, policy mode, team and
    /// protocol version), if any: callers tell the user.
    pub replaced: Option<Replaced>,
}

/// An evaluation that an insert replaced (deleted with its episodes).
#[derive(Clone, Debug, PartialEq)]
pub struct Replaced {
    /// Its row id (no longer in the store).
    pub id: i64,
    /// When it was stored (UTC, RFC 3339).
    pub created: String,
    pub method: String,
    pub seed: Option<u64>,
    pub scene: String,
    /// Per agent, its sensors joined by '+' (the same as the new evaluation's).
    pub agent_sensors: Vec<String>,
    pub policy_mode: PolicyMode,
    pub protocol_version: u32,
    /// Its episodes.
    pub episodes: usize,
    /// Its mean success (0..1).
    pub succ: f64,
}

impl std::fmt::Display for Replaced {
    /// `replaced evaluation 3 of crona seed 0 on studio (team vla, deterministic, protocol v2),
    /// stored 2025-01-02T03:04:05.678Z: 50 episodes, succ 40.0 %`
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "replaced evaluation {} of {} seed {} on {} (team {}, {}, protocol v{}), stored {}: {} episodes, succ {:.1} %",
            self.id,
            self.method,
            self.seed.map_or_else(|| "-".to_string(), |s| s.to_string()),
            self.scene,
            crate::leaderboard::team_name(&self.agent_sensors),
            self.policy_mode,
            self.protocol_version,
            self.created,
            self.episodes,
            100.0 * self.succ
        )
    }
}

/// One stored evaluation, as it was submitted.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredEvaluation {
    /// The evaluation's row id.
    pub id: i64,
    /// The run's row id (for [`Store::curves`]).
    pub run: i64,
    /// When the evaluation was stored (UTC, RFC 3339).
    pub created: String,
    /// The run's submission, with its curve.
    pub submission: Submission,
    pub record: EvalRecord,
}

/// An open result store.
pub struct Store {
    conn: Connection,
    path: PathBuf,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store").field("path", &self.path).finish()
    }
}

impl Store {
    /// Opens (creating it and its folder if needed) the store at `path` and brings its schema
    /// up to date.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| StoreError::Folder {
                path: path.to_path_buf(),
                source,
            })?;
        }
        let sql = |source| sql_error(path, source);
        let conn = Connection::open(path).map_err(sql)?;
        conn.busy_timeout(Duration::from_secs(10)).map_err(sql)?;
        let mut store = Store {
            conn,
            path: path.to_path_buf(),
        };
        store.migrate()?;
        store
            .conn
            .execute_batch("PRAGMA foreign_keys = ON;")
            .map_err(sql)?;
        Ok(store)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's schema version (after [`Store::open`]: [`SCHEMA_VERSION`]).
    pub fn schema_version(&self) -> Result<u32, StoreError> {
        self.pragma_u32("user_version")
    }

    fn pragma_u32(&self, name: &str) -> Result<u32, StoreError> {
        let v: i64 = self
            .conn
            .query_row(&format!("PRAGMA {name}"), [], |r| r.get(0))
            .map_err(|e| sql_error(&self.path, e))?;
        Ok(v as u32)
    }

    fn migrate(&mut self) -> Result<(), StoreError> {
        let path = self.path.clone();
        let not_a_store = |reason: &str| StoreError::NotAStore {
            path: path.clone(),
            reason: reason.to_string(),
        };
        let app: i64 = self
            .conn
            .query_row("PRAGMA application_id", [], |r| r.get(0))
            .map_err(|e| sql_error(&path, e))?;
        let version = self.pragma_u32("user_version")?;
        let tables: i64 = self
            .conn
            .query_row("SELECT count(*) FROM sqlite_schema", [], |r| r.get(0))
            .map_err(|e| sql_error(&path, e))?;
        if app == 0 && (version != 0 || tables != 0) {
            return Err(not_a_store("an SQLite database without crona's mark"));
        }
        if app != 0 && app != i64::from(APPLICATION_ID) {
            return Err(not_a_store(&format!(
                "an SQLite database of another application (application_id {app:#x})"
            )));
        }
        if version > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path,
                found: version,
                supported: SCHEMA_VERSION,
            });
        }
        if version == SCHEMA_VERSION {
            return Ok(());
        }
        // Off while migrating (a no-op inside a transaction, so here): migration 2 rebuilds a
        // table that others point at. `open` turns them on after.
        self.conn
            .execute_batch("PRAGMA foreign_keys = OFF;")
            .map_err(|e| sql_error(&path, e))?;
        if version == 0 {
            // WAL lets `crona leaderboard serve` read while evaluations are written.
            let _mode: String = self
                .conn
                .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
                .map_err(|e| sql_error(&path, e))?;
        }
        let tx = self.conn.transaction().map_err(|e| sql_error(&path, e))?;
        for (i, m) in MIGRATIONS.iter().enumerate().skip(version as usize) {
            tx.execute_batch(m).map_err(|e| sql_error(&path, e))?;
            tx.execute_batch(&format!(
                "PRAGMA user_version = {}; PRAGMA application_id = {APPLICATION_ID};",
                i + 1
            ))
            .map_err(|e| sql_error(&path, e))?;
        }
        // Every reference must still resolve (migration 2 kept the ids).
        let dangling: i64 = tx
            .query_row("SELECT count(*) FROM pragma_foreign_key_check", [], |r| {
                r.get(0)
            })
            .map_err(|e| sql_error(&path, e))?;
        if dangling != 0 {
            return Err(StoreError::Corrupt {
                path,
                what: "foreign keys",
                problem: format!("{dangling} row(s) point at missing rows after migrating"),
            });
        }
        tx.commit().map_err(|e| sql_error(&path, e))
    }

    /// Stores one evaluation of a submission (in one transaction). The same run evaluated again
    /// on the same scene, episode set, policy mode and team under the same protocol version
    /// replaces the earlier evaluation: the result says which ([`Inserted::replaced`]), so the
    /// caller can tell the user.
    pub fn insert(
        &mut self,
        submission: &Submission,
        record: &EvalRecord,
    ) -> Result<Inserted, StoreError> {
        let path = self.path.clone();
        let sql = |e| sql_error(&path, e);
        let key = RunKey::of(submission)?;
        let tx = self.conn.transaction().map_err(sql)?;
        let run = upsert_run(&tx, submission, &key).map_err(sql)?;
        if !submission.curve.is_empty() {
            tx.execute("DELETE FROM curves WHERE run = ?1", [run])
                .map_err(sql)?;
            let mut ins = tx
                .prepare(
                    "INSERT OR REPLACE INTO curves (run, step, succ, ret) VALUES (?1, ?2, ?3, ?4)",
                )
                .map_err(sql)?;
            for p in &submission.curve {
                let step = i64::try_from(p.step).map_err(|_| StoreError::Value {
                    field: "curve.step",
                    problem: format!("{} is past the store's limit {}", p.step, i64::MAX),
                })?;
                ins.execute(params![run, step, p.succ, p.ret])
                    .map_err(sql)?;
            }
        }
        let sensors =
            serde_json::to_string(&record.agent_sensors).map_err(|e| StoreError::Value {
                field: "agent_sensors",
                problem: e.to_string(),
            })?;
        let earlier: Option<(i64, String, i64, Option<f64>)> = tx
            .query_row(
                "SELECT e.id, e.created,
                        (SELECT count(*) FROM episodes p WHERE p.evaluation = e.id),
                        (SELECT mean FROM aggregates a WHERE a.evaluation = e.id AND a.metric = 'succ')
                 FROM evaluations e
                 WHERE e.run = ?1 AND e.scene = ?2 AND e.episode_set = ?3 AND e.policy_mode = ?4
                   AND e.agent_sensors = ?5 AND e.protocol_version = ?6",
                params![
                    run,
                    record.scene,
                    record.episode_set,
                    record.policy_mode.name(),
                    sensors,
                    record.protocol_version
                ],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
            )
            .optional()
            .map_err(sql)?;
        let replaced = match earlier {
            Some((id, created, episodes, succ)) => {
                tx.execute("DELETE FROM evaluations WHERE id = ?1", [id])
                    .map_err(sql)?;
                Some(Replaced {
                    id,
                    created,
                    method: submission.method.clone(),
                    seed: submission.seed,
                    scene: record.scene.clone(),
                    agent_sensors: record.agent_sensors.clone(),
                    policy_mode: record.policy_mode,
                    protocol_version: record.protocol_version,
                    episodes: episodes as usize,
                    succ: succ.unwrap_or(f64::NAN),
                })
            }
            None => None,
        };
        tx.execute(
            "INSERT INTO evaluations (run, scene, scene_hash, episode_set, protocol_version, policy_mode, agent_sensors)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
            params![
                run,
                record.scene,
                record.scene_hash,
                record.episode_set,
                record.protocol_version,
                record.policy_mode.name(),
                sensors
            ],
        )
        .map_err(sql)?;
        let eval = tx.last_insert_rowid();
        {
            let mut ins = tx
                .prepare(
                    "INSERT INTO episodes (evaluation, idx, episode_id, succ, detect, dist, steps, timeout, spl, soft_spl, early_stop)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)",
                )
                .map_err(sql)?;
            for (i, e) in record.episodes.iter().enumerate() {
                let m = e.metrics;
                ins.execute(params![
                    eval,
                    i as i64,
                    e.episode_id,
                    m.succ,
                    m.detect,
                    m.dist,
                    m.steps,
                    m.timeout,
                    m.spl,
                    m.soft_spl,
                    m.early_stop
                ])
                .map_err(sql)?;
            }
            let mut agg = tx
                .prepare("INSERT INTO aggregates (evaluation, metric, mean) VALUES (?1, ?2, ?3)")
                .map_err(sql)?;
            for (name, mean) in METRIC_NAMES.iter().zip(record.means()) {
                agg.execute(params![eval, name, mean]).map_err(sql)?;
            }
        }
        tx.commit().map_err(sql)?;
        Ok(Inserted { id: eval, replaced })
    }

    /// The stored evaluations that pass `filter`, oldest first, each with its submission and
    /// every episode.
    pub fn evaluations(&self, filter: &EvalFilter) -> Result<Vec<StoredEvaluation>, StoreError> {
        let sql = |e| sql_error(&self.path, e);
        let mut stmt = self
            .conn
            .prepare(
                "SELECT e.id, e.run, e.created, e.scene, e.scene_hash, e.episode_set, e.protocol_version,
                        e.policy_mode, e.agent_sensors,
                        m.name, r.seed, r.checkpoint, r.checkpoint_hash, r.config, r.source,
                        r.budget_env_steps, r.budget_updates, r.budget_optimizer_steps, r.model_params
                 FROM evaluations e JOIN runs r ON r.id = e.run JOIN methods m ON m.id = r.method
                 WHERE (?1 IS NULL OR m.name = ?1) AND (?2 IS NULL OR e.scene = ?2)
                   AND (?3 IS NULL OR e.policy_mode = ?3)
                 ORDER BY e.created, e.id",
            )
            .map_err(sql)?;
        struct Row {
            id: i64,
            run: i64,
            created: String,
            scene: String,
            scene_hash: String,
            episode_set: String,
            protocol_version: u32,
            policy_mode: String,
            agent_sensors: String,
            method: String,
            seed: Option<i64>,
            checkpoint: Option<String>,
            checkpoint_hash: Option<String>,
            config: Option<String>,
            source: String,
            budget: [Option<i64>; 3],
            model_params: Option<i64>,
        }
        let rows = stmt
            .query_map(
                params![
                    filter.method,
                    filter.scene,
                    filter.policy_mode.map(PolicyMode::name)
                ],
                |r| {
                    Ok(Row {
                        id: r.get(0)?,
                        run: r.get(1)?,
                        created: r.get(2)?,
                        scene: r.get(3)?,
                        scene_hash: r.get(4)?,
                        episode_set: r.get(5)?,
                        protocol_version: r.get(6)?,
                        policy_mode: r.get(7)?,
                        agent_sensors: r.get(8)?,
                        method: r.get(9)?,
                        seed: r.get(10)?,
                        checkpoint: r.get(11)?,
                        checkpoint_hash: r.get(12)?,
                        config: r.get(13)?,
                        source: r.get(14)?,
                        budget: [r.get(15)?, r.get(16)?, r.get(17)?],
                        model_params: r.get(18)?,
                    })
                },
            )
            .map_err(sql)?
            .collect::<Result<Vec<Row>, _>>()
            .map_err(sql)?;
        let mut curves: HashMap<i64, Vec<CurvePoint>> = HashMap::new();
        let mut out = Vec::with_capacity(rows.len());
        for row in rows {
            let corrupt = |what, problem: String| StoreError::Corrupt {
                path: self.path.clone(),
                what,
                problem,
            };
            let policy_mode: PolicyMode = row
                .policy_mode
                .parse()
                .map_err(|e: String| corrupt("evaluations.policy_mode", e))?;
            let agent_sensors: Vec<String> = serde_json::from_str(&row.agent_sensors)
                .map_err(|e| corrupt("evaluations.agent_sensors", e.to_string()))?;
            let config = row
                .config
                .as_deref()
                .map(serde_json::from_str)
                .transpose()
                .map_err(|e| corrupt("runs.config", e.to_string()))?;
            let budget = match row.budget {
                [Some(env_steps), Some(updates), Some(optimizer_steps)] => Some(TrainBudget {
                    env_steps: env_steps as u64,
                    updates: updates as u64,
                    optimizer_steps: optimizer_steps as u64,
                }),
                [None, None, None] => None,
                b => {
                    return Err(corrupt(
                        "runs.budget_*",
                        format!("a budget is all set or all NULL, not {b:?}"),
                    ));
                }
            };
            let curve = match curves.get(&row.run) {
                Some(c) => c.clone(),
                None => {
                    let c = self.curves(row.run)?;
                    curves.insert(row.run, c.clone());
                    c
                }
            };
            out.push(StoredEvaluation {
                id: row.id,
                run: row.run,
                created: row.created,
                submission: Submission {
                    method: row.method,
                    seed: row.seed.map(|s| s as u64),
                    checkpoint: row.checkpoint,
                    checkpoint_hash: row.checkpoint_hash,
                    config,
                    source: row.source,
                    curve,
                    budget,
                    model_params: row.model_params.map(|p| p as u64),
                },
                record: EvalRecord {
                    protocol_version: row.protocol_version,
                    scene: row.scene,
                    scene_hash: row.scene_hash,
                    episode_set: row.episode_set,
                    agent_sensors,
                    policy_mode,
                    episodes: self.episodes(row.id)?,
                },
            });
        }
        Ok(out)
    }

    fn episodes(&self, evaluation: i64) -> Result<Vec<EpisodeRecord>, StoreError> {
        let sql = |e| sql_error(&self.path, e);
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT episode_id, succ, detect, dist, steps, timeout, spl, soft_spl, early_stop
                 FROM episodes WHERE evaluation = ?1 ORDER BY idx",
            )
            .map_err(sql)?;
        stmt.query_map([evaluation], |r| {
            Ok(EpisodeRecord {
                episode_id: r.get(0)?,
                metrics: EpisodeMetrics {
                    succ: r.get::<_, f64>(1)? as f32,
                    detect: r.get::<_, f64>(2)? as f32,
                    dist: r.get::<_, f64>(3)? as f32,
                    steps: r.get::<_, f64>(4)? as f32,
                    timeout: r.get::<_, f64>(5)? as f32,
                    spl: r.get::<_, f64>(6)? as f32,
                    soft_spl: r.get::<_, f64>(7)? as f32,
                    early_stop: r.get::<_, f64>(8)? as f32,
                },
            })
        })
        .map_err(sql)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(sql)
    }

    /// The training curve of run `run` (by step; empty when it has none).
    pub fn curves(&self, run: i64) -> Result<Vec<CurvePoint>, StoreError> {
        let sql = |e| sql_error(&self.path, e);
        let mut stmt = self
            .conn
            .prepare_cached("SELECT step, succ, ret FROM curves WHERE run = ?1 ORDER BY step")
            .map_err(sql)?;
        stmt.query_map([run], |r| {
            Ok(CurvePoint {
                step: r.get::<_, i64>(0)? as u64,
                succ: r.get(1)?,
                ret: r.get(2)?,
            })
        })
        .map_err(sql)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(sql)
    }

    /// The stored means of an evaluation's metrics (metric name → mean), as written with it.
    pub fn aggregates(&self, evaluation: i64) -> Result<Vec<(String, f64)>, StoreError> {
        let sql = |e| sql_error(&self.path, e);
        let mut stmt = self
            .conn
            .prepare_cached("SELECT metric, mean FROM aggregates WHERE evaluation = ?1")
            .map_err(sql)?;
        let mut out = stmt
            .query_map([evaluation], |r| Ok((r.get(0)?, r.get(1)?)))
            .map_err(sql)?
            .collect::<Result<Vec<(String, f64)>, _>>()
            .map_err(sql)?;
        out.sort_by_key(|(m, _)| METRIC_NAMES.iter().position(|n| n == m));
        Ok(out)
    }
}

/// What identifies a run beside its method, as the store holds it.
struct RunKey {
    seed: Option<i64>,
    budget: [Option<i64>; 3],
    model_params: Option<i64>,
}

impl RunKey {
    fn of(s: &Submission) -> Result<RunKey, StoreError> {
        let int = |field: &'static str, v: u64| {
            i64::try_from(v).map_err(|_| StoreError::Value {
                field,
                problem: format!("{v} is past the store's limit {}", i64::MAX),
            })
        };
        let budget = match s.budget {
            Some(b) => [
                Some(int("budget.env_steps", b.env_steps)?),
                Some(int("budget.updates", b.updates)?),
                Some(int("budget.optimizer_steps", b.optimizer_steps)?),
            ],
            None => [None; 3],
        };
        Ok(RunKey {
            // Seeds are any u64: their bits, as SQLite's signed integer.
            seed: s.seed.map(|v| v as i64),
            budget,
            model_params: s.model_params.map(|p| int("model_params", p)).transpose()?,
        })
    }
}

/// The run of `submission` (inserted, or updated when it exists).
fn upsert_run(tx: &Transaction<'_>, s: &Submission, key: &RunKey) -> rusqlite::Result<i64> {
    tx.execute(
        "INSERT INTO methods (name) VALUES (?1) ON CONFLICT (name) DO NOTHING",
        [&s.method],
    )?;
    let method: i64 = tx.query_row("SELECT id FROM methods WHERE name = ?1", [&s.method], |r| {
        r.get(0)
    })?;
    let config = s.config.as_ref().map(|c| c.to_string());
    let [env_steps, updates, optimizer_steps] = key.budget;
    let existing: Option<i64> = tx
        .query_row(
            "SELECT id FROM runs WHERE method = ?1 AND seed IS ?2 AND checkpoint_hash IS ?3
               AND budget_env_steps IS ?4 AND budget_updates IS ?5 AND budget_optimizer_steps IS ?6",
            params![
                method,
                key.seed,
                s.checkpoint_hash,
                env_steps,
                updates,
                optimizer_steps
            ],
            |r| r.get(0),
        )
        .optional()?;
    match existing {
        Some(id) => {
            tx.execute(
                "UPDATE runs SET checkpoint = ?2, config = ?3, source = ?4,
                        model_params = coalesce(?5, model_params) WHERE id = ?1",
                params![id, s.checkpoint, config, s.source, key.model_params],
            )?;
            Ok(id)
        }
        None => {
            tx.execute(
                "INSERT INTO runs (method, seed, checkpoint, checkpoint_hash, config, source,
                                   budget_env_steps, budget_updates, budget_optimizer_steps, model_params)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                params![
                    method,
                    key.seed,
                    s.checkpoint,
                    s.checkpoint_hash,
                    config,
                    s.source,
                    env_steps,
                    updates,
                    optimizer_steps,
                    key.model_params
                ],
            )?;
            Ok(tx.last_insert_rowid())
        }
    }
}

fn sql_error(path: &Path, source: rusqlite::Error) -> StoreError {
    if let rusqlite::Error::SqliteFailure(e, _) = &source
        && e.code == rusqlite::ErrorCode::NotADatabase
    {
        return StoreError::NotAStore {
            path: path.to_path_buf(),
            reason: "the file is not an SQLite database".into(),
        };
    }
    StoreError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_path_prefers_crona_store_then_xdg_then_home() {
        fn env<'a>(
            vars: &'a [(&'a str, &'a str)],
        ) -> impl Fn(&str) -> Option<std::ffi::OsString> + 'a {
            move |k: &str| {
                vars.iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| std::ffi::OsString::from(v))
            }
        }
        let all = [
            ("CRONA_STORE", "/x/s.sqlite"),
            ("XDG_DATA_HOME", "/xdg"),
            ("HOME", "/home/u"),
        ];
        assert_eq!(default_path_from(env(&all)), PathBuf::from("/x/s.sqlite"));
        assert_eq!(
            default_path_from(env(&all[1..])),
            PathBuf::from("/xdg/crona/results.sqlite")
        );
        assert_eq!(
            default_path_from(env(&[("CRONA_STORE", ""), ("HOME", "/home/u")])),
            PathBuf::from("/home/u/.local/share/crona/results.sqlite")
        );
        assert_eq!(
            default_path_from(env(&[])),
            PathBuf::from("crona-results.sqlite")
        );
    }
}
