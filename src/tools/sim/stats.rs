//! Motion statistics of a simulated trial, set beside what was asked of it and beside the
//! source report's Table 1 (docs/source-report.md §3.3): wave rates and angles, heave, yaw, and the achieved wave periods.

use super::config::{MEAN_ABS_OVER_RMS, SimConfig};
use super::motion::Motion;

/// Achieved statistics (deg, deg/s, m/s², s).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionStats {
    pub roll_rate_mean_abs_dps: f64,
    pub roll_rate_peak_dps: f64,
    pub roll_peak_deg: f64,
    pub pitch_rate_mean_abs_dps: f64,
    pub pitch_rate_peak_dps: f64,
    pub pitch_peak_deg: f64,
    /// Mean |body yaw rate| (waves and turns), deg/s.
    pub yaw_rate_mean_abs_dps: f64,
    /// RMS vertical acceleration of the roll centre, m/s².
    pub heave_rms_mps2: f64,
    /// Mean zero-up-crossing periods of roll, pitch and heave, s (NaN with fewer than two
    /// crossings).
    pub roll_period_s: f64,
    pub pitch_period_s: f64,
    pub heave_period_s: f64,
}

/// The source report's Table 1 (peak pitch given as 6-7 deg: 6.5 here); NaN where it says nothing.
pub const TABLE_1: MotionStats = MotionStats {
    roll_rate_mean_abs_dps: 15.0,
    roll_rate_peak_dps: 60.0,
    roll_peak_deg: 10.0,
    pitch_rate_mean_abs_dps: 7.1,
    pitch_rate_peak_dps: 30.0,
    pitch_peak_deg: 6.5,
    yaw_rate_mean_abs_dps: f64::NAN,
    heave_rms_mps2: f64::NAN,
    roll_period_s: f64::NAN,
    pitch_period_s: f64::NAN,
    heave_period_s: f64::NAN,
};

/// Counts zero up-crossings of a sampled signal; the mean period between the first and last.
#[derive(Default)]
struct Crossings {
    prev: Option<f64>,
    first_s: Option<f64>,
    last_s: f64,
    n: usize,
}

impl Crossings {
    fn push(&mut self, t: f64, x: f64) {
        if let Some(p) = self.prev {
            if p < 0.0 && x >= 0.0 {
                self.first_s.get_or_insert(t);
                self.last_s = t;
                self.n += 1;
            }
        }
        self.prev = Some(x);
    }

    fn period_s(&self) -> f64 {
        match self.first_s {
            Some(first) if self.n >= 2 => (self.last_s - first) / (self.n - 1) as f64,
            _ => f64::NAN,
        }
    }
}

/// Mean zero up-crossing period of `x` sampled every `dt_s`, between its first and last
/// crossing (NaN with fewer than two).
pub fn up_crossing_period_s(x: &[f64], dt_s: f64) -> f64 {
    let mut c = Crossings::default();
    for (i, v) in x.iter().enumerate() {
        c.push(i as f64 * dt_s, *v);
    }
    c.period_s()
}

/// Samples the motion at `rate_hz` over `duration_s`.
pub fn motion_stats(motion: &Motion, duration_s: f64, rate_hz: f64) -> MotionStats {
    let n = (duration_s * rate_hz).max(1.0) as usize;
    let mut s = MotionStats {
        roll_rate_mean_abs_dps: 0.0,
        roll_rate_peak_dps: 0.0,
        roll_peak_deg: 0.0,
        pitch_rate_mean_abs_dps: 0.0,
        pitch_rate_peak_dps: 0.0,
        pitch_peak_deg: 0.0,
        yaw_rate_mean_abs_dps: 0.0,
        heave_rms_mps2: 0.0,
        roll_period_s: f64::NAN,
        pitch_period_s: f64::NAN,
        heave_period_s: f64::NAN,
    };
    let (mut roll_x, mut pitch_x, mut heave_x) = (
        Crossings::default(),
        Crossings::default(),
        Crossings::default(),
    );
    for k in 0..n {
        let t = k as f64 / rate_hz;
        let m = motion.state(t);
        let p = m.omega.x.to_degrees();
        let q = m.omega.y.to_degrees();
        s.roll_rate_mean_abs_dps += p.abs();
        s.pitch_rate_mean_abs_dps += q.abs();
        s.yaw_rate_mean_abs_dps += m.omega.z.to_degrees().abs();
        s.heave_rms_mps2 += m.heave_accel_mps2 * m.heave_accel_mps2;
        s.roll_rate_peak_dps = s.roll_rate_peak_dps.max(p.abs());
        s.pitch_rate_peak_dps = s.pitch_rate_peak_dps.max(q.abs());
        s.roll_peak_deg = s.roll_peak_deg.max(m.att.x.to_degrees().abs());
        s.pitch_peak_deg = s.pitch_peak_deg.max(m.att.y.to_degrees().abs());
        roll_x.push(t, m.att.x);
        pitch_x.push(t, m.att.y);
        heave_x.push(t, m.heave_accel_mps2);
    }
    s.roll_rate_mean_abs_dps /= n as f64;
    s.pitch_rate_mean_abs_dps /= n as f64;
    s.yaw_rate_mean_abs_dps /= n as f64;
    s.heave_rms_mps2 = (s.heave_rms_mps2 / n as f64).sqrt();
    s.roll_period_s = roll_x.period_s();
    s.pitch_period_s = pitch_x.period_s();
    s.heave_period_s = heave_x.period_s();
    s
}

fn mid(range: (f64, f64)) -> f64 {
    0.5 * (range.0 + range.1)
}

/// What the configuration asked for, in the statistics' terms (NaN where it asks nothing):
/// mean |rate| as `MEAN_ABS_OVER_RMS` × the RMS rate, periods as the middle of their range.
pub fn asked(cfg: &SimConfig) -> MotionStats {
    MotionStats {
        roll_rate_mean_abs_dps: cfg.roll_rate_rms_dps * MEAN_ABS_OVER_RMS,
        roll_rate_peak_dps: f64::NAN,
        roll_peak_deg: f64::NAN,
        pitch_rate_mean_abs_dps: cfg.pitch_rate_rms_dps * MEAN_ABS_OVER_RMS,
        pitch_rate_peak_dps: f64::NAN,
        pitch_peak_deg: f64::NAN,
        yaw_rate_mean_abs_dps: f64::NAN,
        heave_rms_mps2: cfg.heave_accel_rms_mps2,
        roll_period_s: mid(cfg.roll_period_s),
        pitch_period_s: mid(cfg.pitch_period_s),
        heave_period_s: mid(cfg.heave_period_s),
    }
}

fn cell(v: f64) -> String {
    if v.is_nan() {
        "-".to_owned()
    } else {
        format!("{v:.1}")
    }
}

/// A small table of achieved statistics next to what was asked and to Table 1.
pub fn format_table(s: &MotionStats, asked: &MotionStats) -> String {
    let t = TABLE_1;
    let a = asked;
    let rows = [
        (
            "roll rate mean |p|, deg/s",
            s.roll_rate_mean_abs_dps,
            a.roll_rate_mean_abs_dps,
            t.roll_rate_mean_abs_dps,
        ),
        (
            "roll rate peak, deg/s",
            s.roll_rate_peak_dps,
            a.roll_rate_peak_dps,
            t.roll_rate_peak_dps,
        ),
        (
            "roll peak, deg",
            s.roll_peak_deg,
            a.roll_peak_deg,
            t.roll_peak_deg,
        ),
        (
            "roll period, s",
            s.roll_period_s,
            a.roll_period_s,
            t.roll_period_s,
        ),
        (
            "pitch rate mean |q|, deg/s",
            s.pitch_rate_mean_abs_dps,
            a.pitch_rate_mean_abs_dps,
            t.pitch_rate_mean_abs_dps,
        ),
        (
            "pitch rate peak, deg/s",
            s.pitch_rate_peak_dps,
            a.pitch_rate_peak_dps,
            t.pitch_rate_peak_dps,
        ),
        (
            "pitch peak, deg",
            s.pitch_peak_deg,
            a.pitch_peak_deg,
            t.pitch_peak_deg,
        ),
        (
            "pitch period, s",
            s.pitch_period_s,
            a.pitch_period_s,
            t.pitch_period_s,
        ),
        (
            "yaw rate mean |r|, deg/s",
            s.yaw_rate_mean_abs_dps,
            a.yaw_rate_mean_abs_dps,
            t.yaw_rate_mean_abs_dps,
        ),
        (
            "heave RMS, m/s^2",
            s.heave_rms_mps2,
            a.heave_rms_mps2,
            t.heave_rms_mps2,
        ),
        (
            "heave period, s",
            s.heave_period_s,
            a.heave_period_s,
            t.heave_period_s,
        ),
    ];
    let mut out = format!(
        "{:<28} {:>9} {:>9} {:>9}\n",
        "motion", "achieved", "asked", "Table 1"
    );
    for (name, got, asked, want) in rows {
        out.push_str(&format!(
            "{name:<28} {:>9} {:>9} {:>9}\n",
            cell(got),
            cell(asked),
            cell(want)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tools::sim::{SeaState, Simulator};

    #[test]
    fn achieved_motion_is_what_was_asked() {
        for state in [
            SeaState::Calm,
            SeaState::Seed,
            SeaState::Moderate,
            SeaState::Rough,
            SeaState::Beam,
        ] {
            for seed in [1, 2, 3] {
                // The default trial too, once its waves are scaled over the trial.
                let cfg = SimConfig {
                    seed,
                    wave_rms_over_trial: true,
                    ..state.config()
                };
                cfg.validate().unwrap();
                let got = motion_stats(Simulator::new(cfg.clone()).motion(), 300.0, 50.0);
                let want = asked(&cfg);
                let rel = |a: f64, b: f64| (a / b - 1.0).abs();
                let ctx = format!("{state:?} seed {seed}: {got:?} vs {want:?}");
                assert!(
                    rel(got.roll_rate_mean_abs_dps, want.roll_rate_mean_abs_dps) < 0.10,
                    "{ctx}"
                );
                assert!(
                    rel(got.pitch_rate_mean_abs_dps, want.pitch_rate_mean_abs_dps) < 0.12,
                    "{ctx}"
                );
                assert!(rel(got.heave_rms_mps2, want.heave_rms_mps2) < 0.15, "{ctx}");
                // The zero-crossing period of a narrow band of periods is near its middle.
                assert!(rel(got.roll_period_s, want.roll_period_s) < 0.2, "{ctx}");
                assert!(rel(got.heave_period_s, want.heave_period_s) < 0.3, "{ctx}");
            }
        }
    }

    #[test]
    fn rough_sea_rolls_about_forty_degrees() {
        let cfg = SeaState::Rough.config();
        let got = motion_stats(Simulator::new(cfg).motion(), 300.0, 50.0);
        assert!(
            got.roll_peak_deg > 30.0 && got.roll_peak_deg < 50.0,
            "{got:?}"
        );
        let calm = motion_stats(
            Simulator::new(SeaState::Calm.config()).motion(),
            300.0,
            50.0,
        );
        assert!(calm.roll_rate_mean_abs_dps < 6.0, "{calm:?}");
    }

    #[test]
    fn table_prints_dashes_for_unknowns() {
        let cfg = SimConfig::default();
        let got = motion_stats(Simulator::new(cfg.clone()).motion(), 60.0, 50.0);
        let t = format_table(&got, &asked(&cfg));
        assert!(t.contains("heave RMS"), "{t}");
        assert_eq!(t.lines().count(), 12);
        assert!(t.lines().nth(2).is_some_and(|l| l.contains('-')), "{t}");
    }
}
