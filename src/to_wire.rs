//! The estimator's values as the wire contract's messages. The contract (`crate::contract`)
//! owns its types and knows nothing of the estimator; this is where the two meet, for the
//! daemon's filter thread and for `attituded export`, which publish the same messages.

use crate::contract::messages::{
    AttitudeMsg, DeviationLearnerStatusMsg, DeviationMsg, DeviationStdMsg, FilterState,
    FilterStatusMsg, GyroBiasMsg, Health, HeaveState, MotionMsg, NavigatorStatusMsg, TelemetryMsg,
};
use crate::estimator::deviation::DeviationCurve;
use crate::estimator::heave::{MotionEstimate, MotionStatus};
use crate::estimator::{Estimate, Estimator};
use crate::filter::FilterStatus;

impl From<FilterStatus> for FilterState {
    fn from(s: FilterStatus) -> Self {
        match s {
            FilterStatus::Initializing => Self::Initializing,
            FilterStatus::Converging => Self::Converging,
            FilterStatus::Converged => Self::Converged,
            FilterStatus::Degraded => Self::Degraded,
        }
    }
}

impl From<FilterStatus> for Health {
    fn from(s: FilterStatus) -> Self {
        match s {
            FilterStatus::Converged => Self::Ok,
            FilterStatus::Initializing => Self::Initializing,
            FilterStatus::Converging => Self::Converging,
            FilterStatus::Degraded => Self::Degraded,
        }
    }
}

impl AttitudeMsg {
    pub fn new(e: &Estimate, time_unix_s: f64) -> Self {
        Self {
            imu_time_s: e.imu_time_s,
            time_unix_s,
            roll_deg: e.roll_deg,
            pitch_deg: e.pitch_deg,
            yaw_deg: e.yaw_deg,
            rate_dps: e.rate_dps,
            std_deg: e.std_deg,
            status: e.status.into(),
            zid: None,
        }
    }
}

impl GyroBiasMsg {
    pub fn new(e: &Estimate, time_unix_s: f64) -> Self {
        Self {
            imu_time_s: e.imu_time_s,
            time_unix_s,
            bias_dps: e.bias_dps,
            std_dps: e.bias_std_dps,
            converged: e.converged,
            zid: None,
        }
    }
}

impl FilterStatusMsg {
    /// The filter part of `{prefix}/status` for `est`, whose status (as the caller judged it:
    /// a silent IMU or a closed port makes it `degraded`) is `st`.
    pub fn of(est: &Estimator, st: FilterStatus) -> Self {
        let stats = est.stats();
        Self {
            kind: est.filter_kind().as_str().into(),
            status: st.into(),
            converged: est.estimate().is_some_and(|e: Estimate| e.converged),
            accel_updates: stats.accel_updates,
            accel_rejected: stats.accel_rejected,
            compass_updates: stats.compass_updates,
            compass_rejected: stats.compass_rejected,
            reinitializations: stats.reinitializations,
            numerical_reinitializations: stats.numerical_reinitializations,
            carried_bias_starts: stats.carried_bias_starts,
            warm_starts: stats.warm_starts,
            warm_start_rejected: stats.warm_start_rejected,
            gyro_out_of_range: stats.gyro_out_of_range,
            gyro_step_rejected: stats.gyro_step_rejected,
            gyro_step_accepted: stats.gyro_step_accepted,
            accel_out_of_range: stats.accel_out_of_range,
            accel_contradictions: stats.accel_contradictions,
            compass_contradictions: stats.compass_contradictions,
            gyro_invalid_frames: stats.gyro_invalid_frames,
            accel_invalid_frames: stats.accel_invalid_frames,
            long_gaps: stats.long_gaps,
            compass_untimed: stats.compass_untimed,
            deviation: est.deviation().map(DeviationMsg::from),
            deviation_learner: est.deviation_counters().map(|c| DeviationLearnerStatusMsg {
                headings_used: c.headings_used,
                headings_rejected: c.headings_rejected,
                headings_unreferenced: c.headings_unreferenced,
                courses_used: c.courses_used,
                courses_rejected: c.courses_rejected,
                nonfinite_inputs: c.nonfinite_inputs,
                reference_breaks: c.reference_breaks,
                numerical_resets: c.numerical_resets,
                seeds_rejected: c.seeds_rejected,
            }),
            navigator: est.navigator_stats().map(|n| NavigatorStatusMsg {
                sea_updates: n.sea_updates,
                sea_rejected: n.sea_rejected,
                gnss_velocity_updates: n.gnss_velocity_updates,
                gnss_velocity_rejected: n.gnss_velocity_rejected,
                track_resets: n.track_resets,
            }),
        }
    }
}

impl From<MotionStatus> for HeaveState {
    fn from(s: MotionStatus) -> Self {
        match s {
            MotionStatus::Settling => Self::Settling,
            MotionStatus::Valid => Self::Valid,
            MotionStatus::Invalid => Self::Invalid,
        }
    }
}

impl MotionMsg {
    pub fn new(imu_time_s: f64, m: &MotionEstimate, time_unix_s: f64) -> Self {
        Self {
            imu_time_s,
            time_unix_s,
            heave_m: m.heave_m,
            heave_velocity_mps: m.heave_velocity_mps,
            heave_period_s: m.heave_period_s,
            roll_period_s: m.roll_period_s,
            pitch_period_s: m.pitch_period_s,
            significant_heave_m: m.significant_heave_m,
            heel_deg: m.heel_deg,
            roll_amplitude_port_deg: m.roll_amplitude_port_deg,
            roll_amplitude_starboard_deg: m.roll_amplitude_starboard_deg,
            points_heave_m: m.points_heave_m.clone(),
            delayed_heave_m: m.delayed_heave_m,
            delay_s: m.delay_s,
            status: m.status.into(),
            zid: None,
        }
    }
}

fn round(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

impl TelemetryMsg {
    pub fn new(e: &Estimate, time_unix_s: f64, imu_ok: bool, compass_ok: bool) -> Self {
        Self {
            t: round(e.imu_time_s, 0.01),
            utc: round(time_unix_s, 0.01),
            rpy: [
                round(e.roll_deg, 0.01),
                round(e.pitch_deg, 0.01),
                round(e.yaw_deg, 0.01),
            ],
            sd: e.std_deg.map(|v| round(v, 0.001)),
            b: e.bias_dps.map(|v| round(v, 1e-4)),
            st: e.status.into(),
            imu: imu_ok,
            cmp: compass_ok,
            zid: None,
        }
    }
}

impl From<DeviationCurve> for DeviationMsg {
    fn from(c: DeviationCurve) -> Self {
        Self {
            a_deg: c.a_deg,
            b_deg: c.b_deg,
            c_deg: c.c_deg,
            lag_s: c.lag_s,
            std: DeviationStdMsg {
                a_deg: c.std.a_deg,
                b_deg: c.std.b_deg,
                c_deg: c.std.c_deg,
                lag_s: c.std.lag_s,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    //! Each conversion against the contract's pinned messages (`contract::messages::tests`):
    //! the estimate below is the one those bytes were pinned from.

    use super::*;
    use crate::contract::messages::tests::{UTC, attitude, gyro_bias, telemetry};

    fn estimate() -> Estimate {
        Estimate {
            imu_time_s: 123.456789,
            roll_deg: -1.2345678,
            pitch_deg: 2.3456789,
            yaw_deg: 359.987654,
            rate_dps: [0.1, -0.25, 3.0],
            std_deg: [0.0123456, 0.0234567, 0.3456789],
            bias_dps: [0.00123456, -0.00234567, 0.0345678],
            bias_std_dps: [0.0001, 0.0002, 0.0003],
            status: FilterStatus::Converged,
            converged: true,
        }
    }

    #[test]
    fn the_messages_of_an_estimate_are_the_pinned_ones() {
        let e = estimate();
        assert_eq!(AttitudeMsg::new(&e, UTC), attitude(FilterState::Converged));
        let degraded = Estimate {
            status: FilterStatus::Degraded,
            ..e
        };
        assert_eq!(
            AttitudeMsg::new(&degraded, UTC),
            attitude(FilterState::Degraded)
        );
        assert_eq!(GyroBiasMsg::new(&e, UTC), gyro_bias());
        let converging = Estimate {
            status: FilterStatus::Converging,
            ..e
        };
        assert_eq!(
            TelemetryMsg::new(&converging, UTC, true, false),
            telemetry()
        );
    }

    #[test]
    fn health_is_the_filter_status_with_converged_read_as_ok() {
        let table = [
            (FilterStatus::Initializing, Health::Initializing),
            (FilterStatus::Converging, Health::Converging),
            (FilterStatus::Converged, Health::Ok),
            (FilterStatus::Degraded, Health::Degraded),
        ];
        for (f, h) in table {
            assert_eq!(Health::from(f), h);
            assert_eq!(FilterState::from(f).as_str(), f.as_str());
        }
    }

    #[test]
    fn heave_states_and_deviation_curves_keep_their_words_and_fields() {
        for (s, h) in [
            (MotionStatus::Settling, HeaveState::Settling),
            (MotionStatus::Valid, HeaveState::Valid),
            (MotionStatus::Invalid, HeaveState::Invalid),
        ] {
            assert_eq!(HeaveState::from(s), h);
        }
        // The contract's copy of the curve serialises as the estimator's own did.
        let c = DeviationCurve {
            a_deg: Some(1.5),
            b_deg: -2.25,
            c_deg: 0.5,
            lag_s: 0.3,
            std: crate::estimator::deviation::DeviationStd {
                a_deg: Some(0.25),
                b_deg: 0.125,
                c_deg: 0.0625,
                lag_s: 0.05,
            },
        };
        assert_eq!(
            serde_json::to_string(&DeviationMsg::from(c)).unwrap(),
            serde_json::to_string(&c).unwrap()
        );
    }
}
