//! Signal K deltas: `navigation.attitude` (roll, pitch, yaw), `navigation.headingTrue` and
//! `navigation.rateOfTurn`, one JSON delta per frame, for a Signal K server's Signal K input
//! (its NMEA 0183 parser maps no sentence to attitude, so this is how attitude reaches a
//! Signal K boat).
//!
//! Units and signs are Signal K's: radians and rad/s; roll positive listing to starboard,
//! pitch positive bow up, yaw and heading clockwise from true north in [0, 2π), rate of turn
//! positive to starboard (the heading's rate, as `ROT`). Each delta is stamped with the
//! estimate's host UTC time and labelled with the configured `$source`.
//!
//! With heave on (the default), the delta also carries `environment.heave`, m, **positive
//! up** (Signal K states no sign for it), while the heave is `valid`.
//!
//! Signal K has no validity field on a value: nothing is sent while the filter is
//! initializing or degraded, so a server's values go stale (their timestamps say how old)
//! instead of showing an estimate the filter cannot vouch for.

use super::StreamEncoder;
use super::config::SignalKConfig;
use super::heave_slot::HeaveSlot;
use super::nmea0183::heading_rate_dps;
use super::rate::Every;
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterState, HeaveState};

/// The profile's configured name.
pub const NAME: &str = "signalk";

/// `2026-12-17T10:00:00.123Z` (UTC, milliseconds).
pub fn iso8601(unix_s: f64) -> String {
    let ms = (unix_s * 1000.0).round() as i64;
    let (days, ms_of_day) = (ms.div_euclid(86_400_000), ms.rem_euclid(86_400_000));
    let (y, mo, d) = crate::protocol::utc::civil_from_days(days);
    let s = ms_of_day / 1000;
    format!(
        "{y:04}-{mo:02}-{d:02}T{:02}:{:02}:{:02}.{:03}Z",
        s / 3600,
        s / 60 % 60,
        s % 60,
        ms_of_day % 1000
    )
}

/// The delta of one estimate, with `environment.heave` (m, positive up) when `heave_m` is
/// given.
pub fn delta(m: &AttitudeMsg, heave_m: Option<f64>, source: &str) -> serde_json::Value {
    let yaw = m.yaw_deg.rem_euclid(360.0).to_radians();
    let mut d = serde_json::json!({
        "context": "vessels.self",
        "updates": [{
            "$source": source,
            "timestamp": iso8601(m.time_unix_s),
            "values": [
                {
                    "path": "navigation.attitude",
                    "value": {
                        "roll": m.roll_deg.to_radians(),
                        "pitch": m.pitch_deg.to_radians(),
                        "yaw": yaw,
                    }
                },
                {"path": "navigation.headingTrue", "value": yaw},
                {"path": "navigation.rateOfTurn", "value": heading_rate_dps(m).to_radians()},
            ]
        }]
    });
    if let Some(h) = heave_m {
        if let Some(values) = d["updates"][0]["values"].as_array_mut() {
            values.push(serde_json::json!({"path": "environment.heave", "value": h}));
        }
    }
    d
}

/// The Signal K profile.
pub struct SignalK {
    source: String,
    rate: Every,
    heave: HeaveSlot,
}

impl SignalK {
    pub fn new(cfg: &SignalKConfig) -> Self {
        Self {
            source: cfg.source.clone(),
            rate: Every::new(cfg.rate_hz),
            heave: HeaveSlot::default(),
        }
    }
}

impl StreamEncoder for SignalK {
    fn name(&self) -> &'static str {
        NAME
    }

    fn rate_hz(&self) -> f64 {
        self.rate.rate_hz()
    }

    /// One delta per frame, ending in a newline (the server's TCP input reads lines).
    fn encode(&mut self, msg: &Message, out: &mut Vec<Vec<u8>>) {
        if let Message::Motion(m) = msg {
            self.heave.keep(m);
            return;
        }
        let Message::Attitude(m) = msg else { return };
        let due = self.rate.due(m.imu_time_s);
        let trusted = matches!(m.status, FilterState::Converging | FilterState::Converged);
        let finite = [m.roll_deg, m.pitch_deg, m.yaw_deg]
            .iter()
            .chain(&m.rate_dps)
            .all(|v| v.is_finite());
        if due && trusted && finite {
            // Heave only while valid: a Signal K value has no status to say otherwise.
            let heave = self
                .heave
                .at(m.imu_time_s)
                .and_then(|(h, s)| (s == HeaveState::Valid).then_some(h));
            let mut line = delta(m, heave, &self.source).to_string().into_bytes();
            line.push(b'\n');
            out.push(line);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_are_utc_with_milliseconds() {
        assert_eq!(iso8601(0.0), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso8601(1_798_531_200.123_4), "2026-12-29T08:00:00.123Z");
        assert_eq!(iso8601(951_782_399.999_6), "2000-02-29T00:00:00.000Z");
    }

    #[test]
    fn values_are_in_radians_with_signal_ks_signs() {
        let m = AttitudeMsg {
            imu_time_s: 1.0,
            time_unix_s: 0.5,
            roll_deg: 10.0,
            pitch_deg: -5.0,
            yaw_deg: 270.0,
            rate_dps: [0.0, 0.0, -3.0],
            std_deg: [0.1; 3],
            status: FilterState::Converged,
            zid: None,
        };
        let d = delta(&m, None, "attituded");
        let u = &d["updates"][0];
        assert_eq!(u["$source"], "attituded");
        assert_eq!(u["timestamp"], "1970-01-01T00:00:00.500Z");
        let v = &u["values"];
        let near = |x: &serde_json::Value, want: f64| (x.as_f64().unwrap() - want).abs() < 1e-9;
        assert_eq!(v[0]["path"], "navigation.attitude");
        assert!(near(&v[0]["value"]["roll"], 10f64.to_radians()));
        assert!(near(&v[0]["value"]["pitch"], -5f64.to_radians()));
        assert!(near(&v[0]["value"]["yaw"], 1.5 * std::f64::consts::PI));
        assert_eq!(v[1]["path"], "navigation.headingTrue");
        assert!(near(&v[1]["value"], 1.5 * std::f64::consts::PI));
        assert_eq!(v[2]["path"], "navigation.rateOfTurn");
        let r = v[2]["value"].as_f64().unwrap();
        assert!(
            (r + (3.0 * 10f64.to_radians().cos() / 5f64.to_radians().cos()).to_radians()).abs()
                < 1e-9
        );
    }

    /// A level attitude due north at IMU time `t` with `status`.
    fn level(t: f64, status: FilterState) -> AttitudeMsg {
        AttitudeMsg {
            imu_time_s: t,
            time_unix_s: 0.0,
            roll_deg: 0.0,
            pitch_deg: 0.0,
            yaw_deg: 0.0,
            rate_dps: [0.0; 3],
            std_deg: [0.1; 3],
            status,
            zid: None,
        }
    }

    #[test]
    fn nothing_is_sent_while_initializing_or_degraded() {
        let mut e = SignalK::new(&SignalKConfig::default());
        let mut m = level(0.0, FilterState::Initializing);
        let mut out = Vec::new();
        for (i, s) in [
            FilterState::Initializing,
            FilterState::Degraded,
            FilterState::Converging,
        ]
        .into_iter()
        .enumerate()
        {
            m.status = s;
            m.imu_time_s = i as f64;
            e.encode(&Message::Attitude(m.clone()), &mut out);
        }
        assert_eq!(out.len(), 1);
        assert!(out[0].ends_with(b"}\n"));
    }

    #[test]
    fn a_valid_heave_of_the_same_frame_goes_out_as_environment_heave() {
        let mut e = SignalK::new(&SignalKConfig::default());
        let att = |t: f64| level(t, FilterState::Converged);
        let motion = |t: f64, status| crate::contract::messages::MotionMsg::at(t, -0.75, status);
        let heave = |line: &[u8]| {
            let v: serde_json::Value = serde_json::from_slice(line).unwrap();
            v["updates"][0]["values"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["path"] == "environment.heave")
                .map(|p| p["value"].as_f64().unwrap())
        };
        let mut out = Vec::new();
        for (t, status) in [
            (1.0, HeaveState::Valid),
            (2.0, HeaveState::Settling),
            (3.0, HeaveState::Invalid),
        ] {
            e.encode(&Message::Motion(Box::new(motion(t, status))), &mut out);
            e.encode(&Message::Attitude(att(t)), &mut out);
        }
        // No motion for this frame (heave off): no heave.
        e.encode(&Message::Attitude(att(4.0)), &mut out);
        let got: Vec<Option<f64>> = out.iter().map(|l| heave(l)).collect();
        assert_eq!(got, [Some(-0.75), None, None, None]);
    }
}
