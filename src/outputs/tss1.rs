//! TSS1, the roll/pitch/heave string echo sounders and multibeams read:
//! `:XXAAAA MHHHHQMRRRR MPPPP\r\n`, 27 characters with the CR LF, no checksum.
//!
//! - `XX`: horizontal acceleration, unsigned hex, 3.83 cm/s² per bit; `AAAA`: vertical
//!   acceleration, 16-bit two's complement hex, 0.0625 cm/s² per bit. Both are sent as 0:
//!   the daemon does not estimate them yet (docs/outputs.md).
//! - `MHHHH`: heave, cm, positive up, sign a space or `-`. Always 0 until heave exists; the
//!   status letter then says the heave is unaided.
//! - `Q`: `U` unaided / `G` speed (GNSS) aided when the filter is converged; lower case
//!   (settling) while it converges or is degraded.
//! - `MRRRR`: roll in 0.01°, positive port side up (starboard down: our sign).
//! - `MPPPP`: pitch in 0.01°, positive bow up (ours).
//!
//! Nothing is sent while the filter is initializing, nor when roll or pitch lies beyond the
//! format's ±99.99° (a clamped value would be a wrong number shown as right).

use super::StreamEncoder;
use super::config::Tss1Config;
use super::rate::Every;
use crate::contract::Message;
use crate::contract::messages::{AttitudeMsg, FilterState};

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

/// One TSS1 string, or None when it may not be sent (see the module doc).
pub fn tss1(m: &AttitudeMsg, heave_m: f64, gnss_aided: bool) -> Option<Vec<u8>> {
    let q = status_letter(m.status, gnss_aided)?;
    let heave = signed_hundredths(heave_m)?;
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
}

impl Tss1 {
    pub fn new(cfg: &Tss1Config) -> Self {
        Self {
            rate: Every::new(cfg.rate_hz),
            gnss_aided: false,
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
            Message::Attitude(m) if self.rate.due(m.imu_time_s) => {
                out.extend(tss1(m, 0.0, self.gnss_aided));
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
        tss1(m, 0.0, aided).map(|b| String::from_utf8(b).unwrap())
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
