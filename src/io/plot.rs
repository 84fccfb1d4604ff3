//! Line plots rendered to PNG (`splat study`, `splat sweep --collect`), drawn with `plotters` on its bitmap
//! backend, text with the bundled DejaVu Sans through ab_glyph.
//!
//! A figure is a grid of [`Panel`]s; each panel has a title, two axes (linear or logarithmic), a mesh with tick
//! labels, a legend and any number of [`Series`]. Axis ranges come from the drawable points (finite, and positive
//! on a log axis), padded by [`RANGE_PAD_FRACTION`] on each side; a single point or a flat series gets a range
//! around its value. Points that cannot be drawn (NaN, infinite, or non-positive on a log axis) are skipped and
//! break the line.

use std::path::Path;

use image::RgbaImage;
use plotters::prelude::*;

// The bundled font is the frames' own (included once).
use crate::render::font::FONT_TTF;

/// Fraction of the data span added as padding on each side of an axis range.
pub const RANGE_PAD_FRACTION: f64 = 0.05;
/// Half-width of the range of a flat linear axis, as a fraction of the magnitude of its value (so that the value
/// sits mid-panel with readable ticks).
pub const FLAT_RANGE_HALF_FRACTION: f64 = 0.1;
/// Half-width of the range of a flat linear axis whose value is 0, in data units.
pub const FLAT_ZERO_RANGE_HALF: f64 = 1.0;
/// Half-width of the range of a flat log axis, decades.
pub const FLAT_LOG_HALF_DECADES: f64 = 0.5;
/// Spans narrower than this fraction of the axis magnitude are treated as flat: f64 tick labels could not tell
/// their ticks apart.
pub const MIN_RELATIVE_SPAN: f64 = 1e-9;
/// Range of an axis without any drawable point (linear), data units.
pub const EMPTY_LINEAR_RANGE: (f64, f64) = (0.0, 1.0);
/// Range of an axis without any drawable point (log), data units.
pub const EMPTY_LOG_RANGE: (f64, f64) = (1.0, 10.0);
/// Most tick labels on an axis.
pub const MAX_TICKS: usize = 6;
/// Line width, px.
pub const LINE_WIDTH: u32 = 2;
/// Marker radius, px.
pub const MARKER_RADIUS: i32 = 3;
/// Dash pattern of [`Style::Dashed`]: dash length and gap, px.
pub const DASH: (u32, u32) = (6, 4);
/// Outer margin of a panel, px.
pub const PANEL_MARGIN: u32 = 10;
/// Room for the tick labels and the axis label below the x axis and left of the y axis, px.
pub const X_LABEL_AREA: u32 = 44;
pub const Y_LABEL_AREA: u32 = 70;
/// Font sizes, px: panel titles, axis labels and legends, tick labels.
pub const TITLE_PX: u32 = 17;
pub const LABEL_PX: u32 = 14;
pub const TICK_PX: u32 = 12;
/// Light grid colour.
pub const GRID_COLOUR: RGBColor = RGBColor(225, 225, 225);
/// The family name the bundled font is registered under.
const FONT_FAMILY: &str = "sans-serif";
/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Solid line through the points.
    Line,
    /// A marker at each point.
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

/// Registers the bundled font with plotters once.
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT_TTF).is_err() {
            log::error!("the bundled DejaVu Sans did not load: plots will have no text");
        }
    });
}

fn drawable(v: f64, log: bool) -> bool {
    v.is_finite() && (!log || v > 0.0)
}

/// The axis range of `values` (the drawable ones), padded; see the module documentation.
fn axis_range(values: &[f64], log: bool) -> (f64, f64) {
    let to = |v: f64| if log { v.log10() } else { v };
    let from = |s: f64| if log { 10f64.powf(s) } else { s };
    let s: Vec<f64> = values
        .iter()
        .copied()
        .filter(|v| drawable(*v, log))
        .map(to)
        .collect();
    if s.is_empty() {
        return if log {
            EMPTY_LOG_RANGE
        } else {
            EMPTY_LINEAR_RANGE
        };
    }
    let lo = s.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = hi - lo;
    let mag = lo.abs().max(hi.abs());
    if span <= MIN_RELATIVE_SPAN * mag || span == 0.0 {
        let c = 0.5 * (lo + hi);
        let half = if log {
            FLAT_LOG_HALF_DECADES
        } else if c == 0.0 {
            FLAT_ZERO_RANGE_HALF
        } else {
            FLAT_RANGE_HALF_FRACTION * c.abs()
        };
        return (from(c - half), from(c + half));
    }
    let pad = RANGE_PAD_FRACTION * span;
    (from(lo - pad), from(hi + pad))
}

/// A tick label: plain decimals within [1e-2, 1e4), else a short exponent form.
fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        let s = format!("{v:.2e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        format!("{m}e{e}")
    }
}

/// The runs of consecutive drawable points of a series (a point that cannot be drawn breaks the line).
fn runs(points: &[(f64, f64)], xlog: bool, ylog: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for &(x, y) in points {
        if drawable(x, xlog) && drawable(y, ylog) {
            out.last_mut().unwrap().push((x, y));
        } else if !out.last().unwrap().is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Draws one panel with x and y coordinate specs `$x`, `$y` (linear or log ranges): the coordinate types differ,
/// so the body is generic through a macro rather than a trait bound soup.
macro_rules! draw_panel_with {
    ($area:expr, $panel:expr, $x:expr, $y:expr) => {{
        let panel: &Panel = $panel;
        let (xlog, ylog) = (panel.x.log, panel.y.log);
        let mut chart = ChartBuilder::on($area)
            .caption(&panel.title, (FONT_FAMILY, TITLE_PX))
            .margin(PANEL_MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d($x, $y)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(panel.x.label.as_str())
            .y_desc(panel.y.label.as_str())
            .x_labels(MAX_TICKS)
            .y_labels(MAX_TICKS)
            .x_label_formatter(&|v: &f64| tick_label(*v))
            .y_label_formatter(&|v: &f64| tick_label(*v))
            .label_style((FONT_FAMILY, TICK_PX))
            .axis_desc_style((FONT_FAMILY, LABEL_PX))
            .light_line_style(GRID_COLOUR.mix(0.6))
            .bold_line_style(GRID_COLOUR)
            .draw()
            .map_err(|e| e.to_string())?;
        let mut legend = false;
        for se in &panel.series {
            let c = RGBColor(se.colour[0], se.colour[1], se.colour[2]);
            let line = c.stroke_width(LINE_WIDTH);
            let mut first = true;
            for run in runs(&se.points, xlog, ylog) {
                let labelled = first && !se.label.is_empty();
                first = false;
                legend |= labelled;
                let name = se.label.as_str();
                let sample = move |(x, y): (i32, i32)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(LINE_WIDTH))
                };
                match se.style {
                    Style::Line | Style::LineMarkers => {
                        let a = chart
                            .draw_series(LineSeries::new(run.iter().copied(), line))
                            .map_err(|e| e.to_string())?;
                        if labelled {
                            a.label(name).legend(sample);
                        }
                    }
                    Style::Dashed => {
                        let a = chart
                            .draw_series(DashedLineSeries::new(
                                run.iter().copied(),
                                DASH.0,
                                DASH.1,
                                line,
                            ))
                            .map_err(|e| e.to_string())?;
                        if labelled {
                            a.label(name).legend(sample);
                        }
                    }
                    Style::Markers => {}
                }
                if matches!(se.style, Style::Markers | Style::LineMarkers) {
                    let m = chart
                        .draw_series(
                            run.iter()
                                .map(|p| Circle::new(*p, MARKER_RADIUS, c.filled())),
                        )
                        .map_err(|e| e.to_string())?;
                    if labelled && se.style == Style::Markers {
                        m.label(name).legend(move |(x, y)| {
                            Circle::new((x + 10, y), MARKER_RADIUS, c.filled())
                        });
                    }
                }
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .label_font((FONT_FAMILY, LABEL_PX))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(150, 150, 150))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        Ok::<(), String>(())
    }};
}

fn draw_panel(area: &Area, panel: &Panel) -> Result<(), String> {
    let xs: Vec<f64> = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .collect();
    let ys: Vec<f64> = panel
        .series
        .iter()
        .flat_map(|s| {
            s.points
                .iter()
                .filter(|p| drawable(p.0, panel.x.log))
                .map(|p| p.1)
        })
        .collect();
    let (x0, x1) = axis_range(&xs, panel.x.log);
    let (y0, y1) = axis_range(&ys, panel.y.log);
    match (panel.x.log, panel.y.log) {
        (false, false) => draw_panel_with!(area, panel, x0..x1, y0..y1),
        (true, false) => draw_panel_with!(area, panel, (x0..x1).log_scale(), y0..y1),
        (false, true) => draw_panel_with!(area, panel, x0..x1, (y0..y1).log_scale()),
        (true, true) => {
            draw_panel_with!(area, panel, (x0..x1).log_scale(), (y0..y1).log_scale())
        }
    }
}

/// Renders panels in a grid of `cols` columns, each panel_w x panel_h pixels, white background.
///
/// Panels fill the grid row by row; the image is `max(cols, 1) * panel_w` wide and `max(rows, 1) * panel_h`
/// high. A panel that plotters cannot draw (too small for its labels) is left blank, with a log line.
pub fn render_panels(panels: &[Panel], cols: usize, panel_w: u32, panel_h: u32) -> RgbaImage {
    register_font();
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let width = panel_w.saturating_mul(u32::try_from(cols).unwrap_or(u32::MAX));
    let height = panel_h.saturating_mul(u32::try_from(rows).unwrap_or(u32::MAX));
    if width == 0 || height == 0 {
        return RgbaImage::new(width, height);
    }
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(&areas) {
            if let Err(e) = draw_panel(area, panel) {
                log::warn!("plot panel `{}` not drawn: {e}", panel.title);
            }
        }
        let _ = root.present();
    }
    let mut img = RgbaImage::new(width, height);
    for (p, c) in img.pixels_mut().zip(rgb.chunks_exact(3)) {
        *p = image::Rgba([c[0], c[1], c[2], 255]);
    }
    img
}

/// Writes `img` as a PNG, whole or not at all (temporary file in the same folder, then renamed); missing parent
/// folders are created.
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
    crate::io::snapshot::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(xlog: bool, ylog: bool, series: Vec<Series>) -> Panel {
        Panel {
            title: "speed and temperature (µm, °C)".into(),
            x: Axis {
                label: "dx (µm)".into(),
                log: xlog,
            },
            y: Axis {
                label: "temperature".into(),
                log: ylog,
            },
            series,
        }
    }

    fn series(points: Vec<(f64, f64)>, style: Style) -> Series {
        Series {
            label: "a series".into(),
            points,
            colour: [200, 30, 30],
            style,
        }
    }

    /// Pixels of the series' colour in the image.
    fn red(img: &RgbaImage) -> usize {
        img.pixels()
            .filter(|p| p.0[0] > 150 && p.0[1] < 90 && p.0[2] < 90)
            .count()
    }

    #[test]
    fn every_axis_kind_draws_its_series_and_text() {
        for (xl, yl) in [(false, false), (true, false), (false, true), (true, true)] {
            for style in [
                Style::Line,
                Style::Markers,
                Style::LineMarkers,
                Style::Dashed,
            ] {
                let p = panel(
                    xl,
                    yl,
                    vec![series(vec![(1.0, 2.0), (3.0, 5.0), (10.0, 40.0)], style)],
                );
                let img = render_panels(&[p], 1, 480, 360);
                assert_eq!((img.width(), img.height()), (480, 360));
                assert!(
                    red(&img) > 20,
                    "{xl} {yl} {style:?}: {} red pixels",
                    red(&img)
                );
                let dark = img.pixels().filter(|p| p.0[0] < 80 && p.0[1] < 80).count();
                assert!(dark > 200, "text and axes drawn ({dark} dark pixels)");
            }
        }
    }

    #[test]
    fn undrawable_points_are_skipped_and_empty_panels_draw() {
        let p = panel(
            false,
            true,
            vec![series(
                vec![
                    (1.0, f64::NAN),
                    (2.0, -1.0),
                    (3.0, 0.0),
                    (4.0, 2.0),
                    (5.0, 3.0),
                ],
                Style::LineMarkers,
            )],
        );
        assert!(red(&render_panels(&[p], 1, 400, 300)) > 0);
        let empty = panel(true, true, vec![series(vec![], Style::Line)]);
        let img = render_panels(&[empty.clone(), empty], 2, 300, 200);
        assert_eq!((img.width(), img.height()), (600, 200));
        assert_eq!(render_panels(&[], 2, 0, 0).width(), 0);
    }

    #[test]
    fn ranges_pad_and_flat_ranges_widen() {
        let (lo, hi) = axis_range(&[0.0, 10.0], false);
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
        let (lo, hi) = axis_range(&[2.0, 2.0], false);
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = axis_range(&[5e-3], true);
        assert!(lo < 5e-3 && hi > 5e-3 && lo > 0.0);
        assert_eq!(axis_range(&[], true), EMPTY_LOG_RANGE);
        assert_eq!(axis_range(&[-1.0, 0.0], true), EMPTY_LOG_RANGE);
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(3e-6), "3e-6");
        assert_eq!(tick_label(1500.0), "1500");
    }
}
