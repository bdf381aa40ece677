//! A run's figures over time: tracking (the paper's Figures 1-4), effort, and the
//! overlay of several controllers on one scenario.

use super::draw::{
    Line, decimate, dof_of, draw_grid, draw_panel, require_dof, row_height, time_span,
};
use super::{FigureError, MAX_POINTS, PALETTE};
use crate::record::CycleRecord;
use std::path::Path;

pub(crate) fn joint_series(
    records: &[CycleRecord],
    j: usize,
    f: impl Fn(&CycleRecord, usize) -> f64,
) -> Vec<(f64, f64)> {
    decimate(
        records.iter().map(|r| (r.t, f(r, j))),
        records.len(),
        MAX_POINTS,
    )
}

fn e1_of(r: &CycleRecord, j: usize) -> f64 {
    r.e1[j]
}
fn dtilde_of(r: &CycleRecord, j: usize) -> f64 {
    r.dtilde()[j]
}
fn u_of(r: &CycleRecord, j: usize) -> f64 {
    r.u[j]
}

/// Column 0 of the error figures shows e1, column 1 dtilde: caption, axis label, value.
fn error_panel(joint: usize, col: usize) -> (String, &'static str, fn(&CycleRecord, usize) -> f64) {
    if col == 0 {
        (
            format!("joint {}: tracking error e1", joint + 1),
            "e1 (rad)",
            e1_of,
        )
    } else {
        (
            format!("joint {}: estimation error dtilde", joint + 1),
            "dtilde (rad/s^2)",
            dtilde_of,
        )
    }
}

/// Column 0 of the effort figure shows the applied torque u.
fn effort_panel(
    joint: usize,
    _col: usize,
) -> (String, &'static str, fn(&CycleRecord, usize) -> f64) {
    (format!("joint {}: torque u", joint + 1), "u (N m)", u_of)
}

/// The panel of a joint and column: caption, axis label, value.
type Panel = fn(usize, usize) -> (String, &'static str, fn(&CycleRecord, usize) -> f64);

/// One row per joint, `columns` panels a row `row_px` high, each drawing every series
/// that has the joint, one colour per series; a named series is in the legend of the
/// first row only (with seven rows a legend in every panel hides the curves).
fn plot_joints(
    series: &[(Option<&str>, &[CycleRecord])],
    path: &Path,
    title: &str,
    (row_px, columns): (u32, usize),
    panel: Panel,
) -> Result<(), FigureError> {
    let dof = series.iter().map(|(_, r)| dof_of(r)).max().unwrap_or(0);
    require_dof(dof, path)?;
    let span = time_span(series.iter().map(|(_, r)| *r));
    draw_grid(
        path,
        title,
        (1400, 60 + row_height(dof, row_px) * dof as u32),
        (dof, columns),
        |j, col, area| {
            let (caption, y_desc, f) = panel(j, col);
            let lines: Vec<Line> = series
                .iter()
                .enumerate()
                .filter(|(_, (_, r))| dof_of(r) > j)
                .map(|(i, (name, r))| Line {
                    label: name.filter(|_| j == 0),
                    color: PALETTE[i % PALETTE.len()],
                    points: joint_series(r, j, f),
                })
                .collect();
            draw_panel(area, &caption, y_desc, &lines, span)
        },
    )
}

/// Paper Figures 1-4: for each joint (one row each) the tracking error e1 and the
/// estimation error dtilde = dbar - dhat over time.
pub fn plot_tracking(records: &[CycleRecord], path: &Path, title: &str) -> Result<(), FigureError> {
    plot_joints(&[(None, records)], path, title, (330, 2), error_panel)
}

/// The applied torque u of each joint over time, one row per joint.
pub fn plot_effort(records: &[CycleRecord], path: &Path, title: &str) -> Result<(), FigureError> {
    plot_joints(&[(None, records)], path, title, (300, 1), effort_panel)
}

/// e1 and dtilde of each joint for several controllers in one figure (like the
/// paper's solid/dashed comparison): one colour per series, the legend in the first row.
pub fn plot_overlay(
    series: &[(&str, &[CycleRecord])],
    path: &Path,
    title: &str,
) -> Result<(), FigureError> {
    let named: Vec<(Option<&str>, &[CycleRecord])> =
        series.iter().map(|&(name, r)| (Some(name), r)).collect();
    plot_joints(&named, path, title, (330, 2), error_panel)
}
