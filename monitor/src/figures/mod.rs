//! PNG figures of a run, drawn headless with plotters.
//!
//! Text uses plotters' pure-Rust `ab_glyph` renderer with DejaVu Sans embedded in the
//! binary (`monitor/fonts/`, with its licence), so figures look the same on every
//! machine and need no font installed.
//!
//! - [`draw`]: panels, grids, decimation, tick labels;
//! - [`run`]: tracking, effort and the controllers' overlay over time;
//! - [`latency`]: percentile curves, the latency histogram, latency over time;
//! - [`sample`]: which records the figures of a long run are drawn from.

mod draw;
mod latency;
mod run;
mod sample;
#[cfg(test)]
mod tests;

pub use latency::{plot_latency, plot_latency_histogram, plot_latency_over_time};
pub use run::{plot_effort, plot_overlay, plot_tracking};
pub use sample::{FIGURE_POINTS, FigureSample};

use crate::histogram::LatencyHistogram;
use crate::record::{CycleRecord, EventRecord};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Errors of drawing a figure.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("the embedded font does not load: {reason}")]
    Font { reason: String },
    #[error("{path}: nothing to plot: {what}")]
    Empty { path: PathBuf, what: String },
    #[error("{path}: drawing failed: {reason}")]
    Draw { path: PathBuf, reason: String },
}

/// Most points drawn per line: min-max decimation to this many keeps chattering
/// envelopes and spikes visible while the drawing time stays bounded whatever the
/// run's length.
const MAX_POINTS: usize = 4000;
const FONT: &str = "sans-serif";
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 90, 181),
    RGBColor(220, 50, 32),
    RGBColor(0, 150, 60),
    RGBColor(230, 140, 0),
    RGBColor(120, 60, 170),
    RGBColor(0, 0, 0),
];

/// DejaVu Sans, whose licence allows embedding (`monitor/fonts/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../fonts/DejaVuSans.ttf");

/// Registers the embedded font with plotters once per process.
fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "not a TrueType font".to_string())
        })
        .clone()
        .map_err(|reason| FigureError::Font { reason })
}

/// Every figure of one run, from its records (all, or an evenly spaced sample), its
/// events and the latency histogram of all its cycles.
pub struct RunFigures<'a> {
    pub records: &'a [CycleRecord],
    pub events: &'a [EventRecord],
    pub histogram: &'a LatencyHistogram,
    pub title: &'a str,
    /// The latency figures exist only for runs with a clock.
    pub realtime: bool,
}

impl RunFigures<'_> {
    /// The file names written by [`RunFigures::write`] for a real-time run.
    pub const REALTIME_FILES: [&'static str; 4] = [
        "tracking.png",
        "effort.png",
        "latency_histogram.png",
        "latency_over_time.png",
    ];

    /// Writes `tracking.png` and `effort.png` into `dir`, and for a real-time run
    /// `latency_histogram.png` and `latency_over_time.png`.
    pub fn write(&self, dir: &Path) -> Result<(), FigureError> {
        plot_tracking(self.records, &dir.join("tracking.png"), self.title)?;
        plot_effort(self.records, &dir.join("effort.png"), self.title)?;
        if self.realtime && self.histogram.total() > 0 {
            plot_latency_histogram(
                self.histogram,
                &dir.join("latency_histogram.png"),
                self.title,
            )?;
            plot_latency_over_time(
                self.records,
                self.events,
                &dir.join("latency_over_time.png"),
                self.title,
            )?;
        }
        Ok(())
    }
}
