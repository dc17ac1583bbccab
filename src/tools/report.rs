//! The report figure: the three gyro-bias estimates over time with their ±1σ bands, the
//! truth and the 0.05 deg/s target band when the truth is known (the source report's Fig. 5,
//! see docs/source-report.md), then one panel per attitude angle, in one image. With truth the
//! attitude panels show the error (estimate − truth) inside the filter's own ±1σ band, which a
//! 300 s run of 1 s waves still shows at a page's width; without it, the angles themselves.
//!
//! This module is pure: [`Figure::new`] turns estimates (and optional truth) into clipped,
//! decimated plot series, and [`draw`] puts them on any plotters backend; [`render_svg`] and
//! [`render_png`] return the encoded image in memory. Reading captures, running the replay and
//! writing the file are the `report` subcommand's job. Text is laid out (and, for PNG, drawn)
//! with DejaVu Sans embedded from the `dejavu` crate, so no system font is needed.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use crate::estimator::Estimate;
use crate::replay::{RMS_FROM_S, TARGET_DPS};
use crate::stream::TruthRow;

/// Axis names, in state order (docs/model.md §2).
pub const AXES: [&str; 3] = ["roll", "pitch", "yaw"];
/// Default image size, px (six stacked panels).
pub const DEFAULT_SIZE: (u32, u32) = (1200, 1800);
/// At most this many points per bias series: a slow signal, one point per pixel is plenty.
const MAX_BIAS_POINTS: usize = 1200;
/// At most this many points per attitude trace: waves of a few seconds' period need more.
const MAX_ATTITUDE_POINTS: usize = 3000;
/// The bias y-range ignores the first tenth of the run, where the 1 deg/s prior σ and the
/// start-up transient would flatten the converged part of the plot.
const BIAS_RANGE_FROM: f64 = 0.1;
/// Narrowest bias y-range, deg/s (a few target widths).
const MIN_BIAS_SPAN_DPS: f64 = 0.2;
/// Widest bias y-range, as a half-span around the truth (or the final estimate), deg/s: the
/// source report's ±1 deg/s bias prior would otherwise flatten a short run's converged part, and at
/// ±0.3 the 0.05 deg/s target band is still a sixth of the panel.
const MAX_BIAS_HALF_SPAN_DPS: f64 = 0.3;
/// Narrowest roll/pitch y-range, deg.
const MIN_ATTITUDE_SPAN_DEG: f64 = 2.0;
/// Narrowest attitude-error y-range, deg.
const MIN_ERROR_SPAN_DEG: f64 = 0.1;
/// Extra room above the data, as a share of the data's span, so the legend in the upper
/// right corner does not cover the series.
const LEGEND_HEADROOM: f64 = 0.4;
/// Truth rows farther than this from an estimate's time are not paired with it, s.
const TRUTH_MATCH_S: f64 = 0.05;
/// Dash and gap of the truth line, px: the same in the panel and in its legend entry.
pub const DASH_PX: u32 = 8;
pub const DASH_GAP_PX: u32 = 5;
/// Length of a line's legend entry, px.
const LEGEND_LINE_PX: i32 = 20;
/// The font family every text element uses (registered from the embedded DejaVu Sans).
pub(crate) const FONT: &str = "sans-serif";

const ESTIMATE_COLOR: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const ATTITUDE_COLOR: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const TRUTH_COLOR: RGBColor = RGBColor(0x20, 0x20, 0x20);
const TARGET_COLOR: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);

/// Errors building or rendering the figure.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("no estimates to plot")]
    Empty,
    #[error("{path}: unknown image format (want .svg or .png)")]
    UnknownFormat { path: PathBuf },
    #[error("estimates csv line {line}: {reason}")]
    Csv { line: usize, reason: String },
    #[error("drawing the figure: {0}")]
    Draw(String),
    #[error("encoding png: {0}")]
    Png(String),
}

pub(crate) fn draw_err<E: std::fmt::Display>(e: E) -> ReportError {
    ReportError::Draw(e.to_string())
}

/// The image formats `report` writes, chosen by the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

impl Format {
    /// `.svg` or `.png` (any case); anything else is an error naming the path.
    pub fn from_path(path: &Path) -> Result<Self, ReportError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("svg") => Ok(Self::Svg),
            Some("png") => Ok(Self::Png),
            _ => Err(ReportError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// What the figure needs of one estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t_s: f64,
    /// Roll, pitch, yaw (true heading, [0, 360)), deg.
    pub att_deg: [f64; 3],
    /// σ of roll, pitch, yaw as published, deg (NaN when a CSV does not have it).
    pub att_std_deg: [f64; 3],
    pub bias_dps: [f64; 3],
    pub bias_std_dps: [f64; 3],
}

impl From<&Estimate> for Sample {
    fn from(e: &Estimate) -> Self {
        Self {
            t_s: e.imu_time_s,
            att_deg: [e.roll_deg, e.pitch_deg, e.yaw_deg],
            att_std_deg: e.std_deg,
            bias_dps: e.bias_dps,
            bias_std_dps: e.bias_std_dps,
        }
    }
}

/// Reads the estimates CSV that `attituded replay DIR --out FILE` writes, by column name. The
/// attitude σ columns are optional (NaN when absent).
pub fn parse_estimates_csv(text: &str) -> Result<Vec<Sample>, ReportError> {
    const STD_COLUMNS: [&str; 3] = ["std_roll_deg", "std_pitch_deg", "std_yaw_deg"];
    const COLUMNS: [&str; 10] = [
        "imu_time_s",
        "roll_deg",
        "pitch_deg",
        "yaw_deg",
        "bias_r_dps",
        "bias_p_dps",
        "bias_y_dps",
        "bias_std_r_dps",
        "bias_std_p_dps",
        "bias_std_y_dps",
    ];
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, h)| h).ok_or(ReportError::Csv {
        line: 1,
        reason: "empty file".into(),
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut idx = [0usize; 10];
    for (slot, col) in idx.iter_mut().zip(COLUMNS) {
        *slot = names
            .iter()
            .position(|n| *n == col)
            .ok_or_else(|| ReportError::Csv {
                line: 1,
                reason: format!("no column {col:?}"),
            })?;
    }
    let std_idx = STD_COLUMNS.map(|col| names.iter().position(|n| *n == col));
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let mut v = [0.0f64; 10];
        for (k, (&j, col)) in idx.iter().zip(COLUMNS).enumerate() {
            let f = fields.get(j).ok_or_else(|| ReportError::Csv {
                line: i + 1,
                reason: format!("missing {col}"),
            })?;
            v[k] = f.trim().parse().map_err(|e| ReportError::Csv {
                line: i + 1,
                reason: format!("{col} {f:?}: {e}"),
            })?;
        }
        let mut att_std_deg = [f64::NAN; 3];
        for ((slot, j), col) in att_std_deg.iter_mut().zip(std_idx).zip(STD_COLUMNS) {
            let Some(j) = j else { continue };
            let f = fields.get(j).ok_or_else(|| ReportError::Csv {
                line: i + 1,
                reason: format!("missing {col}"),
            })?;
            *slot = f.trim().parse().map_err(|e| ReportError::Csv {
                line: i + 1,
                reason: format!("{col} {f:?}: {e}"),
            })?;
        }
        out.push(Sample {
            t_s: v[0],
            att_deg: [v[1], v[2], v[3]],
            att_std_deg,
            bias_dps: [v[4], v[5], v[6]],
            bias_std_dps: [v[7], v[8], v[9]],
        });
    }
    Ok(out)
}

/// A band at each time: (t_s, low, high).
pub type Band = Vec<(f64, f64, f64)>;
/// Polylines: runs of (t_s, value) points, split where a line leaves the y-range or wraps.
pub type Runs = Vec<Vec<(f64, f64)>>;

/// One panel of the figure, its series already clipped to `y_range`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    /// "roll", "pitch" or "yaw".
    pub axis: &'static str,
    /// The y-axis label, with unit.
    pub y_desc: String,
    pub y_range: (f64, f64),
    /// The estimate; on an attitude panel with truth, the error (estimate − truth).
    pub estimate: Runs,
    /// Estimate ± 1σ on a bias panel, 0 ± 1σ on an attitude-error panel; clamped to
    /// `y_range`.
    pub sigma_band: Band,
    /// The truth, when known (bias panels; an error panel's truth is its zero line).
    pub truth: Runs,
    /// Truth ± the 0.05 deg/s target, clamped (bias panels with truth only).
    pub target_band: Band,
    /// Last estimate and its σ (bias panels), for the caption and summaries.
    pub final_value: f64,
    pub final_std: f64,
    /// Attitude panels with truth: RMS error from `RMS_FROM_S` on, deg.
    pub rms_err: Option<f64>,
    /// Attitude panels with truth: share of the samples from `RMS_FROM_S` on whose error is
    /// within ±3σ.
    pub within_3sigma: Option<f64>,
    /// An attitude panel drawn as its error against truth (true) or as the angle (false).
    pub is_error: bool,
}

/// The whole figure's data: three bias panels, then three attitude panels.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub t_range_s: (f64, f64),
    pub bias: [Panel; 3],
    pub attitude: [Panel; 3],
    pub has_truth: bool,
}

impl Figure {
    /// Builds the series from time-ordered samples and (possibly empty) truth rows.
    pub fn new(samples: &[Sample], truth: &[TruthRow]) -> Result<Self, ReportError> {
        let (first, last) = match (samples.first(), samples.last()) {
            (Some(f), Some(l)) => (f, l),
            _ => return Err(ReportError::Empty),
        };
        let t_range_s = (first.t_s, last.t_s.max(first.t_s + 1e-3));
        let matched = match_truth(samples, truth);
        let has_truth = matched.iter().any(Option::is_some);
        let bias = std::array::from_fn(|i| bias_panel(samples, &matched, i, t_range_s));
        let attitude = std::array::from_fn(|i| attitude_panel(samples, &matched, i));
        Ok(Self {
            t_range_s,
            bias,
            attitude,
            has_truth,
        })
    }
}

/// For each sample, the truth row nearest in time (within `TRUTH_MATCH_S`), if any.
fn match_truth<'a>(samples: &[Sample], truth: &'a [TruthRow]) -> Vec<Option<&'a TruthRow>> {
    let mut ti = 0;
    samples
        .iter()
        .map(|s| {
            if truth.is_empty() {
                return None;
            }
            while ti + 1 < truth.len()
                && (truth[ti + 1].t_s - s.t_s).abs() <= (truth[ti].t_s - s.t_s).abs()
            {
                ti += 1;
            }
            let row = &truth[ti];
            ((row.t_s - s.t_s).abs() <= TRUTH_MATCH_S).then_some(row)
        })
        .collect()
}

/// Every `stride`-th index, always with the last one, so at most about `max` points.
fn decimate(n: usize, max: usize) -> impl Iterator<Item = usize> {
    let stride = n.div_ceil(max.max(1)).max(1);
    (0..n).filter(move |&k| k % stride == 0 || k + 1 == n)
}

/// The bias y-range: the first estimate (where the filter started, so the convergence is seen
/// from its start), the estimate from `BIAS_RANGE_FROM` of the run on, its ±σ band from half
/// the run on, and truth ± target over the whole run; then a 10 % margin, at least
/// `MIN_BIAS_SPAN_DPS` tall and, beyond the first estimate, at most 2·`MAX_BIAS_HALF_SPAN_DPS`
/// (around the last truth, else the last estimate), and headroom for the legend.
pub fn bias_y_range(
    samples: &[Sample],
    truth: &[Option<f64>],
    axis: usize,
    t_range_s: (f64, f64),
) -> (f64, f64) {
    let span_s = t_range_s.1 - t_range_s.0;
    let (value_from, sigma_from) = (
        t_range_s.0 + BIAS_RANGE_FROM * span_s,
        t_range_s.0 + 0.5 * span_s,
    );
    let first = samples
        .iter()
        .map(|s| s.bias_dps[axis])
        .find(|v| v.is_finite());
    let (mut lo, mut hi) = first.map_or((f64::INFINITY, f64::NEG_INFINITY), |f| (f, f));
    for s in samples.iter().filter(|s| s.t_s >= value_from) {
        let b = s.bias_dps[axis];
        let sd = if s.t_s >= sigma_from {
            s.bias_std_dps[axis]
        } else {
            0.0
        };
        if b.is_finite() && sd.is_finite() {
            lo = lo.min(b - sd);
            hi = hi.max(b + sd);
        }
    }
    for t in truth.iter().flatten().filter(|t| t.is_finite()) {
        lo = lo.min(t - TARGET_DPS);
        hi = hi.max(t + TARGET_DPS);
    }
    let centre = truth
        .iter()
        .rev()
        .flatten()
        .copied()
        .chain(samples.iter().rev().map(|s| s.bias_dps[axis]))
        .find(|v| v.is_finite());
    if let Some(c) = centre {
        let start = first.unwrap_or(c);
        lo = lo.max((c - MAX_BIAS_HALF_SPAN_DPS / 1.2).min(start));
        hi = hi.min((c + MAX_BIAS_HALF_SPAN_DPS / 1.2).max(start));
    }
    padded(lo, hi, MIN_BIAS_SPAN_DPS)
}

/// Decimals for tick labels: enough to tell ticks about a tenth of the span apart.
fn tick_decimals(range: (f64, f64)) -> usize {
    let step = (range.1 - range.0).abs() / 10.0;
    if step.is_finite() && step > 0.0 {
        (-step.log10()).ceil().clamp(0.0, 4.0) as usize
    } else {
        1
    }
}

/// A tick label with `decimals` decimals; never "-0.0" for a tick at zero.
fn tick_label(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

/// `lo..hi` with a 10 % margin each side, widened about its centre to at least `min_span`,
/// plus `LEGEND_HEADROOM` on top.
fn padded(lo: f64, hi: f64, min_span: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (-min_span / 2.0, min_span / 2.0);
    }
    let centre = (lo + hi) / 2.0;
    let half = ((hi - lo) * 1.2).max(min_span) / 2.0;
    (centre - half, centre + half * (1.0 + 2.0 * LEGEND_HEADROOM))
}

/// Estimate ± σ at each point, clamped to `range`.
pub fn sigma_band(points: &[(f64, f64, f64)], range: (f64, f64)) -> Band {
    points
        .iter()
        .filter(|(t, v, sd)| t.is_finite() && v.is_finite() && sd.is_finite())
        .map(|&(t, v, sd)| {
            (
                t,
                (v - sd).clamp(range.0, range.1),
                (v + sd).clamp(range.0, range.1),
            )
        })
        .collect()
}

/// Splits a polyline into runs inside `lo..=hi`, cutting each segment where it crosses the
/// range's edge, and (with `wrap = Some(period)`) where consecutive values jump by more than
/// half a period (a heading wrapping through 0/360). Non-finite points break the line.
pub fn clip_runs(points: &[(f64, f64)], range: (f64, f64), wrap: Option<f64>) -> Runs {
    let (lo, hi) = range;
    let mut runs = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let flush = |cur: &mut Vec<(f64, f64)>, runs: &mut Runs| {
        if cur.len() >= 2 {
            runs.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    if let [only] = points {
        if only.1 >= lo && only.1 <= hi {
            runs.push(vec![*only]);
        }
        return runs;
    }
    for w in points.windows(2) {
        let (p, q) = (w[0], w[1]);
        let finite = p.0.is_finite() && p.1.is_finite() && q.0.is_finite() && q.1.is_finite();
        let wrapped = wrap.is_some_and(|period| (q.1 - p.1).abs() > period / 2.0);
        if !finite || wrapped {
            flush(&mut cur, &mut runs);
            continue;
        }
        // Liang–Barsky in y only: the parameter interval of p→q inside lo..=hi.
        let dy = q.1 - p.1;
        let (t_in, t_out) = if dy == 0.0 {
            if p.1 < lo || p.1 > hi {
                (1.0, 0.0)
            } else {
                (0.0, 1.0)
            }
        } else {
            let (ta, tb) = ((lo - p.1) / dy, (hi - p.1) / dy);
            (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
        };
        if t_in > t_out {
            flush(&mut cur, &mut runs);
            continue;
        }
        let at = |t: f64| {
            let y = if t == 0.0 {
                p.1
            } else if t == 1.0 {
                q.1
            } else {
                (p.1 + t * dy).clamp(lo, hi)
            };
            (p.0 + t * (q.0 - p.0), y)
        };
        if t_in > 0.0 || cur.is_empty() {
            flush(&mut cur, &mut runs);
            cur.push(at(t_in));
        }
        cur.push(at(t_out));
        if t_out < 1.0 {
            flush(&mut cur, &mut runs);
        }
    }
    flush(&mut cur, &mut runs);
    runs
}

fn bias_panel(
    samples: &[Sample],
    truth: &[Option<&TruthRow>],
    axis: usize,
    t_range_s: (f64, f64),
) -> Panel {
    let truth_b: Vec<Option<f64>> = truth.iter().map(|t| t.map(|r| r.bias_dps[axis])).collect();
    let y_range = bias_y_range(samples, &truth_b, axis, t_range_s);
    let keep: Vec<usize> = decimate(samples.len(), MAX_BIAS_POINTS).collect();
    let est: Vec<(f64, f64, f64)> = keep
        .iter()
        .map(|&k| {
            let s = &samples[k];
            (s.t_s, s.bias_dps[axis], s.bias_std_dps[axis])
        })
        .collect();
    let line: Vec<(f64, f64)> = est.iter().map(|&(t, v, _)| (t, v)).collect();
    let truth_pts: Vec<(f64, f64)> = keep
        .iter()
        .filter_map(|&k| truth_b[k].map(|b| (samples[k].t_s, b)))
        .collect();
    let target: Vec<(f64, f64, f64)> = truth_pts.iter().map(|&(t, b)| (t, b, TARGET_DPS)).collect();
    let (final_value, final_std) = samples.last().map_or((f64::NAN, f64::NAN), |s| {
        (s.bias_dps[axis], s.bias_std_dps[axis])
    });
    Panel {
        axis: AXES[axis],
        y_desc: format!("{} bias (deg/s)", AXES[axis]),
        y_range,
        estimate: clip_runs(&line, y_range, None),
        sigma_band: sigma_band(&est, y_range),
        truth: clip_runs(&truth_pts, y_range, None),
        target_band: sigma_band(&target, y_range),
        final_value,
        final_std,
        ..Panel::default()
    }
}

fn attitude_panel(samples: &[Sample], truth: &[Option<&TruthRow>], axis: usize) -> Panel {
    if truth.iter().any(Option::is_some) {
        error_panel(samples, truth, axis)
    } else {
        angle_panel(samples, axis)
    }
}

/// Roll, pitch or yaw of a truth row, deg.
fn truth_angle(r: &TruthRow, axis: usize) -> f64 {
    [r.roll_deg, r.pitch_deg, r.yaw_deg][axis]
}

/// Estimate − truth, deg; a heading difference wrapped to [−180, 180).
fn angle_error(estimate_deg: f64, truth_deg: f64, axis: usize) -> f64 {
    let e = estimate_deg - truth_deg;
    if axis == 2 {
        (e + 540.0).rem_euclid(360.0) - 180.0
    } else {
        e
    }
}

/// An attitude panel without truth: the angle itself (yaw on the whole circle when it wraps).
fn angle_panel(samples: &[Sample], axis: usize) -> Panel {
    let keep: Vec<usize> = decimate(samples.len(), MAX_ATTITUDE_POINTS).collect();
    let line: Vec<(f64, f64)> = keep
        .iter()
        .map(|&k| (samples[k].t_s, samples[k].att_deg[axis]))
        .collect();
    let wraps = line.windows(2).any(|w| (w[1].1 - w[0].1).abs() > 180.0);
    let (y_range, wrap) = if axis == 2 && wraps {
        // A heading through north: the whole circle, the line broken at the wrap.
        ((0.0, 360.0), Some(360.0))
    } else {
        let (lo, hi) = finite_extent(line.iter().map(|p| p.1));
        let (lo, hi) = padded(lo, hi, MIN_ATTITUDE_SPAN_DEG);
        if axis == 2 {
            ((lo.max(0.0), hi.min(360.0)), Some(360.0))
        } else {
            ((lo, hi), None)
        }
    };
    let last = line.last().map_or(f64::NAN, |p| p.1);
    Panel {
        axis: AXES[axis],
        y_desc: format!("{} (deg)", AXES[axis]),
        y_range,
        estimate: clip_runs(&line, y_range, wrap),
        final_value: last,
        final_std: f64::NAN,
        ..Panel::default()
    }
}

/// An attitude panel with truth: the error (estimate − truth) inside the filter's own ±1σ,
/// which is what tells whether the filter is as good as it says. The y-range covers the error
/// from `RMS_FROM_S` on (or from the middle of a shorter run) and σ over the second half of the
/// run: the start-up, where σ is degrees and falls for a minute or two, is clipped (it is left
/// out of the RMS too), so the converged error and σ stay readable.
fn error_panel(samples: &[Sample], truth: &[Option<&TruthRow>], axis: usize) -> Panel {
    let errors: Vec<Option<(f64, f64, f64)>> = samples
        .iter()
        .zip(truth)
        .map(|(s, t)| {
            let t = (*t)?;
            let e = angle_error(s.att_deg[axis], truth_angle(t, axis), axis);
            e.is_finite().then_some((s.t_s, e, s.att_std_deg[axis]))
        })
        .collect();
    let (t0, t1) = (samples[0].t_s, samples[samples.len() - 1].t_s);
    let sigma_from = t0 + 0.5 * (t1 - t0);
    let error_from = RMS_FROM_S.min(sigma_from);
    let half = errors
        .iter()
        .flatten()
        .filter(|(t, _, _)| *t >= error_from)
        .map(|&(t, e, sd)| {
            let sd = if t >= sigma_from && sd.is_finite() {
                sd
            } else {
                0.0
            };
            e.abs().max(sd)
        })
        .fold(0.0f64, f64::max);
    let y_range = padded(-half, half, MIN_ERROR_SPAN_DEG);
    let keep: Vec<usize> = decimate(samples.len(), MAX_ATTITUDE_POINTS).collect();
    let pts: Vec<(f64, f64, f64)> = keep.iter().filter_map(|&k| errors[k]).collect();
    let line: Vec<(f64, f64)> = pts.iter().map(|&(t, e, _)| (t, e)).collect();
    let band: Vec<(f64, f64, f64)> = pts.iter().map(|&(t, _, sd)| (t, 0.0, sd)).collect();
    // RMS error and the share within 3σ from `RMS_FROM_S` on, as `replay` counts them.
    let (mut sq, mut inside, mut n) = (0.0f64, 0usize, 0usize);
    for &(t, e, sd) in errors.iter().flatten() {
        if t >= RMS_FROM_S {
            sq += e * e;
            inside += usize::from(e.abs() <= 3.0 * sd);
            n += 1;
        }
    }
    let last = line.last().map_or(f64::NAN, |p| p.1);
    Panel {
        axis: AXES[axis],
        y_desc: format!("{} error (deg)", AXES[axis]),
        y_range,
        estimate: clip_runs(&line, y_range, None),
        sigma_band: sigma_band(&band, y_range),
        final_value: last,
        final_std: f64::NAN,
        rms_err: (n > 0).then(|| (sq / n as f64).sqrt()),
        within_3sigma: (n > 0).then(|| inside as f64 / n as f64),
        is_error: true,
        ..Panel::default()
    }
}

/// The least and greatest finite value (±∞ when there is none).
fn finite_extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

/// Registers the embedded DejaVu Sans as `FONT` (idempotent; text layout needs it for SVG
/// too, because plotters measures labels with the same font code).
pub(crate) fn register_font() -> Result<(), ReportError> {
    plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| ReportError::Draw("embedded DejaVu Sans is not a valid font".into()))
}

/// Draws the figure onto `root`: a title, three bias panels, three attitude panels.
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    title: &str,
) -> Result<(), ReportError> {
    register_font()?;
    root.fill(&WHITE).map_err(draw_err)?;
    let body = root.titled(title, (FONT, 26)).map_err(draw_err)?;
    let areas = body.split_evenly((6, 1));
    for (i, (area, panel)) in areas
        .iter()
        .zip(fig.bias.iter().chain(fig.attitude.iter()))
        .enumerate()
    {
        draw_panel(area, fig, panel, i < 3)?;
    }
    root.present().map_err(draw_err)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    panel: &Panel,
    is_bias: bool,
) -> Result<(), ReportError> {
    let (t0, t1) = fig.t_range_s;
    let (y0, y1) = panel.y_range;
    let caption = if is_bias {
        format!(
            "{} gyro bias: final {:+.4} ± {:.4} deg/s",
            panel.axis, panel.final_value, panel.final_std
        )
    } else if panel.is_error {
        let stats = match (panel.rms_err, panel.within_3sigma) {
            (Some(rms), Some(share)) => format!(
                ": RMS {rms:.3} deg, {:.1} % within ±3σ from {RMS_FROM_S:.0} s",
                100.0 * share
            ),
            _ => String::new(),
        };
        format!("{} error (estimate − truth){stats}", panel.axis)
    } else {
        format!("{} angle", panel.axis)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin_left(10)
        .margin_right(20)
        .margin_top(4)
        .margin_bottom(4)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(panel.y_desc.as_str())
        .x_label_formatter(&|t| format!("{t:.0}"))
        .y_label_formatter(&|v| tick_label(*v, tick_decimals(panel.y_range)))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(0xee, 0xee, 0xee))
        .bold_line_style(RGBColor(0xcc, 0xcc, 0xcc))
        .draw()
        .map_err(draw_err)?;

    if !panel.target_band.is_empty() {
        chart
            .draw_series(std::iter::once(band_polygon(
                &panel.target_band,
                TARGET_COLOR.mix(0.18).filled(),
            )))
            .map_err(draw_err)?
            .label(format!("truth ± {TARGET_DPS} deg/s (target)"))
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 20, y + 5)],
                    TARGET_COLOR.mix(0.3).filled(),
                )
            });
    }
    if !panel.sigma_band.is_empty() {
        chart
            .draw_series(std::iter::once(band_polygon(
                &panel.sigma_band,
                ESTIMATE_COLOR.mix(0.25).filled(),
            )))
            .map_err(draw_err)?
            .label("±1σ (filter)")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 20, y + 5)],
                    ESTIMATE_COLOR.mix(0.3).filled(),
                )
            });
    }
    let est_color = if is_bias {
        ESTIMATE_COLOR
    } else {
        ATTITUDE_COLOR
    };
    let est_style = est_color.stroke_width(if is_bias { 2 } else { 1 });
    let est_name = if panel.is_error {
        "estimate − truth"
    } else {
        "estimate"
    };
    for (k, run) in panel.estimate.iter().enumerate() {
        let anno = chart
            .draw_series(LineSeries::new(run.iter().copied(), est_style))
            .map_err(draw_err)?;
        if k == 0 {
            anno.label(est_name).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + LEGEND_LINE_PX, y)], est_color.stroke_width(2))
            });
        }
    }
    // The truth (bias panels) goes on top of the estimate, dark and dashed so both stay
    // visible; its legend entry is dashed the same way.
    let truth_style = TRUTH_COLOR.stroke_width(2);
    for (k, run) in panel.truth.iter().enumerate() {
        let anno = chart
            .draw_series(DashedLineSeries::new(
                run.iter().copied(),
                DASH_PX,
                DASH_GAP_PX,
                truth_style,
            ))
            .map_err(draw_err)?;
        if k == 0 {
            anno.label("truth").legend(move |(x, y)| {
                DashedPathElement::new(
                    [(x, y), (x + LEGEND_LINE_PX, y)],
                    DASH_PX,
                    DASH_GAP_PX,
                    truth_style,
                )
            });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(0xaa, 0xaa, 0xaa))
        .label_font((FONT, 14))
        .draw()
        .map_err(draw_err)?;
    Ok(())
}

/// The closed outline of a band: the upper edge forward, the lower edge back.
fn band_polygon(band: &[(f64, f64, f64)], style: ShapeStyle) -> Polygon<(f64, f64)> {
    let pts: Vec<(f64, f64)> = band
        .iter()
        .map(|&(t, _, hi)| (t, hi))
        .chain(band.iter().rev().map(|&(t, lo, _)| (t, lo)))
        .collect();
    Polygon::new(pts, style)
}

/// The figure as SVG text (text stays `<text>`: no font is needed to view it).
pub fn render_svg(fig: &Figure, title: &str, size: (u32, u32)) -> Result<String, ReportError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        draw(&root, fig, title)?;
    }
    Ok(out)
}

/// The figure as PNG bytes (8-bit RGB).
pub fn render_png(fig: &Figure, title: &str, size: (u32, u32)) -> Result<Vec<u8>, ReportError> {
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root, fig, title)?;
    }
    png_bytes(&rgb, size)
}

/// 8-bit RGB pixels of `size` as PNG bytes.
pub(crate) fn png_bytes(rgb: &[u8], size: (u32, u32)) -> Result<Vec<u8>, ReportError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut writer = enc
            .write_header()
            .map_err(|e| ReportError::Png(e.to_string()))?;
        writer
            .write_image_data(rgb)
            .map_err(|e| ReportError::Png(e.to_string()))?;
    }
    Ok(out)
}

/// Renders in the given format.
pub fn render(
    fig: &Figure,
    title: &str,
    size: (u32, u32),
    format: Format,
) -> Result<Vec<u8>, ReportError> {
    match format {
        Format::Svg => render_svg(fig, title, size).map(String::into_bytes),
        Format::Png => render_png(fig, title, size),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, b: [f64; 3], sd: f64) -> Sample {
        Sample {
            t_s: t,
            att_deg: [5.0 * (t / 3.0).sin(), 2.0, (t * 10.0) % 360.0],
            att_std_deg: [0.1, 0.1, 0.5],
            bias_dps: b,
            bias_std_dps: [sd; 3],
        }
    }

    /// A converging run: the bias goes from 0 to its value with σ falling from 1 deg/s.
    fn converging(n: usize) -> Vec<Sample> {
        let truth = [0.5, -0.7, 0.9];
        (0..n)
            .map(|k| {
                let t = k as f64 * 0.1;
                let w = 1.0 - (-t / 2.0).exp();
                sample(t, truth.map(|b| b * w), 1.0 * (-t / 2.0).exp() + 0.005)
            })
            .collect()
    }

    #[test]
    fn sigma_band_is_estimate_plus_minus_sigma_clamped_to_the_range() {
        let pts = [(0.0, 0.5, 0.1), (1.0, 0.5, 2.0), (2.0, f64::NAN, 0.1)];
        let band = sigma_band(&pts, (0.0, 1.0));
        assert_eq!(band.len(), 2, "non-finite points are dropped");
        assert!((band[0].1 - 0.4).abs() < 1e-12 && (band[0].2 - 0.6).abs() < 1e-12);
        assert_eq!((band[1].1, band[1].2), (0.0, 1.0));
    }

    #[test]
    fn bias_range_shows_the_start_and_truth_and_target_but_not_the_prior() {
        let s = converging(3000);
        let truth: Vec<Option<f64>> = vec![Some(0.5); s.len()];
        let r = bias_y_range(&s, &truth, 0, (0.0, 299.9));
        // The first estimate (0: a cold start) is inside, so the convergence is seen from it.
        assert!(r.0 < s[0].bias_dps[0] && s[0].bias_dps[0] < r.1, "{r:?}");
        assert!(r.0 < 0.45 && r.1 > 0.55, "target band inside: {r:?}");
        // The prior's ±1 deg/s σ at the start does not stretch it: only the start, truth ±
        // target, a 10 % margin and the legend's headroom.
        let (lo, hi) = (
            0.0 - 0.055 - 1e-9,
            0.55 * 1.2 * (1.0 + 2.0 * LEGEND_HEADROOM),
        );
        assert!(r.0 >= lo && r.1 - r.0 <= hi + 1e-9, "{r:?}");
        assert!(r.1 - r.0 >= MIN_BIAS_SPAN_DPS - 1e-12);
    }

    #[test]
    fn bias_range_keeps_a_warm_start_near_truth_tight() {
        // A warm start at the truth: nothing to show below it, the range stays narrow.
        let s: Vec<Sample> = (0..3000)
            .map(|k| sample(k as f64 * 0.1, [0.5, -0.7, 0.9], 0.005))
            .collect();
        let truth: Vec<Option<f64>> = vec![Some(0.5); s.len()];
        let r = bias_y_range(&s, &truth, 0, (0.0, 299.9));
        assert!(r.0 > 0.35 && r.1 < 0.75, "{r:?}");
    }

    #[test]
    fn bias_range_of_a_short_run_is_capped_around_truth() {
        // Still far from converged at the end of the first tenth: σ is 0.5 deg/s at 2 s.
        let s: Vec<Sample> = converging(300)
            .into_iter()
            .map(|mut x| {
                x.bias_std_dps = [(1.0 - x.t_s / 40.0).max(0.01); 3];
                x
            })
            .collect();
        let truth: Vec<Option<f64>> = vec![Some(0.5); s.len()];
        let r = bias_y_range(&s, &truth, 0, (0.0, 29.9));
        // The σ of 0.6 deg/s stretches it no further than the start (0) below and the cap
        // above truth.
        let want = padded(0.0, 0.5 + MAX_BIAS_HALF_SPAN_DPS / 1.2, MIN_BIAS_SPAN_DPS);
        assert!(
            (r.0 - want.0).abs() < 1e-9 && (r.1 - want.1).abs() < 1e-9,
            "{r:?} vs {want:?}"
        );
        assert_eq!(tick_decimals((0.25, 0.85)), 2);
        assert_eq!(tick_label(-1e-17, 1), "0.0");
        assert_eq!(tick_label(-0.04, 1), "0.0");
        assert_eq!(tick_label(-0.2, 1), "-0.2");
        assert_eq!(tick_decimals((-12.0, 12.0)), 0);
        assert_eq!(tick_decimals((28.0, 34.5)), 1);
    }

    #[test]
    fn clip_runs_cuts_at_the_range_edge_and_at_wraps() {
        // Table of (points, range, wrap, expected runs).
        type Case = (Vec<(f64, f64)>, (f64, f64), Option<f64>, Runs);
        let cases: Vec<Case> = vec![
            (
                vec![(0.0, 0.0), (1.0, 1.0)],
                (-1.0, 2.0),
                None,
                vec![vec![(0.0, 0.0), (1.0, 1.0)]],
            ),
            // Leaves through the top at t = 0.5 and comes back at t = 1.5.
            (
                vec![(0.0, 0.0), (1.0, 2.0), (2.0, 0.0)],
                (-1.0, 1.0),
                None,
                vec![vec![(0.0, 0.0), (0.5, 1.0)], vec![(1.5, 1.0), (2.0, 0.0)]],
            ),
            // All outside.
            (vec![(0.0, 5.0), (1.0, 6.0)], (0.0, 1.0), None, vec![]),
            // A heading through north breaks the line instead of drawing across the panel.
            (
                vec![(0.0, 350.0), (1.0, 355.0), (2.0, 2.0), (3.0, 7.0)],
                (0.0, 360.0),
                Some(360.0),
                vec![
                    vec![(0.0, 350.0), (1.0, 355.0)],
                    vec![(2.0, 2.0), (3.0, 7.0)],
                ],
            ),
        ];
        for (pts, range, wrap, want) in cases {
            assert_eq!(clip_runs(&pts, range, wrap), want, "{pts:?}");
        }
    }

    #[test]
    fn figure_has_three_bias_and_three_attitude_panels_within_their_ranges() {
        let s = converging(3000);
        let fig = Figure::new(&s, &[]).unwrap();
        assert!(!fig.has_truth);
        for (p, axis) in fig.bias.iter().zip(AXES) {
            assert_eq!(p.axis, axis);
            assert!(p.truth.is_empty() && p.target_band.is_empty());
            assert!(!p.sigma_band.is_empty() && !p.estimate.is_empty());
            let n: usize = p.estimate.iter().map(Vec::len).sum();
            assert!(n <= MAX_BIAS_POINTS + 10, "decimated: {n}");
            for &(_, v) in p.estimate.iter().flatten() {
                assert!(v >= p.y_range.0 && v <= p.y_range.1);
            }
        }
        assert!((fig.bias[1].final_value + 0.7).abs() < 1e-3);
        assert_eq!(fig.attitude[2].y_range, (0.0, 360.0));
        assert!(matches!(Figure::new(&[], &[]), Err(ReportError::Empty)));
    }

    #[test]
    fn with_truth_the_attitude_panels_show_the_error_inside_its_sigma_band() {
        // Roll = truth + 0.02 sin, pitch = truth − 0.05, yaw across north with +0.3; σ 0.1/0.1/0.5.
        let truth: Vec<TruthRow> = (0..3000)
            .map(|k| {
                let t = k as f64 * 0.1;
                TruthRow {
                    t_s: t,
                    roll_deg: 8.0 * (t * 5.0).sin(),
                    pitch_deg: 3.0 * (t * 4.0).cos(),
                    yaw_deg: (355.0 + t) % 360.0,
                    rate_dps: [0.0; 3],
                    bias_dps: [0.5, -0.7, 0.9],
                    heave_m: 0.0,
                    heave_velocity_mps: 0.0,
                }
            })
            .collect();
        let s: Vec<Sample> = truth
            .iter()
            .map(|r| {
                let mut x = sample(r.t_s, [0.5, -0.7, 0.9], 0.005);
                x.att_deg = [
                    r.roll_deg + 0.02 * (r.t_s * 0.7).sin(),
                    r.pitch_deg - 0.05,
                    (r.yaw_deg + 0.3) % 360.0,
                ];
                x
            })
            .collect();
        let fig = Figure::new(&s, &truth).unwrap();
        for (p, (err_max, sd)) in fig
            .attitude
            .iter()
            .zip([(0.02, 0.1), (0.05, 0.1), (0.3, 0.5)])
        {
            assert!(p.is_error && p.y_desc.contains("error"), "{}", p.axis);
            // The error, not the angle: small, and never the wrap's 360° jump.
            for &(_, e) in p.estimate.iter().flatten() {
                assert!(e.abs() <= err_max + 1e-9, "{} error {e}", p.axis);
            }
            // The band is 0 ± σ, inside the range, and the range holds band and error.
            assert!(!p.sigma_band.is_empty());
            for &(_, lo, hi) in &p.sigma_band {
                assert!(
                    (lo + sd).abs() < 1e-12 && (hi - sd).abs() < 1e-12,
                    "{}",
                    p.axis
                );
            }
            assert!(
                p.y_range.0 <= -sd && p.y_range.1 >= sd,
                "{} {:?}",
                p.axis,
                p.y_range
            );
            assert!(
                p.y_range.1 - p.y_range.0 < 4.0 * sd + 0.2,
                "{} {:?}",
                p.axis,
                p.y_range
            );
            assert_eq!(p.within_3sigma, Some(1.0));
            assert!(p.rms_err.is_some_and(|r| r > 0.0 && r <= err_max + 1e-9));
        }
        // Without truth: the angles themselves.
        let fig = Figure::new(&s, &[]).unwrap();
        assert!(
            fig.attitude
                .iter()
                .all(|p| !p.is_error && p.sigma_band.is_empty())
        );
        assert_eq!(fig.attitude[2].y_range, (0.0, 360.0));
    }

    #[test]
    fn truth_is_matched_by_nearest_time() {
        let s = converging(100);
        let truth: Vec<TruthRow> = (0..1000)
            .map(|k| TruthRow {
                t_s: k as f64 * 0.01,
                roll_deg: 0.0,
                pitch_deg: 0.0,
                yaw_deg: 0.0,
                rate_dps: [0.0; 3],
                bias_dps: [0.5, -0.7, 0.9],
                heave_m: 0.0,
                heave_velocity_mps: 0.0,
            })
            .collect();
        let m = match_truth(&s, &truth);
        assert!(m.iter().all(Option::is_some));
        assert!((m[37].map_or(0.0, |r| r.t_s) - 3.7).abs() < 1e-9);
        let fig = Figure::new(&s, &truth).unwrap();
        assert!(fig.has_truth && !fig.bias[2].target_band.is_empty());
    }

    #[test]
    fn estimates_csv_reads_by_column_name() {
        let text = "imu_time_s,roll_deg,pitch_deg,yaw_deg,p_dps,q_dps,r_dps,std_roll_deg,std_pitch_deg,std_yaw_deg,bias_r_dps,bias_p_dps,bias_y_dps,bias_std_r_dps,bias_std_p_dps,bias_std_y_dps,status\n\
            1.0,2.0,3.0,4.0,0,0,0,0.1,0.1,0.1,0.5,-0.7,0.9,0.01,0.02,0.03,converged\n";
        let s = parse_estimates_csv(text).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].att_deg, [2.0, 3.0, 4.0]);
        assert_eq!(s[0].bias_dps, [0.5, -0.7, 0.9]);
        assert_eq!(s[0].bias_std_dps, [0.01, 0.02, 0.03]);
        assert_eq!(s[0].att_std_deg, [0.1, 0.1, 0.1]);
        // Without the attitude σ columns the σ is unknown, not an error.
        let bare = "imu_time_s,roll_deg,pitch_deg,yaw_deg,bias_r_dps,bias_p_dps,bias_y_dps,bias_std_r_dps,bias_std_p_dps,bias_std_y_dps\n\
            1.0,2.0,3.0,4.0,0.5,-0.7,0.9,0.01,0.02,0.03\n";
        let s = parse_estimates_csv(bare).unwrap();
        assert!(s[0].att_std_deg.iter().all(|v| v.is_nan()));
        let err = parse_estimates_csv("t,x\n1,2\n").unwrap_err().to_string();
        assert!(err.contains("imu_time_s"), "{err}");
        let err = parse_estimates_csv(&text.replace("0.9,", "zz,"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 2") && err.contains("bias_y_dps"),
            "{err}"
        );
    }

    #[test]
    fn format_comes_from_the_extension() {
        assert_eq!(
            Format::from_path(Path::new("a/b.SVG")).unwrap(),
            Format::Svg
        );
        assert_eq!(Format::from_path(Path::new("b.png")).unwrap(), Format::Png);
        let err = Format::from_path(Path::new("out/fig.jpg"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("out/fig.jpg"), "{err}");
    }

    #[test]
    fn svg_and_png_render_with_the_embedded_font() {
        let fig = Figure::new(&converging(600), &[]).unwrap();
        let svg = render_svg(&fig, "test", (800, 1200)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("roll bias (deg/s)"));
        let png = render_png(&fig, "test", (400, 600)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
