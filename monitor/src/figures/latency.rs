//! Latency figures: percentile curves of several methods (the benchmark), a run's
//! latency histogram and its latency over time with misses and faults marked.

use super::draw::{bounds, decimate, draw_grid, draw_legend, legend_key, tick_label};
use super::{FONT, FigureError, MAX_POINTS, PALETTE};
use crate::histogram::LatencyHistogram;
use crate::record::{CycleRecord, EventRecord};
use ipc_types::messages::{EventKind, cycle_flags};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use std::path::Path;

/// Percentiles labelled on the latency figure's x axis.
const LATENCY_TICKS: [(f64, &str); 5] = [
    (50.0, "50"),
    (90.0, "90"),
    (99.0, "99"),
    (99.9, "99.9"),
    (99.99, "99.99"),
];

/// The latency figure's x axis: linear in "nines" with ticks only at the labelled
/// percentiles (plotters' `with_key_points` lacks a label formatter for f64).
struct NinesAxis {
    keys: Vec<f64>,
    end: f64,
}

impl Ranged for NinesAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = v / self.end;
        limit.0 + (f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.keys.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        0.0..self.end
    }
}

/// Logarithmic latency axis labelled at 1, 2 and 5 times each power of ten (plotters'
/// own log axis labels only the decades, too few over a 1-100 us range).
pub(crate) struct Log125Axis {
    lo: f64,
    hi: f64,
}

impl Ranged for Log125Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10());
        limit.0 + (f * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            return Vec::new();
        }
        let mut keys = Vec::new();
        let mut decade = 10f64.powf(self.lo.log10().floor());
        while decade <= self.hi {
            for m in [1.0, 2.0, 5.0] {
                let v = m * decade;
                if v >= self.lo && v <= self.hi {
                    keys.push(v);
                }
            }
            decade *= 10.0;
        }
        keys
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// "Nines" position of a percentile: 50 -> 0.3, 90 -> 1, 99 -> 2, 99.9 -> 3.
pub(crate) fn nines(p: f64) -> f64 {
    -(1.0 - p / 100.0).log10()
}

/// Latency distributions of several methods: latency (us, log axis) against the
/// percentile on a nines axis (50, 90, 99, 99.9, 99.99, max); a point at
/// percentile >= 100 is drawn as the max.
pub fn plot_latency(
    series: &[(&str, Vec<(f64, f64)>)],
    path: &Path,
    title: &str,
) -> Result<(), FigureError> {
    let finite_nines = series
        .iter()
        .flat_map(|(_, pts)| {
            pts.iter()
                .filter(|(p, _)| *p < 100.0)
                .map(|(p, _)| nines(*p))
        })
        .fold(nines(99.99), f64::max);
    let max_slot = finite_nines.ceil() + 1.0;
    let to_xy = |&(p, us): &(f64, f64)| (if p >= 100.0 { max_slot } else { nines(p) }, us);
    let lines: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(name, pts)| {
            let mut xy: Vec<(f64, f64)> = pts
                .iter()
                .filter(|(p, us)| p.is_finite() && *p >= 0.0 && us.is_finite() && *us > 0.0)
                .map(to_xy)
                .collect();
            xy.sort_by(|a, b| a.0.total_cmp(&b.0));
            (*name, xy)
        })
        .collect();
    let Some((lo, hi)) = bounds(lines.iter().flat_map(|(_, xy)| xy.iter().map(|p| p.1))) else {
        return Err(FigureError::Empty {
            path: path.to_path_buf(),
            what: "no positive latency".into(),
        });
    };
    let mut keys: Vec<f64> = LATENCY_TICKS.iter().map(|(p, _)| nines(*p)).collect();
    keys.push(max_slot);
    let label_of = move |x: f64| -> String {
        if (x - max_slot).abs() < 1e-9 {
            return "max".into();
        }
        LATENCY_TICKS
            .iter()
            .find(|(p, _)| (nines(*p) - x).abs() < 1e-9)
            .map_or_else(|| format!("{x:.2}"), |(_, l)| (*l).to_string())
    };
    draw_grid(path, title, (1100, 700), (1, 1), |_, _, area| {
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(
                NinesAxis {
                    keys: keys.clone(),
                    end: max_slot + 0.2,
                },
                Log125Axis {
                    lo: lo / 1.3,
                    hi: hi * 1.3,
                },
            )
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency (us)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_label_formatter(&|x| label_of(*x))
            .y_label_formatter(&|y| tick_label(*y, *y))
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, (name, xy)) in lines.iter().enumerate() {
            let c = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(xy.iter().copied(), c.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(*name)
                .legend(legend_key(c));
            chart
                .draw_series(xy.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(|e| e.to_string())?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
    })
}

/// The latency histogram of a run: counts (log axis) per log-spaced latency bin, the
/// misses noted in the caption.
pub fn plot_latency_histogram(
    histogram: &LatencyHistogram,
    path: &Path,
    title: &str,
) -> Result<(), FigureError> {
    let bins = histogram.bins();
    let (Some(first), Some(last)) = (bins.first(), bins.last()) else {
        return Err(FigureError::Empty {
            path: path.to_path_buf(),
            what: "no on-time latency".into(),
        });
    };
    let (lo, hi) = (first.0 / 1.3, last.1 * 1.3);
    let top = bins.iter().map(|b| b.2).max().unwrap_or(1) as f64 * 3.0;
    let caption = format!(
        "latency histogram: {} on time, {} missed",
        histogram.total(),
        histogram.missed()
    );
    draw_grid(path, title, (1100, 650), (1, 1), |_, _, area| {
        let mut chart = ChartBuilder::on(area)
            .caption(&caption, (FONT, 18))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(Log125Axis { lo, hi }, (0.8f64..top).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("latency, state sent -> torque sent (us)")
            .y_desc("cycles")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_label_formatter(&|x| tick_label(*x, *x))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(bins.iter().map(|&(a, b, c)| {
                Rectangle::new([(a, 0.8), (b, c as f64)], PALETTE[0].mix(0.8).filled())
            }))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Events marked on the latency-over-time figure, each with its colour.
const MARKED: [(EventKind, RGBColor); 5] = [
    (EventKind::FaultInjected, RGBColor(0, 0, 0)),
    (EventKind::BrakeEngaged, RGBColor(230, 140, 0)),
    (EventKind::Rearmed, RGBColor(0, 150, 60)),
    (EventKind::ControllerLost, RGBColor(120, 60, 170)),
    (EventKind::PlantLost, RGBColor(120, 60, 170)),
];

/// A run's latency over time (us, log axis), the cycles whose deadline was missed as
/// red marks at the top and the faults and safety events as vertical lines.
pub fn plot_latency_over_time(
    records: &[CycleRecord],
    events: &[EventRecord],
    path: &Path,
    title: &str,
) -> Result<(), FigureError> {
    let on_time: Vec<(f64, f64)> = records
        .iter()
        .filter(|r| r.latency_ns > 0 && r.flags & cycle_flags::MISSED == 0)
        .map(|r| (r.t, r.latency_ns as f64 / 1e3))
        .collect();
    let Some((lo, hi)) = bounds(on_time.iter().map(|p| p.1)) else {
        return Err(FigureError::Empty {
            path: path.to_path_buf(),
            what: "no on-time latency".into(),
        });
    };
    let Some((t0, t1)) = bounds(records.iter().map(|r| r.t)) else {
        unreachable!("records with latencies exist");
    };
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let (lo, hi) = (lo / 1.5, hi * 3.0);
    let mut misses: Vec<f64> = records
        .iter()
        .filter(|r| r.flags & cycle_flags::MISSED != 0)
        .map(|r| r.t)
        .collect();
    // A sample of records may skip the misses; the plant's miss events mark them all.
    misses.extend(
        events
            .iter()
            .filter(|e| e.kind == EventKind::DeadlineMissed)
            .map(|e| e.t),
    );
    let points = decimate(on_time.iter().copied(), on_time.len(), MAX_POINTS);
    let caption = format!(
        "latency over time; red: missed deadlines ({} in the records)",
        records
            .iter()
            .filter(|r| r.flags & cycle_flags::MISSED != 0)
            .count()
    );
    draw_grid(path, title, (1400, 650), (1, 1), |_, _, area| {
        let mut chart = ChartBuilder::on(area)
            .caption(&caption, (FONT, 18))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(t0..t1, Log125Axis { lo, hi })
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("latency (us)")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .x_labels(9)
            .x_label_formatter(&|v| tick_label(*v, t1 - t0))
            .y_label_formatter(&|y| tick_label(*y, *y))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(points.iter().copied(), PALETTE[0]))
            .map_err(|e| e.to_string())?;
        let miss_at = hi / 1.6;
        chart
            .draw_series(misses.iter().map(|&t| {
                PathElement::new(vec![(t, miss_at), (t, hi)], PALETTE[1].stroke_width(2))
            }))
            .map_err(|e| e.to_string())?;
        for (kind, colour) in MARKED {
            let at: Vec<f64> = events
                .iter()
                .filter(|e| e.kind == kind)
                .map(|e| e.t)
                .collect();
            if at.is_empty() {
                continue;
            }
            chart
                .draw_series(
                    at.iter()
                        .map(|&t| PathElement::new(vec![(t, lo), (t, hi)], colour.stroke_width(1))),
                )
                .map_err(|e| e.to_string())?
                .label(kind.as_str())
                .legend(legend_key(colour));
        }
        if MARKED
            .iter()
            .any(|(k, _)| events.iter().any(|e| e.kind == *k))
        {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}
