//! PNG figures for papers: line plots, heat maps with a colour bar, planar stick figures and
//! scatter plots, drawn with plotters and an embedded DejaVu Sans (no system fonts needed).

use crate::error::{Error, Result};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::Path;
use std::sync::Once;

const FONT: &str = "sans-serif";
const WIDTH: u32 = 1200;
const HEIGHT: u32 = 850;

fn init_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, bytes);
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("plot {}", path.display()), e.to_string())
}

/// The palette for series: colour-blind-safe (Okabe–Ito).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// How a series is stroked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    /// Solid line.
    Solid,
    /// Dashed line.
    Dashed,
    /// Dotted line.
    Dotted,
}

/// One curve of a line plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (non-finite points are skipped).
    pub y: Vec<f64>,
    /// Stroke.
    pub stroke: Stroke,
    /// Index into [`PALETTE`].
    pub color: usize,
}

impl Series {
    /// A solid series in palette colour `color`.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, color: usize) -> Self {
        Self { label: label.into(), x, y, stroke: Stroke::Solid, color }
    }

    /// The same series with another stroke.
    pub fn stroke(mut self, s: Stroke) -> Self {
        self.stroke = s;
        self
    }
}

fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        let (l, h) = (lo.log10(), hi.log10());
        let pad = ((h - l) * 0.05).max(0.02);
        return (10f64.powf(l - pad), 10f64.powf(h + pad));
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * (1.0 + hi.abs()));
    (lo - pad, hi + pad)
}

/// The axes, labels and light grid every chart here shares (a macro: the charts' coordinate
/// types differ between linear and logarithmic axes).
macro_rules! mesh {
    ($chart:expr, $xlabel:expr, $ylabel:expr, $path:expr) => {
        $chart
            .configure_mesh()
            .x_desc($xlabel)
            .y_desc($ylabel)
            .label_style((FONT, 20))
            .axis_desc_style((FONT, 24))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err($path, e))?
    };
}

/// A line plot of several series against a common abscissa; `log_y` for a logarithmic ordinate.
pub fn line_plot(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series], log_y: bool) -> Result<()> {
    init_font();
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (x0, x1) = range(series.iter().flat_map(|s| s.x.iter().copied()), false);
    // A logarithmic axis over less than a decade shows almost no ticks: use a linear one.
    let (l0, l1) = range(series.iter().flat_map(|s| s.y.iter().copied()), true);
    let log_y = log_y && l1 / l0 > 20.0;
    let (y0, y1) = range(series.iter().flat_map(|s| s.y.iter().copied()), log_y);
    let mut builder = ChartBuilder::on(&root);
    builder.caption(title, (FONT, 30)).margin(25).x_label_area_size(70).y_label_area_size(110);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            mesh!(chart, xlabel, ylabel, path);
            for s in series {
                let color = PALETTE[s.color % PALETTE.len()];
                let pts: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_y || **y > 0.0))
                        .map(|(x, y)| (*x, *y))
                        .collect();
                let style = color.stroke_width(3);
                let anno = match s.stroke {
                    Stroke::Solid => chart.draw_series(LineSeries::new(pts, style)),
                    Stroke::Dashed => chart.draw_series(DashedLineSeries::new(pts, 14, 8, style)),
                    Stroke::Dotted => chart.draw_series(DashedLineSeries::new(pts, 4, 6, style)),
                }
                .map_err(|e| err(path, e))?;
                if !s.label.is_empty() {
                    anno.label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], color.stroke_width(3)));
                }
            }
            if series.iter().any(|s| !s.label.is_empty()) {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 20))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(|e| err(path, e))?;
            }
        }};
    }
    if log_y {
        draw!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(|e| err(path, e))?);
    } else {
        draw!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| err(path, e))?);
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// A regular 2-D grid of values; NaN marks cells without a value (drawn light grey).
#[derive(Clone, Debug)]
pub struct Grid2 {
    /// Centre of the first column and the column spacing.
    pub x0: f64,
    /// Column spacing.
    pub dx: f64,
    /// Number of columns.
    pub nx: usize,
    /// Centre of the first row.
    pub y0: f64,
    /// Row spacing.
    pub dy: f64,
    /// Number of rows.
    pub ny: usize,
    /// Values, row by row (`values[iy * nx + ix]`).
    pub values: Vec<f64>,
}

/// A heat map with a colour bar; `log_color` for a logarithmic colour scale (for cond). When both
/// axes are lengths (m) the scales are equal, so that circles look round.
pub fn heatmap(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    grid: &Grid2,
    bar_label: &str,
    log_color: bool,
) -> Result<()> {
    let equal = xlabel.ends_with("(m)") && ylabel.ends_with("(m)");
    init_font();
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, bar) = root.split_horizontally(WIDTH - 190);
    let tf = |v: f64| if log_color { v.log10() } else { v };
    let (lo, hi) = {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in grid.values.iter().copied().filter(|v| v.is_finite() && (!log_color || *v > 0.0)) {
            lo = lo.min(tf(v));
            hi = hi.max(tf(v));
        }
        if !lo.is_finite() {
            (0.0, 1.0)
        } else if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi)
        }
    };
    let mut xr = (grid.x0 - grid.dx / 2.0)..(grid.x0 + grid.dx * (grid.nx as f64 - 0.5));
    let mut yr = (grid.y0 - grid.dy / 2.0)..(grid.y0 + grid.dy * (grid.ny as f64 - 0.5));
    if equal {
        // Plot area ≈ 870 × 700 px: pad the shorter extent.
        let aspect = 870.0 / 700.0;
        let (w, h) = (xr.end - xr.start, yr.end - yr.start);
        if w / h < aspect {
            let pad = (h * aspect - w) / 2.0;
            xr = (xr.start - pad)..(xr.end + pad);
        } else {
            let pad = (w / aspect - h) / 2.0;
            yr = (yr.start - pad)..(yr.end + pad);
        }
    }
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (FONT, 28))
        .margin(20)
        .x_label_area_size(70)
        .y_label_area_size(100)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style((FONT, 20))
        .axis_desc_style((FONT, 24))
        .draw()
        .map_err(|e| err(path, e))?;
    let grey = RGBColor(225, 225, 225);
    let cells = (0..grid.ny).flat_map(|iy| (0..grid.nx).map(move |ix| (ix, iy))).map(|(ix, iy)| {
        let v = grid.values[iy * grid.nx + ix];
        let (cx, cy) = (grid.x0 + grid.dx * ix as f64, grid.y0 + grid.dy * iy as f64);
        let color = if v.is_finite() && (!log_color || v > 0.0) {
            ViridisRGB::get_color_normalized(tf(v), lo, hi)
        } else {
            grey
        };
        Rectangle::new(
            [(cx - grid.dx / 2.0, cy - grid.dy / 2.0), (cx + grid.dx / 2.0, cy + grid.dy / 2.0)],
            color.filled(),
        )
    });
    chart.draw_series(cells).map_err(|e| err(path, e))?;
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(80)
        .margin_bottom(90)
        .margin_right(20)
        .y_label_area_size(110)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| err(path, e))?;
    let label_fmt = |v: &f64| if log_color { format_number(10f64.powf(*v)) } else { format_number(*v) };
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(bar_label)
        .y_label_formatter(&label_fmt)
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .draw()
        .map_err(|e| err(path, e))?;
    let steps = 256;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, a), (1.0, b)], ViridisRGB::get_color_normalized(a, lo, hi).filled())
    }))
    .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// Compact tick labels: 3 significant digits.
pub fn format_number(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

/// Stick figures of a planar arm: each configuration is the polyline base → joints → tip; the
/// desired path is drawn dashed. Every figure is drawn in a shade from light to dark along time.
pub fn stick_figures(path: &Path, title: &str, arms: &[Vec<(f64, f64)>], desired: &[(f64, f64)]) -> Result<()> {
    init_font();
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let pts = arms.iter().flatten().chain(desired);
    let (x0, x1) = range(pts.clone().map(|p| p.0), false);
    let (y0, y1) = range(pts.map(|p| p.1), false);
    // Equal axis scales.
    let (w, h) = (x1 - x0, y1 - y0);
    let aspect = (WIDTH as f64 - 150.0) / (HEIGHT as f64 - 150.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hw, hh) = if w / h > aspect { (w / 2.0, w / aspect / 2.0) } else { (h * aspect / 2.0, h / 2.0) };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 28))
        .margin(25)
        .x_label_area_size(60)
        .y_label_area_size(80)
        .build_cartesian_2d((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 20))
        .axis_desc_style((FONT, 24))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(path, e))?;
    let k = arms.len().max(2) - 1;
    for (i, arm) in arms.iter().enumerate() {
        let s = 0.75 - 0.65 * i as f64 / k as f64;
        let shade = RGBColor((255.0 * s * 0.3) as u8, (255.0 * s * 0.55) as u8, (255.0 * (0.35 + 0.65 * s)) as u8);
        chart.draw_series(LineSeries::new(arm.clone(), shade.stroke_width(2))).map_err(|e| err(path, e))?;
        chart.draw_series(arm.iter().map(|p| Circle::new(*p, 3, shade.filled()))).map_err(|e| err(path, e))?;
    }
    chart
        .draw_series(DashedLineSeries::new(desired.to_vec(), 12, 8, PALETTE[1].stroke_width(3)))
        .map_err(|e| err(path, e))?
        .label("desired path")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], PALETTE[1].stroke_width(3)));
    chart
        .configure_series_labels()
        .label_font((FONT, 20))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// A scatter plot coloured by a third value, with optional marked points (label, x, y).
#[allow(clippy::too_many_arguments)]
pub fn scatter(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    points: &[(f64, f64, f64)],
    bar_label: &str,
    marks: &[(String, f64, f64)],
    log_xy: (bool, bool),
) -> Result<()> {
    init_font();
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, bar) = root.split_horizontally(WIDTH - 190);
    let all_x = || points.iter().map(|p| p.0).chain(marks.iter().map(|m| m.1));
    let all_y = || points.iter().map(|p| p.1).chain(marks.iter().map(|m| m.2));
    // A logarithmic axis over less than a decade shows almost no ticks: use a linear one.
    let wide = |(a, b): (f64, f64)| b / a > 20.0;
    let log_xy = (log_xy.0 && wide(range(all_x(), true)), log_xy.1 && wide(range(all_y(), true)));
    let (x0, x1) = range(all_x(), log_xy.0);
    let (y0, y1) = range(all_y(), log_xy.1);
    let (c0, c1) = range(points.iter().map(|p| p.2), false);
    let mut builder = ChartBuilder::on(&main);
    builder.caption(title, (FONT, 28)).margin(20).x_label_area_size(70).y_label_area_size(110);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            mesh!(chart, xlabel, ylabel, path);
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|p| p.0.is_finite() && p.1.is_finite())
                        .map(|p| Circle::new((p.0, p.1), 7, ViridisRGB::get_color_normalized(p.2, c0, c1).filled())),
                )
                .map_err(|e| err(path, e))?;
            for (label, x, y) in marks {
                chart
                    .draw_series(std::iter::once(Cross::new((*x, *y), 14, PALETTE[1].stroke_width(4))))
                    .map_err(|e| err(path, e))?
                    .label(label.clone())
                    .legend(|(x, y)| Cross::new((x + 10, y), 8, PALETTE[1].stroke_width(3)));
            }
            if !marks.is_empty() {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 20))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| err(path, e))?;
            }
        }};
    }
    match log_xy {
        (false, false) => draw!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| err(path, e))?),
        (true, false) => draw!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1).map_err(|e| err(path, e))?),
        (false, true) => draw!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(|e| err(path, e))?),
        (true, true) => {
            draw!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()).map_err(|e| err(path, e))?)
        }
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(80)
        .margin_bottom(90)
        .margin_right(20)
        .y_label_area_size(110)
        .build_cartesian_2d(0.0..1.0, c0..c1)
        .map_err(|e| err(path, e))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(bar_label)
        .y_label_formatter(&|v: &f64| format_number(*v))
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 22))
        .draw()
        .map_err(|e| err(path, e))?;
    cb.draw_series((0..256).map(|k| {
        let a = c0 + (c1 - c0) * k as f64 / 256.0;
        let b = c0 + (c1 - c0) * (k + 1) as f64 / 256.0;
        Rectangle::new([(0.0, a), (1.0, b)], ViridisRGB::get_color_normalized(a, c0, c1).filled())
    }))
    .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}
