//! Training curves: return and success rate against agent-steps (`agent_steps` of
//! `metrics.jsonl`: env steps summed over envs, times the team's agents — the leaderboard page's
//! unit too), like the paper's figures — each run's series EMA-smoothed, runs of one method (same
//! label and same `trainer`) averaged over seeds on a common step grid, with a 90 % bootstrap
//! band over seeds. Runs of different trainers are never averaged together. Reads
//! `metrics.jsonl` (the format the Python baselines write too) and draws a PNG with tiny-skia.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use crona_eval::page::{STEP_AXIS, fmt_steps, nice_ticks};
use crona_eval::stats::{self, BootstrapConfig};
use crona_render::colour::Rgb;
use crona_render::text::{self, Align, TextStyle, Weight};
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

/// One run's series: agent-steps and the metric (None where no episode finished), and the
/// `trainer` its lines name (None if they name none).
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub trainer: Option<String>,
    pub step: Vec<f64>,
    pub ret: Vec<Option<f64>>,
    pub success: Vec<Option<f64>>,
}

/// Drops a trailing `-sN` seed suffix.
fn strip_seed(n: &str) -> String {
    match n.rsplit_once("-s") {
        Some((head, tail)) if !tail.is_empty() && tail.chars().all(|c| c.is_ascii_digit()) => {
            head.to_string()
        }
        _ => n.to_string(),
    }
}

/// Reads `DIR/metrics.jsonl` (or a `.jsonl` file) and the run's label: for `DIR` or
/// `DIR/metrics.jsonl` the config `name` of `DIR/config.toml`, else the directory's name; for
/// any other file (`runs/sb3.jsonl`) its name without `.jsonl`; without a trailing `-sN` seed
/// suffix. The x values are the lines' `agent_steps`.
pub fn read_run(path: &Path) -> Result<(String, Series)> {
    let (file, dir, stem) = if path.is_dir() {
        (path.join("metrics.jsonl"), path.to_path_buf(), None)
    } else {
        let stem = path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .filter(|n| n != "metrics.jsonl")
            .map(|n| n.strip_suffix(".jsonl").map(str::to_string).unwrap_or(n));
        (
            path.to_path_buf(),
            path.parent().map(Path::to_path_buf).unwrap_or_default(),
            stem,
        )
    };
    let text =
        std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let mut s = Series::default();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("{} line {}", file.display(), i + 1))?;
        let step = v["agent_steps"].as_f64().with_context(|| {
            format!(
                "{} line {}: no `agent_steps` (the curves' x axis; see baselines/README.md)",
                file.display(),
                i + 1
            )
        })?;
        if let Some(t) = v["trainer"].as_str() {
            match &s.trainer {
                Some(have) if have != t => bail!(
                    "{} line {}: trainer {t:?}, but earlier lines say {have:?}",
                    file.display(),
                    i + 1
                ),
                _ => s.trainer = Some(t.to_string()),
            }
        }
        s.step.push(step);
        s.ret.push(v["return_mean"].as_f64());
        s.success.push(v["success_rate"].as_f64());
    }
    let label = match stem {
        Some(stem) => strip_seed(&stem),
        None => std::fs::read_to_string(dir.join("config.toml"))
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| t.get("name").and_then(|n| n.as_str()).map(str::to_string))
            .unwrap_or_else(|| {
                strip_seed(
                    &dir.file_name()
                        .map(|n| n.to_string_lossy().to_string())
                        .unwrap_or_default(),
                )
            }),
    };
    Ok((label, s))
}

/// EMA over the defined values (`w` weight of the previous value), carried over gaps.
pub fn ema(xs: &[Option<f64>], w: f64) -> Vec<Option<f64>> {
    let mut acc: Option<f64> = None;
    xs.iter()
        .map(|x| {
            if let Some(x) = x {
                acc = Some(match acc {
                    Some(a) => w * a + (1.0 - w) * x,
                    None => *x,
                });
            }
            acc
        })
        .collect()
}

/// Linear interpolation of a smoothed series at `at` (None outside its defined range).
fn interp(step: &[f64], ys: &[Option<f64>], at: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = step
        .iter()
        .zip(ys)
        .filter_map(|(s, y)| y.map(|y| (*s, y)))
        .collect();
    let first = pts.first()?;
    let last = pts.last()?;
    if at < first.0 || at > last.0 {
        return None;
    }
    let k = pts.partition_point(|p| p.0 < at);
    if k == 0 {
        return Some(first.1);
    }
    let (a, b) = (pts[k - 1], pts[k.min(pts.len() - 1)]);
    if b.0 == a.0 {
        return Some(b.1);
    }
    Some(a.1 + (b.1 - a.1) * (at - a.0) / (b.0 - a.0))
}

/// Mean and 90 % bootstrap interval of the mean: crona-eval's percentile bootstrap with its
/// default configuration (2000 resamples, seed 0), the leaderboard's.
pub fn bootstrap(xs: &[f64]) -> (f64, f64, f64) {
    match stats::bootstrap_mean(xs, &BootstrapConfig::default()) {
        Ok(e) => (e.mean, e.ci.lo, e.ci.hi),
        Err(_) => (f64::NAN, f64::NAN, f64::NAN),
    }
}

/// A method's curve: grid steps with mean, low, high.
pub struct Curve {
    pub label: String,
    pub seeds: usize,
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// Curves of one metric for every method: runs with the same label and the same trainer are
/// one method (averaged over seeds); a label that several trainers share is shown as
/// `label (trainer)` per trainer.
pub fn curves(
    runs: &[(String, Series)],
    metric: fn(&Series) -> &Vec<Option<f64>>,
    smooth: f64,
) -> Vec<Curve> {
    let mut groups: BTreeMap<(String, Option<String>), Vec<&Series>> = BTreeMap::new();
    for (label, s) in runs {
        groups
            .entry((label.clone(), s.trainer.clone()))
            .or_default()
            .push(s);
    }
    let shared = |label: &str| groups.keys().filter(|(l, _)| l == label).count() > 1;
    let labels: Vec<String> = groups
        .keys()
        .map(|(label, trainer)| match trainer {
            Some(t) if shared(label) => format!("{label} ({t})"),
            None if shared(label) => format!("{label} (no trainer)"),
            _ => label.clone(),
        })
        .collect();
    let mut out = Vec::new();
    for (label, series) in labels.into_iter().zip(groups.into_values()) {
        let smoothed: Vec<(Vec<f64>, Vec<Option<f64>>)> = series
            .iter()
            .map(|s| (s.step.clone(), ema(metric(s), smooth)))
            .collect();
        let max_step = series
            .iter()
            .filter_map(|s| s.step.last().copied())
            .fold(0.0, f64::max);
        let grid = 100;
        let mut points = Vec::new();
        for g in 0..=grid {
            let at = max_step * g as f64 / grid as f64;
            let ys: Vec<f64> = smoothed
                .iter()
                .filter_map(|(st, y)| interp(st, y, at))
                .collect();
            if ys.is_empty() {
                continue;
            }
            let (m, lo, hi) = bootstrap(&ys);
            points.push((at, m, lo, hi));
        }
        out.push(Curve {
            label,
            seeds: series.len(),
            points,
        });
    }
    out
}

const PALETTE: [(u8, u8, u8); 6] = [
    (214, 63, 52),
    (46, 110, 200),
    (60, 160, 90),
    (230, 150, 30),
    (140, 80, 180),
    (90, 90, 90),
];

struct Panel {
    x0: f32,
    y0: f32,
    w: f32,
    h: f32,
    xmax: f64,
    ymin: f64,
    ymax: f64,
    /// y tick values (round, from `ymin` to `ymax`) and the factor their labels show them at.
    yticks: Vec<f64>,
    yscale: f64,
    ytitle: &'static str,
}

/// Round ticks covering `lo..=hi` (steps of 1, 2, 2.5 or 5 × 10ⁿ, about `n` of them) and their
/// step; the first and last tick enclose the range.
pub fn range_ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    let span = (hi - lo).max(1e-9);
    let step = nice_ticks(span, n).get(1).copied().unwrap_or(span);
    let first = (lo / step - 1e-9).floor() as i64;
    let last = (hi / step + 1e-9).ceil() as i64;
    let ticks = (first..=last.max(first + 1))
        .map(|k| k as f64 * step)
        .collect();
    (ticks, step)
}

/// A y tick label with just enough decimals for ticks `step` apart: 0, 0.5, 1 or 20, 40.
pub fn fmt_tick(v: f64, step: f64) -> String {
    let mut decimals = 0usize;
    while decimals < 6 {
        let scaled = step * 10f64.powi(decimals as i32);
        if (scaled - scaled.round()).abs() < 1e-6 {
            break;
        }
        decimals += 1;
    }
    let t = format!("{:.*}", decimals, v);
    if t.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".to_string()
    } else {
        t
    }
}

impl Panel {
    fn px(&self, x: f64, y: f64) -> (f32, f32) {
        let fx = (x / self.xmax.max(1e-9)) as f32;
        let fy = ((y - self.ymin) / (self.ymax - self.ymin).max(1e-9)) as f32;
        (self.x0 + fx * self.w, self.y0 + (1.0 - fy) * self.h)
    }
}

fn paint(c: (u8, u8, u8), alpha: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(c.0, c.1, c.2, alpha));
    p.anti_alias = true;
    p
}

fn draw_panel(pix: &mut Pixmap, panel: &Panel, curves: &[Curve], title: &str) -> Result<()> {
    let ink = Rgb(30, 32, 38);
    let style = TextStyle::new(13.0, Weight::Regular, ink);
    let bold = TextStyle::new(15.0, Weight::Bold, ink);
    let axis = paint((30, 32, 38), 255);
    let grid = paint((210, 212, 218), 255);
    let stroke = Stroke {
        width: 1.0,
        ..Default::default()
    };
    let ystep = panel.yticks.get(1).map_or(1.0, |t| t - panel.yticks[0]);
    for &y in &panel.yticks {
        let (_, py) = panel.px(0.0, y);
        let mut pb = PathBuilder::new();
        pb.move_to(panel.x0, py);
        pb.line_to(panel.x0 + panel.w, py);
        if let Some(p) = pb.finish() {
            pix.stroke_path(&p, &grid, &stroke, Transform::identity(), None);
        }
        text::draw(
            pix,
            &fmt_tick(y * panel.yscale, ystep * panel.yscale),
            panel.x0 - 6.0,
            py + 4.0,
            Align::Right,
            &style,
        )?;
    }
    let xticks = nice_ticks(panel.xmax, 5);
    let xstep = xticks.get(1).copied().unwrap_or(1.0);
    for &x in &xticks {
        let (px, _) = panel.px(x, panel.ymin);
        text::draw(
            pix,
            &fmt_steps(x, xstep),
            px,
            panel.y0 + panel.h + 18.0,
            Align::Centre,
            &style,
        )?;
    }
    let mut pb = PathBuilder::new();
    pb.move_to(panel.x0, panel.y0);
    pb.line_to(panel.x0, panel.y0 + panel.h);
    pb.line_to(panel.x0 + panel.w, panel.y0 + panel.h);
    if let Some(p) = pb.finish() {
        pix.stroke_path(&p, &axis, &stroke, Transform::identity(), None);
    }
    text::draw(
        pix,
        title,
        panel.x0 + panel.w / 2.0,
        panel.y0 - 10.0,
        Align::Centre,
        &bold,
    )?;
    text::draw(
        pix,
        STEP_AXIS,
        panel.x0 + panel.w / 2.0,
        panel.y0 + panel.h + 36.0,
        Align::Centre,
        &style,
    )?;
    text::draw(
        pix,
        panel.ytitle,
        panel.x0,
        panel.y0 - 10.0,
        Align::Left,
        &style,
    )?;
    for (i, c) in curves.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        if c.points.len() < 2 {
            continue;
        }
        let mut band = PathBuilder::new();
        let (x, y) = panel.px(c.points[0].0, c.points[0].3);
        band.move_to(x, y);
        for p in &c.points[1..] {
            let (x, y) = panel.px(p.0, p.3);
            band.line_to(x, y);
        }
        for p in c.points.iter().rev() {
            let (x, y) = panel.px(p.0, p.2);
            band.line_to(x, y);
        }
        band.close();
        if let Some(p) = band.finish() {
            pix.fill_path(
                &p,
                &paint(col, 60),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        let mut line = PathBuilder::new();
        let (x, y) = panel.px(c.points[0].0, c.points[0].1);
        line.move_to(x, y);
        for p in &c.points[1..] {
            let (x, y) = panel.px(p.0, p.1);
            line.line_to(x, y);
        }
        if let Some(p) = line.finish() {
            let s = Stroke {
                width: 2.0,
                ..Default::default()
            };
            pix.stroke_path(&p, &paint(col, 255), &s, Transform::identity(), None);
        }
    }
    Ok(())
}

/// A labelled horizontal reference line on the success panel (e.g. the random policy's rate).
#[derive(Clone, Debug)]
pub struct Reference {
    pub label: String,
    pub success: f64,
}

impl std::str::FromStr for Reference {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (label, v) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: use LABEL=SUCCESS, e.g. random=0.08"))?;
        let success: f64 = v
            .parse()
            .map_err(|_| format!("`{s}`: {v} is not a number"))?;
        Ok(Reference {
            label: label.to_string(),
            success,
        })
    }
}

/// Plots return and success curves of `runs` into `out` (PNG).
pub fn plot_runs(runs: &[PathBuf], out: &Path, smooth: f64) -> Result<()> {
    plot_runs_with(runs, out, smooth, &[])
}

/// As [`plot_runs`], with reference lines on the success panel.
pub fn plot_runs_with(runs: &[PathBuf], out: &Path, smooth: f64, refs: &[Reference]) -> Result<()> {
    if !(0.0..1.0).contains(&smooth) {
        bail!("--smooth must be in [0, 1)");
    }
    let data: Vec<(String, Series)> = runs.iter().map(|r| read_run(r)).collect::<Result<_>>()?;
    let ret = curves(&data, |s| &s.ret, smooth);
    let succ = curves(&data, |s| &s.success, smooth);
    let xmax = data
        .iter()
        .filter_map(|(_, s)| s.step.last().copied())
        .fold(1.0, f64::max);
    let (lo, hi) = ret
        .iter()
        .flat_map(|c| c.points.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.2), hi.max(p.3))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-3))
    } else {
        (0.0, 1.0)
    };
    let (yticks, _) = range_ticks(lo, hi, 5);
    let (w, h) = (1100u32, 460u32);
    let mut pix = Pixmap::new(w, h).context("pixmap")?;
    pix.fill(Color::WHITE);
    let p1 = Panel {
        x0: 80.0,
        y0: 40.0,
        w: 400.0,
        h: 320.0,
        xmax,
        ymin: yticks[0],
        ymax: *yticks.last().unwrap_or(&1.0),
        yticks,
        yscale: 1.0,
        ytitle: "mean return",
    };
    let p2 = Panel {
        x0: 600.0,
        y0: 40.0,
        w: 400.0,
        h: 320.0,
        xmax,
        ymin: 0.0,
        ymax: 1.0,
        yticks: (0..=5).map(|k| k as f64 * 0.2).collect(),
        yscale: 100.0,
        ytitle: "success (%)",
    };
    draw_panel(&mut pix, &p1, &ret, "episode return")?;
    draw_panel(&mut pix, &p2, &succ, "success rate")?;
    for r in refs {
        let (x0, y) = p2.px(0.0, r.success);
        let mut x = x0;
        let dash = paint((96, 100, 110), 255);
        while x < p2.x0 + p2.w {
            let mut pb = PathBuilder::new();
            pb.move_to(x, y);
            pb.line_to((x + 6.0).min(p2.x0 + p2.w), y);
            if let Some(p) = pb.finish() {
                let s = Stroke {
                    width: 1.5,
                    ..Default::default()
                };
                pix.stroke_path(&p, &dash, &s, Transform::identity(), None);
            }
            x += 10.0;
        }
        let st = TextStyle::new(12.0, Weight::Regular, Rgb(96, 100, 110));
        text::draw(
            &mut pix,
            &format!("{} {:.1} %", r.label, r.success * 100.0),
            p2.x0 + p2.w - 4.0,
            y - 5.0,
            Align::Right,
            &st,
        )?;
    }
    let style = TextStyle::new(13.0, Weight::Regular, Rgb(30, 32, 38));
    for (i, c) in ret.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let y = 420.0 + 0.0 * i as f32;
        let x = 80.0 + 260.0 * i as f32;
        let rect = tiny_skia::Rect::from_xywh(x, y - 10.0, 18.0, 4.0).context("rect")?;
        pix.fill_rect(rect, &paint(col, 255), Transform::identity(), None);
        text::draw(
            &mut pix,
            &format!(
                "{} ({} seed{})",
                c.label,
                c.seeds,
                if c.seeds == 1 { "" } else { "s" }
            ),
            x + 24.0,
            y - 3.0,
            Align::Left,
            &style,
        )?;
    }
    text::draw(
        &mut pix,
        &format!("EMA {smooth}, mean over seeds, 90% bootstrap band"),
        1020.0,
        452.0,
        Align::Right,
        &TextStyle::new(11.0, Weight::Regular, Rgb(96, 100, 110)),
    )?;
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent).ok();
    }
    pix.save_png(out)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn ema_carries_over_gaps() {
        let e = ema(&[None, Some(1.0), None, Some(0.0)], 0.5);
        assert_eq!(e, vec![None, Some(1.0), Some(1.0), Some(0.5)]);
    }

    fn write_run(path: &Path, trainer: &str, seed: u64) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let lines: Vec<String> = (1..=4)
            .map(|i| {
                format!(
                    r#"{{"trainer": "{trainer}", "seed": {seed}, "iteration": {i}, "step": {}, "agent_steps": {}, "return_mean": {}, "success_rate": 0.{i}}}"#,
                    i * 512,
                    i * 1024,
                    i as f64 * 1.5
                )
            })
            .collect();
        std::fs::write(path, lines.join("\n")).unwrap();
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("crona-plot-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn files_of_two_trainers_are_two_lines_named_by_file() {
        let d = temp("files");
        let (a, b) = (d.join("runs/sb3.jsonl"), d.join("runs/rsl.jsonl"));
        write_run(&a, "sb3-ppo", 0);
        write_run(&b, "rsl-rl-ppo", 0);
        let runs = vec![read_run(&a).unwrap(), read_run(&b).unwrap()];
        assert_eq!(runs[0].0, "sb3");
        assert_eq!(runs[0].1.trainer.as_deref(), Some("sb3-ppo"));
        let c = curves(&runs, |s| &s.success, 0.0);
        let mut labels: Vec<(&str, usize)> =
            c.iter().map(|c| (c.label.as_str(), c.seeds)).collect();
        labels.sort();
        assert_eq!(labels, [("rsl", 1), ("sb3", 1)]);
        // x is agent-steps, not env steps.
        assert_eq!(runs[0].1.step, [1024.0, 2048.0, 3072.0, 4096.0]);
        let out = d.join("plot.png");
        plot_runs(&[a, b], &out, 0.6).unwrap();
        assert!(out.exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn one_label_of_two_trainers_is_never_merged() {
        let d = temp("dirs");
        let (a, b, c) = (
            d.join("ppo-s0/metrics.jsonl"),
            d.join("ppo-s1/metrics.jsonl"),
            d.join("other/ppo-s0/metrics.jsonl"),
        );
        write_run(&a, "sb3-ppo", 0);
        write_run(&b, "sb3-ppo", 1);
        write_run(&c, "rsl-rl-ppo", 0);
        let runs: Vec<_> = [&a, &b, &c]
            .iter()
            .map(|p| read_run(p.parent().unwrap()).unwrap())
            .collect();
        assert!(runs.iter().all(|r| r.0 == "ppo"));
        let cs = curves(&runs, |s| &s.ret, 0.0);
        let mut labels: Vec<(&str, usize)> =
            cs.iter().map(|c| (c.label.as_str(), c.seeds)).collect();
        labels.sort();
        assert_eq!(labels, [("ppo (rsl-rl-ppo)", 1), ("ppo (sb3-ppo)", 2)]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn y_ticks_are_round() {
        let (t, step) = range_ticks(-0.37, 2.91, 5);
        assert_eq!(step, 1.0);
        let labels: Vec<String> = t.iter().map(|v| fmt_tick(*v, step)).collect();
        assert_eq!(labels, ["-1", "0", "1", "2", "3"]);
        let (t, step) = range_ticks(0.1, 1.9, 5);
        let labels: Vec<String> = t.iter().map(|v| fmt_tick(*v, step)).collect();
        assert_eq!(labels, ["0", "0.5", "1.0", "1.5", "2.0"]);
        let (t, step) = range_ticks(12.0, 87.0, 5);
        let labels: Vec<String> = t.iter().map(|v| fmt_tick(*v, step)).collect();
        assert_eq!(labels, ["0", "20", "40", "60", "80", "100"]);
    }

    #[test]
    fn bootstrap_band_holds_the_mean() {
        let (m, lo, hi) = bootstrap(&[0.0, 1.0, 2.0, 3.0, 4.0]);
        assert!((m - 2.0).abs() < 1e-12);
        assert!(lo < m && m < hi && lo >= 0.0 && hi <= 4.0);
        assert_eq!(bootstrap(&[3.0]), (3.0, 3.0, 3.0));
    }
}
