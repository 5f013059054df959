//! The terminal leaderboard: the ranking and the paper's Table 1 (a) and (b) as text, and
//! one scene's full metrics with both CIs. The columns are shared with [`crate::page`].

use std::fmt::Write as _;

use crona_sim::task::METRIC_NAMES;

use super::{
    BUDGET_NOTE, Leaderboard, LeaderboardError, Row, SceneResult, TABLE_B_METRICS, budget_label,
    check_scene, display_unit, higher_is_better, metric_title, size_label, table_a_metrics,
};
use crate::stats;

/// One column of a rendered table: a scene's metric (or an aggregate), per row its value.
pub(crate) struct Column {
    pub group: String,
    pub title: String,
    pub values: Vec<Option<f64>>,
    pub higher_is_better: bool,
}

impl Column {
    /// The index of the best row (ties: all of them).
    pub fn best(&self) -> Vec<usize> {
        let vals: Vec<f64> = self.values.iter().flatten().copied().collect();
        let best = if self.higher_is_better {
            vals.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            vals.iter().copied().fold(f64::INFINITY, f64::min)
        };
        if vals.len() < 2 {
            return Vec::new(); // nothing to compare against
        }
        self.values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_some_and(|v| (v - best).abs() < 1e-9))
            .map(|(i, _)| i)
            .collect()
    }
}

fn scene_title(scene: &str) -> String {
    let mut c = scene.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

/// The columns of Table 1 (a) or (b) over the benchmark scenes with results.
pub(crate) fn table_columns(lb: &Leaderboard, part_b: bool) -> Vec<Column> {
    let mut cols = Vec::new();
    for info in lb.scenes.iter().filter(|s| s.benchmark) {
        let metrics: &[&str] = if part_b {
            &TABLE_B_METRICS
        } else {
            table_a_metrics(&info.name)
        };
        for m in metrics {
            let (factor, _) = display_unit(m);
            cols.push(Column {
                group: scene_title(&info.name),
                title: metric_title(m).to_string(),
                values: lb
                    .entries
                    .iter()
                    .map(|e| e.scene(&info.name)?.metric(m).map(|x| x.mean * factor))
                    .collect(),
                higher_is_better: higher_is_better(m),
            });
        }
    }
    cols
}

/// The overall columns: mean success, SPL, IQM and optimality gap (in %).
pub(crate) fn overall_columns(lb: &Leaderboard) -> Vec<Column> {
    let col = |title: &str, f: &dyn Fn(&Row) -> f64, hib: bool| Column {
        group: "All scenes".into(),
        title: title.into(),
        values: lb.entries.iter().map(|e| Some(f(e) * 100.0)).collect(),
        higher_is_better: hib,
    };
    vec![
        col("Succ", &|e| e.mean_succ, true),
        col("SPL", &|e| e.mean_spl, true),
        col("IQM", &|e| e.success.iqm.mean, true),
        col("OptGap", &|e| e.success.optimality_gap.mean, false),
    ]
}

fn fmt_value(v: Option<f64>, best: bool) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.2}{}", if best { "*" } else { " " }),
        _ => "-  ".to_string(),
    }
}

/// Text columns of the ranking, after the method: team, scenes covered, budget, model size.
fn info_columns(lb: &Leaderboard) -> Vec<(&'static str, Vec<String>)> {
    let n = lb.scenes.len();
    vec![
        ("Team", lb.entries.iter().map(|e| e.team.clone()).collect()),
        (
            "Scenes",
            lb.entries
                .iter()
                .map(|e| format!("{}/{n}", e.scenes_evaluated))
                .collect(),
        ),
        (
            "Budget",
            lb.entries
                .iter()
                .map(|e| budget_label(e.budget.as_ref()))
                .collect(),
        ),
        (
            "Size MiB",
            lb.entries
                .iter()
                .map(|e| size_label(e.model_params))
                .collect(),
        ),
    ]
}

/// Lays out a text table: a method column, then `info` text columns, then column groups. With
/// `rank`, a line separates the rows without full scene coverage.
fn text_table(
    out: &mut String,
    title: &str,
    lb: &Leaderboard,
    cols: &[Column],
    rank: bool,
    info: &[(&str, Vec<String>)],
) {
    let _ = writeln!(out, "{title}");
    let method_w = lb
        .entries
        .iter()
        .map(|e| e.label.chars().count())
        .max()
        .unwrap_or(6)
        .max(6);
    let info_w: Vec<usize> = info
        .iter()
        .map(|(t, v)| {
            v.iter()
                .map(|s| s.chars().count())
                .chain([t.chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let info_total: usize = info_w.iter().map(|w| w + 2).sum();
    let cells: Vec<Vec<String>> = cols
        .iter()
        .map(|c| {
            let best = c.best();
            c.values
                .iter()
                .enumerate()
                .map(|(i, v)| fmt_value(*v, best.contains(&i)))
                .collect()
        })
        .collect();
    let widths: Vec<usize> = cols
        .iter()
        .zip(&cells)
        .map(|(c, cs)| {
            cs.iter()
                .map(|s| s.chars().count())
                .chain([c.title.len() + 1])
                .max()
                .unwrap_or(6)
        })
        .collect();
    let lead = if rank { 4 } else { 0 };
    // Group header: each group centred over its columns.
    let mut header1 = format!("{:lead$}{:method_w$}{:info_total$}", "", "", "");
    let mut header2 = format!(
        "{:lead$}{:method_w$}",
        if rank { "#" } else { "" },
        "Method"
    );
    for ((t, _), w) in info.iter().zip(&info_w) {
        let _ = write!(header2, "  {t:<w$}");
    }
    let mut i = 0;
    while i < cols.len() {
        let mut j = i;
        while j < cols.len() && cols[j].group == cols[i].group {
            j += 1;
        }
        let w: usize = widths[i..j].iter().map(|w| w + 2).sum();
        let _ = write!(header1, "  {:^w$}", cols[i].group, w = w - 2);
        i = j;
    }
    for (c, w) in cols.iter().zip(&widths) {
        let _ = write!(header2, "  {:>w$}", format!("{} ", c.title));
    }
    let rule = "-".repeat(header2.chars().count());
    let _ = writeln!(out, "{}", header1.trim_end());
    let _ = writeln!(out, "{header2}");
    let _ = writeln!(out, "{rule}");
    for (r, e) in lb.entries.iter().enumerate() {
        if rank && r > 0 && !e.full_coverage && lb.entries[r - 1].full_coverage {
            let _ = writeln!(
                out,
                "{}",
                "- - evaluated on fewer scenes (means over those only, not comparable with the rows above) "
                    .chars()
                    .chain(std::iter::repeat('-'))
                    .take(rule.chars().count())
                    .collect::<String>()
            );
        }
        let mut line = if rank {
            format!("{:<lead$}{:method_w$}", e.rank, e.label)
        } else {
            format!("{:method_w$}", e.label)
        };
        for ((_, v), w) in info.iter().zip(&info_w) {
            let _ = write!(line, "  {:<w$}", v[r]);
        }
        for (c, w) in cells.iter().zip(&widths) {
            let _ = write!(line, "  {:>w$}", c[r]);
        }
        let _ = writeln!(out, "{}", line.trim_end());
    }
    if lb.mixed_budgets() {
        let _ = writeln!(out, "Note: {BUDGET_NOTE}.");
    }
    let _ = writeln!(out);
}

/// What the paper's Table 1 layout means here, said under every table (text and page): the
/// layout and definitions are the paper's, the values are not comparable with its figures.
pub const NOT_COMPARABLE: &str = "The paper's Table 1 layout and metric definitions, not its values: crona's scenes, room responses and sounds are procedural stand-ins for licensed scans and recordings, so compare patterns, not figures (docs/paper-fidelity.md, \"What cannot match\")";

/// The terminal leaderboard: the ranking with aggregates, then Table 1 (a) task performance
/// and (b) navigation efficiency, in the paper's layout. Succ, Timeout, SPL, IQM and OptGap
/// in %, Dist in m, Detect in targets found; `*` marks the best value of each column.
pub fn render_table(lb: &Leaderboard) -> String {
    let mut out = String::new();
    if lb.is_empty() {
        if lb.notes.is_empty() {
            return "No results in the store yet: evaluate a policy to add some.\n".into();
        }
        let _ = writeln!(
            out,
            "No results under protocol v{} yet.",
            lb.protocol_version
        );
        for n in &lb.notes {
            let _ = writeln!(out, "Note: {n}");
        }
        return out;
    }
    if lb.is_older_protocol() {
        let _ = writeln!(
            out,
            "Protocol v{} (older than the current v{}): its metrics are defined differently; these rows are never ranked with current ones.\n",
            lb.protocol_version, lb.current_protocol_version
        );
    }
    text_table(
        &mut out,
        "Ranking (rows on every scene first; mean success over their scenes; IQM and optimality gap of per-run success, γ = 1)",
        lb,
        &overall_columns(lb),
        true,
        &info_columns(lb),
    );
    text_table(
        &mut out,
        "(a) Task performance: Dist (m), Detect (targets), Succ (%)",
        lb,
        &table_columns(lb, false),
        false,
        &[],
    );
    text_table(
        &mut out,
        "(b) Navigation efficiency: Steps, Timeout (%)",
        lb,
        &table_columns(lb, true),
        false,
        &[],
    );
    let _ = writeln!(out, "Runs per method and scene:");
    for e in &lb.entries {
        let per: Vec<String> = e
            .scenes
            .iter()
            .map(|s| format!("{} {}×{}", s.scene, s.runs, s.episodes))
            .collect();
        let _ = writeln!(
            out,
            "  {}: {} (runs × episodes); IQM {:.2} % [{:.2}, {:.2}], optimality gap {:.2} % [{:.2}, {:.2}]",
            e.label,
            per.join(", "),
            e.success.iqm.mean * 100.0,
            e.success.iqm.ci.lo * 100.0,
            e.success.iqm.ci.hi * 100.0,
            e.success.optimality_gap.mean * 100.0,
            e.success.optimality_gap.ci.lo * 100.0,
            e.success.optimality_gap.ci.hi * 100.0,
        );
    }
    footer(&mut out, lb);
    out
}

fn footer(out: &mut String, lb: &Leaderboard) {
    let _ = writeln!(
        out,
        "{:.0} % CIs: percentile bootstrap, {} resamples (seed {}); `*` best per column.",
        lb.bootstrap.confidence * 100.0,
        lb.bootstrap.resamples,
        lb.bootstrap.seed
    );
    let sets: Vec<String> = lb
        .scenes
        .iter()
        .map(|s| format!("{} {}", s.name, s.episode_set))
        .collect();
    let _ = writeln!(
        out,
        "Protocol v{}{}; episode sets: {}.",
        lb.protocol_version,
        if lb.is_older_protocol() {
            format!(" (older: the current is v{})", lb.current_protocol_version)
        } else {
            String::new()
        },
        sets.join(", ")
    );
    // The budget note is printed under each table.
    for n in lb.notes.iter().filter(|n| *n != BUDGET_NOTE) {
        let _ = writeln!(out, "Note: {n}");
    }
    let _ = writeln!(out, "{NOT_COMPARABLE}.");
    let _ = writeln!(out, "Metrics, as the paper defines them:");
    out.push_str(&crona_sim::task::metric_definitions());
}

/// One scene's full metrics with both CIs, per row of the leaderboard that has the scene.
pub fn render_scene(lb: &Leaderboard, scene: &str) -> Result<String, LeaderboardError> {
    let scene = check_scene(scene, Some(lb))?;
    let mut out = String::new();
    let Some(info) = lb.scene(&scene) else {
        return Ok(format!("No results on {scene} yet.\n"));
    };
    let _ = writeln!(
        out,
        "{}: {} episodes (episode set {}, scene {}, protocol v{}); {:.0} % CIs over episodes and over seeds",
        scene_title(&info.name),
        info.episodes,
        info.episode_set,
        info.scene_hash,
        info.protocol_version,
        lb.bootstrap.confidence * 100.0
    );
    let mut rows: Vec<(&Row, &SceneResult)> = lb
        .entries
        .iter()
        .filter_map(|e| Some((e, e.scene(&scene)?)))
        .collect();
    rows.sort_by(|a, b| {
        let s = |r: &SceneResult| r.metric("succ").map_or(0.0, |e| e.mean);
        s(b.1).total_cmp(&s(a.1)).then(a.0.label.cmp(&b.0.label))
    });
    for (i, (e, r)) in rows.iter().enumerate() {
        let seeds: Vec<String> = r
            .run_success
            .iter()
            .map(|(s, _)| s.map_or("-".to_string(), |s| s.to_string()))
            .collect();
        let _ = writeln!(
            out,
            "\n{}. {}  (team {}, budget {}, size {} MiB; {} run(s), seeds {}; {} episodes each)",
            i + 1,
            e.label,
            e.team,
            budget_label(e.budget.as_ref()),
            size_label(e.model_params),
            r.runs,
            seeds.join(" "),
            r.episodes
        );
        let _ = writeln!(
            out,
            "   {:<18} {:>9}  {:>20}  {:>20}",
            "metric", "mean", "CI over episodes", "CI over seeds"
        );
        for m in METRIC_NAMES {
            let Some(x) = r.metric(m) else { continue };
            let (f, unit) = display_unit(m);
            let name = if unit.is_empty() {
                metric_title(m).to_string()
            } else {
                format!("{} ({unit})", metric_title(m))
            };
            let iv = |iv: stats::Interval| format!("[{:.2}, {:.2}]", iv.lo * f, iv.hi * f);
            let _ = writeln!(
                out,
                "   {:<18} {:>9.2}  {:>20}  {:>20}",
                name,
                x.mean * f,
                iv(x.ci_episodes),
                if r.runs > 1 {
                    iv(x.ci_seeds)
                } else {
                    "(one seed)".into()
                }
            );
        }
    }
    let _ = writeln!(out);
    if lb.mixed_budgets() {
        let _ = writeln!(out, "Note: {BUDGET_NOTE}.");
    }
    footer(&mut out, lb);
    Ok(out)
}
