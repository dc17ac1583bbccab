//! `attituded report LOG --heave`: a minute of heave (docs/model.md §15), the truth (when the
//! capture has it), the real-time heave and the delayed heave on one time axis, each drawn
//! where it is valid, with their RMS errors against the truth in the legend. Pure: the
//! series come in, SVG or PNG bytes go out.

use plotters::prelude::*;

use crate::tools::report::{FONT, Format, ReportError, draw_err, png_bytes, register_font};

/// The image's size, px.
pub const SIZE: (u32, u32) = (1200, 500);

const TRUTH_COLOR: RGBColor = RGBColor(0x20, 0x20, 0x20);
const REAL_TIME_COLOR: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const DELAYED_COLOR: RGBColor = RGBColor(0xd6, 0x27, 0x28);

/// One instant of the figure: IMU time, s, and heave, m, positive up (None: not known or not
/// valid there). The delayed heave is put at the instant it is of, not the one it came at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeavePoint {
    pub t_s: f64,
    pub truth_m: Option<f64>,
    pub real_time_m: Option<f64>,
    pub delayed_m: Option<f64>,
}

/// RMS of `estimate − truth` where both are known, and how many there were.
pub fn rms_error(
    points: &[HeavePoint],
    estimate: impl Fn(&HeavePoint) -> Option<f64>,
) -> (f64, usize) {
    let (se, n) = points
        .iter()
        .filter_map(|p| Some((estimate(p)? - p.truth_m?).powi(2)))
        .fold((0.0, 0usize), |(s, n), e| (s + e, n + 1));
    ((se / n.max(1) as f64).sqrt(), n)
}

/// Stretches of consecutive known values of one series: (t, heave).
type Runs = Vec<Vec<(f64, f64)>>;

/// The runs of consecutive known values of one series.
fn runs(points: &[HeavePoint], value: impl Fn(&HeavePoint) -> Option<f64>) -> Runs {
    let mut out: Runs = Vec::new();
    let mut open = false;
    for p in points {
        match value(p) {
            Some(v) if v.is_finite() => {
                if !open {
                    out.push(Vec::new());
                    open = true;
                }
                if let Some(run) = out.last_mut() {
                    run.push((p.t_s, v));
                }
            }
            _ => open = false,
        }
    }
    out
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[HeavePoint],
    title: &str,
) -> Result<(), ReportError> {
    register_font()?;
    root.fill(&WHITE).map_err(draw_err)?;
    let (t0, t1) = match (points.first(), points.last()) {
        (Some(a), Some(b)) if b.t_s > a.t_s => (a.t_s, b.t_s),
        _ => return Err(ReportError::Empty),
    };
    let all = points
        .iter()
        .flat_map(|p| [p.truth_m, p.real_time_m, p.delayed_m])
        .flatten()
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    if !lo.is_finite() {
        return Err(ReportError::Empty);
    }
    let pad = 0.15 * (hi - lo).max(0.1);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + 2.0 * pad))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("IMU time, s")
        .y_desc("heave, m (positive up)")
        .label_style((FONT, 14))
        .draw()
        .map_err(draw_err)?;
    let (rt_rms, rt_n) = rms_error(points, |p| p.real_time_m);
    let (d_rms, d_n) = rms_error(points, |p| p.delayed_m);
    let label = |name: &str, rms: f64, n: usize| {
        if n > 0 {
            format!("{name}: {:.1} cm RMS from the truth", 100.0 * rms)
        } else {
            name.to_string()
        }
    };
    let series: [(String, RGBColor, u32, Runs); 3] = [
        ("truth".into(), TRUTH_COLOR, 3, runs(points, |p| p.truth_m)),
        (
            label("real-time heave", rt_rms, rt_n),
            REAL_TIME_COLOR,
            2,
            runs(points, |p| p.real_time_m),
        ),
        (
            label("delayed heave", d_rms, d_n),
            DELAYED_COLOR,
            2,
            runs(points, |p| p.delayed_m),
        ),
    ];
    for (name, color, width, series_runs) in series {
        if series_runs.is_empty() {
            continue;
        }
        let style = ShapeStyle::from(color).stroke_width(width);
        for (i, run) in series_runs.into_iter().enumerate() {
            let drawn = chart
                .draw_series(LineSeries::new(run, style))
                .map_err(draw_err)?;
            if i == 0 {
                drawn
                    .label(name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)?;
    root.present().map_err(draw_err)
}

/// The figure in `format`.
pub fn render(points: &[HeavePoint], title: &str, format: Format) -> Result<Vec<u8>, ReportError> {
    match format {
        Format::Svg => {
            let mut out = String::new();
            {
                let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
                draw(&root, points, title)?;
            }
            Ok(out.into_bytes())
        }
        Format::Png => {
            let mut rgb = vec![0u8; SIZE.0 as usize * SIZE.1 as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
                draw(&root, points, title)?;
            }
            png_bytes(&rgb, SIZE)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<HeavePoint> {
        (0..600)
            .map(|k| {
                let t = 100.0 + k as f64 * 0.1;
                let h = 0.5 * (t / 8.0 * std::f64::consts::TAU).sin();
                HeavePoint {
                    t_s: t,
                    truth_m: Some(h),
                    real_time_m: (k % 200 > 10).then_some(h + 0.03),
                    delayed_m: Some(h - 0.01),
                }
            })
            .collect()
    }

    #[test]
    fn the_errors_are_against_the_truth_where_both_are_known() {
        let p = points();
        let (rt, n) = rms_error(&p, |p| p.real_time_m);
        assert!((rt - 0.03).abs() < 1e-9 && n < p.len(), "{rt} {n}");
        let (d, n) = rms_error(&p, |p| p.delayed_m);
        assert!((d - 0.01).abs() < 1e-9 && n == p.len());
        // A gap in the real-time heave breaks its line: three runs.
        assert_eq!(runs(&p, |p| p.real_time_m).len(), 3);
    }

    #[test]
    fn svg_and_png_are_drawn_with_the_legend() {
        let svg = String::from_utf8(render(&points(), "heave", Format::Svg).unwrap()).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"));
        for needle in [
            "real-time heave: 3.0 cm RMS",
            "delayed heave: 1.0 cm RMS",
            "truth",
        ] {
            assert!(svg.contains(needle), "{needle}");
        }
        let png = render(&points(), "heave", Format::Png).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(matches!(
            render(&[], "x", Format::Svg),
            Err(ReportError::Empty)
        ));
    }
}
