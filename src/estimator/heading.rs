//! What a true heading's source says about it. A compass's heading (the compass port's HDT,
//! HDG, HDM, THS, `$PASHR`) is weighed by the configured compass σ and latency, and its
//! deviation and lag are learnt by the filter; a dual-antenna GNSS receiver's (on the GNSS
//! stream, its baseline's offset configured) by its own σ and latency, with no deviation:
//! the offset is fixed and a satellite heading has no magnetic error (docs/model.md §4.5).

use serde::{Deserialize, Serialize};

/// A dual-antenna receiver's heading noise and age (`gnss.heading_std_deg`,
/// `gnss.heading_latency_s`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AntennaHeading {
    /// σ of one heading, deg.
    pub std_deg: f64,
    /// Age of a heading when its line arrives, s (the receiver's computation and output).
    pub latency_s: f64,
}

impl Default for AntennaHeading {
    /// 0.5° (a baseline of about 1 m; longer ones do better) and 0.1 s.
    fn default() -> Self {
        Self {
            std_deg: 0.5,
            latency_s: 0.1,
        }
    }
}

impl AntennaHeading {
    /// Why these values cannot be used (σ in (0, 180] deg, latency in [0, 2] s), naming the
    /// field.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if !(self.std_deg.is_finite() && self.std_deg > 0.0 && self.std_deg <= 180.0) {
            return Err((
                "std_deg",
                format!("{}: must be in (0, 180] deg", self.std_deg),
            ));
        }
        if !(self.latency_s.is_finite() && (0.0..=2.0).contains(&self.latency_s)) {
            return Err((
                "latency_s",
                format!("{}: must be in [0, 2] s", self.latency_s),
            ));
        }
        Ok(())
    }
}

/// Which kind of source a heading came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HeadingOrigin {
    /// A compass: the configured compass σ and latency, its deviation learnt.
    Compass,
    /// A dual-antenna GNSS receiver: its own σ and latency, no deviation.
    Antenna(AntennaHeading),
}

/// One true heading and its source's kind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadingFix {
    /// True heading, deg.
    pub true_deg: f64,
    pub origin: HeadingOrigin,
}

impl HeadingFix {
    /// A compass's true heading, deg.
    pub fn compass(true_deg: f64) -> Self {
        Self {
            true_deg,
            origin: HeadingOrigin::Compass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_antenna_heading_names_the_field_it_cannot_use() {
        assert!(AntennaHeading::default().check().is_ok());
        let bad = |std_deg, latency_s| AntennaHeading { std_deg, latency_s }.check();
        assert_eq!(bad(0.0, 0.1).unwrap_err().0, "std_deg");
        assert_eq!(bad(f64::NAN, 0.1).unwrap_err().0, "std_deg");
        assert_eq!(bad(0.2, -0.1).unwrap_err().0, "latency_s");
        assert_eq!(bad(0.2, 3.0).unwrap_err().0, "latency_s");
    }
}
