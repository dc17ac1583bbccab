//! The estimator's frame and heading steps with the inertial navigator (`filter = "ins"`):
//! the same gap, held-sample, compass and status policy as the report's filter gets
//! (`super`), applied to the navigator (`navigator`).

use nalgebra::{Matrix3, Vector3};

use super::compensation::lever_arm_accel;
use super::consistency::{GYRO_SUSPECT_S, InnovationMean, MEAN_TAU_S};
use super::heading::HeadingOrigin;
use super::heave_alpha;
use super::navigator::Navigator;
use super::probation::{
    ACCEL_TEST_STD_MPS2, Probation, Verdict, attitude_std_on_probation, bias_std_on_probation,
    joint_contradiction, kept_bias_inflation,
};
use super::{
    COMPASS_CONTRADICTION_RUN, COMPASS_FORCE_AFTER, Estimate, Estimator, GAP_TILT_STD_MAX_RAD,
    LONG_GAP_S, OUTAGE_RATE_RPS, OUTAGE_S, ReinitCause, ReinitRecord,
};
use crate::filter::ins::Outcome;
use crate::filter::ins::state::euler_of;

/// What a frame leaves unknown of the motion, for the navigator's attitude σ.
pub(super) struct UnknownMotion {
    /// The gyro sample was held back (a step no hull makes, an axis out of range).
    pub held: bool,
    /// IMU time was settled on a best guess here (`ClockStep::unresolved`).
    pub unresolved: bool,
    /// What a rate in doubt may have turned, body axes, rad² (`gyro_doubt`).
    pub doubt: Option<Matrix3<f64>>,
}

impl Estimator {
    /// One IMU sample through the navigator: start-up, gaps and held samples, strapdown and
    /// the sea's pseudo-measurements, convergence and heave.
    pub(super) fn ins_frame(
        &mut self,
        gyro: &Vector3<f64>,
        accel: &Vector3<f64>,
        accel_ok: bool,
        unknown: &UnknownMotion,
        dt: f64,
    ) {
        let &UnknownMotion {
            held,
            unresolved,
            doubt,
        } = unknown;
        let t = self.imu_time_s;
        let period = 1.0 / self.cfg.imu_rate_hz;
        let g = self.cfg.gravity_mps2;
        if self.nav.as_ref().is_some_and(|n| n.ins().is_none()) {
            let heading = self.start_heading(gyro.z);
            let noise = &self.cfg.noise;
            let prior = self.warm.or_else(|| {
                self.memory.carried(
                    t,
                    noise.gyro_bias_rw_dps_rt_s,
                    self.cfg.reinit_bias_allowance_dps,
                )
            });
            let Some(nav) = self.nav.as_mut() else {
                return;
            };
            let accel_prior = self.warm_accel;
            let up = nav.start_up(
                gyro,
                accel_ok.then_some(accel),
                dt,
                heading,
                prior.as_ref(),
                accel_prior.as_ref(),
            );
            if up {
                self.warm_accel = None;
                if self.warm.take().is_some() {
                    self.stats.warm_starts += 1;
                } else if prior.is_some() {
                    self.stats.carried_bias_starts += 1;
                }
                // A bias the navigator did not learn itself is on probation: a copy started
                // cold checks it.
                self.nav_probation = (prior.is_some() || accel_prior.is_some()).then(|| {
                    let mut shadow = nav.clone();
                    shadow.forget_bias();
                    Probation::new(Box::new(shadow), t)
                });
                self.convergence.reset();
                self.last_compass_applied_s = t;
                self.last_accel_applied_s = t;
                self.prev_rate = None;
            }
            return;
        }
        // A long gap: the motion inside it is unknown; the sample after it is integrated
        // over its own period.
        let gap = dt - period;
        let long = gap > LONG_GAP_S || unresolved;
        let gap_var = long.then(|| {
            (OUTAGE_RATE_RPS * gap.max(0.0))
                .min(GAP_TILT_STD_MAX_RAD)
                .powi(2)
        });
        let dt = if long {
            self.stats.long_gaps += u64::from(gap > LONG_GAP_S);
            self.prev_rate = None;
            self.last_gyro_anomaly_s = t;
            self.heading_mean = InnovationMean::default();
            period
        } else {
            dt
        };
        let unknown = u8::from(held) + u8::from(dt > OUTAGE_S);
        if unknown > 0 {
            self.prev_rate = None;
        }
        let unknown_var = f64::from(unknown) * (OUTAGE_RATE_RPS * dt).powi(2);
        // Both the navigator and a probation's shadow take the sample the same way.
        let one = |nav: &mut Navigator| {
            if let Some(var) = gap_var {
                nav.unknown_motion(var, true);
            }
            if unknown > 0 {
                nav.unknown_motion(unknown_var, dt > OUTAGE_S);
            }
            if let Some(var) = &doubt {
                nav.doubted_motion(var);
            }
            // Without a whole accelerometer sample the hull is taken as unaccelerated.
            let f = match (accel_ok, nav.ins()) {
                (true, _) | (false, None) => *accel,
                (false, Some(ins)) => ins.state().q.inverse() * Vector3::new(0.0, 0.0, -g),
            };
            (nav.step(gyro, &f, dt, t), f)
        };
        if let Some(p) = self.nav_probation.as_mut() {
            one(&mut p.shadow);
        }
        let Some(nav) = self.nav.as_mut() else {
            return;
        };
        let (applied, f) = one(nav);
        if applied == Some(true) {
            self.last_accel_applied_s = t;
        }
        // What the status says aids the estimate: a fresh GNSS speed (the navigator takes its
        // velocity), else the configured speed, else nothing (the GNSS lapses counted).
        self.aiding = self.gnss.horizontal(t, self.cfg.speed_mps).aiding;
        if !nav.ins().is_some_and(|i| i.is_healthy()) {
            self.restart_navigator(ReinitCause::Numerical);
            return;
        }
        self.judge_ins_probation();
        let Some(nav) = self.nav.as_ref() else {
            return;
        };
        let Some(est) = nav.estimate() else {
            return;
        };
        self.convergence.update(est.bias_std.amax().to_degrees());
        self.memory.offer(t, || nav.belief());
        let rate = est.rate;
        let mut lever = Vector3::zeros();
        // Only the heave takes it (`feed_heave` does nothing without it).
        if self.heave.is_some()
            && let (Some(r), Some(prev)) = (self.lever_arm, self.prev_rate)
        {
            // The angular acceleration low-passed, as the report filter's heave takes it: raw,
            // its gyro noise times the rate moved a faint sea's heave by centimetres.
            let alpha = heave_alpha(&mut self.heave_alpha, &((rate - prev) / dt), dt);
            lever = lever_arm_accel(&rate, &alpha, &r);
        }
        self.prev_rate = Some(rate);
        self.feed_heave(&(f - lever), dt, long, accel_ok);
    }

    /// Starts the navigator again (and drops a probation's shadow), keeping what it was for
    /// the log; the bias memory carries the gyro bias into the next start.
    pub(super) fn restart_navigator(&mut self, cause: ReinitCause) {
        self.stats.reinitializations += 1;
        if cause == ReinitCause::Numerical {
            self.stats.numerical_reinitializations += 1;
        }
        let Some(nav) = self.nav.as_mut() else {
            return;
        };
        self.last_reinit = nav.attitude_estimate().map(|a| ReinitRecord {
            imu_time_s: self.imu_time_s,
            cause,
            attitude_deg: euler_of(&a.rotation).map(f64::to_degrees).into(),
            bias_dps: a.bias.map(f64::to_degrees).into(),
            covariance_diagonal: std::array::from_fn(|i| a.covariance[(i, i)]),
        });
        nav.restart();
        self.nav_probation = None;
        self.fault_watch = None;
        self.convergence.reset();
    }

    /// One true heading (rad) from a source of kind `origin` through the navigator, with the
    /// report filter's policy: a run of rejections widens the yaw σ to the disagreement, and
    /// a longer one forces it in. A compass's goes through its deviation and lag states, a
    /// dual antenna's through its own σ and latency.
    pub(super) fn ins_heading(&mut self, heading_rad: f64, origin: HeadingOrigin) {
        let t = self.imu_time_s;
        self.last_heading = Some((heading_rad, t));
        let n = self.cfg.noise;
        let variance = match origin {
            HeadingOrigin::Compass => n.compass_variance(),
            HeadingOrigin::Antenna(a) => a.std_deg.to_radians().powi(2),
        };
        let apply = |nav: &mut Navigator, gate: f64| match origin {
            HeadingOrigin::Compass => nav.heading(heading_rad, variance, gate),
            HeadingOrigin::Antenna(a) => {
                nav.antenna_heading(heading_rad, a.latency_s, variance, gate)
            }
        };
        let Some(nav) = self.nav.as_mut() else {
            return;
        };
        let Some(before) = nav.estimate().map(|e| e.attitude_std.z) else {
            return;
        };
        let gyro_suspect = t - self.last_gyro_anomaly_s < GYRO_SUSPECT_S;
        // Does the compass, on average over the last second, contradict the yaw
        // (`consistency`)? Its noise is large enough that a step of several degrees passes
        // the gate sample by sample and would walk the yaw, and the yaw bias, after it.
        if matches!(origin, HeadingOrigin::Compass) {
            let dt = (t - self.last_heading_t).clamp(0.0, MEAN_TAU_S);
            self.last_heading_t = t;
            let by = nav
                .heading_innovation_and_std(heading_rad)
                .and_then(|(v, std)| self.heading_mean.push(v, dt, variance, std));
            if let Some(by) = by {
                blame(nav, by, gyro_suspect);
                if let Some(p) = self.nav_probation.as_mut() {
                    blame(&mut p.shadow, by, gyro_suspect);
                }
                if !gyro_suspect {
                    self.compass_disturbed = Some((t + DISTURBED_S, by * by / DISTURBED_WALK_S));
                }
                self.stats.compass_contradictions += 1;
                self.last_contradiction_s = t;
            }
            // A compass that moved once may move again, back when the disturbance ends: for
            // a while its A walks, so that the next step goes to it as the first did.
            match self.compass_disturbed {
                Some((until, rate)) if t < until => {
                    nav.inflate_compass_offset(rate * dt);
                    if let Some(p) = self.nav_probation.as_mut() {
                        p.shadow.inflate_compass_offset(rate * dt);
                    }
                }
                Some(_) => self.compass_disturbed = None,
                None => {}
            }
        }
        let Some(nav) = self.nav.as_mut() else {
            return;
        };
        if self.compass_reject_run + 1 >= COMPASS_CONTRADICTION_RUN {
            let innovation = match origin {
                HeadingOrigin::Compass => nav.heading_innovation(heading_rad),
                HeadingOrigin::Antenna(a) => {
                    nav.antenna_heading_innovation(heading_rad, a.latency_s)
                }
            };
            if let Some(v) = innovation {
                if v.abs() > 3.0 * before {
                    let compass = matches!(origin, HeadingOrigin::Compass);
                    blame(nav, v, gyro_suspect || !compass);
                    self.stats.compass_contradictions += 1;
                    self.last_contradiction_s = t;
                }
            }
        }
        let force = self.compass_reject_run >= COMPASS_FORCE_AFTER;
        let gate = if force {
            f64::INFINITY
        } else {
            n.compass_gate_chi2
        };
        if let Some(p) = self.nav_probation.as_mut() {
            apply(&mut p.shadow, gate);
        }
        let Some(nav) = self.nav.as_mut() else {
            return;
        };
        match apply(nav, gate) {
            Some(Outcome::Applied { .. }) => {
                self.stats.compass_updates += 1;
                if force {
                    self.stats.compass_forced += 1;
                }
                self.compass_reject_run = 0;
                self.last_compass_applied_s = t;
            }
            Some(Outcome::Rejected { .. }) => {
                self.stats.compass_rejected += 1;
                self.compass_reject_run += 1;
            }
            None => {}
        }
    }

    /// Ends the probation of a warm or carried bias when it is decided: the attitude turned
    /// away from the cold shadow's, or, once the shadow knows the bias, the biases differ
    /// (`probation`). A rejected bias gives way to the shadow, and the bias memory (which
    /// held snapshots of the rejected navigator) is cleared; a kept one keeps the σ it had
    /// on probation (`probation::kept_bias_inflation`).
    fn judge_ins_probation(&mut self) {
        let (Some(p), Some(nav)) = (self.nav_probation.as_ref(), self.nav.as_ref()) else {
            return;
        };
        if !p.shadow.ins().is_some_and(|i| i.is_healthy()) {
            self.nav_probation = None;
            return;
        }
        let (Some(wb), Some(sb), Some(wa), Some(sa)) = (
            nav.bias_estimate(),
            p.shadow.bias_estimate(),
            nav.attitude_estimate(),
            p.shadow.attitude_estimate(),
        ) else {
            return;
        };
        // Kept only once the shadow also knows the accelerometer bias (a wrong one shows as a
        // tilt only as far as the shadow's own tilt σ allows).
        let accel_known =
            (0..3).all(|k| sa.covariance[(6 + k, 6 + k)].sqrt() <= ACCEL_TEST_STD_MPS2);
        let verdict = match joint_contradiction(&wa, &sa) {
            Some(nis) => Verdict::Rejected { nis },
            None => match p.check(&wb, &sb, self.imu_time_s) {
                Verdict::Kept if !accel_known && !p.timed_out(self.imu_time_s) => Verdict::Pending,
                v => v,
            },
        };
        match verdict {
            Verdict::Pending => {}
            Verdict::Kept => {
                self.nav_probation = None;
                if let Some(nav) = self.nav.as_mut() {
                    nav.inflate_gyro_bias(&kept_bias_inflation(&wb, &sb));
                }
            }
            Verdict::Rejected { .. } => {
                if let Some(p) = self.nav_probation.take() {
                    self.nav = Some(*p.shadow);
                }
                self.warm_bias_rejected();
            }
        }
    }

    /// The estimate from the navigator (None before it starts).
    pub(super) fn ins_estimate(&self, nav: &Navigator) -> Option<Estimate> {
        let e = nav.estimate()?;
        let deg = |v: Vector3<f64>| -> [f64; 3] { v.map(f64::to_degrees).into() };
        let att = deg(e.attitude);
        // On probation the σ also covers the cold shadow's attitude and σ (`probation`).
        let shadow = self
            .nav_probation
            .as_ref()
            .and_then(|p| p.shadow.estimate());
        let std = match shadow {
            Some(sh) => attitude_std_on_probation(
                &e.attitude_std,
                &e.attitude,
                &sh.attitude,
                &sh.attitude_std,
            ),
            None => e.attitude_std,
        };
        let std = deg(std);
        let bias_std = match shadow {
            Some(sh) => bias_std_on_probation(&e.bias_std, &e.bias, &sh.bias, &sh.bias_std),
            None => e.bias_std,
        }
        .map(f64::to_degrees);
        Some(Estimate {
            imu_time_s: self.imu_time_s,
            roll_deg: att[0],
            pitch_deg: att[1],
            yaw_deg: crate::filter::model::wrap_360_deg(att[2]),
            rate_dps: deg(e.rate),
            std_deg: std,
            bias_dps: deg(e.bias),
            bias_std_dps: bias_std.into(),
            status: self.vouched_status(&std),
            converged: self.bias_vouched(&bias_std),
        })
    }
}

/// How long after a compass disturbance its constant error keeps walking, s.
const DISTURBED_S: f64 = 60.0;
/// The walk's pace: its variance grows by the disturbance's square over this long, s.
const DISTURBED_WALK_S: f64 = 10.0;

/// A compass that contradicts the yaw by `by` (rad). Shortly after a gyro anomaly the yaw is
/// the suspect and is widened to take the heading. Otherwise the gyro turned nothing it could
/// not vouch for, and the yaw's σ covers what it could have drifted: what the compass reads
/// moved (a magnetic disturbance, a load switched on beside it). That is a change of its
/// constant error A, which is widened by the disagreement; the yaw stays as the gyro holds
/// it. (Widening the yaw too, by a third of the disagreement, let the compass take part of
/// the step: the yaw 1.0° off after an 8° one, against 0.34°.)
fn blame(nav: &mut Navigator, by: f64, yaw_suspect: bool) {
    if yaw_suspect {
        nav.inflate_yaw(by * by);
    } else {
        nav.inflate_compass_offset(by * by);
    }
}
