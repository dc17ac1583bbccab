//! Two IMU faults the framer cannot name on its own: bytes that keep arriving while no frame
//! decodes (a wrong frame format or baud), and a frame rate far from the configured one. Pure
//! logic on host times; the filter thread logs and publishes what it finds.

/// Bytes without a decoded frame for at least this long, s, …
pub const UNDECODABLE_AFTER_S: f64 = 2.0;
/// … and at least this many frames' worth of them, mark the input undecodable.
pub const UNDECODABLE_MIN_FRAMES: u64 = 2;
/// The measured IMU rate over a status period may be this fraction of the nominal one, and
/// no less or more, for health `ok`.
pub const RATE_LOW: f64 = 0.8;
pub const RATE_HIGH: f64 = 1.2;

/// What the watch saw when it found the input undecodable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Undecodable {
    /// Bytes since the last decoded frame (or since the bytes started).
    pub bytes: u64,
    /// Over this long, s.
    pub secs: f64,
}

/// Watches one port's bytes against its decoded frames.
#[derive(Clone, Debug)]
pub struct UndecodableWatch {
    frame_len: u64,
    /// Host time of the first byte since the last decoded frame.
    since: Option<f64>,
    bytes: u64,
    last_bytes_s: f64,
    active: bool,
    total_s: f64,
}

impl UndecodableWatch {
    pub fn new(frame_len: usize) -> Self {
        Self {
            frame_len: frame_len as u64,
            since: None,
            bytes: 0,
            last_bytes_s: f64::NEG_INFINITY,
            active: false,
            total_s: 0.0,
        }
    }

    /// `n` bytes arrived at host time `t` (s) and `decoded` frames came out of them. Some
    /// while the input is undecodable.
    pub fn on_bytes(&mut self, t: f64, n: usize, decoded: u64) -> Option<Undecodable> {
        if self.active {
            self.total_s += (t - self.last_bytes_s).clamp(0.0, UNDECODABLE_AFTER_S);
        }
        if decoded > 0 {
            self.since = None;
            self.bytes = 0;
            self.active = false;
            self.last_bytes_s = t;
            return None;
        }
        // A pause in the bytes longer than the window starts a new one.
        let start = match self.since {
            Some(s) if t - self.last_bytes_s <= UNDECODABLE_AFTER_S => s,
            _ => {
                self.bytes = 0;
                self.active = false;
                t
            }
        };
        self.since = Some(start);
        self.bytes += n as u64;
        self.last_bytes_s = t;
        let secs = t - start;
        if !self.active
            && secs >= UNDECODABLE_AFTER_S
            && self.bytes >= UNDECODABLE_MIN_FRAMES * self.frame_len
        {
            self.active = true;
            self.total_s += secs;
        }
        self.active.then_some(Undecodable {
            bytes: self.bytes,
            secs,
        })
    }

    /// The input is undecodable now: bytes arrived within the window and none decoded.
    pub fn active(&self, now: f64) -> bool {
        self.active && now - self.last_bytes_s <= UNDECODABLE_AFTER_S
    }

    /// Host seconds spent undecodable since the start.
    pub fn total_s(&self) -> f64 {
        self.total_s
    }
}

/// Why a measured IMU rate is not the nominal one, or None when it is within
/// [`RATE_LOW`, `RATE_HIGH`] of it.
pub fn rate_reason(measured_hz: f64, nominal_hz: f64) -> Option<String> {
    let ratio = measured_hz / nominal_hz;
    let which = if ratio < RATE_LOW {
        "imu_rate_low"
    } else if ratio > RATE_HIGH {
        "imu_rate_high"
    } else {
        return None;
    };
    Some(format!(
        "{which}: {measured_hz:.1} Hz measured, {nominal_hz} Hz configured (imu_rate_hz), \
         {:.0} % of it",
        ratio * 100.0
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_that_never_decode_are_found_after_the_window() {
        let mut w = UndecodableWatch::new(36);
        // 38-byte frames at 1 kHz, read every 10 ms, none decoding.
        let mut found = None;
        for k in 0..300 {
            let t = k as f64 * 0.01;
            let r = w.on_bytes(t, 380, 0);
            if k < 200 {
                assert_eq!(r, None, "at {t} s");
            } else if found.is_none() {
                found = r;
            }
        }
        let u = found.unwrap();
        assert!((u.secs - 2.0).abs() < 1e-9 && u.bytes == 201 * 380, "{u:?}");
        assert!(w.active(2.99) && !w.active(5.5));
        assert!((w.total_s() - 2.99).abs() < 1e-9, "{}", w.total_s());
        // One decoded frame ends it.
        assert_eq!(w.on_bytes(3.0, 36, 1), None);
        assert!(!w.active(3.0));
        assert_eq!(w.on_bytes(3.01, 380, 0), None);
    }

    #[test]
    fn a_trickle_or_a_pause_is_not_undecodable() {
        let mut w = UndecodableWatch::new(36);
        // 50 bytes over 3 s: less than two frames' worth.
        for k in 0..=30 {
            assert_eq!(
                w.on_bytes(k as f64 * 0.1, if k < 2 { 25 } else { 0 }, 0),
                None
            );
        }
        // Two bursts 3 s apart: the pause restarts the window.
        let mut w = UndecodableWatch::new(36);
        assert_eq!(w.on_bytes(0.0, 1000, 0), None);
        assert_eq!(w.on_bytes(3.0, 1000, 0), None);
        assert_eq!(w.total_s(), 0.0);
    }

    #[test]
    fn the_rate_is_judged_against_the_nominal_one() {
        assert_eq!(rate_reason(1000.0, 1000.0), None);
        assert_eq!(rate_reason(850.0, 1000.0), None);
        assert_eq!(rate_reason(1150.0, 1000.0), None);
        let low = rate_reason(100.0, 1000.0).unwrap();
        assert!(
            low.starts_with("imu_rate_low: 100.0 Hz measured, 1000 Hz"),
            "{low}"
        );
        assert!(
            rate_reason(5000.0, 1000.0)
                .unwrap()
                .starts_with("imu_rate_high")
        );
        assert!(
            rate_reason(0.0, 1000.0)
                .unwrap()
                .starts_with("imu_rate_low")
        );
    }
}
