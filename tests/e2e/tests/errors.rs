//! The error table of `schemas/README.md` against a real server: every row's request is sent,
//! and the reply must carry the row's code and exactly its detail keys. Rows and cases must
//! match one to one, and every error code but `INTERNAL` has a row, so neither the table nor
//! the server can drift alone.
#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use crona_e2e::{Raw, connect, connect_to_one, make_error, server, step_error, tensor};
use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{close_request, env_config_to_pb, render_request, reset_request};
use crona_server::Limits;
use crona_sim::env::EnvConfig;
use crona_sim::sensors::TeamPreset;
use prost::Message;

/// One row of the table: its code name and detail keys.
#[derive(Debug)]
struct Row {
    code: String,
    details: BTreeSet<String>,
}

/// The rows of the `## Errors` table, by case id.
fn table() -> BTreeMap<String, Row> {
    let readme = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../schemas/README.md"
    ))
    .unwrap();
    let section = readme
        .split("\n## Errors\n")
        .nth(1)
        .expect("schemas/README.md has an ## Errors section")
        .split("\n## ")
        .next()
        .unwrap();
    let unquote = |cell: &str| cell.trim().trim_matches('`').to_string();
    let mut rows = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').collect();
        assert_eq!(
            cells.len(),
            4,
            "a row has case, request, code, details: {line}"
        );
        let details = cells[3]
            .split(',')
            .map(unquote)
            .filter(|d| !d.is_empty())
            .collect();
        let case = unquote(cells[0]);
        let row = Row {
            code: unquote(cells[2]),
            details,
        };
        assert!(
            rows.insert(case.clone(), row).is_none(),
            "case {case} twice"
        );
    }
    rows
}

fn config(scene: &str, n: u32, team: &str) -> pb::EnvConfig {
    let mut c = env_config_to_pb(&EnvConfig::new(scene, n as usize, TeamPreset::Vla.agents()));
    c.team = team.to_string();
    c
}

#[test]
fn the_schema_error_table_is_what_the_server_answers() {
    let limits = Limits {
        max_sessions: 8,
        max_envs_per_session: 8,
        max_total_envs: 24,
        max_payload_bytes: 4096,
        // Room for a few Studio envs at resolution 16, not for 8 at resolution 128.
        max_reply_bytes: 1 << 20,
        ..Limits::default()
    };
    let (_server, endpoint) = server("errtable", limits);
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let raw = Raw::new(&conn, &id);
    let step = |session: &str, request| step_error(raw.step_with(session, request));
    let (session, token) = raw.session(config("studio", 2, "vla"));
    let me = conn.client_id().to_string();
    let other = connect(&[&endpoint], Duration::from_secs(60));

    let mut got: BTreeMap<&str, pb::Error> = BTreeMap::new();
    got.insert(
        "malformed",
        make_error(raw.send(&keys::make(&id), vec![0xff, 0xff, 0xff])),
    );
    got.insert("version", {
        let mut r = raw.request(config("studio", 2, "vla"));
        r.schema_version = 2;
        make_error(raw.make_with(r))
    });
    got.insert(
        "out-of-range",
        make_error(raw.make(config("studio", 0, "vla"))),
    );
    got.insert("bad-client-id", {
        let mut r = raw.request(config("studio", 2, "vla"));
        r.client_id = "Not An Id!".into();
        make_error(raw.make_with(r))
    });
    got.insert(
        "bad-op",
        step_error(raw.send(
            &format!("{}/server/{id}/session/{session}/jump", keys::PREFIX),
            Vec::new(),
        )),
    );
    got.insert("render-env", {
        let r = render_request(&token, &me, 7, None);
        match pb::RenderReply::decode(raw.op(&session, SessionOp::Render, r.encode_to_vec()))
            .unwrap()
            .result
        {
            Some(pb::render_reply::Result::Error(e)) => e,
            other => panic!("expected an error, got {other:?}"),
        }
    });
    got.insert(
        "unknown-scene",
        make_error(raw.make(config("mars", 2, "vla"))),
    );
    got.insert(
        "unknown-team",
        make_error(raw.make(config("studio", 2, "quartet"))),
    );
    got.insert(
        "unknown-sensor",
        make_error(raw.make(config("studio", 2, "depth+smell,pose"))),
    );
    got.insert(
        "unknown-session",
        step("not-a-session", raw.step_request(&token, None)),
    );
    got.insert(
        "wrong-token",
        step(&session, raw.step_request("0000", None)),
    );
    got.insert("closed", {
        let (s, t) = raw.session(config("studio", 1, "vla"));
        let close = close_request(&t, &me);
        raw.op(&s, SessionOp::Close, close.encode_to_vec());
        step(&s, raw.step_request(&t, None))
    });
    got.insert("not-owner", {
        let mut r = raw.step_request(&token, None);
        r.client_id = other.client_id().to_string();
        step(&session, r)
    });
    got.insert("no-client-id", {
        let mut r = raw.step_request(&token, None);
        r.client_id.clear();
        step(&session, r)
    });
    got.insert(
        "not-reset",
        step(
            &session,
            raw.step_request(&token, Some(tensor(vec![2, 2], vec![1; 4]))),
        ),
    );
    assert!(matches!(
        raw.reset(&session, &token).result,
        Some(pb::step_reply::Result::Batch(_))
    ));
    got.insert(
        "action-value",
        step(
            &session,
            raw.step_request(&token, Some(tensor(vec![2, 2], vec![1, 1, 9, 1]))),
        ),
    );
    got.insert("no-actions", step(&session, raw.step_request(&token, None)));
    got.insert(
        "action-shape",
        step(
            &session,
            raw.step_request(&token, Some(tensor(vec![4], vec![1; 4]))),
        ),
    );
    got.insert(
        "action-bytes",
        step(
            &session,
            raw.step_request(&token, Some(tensor(vec![2, 2], vec![1; 3]))),
        ),
    );
    got.insert("bad-hold", {
        let mut r = raw.step_request(&token, Some(tensor(vec![2, 2], vec![1; 4])));
        r.hold = Some(tensor(vec![2], vec![0, 2]));
        step(&session, r)
    });
    got.insert(
        "limit-envs",
        make_error(raw.make(config("studio", 9, "vla"))),
    );
    got.insert("limit-reply", {
        let mut c = config("studio", 8, "depth+pose,depth+pose");
        c.depth = Some(pb::DepthConfig {
            resolution: Some(128),
            ..Default::default()
        });
        make_error(raw.make(c))
    });
    got.insert("payload", {
        let mut r = raw.request(config("studio", 2, "vla"));
        r.config.as_mut().unwrap().scene = "x".repeat(5000);
        make_error(raw.make_with(r))
    });
    got.insert("no-lease", {
        let mut r = raw.request(config("studio", 2, "vla"));
        r.client_id = "nobody".into();
        make_error(raw.make_with(r))
    });
    got.insert("forbidden", {
        let mut c = config("studio", 2, "vla");
        c.split = pb::Split::Unspecified as i32;
        c.order = pb::EpisodeOrder::Unspecified as i32;
        let mut r = raw.request(c);
        r.eval = Some(pb::EvalRequest {
            method: "table".into(),
            ..Default::default()
        });
        let s = match raw.make_with(r).result {
            Some(pb::make_reply::Result::Session(s)) => s,
            other => panic!("eval make failed: {other:?}"),
        };
        let reseed = reset_request(&s.token, &me, Some(1));
        step_error(
            pb::StepReply::decode(raw.op(&s.session_id, SessionOp::Reset, reseed.encode_to_vec()))
                .unwrap(),
        )
    });
    got.insert(
        "wildcard",
        make_error(raw.make_at(
            &format!("{}/server/*/make", keys::PREFIX),
            raw.request(config("studio", 1, "vla")),
        )),
    );

    let rows = table();
    let cases: BTreeSet<&str> = got.keys().copied().collect();
    let listed: BTreeSet<&str> = rows.keys().map(String::as_str).collect();
    assert_eq!(
        cases, listed,
        "the table's rows and this test's cases differ"
    );
    for (case, e) in &got {
        let row = &rows[*case];
        let code = ErrorCode::try_from(e.code).unwrap();
        assert_eq!(code.as_str_name(), row.code, "{case}: {}", e.message);
        let details: BTreeSet<String> = e.details.keys().cloned().collect();
        assert_eq!(details, row.details, "{case}: details of {:?}", e);
        assert!(!e.message.is_empty(), "{case}: no message");
    }
    let covered: BTreeSet<&str> = rows.values().map(|r| r.code.as_str()).collect();
    for code in (1..).map_while(|c| ErrorCode::try_from(c).ok()) {
        if code != ErrorCode::Internal {
            assert!(
                covered.contains(code.as_str_name()),
                "{} has no row in the table",
                code.as_str_name()
            );
        }
    }
    // The server kept serving through all of it.
    assert!(matches!(
        raw.reset(&session, &token).result,
        Some(pb::step_reply::Result::Batch(_))
    ));
}
