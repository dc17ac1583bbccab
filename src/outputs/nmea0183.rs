//! NMEA 0183 out: true heading (`HDT`), rate of turn (`ROT`), pitch and roll as transducer
//! readings (`XDR`) and as iXblue's proprietary `$PHTRO`, and `HDG`. Each sentence has its own
//! rate; the standard ones carry the configured talker. docs/outputs.md has the fields.
//!
//! Signs are each sentence's own:
//! - `HDT`: degrees true, [0, 360), clockwise from north (ours).
//! - `ROT`: the heading's rate of change in degrees per minute, negative when the bow turns
//!   to port. It is the Euler heading rate (q sin φ + r cos φ) / cos θ, not the body rate r:
//!   the two differ when the boat is heeled.
//! - `XDR`: `A,<pitch>,D,PTCH` bow up positive, `A,<roll>,D,ROLL` starboard down (port up)
//!   positive: the same signs as ours.
//! - `$PHTRO`: magnitudes with letters: pitch `M` bow up / `P` bow down, roll `B` port down /
//!   `T` port up. Our positive roll (starboard down) is `T`.
//! - `HDG`: the magnetic heading with the deviation already taken out (so deviation 0.0) and
//!   the configured declination as the variation: a reader adding them gets our true heading.
//!
//! Trust: `ROT` carries a status, `A` while the filter is converging or converged, `V`
//! otherwise (and no rate at all while initializing). The others have no status field, so
//! they are not sent while the filter is initializing or degraded.

use super::StreamEncoder;
use super::config::Nmea0183Config;
use super::rate::Every;
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterState};
use crate::protocol::sentence::encode;

/// The profile's configured name.
pub const NAME: &str = "nmea0183";

/// `$<body>*hh\r\n`, written by the sentence layer.
pub fn sentence(body: &str) -> Vec<u8> {
    encode(body).into_bytes()
}

/// Whether an estimate in this state may be sent without a status field to say otherwise.
fn trusted(s: FilterState) -> bool {
    matches!(s, FilterState::Converging | FilterState::Converged)
}

/// The heading's rate of change, deg/s, from the body rates and the attitude (the Euler
/// kinematics; near ±90° pitch, where it is undefined, the body yaw rate).
pub fn heading_rate_dps(m: &AttitudeMsg) -> f64 {
    let (roll, pitch) = (m.roll_deg.to_radians(), m.pitch_deg.to_radians());
    let [_, q, r] = m.rate_dps;
    if pitch.cos().abs() < 0.1 {
        return r;
    }
    (q * roll.sin() + r * roll.cos()) / pitch.cos()
}

/// `<talker>HDT,<heading>,T`.
pub fn hdt(talker: &str, m: &AttitudeMsg) -> Vec<u8> {
    sentence(&format!("{talker}HDT,{:.2},T", wrap_360(m.yaw_deg)))
}

/// `<talker>ROT,<deg/min>,<A|V>`.
pub fn rot(talker: &str, m: &AttitudeMsg) -> Vec<u8> {
    let valid = if trusted(m.status) { 'A' } else { 'V' };
    let rate = if m.status == FilterState::Initializing {
        String::new()
    } else {
        format!("{:.2}", heading_rate_dps(m) * 60.0)
    };
    sentence(&format!("{talker}ROT,{rate},{valid}"))
}

/// `<talker>XDR,A,<pitch>,D,PTCH,A,<roll>,D,ROLL`.
pub fn xdr(talker: &str, m: &AttitudeMsg) -> Vec<u8> {
    sentence(&format!(
        "{talker}XDR,A,{:.2},D,PTCH,A,{:.2},D,ROLL",
        m.pitch_deg, m.roll_deg
    ))
}

/// `PHTRO,<|pitch|>,<M|P>,<|roll|>,<B|T>`.
pub fn phtro(m: &AttitudeMsg) -> Vec<u8> {
    let pitch_letter = if m.pitch_deg >= 0.0 { 'M' } else { 'P' };
    let roll_letter = if m.roll_deg >= 0.0 { 'T' } else { 'B' };
    sentence(&format!(
        "PHTRO,{:.2},{pitch_letter},{:.2},{roll_letter}",
        m.pitch_deg.abs(),
        m.roll_deg.abs()
    ))
}

/// `<talker>HDG,<magnetic>,0.00,E,<|variation|>,<E|W>`, variation = `declination_deg`.
pub fn hdg(talker: &str, m: &AttitudeMsg, declination_deg: f64) -> Vec<u8> {
    let magnetic = wrap_360(m.yaw_deg - declination_deg);
    let ew = if declination_deg >= 0.0 { 'E' } else { 'W' };
    sentence(&format!(
        "{talker}HDG,{magnetic:.2},0.00,E,{:.2},{ew}",
        declination_deg.abs()
    ))
}

/// [0, 360), never 360.00 once printed to two decimals.
fn wrap_360(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    if w >= 359.995 { 0.0 } else { w }
}

/// The NMEA 0183 profile: every configured sentence at its own rate.
pub struct Nmea0183 {
    talker: String,
    declination_deg: f64,
    hdt: Every,
    rot: Every,
    xdr: Every,
    phtro: Every,
    hdg: Every,
}

impl Nmea0183 {
    /// `declination_deg` is the compass's configured declination (`compass.declination_deg`),
    /// which `HDG` states as the variation.
    pub fn new(cfg: &Nmea0183Config, declination_deg: f64) -> Self {
        Self {
            talker: cfg.talker.clone(),
            declination_deg,
            hdt: Every::new(cfg.hdt_hz),
            rot: Every::new(cfg.rot_hz),
            xdr: Every::new(cfg.xdr_hz),
            phtro: Every::new(cfg.phtro_hz),
            hdg: Every::new(cfg.hdg_hz),
        }
    }
}

impl StreamEncoder for Nmea0183 {
    fn name(&self) -> &'static str {
        NAME
    }

    fn rate_hz(&self) -> f64 {
        [&self.hdt, &self.rot, &self.xdr, &self.phtro, &self.hdg]
            .iter()
            .map(|e| e.rate_hz())
            .fold(0.0, f64::max)
    }

    fn encode(&mut self, msg: &Message, out: &mut Vec<Vec<u8>>) {
        let Message::Attitude(m) = msg else { return };
        let t = m.imu_time_s;
        let ok = trusted(m.status);
        // Each rate is asked on every message, so that a sentence held back while the filter
        // is not trusted comes back on its grid.
        if self.hdt.due(t) && ok {
            out.push(hdt(&self.talker, m));
        }
        if self.rot.due(t) {
            out.push(rot(&self.talker, m));
        }
        if self.xdr.due(t) && ok {
            out.push(xdr(&self.talker, m));
        }
        if self.phtro.due(t) && ok {
            out.push(phtro(m));
        }
        if self.hdg.due(t) && ok {
            out.push(hdg(&self.talker, m, self.declination_deg));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn attitude(roll: f64, pitch: f64, yaw: f64, rate: [f64; 3]) -> AttitudeMsg {
        AttitudeMsg {
            imu_time_s: 0.0,
            time_unix_s: 1.8e9,
            roll_deg: roll,
            pitch_deg: pitch,
            yaw_deg: yaw,
            rate_dps: rate,
            std_deg: [0.05, 0.05, 0.5],
            status: FilterState::Converged,
            zid: None,
        }
    }

    fn text(b: Vec<u8>) -> String {
        String::from_utf8(b).unwrap()
    }

    #[test]
    fn checksums_are_the_xor_between_dollar_and_star() {
        // Published examples: a PHINS log and the classic GPGGA example.
        assert_eq!(
            text(sentence("PHTRO,1.72,M,0.34,T")),
            "$PHTRO,1.72,M,0.34,T*4B\r\n"
        );
        assert_eq!(text(sentence("HEHDT,5.021,T")), "$HEHDT,5.021,T*29\r\n");
    }

    #[test]
    fn each_sentence_has_its_own_signs() {
        let m = attitude(3.5, -2.25, 359.999, [0.0, 0.0, -0.5]);
        assert_eq!(text(hdt("HE", &m)), text(sentence("HEHDT,0.00,T")));
        // -0.5 deg/s about z, heeled 3.5° and pitched 2.25°: -0.5 cos 3.5° / cos 2.25° deg/s.
        assert_eq!(text(rot("HE", &m)), text(sentence("HEROT,-29.97,A")));
        assert_eq!(
            text(xdr("HE", &m)),
            text(sentence("HEXDR,A,-2.25,D,PTCH,A,3.50,D,ROLL"))
        );
        assert_eq!(text(phtro(&m)), text(sentence("PHTRO,2.25,P,3.50,T")));
        let port_down = attitude(-1.0, 4.0, 10.0, [0.0; 3]);
        assert_eq!(
            text(phtro(&port_down)),
            text(sentence("PHTRO,4.00,M,1.00,B"))
        );
        // 10° true with 3° W declination: magnetic 13°.
        assert_eq!(
            text(hdg("HE", &port_down, -3.0)),
            text(sentence("HEHDG,13.00,0.00,E,3.00,W"))
        );
    }

    #[test]
    fn rate_of_turn_is_the_heading_rate_not_the_body_rate() {
        // Heeled 30° to starboard and turning: part of the turn shows on the pitch axis.
        let m = attitude(30.0, 0.0, 90.0, [0.0, 0.5, 0.866_025_4]);
        assert!((heading_rate_dps(&m) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn an_untrusted_estimate_is_marked_or_held_back() {
        let mut e = Nmea0183::new(
            &Nmea0183Config {
                phtro_hz: 10.0,
                hdg_hz: 10.0,
                ..Default::default()
            },
            0.0,
        );
        let mut m = attitude(1.0, 1.0, 1.0, [0.0, 0.0, 1.0]);
        for (status, expect) in [
            (FilterState::Initializing, vec!["$HEROT,,V*"]),
            (FilterState::Degraded, vec!["$HEROT,60.00,V*"]),
            (
                FilterState::Converging,
                vec![
                    "$HEHDT,",
                    "$HEROT,60.00,A*",
                    "$HEXDR,",
                    "$PHTRO,",
                    "$HEHDG,",
                ],
            ),
        ] {
            m.status = status;
            m.imu_time_s += 1.0;
            let mut out = Vec::new();
            e.encode(&Message::Attitude(m.clone()), &mut out);
            let got: Vec<String> = out.into_iter().map(text).collect();
            assert_eq!(got.len(), expect.len(), "{status:?}: {got:?}");
            for (g, x) in got.iter().zip(&expect) {
                assert!(g.starts_with(x), "{status:?}: {g} vs {x}");
            }
        }
    }

    #[test]
    fn each_sentence_goes_at_its_own_rate() {
        let cfg = Nmea0183Config {
            hdt_hz: 10.0,
            rot_hz: 5.0,
            xdr_hz: 0.0,
            ..Default::default()
        };
        let mut e = Nmea0183::new(&cfg, 0.0);
        let mut m = attitude(0.0, 0.0, 0.0, [0.0; 3]);
        let mut out = Vec::new();
        for i in 0..100 {
            m.imu_time_s = i as f64 * 0.01;
            e.encode(&Message::Attitude(m.clone()), &mut out);
        }
        let count = |s: &str| out.iter().filter(|b| b.starts_with(s.as_bytes())).count();
        assert_eq!(
            (count("$HEHDT"), count("$HEROT"), count("$HEXDR")),
            (10, 5, 0)
        );
    }
}
