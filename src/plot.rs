//! Minimal line plots rendered to PNG (for `splat study` resolution tables).
//!
//! A figure is a grid of [`Panel`]s; each panel has a title, two axes (linear
//! or logarithmic), a frame with tick labels and light grid lines, a legend and
//! any number of [`Series`]. Text uses the crate's 5x7 bitmap font and is drawn
//! upper-case.
//!
//! Axis ranges come from the drawable points (finite, and positive on a log
//! axis), padded by [`RANGE_PAD_FRACTION`] on each side; a single point or a
//! flat series gets a range around its value. Points that cannot be drawn (NaN,
//! infinite, or non-positive on a log axis) are skipped and break the line.

use std::path::Path;

use image::{Rgba, RgbaImage};

use crate::render::font::{draw_text, text_width, ADVANCE, GLYPH_H, LINE_H};

/// Fraction of the data span added as padding on each side of an axis range.
pub const RANGE_PAD_FRACTION: f64 = 0.05;
/// Half-width of the range of a flat linear axis, as a fraction of the
/// magnitude of its value (so that the value sits mid-panel with readable ticks).
pub const FLAT_RANGE_HALF_FRACTION: f64 = 0.1;
/// Half-width of the range of a flat linear axis whose value is 0, in data units.
pub const FLAT_ZERO_RANGE_HALF: f64 = 1.0;
/// Half-width of the range of a flat log axis, decades.
pub const FLAT_LOG_HALF_DECADES: f64 = 0.5;
/// Spans narrower than this fraction of the axis magnitude are treated as
/// flat: f64 tick labels could not tell their ticks apart.
pub const MIN_RELATIVE_SPAN: f64 = 1e-9;
/// Range of an axis without any drawable point (linear), data units.
pub const EMPTY_LINEAR_RANGE: (f64, f64) = (0.0, 1.0);
/// Range of an axis without any drawable point (log), data units.
pub const EMPTY_LOG_RANGE: (f64, f64) = (1.0, 10.0);
/// Most tick labels on an axis (more would overlap at the font size).
pub const MAX_TICKS: usize = 6;
/// Tolerance on tick indices `value / step` at the ends of a linear axis, so
/// that a tick on the range end is kept despite f64 rounding of the quotient.
pub const TICK_INDEX_TOLERANCE: f64 = 1e-9;
/// Fewest ticks from decades and 1-2-5 mantissas on a log axis before falling
/// back to linear 1-2-5 steps (a narrow log range, e.g. within one decade).
pub const MIN_LOG_TICKS: usize = 3;
/// Log ranges narrower than this, in decades, get ticks at 2 and 5 times each
/// decade as well.
pub const LOG_SUBTICK_MAX_DECADES: f64 = 2.0;
/// Tick magnitudes in `[FIXED_LABEL_MIN, FIXED_LABEL_MAX)` are labelled in
/// plain decimal notation, others in exponent notation (`3E-6`).
pub const FIXED_LABEL_MIN: f64 = 1e-2;
/// See [`FIXED_LABEL_MIN`].
pub const FIXED_LABEL_MAX: f64 = 1e4;

/// Line width, px.
pub const LINE_WIDTH: i64 = 2;
/// Marker side, px (filled square).
pub const MARKER_SIZE: i64 = 5;
/// Dash pattern of [`Style::Dashed`]: pixels drawn along the line.
pub const DASH_ON: u32 = 6;
/// Dash pattern of [`Style::Dashed`]: pixels skipped along the line.
pub const DASH_OFF: u32 = 4;
/// Tick mark length, px.
pub const TICK_LEN: i64 = 4;
/// Outer padding of a panel, px.
pub const PANEL_PAD: i64 = 8;
/// Gap between a text line and what it labels, px.
pub const TEXT_GAP: i64 = 4;
/// Inner padding of the legend box, px.
pub const LEGEND_PAD: i64 = 4;
/// Spacing of the probes along a line when choosing the legend corner, px.
pub const LEGEND_PROBE_STEP: i64 = 4;
/// Length of the line sample in the legend, px.
pub const LEGEND_SAMPLE_LEN: i64 = 20;
/// Panels at least this wide (px) and [`LARGE_TEXT_MIN_PANEL_H`] high get text
/// at font scale 2 instead of 1.
pub const LARGE_TEXT_MIN_PANEL_W: u32 = 480;
/// See [`LARGE_TEXT_MIN_PANEL_W`].
pub const LARGE_TEXT_MIN_PANEL_H: u32 = 360;

/// Background colour (white).
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Colour of text, frame and ticks.
pub const INK: [u8; 3] = [0, 0, 0];
/// Colour of the grid lines at the ticks.
pub const GRID_COLOUR: [u8; 3] = [225, 225, 225];
/// Colour of the legend frame.
pub const LEGEND_FRAME: [u8; 3] = [150, 150, 150];

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Solid line through the points.
    Line,
    /// Filled square at each point.
    Markers,
    /// Solid line and markers.
    LineMarkers,
    /// Dashed line (e.g. a reference slope).
    Dashed,
}

/// One data series of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Data points (x, y), in drawing order.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub colour: [u8; 3],
    /// Drawing style.
    pub style: Style,
}

/// An axis: label and scale.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Axis label (with units).
    pub label: String,
    /// Logarithmic (base 10) scale.
    pub log: bool,
}

/// One plot: title, axes and series.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Title drawn above the plot.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Data series.
    pub series: Vec<Series>,
}

/// Renders panels in a grid of `cols` columns, each panel_w x panel_h pixels, white background.
///
/// Panels fill the grid row by row; the image is `max(cols, 1) * panel_w` wide
/// and `max(rows, 1) * panel_h` high.
pub fn render_panels(panels: &[Panel], cols: usize, panel_w: u32, panel_h: u32) -> RgbaImage {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let width = panel_w.saturating_mul(u32::try_from(cols).unwrap_or(u32::MAX));
    let height = panel_h.saturating_mul(u32::try_from(rows).unwrap_or(u32::MAX));
    let mut img = RgbaImage::from_pixel(width, height, rgba(BACKGROUND));
    for (k, panel) in panels.iter().enumerate() {
        let ox = i64::from(panel_w) * (k % cols) as i64;
        let oy = i64::from(panel_h) * (k / cols) as i64;
        draw_panel(&mut img, panel, ox, oy, panel_w, panel_h);
    }
    img
}

/// Writes `img` as a PNG, whole or not at all (temporary file in the same
/// folder, then renamed); missing parent folders are created.
pub fn save_plot(img: &RgbaImage, path: &Path) -> std::io::Result<()> {
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgba8,
        )
        .map_err(std::io::Error::other)?;
    crate::snapshot::write_atomic(path, &bytes)
}

fn rgba(c: [u8; 3]) -> Rgba<u8> {
    Rgba([c[0], c[1], c[2], 255])
}

/// Text as drawn: upper-case, micro signs as `U`, degree signs as `O`.
fn display_text(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '\u{00b5}' | '\u{03bc}' => 'U',
            '\u{00b0}' => 'O',
            other => other.to_ascii_uppercase(),
        })
        .collect()
}

/// `text` shortened (with a trailing `.`) to fit `max_w` pixels at `scale`.
fn fit_text(text: &str, max_w: i64, scale: u32) -> String {
    let per_char = i64::from(ADVANCE * scale);
    let max_chars = usize::try_from((max_w + i64::from(scale)) / per_char.max(1)).unwrap_or(0);
    let n = text.chars().count();
    if n <= max_chars {
        text.to_string()
    } else if max_chars == 0 {
        String::new()
    } else {
        let mut s: String = text.chars().take(max_chars - 1).collect();
        s.push('.');
        s
    }
}

/// Axis-aligned pixel rectangle, inclusive of `x0, y0`, exclusive of `x1, y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Rect {
    x0: i64,
    y0: i64,
    x1: i64,
    y1: i64,
}

impl Rect {
    fn contains(&self, x: i64, y: i64) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
}

/// Pixel painter clipped to a rectangle (and to the image).
struct Canvas<'a> {
    img: &'a mut RgbaImage,
    clip: Rect,
}

impl Canvas<'_> {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        let (w, h) = (i64::from(self.img.width()), i64::from(self.img.height()));
        if self.clip.contains(x, y) && x >= 0 && y >= 0 && x < w && y < h {
            self.img.put_pixel(x as u32, y as u32, rgba(c));
        }
    }

    fn fill(&mut self, r: Rect, c: [u8; 3]) {
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.put(x, y, c);
            }
        }
    }

    fn outline(&mut self, r: Rect, c: [u8; 3]) {
        for x in r.x0..r.x1 {
            self.put(x, r.y0, c);
            self.put(x, r.y1 - 1, c);
        }
        for y in r.y0..r.y1 {
            self.put(r.x0, y, c);
            self.put(r.x1 - 1, y, c);
        }
    }

    fn marker(&mut self, x: i64, y: i64, c: [u8; 3]) {
        let h = MARKER_SIZE / 2;
        self.fill(
            Rect {
                x0: x - h,
                y0: y - h,
                x1: x - h + MARKER_SIZE,
                y1: y - h + MARKER_SIZE,
            },
            c,
        );
    }

    /// Bresenham line `LINE_WIDTH` px wide (thickened across the major axis).
    /// With a dash pattern, `phase` counts the pixels along the polyline so
    /// that dashes continue across its segments.
    fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3], dashed: bool, phase: &mut u32) {
        let (mut x, mut y) = a;
        let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
        let (sx, sy) = (
            if a.0 < b.0 { 1 } else { -1 },
            if a.1 < b.1 { 1 } else { -1 },
        );
        let x_major = dx >= -dy;
        let mut err = dx + dy;
        loop {
            let on = !dashed || *phase % (DASH_ON + DASH_OFF) < DASH_ON;
            if on {
                for w in 0..LINE_WIDTH {
                    if x_major {
                        self.put(x, y + w, c);
                    } else {
                        self.put(x + w, y, c);
                    }
                }
            }
            *phase = phase.wrapping_add(1);
            if (x, y) == b {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
}

/// A tick: data value and label.
#[derive(Clone, Debug, PartialEq)]
struct Tick {
    value: f64,
    label: String,
}

/// Transform of an axis: data value -> scale coordinate (log10 on log axes).
fn to_scale(v: f64, log: bool) -> f64 {
    if log {
        v.log10()
    } else {
        v
    }
}

fn from_scale(s: f64, log: bool) -> f64 {
    if log {
        10f64.powf(s)
    } else {
        s
    }
}

/// Whether `v` can be drawn on an axis.
fn drawable(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// Padded axis range, in data units, from the drawable values.
fn axis_range(values: &[f64], log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        let s = to_scale(v, log);
        if s.is_finite() {
            lo = lo.min(s);
            hi = hi.max(s);
        }
    }
    if lo > hi {
        return if log {
            EMPTY_LOG_RANGE
        } else {
            EMPTY_LINEAR_RANGE
        };
    }
    let magnitude = lo.abs().max(hi.abs());
    if hi - lo <= MIN_RELATIVE_SPAN * magnitude {
        let mid = 0.5 * (lo + hi);
        let half = if log {
            FLAT_LOG_HALF_DECADES
        } else if mid != 0.0 {
            FLAT_RANGE_HALF_FRACTION * mid.abs()
        } else {
            FLAT_ZERO_RANGE_HALF
        };
        lo = mid - half;
        hi = mid + half;
    }
    let pad = RANGE_PAD_FRACTION * (hi - lo);
    let (lo, hi) = (from_scale(lo - pad, log), from_scale(hi + pad, log));
    if lo.is_finite() && hi.is_finite() && hi > lo {
        (lo, hi)
    } else if log {
        EMPTY_LOG_RANGE
    } else {
        EMPTY_LINEAR_RANGE
    }
}

/// `m * 10^e` with exact small powers.
fn mantissa_pow10(m: f64, e: i32) -> f64 {
    if e >= 0 {
        m * 10f64.powi(e)
    } else {
        m / 10f64.powi(-e)
    }
}

/// Label of a tick value `v` whose last significant digit is at `10^digit_exp`.
fn tick_label(v: f64, digit_exp: i32, scientific: bool) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    let s = if scientific {
        let e = v.abs().log10().floor() as i32;
        let digits = usize::try_from(e - digit_exp).unwrap_or(0);
        format!("{v:.digits$e}")
    } else {
        let decimals = usize::try_from(-digit_exp).unwrap_or(0);
        format!("{v:.decimals$}")
    };
    display_text(&s)
}

fn use_scientific(values: &[f64]) -> bool {
    values
        .iter()
        .any(|v| *v != 0.0 && !(FIXED_LABEL_MIN..FIXED_LABEL_MAX).contains(&v.abs()))
}

/// Linear ticks at multiples of the smallest 1-2-5 step giving at most
/// [`MAX_TICKS`] ticks in `[lo, hi]`.
fn linear_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return Vec::new();
    }
    let index_range = |step: f64| {
        (
            (lo / step - TICK_INDEX_TOLERANCE).ceil(),
            (hi / step + TICK_INDEX_TOLERANCE).floor(),
        )
    };
    let mut exp = span.log10().floor() as i32 - 1;
    let (mantissa, digit_exp) = 'search: loop {
        for m in [1.0, 2.0, 5.0] {
            let (first, last) = index_range(mantissa_pow10(m, exp));
            if last - first + 1.0 <= MAX_TICKS as f64 {
                break 'search (m, exp);
            }
        }
        exp += 1;
    };
    let (first, last) = index_range(mantissa_pow10(mantissa, digit_exp));
    // i * m is an exact integer, so each value is correctly rounded.
    let values: Vec<f64> = (first as i64..=last as i64)
        .map(|i| mantissa_pow10(i as f64 * mantissa, digit_exp))
        .collect();
    let scientific = use_scientific(&values);
    values
        .iter()
        .map(|&v| Tick {
            value: v,
            label: tick_label(v, digit_exp, scientific),
        })
        .collect()
}

/// Log ticks: decades (thinned to at most [`MAX_TICKS`]); when the range is
/// under [`LOG_SUBTICK_MAX_DECADES`] or holds fewer than [`MIN_LOG_TICKS`]
/// decades, also 2 and 5 times each decade (or 3 times, where 1-2-5 would give
/// more than [`MAX_TICKS`]); linear 1-2-5 ticks when even 1-2-5 gives fewer
/// than [`MIN_LOG_TICKS`] (a range within one decade).
fn log_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    if !(lo.is_finite() && hi.is_finite()) || lo <= 0.0 || hi <= lo {
        return Vec::new();
    }
    let (llo, lhi) = (lo.log10(), hi.log10());
    let (e0, e1) = (llo.floor() as i32, lhi.ceil() as i32);
    let in_range = |mantissas: &[f64]| -> Vec<(f64, i32)> {
        let mut out = Vec::new();
        for e in e0..=e1 {
            for &m in mantissas {
                let v = mantissa_pow10(m, e);
                if v >= lo && v <= hi {
                    out.push((v, e));
                }
            }
        }
        out
    };
    let decades = in_range(&[1.0]);
    let values = if lhi - llo < LOG_SUBTICK_MAX_DECADES || decades.len() < MIN_LOG_TICKS {
        let one_two_five = in_range(&[1.0, 2.0, 5.0]);
        let one_three = in_range(&[1.0, 3.0]);
        if one_two_five.len() < MIN_LOG_TICKS {
            return linear_ticks(lo, hi);
        } else if one_two_five.len() <= MAX_TICKS {
            one_two_five
        } else if one_three.len() <= MAX_TICKS {
            one_three
        } else {
            decades
        }
    } else {
        // Keep every `stride`-th decade, aligned on multiples of the stride
        // (1E-12, 1E-9, ...) when that leaves at least two.
        let stride = decades.len().div_ceil(MAX_TICKS).max(1);
        let stride_i32 = i32::try_from(stride).unwrap_or(i32::MAX);
        let aligned: Vec<(f64, i32)> = decades
            .iter()
            .copied()
            .filter(|&(_, e)| e.rem_euclid(stride_i32) == 0)
            .collect();
        if aligned.len() >= 2 {
            aligned
        } else {
            decades.into_iter().step_by(stride).collect()
        }
    };
    let scientific = use_scientific(&values.iter().map(|v| v.0).collect::<Vec<_>>());
    values
        .into_iter()
        .map(|(v, e)| Tick {
            value: v,
            label: tick_label(v, e, scientific),
        })
        .collect()
}

fn axis_ticks(lo: f64, hi: f64, log: bool) -> Vec<Tick> {
    if log {
        log_ticks(lo, hi)
    } else {
        linear_ticks(lo, hi)
    }
}

/// Font scale for a panel size.
fn text_scale(panel_w: u32, panel_h: u32) -> u32 {
    if panel_w >= LARGE_TEXT_MIN_PANEL_W && panel_h >= LARGE_TEXT_MIN_PANEL_H {
        2
    } else {
        1
    }
}

/// Where the parts of a panel go.
struct Layout {
    scale: u32,
    /// The data area (inside the frame).
    plot: Rect,
    /// The legend box, if there are series.
    legend: Option<Rect>,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x_ticks: Vec<Tick>,
    y_ticks: Vec<Tick>,
}

impl Layout {
    /// Pixel position of a data point (unclipped, clamped near the plot area).
    fn to_px(&self, x: f64, y: f64, panel: &Panel) -> (i64, i64) {
        let frac = |v: f64, r: (f64, f64), log: bool| {
            let (a, b) = (to_scale(r.0, log), to_scale(r.1, log));
            (to_scale(v, log) - a) / (b - a)
        };
        let fx = frac(x, self.x_range, panel.x.log);
        let fy = frac(y, self.y_range, panel.y.log);
        let p = self.plot;
        let w = (p.x1 - 1 - p.x0) as f64;
        let h = (p.y1 - 1 - p.y0) as f64;
        // Clamp one plot size beyond the frame: keeps Bresenham loops short.
        let px = (p.x0 as f64 + fx * w).clamp((p.x0 as f64) - w, (p.x1 as f64) + w);
        let py = (p.y1 as f64 - 1.0 - fy * h).clamp((p.y0 as f64) - h, (p.y1 as f64) + h);
        (px.round() as i64, py.round() as i64)
    }

    /// The legend box of size `w` x `h` in the plot corner that covers the
    /// fewest data (points and samples along the lines, every
    /// [`LEGEND_PROBE_STEP`] px); on a tie: top right, top left, bottom right,
    /// bottom left.
    fn legend_corner(&self, panel: &Panel, w: i64, h: i64) -> Rect {
        let p = self.plot;
        let (left, right) = (p.x0 + 1 + TEXT_GAP, p.x1 - 1 - TEXT_GAP - w);
        let (top, bottom) = (p.y0 + 1 + TEXT_GAP, p.y1 - 1 - TEXT_GAP - h);
        let corners = [(right, top), (left, top), (right, bottom), (left, bottom)];
        let rects = corners.map(|(x0, y0)| Rect {
            x0,
            y0,
            x1: x0 + w,
            y1: y0 + h,
        });
        let mut hits = [0usize; 4];
        let mut probe = |x: i64, y: i64| {
            for (k, r) in rects.iter().enumerate() {
                if r.contains(x, y) {
                    hits[k] += 1;
                }
            }
        };
        for series in &panel.series {
            let with_line = series.style != Style::Markers;
            let mut prev: Option<(i64, i64)> = None;
            for &(x, y) in &series.points {
                if !(drawable(x, panel.x.log) && drawable(y, panel.y.log)) {
                    prev = None;
                    continue;
                }
                let b = self.to_px(x, y, panel);
                probe(b.0, b.1);
                if let (true, Some(a)) = (with_line, prev) {
                    let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()) / LEGEND_PROBE_STEP;
                    for k in 1..n {
                        let t = k as f64 / n as f64;
                        probe(
                            a.0 + ((b.0 - a.0) as f64 * t).round() as i64,
                            a.1 + ((b.1 - a.1) as f64 * t).round() as i64,
                        );
                    }
                }
                prev = Some(b);
            }
        }
        let best = (0..rects.len()).min_by_key(|&k| (hits[k], k)).unwrap_or(0);
        rects[best]
    }
}

fn layout(panel: &Panel, ox: i64, oy: i64, panel_w: u32, panel_h: u32) -> Layout {
    let scale = text_scale(panel_w, panel_h);
    let s = i64::from(scale);
    let line_h = i64::from(LINE_H) * s;
    let glyph_h = i64::from(GLYPH_H) * s;

    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for series in &panel.series {
        for &(x, y) in &series.points {
            if drawable(x, panel.x.log) && drawable(y, panel.y.log) {
                xs.push(x);
                ys.push(y);
            }
        }
    }
    let x_range = axis_range(&xs, panel.x.log);
    let y_range = axis_range(&ys, panel.y.log);
    let x_ticks = axis_ticks(x_range.0, x_range.1, panel.x.log);
    let y_ticks = axis_ticks(y_range.0, y_range.1, panel.y.log);
    let y_label_w = y_ticks
        .iter()
        .map(|t| i64::from(text_width(&t.label, scale)))
        .max()
        .unwrap_or(0);

    let (pw, ph) = (i64::from(panel_w), i64::from(panel_h));
    let x0 = ox + PANEL_PAD + glyph_h + TEXT_GAP + y_label_w + TEXT_GAP + TICK_LEN;
    let x1 = (ox + pw - PANEL_PAD - text_width("0000", scale) as i64 / 2).max(x0 + 1);
    let y0 = oy + PANEL_PAD + line_h + TEXT_GAP;
    let y1 = (oy + ph - PANEL_PAD - line_h - TEXT_GAP - line_h - TICK_LEN).max(y0 + 1);
    let plot = Rect { x0, y0, x1, y1 };

    let legend = if panel.series.is_empty() {
        None
    } else {
        let max_label_w = (plot.x1 - plot.x0) - 2 * LEGEND_PAD - LEGEND_SAMPLE_LEN - TEXT_GAP - 2;
        let label_w = panel
            .series
            .iter()
            .map(|se| {
                let t = fit_text(&display_text(&se.label), max_label_w, scale);
                i64::from(text_width(&t, scale))
            })
            .max()
            .unwrap_or(0);
        let w = 2 * LEGEND_PAD + LEGEND_SAMPLE_LEN + TEXT_GAP + label_w;
        let h = 2 * LEGEND_PAD + line_h * panel.series.len() as i64 - (line_h - glyph_h);
        Some((w, h))
    };
    let mut lay = Layout {
        scale,
        plot,
        legend: None,
        x_range,
        y_range,
        x_ticks,
        y_ticks,
    };
    if let Some((w, h)) = legend {
        lay.legend = Some(lay.legend_corner(panel, w, h));
    }
    lay
}

/// Draws `text` rotated 90 degrees counter-clockwise (reading upwards) with
/// the top-left corner of its bounding box at (`x`, `y`).
fn draw_text_vertical(canvas: &mut Canvas, x: i64, y: i64, text: &str, scale: u32, c: [u8; 3]) {
    let w = text_width(text, scale);
    let h = GLYPH_H * scale;
    if w == 0 {
        return;
    }
    let mut tmp = RgbaImage::from_pixel(w, h, Rgba([0, 0, 0, 0]));
    draw_text(&mut tmp, 0, 0, text, scale, c);
    for (tx, ty, p) in tmp.enumerate_pixels() {
        if p.0[3] != 0 {
            canvas.put(x + i64::from(ty), y + i64::from(w - 1 - tx), c);
        }
    }
}

fn draw_panel(img: &mut RgbaImage, panel: &Panel, ox: i64, oy: i64, panel_w: u32, panel_h: u32) {
    let lay = layout(panel, ox, oy, panel_w, panel_h);
    let scale = lay.scale;
    let s = i64::from(scale);
    let line_h = i64::from(LINE_H) * s;
    let glyph_h = i64::from(GLYPH_H) * s;
    let plot = lay.plot;
    let panel_rect = Rect {
        x0: ox,
        y0: oy,
        x1: ox + i64::from(panel_w),
        y1: oy + i64::from(panel_h),
    };
    let inner_w = i64::from(panel_w) - 2 * PANEL_PAD;

    // Grid lines and ticks.
    let mut canvas = Canvas {
        img: &mut *img,
        clip: panel_rect,
    };
    for t in &lay.x_ticks {
        let (px, _) = lay.to_px(t.value, lay.y_range.0, panel);
        for y in plot.y0 + 1..plot.y1 - 1 {
            canvas.put(px, y, GRID_COLOUR);
        }
        for y in plot.y1..plot.y1 + TICK_LEN {
            canvas.put(px, y, INK);
        }
    }
    for t in &lay.y_ticks {
        let (_, py) = lay.to_px(lay.x_range.0, t.value, panel);
        for x in plot.x0 + 1..plot.x1 - 1 {
            canvas.put(x, py, GRID_COLOUR);
        }
        for x in plot.x0 - TICK_LEN..plot.x0 {
            canvas.put(x, py, INK);
        }
    }

    // Series, clipped to the inside of the frame.
    let mut canvas = Canvas {
        img: &mut *img,
        clip: Rect {
            x0: plot.x0 + 1,
            y0: plot.y0 + 1,
            x1: plot.x1 - 1,
            y1: plot.y1 - 1,
        },
    };
    for series in &panel.series {
        let with_line = matches!(
            series.style,
            Style::Line | Style::LineMarkers | Style::Dashed
        );
        let with_markers = matches!(series.style, Style::Markers | Style::LineMarkers);
        let dashed = series.style == Style::Dashed;
        let mut prev: Option<(i64, i64)> = None;
        let mut phase = 0u32;
        for &(x, y) in &series.points {
            if !(drawable(x, panel.x.log) && drawable(y, panel.y.log)) {
                prev = None;
                phase = 0;
                continue;
            }
            let p = lay.to_px(x, y, panel);
            if with_line {
                match prev {
                    Some(a) => canvas.line(a, p, series.colour, dashed, &mut phase),
                    None => canvas.line(p, p, series.colour, dashed, &mut phase),
                }
            }
            if with_markers {
                canvas.marker(p.0, p.1, series.colour);
            }
            prev = Some(p);
        }
    }

    // Frame, tick labels, title, axis labels.
    let mut canvas = Canvas {
        img: &mut *img,
        clip: panel_rect,
    };
    canvas.outline(plot, INK);
    for t in &lay.x_ticks {
        let (px, _) = lay.to_px(t.value, lay.y_range.0, panel);
        let w = i64::from(text_width(&t.label, scale));
        draw_text(
            img,
            px - w / 2,
            plot.y1 + TICK_LEN + TEXT_GAP,
            &t.label,
            scale,
            INK,
        );
    }
    for t in &lay.y_ticks {
        let (_, py) = lay.to_px(lay.x_range.0, t.value, panel);
        let w = i64::from(text_width(&t.label, scale));
        draw_text(
            img,
            plot.x0 - TICK_LEN - TEXT_GAP - w,
            py - glyph_h / 2,
            &t.label,
            scale,
            INK,
        );
    }
    let title = fit_text(&display_text(&panel.title), inner_w, scale);
    let tw = i64::from(text_width(&title, scale));
    draw_text(
        img,
        ox + PANEL_PAD + (inner_w - tw).max(0) / 2,
        oy + PANEL_PAD,
        &title,
        scale,
        INK,
    );
    let xl = fit_text(&display_text(&panel.x.label), plot.x1 - plot.x0, scale);
    let xw = i64::from(text_width(&xl, scale));
    draw_text(
        img,
        plot.x0 + (plot.x1 - plot.x0 - xw).max(0) / 2,
        oy + i64::from(panel_h) - PANEL_PAD - line_h + (line_h - glyph_h),
        &xl,
        scale,
        INK,
    );
    let yl = fit_text(&display_text(&panel.y.label), plot.y1 - plot.y0, scale);
    let yw = i64::from(text_width(&yl, scale));
    let mut canvas = Canvas {
        img: &mut *img,
        clip: panel_rect,
    };
    draw_text_vertical(
        &mut canvas,
        ox + PANEL_PAD,
        plot.y0 + (plot.y1 - plot.y0 - yw).max(0) / 2,
        &yl,
        scale,
        INK,
    );

    // Legend.
    if let Some(box_rect) = lay.legend {
        canvas.fill(box_rect, BACKGROUND);
        canvas.outline(box_rect, LEGEND_FRAME);
        let label_max_w = box_rect.x1 - box_rect.x0 - 2 * LEGEND_PAD - LEGEND_SAMPLE_LEN - TEXT_GAP;
        for (k, series) in panel.series.iter().enumerate() {
            let ty = box_rect.y0 + LEGEND_PAD + line_h * k as i64;
            let sx0 = box_rect.x0 + LEGEND_PAD;
            let sx1 = sx0 + LEGEND_SAMPLE_LEN - 1;
            let cy = ty + glyph_h / 2;
            let mut phase = 0;
            match series.style {
                Style::Line => canvas.line((sx0, cy), (sx1, cy), series.colour, false, &mut phase),
                Style::Dashed => canvas.line((sx0, cy), (sx1, cy), series.colour, true, &mut phase),
                Style::Markers => canvas.marker((sx0 + sx1) / 2, cy, series.colour),
                Style::LineMarkers => {
                    canvas.line((sx0, cy), (sx1, cy), series.colour, false, &mut phase);
                    canvas.marker((sx0 + sx1) / 2, cy, series.colour);
                }
            }
            let label = fit_text(&display_text(&series.label), label_max_w, scale);
            draw_text(canvas.img, sx1 + 1 + TEXT_GAP, ty, &label, scale, INK);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::font::glyph;

    /// Test panel size, px.
    const W: u32 = 400;
    /// Test panel size, px.
    const H: u32 = 300;
    const RED: [u8; 3] = [200, 30, 30];
    const BLUE: [u8; 3] = [30, 60, 210];
    const GREEN: [u8; 3] = [20, 160, 40];
    const ORANGE: [u8; 3] = [240, 140, 10];

    fn series(label: &str, points: Vec<(f64, f64)>, colour: [u8; 3], style: Style) -> Series {
        Series {
            label: label.to_string(),
            points,
            colour,
            style,
        }
    }

    fn panel(title: &str, log: bool, series: Vec<Series>) -> Panel {
        Panel {
            title: title.to_string(),
            x: Axis {
                label: "dx (µm)".to_string(),
                log,
            },
            y: Axis {
                label: "error".to_string(),
                log,
            },
            series,
        }
    }

    fn log_panel() -> Panel {
        let dx = [1e-6, 2e-6, 4e-6, 8e-6];
        panel(
            "Convergence",
            true,
            vec![
                series(
                    "spread error",
                    dx.iter()
                        .map(|&h| (h, 3e3 * h * h * (1.0 + 1e5 * h)))
                        .collect(),
                    RED,
                    Style::LineMarkers,
                ),
                series(
                    "order 2",
                    dx.iter().map(|&h| (h, 2e3 * h * h)).collect(),
                    BLUE,
                    Style::Dashed,
                ),
            ],
        )
    }

    fn linear_panel() -> Panel {
        panel(
            "Spread factor vs time",
            false,
            vec![
                series(
                    "xi(t)",
                    (0..50)
                        .map(|i| (i as f64 * 0.1, 1.0 + (i as f64 * 0.1).sqrt()))
                        .collect(),
                    GREEN,
                    Style::Line,
                ),
                series(
                    "reference",
                    vec![(0.5, 1.5), (2.0, 2.2), (4.0, 3.0)],
                    ORANGE,
                    Style::Markers,
                ),
            ],
        )
    }

    /// Pixels of colour `c` inside `r`, excluding `skip`.
    fn count(img: &RgbaImage, r: Rect, skip: Option<Rect>, c: [u8; 3]) -> usize {
        let mut n = 0;
        for y in r.y0.max(0)..r.y1.min(i64::from(img.height())) {
            for x in r.x0.max(0)..r.x1.min(i64::from(img.width())) {
                if skip.is_some_and(|s| s.contains(x, y)) {
                    continue;
                }
                if img.get_pixel(x as u32, y as u32).0 == rgba(c).0 {
                    n += 1;
                }
            }
        }
        n
    }

    #[test]
    fn two_panels_render_every_series_in_its_data_area() {
        let panels = [log_panel(), linear_panel()];
        let img = render_panels(&panels, 2, W, H);
        assert_eq!((img.width(), img.height()), (2 * W, H));
        for (k, (p, colours)) in panels
            .iter()
            .zip([[RED, BLUE], [GREEN, ORANGE]])
            .enumerate()
        {
            let lay = layout(p, i64::from(W) * k as i64, 0, W, H);
            for c in colours {
                let n = count(&img, lay.plot, lay.legend, c);
                assert!(n > 20, "panel {k} colour {c:?}: {n} pixels");
            }
            // The legend lists the series too.
            let legend = lay.legend.expect("legend");
            for c in colours {
                assert!(count(&img, legend, None, c) > 0);
            }
        }
        // No series colour leaks into the other panel.
        let left = layout(&panels[0], 0, 0, W, H);
        assert_eq!(count(&img, left.plot, None, GREEN), 0);
        // Text is drawn (title above the plot area).
        let title_band = Rect {
            x0: 0,
            y0: 0,
            x1: i64::from(W),
            y1: left.plot.y0,
        };
        assert!(count(&img, title_band, None, INK) > 30);

        let stacked = render_panels(&panels, 1, W, H);
        assert_eq!((stacked.width(), stacked.height()), (W, 2 * H));
        let three = render_panels(&[log_panel(), linear_panel(), log_panel()], 2, W, H);
        assert_eq!((three.width(), three.height()), (2 * W, 2 * H));
    }

    #[test]
    fn legend_goes_to_the_emptiest_corner() {
        let rising = panel(
            "rising",
            false,
            vec![series(
                "y = x",
                vec![(0.0, 0.0), (1.0, 1.0)],
                RED,
                Style::Line,
            )],
        );
        let lay = layout(&rising, 0, 0, W, H);
        let legend = lay.legend.expect("legend");
        let (cx, cy) = (
            (lay.plot.x0 + lay.plot.x1) / 2,
            (lay.plot.y0 + lay.plot.y1) / 2,
        );
        assert!(legend.x1 < cx && legend.y1 < cy, "{legend:?} not top left");
        let img = render_panels(&[rising], 1, W, H);
        // The whole line is visible: red pixels all along the diagonal.
        assert!(count(&img, lay.plot, Some(legend), RED) > (lay.plot.x1 - lay.plot.x0) as usize);

        let falling = panel(
            "falling",
            false,
            vec![series(
                "y = -x",
                vec![(0.0, 1.0), (1.0, 0.0)],
                RED,
                Style::Line,
            )],
        );
        let lay = layout(&falling, 0, 0, W, H);
        let legend = lay.legend.expect("legend");
        assert!(legend.x0 > cx && legend.y1 < cy, "{legend:?} not top right");
    }

    #[test]
    fn dashed_line_is_about_sixty_percent_of_a_solid_one() {
        let pts = vec![(0.0, 1.0), (1.0, 1.0), (2.0, 1.0)];
        let solid = panel("s", false, vec![series("a", pts.clone(), RED, Style::Line)]);
        let dashed = panel("d", false, vec![series("a", pts, RED, Style::Dashed)]);
        let lay = layout(&solid, 0, 0, W, H);
        let n_solid = count(&render_panels(&[solid], 1, W, H), lay.plot, lay.legend, RED);
        let n_dashed = count(
            &render_panels(&[dashed], 1, W, H),
            lay.plot,
            lay.legend,
            RED,
        );
        let expect = f64::from(DASH_ON) / f64::from(DASH_ON + DASH_OFF);
        let ratio = n_dashed as f64 / n_solid as f64;
        assert!(n_solid > 100, "{n_solid}");
        assert!((ratio - expect).abs() < 0.05, "ratio {ratio}");
    }

    #[test]
    fn degenerate_panels_render_without_panic() {
        let empty = panel("empty", true, vec![]);
        let nan = panel(
            "nan",
            false,
            vec![series(
                "bad",
                vec![(f64::NAN, 1.0), (1.0, f64::INFINITY), (f64::NAN, f64::NAN)],
                RED,
                Style::LineMarkers,
            )],
        );
        let non_positive_log = panel(
            "log",
            true,
            vec![series(
                "neg",
                vec![(-1.0, 2.0), (0.0, 3.0)],
                BLUE,
                Style::Line,
            )],
        );
        let single = panel(
            "one",
            true,
            vec![series("p", vec![(3e-6, 5e-3)], GREEN, Style::Markers)],
        );
        let flat = panel(
            "flat",
            false,
            vec![series(
                "f",
                vec![(0.0, 0.0), (0.0, 0.0)],
                ORANGE,
                Style::LineMarkers,
            )],
        );
        let panels = [empty, nan, non_positive_log, single, flat];
        let img = render_panels(&panels, 3, W, H);
        assert_eq!((img.width(), img.height()), (3 * W, 2 * H));
        for (k, p) in panels.iter().enumerate().take(3) {
            let lay = layout(p, i64::from(W) * k as i64, 0, W, H);
            assert_eq!(count(&img, lay.plot, lay.legend, RED), 0);
            assert_eq!(count(&img, lay.plot, lay.legend, BLUE), 0);
        }
        // A single point or a flat series lands mid-plot.
        for (k, c) in [(3usize, GREEN), (4, ORANGE)] {
            let (ox, oy) = (i64::from(W) * (k % 3) as i64, i64::from(H) * (k / 3) as i64);
            let lay = layout(&panels[k], ox, oy, W, H);
            let (cx, cy) = (
                (lay.plot.x0 + lay.plot.x1) / 2,
                (lay.plot.y0 + lay.plot.y1) / 2,
            );
            let centre = Rect {
                x0: cx - 3,
                y0: cy - 3,
                x1: cx + 4,
                y1: cy + 4,
            };
            assert!(count(&img, centre, None, c) > 0, "panel {k}");
        }
        // Zero-sized and zero-panel requests.
        let none = render_panels(&[], 0, W, H);
        assert_eq!((none.width(), none.height()), (W, H));
        let _ = render_panels(&panels, 2, 10, 10);
        let _ = render_panels(&panels, 2, 0, 0);
    }

    fn labels(t: &[Tick]) -> Vec<&str> {
        t.iter().map(|t| t.label.as_str()).collect()
    }

    fn assert_readable(t: &[Tick], lo: f64, hi: f64) {
        let question = glyph('?');
        for (k, tick) in t.iter().enumerate() {
            let tol = 1e-9 * (hi - lo);
            assert!(
                tick.value >= lo - tol && tick.value <= hi + tol,
                "{tick:?} outside"
            );
            assert!(tick.label.chars().all(|c| glyph(c) != question), "{tick:?}");
            assert!(tick.label.len() <= 8, "{tick:?} too long");
            if k > 0 {
                assert!(tick.value > t[k - 1].value);
                assert_ne!(tick.label, t[k - 1].label);
            }
        }
    }

    #[test]
    fn ticks_are_readable() {
        let t = axis_ticks(3e-6, 6e-6, true);
        assert_eq!(labels(&t), ["3E-6", "4E-6", "5E-6", "6E-6"]);
        assert_readable(&t, 3e-6, 6e-6);

        let t = axis_ticks(0.0, 1.0, false);
        assert_eq!(labels(&t), ["0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        assert_readable(&t, 0.0, 1.0);

        let t = axis_ticks(1e-6, 1e-3, true);
        assert_eq!(labels(&t), ["1E-6", "1E-5", "1E-4", "1E-3"]);

        // Under two decades: 1-2-5.
        let t = axis_ticks(8e-7, 4e-5, true);
        assert_eq!(labels(&t), ["1E-6", "2E-6", "5E-6", "1E-5", "2E-5"]);
        let t = axis_ticks(0.9, 60.0, true);
        assert_eq!(labels(&t), ["1", "2", "5", "10", "20", "50"]);

        // Two to three decades holding only two decades: 1-3 steps where 1-2-5
        // would give too many.
        let t = axis_ticks(3.3e-10, 8.6e-8, true);
        assert_eq!(labels(&t), ["1E-9", "3E-9", "1E-8", "3E-8"]);
        let t = axis_ticks(2e-7, 5e-5, true);
        assert_eq!(labels(&t), ["3E-7", "1E-6", "3E-6", "1E-5", "3E-5"]);

        // Many decades are thinned.
        let t = axis_ticks(1e-12, 1e3, true);
        assert!(t.len() >= 2 && t.len() <= MAX_TICKS, "{:?}", labels(&t));
        assert_readable(&t, 1e-12, 1e3);

        for (lo, hi) in [
            (-0.05, 1.05),
            (1.2e-5, 4.7e-5),
            (-3.0, 250.0),
            (1450.0, 1530.0),
            (0.97, 1.03),
        ] {
            let t = axis_ticks(lo, hi, false);
            assert!(
                t.len() >= 3 && t.len() <= MAX_TICKS,
                "{lo}..{hi}: {:?}",
                labels(&t)
            );
            assert_readable(&t, lo, hi);
        }
        let t = axis_ticks(1.2e-5, 4.7e-5, false);
        assert_eq!(labels(&t), ["2E-5", "3E-5", "4E-5"]);
        assert!(axis_ticks(1.0, 1.0, false).is_empty());
        assert!(axis_ticks(-1.0, 1.0, true).is_empty());
    }

    #[test]
    fn ranges_are_padded_and_never_empty() {
        let (lo, hi) = axis_range(&[0.0, 1.0], false);
        assert!((lo + 0.05).abs() < 1e-12 && (hi - 1.05).abs() < 1e-12);
        let (lo, hi) = axis_range(&[1e-6, 1e-4], true);
        assert!((lo.log10() + 6.1).abs() < 1e-9 && (hi.log10() + 3.9).abs() < 1e-9);
        let (lo, hi) = axis_range(&[2.0, 2.0], false);
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = axis_range(&[0.0], false);
        assert!(lo < 0.0 && hi > 0.0);
        let (lo, hi) = axis_range(&[5e-3], true);
        assert!(lo < 5e-3 && hi > 5e-3 && lo > 0.0);
        assert_eq!(axis_range(&[], true), EMPTY_LOG_RANGE);
        assert_eq!(axis_range(&[-1.0, 0.0], true), EMPTY_LOG_RANGE);
    }

    #[test]
    fn display_text_is_upper_case_with_micro_as_u() {
        assert_eq!(display_text("dx (µm), T (°C)"), "DX (UM), T (OC)");
        assert_eq!(fit_text("ABCDEFGHIJ", 29, 1), "ABCD.");
        assert_eq!(fit_text("ABCDE", 29, 1), "ABCDE");
    }

    #[test]
    fn save_plot_writes_a_png_whole() {
        let dir = std::env::temp_dir().join(format!("splat_plot_test_{}", std::process::id()));
        let path = dir.join("nested").join("plot.png");
        let img = render_panels(&[linear_panel()], 1, W, H);
        save_plot(&img, &path).expect("save");
        let back = image::open(&path).expect("read back").to_rgba8();
        assert_eq!(back, img);
        let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers.len(), 1, "{leftovers:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
