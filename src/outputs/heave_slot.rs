//! The heave of the frame an attitude belongs to, for the byte-stream profiles that carry
//! heave beside roll and pitch (TSS1, Signal K): the daemon hands over a frame's motion
//! message just before its attitude, and this keeps it until then. Pure.

use crate::contract::messages::{HeaveState, MotionMsg};

/// The latest motion message's IMU time, heave (m, positive up) and status.
#[derive(Clone, Copy, Debug, Default)]
pub struct HeaveSlot {
    latest: Option<(f64, f64, HeaveState)>,
}

impl HeaveSlot {
    /// Keeps `m` for its frame's attitude.
    pub fn keep(&mut self, m: &MotionMsg) {
        self.latest = Some((m.imu_time_s, m.heave_m, m.status));
    }

    /// The heave and its status at the frame of IMU time `imu_time_s`; None when no motion
    /// message came for that frame (heave off, or not yet running).
    pub fn at(&self, imu_time_s: f64) -> Option<(f64, HeaveState)> {
        let (t, heave, status) = self.latest?;
        (t == imu_time_s && heave.is_finite()).then_some((heave, status))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_same_frames_heave_is_given() {
        let mut slot = HeaveSlot::default();
        assert_eq!(slot.at(1.0), None);
        let m = MotionMsg::at(1.0, 0.5, HeaveState::Valid);
        slot.keep(&m);
        assert_eq!(slot.at(1.0), Some((0.5, HeaveState::Valid)));
        assert_eq!(slot.at(1.001), None);
        slot.keep(&MotionMsg {
            heave_m: f64::NAN,
            ..m
        });
        assert_eq!(slot.at(1.0), None);
    }
}
