//! TSS1, the roll/pitch/heave string echo sounders and multibeams read:
//! `:XXAAAA MHHHHQMRRRR MPPPP\r\n`, 27 characters with the CR LF, no checksum.
//!
//! - `XX`: horizontal acceleration, unsigned hex, 3.83 cm/s² per bit; `AAAA`: vertical
//!   acceleration, 16-bit two's complement hex, 0.0625 cm/s² per bit. Both are sent as 0:
//!   the daemon does not estimate them yet (docs/outputs.md).
//! - `MHHHH`: heave, cm, **positive up**, sign a space or `-`: the frame's heave with
//!   heave on (the default, docs/model.md §15), 0 with `[estimator.heave] enabled = false`.
//! - `Q`: `U` unaided / `G` speed (GNSS) aided when the filter is converged (and, with heave
//!   on, the heave valid); lower case (settling) while the filter converges or is degraded, or
//!   the heave settles or is not vouched for.
//! - `MRRRR`: roll in 0.01°, positive port side up (starboard down: our sign).
//! - `MPPPP`: pitch in 0.01°, positive bow up (ours).
//!
//! Nothing is sent while the filter is initializing, nor when roll or pitch lies beyond the
//! format's ±99.99° (a clamped value would be a wrong number shown as right).

use super::StreamEncoder;
use super::config::Tss1Config;
use super::heave_slot::HeaveSlot;
use super::rate::Every;
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterState, HeaveState};

/// The profile's configured name.
pub const NAME: &str = "tss1";

/// `M` and four digits of `value` × 100: `" 0325"`, `"-0003"`; None beyond ±99.99.
fn signed_hundredths(value: f64) -> Option<String> {
    let n = (value * 100.0).round();
    if !n.is_finite() || n.abs() > 9999.0 {
        return None;
    }
    let sign = if n < 0.0 { '-' } else { ' ' };
    Some(format!("{sign}{:04}", n.abs() as u32))
}

/// The status letter: aided or not, settled or settling.
fn status_letter(status: FilterState, gnss_aided: bool) -> Option<char> {
    let letter = if gnss_aided { 'G' } else { 'U' };
    match status {
        FilterState::Converged => Some(letter),
        FilterState::Converging | FilterState::Degraded => Some(letter.to_ascii_lowercase()),
        FilterState::Initializing | FilterState::Unknown => None,
    }
}

/// One TSS1 string, or None when it may not be sent (see the module doc). `heave` is the
/// frame's heave (m, positive up) and its status; None with heave off (sent as 0).
pub fn tss1(
    m: &AttitudeMsg,
    heave: Option<(f64, HeaveState)>,
    gnss_aided: bool,
) -> Option<Vec<u8>> {
    let mut q = status_letter(m.status, gnss_aided)?;
    if heave.is_some_and(|(_, s)| s != HeaveState::Valid) {
        q = q.to_ascii_lowercase();
    }
    // Heave in cm: m × 100, the same four digits as hundredths of a degree.
    let heave = signed_hundredths(heave.map_or(0.0, |(h, _)| h))?;
    let roll = signed_hundredths(m.roll_deg)?;
    let pitch = signed_hundredths(m.pitch_deg)?;
    let (horizontal, vertical) = (0u8, 0i16);
    Some(
        format!(
            ":{horizontal:02X}{:04X} {heave}{q}{roll} {pitch}\r\n",
            vertical as u16
        )
        .into_bytes(),
    )
}

/// The TSS1 profile.
pub struct Tss1 {
    rate: Every,
    /// Whether the latest status said the filter used GNSS speed (`aiding.aiding`).
    gnss_aided: bool,
    heave: HeaveSlot,
}

impl Tss1 {
    pub fn new(cfg: &Tss1Config) -> Self {
        Self {
            rate: Every::new(cfg.rate_hz),
            gnss_aided: false,
            heave: HeaveSlot::default(),
        }
    }
}

impl StreamEncoder for Tss1 {
    fn name(&self) -> &'static str {
        NAME
    }

    fn rate_hz(&self) -> f64 {
        self.rate.rate_hz()
    }

    fn encode(&mut self, msg: &Message, out: &mut Vec<Vec<u8>>) {
        match msg {
            Message::Status(s) => self.gnss_aided = s.aiding.aiding == "gnss",
            Message::Motion(m) => self.heave.keep(m),
            Message::Attitude(m) if self.rate.due(m.imu_time_s) => {
                out.extend(tss1(m, self.heave.at(m.imu_time_s), self.gnss_aided));
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn attitude(roll: f64, pitch: f64, status: FilterState) -> AttitudeMsg {
        AttitudeMsg {
            imu_time_s: 0.0,
            time_unix_s: 0.0,
            roll_deg: roll,
            pitch_deg: pitch,
            yaw_deg: 0.0,
            rate_dps: [0.0; 3],
            std_deg: [0.1; 3],
            status,
            zid: None,
        }
    }

    fn text(m: &AttitudeMsg, aided: bool) -> Option<String> {
        tss1(m, None, aided).map(|b| String::from_utf8(b).unwrap())
    }

    #[test]
    fn fields_signs_and_length_are_the_formats() {
        let s = text(&attitude(-3.25, 3.19, FilterState::Converged), false).unwrap();
        assert_eq!(s, ":000000  0000U-0325  0319\r\n");
        assert_eq!(s.len(), 27, "25 characters and CR LF");
        // Starboard down is positive roll (port side up), bow down negative pitch.
        let s = text(&attitude(12.345, -0.004, FilterState::Converged), true).unwrap();
        assert_eq!(s, ":000000  0000G 1235  0000\r\n");
        let settling = text(&attitude(0.0, -45.0, FilterState::Degraded), false).unwrap();
        assert_eq!(&settling[13..14], "u");
        assert!(settling.ends_with("-4500\r\n"));
    }

    #[test]
    fn nothing_while_initializing_or_beyond_the_formats_range() {
        assert_eq!(
            text(&attitude(1.0, 1.0, FilterState::Initializing), false),
            None
        );
        assert_eq!(
            text(&attitude(120.0, 1.0, FilterState::Converged), false),
            None
        );
        assert_eq!(
            text(&attitude(f64::NAN, 1.0, FilterState::Converged), false),
            None
        );
    }

    #[test]
    fn the_frames_heave_goes_out_in_cm_positive_up_and_settling_heave_lowers_the_letter() {
        let m = attitude(1.0, -2.0, FilterState::Converged);
        let s = |h| String::from_utf8(tss1(&m, h, false).unwrap()).unwrap();
        assert_eq!(
            s(Some((0.4567, HeaveState::Valid))),
            ":000000  0046U 0100 -0200\r\n"
        );
        assert_eq!(
            s(Some((-1.234, HeaveState::Valid))),
            ":000000 -0123U 0100 -0200\r\n"
        );
        assert_eq!(
            s(Some((-1.234, HeaveState::Settling))),
            ":000000 -0123u 0100 -0200\r\n"
        );
        assert_eq!(
            s(Some((0.0, HeaveState::Invalid))),
            ":000000  0000u 0100 -0200\r\n"
        );
        // Through the encoder: the motion message of the attitude's own frame only.
        let mut e = Tss1::new(&Tss1Config::default());
        let motion = |t: f64| crate::contract::messages::MotionMsg {
            heave_period_s: Some(8.0),
            ..crate::contract::messages::MotionMsg::at(t, 0.25, HeaveState::Valid)
        };
        let mut out = Vec::new();
        e.encode(&Message::Motion(Box::new(motion(5.0))), &mut out);
        e.encode(
            &Message::Attitude(AttitudeMsg {
                imu_time_s: 5.0,
                ..m.clone()
            }),
            &mut out,
        );
        e.encode(&Message::Motion(Box::new(motion(5.5))), &mut out);
        e.encode(
            &Message::Attitude(AttitudeMsg {
                imu_time_s: 6.0,
                ..m.clone()
            }),
            &mut out,
        );
        let text: Vec<String> = out
            .into_iter()
            .map(|b| String::from_utf8(b).unwrap())
            .collect();
        assert_eq!(text.len(), 2);
        assert_eq!(&text[0][7..13], "  0025");
        assert_eq!(&text[1][7..13], "  0000");
    }

    #[test]
    fn the_status_letter_follows_the_gnss_aiding_in_the_status() {
        let mut e = Tss1::new(&Tss1Config::default());
        let mut status = crate::contract::messages::StatusMsg::default();
        status.aiding.aiding = "gnss".into();
        let mut out = Vec::new();
        e.encode(&Message::Status(Box::new(status)), &mut out);
        e.encode(
            &Message::Attitude(attitude(1.0, 1.0, FilterState::Converged)),
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0][13], b'G');
    }
}
