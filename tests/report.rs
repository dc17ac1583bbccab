//! The `report` subcommand of the built binary: a simulated trial rendered to SVG and PNG, the
//! SVG parsed back for its series and legend, and the figure's series checked against the
//! injected biases.

use std::path::Path;
use std::process::{Command, Output};

use attituded::pipeline::Pipeline;
use attituded::replay;
use attituded::settings::ReplaySettings;
use attituded::stream::capture::Capture;
use attituded::tools::report::{DASH_PX, Figure, Sample};

/// The biases the source report injected and the simulator's default trial reproduces, deg/s
/// (docs/source-report.md).
const INJECTED_DPS: [f64; 3] = [0.5, -0.7, 0.9];
const BIAS_COLOR: &str = "#1F77B4";
const TRUTH_COLOR: &str = "#202020";

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_attituded"))
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn simulate(dir: &Path, seconds: u32) {
    ok(bin()
        .args([
            "simulate",
            "--duration",
            &seconds.to_string(),
            "--seed",
            "2",
            "--out",
        ])
        .arg(dir)
        .output()
        .unwrap());
}

/// A `<polyline>`'s stroke colour, opacity and points, px.
type Polyline = (String, String, Vec<(f64, f64)>);

/// Every `<polyline>` in an SVG written by plotters.
fn polylines(svg: &str) -> Vec<Polyline> {
    let attr = |el: &str, name: &str| -> String {
        let key = format!(" {name}=\"");
        el.find(&key)
            .map(|i| {
                let rest = &el[i + key.len()..];
                rest[..rest.find('"').unwrap()].to_string()
            })
            .unwrap_or_default()
    };
    svg.split("<polyline")
        .skip(1)
        .map(|el| {
            let el = &el[..el.find("/>").unwrap()];
            let pts = attr(el, "points")
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (attr(el, "stroke"), attr(el, "opacity"), pts)
        })
        .collect()
}

#[test]
fn report_renders_the_bias_series_with_truth_into_svg_and_png() {
    let tmp = tempfile::tempdir().unwrap();
    let cap = tmp.path().join("trial");
    simulate(&cap, 60);
    let svg_path = tmp.path().join("fig.svg");
    let stdout = ok(bin()
        .arg("report")
        .arg(&cap)
        .arg("--out")
        .arg(&svg_path)
        .output()
        .unwrap());
    assert!(stdout.contains("with truth"), "{stdout}");

    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.len() > 50_000, "svg only {} bytes", svg.len());
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for label in [
        "roll bias (deg/s)",
        "pitch bias (deg/s)",
        "yaw bias (deg/s)",
        "roll error (deg)",
        "pitch error (deg)",
        "yaw error (deg)",
        "estimate − truth",
        "within ±3σ",
        "time (s)",
        "±1σ (filter)",
        "truth ± 0.05 deg/s (target)",
    ] {
        assert!(svg.contains(label), "no {label:?} in the svg");
    }
    // Six σ bands (three biases, three attitude errors) and three target bands, filled and
    // translucent.
    assert_eq!(svg.matches("<polygon opacity=\"0.25\"").count(), 6);
    assert_eq!(svg.matches("<polygon opacity=\"0.18\"").count(), 3);

    let lines = polylines(&svg);
    // The three bias estimates: long blue lines (the legend's blue swatches have 2 points).
    let estimates: Vec<&Vec<(f64, f64)>> = lines
        .iter()
        .filter(|(s, _, p)| s == BIAS_COLOR && p.len() > 100)
        .map(|(_, _, p)| p)
        .collect();
    assert_eq!(estimates.len(), 3, "bias estimate lines");
    // The truth is dashed (many short dark pieces), each piece level: a constant bias.
    let dashes: Vec<&Vec<(f64, f64)>> = lines
        .iter()
        .filter(|(s, o, _)| s == TRUTH_COLOR && o == "1")
        .map(|(_, _, p)| p)
        .collect();
    assert!(dashes.len() > 30, "{} truth dashes", dashes.len());
    assert!(dashes.iter().all(|d| d.iter().all(|p| p.1 == d[0].1)));
    // Its legend entry is dashed too: no dark piece is longer than a dash (a solid legend
    // line would be 20 px).
    for d in &dashes {
        let (x0, x1) = d
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0), b.max(p.0))
            });
        assert!(
            x1 - x0 <= f64::from(DASH_PX) + 0.5,
            "a solid truth piece {x0}..{x1}"
        );
    }
    // Each estimate ends on its own panel's truth line (within 3 px): the filter converged
    // and the series are drawn in the right panels, top to bottom roll, pitch, yaw.
    let mut ends_on: Vec<f64> = estimates
        .iter()
        .map(|e| {
            let y_end = e.last().unwrap().1;
            let nearest = dashes
                .iter()
                .map(|d| d[0].1)
                .min_by(|a, b| (a - y_end).abs().total_cmp(&(b - y_end).abs()))
                .unwrap();
            assert!(
                (nearest - y_end).abs() <= 3.0,
                "end {y_end} vs truth {nearest}"
            );
            nearest
        })
        .collect();
    let in_order = ends_on.clone();
    ends_on.sort_by(f64::total_cmp);
    ends_on.dedup();
    assert_eq!(ends_on.len(), 3, "one truth line per panel");
    assert_eq!(in_order, ends_on, "panels top to bottom");

    // The summary line names the final biases: near the injected ones.
    let finals: Vec<f64> = ["roll ", "pitch ", "yaw "]
        .iter()
        .map(|k| {
            let i = stdout
                .find(&format!("{k}+"))
                .or(stdout.find(&format!("{k}-")));
            let rest = &stdout[i.unwrap() + k.len()..];
            rest[..rest.find(' ').unwrap()].parse().unwrap()
        })
        .collect();
    for (f, b) in finals.iter().zip(INJECTED_DPS) {
        assert!((f - b).abs() <= 0.05, "final {finals:?}");
    }

    let png_path = tmp.path().join("fig.png");
    ok(bin()
        .arg("report")
        .arg(&cap)
        .arg("--out")
        .arg(&png_path)
        .output()
        .unwrap());
    let png = std::fs::read(&png_path).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 20_000, "png only {} bytes", png.len());
}

#[test]
fn figure_series_are_estimate_sigma_and_truth_of_the_replay() {
    let tmp = tempfile::tempdir().unwrap();
    let cap = tmp.path().join("trial");
    simulate(&cap, 40);
    let capture = Capture::load(&cap).unwrap();
    let settings = ReplaySettings::parse(capture.estimator_toml.as_deref().unwrap()).unwrap();
    let pipeline = Pipeline::new(
        settings.imu_format,
        settings.compass_correction(),
        settings.estimator.clone(),
    );
    let run = replay::run(&capture, pipeline, 20.0);
    let samples: Vec<Sample> = run.estimates.iter().map(Sample::from).collect();
    let fig = Figure::new(&samples, &capture.truth).unwrap();
    assert!(fig.has_truth);
    for (p, b) in fig.bias.iter().zip(INJECTED_DPS) {
        let (lo, hi) = p.y_range;
        assert!(
            lo < b - 0.05 && hi > b + 0.05,
            "{} range {:?}",
            p.axis,
            p.y_range
        );
        // The start of the convergence is shown: the first estimate is inside the range.
        let i = ["roll", "pitch", "yaw"]
            .iter()
            .position(|a| *a == p.axis)
            .unwrap();
        let first = samples[0].bias_dps[i];
        assert!(
            lo < first && first < hi,
            "{} first estimate {first} outside {lo}..{hi}",
            p.axis
        );
        // The prior's ±1 deg/s σ around the start would need more than 2 deg/s.
        assert!(
            hi - lo < 2.0,
            "{} range flattened by the prior: {lo}..{hi}",
            p.axis
        );
        for &(_, v) in p.truth.iter().flatten() {
            assert!((v - b).abs() < 1e-9);
        }
        assert!(
            (p.final_value - b).abs() <= 0.05,
            "{} final {}",
            p.axis,
            p.final_value
        );
        // Where the band is not clamped, it is the estimate ± σ of a sample.
        let last = samples.last().unwrap();
        let &(t, blo, bhi) = p.sigma_band.last().unwrap();
        assert_eq!(t, last.t_s);
        assert!((blo - (last.bias_dps[i] - last.bias_std_dps[i])).abs() < 1e-12);
        assert!((bhi - (last.bias_dps[i] + last.bias_std_dps[i])).abs() < 1e-12);
        assert!(
            p.sigma_band
                .iter()
                .all(|&(_, l, h)| l >= lo && h <= hi && l <= h)
        );
    }
}

#[test]
fn report_reads_an_estimates_csv_and_rejects_unknown_formats() {
    let tmp = tempfile::tempdir().unwrap();
    let cap = tmp.path().join("trial");
    simulate(&cap, 30);
    let csv = tmp.path().join("est.csv");
    ok(bin()
        .arg("replay")
        .arg(&cap)
        .args(["--sample-rate", "20", "--out"])
        .arg(&csv)
        .output()
        .unwrap());
    let svg_path = tmp.path().join("from-csv.svg");
    let stdout = ok(bin()
        .arg("report")
        .arg(&csv)
        .arg("--out")
        .arg(&svg_path)
        .output()
        .unwrap());
    assert!(!stdout.contains("with truth"), "{stdout}");
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.contains("yaw bias (deg/s)") && !svg.contains("(target)"));

    let bad = tmp.path().join("fig.jpg");
    let out = bin()
        .arg("report")
        .arg(&cap)
        .arg("--out")
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&*bad.to_string_lossy()) && err.contains(".svg or .png"),
        "{err}"
    );
    assert!(!bad.exists());
}

/// `report --heave` on a simulated 8 s sea of 1.5 m: a minute of truth, real-time and
/// delayed heave, their errors against the truth printed and in the legend, within the
/// targets (5 %, 2 %); and a clear refusal of an estimates CSV, which has no bytes to replay.
#[test]
fn report_heave_draws_a_minute_of_truth_real_time_and_delayed_heave() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    ok(bin()
        .args(["simulate", "--duration", "400", "--seed", "8"])
        .args([
            "--heave-rms-mps2",
            "0.462",
            "--heave-period-s",
            "6.8,9.2",
            "--out",
        ])
        .arg(&cap)
        .output()
        .unwrap());
    let svg = dir.path().join("heave.svg");
    let stdout = ok(bin()
        .arg("report")
        .arg(&cap)
        .args(["--heave", "--out"])
        .arg(&svg)
        .output()
        .unwrap());
    let cm = |what: &str| -> f64 {
        let rest = stdout
            .split(what)
            .nth(1)
            .unwrap_or_else(|| panic!("{stdout}"));
        rest.trim_start()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (rt, delayed) = (cm("real time"), cm("delayed"));
    assert!(rt <= 7.5 && delayed <= 3.0 && delayed < rt, "{stdout}");
    let text = std::fs::read_to_string(&svg).unwrap();
    for needle in ["truth", "real-time heave:", "delayed heave:", "positive up"] {
        assert!(text.contains(needle), "{needle}");
    }
    assert!(polylines(&text).len() >= 3, "three series");
    let csv = dir.path().join("est.csv");
    std::fs::write(&csv, "t_s\n").unwrap();
    let out = bin()
        .arg("report")
        .arg(&csv)
        .args(["--heave", "--out"])
        .arg(dir.path().join("x.svg"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is not a capture directory"), "{err}");
}
