//! The leaderboard as one self-contained HTML page (no external scripts, styles or fonts;
//! plots are inline SVG): the ranking with aggregates, Table 1 (a) and (b), per-scene success
//! bars with CI whiskers, IQM and optimality gap intervals, training curves when runs logged
//! them, every scene's full metrics, and a footer with the protocol and episode sets. Every
//! row's method name is text in the page.

use std::fmt::Write as _;

use crona_sim::task::METRIC_NAMES;

use crate::leaderboard::{
    BUDGET_NOTE, Column, Leaderboard, NOT_COMPARABLE, budget_label, display_unit, metric_title,
    overall_columns, size_label, table_columns,
};
use crate::stats::Interval;

/// The x axis of every training curve, on this page and in `crona plot`: the `agent_steps` of
/// `metrics.jsonl` (env steps summed over envs, times the team's agents).
pub const STEP_AXIS: &str = "agent-steps (env steps × agents)";

/// Where the page's JSON lives (served beside it by `crona leaderboard serve`).
pub const JSON_PATH: &str = "/api/leaderboard.json";

const PALETTE: [&str; 10] = [
    "#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#edc948", "#b07aa1", "#ff9da7",
    "#9c755f", "#bab0ac",
];

const STYLE: &str = r#"
:root { --fg: #1f2328; --muted: #656d76; --line: #d0d7de; --soft: #f6f8fa; --accent: #0969da; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: var(--fg); background: #fff; }
header { background: #0d1117; color: #f0f6fc; padding: 28px 40px 22px; }
header h1 { margin: 0 0 4px; font-size: 26px; letter-spacing: .2px; }
header p { margin: 0; color: #9da7b3; }
main { padding: 8px 40px 40px; max-width: 1320px; }
h2 { font-size: 18px; margin: 30px 0 4px; padding-bottom: 4px; border-bottom: 1px solid var(--line); }
p.caption { margin: 4px 0 10px; color: var(--muted); font-size: 13px; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; margin: 6px 0 4px; }
th, td { padding: 5px 10px; text-align: right; white-space: nowrap; }
th { font-weight: 600; }
thead tr.group th { border-bottom: 1px solid var(--line); text-align: center; font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 13px; }
thead tr.cols th { border-bottom: 2px solid var(--fg); font-size: 13px; }
td.method, th.method { text-align: left; font-weight: 600; }
td.rank { color: var(--muted); text-align: center; }
tbody tr:nth-child(even) { background: var(--soft); }
tbody tr:last-child td { border-bottom: 2px solid var(--fg); }
td.best { font-weight: 700; text-decoration: underline; }
td.gap { border-left: 1px solid var(--line); }
td.ci { color: var(--muted); font-size: 12px; }
.swatch { display: inline-block; width: 10px; height: 10px; border-radius: 2px; margin-right: 7px; vertical-align: 0; }
.legend { display: flex; flex-wrap: wrap; gap: 6px 18px; margin: 6px 0; font-size: 13px; }
.plots { display: flex; flex-wrap: wrap; gap: 24px; }
svg text { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; font-size: 12px; fill: var(--fg); }
svg .axis { stroke: var(--fg); stroke-width: 1; }
svg .grid { stroke: var(--line); stroke-width: 1; }
svg .muted { fill: var(--muted); }
details { margin: 6px 0; }
summary { cursor: pointer; font-weight: 600; padding: 4px 0; }
footer { margin-top: 36px; padding-top: 12px; border-top: 1px solid var(--line); color: var(--muted); font-size: 12.5px; }
footer table td, footer table th { padding: 2px 12px 2px 0; text-align: left; }
code { font-family: ui-monospace, SFMono-Regular, Menlo, monospace; font-size: 12px; }
.empty { padding: 40px; text-align: center; color: var(--muted); font-size: 16px; }
tr.partial-start td { border-top: 2px dashed var(--muted); }
tr.partial-note td { text-align: left; color: var(--muted); font-size: 12.5px; background: #fff; }
p.note { margin: 4px 0 10px; color: #9a6700; font-size: 13px; }
.banner { margin: 16px 0 0; padding: 10px 14px; border: 1px solid #d4a72c; background: #fff8c5; border-radius: 6px; }
"#;

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn color(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// The page of `lb`. `title` heads it (e.g. "crona leaderboard").
pub fn render_page(lb: &Leaderboard, title: &str) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{}</title><style>{STYLE}</style></head><body>",
        escape(title)
    );
    let runs: usize = lb
        .entries
        .iter()
        .map(|e| e.scenes.iter().map(|s| s.runs).sum::<usize>())
        .sum();
    let _ = write!(
        h,
        "<header><h1>{}</h1><p>Cross-modal multi-agent navigation · {} method row(s) · {} evaluation(s) over {} scene(s) · {:.0}&nbsp;% bootstrap CIs</p></header><main>",
        escape(title),
        lb.entries.len(),
        runs,
        lb.scenes.len(),
        lb.bootstrap.confidence * 100.0
    );
    if lb.is_empty() {
        let _ = write!(
            h,
            "<div class=\"empty\">{}</div>",
            if lb.notes.is_empty() {
                "No results in the store yet. Evaluate a policy and reload this page.".to_string()
            } else {
                format!(
                    "No results under protocol v{} yet (see the notes below).",
                    lb.protocol_version
                )
            }
        );
        footer(&mut h, lb);
        h.push_str("</main></body></html>\n");
        return h;
    }
    if lb.is_older_protocol() {
        let _ = write!(
            h,
            "<div class=\"banner\">Protocol v{} — older than the current v{}: its metrics are defined differently, and these rows are never ranked with current ones.</div>",
            lb.protocol_version, lb.current_protocol_version
        );
    }
    ranking(&mut h, lb);
    h.push_str("<h2>(a) Task performance</h2><p class=\"caption\">Dist: mean over agents of the geodesic distance at the end to the nearest target object, found or not (m). Detect: targets found per episode. Succ: success rate (%). Underlined bold: best per column.</p>");
    table(&mut h, lb, &table_columns(lb, false));
    budget_note(&mut h, lb);
    h.push_str("<h2>(b) Navigation efficiency</h2><p class=\"caption\">Steps: mean steps per episode. Timeout: episodes ended by the horizon (%). Underlined bold: best per column.</p>");
    table(&mut h, lb, &table_columns(lb, true));
    budget_note(&mut h, lb);
    h.push_str("<h2>Success per scene</h2>");
    let _ = write!(
        h,
        "<p class=\"caption\">Mean success rate per scene; whiskers: {:.0}&nbsp;% CI over seeds where a method has two or more, else over episodes. A bar at 0&nbsp;% is a flat bar marked 0; a dashed empty box with n/e: not evaluated on that scene.</p>",
        lb.bootstrap.confidence * 100.0
    );
    legend(&mut h, lb);
    success_bars(&mut h, lb);
    h.push_str("<h2>Aggregates across scenes</h2>");
    let _ = write!(
        h,
        "<p class=\"caption\">IQM (higher is better) and optimality gap (γ = 1, lower is better) of per-run per-scene success rates, with {:.0}&nbsp;% stratified bootstrap CIs.</p><div class=\"plots\">",
        lb.bootstrap.confidence * 100.0
    );
    interval_plot(&mut h, lb, "IQM of success (%)", |e| {
        (e.success.iqm.mean, e.success.iqm.ci)
    });
    interval_plot(&mut h, lb, "Optimality gap of success (%)", |e| {
        (e.success.optimality_gap.mean, e.success.optimality_gap.ci)
    });
    h.push_str("</div>");
    if !lb.curves.is_empty() {
        h.push_str("<h2>Training curves</h2><p class=\"caption\">Success rate of the episodes ending in each logging window during training, one line per run.</p>");
        curves(&mut h, lb);
    }
    h.push_str("<h2>Per-scene details</h2>");
    let _ = write!(
        h,
        "<p class=\"caption\">Every metric with its {:.0}&nbsp;% CIs over episodes and over seeds.</p>",
        lb.bootstrap.confidence * 100.0
    );
    details(&mut h, lb);
    footer(&mut h, lb);
    h.push_str("</main></body></html>\n");
    h
}

fn budget_note(h: &mut String, lb: &Leaderboard) {
    if lb.mixed_budgets() {
        let _ = write!(h, "<p class=\"note\">Note: {}.</p>", escape(BUDGET_NOTE));
    }
}

fn ranking(h: &mut String, lb: &Leaderboard) {
    let cols = overall_columns(lb);
    let best: Vec<Vec<usize>> = cols.iter().map(Column::best).collect();
    let _ = write!(
        h,
        "<h2>Ranking</h2><p class=\"caption\">Ranked by {}. Succ, SPL: mean over the method's scenes. IQM, optimality gap: of per-run per-scene success, with {:.0}&nbsp;% CIs.</p>",
        escape(&lb.ranking),
        lb.bootstrap.confidence * 100.0
    );
    h.push_str("<table><thead><tr class=\"cols\"><th>#</th><th class=\"method\">Method</th><th class=\"method\">Team</th><th>Mode</th><th>Seeds</th><th>Scenes</th><th class=\"method\">Budget</th><th>Size MiB</th><th>Succ %</th><th>SPL %</th><th>IQM %</th><th>CI</th><th>Opt. gap %</th><th>CI</th></tr></thead><tbody>");
    for (r, e) in lb.entries.iter().enumerate() {
        let partial_start = r > 0 && !e.full_coverage && lb.entries[r - 1].full_coverage;
        if partial_start {
            h.push_str("<tr class=\"partial-note\"><td colspan=\"14\">Evaluated on fewer scenes: their means are over those scenes only and are not comparable with the rows above.</td></tr>");
        }
        let cell = |c: usize| {
            let v = cols[c].values[r].unwrap_or(f64::NAN);
            let class = if best[c].contains(&r) {
                " class=\"best\""
            } else {
                ""
            };
            format!("<td{class}>{v:.2}</td>")
        };
        let ci = |iv: Interval| {
            format!(
                "<td class=\"ci\">[{:.1}, {:.1}]</td>",
                iv.lo * 100.0,
                iv.hi * 100.0
            )
        };
        let _ = write!(
            h,
            "<tr{}><td class=\"rank\">{}</td><td class=\"method\"><span class=\"swatch\" style=\"background:{}\"></span>{}</td><td class=\"method\" title=\"{}\">{}</td><td>{}</td><td>{}</td><td>{}/{}</td><td class=\"method\">{}</td><td>{}</td>{}{}{}{}{}{}</tr>",
            if partial_start {
                " class=\"partial-start\""
            } else {
                ""
            },
            e.rank,
            color(r),
            escape(&e.label),
            escape(&e.agent_sensors.join(", ")),
            escape(&e.team),
            e.policy_mode,
            e.seeds.len(),
            e.scenes_evaluated,
            lb.scenes.len(),
            escape(&budget_label(e.budget.as_ref())),
            size_label(e.model_params),
            cell(0),
            cell(1),
            cell(2),
            ci(e.success.iqm.ci),
            cell(3),
            ci(e.success.optimality_gap.ci),
        );
    }
    h.push_str("</tbody></table>");
    budget_note(h, lb);
}

fn table(h: &mut String, lb: &Leaderboard, cols: &[Column]) {
    h.push_str("<table><thead><tr class=\"group\"><th></th>");
    let mut i = 0;
    while i < cols.len() {
        let mut j = i;
        while j < cols.len() && cols[j].group == cols[i].group {
            j += 1;
        }
        let _ = write!(
            h,
            "<th colspan=\"{}\">{}</th>",
            j - i,
            escape(&cols[i].group)
        );
        i = j;
    }
    h.push_str("</tr><tr class=\"cols\"><th class=\"method\">Method</th>");
    for c in cols {
        let _ = write!(h, "<th>{}</th>", escape(&c.title));
    }
    h.push_str("</tr></thead><tbody>");
    let best: Vec<Vec<usize>> = cols.iter().map(Column::best).collect();
    for (r, e) in lb.entries.iter().enumerate() {
        let _ = write!(h, "<tr><td class=\"method\">{}</td>", escape(&e.label));
        for (k, c) in cols.iter().enumerate() {
            let mut class = Vec::new();
            if best[k].contains(&r) {
                class.push("best");
            }
            if k > 0 && cols[k - 1].group != c.group {
                class.push("gap");
            }
            let class = if class.is_empty() {
                String::new()
            } else {
                format!(" class=\"{}\"", class.join(" "))
            };
            match c.values[r] {
                Some(v) if v.is_finite() => {
                    let _ = write!(h, "<td{class}>{v:.2}</td>");
                }
                _ => {
                    let _ = write!(h, "<td{class}>–</td>");
                }
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</tbody></table>");
}

fn legend(h: &mut String, lb: &Leaderboard) {
    h.push_str("<div class=\"legend\">");
    for (i, e) in lb.entries.iter().enumerate() {
        let _ = write!(
            h,
            "<span><span class=\"swatch\" style=\"background:{}\"></span>{}</span>",
            color(i),
            escape(&e.label)
        );
    }
    h.push_str("</div>");
}

/// Horizontal grid lines and labels at 0, 20, …, 100 % of a plot whose y(fraction) is `y`,
/// from x = `left` to `x_end`.
fn percent_grid(h: &mut String, y: &dyn Fn(f64) -> f64, left: f64, x_end: f64) {
    for k in 0..=5 {
        let v = f64::from(k) * 0.2;
        let _ = write!(
            h,
            "<line class=\"grid\" x1=\"{left}\" x2=\"{x_end}\" y1=\"{yv:.1}\" y2=\"{yv:.1}\"/><text class=\"muted\" x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}%</text>",
            left - 6.0,
            y(v) + 4.0,
            k * 20,
            yv = y(v)
        );
    }
}

fn success_bars(h: &mut String, lb: &Leaderboard) {
    let (w, ht) = (1240.0f64, 300.0f64);
    let (left, right, top, bottom) = (64.0, 10.0, 12.0, 34.0);
    let plot_w = w - left - right;
    let plot_h = ht - top - bottom;
    let y = |v: f64| top + plot_h * (1.0 - v.clamp(0.0, 1.0));
    let _ = write!(
        h,
        "<svg width=\"{w}\" height=\"{ht}\" viewBox=\"0 0 {w} {ht}\" role=\"img\" aria-label=\"success per scene\">"
    );
    percent_grid(h, &y, left, w - right);
    let n_scenes = lb.scenes.len().max(1) as f64;
    let n_rows = lb.entries.len().max(1) as f64;
    let group = plot_w / n_scenes;
    let bar = (group * 0.8 / n_rows).min(46.0);
    y_title(h, "success rate (%)", 12.0, top + plot_h / 2.0);
    for (s, info) in lb.scenes.iter().enumerate() {
        let gx = left + group * s as f64 + (group - bar * n_rows) / 2.0;
        for (r, e) in lb.entries.iter().enumerate() {
            let x = gx + bar * r as f64;
            let Some((res, est)) = e
                .scene(&info.name)
                .and_then(|res| res.metric("succ").map(|est| (res, est)))
            else {
                h.push_str(&not_evaluated_mark(x, bar, y(0.0), &e.label, &info.name));
                continue;
            };
            let ci = if res.runs > 1 {
                est.ci_seeds
            } else {
                est.ci_episodes
            };
            h.push_str(&bar_mark(
                x,
                bar,
                (y(est.mean), y(0.0)),
                color(r),
                &format!(
                    "{} on {}: {:.2} % [{:.2}, {:.2}]",
                    escape(&e.label),
                    escape(&info.name),
                    est.mean * 100.0,
                    ci.lo * 100.0,
                    ci.hi * 100.0
                ),
                est.mean,
            ));
            let cx = x + bar / 2.0;
            let _ = write!(
                h,
                "<path d=\"M{cx:.1} {:.1}V{:.1}M{:.1} {:.1}H{:.1}M{:.1} {:.1}H{:.1}\" stroke=\"#1f2328\" stroke-width=\"1.2\" fill=\"none\"/>",
                y(ci.lo),
                y(ci.hi),
                cx - 4.0,
                y(ci.lo),
                cx + 4.0,
                cx - 4.0,
                y(ci.hi),
                cx + 4.0
            );
        }
        let _ = write!(
            h,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" style=\"font-weight:600\">{}</text>",
            left + group * (s as f64 + 0.5),
            ht - 12.0,
            escape(&info.name)
        );
    }
    let _ = write!(
        h,
        "<line class=\"axis\" x1=\"{left}\" x2=\"{}\" y1=\"{y0:.1}\" y2=\"{y0:.1}\"/></svg>",
        w - right,
        y0 = y(0.0)
    );
}

fn interval_plot<F>(h: &mut String, lb: &Leaderboard, title: &str, f: F)
where
    F: Fn(&crate::leaderboard::Row) -> (f64, Interval),
{
    let label_w = 190.0f64;
    let (w, row) = (600.0f64, 28.0f64);
    let ht = 40.0 + row * lb.entries.len() as f64 + 26.0;
    let plot_w = w - label_w - 20.0;
    let x = |v: f64| label_w + plot_w * v.clamp(0.0, 1.0);
    let _ = write!(
        h,
        "<svg width=\"{w}\" height=\"{ht}\" viewBox=\"0 0 {w} {ht}\" role=\"img\" aria-label=\"{t}\"><text x=\"{label_w}\" y=\"18\" style=\"font-weight:600\">{t}</text>",
        t = escape(title)
    );
    let bottom = 40.0 + row * lb.entries.len() as f64;
    for k in 0..=5 {
        let v = f64::from(k) * 0.2;
        let _ = write!(
            h,
            "<line class=\"grid\" x1=\"{xv:.1}\" x2=\"{xv:.1}\" y1=\"32\" y2=\"{bottom}\"/><text class=\"muted\" x=\"{xv:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            bottom + 16.0,
            k * 20,
            xv = x(v)
        );
    }
    for (r, e) in lb.entries.iter().enumerate() {
        let (m, ci) = f(e);
        let cy = 40.0 + row * r as f64 + row / 2.0;
        let _ = write!(
            h,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text><rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"14\" rx=\"3\" fill=\"{}\" opacity=\"0.55\"><title>{}: {:.2} % [{:.2}, {:.2}]</title></rect><line x1=\"{xm:.1}\" x2=\"{xm:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"#1f2328\" stroke-width=\"2\"/>",
            label_w - 10.0,
            cy + 4.0,
            escape(&e.label),
            x(ci.lo),
            cy - 7.0,
            (x(ci.hi) - x(ci.lo)).max(2.0),
            color(r),
            escape(&e.label),
            m * 100.0,
            ci.lo * 100.0,
            ci.hi * 100.0,
            cy - 9.0,
            cy + 9.0,
            xm = x(m)
        );
    }
    h.push_str("</svg>");
}

/// A bar of a success chart from `top` down to the baseline `base`: at least 2 px tall, so a
/// bar at 0 % shows as a flat bar with a "0" above it, unlike a slot that was not evaluated.
fn bar_mark(x: f64, bar: f64, (top, base): (f64, f64), fill: &str, title: &str, v: f64) -> String {
    let height = (base - top).max(2.0);
    let mut s = format!(
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{height:.1}\" fill=\"{fill}\"><title>{title}</title></rect>",
        x + 1.0,
        base - height,
        (bar - 2.0).max(1.0),
    );
    if v < 0.005 {
        let _ = write!(
            s,
            "<text class=\"muted\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"11\">0</text>",
            x + bar / 2.0,
            base - height - 4.0
        );
    }
    s
}

/// The slot of a method not evaluated on a scene: a dashed empty box marked "n/e".
fn not_evaluated_mark(x: f64, bar: f64, base: f64, method: &str, scene: &str) -> String {
    format!(
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"18\" fill=\"none\" stroke=\"#8c959f\" stroke-dasharray=\"3 2\"><title>{} on {}: not evaluated</title></rect><text class=\"muted\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"10\">n/e</text>",
        x + 1.0,
        base - 18.0,
        (bar - 2.0).max(1.0),
        escape(method),
        escape(scene),
        x + bar / 2.0,
        base - 5.0
    )
}

/// A vertical axis title centred at (`x`, `y`).
fn y_title(h: &mut String, title: &str, x: f64, y: f64) {
    let _ = write!(
        h,
        "<text class=\"muted\" x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 {x:.1} {y:.1})\">{}</text>",
        escape(title)
    );
}

/// Round tick values from 0 to at most `max` (steps of 1, 2 or 5 × 10ⁿ, about `n` of them).
pub fn nice_ticks(max: f64, n: usize) -> Vec<f64> {
    if max.is_nan() || max <= 0.0 {
        return vec![0.0];
    }
    let raw = max / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    (0..)
        .map(|k| k as f64 * step)
        .take_while(|t| *t <= max * (1.0 + 1e-9))
        .collect()
}

/// A step count as a tick label with a k/M/G suffix and just enough decimals that ticks
/// `tick_step` apart read differently: 0, 500, 1k, 1.5k, 2k.
pub fn fmt_steps(s: f64, tick_step: f64) -> String {
    let (unit, suffix) = [(1e9, "G"), (1e6, "M"), (1e3, "k")]
        .into_iter()
        .find(|(u, _)| s >= *u)
        .unwrap_or((1.0, ""));
    let mut decimals = 0usize;
    while decimals < 6 {
        let scaled = tick_step / unit * 10f64.powi(decimals as i32);
        if (scaled - scaled.round()).abs() < 1e-6 {
            break;
        }
        decimals += 1;
    }
    let text = format!("{:.*}", decimals, s / unit);
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    format!("{text}{suffix}")
}

fn curves(h: &mut String, lb: &Leaderboard) {
    let (w, ht) = (900.0f64, 320.0f64);
    let (left, right, top, bottom) = (66.0, 16.0, 12.0, 40.0);
    let max_step = lb
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.step as f64))
        .fold(1.0, f64::max);
    let x = |s: f64| left + (w - left - right) * s / max_step;
    let y = |v: f64| top + (ht - top - bottom) * (1.0 - v.clamp(0.0, 1.0));
    let color_of = |label: &str| {
        lb.entries
            .iter()
            .position(|e| e.label == label)
            .map_or("#888", color)
    };
    h.push_str("<div class=\"legend\">");
    let mut shown = Vec::new();
    for c in &lb.curves {
        if !shown.contains(&&c.label) {
            shown.push(&c.label);
            let _ = write!(
                h,
                "<span><span class=\"swatch\" style=\"background:{}\"></span>{}</span>",
                color_of(&c.label),
                escape(&c.label)
            );
        }
    }
    h.push_str("</div>");
    let _ = write!(
        h,
        "<svg width=\"{w}\" height=\"{ht}\" viewBox=\"0 0 {w} {ht}\" role=\"img\" aria-label=\"training curves\">"
    );
    percent_grid(h, &y, left, w - right);
    y_title(h, "success rate (%)", 12.0, top + (ht - top - bottom) / 2.0);
    let ticks = nice_ticks(max_step, 5);
    let tick_step = ticks.get(1).copied().unwrap_or(1.0);
    for s in ticks {
        let _ = write!(
            h,
            "<text class=\"muted\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            x(s),
            ht - bottom + 18.0,
            fmt_steps(s, tick_step)
        );
    }
    let _ = write!(
        h,
        "<text class=\"muted\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{STEP_AXIS}</text>",
        left + (w - left - right) / 2.0,
        ht - 4.0
    );
    for c in &lb.curves {
        let d: Vec<String> = c
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                format!(
                    "{}{:.1} {:.1}",
                    if i == 0 { "M" } else { "L" },
                    x(p.step as f64),
                    y(p.succ)
                )
            })
            .collect();
        let seed = c.seed.map_or("-".to_string(), |s| s.to_string());
        let _ = write!(
            h,
            "<path d=\"{}\" stroke=\"{}\" stroke-width=\"1.8\" fill=\"none\" opacity=\"0.85\"><title>{} seed {}</title></path>",
            d.join(""),
            color_of(&c.label),
            escape(&c.label),
            seed
        );
    }
    let _ = write!(
        h,
        "<line class=\"axis\" x1=\"{left}\" x2=\"{}\" y1=\"{yb:.1}\" y2=\"{yb:.1}\"/><line class=\"axis\" x1=\"{left}\" x2=\"{left}\" y1=\"{top}\" y2=\"{yb:.1}\"/></svg>",
        w - right,
        yb = y(0.0)
    );
}

fn details(h: &mut String, lb: &Leaderboard) {
    for info in &lb.scenes {
        let _ = write!(
            h,
            "<details><summary>{} — {} episodes</summary><table><thead><tr class=\"cols\"><th class=\"method\">Method</th><th>Runs</th>",
            escape(&info.name),
            info.episodes
        );
        for m in METRIC_NAMES {
            let (_, unit) = display_unit(m);
            let _ = write!(
                h,
                "<th>{}{}</th>",
                metric_title(m),
                if unit == "%" || unit == "m" {
                    format!(" {unit}")
                } else {
                    String::new()
                }
            );
        }
        h.push_str("</tr></thead><tbody>");
        for e in &lb.entries {
            let Some(res) = e.scene(&info.name) else {
                continue;
            };
            let _ = write!(
                h,
                "<tr><td class=\"method\">{}</td><td>{}</td>",
                escape(&e.label),
                res.runs
            );
            for m in METRIC_NAMES {
                let (f, _) = display_unit(m);
                match res.metric(m) {
                    Some(x) => {
                        let seeds = if res.runs > 1 {
                            format!(
                                "<br>seeds [{:.2}, {:.2}]",
                                x.ci_seeds.lo * f,
                                x.ci_seeds.hi * f
                            )
                        } else {
                            String::new()
                        };
                        let _ = write!(
                            h,
                            "<td>{:.2}<br><span class=\"ci\" style=\"color:#656d76;font-size:11.5px\">eps [{:.2}, {:.2}]{seeds}</span></td>",
                            x.mean * f,
                            x.ci_episodes.lo * f,
                            x.ci_episodes.hi * f
                        );
                    }
                    None => h.push_str("<td>–</td>"),
                }
            }
            h.push_str("</tr>");
        }
        h.push_str("</tbody></table></details>");
    }
}

fn footer(h: &mut String, lb: &Leaderboard) {
    let _ = write!(
        h,
        "<footer><p>Evaluation protocol v{}{} · {:.0}&nbsp;% percentile bootstrap CIs, {} resamples, seed {} · JSON: <a href=\"{JSON_PATH}\"><code>{JSON_PATH}</code></a></p>",
        lb.protocol_version,
        if lb.is_older_protocol() {
            format!(" (older; the current is v{})", lb.current_protocol_version)
        } else {
            String::new()
        },
        lb.bootstrap.confidence * 100.0,
        lb.bootstrap.resamples,
        lb.bootstrap.seed
    );
    if !lb.scenes.is_empty() {
        h.push_str("<table><thead><tr><th>Scene</th><th>Scene hash</th><th>Episode set</th><th>Episodes</th><th>Protocol</th></tr></thead><tbody>");
        for s in &lb.scenes {
            let _ = write!(
                h,
                "<tr><td>{}</td><td><code>{}</code></td><td><code>{}</code></td><td>{}</td><td>v{}</td></tr>",
                escape(&s.name),
                escape(&s.scene_hash),
                escape(&s.episode_set),
                s.episodes,
                s.protocol_version
            );
        }
        h.push_str("</tbody></table>");
    }
    for n in lb.notes.iter().filter(|n| *n != BUDGET_NOTE) {
        let _ = write!(h, "<p>Note: {}</p>", escape(n));
    }
    let _ = write!(h, "<p>{}.</p>", escape(NOT_COMPARABLE));
    h.push_str("</footer>");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_ticks_are_round_and_read_differently() {
        let ticks = nice_ticks(2048.0, 5);
        let step = ticks[1];
        let labels: Vec<String> = ticks.iter().map(|t| fmt_steps(*t, step)).collect();
        assert_eq!(labels, ["0", "500", "1k", "1.5k", "2k"]);
        let mut uniq = labels.clone();
        uniq.dedup();
        assert_eq!(uniq, labels);
        let ticks = nice_ticks(1_200_000.0, 5);
        let labels: Vec<String> = ticks.iter().map(|t| fmt_steps(*t, ticks[1])).collect();
        assert_eq!(labels, ["0", "250k", "500k", "750k", "1M"]);
        assert_eq!(nice_ticks(0.0, 5), [0.0]);
    }

    #[test]
    fn a_bar_at_zero_differs_from_not_evaluated() {
        let zero = bar_mark(10.0, 20.0, (100.0, 100.0), "#4e79a7", "m on s: 0.00 %", 0.0);
        assert!(zero.contains("height=\"2.0\""), "{zero}");
        assert!(zero.contains(">0</text>"), "{zero}");
        let ne = not_evaluated_mark(10.0, 20.0, 100.0, "m", "s");
        assert!(ne.contains("not evaluated") && ne.contains("n/e"), "{ne}");
        assert!(ne.contains("stroke-dasharray"), "{ne}");
        assert_ne!(zero, ne);
        let half = bar_mark(10.0, 20.0, (50.0, 100.0), "#4e79a7", "t", 0.5);
        assert!(
            half.contains("height=\"50.0\"") && !half.contains(">0</text>"),
            "{half}"
        );
    }
}
