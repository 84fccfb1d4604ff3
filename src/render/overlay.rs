//! CPU-drawn overlay: colour bar with ticks and title, and the time stamp.

use crate::render::font::{self, text_width, GLYPH_H, LINE_H};
use crate::render::FrameSpec;

/// Fraction of the frame width reserved on the right for the colour bar.
pub(crate) const MARGIN_FRACTION: f32 = 0.18;
/// Number of labelled ticks on the colour bar.
const TICKS: usize = 5;

/// Pixel geometry of the overlay for one frame.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    /// Width of the plot area (columns `0..plot_w`); the margin follows.
    pub plot_w: u32,
    /// Integer text scale.
    pub scale: u32,
    /// Colour bar interior, `x0..x1` by `y0..y1` (top row is the high end).
    pub bar_x0: u32,
    pub bar_x1: u32,
    pub bar_y0: u32,
    pub bar_y1: u32,
    pub label_x: u32,
    pub title_y: u32,
    pub title_lines: Vec<String>,
    /// Top-left of the time stamp.
    pub time_x: u32,
    pub time_y: u32,
}

impl Layout {
    pub(crate) fn bar_is_drawable(&self) -> bool {
        self.bar_x1 > self.bar_x0 && self.bar_y1 > self.bar_y0 + 1
    }

    /// Row of the bar showing fraction `t` of the range (1 = top).
    pub(crate) fn bar_row(&self, t: f32) -> u32 {
        let h = (self.bar_y1 - self.bar_y0 - 1) as f32;
        self.bar_y0 + ((1.0 - t.clamp(0.0, 1.0)) * h).round() as u32
    }
}

/// Width of the plot area for a frame `width` pixels wide (at least 1).
pub(crate) fn plot_width(width: u32) -> u32 {
    let margin = (width as f32 * MARGIN_FRACTION).round() as u32;
    width.saturating_sub(margin).max(1)
}

/// Text colour that contrasts with `background`.
pub(crate) fn text_colour(background: [u8; 3]) -> [u8; 3] {
    let [r, g, b] = background.map(f32::from);
    if 0.299 * r + 0.587 * g + 0.114 * b > 128.0 {
        [16, 16, 16]
    } else {
        [240, 240, 240]
    }
}

/// Tick positions (fractions of the range) and their labels: "nice" values
/// (1, 2, 2.5 or 5 times a power of ten apart) inside the range.
pub(crate) fn tick_labels(range: (f32, f32)) -> Vec<(f32, String)> {
    let (lo, hi) = {
        let (a, b) = (f64::from(range.0), f64::from(range.1));
        (a.min(b), a.max(b))
    };
    let span = hi - lo;
    let fraction = |v: f64| {
        let t = ((v - f64::from(range.0)) / (f64::from(range.1) - f64::from(range.0))) as f32;
        t.clamp(0.0, 1.0)
    };
    let max_abs = lo.abs().max(hi.abs());
    if !(span > 0.0 && span.is_finite()) {
        return vec![(0.5, format_tick(lo, max_abs, max_abs.max(1e-30), false))];
    }
    let raw = span / (TICKS - 1) as f64;
    let pow = 10f64.powf(raw.log10().floor());
    let (mantissa, step) = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| (m, m * pow))
        .min_by(|a, b| {
            let da = (a.1 / raw).ln().abs();
            let db = (b.1 / raw).ln().abs();
            da.total_cmp(&db)
        })
        .unwrap_or((1.0, raw));
    let quarter = mantissa == 2.5;
    let first = (lo / step - 1e-5).ceil() as i64;
    let last = (hi / step + 1e-5).floor() as i64;
    let mut ticks: Vec<(f64, f32, String)> = (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            (v, fraction(v), format_tick(v, max_abs, step, quarter))
        })
        .collect();
    // The ends of the bar are labelled with the range's values where no tick is at them (a bar from 0 to 1380
    // would otherwise end unlabelled above its 1250).
    let end_step = step / END_LABEL_DIGITS_PER_STEP;
    for (t, v) in [(0.0f32, f64::from(range.0)), (1.0f32, f64::from(range.1))] {
        if ticks
            .iter()
            .any(|(_, f, _)| (f - t).abs() <= END_TICK_MATCH)
        {
            continue;
        }
        // A tick too near the end to leave room gives its place to the end's label.
        ticks.retain(|(_, f, _)| (f - t).abs() > END_LABEL_GAP);
        ticks.push((v, t, format_tick(v, max_abs, end_step, false)));
    }
    ticks.sort_by(|a, b| a.0.total_cmp(&b.0));
    ticks.into_iter().map(|(_, f, l)| (f, l)).collect()
}

/// A bar end gets its own label; ticks within this fraction of the bar's length of it make way (closer, the
/// labels would overlap).
const END_LABEL_GAP: f32 = 0.12;
/// A tick this near a bar end (fraction of its length) is the end's label.
const END_TICK_MATCH: f32 = 1e-3;
/// An end label shows one digit more than the ticks: its tick step is divided by this.
const END_LABEL_DIGITS_PER_STEP: f64 = 10.0;

/// Formats a tick value `v` on a scale with spacing `step`.
fn format_tick(v: f64, max_abs: f64, step: f64, quarter: bool) -> String {
    if v.abs() < step * 1e-6 {
        return "0".to_string();
    }
    let step_exp = step.log10().floor() as i32 - i32::from(quarter);
    if max_abs != 0.0 && !(1e-2..1e4).contains(&max_abs) {
        let exp = v.abs().log10().floor() as i32;
        let digits = (exp - step_exp).clamp(0, 4) as usize;
        format!("{v:.digits$e}")
    } else {
        let decimals = (-step_exp).clamp(0, 6) as usize;
        format!("{v:.decimals$}")
    }
}

/// Greedy word wrap to at most `max_chars` per line (long words are split).
fn wrap(text: &str, max_chars: usize) -> Vec<String> {
    let max_chars = max_chars.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word: Vec<char> = word.chars().collect();
        loop {
            let used = line.chars().count();
            let need = if used == 0 {
                word.len()
            } else {
                used + 1 + word.len()
            };
            if need <= max_chars {
                if used > 0 {
                    line.push(' ');
                }
                line.extend(word.iter());
                break;
            }
            if used > 0 {
                lines.push(std::mem::take(&mut line));
                continue;
            }
            let rest = word.split_off(max_chars);
            lines.push(word.iter().collect());
            word = rest;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

pub(crate) fn compute_layout(
    width: u32,
    height: u32,
    title: &str,
    labels: &[(f32, String)],
) -> Layout {
    let plot_w = plot_width(width);
    let margin = width - plot_w;
    let pad = (margin / 14).max(2);
    let bar_w = ((margin as f32 * 0.16).round() as u32).max(4);
    let bar_x0 = plot_w + pad;
    let bar_x1 = (bar_x0 + bar_w).min(width);
    let mut scale = ((height as f32 / 360.0).round() as u32).max(1);
    let label_x = |s: u32| bar_x1 + 4 * s + 1;
    let widest = |s: u32| {
        labels
            .iter()
            .map(|(_, t)| text_width(t, s))
            .max()
            .unwrap_or(0)
    };
    while scale > 1 && label_x(scale) + widest(scale) > width {
        scale -= 1;
    }
    let line_h = LINE_H * scale;
    let title_y = pad.max((height as f32 * 0.03) as u32);
    // Wrap by the title's own mean glyph width (the font is proportional).
    let mean_advance =
        (text_width(title, scale) as f32 / title.chars().count().max(1) as f32).max(1.0);
    let title_chars = ((width.saturating_sub(bar_x0 + 1) as f32 / mean_advance) as u32).max(1);
    let mut title_lines = wrap(title, title_chars as usize);
    // Keep at least ~70 % of the height for the bar on small frames.
    let max_lines = ((height as f32 * 0.3) as u32 / line_h).max(1) as usize;
    title_lines.truncate(max_lines);
    let title_end = title_y + title_lines.len() as u32 * line_h;
    let bar_y0 = title_end + line_h;
    let bar_y1 = height.saturating_sub(line_h.max((height as f32 * 0.06) as u32));
    Layout {
        plot_w,
        scale,
        bar_x0,
        bar_x1,
        bar_y0,
        bar_y1,
        label_x: label_x(scale),
        title_y,
        title_lines,
        time_x: 4 * scale + 2,
        time_y: 4 * scale + 2,
    }
}

fn fill_rect(img: &mut image::RgbaImage, x0: u32, y0: u32, x1: u32, y1: u32, c: [u8; 3]) {
    let px = image::Rgba([c[0], c[1], c[2], 255]);
    for y in y0..y1.min(img.height()) {
        for x in x0..x1.min(img.width()) {
            img.put_pixel(x, y, px);
        }
    }
}

/// Draws the margin (cleared to the background), colour bar, ticks, title
/// and the time stamp into `img`.
pub(crate) fn draw(img: &mut image::RgbaImage, spec: &FrameSpec) {
    let labels = tick_labels(spec.range);
    let lay = compute_layout(img.width(), img.height(), &spec.title, &labels);
    let fg = text_colour(spec.background);
    let s = lay.scale;
    fill_rect(
        img,
        lay.plot_w,
        0,
        img.width(),
        img.height(),
        spec.background,
    );

    for (i, line) in lay.title_lines.iter().enumerate() {
        let y = lay.title_y + i as u32 * LINE_H * s;
        font::draw_text(img, i64::from(lay.bar_x0), i64::from(y), line, s, fg);
    }

    if !spec.legend.is_empty() {
        // Swatch and label per category, from the top of the bar area down.
        let sw = GLYPH_H * s;
        for (k, (label, c)) in spec.legend.iter().enumerate() {
            let y = lay.bar_y0 + k as u32 * 2 * LINE_H * s;
            fill_rect(img, lay.bar_x0, y, lay.bar_x0 + sw, y + sw, fg);
            fill_rect(
                img,
                lay.bar_x0 + 1,
                y + 1,
                lay.bar_x0 + sw - 1,
                y + sw - 1,
                *c,
            );
            let x = i64::from(lay.bar_x0 + sw + 2 * s);
            font::draw_text(img, x, i64::from(y), label, s, fg);
        }
    } else if lay.bar_is_drawable() {
        // Frame one pixel outside the bar, then the gradient.
        fill_rect(
            img,
            lay.bar_x0 - 1,
            lay.bar_y0 - 1,
            lay.bar_x1 + 1,
            lay.bar_y1 + 1,
            fg,
        );
        let denom = (lay.bar_y1 - lay.bar_y0 - 1) as f32;
        for y in lay.bar_y0..lay.bar_y1 {
            let t = 1.0 - (y - lay.bar_y0) as f32 / denom;
            let c = spec.colour_map.sample(t);
            fill_rect(img, lay.bar_x0, y, lay.bar_x1, y + 1, c);
        }
        let tick_h = s.div_ceil(2);
        for (t, text) in &labels {
            let row = lay.bar_row(*t);
            let top = row.saturating_sub(tick_h / 2);
            fill_rect(img, lay.bar_x1, top, lay.bar_x1 + 3 * s, top + tick_h, fg);
            let y = i64::from(row) - i64::from(GLYPH_H * s / 2);
            font::draw_text(img, i64::from(lay.label_x), y, text, s, fg);
        }
    }

    font::draw_text(
        img,
        i64::from(lay.time_x),
        i64::from(lay.time_y),
        &spec.time_label,
        s,
        fg,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_splits_words_and_long_tokens() {
        assert_eq!(wrap("velocity |v| m/s", 9), vec!["velocity", "|v| m/s"]);
        assert_eq!(wrap("abcdefghij", 4), vec!["abcd", "efgh", "ij"]);
        assert!(wrap("", 5).is_empty());
    }

    #[test]
    fn tick_labels_are_readable() {
        let l: Vec<String> = tick_labels((0.0, 100.0)).into_iter().map(|x| x.1).collect();
        assert_eq!(l, ["0", "25", "50", "75", "100"]);
        let l: Vec<String> = tick_labels((0.0, 1.0)).into_iter().map(|x| x.1).collect();
        assert_eq!(l, ["0", "0.25", "0.50", "0.75", "1.00"]);
        let labels = |r| -> Vec<String> { tick_labels(r).into_iter().map(|x| x.1).collect() };
        assert_eq!(labels((0.0, 50.0)), ["0", "10", "20", "30", "40", "50"]);
        assert_eq!(
            labels((-2e-6, 2e-6)),
            ["-2e-6", "-1e-6", "0", "1e-6", "2e-6"]
        );
        assert_eq!(labels((0.0, 8e-6)), ["0", "2e-6", "4e-6", "6e-6", "8e-6"]);
        assert_eq!(
            labels((0.0, 9e-6)),
            ["0", "2.5e-6", "5.0e-6", "7.5e-6", "9.0e-6"]
        );
        // The top of a 0-1380 bar is labelled (1250 is too near to keep), the bottom's 0 is a tick already.
        assert_eq!(
            labels((0.0, 1380.0)),
            ["0", "250", "500", "750", "1000", "1380"]
        );
        assert_eq!(labels((0.0, 2.5e-3))[1], "5e-4");
        let l = tick_labels((273.0, 1800.0));
        assert!(l.iter().all(|(t, _)| (0.0..=1.0).contains(t)));
        assert_eq!(l[0].1, "273");
        assert_eq!(l[1].1, "500");
        // Reversed ranges put the low value at the top of the bar.
        let l = tick_labels((1.0, 0.0));
        assert_eq!(l[0], (1.0, "0".to_string()));
        assert_eq!(tick_labels((3.0, 3.0)), [(0.5, "3".to_string())]);
    }

    #[test]
    fn layout_fits_in_frame() {
        for (w, h) in [(320, 240), (800, 600), (1920, 1080), (64, 48), (8, 8)] {
            let labels = tick_labels((0.0, 1e-6));
            let lay = compute_layout(w, h, "velocity |v| m/s", &labels);
            assert!(lay.plot_w >= 1 && lay.plot_w <= w);
            if w >= 64 {
                assert!(lay.bar_is_drawable(), "{w}x{h}: {lay:?}");
                assert!(lay.bar_x1 <= w && lay.bar_y1 <= h);
            }
        }
    }
}
