//! The drawing shared by every figure: panels of lines on a grid under a title,
//! min-max decimation, readable tick labels.

use super::{FONT, FigureError, ensure_font};
use crate::MAX_DOF;
use crate::record::CycleRecord;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use std::path::Path;

/// One line of a panel.
pub(crate) struct Line<'a> {
    pub label: Option<&'a str>,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// Min-max decimation: per bucket of consecutive points, keep the lowest and the
/// highest (in time order), dropping non-finite values.
pub(crate) fn decimate(
    points: impl Iterator<Item = (f64, f64)>,
    len: usize,
    max_points: usize,
) -> Vec<(f64, f64)> {
    let finite = points.filter(|(x, y)| x.is_finite() && y.is_finite());
    if len <= max_points {
        return finite.collect();
    }
    let bucket = len.div_ceil(max_points / 2);
    let pts: Vec<(f64, f64)> = finite.collect();
    let mut out = Vec::with_capacity(max_points + 2);
    for chunk in pts.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

pub(crate) fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A range with a margin, never empty (a flat line gets a band around it).
pub(crate) fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - pad, hi + pad)
    }
}

/// Tick label readable at any magnitude (tracking errors are 1e-5, torques 1e2),
/// without trailing zeros.
pub(crate) fn tick_label(v: f64, span: f64) -> String {
    // A key point a rounding error away from zero prints as "0", not "-0".
    if v == 0.0 || v.abs() < 1e-9 * span.abs() {
        return "0".into();
    }
    if !(1e-2..1e4).contains(&span) {
        return format!("{v:.1e}");
    }
    let digits = if span < 1.0 {
        3
    } else if span < 100.0 {
        2
    } else {
        0
    };
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Draws one panel; `x_range` (the run's time span) gives every panel of a figure the
/// same time axis, whatever points decimation kept.
pub(crate) fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    lines: &[Line<'_>],
    x_range: Option<(f64, f64)>,
) -> Result<(), String> {
    let xs = x_range.or_else(|| bounds(lines.iter().flat_map(|l| l.points.iter().map(|p| p.0))));
    let ys = bounds(lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)));
    let (Some((x0, x1)), Some((y0, y1))) = (xs, ys) else {
        return Err(format!("{caption}: no finite samples"));
    };
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let (y0, y1) = padded(y0, y1);
    let y_span = y0.abs().max(y1.abs());
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(8)
        .x_label_area_size(42)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_labels(9)
        .y_labels(7)
        .x_label_formatter(&|v| tick_label(*v, x1 - x0))
        .y_label_formatter(&|v| tick_label(*v, y_span))
        .light_line_style(RGBColor(242, 242, 242))
        .draw()
        .map_err(|e| e.to_string())?;
    for line in lines {
        let s = chart
            .draw_series(LineSeries::new(
                line.points.iter().copied(),
                line.color.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        if let Some(label) = line.label {
            s.label(label).legend(legend_key(line.color));
        }
    }
    if lines.iter().any(|l| l.label.is_some()) {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// A labelled series' key in the legend: a short thick stroke of its colour.
pub(crate) fn legend_key(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
}

/// The legend of a chart's labelled series, at `position`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(|e| e.to_string())
}

/// The time span of some records' union.
pub(crate) fn time_span<'a>(runs: impl Iterator<Item = &'a [CycleRecord]>) -> Option<(f64, f64)> {
    bounds(
        runs.flat_map(|r| r.iter().map(|c| c.t))
            .filter(|t| t.is_finite()),
    )
}

/// Height of one joint's row: the paper's one- and two-joint figures keep their size;
/// with more joints the rows get shorter (still 4 tick labels tall) so that a 7-joint
/// figure stays about 2000 px high.
pub(crate) fn row_height(dof: usize, base: u32) -> u32 {
    if dof <= 3 { base } else { base * 4 / 5 }
}

pub(crate) fn dof_of(records: &[CycleRecord]) -> usize {
    records
        .iter()
        .map(|r| r.dof as usize)
        .max()
        .unwrap_or(0)
        .min(MAX_DOF)
}

/// Draws `panels(row, col)` on a grid of `rows x cols` under a title.
pub(crate) fn draw_grid(
    path: &Path,
    title: &str,
    size: (u32, u32),
    grid: (usize, usize),
    mut panel: impl FnMut(usize, usize, &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), FigureError> {
    ensure_font()?;
    let draw_err = |reason: String| FigureError::Draw {
        path: path.to_path_buf(),
        reason,
    };
    // The plotting library opens the path itself: it draws into a fresh private
    // directory, and the finished image is renamed into the run directory.
    let staged = runtime::out_file::Staged::new(path).map_err(|e| draw_err(e.to_string()))?;
    {
        let root = BitMapBackend::new(staged.path(), size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
        let body = root
            .titled(title, (FONT, 26))
            .map_err(|e| draw_err(e.to_string()))?;
        let areas = body.split_evenly(grid);
        for (i, area) in areas.iter().enumerate() {
            panel(i / grid.1, i % grid.1, area).map_err(draw_err)?;
        }
        root.present().map_err(|e| draw_err(e.to_string()))?;
    }
    staged.commit().map_err(|e| draw_err(e.to_string()))
}

pub(crate) fn require_dof(dof: usize, path: &Path) -> Result<(), FigureError> {
    if dof == 0 {
        return Err(FigureError::Empty {
            path: path.to_path_buf(),
            what: "no records".into(),
        });
    }
    Ok(())
}
