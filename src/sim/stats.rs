//! Motion statistics of a simulated trial, set beside the seed's Table 1 (SPEC §1).

use super::motion::Motion;

/// Achieved statistics (deg, deg/s).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MotionStats {
    pub roll_rate_mean_abs_dps: f64,
    pub roll_rate_peak_dps: f64,
    pub roll_peak_deg: f64,
    pub pitch_rate_mean_abs_dps: f64,
    pub pitch_rate_peak_dps: f64,
    pub pitch_peak_deg: f64,
}

/// The seed's Table 1 (peak pitch given as 6-7 deg: 6.5 here).
pub const TABLE_1: MotionStats = MotionStats {
    roll_rate_mean_abs_dps: 15.0,
    roll_rate_peak_dps: 60.0,
    roll_peak_deg: 10.0,
    pitch_rate_mean_abs_dps: 7.1,
    pitch_rate_peak_dps: 30.0,
    pitch_peak_deg: 6.5,
};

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
    };
    for k in 0..n {
        let m = motion.state(k as f64 / rate_hz);
        let p = m.omega.x.to_degrees();
        let q = m.omega.y.to_degrees();
        s.roll_rate_mean_abs_dps += p.abs();
        s.pitch_rate_mean_abs_dps += q.abs();
        s.roll_rate_peak_dps = s.roll_rate_peak_dps.max(p.abs());
        s.pitch_rate_peak_dps = s.pitch_rate_peak_dps.max(q.abs());
        s.roll_peak_deg = s.roll_peak_deg.max(m.att.x.to_degrees().abs());
        s.pitch_peak_deg = s.pitch_peak_deg.max(m.att.y.to_degrees().abs());
    }
    s.roll_rate_mean_abs_dps /= n as f64;
    s.pitch_rate_mean_abs_dps /= n as f64;
    s
}

/// A small table of achieved statistics next to Table 1.
pub fn format_table(s: &MotionStats) -> String {
    let t = TABLE_1;
    let rows = [
        (
            "roll rate mean |p|, deg/s",
            s.roll_rate_mean_abs_dps,
            t.roll_rate_mean_abs_dps,
        ),
        (
            "roll rate peak, deg/s",
            s.roll_rate_peak_dps,
            t.roll_rate_peak_dps,
        ),
        ("roll peak, deg", s.roll_peak_deg, t.roll_peak_deg),
        (
            "pitch rate mean |q|, deg/s",
            s.pitch_rate_mean_abs_dps,
            t.pitch_rate_mean_abs_dps,
        ),
        (
            "pitch rate peak, deg/s",
            s.pitch_rate_peak_dps,
            t.pitch_rate_peak_dps,
        ),
        ("pitch peak, deg", s.pitch_peak_deg, t.pitch_peak_deg),
    ];
    let mut out = format!("{:<28} {:>9} {:>9}\n", "motion", "achieved", "Table 1");
    for (name, got, want) in rows {
        out.push_str(&format!("{name:<28} {got:>9.1} {want:>9.1}\n"));
    }
    out
}
