//! A spectrogram as a figure that reads without the docs: a title, one panel per channel named
//! above it (the ears, or one panel for a mono sound), a frequency axis in kHz, a time axis in
//! seconds and a colour bar with the values' scale.

use super::colour::{ColourMap, INK, INK_SOFT, PAPER};
use super::field::{check_shape, paint_cells};
use super::text::{self, Align, TextStyle, Weight};
use super::{RenderError, encode, new_pixmap, paint};

/// What a spectrogram's axes and panels stand for.
#[derive(Clone, Debug)]
pub struct SpectrogramAxes<'a> {
    /// The line above the figure.
    pub title: &'a str,
    /// One name per channel, shown above its panel (e.g. `left ear`, `right ear`).
    pub channel_names: &'a [&'a str],
    /// The frequency at the top edge of the last row, Hz (row 0's bottom edge is 0 Hz).
    pub max_hz: f32,
    /// The time at the right edge of the last column, seconds (column 0 starts at 0 s).
    pub seconds: f32,
    /// The colour bar's caption: what the values are.
    pub value_label: &'a str,
}

/// Where the parts of a spectrogram figure lie, pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct SpectrogramLayout {
    pub width_px: u32,
    pub height_px: u32,
    /// Baseline of the title.
    pub title_baseline: f32,
    /// Left x of each channel's panel; all panels share `panel_top`, `panel_w`, `panel_h`.
    pub panel_x: Vec<f32>,
    pub panel_top: f32,
    pub panel_w: f32,
    pub panel_h: f32,
    /// Left x of the colour bar (its top and height are the panels').
    pub bar_x: f32,
}

const PAD: f32 = 10.0;
const TITLE_H: f32 = 24.0;
const LABEL_H: f32 = 18.0;
const AXIS_W: f32 = 38.0;
const PANEL_GAP: f32 = 22.0;
const BAR_GAP: f32 = 18.0;
const BAR_W: f32 = 12.0;
const TICKS_H: f32 = 16.0;
const AXIS_TITLE_H: f32 = 18.0;

fn tick_style() -> TextStyle {
    TextStyle::new(11.0, Weight::Regular, INK_SOFT)
}

/// Round ticks from `lo` to `hi` (steps of 1, 2, 2.5 or 5 × 10ⁿ, about five).
fn ticks(lo: f32, hi: f32) -> (f32, Vec<f32>) {
    let span = (hi - lo).max(1e-6);
    let raw = span / 5.0;
    let mag = 10f32.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step - 1e-4).ceil() as i64;
    let last = (hi / step + 1e-4).floor() as i64;
    (step, (first..=last).map(|k| k as f32 * step).collect())
}

/// A tick label with just the decimals that ticks `step` apart need (0.25 → 0.25, 0.5 → 0.5).
fn tick_text(v: f32, step: f32) -> String {
    let decimals = (0..4)
        .find(|&d| {
            let scaled = step * 10f32.powi(d);
            (scaled - scaled.round()).abs() < 1e-3
        })
        .unwrap_or(4) as usize;
    format!("{v:.decimals$}")
}

/// The layout of [`spectrogram_figure`] for `channels` panels of `rows × cols` cells.
pub fn spectrogram_layout(
    axes: &SpectrogramAxes,
    channels: usize,
    rows: usize,
    cols: usize,
    scale_px: u32,
    value_range: (f32, f32),
) -> Result<SpectrogramLayout, RenderError> {
    let s = scale_px as f32;
    let (panel_w, panel_h) = (cols as f32 * s, rows as f32 * s);
    let title_w = text::measure(axes.title, &TextStyle::new(14.0, Weight::Bold, INK))?.width_px;
    let (step, vt) = ticks(value_range.0, value_range.1);
    let mut bar_label_w = text::measure(axes.value_label, &tick_style())?.width_px;
    for &v in &vt {
        bar_label_w = bar_label_w
            .max(BAR_W + 4.0 + text::measure(&tick_text(v, step), &tick_style())?.width_px);
    }
    let x0 = PAD + AXIS_W;
    let panel_x: Vec<f32> = (0..channels)
        .map(|c| (x0 + c as f32 * (panel_w + PANEL_GAP)).round())
        .collect();
    let bar_x =
        (x0 + channels as f32 * panel_w + (channels - 1) as f32 * PANEL_GAP + BAR_GAP).round();
    let width = (bar_x + bar_label_w + PAD).max(PAD + title_w + PAD).ceil();
    let panel_top = (PAD + TITLE_H + LABEL_H).round();
    let height = (panel_top + panel_h + TICKS_H + AXIS_TITLE_H + PAD).ceil();
    Ok(SpectrogramLayout {
        width_px: width as u32,
        height_px: height as u32,
        title_baseline: PAD + 15.0,
        panel_x,
        panel_top,
        panel_w,
        panel_h,
        bar_x,
    })
}

/// A spectrogram laid out `[channel][row][col]` (rows frequency bins with row 0 the lowest,
/// columns time frames) as a figure: `axes.title` on top, one panel per channel with its name,
/// frequency ticks in kHz on the left, time ticks in seconds under every panel, and a colour
/// bar (magma over the min..max of all channels, so that panels compare) labelled with values.
pub fn spectrogram_figure(
    values: &[f32],
    channels: usize,
    rows: usize,
    cols: usize,
    scale_px: u32,
    axes: &SpectrogramAxes,
) -> Result<Vec<u8>, RenderError> {
    check_shape("spectrogram", values, &[channels, rows, cols], scale_px)?;
    if axes.channel_names.len() != channels {
        return Err(RenderError::InvalidParameter {
            what: "channel_names",
            problem: format!("{} names for {channels} channels", axes.channel_names.len()),
        });
    }
    for (what, v) in [("max_hz", axes.max_hz), ("seconds", axes.seconds)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RenderError::InvalidParameter {
                what,
                problem: format!("{v} is not a positive finite number"),
            });
        }
    }
    let lo = values.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let layout = spectrogram_layout(axes, channels, rows, cols, scale_px, (lo, hi))?;
    let mut pixmap = new_pixmap(layout.width_px as u64, layout.height_px as u64)?;
    pixmap.fill(PAPER.skia(1.0));
    let s = scale_px as usize;
    let title = TextStyle::new(14.0, Weight::Bold, INK);
    let label = TextStyle::new(12.0, Weight::Bold, INK);
    let tick = tick_style();
    text::draw(
        &mut pixmap,
        axes.title,
        PAD,
        layout.title_baseline,
        Align::Left,
        &title,
    )?;
    let top = layout.panel_top;
    let bottom = top + layout.panel_h;
    let (f_step, f_ticks) = ticks(0.0, axes.max_hz / 1000.0);
    let (t_step, t_ticks) = ticks(0.0, axes.seconds);
    for (ch, &x) in layout.panel_x.iter().enumerate() {
        let plane = &values[ch * rows * cols..(ch + 1) * rows * cols];
        paint_cells(
            &mut pixmap,
            (x as usize, top as usize),
            (rows, cols),
            s,
            |r, c| ColourMap::Magma.at((plane[(rows - 1 - r) * cols + c] - lo) / (hi - lo)),
        );
        text::draw(
            &mut pixmap,
            axes.channel_names[ch],
            x + layout.panel_w / 2.0,
            top - 6.0,
            Align::Centre,
            &label,
        )?;
        paint::line(
            &mut pixmap,
            (x, bottom + 0.5),
            (x + layout.panel_w, bottom + 0.5),
            INK,
            1.0,
            1.0,
        );
        paint::line(
            &mut pixmap,
            (x - 0.5, top),
            (x - 0.5, bottom),
            INK,
            1.0,
            1.0,
        );
        for &t in &t_ticks {
            let px = x + layout.panel_w * t / axes.seconds;
            paint::line(&mut pixmap, (px, bottom), (px, bottom + 4.0), INK, 1.0, 1.0);
            text::draw(
                &mut pixmap,
                &tick_text(t, t_step),
                px,
                bottom + 15.0,
                Align::Centre,
                &tick,
            )?;
        }
        text::draw(
            &mut pixmap,
            "time (s)",
            x + layout.panel_w / 2.0,
            bottom + TICKS_H + 13.0,
            Align::Centre,
            &tick,
        )?;
        for &f in &f_ticks {
            let py = bottom - layout.panel_h * f * 1000.0 / axes.max_hz;
            paint::line(&mut pixmap, (x - 4.0, py), (x, py), INK, 1.0, 1.0);
            if ch == 0 {
                text::draw(
                    &mut pixmap,
                    &tick_text(f, f_step),
                    x - 6.0,
                    py + 4.0,
                    Align::Right,
                    &tick,
                )?;
            }
        }
    }
    if let Some(&x) = layout.panel_x.first() {
        text::draw(&mut pixmap, "kHz", x - 6.0, top - 6.0, Align::Right, &tick)?;
    }
    // The colour bar: one row per pixel, the lowest value at the bottom.
    let rows_px = layout.panel_h.round().max(2.0) as usize;
    paint_cells(
        &mut pixmap,
        (layout.bar_x as usize, top as usize),
        (rows_px, BAR_W as usize),
        1,
        |r, _| ColourMap::Magma.at(1.0 - r as f32 / (rows_px - 1) as f32),
    );
    let (v_step, v_ticks) = ticks(lo, hi);
    for &v in &v_ticks {
        let py = bottom - layout.panel_h * (v - lo) / (hi - lo);
        let bx = layout.bar_x + BAR_W;
        paint::line(&mut pixmap, (bx, py), (bx + 3.0, py), INK, 1.0, 1.0);
        text::draw(
            &mut pixmap,
            &tick_text(v, v_step),
            bx + 5.0,
            py + 4.0,
            Align::Left,
            &tick,
        )?;
    }
    text::draw(
        &mut pixmap,
        axes.value_label,
        layout.bar_x,
        bottom + TICKS_H + 13.0,
        Align::Left,
        &tick,
    )?;
    encode(&pixmap)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes<'a>(names: &'a [&'a str]) -> SpectrogramAxes<'a> {
        SpectrogramAxes {
            title: "test sound, first second",
            channel_names: names,
            max_hz: 8125.0,
            seconds: 1.04,
            value_label: "log(1 + |STFT|)",
        }
    }

    fn decode(png: &[u8]) -> tiny_skia::Pixmap {
        tiny_skia::Pixmap::decode_png(png).expect("decodes")
    }

    fn ink_in(p: &tiny_skia::Pixmap, x0: u32, y0: u32, x1: u32, y1: u32) -> bool {
        (y0..y1).any(|y| {
            (x0..x1).any(|x| {
                let c = p.pixel(x, y).expect("in the picture");
                (c.red() as u32 + c.green() as u32 + c.blue() as u32) < 450
            })
        })
    }

    #[test]
    fn tick_labels_are_exact() {
        let (step, t) = ticks(0.0, 1.04);
        let labels: Vec<String> = t.iter().map(|&v| tick_text(v, step)).collect();
        assert_eq!(labels, ["0.00", "0.25", "0.50", "0.75", "1.00"]);
        let (step, t) = ticks(0.0, 8.125);
        let labels: Vec<String> = t.iter().map(|&v| tick_text(v, step)).collect();
        assert_eq!(labels, ["0", "2", "4", "6", "8"]);
    }

    #[test]
    fn a_mono_sound_is_one_panel_and_ears_are_two() {
        let (rows, cols, s) = (65, 26, 4);
        let mono = vec![1.0f32; rows * cols];
        let one =
            spectrogram_layout(&axes(&["sound"]), 1, rows, cols, s, (0.0, 1.0)).expect("renders");
        let two = spectrogram_layout(
            &axes(&["left ear", "right ear"]),
            2,
            rows,
            cols,
            s,
            (0.0, 1.0),
        )
        .expect("renders");
        assert_eq!(one.panel_x.len(), 1);
        assert_eq!(two.panel_x.len(), 2);
        assert!(two.width_px > one.width_px);
        let png = spectrogram_figure(&mono, 1, rows, cols, s, &axes(&["sound"])).expect("renders");
        let p = decode(&png);
        assert_eq!((p.width(), p.height()), (one.width_px, one.height_px));
        assert!(spectrogram_figure(&mono, 1, rows, cols, s, &axes(&["l", "r"])).is_err());
    }

    #[test]
    fn the_figure_has_a_title_axes_and_a_colour_bar() {
        let (rows, cols, s) = (65, 26, 4);
        let mut v = vec![0.0f32; 2 * rows * cols];
        v[..cols].fill(3.0);
        let ax = axes(&["left ear", "right ear"]);
        let l = spectrogram_layout(&ax, 2, rows, cols, s, (0.0, 3.0)).expect("renders");
        let p = decode(&spectrogram_figure(&v, 2, rows, cols, s, &ax).expect("renders"));
        // Title text in the band above the panels' names.
        assert!(ink_in(&p, 0, 0, p.width(), (l.title_baseline + 3.0) as u32));
        // Ear names above each panel.
        for &x in &l.panel_x {
            let y = l.panel_top as u32;
            assert!(ink_in(&p, x as u32, y - 16, (x + l.panel_w) as u32, y - 2));
        }
        // Frequency tick labels left of the first panel, time tick labels below.
        let (x0, top, bottom) = (
            l.panel_x[0] as u32,
            l.panel_top as u32,
            (l.panel_top + l.panel_h) as u32,
        );
        assert!(ink_in(&p, 0, top, x0 - 3, bottom));
        assert!(ink_in(
            &p,
            x0,
            bottom + 4,
            x0 + l.panel_w as u32,
            bottom + 30
        ));
        // The colour bar: bright at the top, dark at the bottom.
        let bx = l.bar_x as u32 + 6;
        let luma = |y: u32| {
            let c = p.pixel(bx, y).expect("renders");
            c.red() as u32 + c.green() as u32 + c.blue() as u32
        };
        assert!(luma(top + 1) > 500, "top of the bar is bright");
        assert!(luma(bottom - 2) < 60, "bottom of the bar is dark");
    }
}
