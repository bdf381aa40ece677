//! PNG figures of a run, drawn headless with plotters.
//!
//! Text uses plotters' pure-Rust `ab_glyph` renderer with a TrueType font found at run
//! time (`$MONITOR_FONT`, else DejaVu Sans or another sans font under the system font
//! directories), so building needs no system libraries and running needs only a font
//! package such as Debian's `fonts-dejavu-core`.

use crate::MAX_DOF;
use crate::record::CycleRecord;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Errors of drawing a figure.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error(
        "no usable TrueType font (searched {searched}); install fonts-dejavu-core or set MONITOR_FONT to a .ttf file"
    )]
    NoFont { searched: String },
    #[error("{path}: nothing to plot: {what}")]
    Empty { path: PathBuf, what: String },
    #[error("{path}: drawing failed: {reason}")]
    Draw { path: PathBuf, reason: String },
}

/// Most points drawn per line: min-max decimation to this many keeps chattering
/// envelopes and spikes visible while a 400k-cycle run still draws in well under 1 s.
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

/// Paths tried before walking the font directories.
const FONT_CANDIDATES: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
];
const FONT_DIRS: [&str; 2] = ["/usr/share/fonts", "/usr/local/share/fonts"];

/// Registers the font with plotters once per process.
fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let mut candidates: Vec<PathBuf> = Vec::new();
            if let Some(p) = std::env::var_os("MONITOR_FONT") {
                candidates.push(p.into());
            }
            candidates.extend(FONT_CANDIDATES.iter().map(PathBuf::from));
            let mut found = Vec::new();
            for dir in FONT_DIRS {
                find_ttf(Path::new(dir), 0, &mut found);
            }
            // Prefer a regular sans face over mono, bold or italic ones.
            found.sort_by_key(|p| {
                let n = p
                    .file_name()
                    .map(|n| n.to_string_lossy().to_lowercase())
                    .unwrap_or_default();
                let styled = ["mono", "bold", "italic", "oblique", "light", "condensed"]
                    .iter()
                    .any(|s| n.contains(s));
                (styled, !n.contains("sans"), n)
            });
            candidates.extend(found);
            for path in &candidates {
                let Ok(bytes) = std::fs::read(path) else {
                    continue;
                };
                // plotters keeps fonts for the life of the process; one font is leaked once.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
            Err(format!("$MONITOR_FONT, {}", FONT_DIRS.join(", ")))
        })
        .clone()
        .map_err(|searched| FigureError::NoFont { searched })
}

fn find_ttf(dir: &Path, depth: u32, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() && depth < 4 {
            find_ttf(&p, depth + 1, out);
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ttf")) {
            out.push(p);
        }
    }
}

/// One line of a panel.
struct Line<'a> {
    label: Option<&'a str>,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

/// Min-max decimation: per bucket of consecutive points, keep the lowest and the
/// highest (in time order), dropping non-finite values.
fn decimate(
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

fn joint_series(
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

fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A range with a margin, never empty (a flat line gets a band around it).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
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
fn tick_label(v: f64, span: f64) -> String {
    if v == 0.0 {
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

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    lines: &[Line<'_>],
) -> Result<(), String> {
    let xs = bounds(lines.iter().flat_map(|l| l.points.iter().map(|p| p.0)));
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
            let c = line.color;
            s.label(label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
            });
        }
    }
    if lines.iter().any(|l| l.label.is_some()) {
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn dof_of(records: &[CycleRecord]) -> usize {
    records
        .iter()
        .map(|r| r.dof as usize)
        .max()
        .unwrap_or(0)
        .min(MAX_DOF)
}

/// Draws `panels(row, col)` on a grid of `rows x cols` under a title.
fn draw_grid(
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
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(e.to_string()))?;
    let body = root
        .titled(title, (FONT, 26))
        .map_err(|e| draw_err(e.to_string()))?;
    let areas = body.split_evenly(grid);
    for (i, area) in areas.iter().enumerate() {
        panel(i / grid.1, i % grid.1, area).map_err(draw_err)?;
    }
    root.present().map_err(|e| draw_err(e.to_string()))
}

fn require_dof(dof: usize, path: &Path) -> Result<(), FigureError> {
    if dof == 0 {
        return Err(FigureError::Empty {
            path: path.to_path_buf(),
            what: "no records".into(),
        });
    }
    Ok(())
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

/// Paper Figures 1-4: for each joint (one row each) the tracking error e1 and the
/// estimation error dtilde = dbar - dhat over time.
pub fn plot_tracking(records: &[CycleRecord], path: &Path, title: &str) -> Result<(), FigureError> {
    let dof = dof_of(records);
    require_dof(dof, path)?;
    draw_grid(
        path,
        title,
        (1400, 60 + 330 * dof as u32),
        (dof, 2),
        |j, col, area| {
            let (caption, y_desc, f) = error_panel(j, col);
            let line = Line {
                label: None,
                color: PALETTE[0],
                points: joint_series(records, j, f),
            };
            draw_panel(area, &caption, y_desc, &[line])
        },
    )
}

/// The applied torque u of each joint over time, one row per joint.
pub fn plot_effort(records: &[CycleRecord], path: &Path, title: &str) -> Result<(), FigureError> {
    let dof = dof_of(records);
    require_dof(dof, path)?;
    draw_grid(
        path,
        title,
        (1400, 60 + 300 * dof as u32),
        (dof, 1),
        |j, _, area| {
            let line = Line {
                label: None,
                color: PALETTE[0],
                points: joint_series(records, j, u_of),
            };
            draw_panel(
                area,
                &format!("joint {}: torque u", j + 1),
                "u (N m)",
                &[line],
            )
        },
    )
}

/// e1 and dtilde of each joint for several controllers in one figure (like the
/// paper's solid/dashed comparison): one colour per series and a legend.
pub fn plot_overlay(
    series: &[(&str, &[CycleRecord])],
    path: &Path,
    title: &str,
) -> Result<(), FigureError> {
    let dof = series.iter().map(|(_, r)| dof_of(r)).max().unwrap_or(0);
    require_dof(dof, path)?;
    draw_grid(
        path,
        title,
        (1400, 60 + 330 * dof as u32),
        (dof, 2),
        |j, col, area| {
            let (caption, y_desc, f) = error_panel(j, col);
            let lines: Vec<Line> = series
                .iter()
                .enumerate()
                .filter(|(_, (_, r))| dof_of(r) > j)
                .map(|(i, (name, r))| Line {
                    label: Some(name),
                    color: PALETTE[i % PALETTE.len()],
                    points: joint_series(r, j, f),
                })
                .collect();
            draw_panel(area, &caption, y_desc, &lines)
        },
    )
}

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
struct Log125Axis {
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
fn nines(p: f64) -> f64 {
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
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                });
            chart
                .draw_series(xy.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| e.to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;
    use std::f64::consts::PI;
    use std::time::Instant;

    struct TempDir(PathBuf);
    impl TempDir {
        fn new(tag: &str) -> Self {
            let p = std::env::temp_dir().join(format!("monitor-fig-{tag}-{}", std::process::id()));
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            // Keep the figures for a look when asked to.
            if std::env::var_os("MONITOR_KEEP_FIGURES").is_none() {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
    }

    /// A two-link-like run: decaying tracking error, chattering estimation error.
    fn run(n: usize, rate: f64, gain: f64) -> Vec<CycleRecord> {
        (0..n)
            .map(|k| {
                let t = k as f64 / rate;
                let mut r = CycleRecord::zeroed(k as u64, t, 2);
                for j in 0..2 {
                    let s = 1.0 + j as f64;
                    r.e1[j] =
                        gain * 0.2 * s * (-t).exp() * (2.0 * t).cos() + 1e-4 * (3.0 * t).sin();
                    r.qdd_true[j] = 0.2 * (0.5 * t).cos() * s;
                    r.dhat[j] = 0.2 * (0.5 * t).cos() * s * (1.0 - (-gain * t).exp())
                        + 2e-3 * (2.0 * PI * 150.0 * t).sin();
                    r.u[j] = 10.0 * s * t.cos() + 0.5 * (2.0 * PI * 150.0 * t).sin();
                }
                r
            })
            .collect()
    }

    /// Decodes the PNG and counts its distinct colours (a blank or text-free figure
    /// has very few; antialiased text and lines give hundreds).
    fn distinct_colours(path: &Path) -> usize {
        let img = image::open(path).expect("a decodable PNG").to_rgb8();
        img.pixels().map(|p| p.0).collect::<HashSet<_>>().len()
    }

    fn dark_pixels_in_rows(path: &Path, rows: std::ops::Range<u32>) -> usize {
        let img = image::open(path).unwrap().to_rgb8();
        rows.flat_map(|y| (0..img.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count()
    }

    #[test]
    fn tracking_figure_is_a_nonblank_png_with_title_text() {
        let dir = TempDir::new("tracking");
        let path = dir.0.join("tracking.png");
        let records = run(400_000, 10_000.0, 3.0);
        let start = Instant::now();
        plot_tracking(&records, &path, "two_link / smdob / lockstep").unwrap();
        let elapsed = start.elapsed();
        assert!(distinct_colours(&path) > 50);
        // The title band (top 40 px) holds dark glyph pixels only if text rendered.
        assert!(
            dark_pixels_in_rows(&path, 0..40) > 100,
            "title text missing"
        );
        eprintln!("plot_tracking 400k cycles x 2 joints: {elapsed:?}");
        assert!(elapsed.as_secs_f64() < 5.0, "{elapsed:?}");
    }

    #[test]
    fn effort_figure_is_a_nonblank_png() {
        let dir = TempDir::new("effort");
        let path = dir.0.join("effort.png");
        plot_effort(&run(5000, 1000.0, 3.0), &path, "effort").unwrap();
        assert!(distinct_colours(&path) > 50);
        let img = image::open(&path).unwrap();
        assert_eq!((img.width(), img.height()), (1400, 60 + 300 * 2));
    }

    #[test]
    fn overlay_figure_draws_each_series_colour() {
        let dir = TempDir::new("overlay");
        let path = dir.0.join("overlay.png");
        let a = run(8000, 1000.0, 3.0);
        let b = run(8000, 1000.0, 0.5);
        plot_overlay(&[("smdob", &a), ("no observer", &b)], &path, "compare").unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        let has = |c: RGBColor| img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
        assert!(has(PALETTE[0]) > 200, "first series missing");
        assert!(has(PALETTE[1]) > 200, "second series missing");
    }

    #[test]
    fn latency_figure_draws_several_methods() {
        let dir = TempDir::new("latency");
        let path = dir.0.join("latency.png");
        let curve = |base: f64| -> Vec<(f64, f64)> {
            [50.0, 90.0, 99.0, 99.9, 99.99, 100.0]
                .iter()
                .enumerate()
                .map(|(i, &p)| (p, base * (1.0 + i as f64).powi(2)))
                .collect()
        };
        let series = vec![("busy-poll", curve(1.5)), ("waitset", curve(15.0))];
        plot_latency(&series, &path, "round-trip latency").unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        let has = |c: RGBColor| img.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
        assert!(has(PALETTE[0]) > 100 && has(PALETTE[1]) > 100);
        assert!(distinct_colours(&path) > 50);
    }

    #[test]
    fn empty_input_is_an_error_not_a_panic() {
        let dir = TempDir::new("empty");
        let p = dir.0.join("x.png");
        assert!(matches!(
            plot_tracking(&[], &p, "t"),
            Err(FigureError::Empty { .. })
        ));
        assert!(matches!(
            plot_overlay(&[], &p, "t"),
            Err(FigureError::Empty { .. })
        ));
        assert!(matches!(
            plot_latency(&[("a", vec![(50.0, 0.0)])], &p, "t"),
            Err(FigureError::Empty { .. })
        ));
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_point_count() {
        let n = 100_000;
        let pts = (0..n).map(|i| {
            (
                i as f64,
                if i == 54_321 {
                    9.0
                } else {
                    (i % 10) as f64 * 0.1
                },
            )
        });
        let d = decimate(pts, n, 1000);
        assert!(d.len() <= 1002, "{}", d.len());
        assert!(d.contains(&(54_321.0, 9.0)), "a spike survives decimation");
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order kept");
        let short: Vec<_> = decimate((0..10).map(|i| (i as f64, 1.0)), 10, 1000);
        assert_eq!(short.len(), 10);
    }

    #[test]
    fn tick_labels_drop_trailing_zeros() {
        assert_eq!(tick_label(0.6, 0.6), "0.6");
        assert_eq!(tick_label(10.0, 40.0), "10");
        assert_eq!(tick_label(2.5e-5, 1e-4), "2.5e-5");
        assert_eq!(tick_label(150.0, 300.0), "150");
        assert_eq!(tick_label(0.0, 1.0), "0");
    }

    #[test]
    fn nines_axis_positions() {
        assert!((nines(90.0) - 1.0).abs() < 1e-12);
        assert!((nines(99.9) - 3.0).abs() < 1e-9);
    }
}
