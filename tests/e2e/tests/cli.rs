//! The `crona` command line end to end: outputs, pictures, audio, and clear errors.
#![allow(clippy::unwrap_used)]

use std::process::Output;

fn crona(args: &[&str]) -> Output {
    crona_e2e::crona().args(args).output().expect("run crona")
}

fn ok(args: &[&str]) -> String {
    let out = crona(args);
    assert!(
        out.status.success(),
        "crona {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn fails(args: &[&str]) -> String {
    let out = crona(args);
    assert!(!out.status.success(), "crona {args:?} should fail");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn scenes_stats_json_shows_all_five_scenes_in_range() {
    let rows: serde_json::Value =
        serde_json::from_str(&ok(&["scenes", "stats", "--json"])).unwrap();
    let rows = rows.as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["studio", "corridor", "apartment", "ranch", "maze"]);
    for r in rows {
        let off = r["nodes_off_percent"].as_f64().unwrap();
        assert!(off.abs() <= 3.0, "{}: {off:+.1} %", r["name"]);
        for t in r["targets"].as_array().unwrap() {
            assert!(
                t["reachable_objects"].as_u64().unwrap() >= 1,
                "{}",
                r["name"]
            );
        }
        for key in ["area_m2", "components", "objects_per_category", "horizon"] {
            assert!(!r[key].is_null(), "{key}");
        }
    }
}

#[test]
fn render_and_depth_write_pngs() {
    let dir = std::env::temp_dir().join(format!("crona-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let map = dir.join("ranch.png");
    ok(&[
        "scenes",
        "render",
        "ranch",
        "--episode",
        "3",
        "--out",
        map.to_str().unwrap(),
    ]);
    let depth = dir.join("depth.png");
    ok(&[
        "scenes",
        "depth",
        "studio",
        "--node",
        "5",
        "--heading",
        "90",
        "--out",
        depth.to_str().unwrap(),
    ]);
    for png in [&map, &depth] {
        let bytes = std::fs::read(png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn free_field_render_puts_a_left_source_in_the_left_ear() {
    let dir = std::env::temp_dir().join(format!("crona-audio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let left = dir.join("left.wav");
    // Heading 0 looks along +x: a source at +y is on the left.
    let said = ok(&[
        "audio",
        "render",
        "--free-field",
        "--listener",
        "0,0,0",
        "--source",
        "0,2",
        "--out",
        left.to_str().unwrap(),
    ]);
    let level = |s: &str| -> f32 {
        s.split("left/right level ")
            .nth(1)
            .unwrap()
            .split(" dB")
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(level(&said) > 3.0, "{said}");
    // Turned to face +y (90°), the same source is straight ahead: balanced.
    let ahead = ok(&[
        "audio",
        "render",
        "--free-field",
        "--listener",
        "0,0,90",
        "--source",
        "0,2",
        "--out",
        left.to_str().unwrap(),
    ]);
    assert!(level(&ahead).abs() < 2.0, "{ahead}");
    let wav = std::fs::read(&left).unwrap();
    assert_eq!(&wav[..4], b"RIFF");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_says_what_is_wrong_and_what_is_allowed() {
    assert!(
        fails(&["scenes", "render", "mansion", "--out", "/tmp/x.png"])
            .contains("unknown scene `mansion`; known: studio, corridor")
    );
    assert!(
        fails(&[
            "scenes",
            "depth",
            "studio",
            "--node",
            "999",
            "--out",
            "/tmp/x.png"
        ])
        .contains("nodes 0..20")
    );
    assert!(
        fails(&[
            "scenes",
            "depth",
            "studio",
            "--node",
            "1",
            "--heading",
            "45",
            "--out",
            "/tmp/x.png"
        ])
        .contains("0, 90, 180 or 270")
    );
    assert!(fails(&["demo", "--team", "wizards"]).contains("single, vla, ala, avla, crona"));
    assert!(
        fails(&[
            "audio",
            "render",
            "--listener",
            "1,2",
            "--source",
            "0,0",
            "--out",
            "/tmp/x.wav"
        ])
        .contains("expected 3 comma-separated")
    );
    assert!(
        fails(&[
            "audio",
            "render",
            "--listener",
            "1,2,0",
            "--source",
            "0,0",
            "--sound",
            "tuba",
            "--out",
            "/tmp/x.wav"
        ])
        .contains("tuba")
    );
    assert!(fails(&["episodes", "generate", "studio", "--agents", "9"]).contains("1..=4"));
    assert!(fails(&["bench", "env", "--envs", "0", "--steps", "5"]).contains("num_envs"));
}

#[test]
fn instructions_list_covers_a_scene_and_embed_prints_384_floats() {
    let listed = ok(&["instructions", "list", "--scene", "ranch"]);
    assert!(listed.lines().count() >= 24, "{listed}");
    assert!(listed.contains("picture") && listed.contains("table"));
    let first = listed
        .lines()
        .next()
        .unwrap()
        .split('\t')
        .nth(2)
        .unwrap()
        .to_string();
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["instructions", "embed", &first, "--json"])).unwrap();
    assert_eq!(json["text"], first);
    assert_eq!(json["embedding"].as_array().unwrap().len(), 384);
}

#[test]
fn demo_prints_the_metrics_table_and_draws_an_episode() {
    let dir = std::env::temp_dir().join(format!("crona-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("demo.png");
    let said = ok(&["demo", "--scene", "studio", "--out", out.to_str().unwrap()]);
    for metric in [
        "succ",
        "detect",
        "dist",
        "steps",
        "timeout",
        "spl",
        "soft_spl",
        "early_stop",
    ] {
        assert!(said.contains(metric), "{metric}: {said}");
    }
    let oracle = said
        .lines()
        .find(|l| l.starts_with("shortest path"))
        .unwrap();
    let succ: f32 = oracle.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert_eq!(succ, 1.0, "{oracle}");
    // A footer says what each column means, in the paper's words.
    for m in crona_sim::task::METRICS {
        assert!(said.contains(m.definition), "{} undefined: {said}", m.name);
    }
    assert!(out.exists() && dir.join("demo.trajectory.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// A store with teams, partial coverage, budgets and an older protocol version, for
/// `crona leaderboard`.
fn leaderboard_store(path: &std::path::Path) {
    use crona_eval::{EpisodeRecord, EvalRecord, PolicyMode, Store, Submission, TrainBudget};
    use crona_sim::sensors::TeamPreset;
    use crona_sim::task::EpisodeMetrics;
    let record = |scene: &str, wins: u32, team: TeamPreset, version: u32| EvalRecord {
        protocol_version: version,
        scene: scene.into(),
        scene_hash: format!("{scene}-hash"),
        episode_set: format!("{scene}-set"),
        agent_sensors: team.agents().iter().map(|s| s.to_string()).collect(),
        policy_mode: PolicyMode::Deterministic,
        episodes: (0..10)
            .map(|i| EpisodeRecord {
                episode_id: i,
                metrics: EpisodeMetrics {
                    succ: f32::from(u8::from(i < wins)),
                    steps: 100.0,
                    ..EpisodeMetrics::default()
                },
            })
            .collect(),
    };
    let run = |method: &str, budget: Option<TrainBudget>| Submission {
        method: method.into(),
        seed: Some(0),
        source: "test".into(),
        budget,
        model_params: budget.map(|_| 7_103_898),
        ..Submission::default()
    };
    let budget = TrainBudget {
        env_steps: 500_000,
        updates: 417,
        optimizer_steps: 6672,
    };
    let v = crona_eval::PROTOCOL_VERSION;
    let mut store = Store::open(path).unwrap();
    for scene in ["studio", "maze"] {
        let crona = run("crona", Some(budget));
        store
            .insert(&crona, &record(scene, 5, TeamPreset::Crona, v))
            .unwrap();
        store
            .insert(&crona, &record(scene, 4, TeamPreset::Vla, v))
            .unwrap();
    }
    store
        .insert(
            &run("solo", None),
            &record("studio", 10, TeamPreset::Single, v),
        )
        .unwrap();
    store
        .insert(
            &run("legacy", None),
            &record("studio", 7, TeamPreset::Crona, v - 1),
        )
        .unwrap();
}

#[test]
fn leaderboard_shows_teams_coverage_budgets_and_one_protocol_version() {
    let dir = std::env::temp_dir().join(format!("crona-cli-lb-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let path = dir.join("results.sqlite");
    leaderboard_store(&path);
    let store = path.to_str().unwrap();
    let v = crona_eval::PROTOCOL_VERSION;

    let table = ok(&["leaderboard", "--store", store]);
    for want in [
        "Team",
        "Scenes",
        "Budget",
        "Size MiB",
        "crona (team crona)",
        "crona (team vla)",
        " 2/2 ",
        " 1/2 ",
        "500k env steps / 417 updates",
        "27.10",
        "evaluated on fewer scenes",
        "compare them with care",
        &format!("under protocol v{}", v - 1),
        &format!("--protocol-version {}", v - 1),
    ] {
        assert!(table.contains(want), "{want:?} not in\n{table}");
    }
    assert!(!table.contains("legacy"), "{table}");
    // The row on Studio alone (all successes) ranks after the rows on both scenes.
    let rank = |label: &str| {
        table
            .lines()
            .position(|l| l.split_whitespace().nth(1) == Some(label))
            .unwrap_or_else(|| panic!("{label} not ranked in\n{table}"))
    };
    assert!(rank("crona") < rank("solo"), "{table}");

    let json: serde_json::Value =
        serde_json::from_str(&ok(&["leaderboard", "--store", store, "--json"])).unwrap();
    let entries = json["entries"].as_array().unwrap();
    let rows: Vec<(&str, &str, u64, bool)> = entries
        .iter()
        .map(|e| {
            (
                e["label"].as_str().unwrap(),
                e["team"].as_str().unwrap(),
                e["scenes_evaluated"].as_u64().unwrap(),
                e["full_coverage"].as_bool().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        rows,
        [
            ("crona (team crona)", "crona", 2, true),
            ("crona (team vla)", "vla", 2, true),
            ("solo", "single", 1, false),
        ]
    );
    assert_eq!(entries[0]["budget"]["updates"], 417);
    assert_eq!(entries[0]["model_params"], 7_103_898);
    assert!(entries[2]["budget"].is_null());
    assert_eq!(json["protocol_version"], v);

    let old = ok(&[
        "leaderboard",
        "--store",
        store,
        "--protocol-version",
        &(v - 1).to_string(),
    ]);
    assert!(
        old.contains(&format!("legacy (protocol v{})", v - 1)),
        "{old}"
    );
    assert!(old.contains("older than the current"), "{old}");
    assert!(!old.contains("solo"), "{old}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn instructions_list_into_a_closed_pipe_ends_quietly() {
    use std::io::Read;
    let mut child = crona_e2e::crona()
        .args(["instructions", "list"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 64];
    stdout.read_exact(&mut first).unwrap();
    drop(stdout); // `| head`: the reader goes away
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}

#[test]
fn pictures_are_png_only() {
    for args in [
        &["scenes", "render", "studio", "--out", "/tmp/crona-x.jpg"][..],
        &[
            "scenes",
            "depth",
            "studio",
            "--node",
            "0",
            "--out",
            "/tmp/x.jpg",
        ],
        &["demo", "--scene", "studio", "--out", "/tmp/crona-demo.jpeg"],
        &["plot", "runs/a", "--out", "/tmp/curves.svg"],
        &[
            "audio",
            "render",
            "--listener",
            "1,1,0",
            "--source",
            "2,2",
            "--out",
            "/tmp/x.wav",
            "--png",
            "/tmp/x.jpg",
        ],
    ] {
        let err = fails(args);
        assert!(err.contains("ending in .png"), "{args:?}: {err}");
    }
    assert!(
        fails(&[
            "audio",
            "render",
            "--listener",
            "1,1,0",
            "--source",
            "2,2",
            "--out",
            "/tmp/x.mp3"
        ])
        .contains("ending in .wav")
    );
}

#[test]
fn a_failing_crona_train_is_reported_once_with_its_own_exit_status() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("crona-cli-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fake = dir.join("crona-train");
    std::fs::write(
        &fake,
        "#!/bin/sh\necho \"error: no config $3\" >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = crona_e2e::crona()
        .args(["train", "--config", "nope.toml"])
        .env("CRONA_TRAIN_BIN", &fake)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert_eq!(stderr.trim(), "error: no config nope.toml", "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn serve_on_a_taken_port_says_another_server_runs_and_how_to_move() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let err = fails(&["serve", "--no-store", "--listen", &endpoint]);
    assert!(err.contains("already in use"), "{err}");
    assert!(err.contains("another crona server"), "{err}");
    assert!(
        err.contains(&format!("--listen tcp/127.0.0.1:{}", port + 1)),
        "{err}"
    );
}

#[test]
fn audio_render_off_the_floor_warns() {
    let out = crona(&[
        "audio",
        "render",
        "--scene",
        "studio",
        "--listener",
        "-40,-40,0",
        "--source",
        "1,1",
        "--out",
        "/tmp/crona-cli-off-floor.wav",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("warning: --listener -40,-40") && stderr.contains("outside the scene"),
        "{stderr}"
    );
    assert!(!stderr.contains("warning: --source"), "{stderr}");
}

#[test]
fn teams_parse_in_any_case_and_bench_env_runs_for_its_minimum_time() {
    let rows: serde_json::Value = serde_json::from_str(&ok(&[
        "bench",
        "env",
        "--scene",
        "Studio",
        "--envs",
        "1",
        "--team",
        "VLA",
        "--steps",
        "1",
        "--min-time",
        "0.2",
        "--json",
    ]))
    .unwrap();
    let row = &rows[0];
    assert!(row["seconds"].as_f64().unwrap() >= 0.2, "{row}");
    assert!(row["steps"].as_u64().unwrap() > 1, "{row}");
}

#[test]
fn eval_remote_policy_runs_once_per_seed_with_its_variables() {
    let dir = std::env::temp_dir().join(format!("crona-cli-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("seen.txt");
    let store = dir.join("results.sqlite");
    let program = format!(
        "echo \"$CRONA_EVAL_SEED $CRONA_EVAL_TEAM $CRONA_EVAL_SCENES $CRONA_EVAL_METHOD\" >> {}",
        log.display()
    );
    let err = fails(&[
        "eval",
        "--remote-policy",
        &program,
        "--seeds",
        "0,1",
        "--team",
        "ala",
        "--scenes",
        "studio",
        "--method",
        "m",
        "--store",
        store.to_str().unwrap(),
    ]);
    assert!(err.contains("without completing"), "{err}");
    let seen = std::fs::read_to_string(&log).unwrap();
    assert_eq!(seen, "0 ala studio m\n1 ala studio m\n");
    let help = ok(&["eval", "--help"]);
    for var in [
        "CRONA_CONNECT",
        "CRONA_EVAL_SCENES",
        "CRONA_EVAL_TEAM",
        "CRONA_EVAL_MODE",
        "CRONA_EVAL_METHOD",
        "CRONA_EVAL_ENVS",
        "CRONA_EVAL_SEED",
    ] {
        assert!(help.contains(var), "{var} missing from crona eval --help");
    }
    // A device is crona-train's: a submission program picks its own, so it is refused, not
    // ignored.
    let err = fails(&["eval", "--remote-policy", "true", "--device", "cuda"]);
    assert!(err.contains("cannot be used with"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
