//! An error-state (multiplicative) inertial navigator (docs/model.md §16): attitude as a
//! quaternion, NED velocity and position, gyro and accelerometer biases, the sea's slow
//! states (speed through the water, current) and the compass's (deviation, lag), with one
//! covariance for all of them.
//!
//! Pure math, like the report's filter beside it: no clock, channel or file. `propagate`
//! takes each IMU sample (strapdown at the IMU rate); the covariance follows on the
//! accumulated increments every `cov_interval_s` or before a measurement; `update` takes the
//! rows of a measurement model (`measure`) with their innovations and variances and applies
//! them in the Joseph form, gated on their joint NIS.
//!
//! - `state`: the nominal state, the error-state layout, the body-frame attitude error;
//! - `strapdown`: one IMU sample's integration (Earth rate, Coriolis, coning, sculling);
//! - `measure`: the measurement models, each with its Jacobian.

pub mod measure;
pub mod state;
pub mod strapdown;

use nalgebra::{Matrix3, SMatrix, Vector3};

use state::{
    ErrorVector, I_ARM, I_BA, I_BG, I_CURRENT, I_DELAY, I_DEVIATION, I_EARTH, I_LAG, I_POS,
    I_SPEED, I_SURGE, I_THETA, I_TRACK, I_VEL, N, Nominal, Row, skew,
};
use strapdown::{ImuStep, Increments};

/// The error covariance.
pub type Covariance = SMatrix<f64, N, N>;

/// Noise densities and initial σ of the navigator, SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InsNoise {
    /// Gyro angle random walk, rad/√s.
    pub gyro_arw: f64,
    /// Gyro bias random walk, rad/s/√s.
    pub gyro_bias_rw: f64,
    /// Accelerometer velocity random walk, m/s/√s.
    pub accel_vrw: f64,
    /// Accelerometer bias random walk, m/s²/√s.
    pub accel_bias_rw: f64,
    /// Random walk of the speed through the water, m/s/√s.
    pub speed_rw: f64,
    /// The surge (the speed's rate of change): its steady σ, m/s², and correlation time, s.
    pub surge_std: f64,
    pub surge_time: f64,
    /// Random walk of the current, m/s/√s.
    pub current_rw: f64,
    /// Random walk of the compass deviation's coefficients, rad/√s, and of its lag, s/√s.
    pub deviation_rw: f64,
    pub lag_rw: f64,
    /// Initial σ: tilt and yaw (rad), velocity (m/s), position (m), gyro bias (rad/s),
    /// accelerometer bias (m/s²), speed and current (m/s).
    pub init_tilt: f64,
    pub init_yaw: f64,
    pub init_vel: f64,
    pub init_pos: f64,
    pub init_bg: f64,
    pub init_ba: f64,
    pub init_speed: f64,
    pub init_current: f64,
    /// Initial σ of the deviation's A and of B and C (rad), and of the lag (s).
    pub init_deviation_a: f64,
    pub init_deviation_bc: f64,
    pub init_lag: f64,
    /// Initial σ of the Earth's rate about north, rad/s.
    pub init_earth_north: f64,
    /// Initial σ of the GNSS antenna's position, m, and of the GNSS velocities' age, s,
    /// with that age's random walk, s/√s.
    pub init_arm: f64,
    pub init_delay: f64,
    pub delay_rw: f64,
    /// Initial σ of the roll centre's distance from its mean track, m, and the track's random
    /// walk, m/√s (what speed and current do not explain).
    pub init_track: f64,
    pub track_rw: f64,
    /// σ floors kept on the attitude (rad) and gyro bias (rad/s) diagonals.
    pub attitude_floor: f64,
    pub bias_floor: f64,
}

/// One scalar of a measurement: its Jacobian row, innovation (measured − predicted) and
/// noise variance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scalar {
    pub row: Row,
    pub innovation: f64,
    pub variance: f64,
}

/// What an update did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Applied; the measurement's normalised innovation squared.
    Applied { nis: f64 },
    /// Beyond the gate: nothing changed.
    Rejected { nis: f64 },
}

/// The increments gathered since the covariance was last propagated.
#[derive(Clone, Copy, Debug)]
struct Pending {
    /// Time gathered, s.
    t: f64,
    /// R_nb at the start.
    r0: Matrix3<f64>,
    /// ∫ f_n dt and ∫∫ f_n dt², bias removed.
    s_v: Vector3<f64>,
    s_p: Vector3<f64>,
}

/// The navigator.
#[derive(Clone, Debug)]
pub struct Ins {
    x: Nominal,
    p: Covariance,
    noise: InsNoise,
    gravity_n: Vector3<f64>,
    /// The Earth's rate about down, −Ω sin(latitude), rad/s (zero when the latitude is not
    /// known: the z gyro's bias then holds it); the part about north is a state.
    earth_down: f64,
    prev: Increments,
    pending: Pending,
    /// The covariance is propagated at least this often, s.
    cov_interval_s: f64,
    /// The last sample's bias-corrected rate, rad/s (body).
    rate: Vector3<f64>,
}

impl Ins {
    /// A navigator at `x`, with the initial σ of `noise`, gravity `g` (m/s²) and the Earth's
    /// rate about down `earth_down` (rad/s; its part about north is `x.earth_north`).
    pub fn new(x: Nominal, noise: InsNoise, g: f64, earth_down: f64, cov_interval_s: f64) -> Self {
        let mut p = Covariance::zeros();
        let n = &noise;
        let diag = [
            (I_THETA, 2, n.init_tilt),
            (I_THETA + 2, 1, n.init_yaw),
            (I_VEL, 3, n.init_vel),
            (I_POS, 3, n.init_pos),
            (I_BG, 3, n.init_bg),
            (I_BA, 3, n.init_ba),
            (I_SPEED, 1, n.init_speed),
            (I_CURRENT, 2, n.init_current),
            (I_DEVIATION, 1, n.init_deviation_a),
            (I_DEVIATION + 1, 2, n.init_deviation_bc),
            (I_LAG, 1, n.init_lag),
            (I_EARTH, 1, n.init_earth_north),
            (I_ARM, 3, n.init_arm),
            (I_DELAY, 1, n.init_delay),
            (I_TRACK, 2, n.init_track),
            (I_SURGE, 1, n.surge_std),
        ];
        for (i0, len, s) in diag {
            for i in i0..i0 + len {
                p[(i, i)] = s * s;
            }
        }
        let r0 = x.rotation();
        Self {
            x,
            p,
            noise,
            gravity_n: Vector3::new(0.0, 0.0, g),
            earth_down,
            prev: Increments::default(),
            pending: Pending {
                t: 0.0,
                r0,
                s_v: Vector3::zeros(),
                s_p: Vector3::zeros(),
            },
            cov_interval_s,
            rate: Vector3::zeros(),
        }
    }

    /// The nominal state.
    pub fn state(&self) -> &Nominal {
        &self.x
    }

    /// The covariance, propagated to the latest sample.
    pub fn covariance(&mut self) -> &Covariance {
        self.flush();
        &self.p
    }

    /// The covariance as of the last propagation (which may lag the state by up to
    /// `cov_interval_s`).
    pub fn covariance_lagged(&self) -> &Covariance {
        &self.p
    }

    /// The latest bias-corrected body rate, rad/s.
    pub fn rate(&self) -> Vector3<f64> {
        self.rate
    }

    /// Integrates one IMU sample.
    pub fn propagate(&mut self, imu: &ImuStep) {
        let earth_n = Vector3::new(self.x.earth_north, 0.0, self.earth_down);
        let terms = strapdown::step(&mut self.x, imu, &mut self.prev, &self.gravity_n, &earth_n);
        self.rate = imu.gyro - self.x.bg;
        let pd = &mut self.pending;
        pd.s_p += pd.s_v * imu.dt + terms.dvel_n * (0.5 * imu.dt);
        pd.s_v += terms.dvel_n;
        pd.t += imu.dt;
        if pd.t >= self.cov_interval_s {
            self.flush();
        }
    }

    /// Forgets the last sample's increments (after a gap).
    pub fn break_chain(&mut self) {
        self.prev.break_chain();
    }

    /// Adds `var` (rad²) to the attitude error's variance on every axis: motion that is
    /// unknown (a held-back sample, an outage).
    pub fn inflate_attitude(&mut self, var: f64) {
        self.flush();
        for i in I_THETA..I_THETA + 3 {
            self.p[(i, i)] += var;
        }
    }

    /// Widens the attitude error's covariance by `var` (body axes, rad², symmetric positive
    /// semi-definite): an error known only in its direction, as a rate in doubt makes.
    pub fn inflate_attitude_by(&mut self, var: &Matrix3<f64>) {
        self.flush();
        let mut block = self.p.fixed_view_mut::<3, 3>(I_THETA, I_THETA);
        block += var;
    }

    /// Starts the gyro bias again at `bias` with σ `std` per axis (rad/s), uncorrelated with
    /// the rest of the state: a bias learnt before (a warm start), or the cold prior of a
    /// probation's shadow.
    pub fn restart_bias(&mut self, bias: &Vector3<f64>, std: &Vector3<f64>) {
        let shift = bias - self.x.bg;
        self.restart_block(I_BG, &shift, std);
    }

    /// `restart_bias` for the accelerometer bias (m/s²).
    pub fn restart_accel_bias(&mut self, bias: &Vector3<f64>, std: &Vector3<f64>) {
        let shift = bias - self.x.ba;
        self.restart_block(I_BA, &shift, std);
    }

    /// `restart_component` for the three components from `i0`.
    fn restart_block(&mut self, i0: usize, shift: &Vector3<f64>, std: &Vector3<f64>) {
        for a in 0..3 {
            self.restart_component(i0 + a, shift[a], std[a]);
        }
    }

    /// Moves additive error-state component `i` (not the attitude) by `shift` and gives it σ
    /// `std`, uncorrelated with the rest: a prior learnt before, set before it is used.
    pub fn restart_component(&mut self, i: usize, shift: f64, std: f64) {
        if i < I_THETA + 3 {
            return;
        }
        self.flush();
        let mut dx = ErrorVector::zeros();
        dx[i] = shift;
        self.x.inject(&dx);
        for k in 0..N {
            self.p[(i, k)] = 0.0;
            self.p[(k, i)] = 0.0;
        }
        self.p[(i, i)] = std * std;
    }

    /// Adds `var` to the variance of error-state component `i`.
    pub fn inflate(&mut self, i: usize, var: f64) {
        self.flush();
        self.p[(i, i)] += var;
    }

    /// Starts the mean track again at the roll centre, `arm` (body axes, m) from the IMU: its
    /// error is then the roll centre's, plus an independent one of variance `var` (m²), the
    /// waves' orbit. For when the track no longer explains where the hull is (after GNSS
    /// aiding, or when the sea's displacement is refused).
    pub fn reset_track(&mut self, arm: &Vector3<f64>, var: f64) {
        self.flush();
        let (centre, [north, east, _]) = measure::point_position_and_rows(&self.x, arm);
        self.x.track = nalgebra::Vector2::new(centre.x, centre.y);
        let h = [north, east];
        let hp = [self.p * h[0], self.p * h[1]];
        let hph = [
            [h[0].dot(&hp[0]), h[0].dot(&hp[1])],
            [h[1].dot(&hp[0]), h[1].dot(&hp[1])],
        ];
        for (k, (hp_k, hph_k)) in hp.iter().zip(&hph).enumerate() {
            for (j, v) in hp_k.iter().enumerate() {
                if j != I_TRACK && j != I_TRACK + 1 {
                    self.p[(I_TRACK + k, j)] = *v;
                    self.p[(j, I_TRACK + k)] = *v;
                }
            }
            for (l, v) in hph_k.iter().enumerate() {
                self.p[(I_TRACK + k, I_TRACK + l)] = v + if k == l { var } else { 0.0 };
            }
        }
    }

    /// Propagates the covariance over the increments gathered since the last time.
    fn flush(&mut self) {
        let pd = self.pending;
        if pd.t <= 0.0 {
            return;
        }
        let t = pd.t;
        let r1 = self.x.rotation();
        let dr = pd.r0.transpose() * r1;
        let i3 = Matrix3::identity();
        let th_bg = -(i3 + dr.transpose()) * (0.5 * t);
        let r_mean = (pd.r0 + r1) * 0.5;
        let sv = skew(&pd.s_v) * pd.r0;
        let sp = skew(&pd.s_p) * pd.r0;
        // The frame's turn about north enters the body-frame error as −Rᵀ e_N δΩ_N.
        let r_north = (pd.r0.row(0) + r1.row(0)).transpose() * (-0.5 * t);
        let mut r_north3 = Matrix3::zeros();
        r_north3.set_column(0, &r_north);
        // The mean track moves at the speed along the mean heading plus the current; a yaw
        // error turns its motion (∂c/∂ψ = c⊥).
        let (h_n, h_e) = (r_mean[(0, 0)], r_mean[(1, 0)]);
        let h = h_n.hypot(h_e);
        let (c_n, c_e) = if h > 1e-2 {
            (h_n / h, h_e / h)
        } else {
            (0.0, 0.0)
        };
        let speed = self.x.speed;
        self.x.track += (nalgebra::Vector2::new(c_n, c_e) * speed + self.x.current) * t;
        // The surge decays towards zero over its correlation time; the speed follows it.
        let decay = (-t / self.noise.surge_time).exp();
        let surge_gain = self.noise.surge_time * (1.0 - decay);
        self.x.speed += self.x.surge * surge_gain;
        self.x.surge *= decay;
        let mut sp_surge = Matrix3::zeros();
        sp_surge[(0, 0)] = surge_gain;
        let mut su_surge = Matrix3::zeros();
        su_surge[(0, 0)] = decay - 1.0;
        let mut tr_speed = Matrix3::zeros();
        tr_speed[(0, 0)] = c_n * t;
        tr_speed[(1, 0)] = c_e * t;
        let mut tr_theta = Matrix3::zeros();
        if let Some((_, yaw_row)) = measure::yaw_and_row(&self.x) {
            for j in 0..3 {
                tr_theta[(0, j)] = -c_e * speed * t * yaw_row[I_THETA + j];
                tr_theta[(1, j)] = c_n * speed * t * yaw_row[I_THETA + j];
            }
        }
        // Φ − I, block by block (row, column, the block, how many of its rows and columns
        // count).
        let blocks: [Block; 15] = [
            (I_THETA, I_THETA, dr.transpose() - i3, 3, 3),
            (I_THETA, I_BG, th_bg, 3, 3),
            (I_THETA, I_EARTH, r_north3, 3, 1),
            (I_VEL, I_THETA, -sv, 3, 3),
            (I_VEL, I_BG, sv * (0.5 * t), 3, 3),
            (I_VEL, I_BA, -r_mean * t, 3, 3),
            (I_POS, I_THETA, -sp, 3, 3),
            (I_POS, I_VEL, i3 * t, 3, 3),
            (I_POS, I_BG, sp * (t / 3.0), 3, 3),
            (I_POS, I_BA, -r_mean * (0.5 * t * t), 3, 3),
            (I_TRACK, I_THETA, tr_theta, 2, 3),
            (I_TRACK, I_SPEED, tr_speed, 2, 1),
            (I_TRACK, I_CURRENT, i3 * t, 2, 2),
            (I_SPEED, I_SURGE, sp_surge, 1, 1),
            (I_SURGE, I_SURGE, su_surge, 1, 1),
        ];
        let mut p = congruence(&self.p, &blocks);
        let n = &self.noise;
        let q_v = n.accel_vrw * n.accel_vrw;
        for k in 0..3 {
            p[(I_THETA + k, I_THETA + k)] += n.gyro_arw * n.gyro_arw * t;
            p[(I_VEL + k, I_VEL + k)] += q_v * t;
            p[(I_POS + k, I_POS + k)] += q_v * t * t * t / 3.0;
            p[(I_POS + k, I_VEL + k)] += q_v * t * t / 2.0;
            p[(I_VEL + k, I_POS + k)] += q_v * t * t / 2.0;
            p[(I_BG + k, I_BG + k)] += n.gyro_bias_rw * n.gyro_bias_rw * t;
            p[(I_BA + k, I_BA + k)] += n.accel_bias_rw * n.accel_bias_rw * t;
        }
        p[(I_SPEED, I_SPEED)] += n.speed_rw * n.speed_rw * t;
        // The surge's white drive, q = 2σ²/τ, and what it gives the speed over t.
        let q_s = 2.0 * n.surge_std * n.surge_std / n.surge_time;
        p[(I_SURGE, I_SURGE)] += q_s * t;
        p[(I_SPEED, I_SURGE)] += q_s * t * t / 2.0;
        p[(I_SURGE, I_SPEED)] += q_s * t * t / 2.0;
        p[(I_SPEED, I_SPEED)] += q_s * t * t * t / 3.0;
        for k in 0..2 {
            p[(I_CURRENT + k, I_CURRENT + k)] += n.current_rw * n.current_rw * t;
        }
        for k in 0..3 {
            p[(I_DEVIATION + k, I_DEVIATION + k)] += n.deviation_rw * n.deviation_rw * t;
        }
        p[(I_LAG, I_LAG)] += n.lag_rw * n.lag_rw * t;
        p[(I_DELAY, I_DELAY)] += n.delay_rw * n.delay_rw * t;
        for k in 0..2 {
            p[(I_TRACK + k, I_TRACK + k)] += n.track_rw * n.track_rw * t;
        }
        self.p = p;
        self.pending = Pending {
            t: 0.0,
            r0: r1,
            s_v: Vector3::zeros(),
            s_p: Vector3::zeros(),
        };
    }

    /// Applies the scalars of one measurement (rows linearised at the current state), or
    /// none of them when their joint NIS exceeds `gate_chi2`.
    pub fn update(&mut self, scalars: &[Scalar], gate_chi2: f64) -> Outcome {
        self.update_with(scalars, gate_chi2, Spare::Nothing)
    }

    /// `update`, correcting only the yaw (the attitude error about the vertical) and the gyro
    /// bias about the vertical: the gain's other parts are zeroed, a Schmidt update as
    /// `update_sparing_heading`'s. For a heading far more precise than its coupling to the
    /// other states is known (a dual antenna's): the tilt's σ is kept wide for the waves, and
    /// a full gain hands the heading's noise to the roll (seed 6, a 0.1° antenna: roll RMS
    /// 0.054° with no latency and a diverging navigator at 0.3 s with the full gain, 0.010°
    /// with this update, docs/model.md §4.6).
    pub fn update_yaw_only(&mut self, scalars: &[Scalar], gate_chi2: f64) -> Outcome {
        self.update_with(scalars, gate_chi2, Spare::AllButYaw)
    }

    /// `update`, but leaving the heading to other measurements: the gain is kept off the yaw
    /// (the attitude error about the vertical) and off the compass's deviation and lag. The
    /// Joseph form keeps the covariance right for such a gain (a Schmidt "consider"
    /// update). For the sea's pseudo-measurements, whose wave motion would otherwise be
    /// read as a heading error.
    pub fn update_sparing_heading(&mut self, scalars: &[Scalar], gate_chi2: f64) -> Outcome {
        self.update_with(scalars, gate_chi2, Spare::Heading)
    }

    fn update_with(&mut self, scalars: &[Scalar], gate_chi2: f64, spare: Spare) -> Outcome {
        self.flush();
        // The vertical in body axes: an attitude error about it is a pure yaw error.
        let up = self.x.rotation().row(2).transpose();
        let mut p = self.p;
        let mut dx = ErrorVector::zeros();
        let mut nis = 0.0;
        for s in scalars {
            let b = p * s.row;
            let s0 = s.row.dot(&b);
            let total = s0 + s.variance;
            if total.is_nan() || total <= 0.0 || total.is_infinite() {
                return Outcome::Rejected { nis: f64::INFINITY };
            }
            let nu = s.innovation - s.row.dot(&dx);
            nis += nu * nu / total;
            let mut k = b / total;
            let along = up.dot(&k.fixed_rows::<3>(I_THETA));
            match spare {
                Spare::Nothing => {}
                Spare::Heading => {
                    for j in 0..3 {
                        k[I_THETA + j] -= up[j] * along;
                    }
                    for j in I_DEVIATION..I_DEVIATION + 3 {
                        k[j] = 0.0;
                    }
                    k[I_LAG] = 0.0;
                }
                Spare::AllButYaw => {
                    let bias_along = up.dot(&k.fixed_rows::<3>(I_BG));
                    k.fill(0.0);
                    for j in 0..3 {
                        k[I_THETA + j] = up[j] * along;
                        k[I_BG + j] = up[j] * bias_along;
                    }
                }
            }
            dx += k * nu;
            // Joseph form, (I − k hᵀ) P (I − k hᵀ)ᵀ + r k kᵀ, in O(N²): P − k bᵀ − b kᵀ + (s0 + r) k kᵀ.
            p -= k * b.transpose() + b * k.transpose();
            p += (k * k.transpose()) * total;
        }
        if nis > gate_chi2 || !nis.is_finite() {
            return Outcome::Rejected { nis };
        }
        self.p = (p + p.transpose()) * 0.5;
        self.x.inject(&dx);
        self.keep_floors();
        Outcome::Applied { nis }
    }

    fn keep_floors(&mut self) {
        let (fa, fb) = (
            self.noise.attitude_floor.powi(2),
            self.noise.bias_floor.powi(2),
        );
        for k in 0..3 {
            let a = I_THETA + k;
            self.p[(a, a)] = self.p[(a, a)].max(fa);
            let b = I_BG + k;
            self.p[(b, b)] = self.p[(b, b)].max(fb);
        }
    }

    /// Whether the state and covariance are still a valid one (finite, variances > 0).
    pub fn is_healthy(&self) -> bool {
        self.x.q.coords.iter().all(|v| v.is_finite())
            && self
                .x
                .vel
                .iter()
                .chain(self.x.bg.iter())
                .chain(self.x.ba.iter())
                .chain(self.x.arm.iter())
                .chain(self.x.track.iter())
                .all(|v| v.is_finite())
            && self.x.speed.is_finite()
            && self.x.surge.is_finite()
            && self.x.gnss_delay.is_finite()
            && (0..N).all(|i| self.p[(i, i)].is_finite() && self.p[(i, i)] > 0.0)
    }

    /// σ of a block of the lagged covariance's diagonal.
    pub fn std3(&self, i0: usize) -> Vector3<f64> {
        Vector3::from_fn(|k, _| self.p[(i0 + k, i0 + k)].sqrt())
    }
}

/// One block of Φ − I: its first row, its first column, the block, and how many of its
/// rows and columns count.
type Block = (usize, usize, Matrix3<f64>, usize, usize);

/// Φ P Φᵀ for Φ = I + the `blocks`, in the blocks' rows and columns only: (I + D) P (I + D)ᵀ
/// = A + A Dᵀ with A = P + D P = (P + P Dᵀ)ᵀ (P symmetric). Each product by Dᵀ adds
/// multiples of whole columns to whole columns, which the column-major storage holds
/// contiguous.
fn congruence(p: &Covariance, blocks: &[Block]) -> Covariance {
    let times_dt = |src: &Covariance| {
        let mut dst = *src;
        for (i0, j0, m, h, w) in blocks {
            for r in 0..*h {
                for k in 0..*w {
                    axpy(&mut dst, i0 + r, m[(r, k)], src, j0 + k);
                }
            }
        }
        dst
    };
    times_dt(&times_dt(p).transpose())
}

/// Column `to` of `dst` += `a` × column `from` of `src`.
#[inline]
fn axpy(dst: &mut Covariance, to: usize, a: f64, src: &Covariance, from: usize) {
    if a == 0.0 {
        return;
    }
    let (d, s) = (
        &mut dst.as_mut_slice()[to * N..(to + 1) * N],
        &src.as_slice()[from * N..(from + 1) * N],
    );
    for (x, y) in d.iter_mut().zip(s) {
        *x += a * y;
    }
}

/// Which part of the error state an update leaves to other measurements.
#[derive(Clone, Copy)]
enum Spare {
    Nothing,
    /// The yaw and the compass's deviation and lag.
    Heading,
    /// All but the yaw and the gyro bias about the vertical.
    AllButYaw,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::ins::state::quaternion_of;

    pub(crate) fn noise() -> InsNoise {
        InsNoise {
            gyro_arw: 1e-4,
            gyro_bias_rw: 1e-7,
            accel_vrw: 0.01,
            accel_bias_rw: 1e-5,
            speed_rw: 0.02,
            surge_std: 0.05,
            surge_time: 60.0,
            current_rw: 0.002,
            init_tilt: 0.05,
            init_yaw: 0.05,
            init_vel: 1.0,
            init_pos: 1.0,
            init_bg: 0.01,
            init_ba: 0.05,
            init_speed: 2.0,
            init_current: 0.5,
            deviation_rw: 1e-5,
            lag_rw: 1e-4,
            init_deviation_a: 0.02,
            init_deviation_bc: 0.05,
            init_lag: 0.2,
            init_earth_north: 1e-5,
            init_arm: 1.0,
            init_delay: 0.1,
            delay_rw: 1e-4,
            init_track: 1.0,
            track_rw: 1e-3,
            attitude_floor: 1e-6,
            bias_floor: 1e-8,
        }
    }

    /// A rocking, turning IMU's samples and the navigator's propagated covariance agree with
    /// a covariance propagated at every sample (the accumulated increments are enough).
    #[test]
    fn the_covariance_on_accumulated_increments_matches_per_sample_propagation() {
        let q0 = quaternion_of(&Vector3::new(0.1, -0.05, 0.3));
        let mk = |interval| Ins::new(Nominal::at_rest(q0), noise(), 9.81, 0.0, interval);
        let mut fine = mk(0.0);
        let mut coarse = mk(0.05);
        let dt = 0.005;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let imu = ImuStep {
                gyro: Vector3::new(0.4 * (1.3 * t).cos(), 0.2 * (0.9 * t).sin(), 0.05),
                accel: Vector3::new(0.3 * (1.1 * t).sin(), 0.5, -9.81),
                dt,
            };
            fine.propagate(&imu);
            coarse.propagate(&imu);
        }
        let (a, b) = (*fine.covariance(), *coarse.covariance());
        for i in 0..N {
            let rel = (a[(i, i)] - b[(i, i)]).abs() / a[(i, i)];
            assert!(rel < 0.02, "diagonal {i}: {} vs {}", a[(i, i)], b[(i, i)]);
        }
    }

    /// The block-wise congruence is the dense Φ P Φᵀ.
    #[test]
    fn the_block_congruence_is_the_dense_product() {
        let mut p = Covariance::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 * 0.01);
        p = p * p.transpose() + Covariance::identity();
        let m = |s: f64| Matrix3::from_fn(|i, j| s * (1.0 + i as f64 - 0.5 * j as f64));
        let blocks: [Block; 5] = [
            (I_THETA, I_THETA, m(0.1), 3, 3),
            (I_THETA, I_EARTH, m(0.3), 3, 1),
            (I_VEL, I_BA, m(-0.2), 3, 3),
            (I_POS, I_VEL, m(0.05), 3, 3),
            (I_TRACK, I_SPEED, m(0.4), 2, 1),
        ];
        let mut phi = Covariance::identity();
        for (i0, j0, b, h, w) in &blocks {
            for r in 0..*h {
                for k in 0..*w {
                    phi[(i0 + r, j0 + k)] += b[(r, k)];
                }
            }
        }
        let dense = phi * p * phi.transpose();
        assert!((congruence(&p, &blocks) - dense).amax() < 1e-12);
    }

    /// The mean track's rows of Φ: a covariance that holds one state's variance only is
    /// carried into the track as the nominal track moves when that state is moved (speed,
    /// current, yaw, and the surge through the speed), over 10 s at 2 m/s.
    #[test]
    fn the_mean_track_moves_with_the_speed_the_current_and_the_heading() {
        let mut x = Nominal::at_rest(quaternion_of(&Vector3::new(0.05, -0.03, 0.7)));
        x.speed = 2.0;
        x.current = nalgebra::Vector2::new(0.2, -0.1);
        let g = 9.81;
        let imu = |x: &Nominal| ImuStep {
            gyro: Vector3::zeros(),
            accel: x.rotation().transpose() * Vector3::new(0.0, 0.0, -g),
            dt: 0.01,
        };
        // No process noise: the cross-covariance is then Φ's alone.
        let quiet = InsNoise {
            gyro_arw: 0.0,
            gyro_bias_rw: 0.0,
            accel_vrw: 0.0,
            accel_bias_rw: 0.0,
            speed_rw: 0.0,
            surge_std: 0.0,
            current_rw: 0.0,
            track_rw: 0.0,
            ..noise()
        };
        let run = |x: &Nominal, p: Option<Covariance>| {
            let mut ins = Ins::new(x.clone(), quiet, g, 0.0, 0.05);
            let step = imu(x);
            if let Some(p) = p {
                ins.p = p;
            }
            for _ in 0..1000 {
                ins.propagate(&step);
            }
            let p = *ins.covariance();
            (ins.state().track, p)
        };
        let (track0, _) = run(&x, None);
        for j in [I_SPEED, I_CURRENT, I_CURRENT + 1, I_THETA + 2, I_SURGE] {
            let var = 1e-6;
            let mut p = Covariance::zeros();
            p[(j, j)] = var;
            let (_, pp) = run(&x, Some(p));
            let mut dx = ErrorVector::zeros();
            dx[j] = var.sqrt();
            let (moved, _) = run(&x.plus(&dx), None);
            for k in 0..2 {
                let fd = (moved[k] - track0[k]) / var.sqrt();
                // cov(track_T, x_T) = Φ_track,x var Φ_x,x: the surge decays, the others stay.
                let phi = pp[(I_TRACK + k, j)] / (var * pp[(j, j)]).sqrt();
                assert!(
                    (fd - phi).abs() < 1e-3 * (1.0 + fd.abs()),
                    "track {k} from state {j}: Φ {phi} against {fd}"
                );
            }
        }
        // At 2 m/s plus the current for 10 s.
        let c = Vector3::new(0.7f64.cos(), 0.7f64.sin(), 0.0) * 2.0;
        assert!((track0.x - 10.0 * (c.x + 0.2)).abs() < 0.05, "{track0}");
        assert!((track0.y - 10.0 * (c.y - 0.1)).abs() < 0.05, "{track0}");
    }

    /// Started again, the track is at the roll centre, its error the roll centre's plus the
    /// orbit's.
    #[test]
    fn a_restarted_track_is_at_the_roll_centre() {
        let q = quaternion_of(&Vector3::new(0.2, 0.1, -1.0));
        let mut x = Nominal::at_rest(q);
        x.pos = Vector3::new(3.0, -2.0, 0.5);
        x.track = nalgebra::Vector2::new(50.0, 50.0);
        let mut ins = Ins::new(x, noise(), 9.81, 0.0, 0.05);
        let arm = Vector3::new(-1.0, 0.5, 2.0);
        ins.reset_track(&arm, 4.0);
        let centre = ins.state().pos + ins.state().rotation() * arm;
        assert!((ins.state().track - centre.xy()).norm() < 1e-12);
        let p = *ins.covariance();
        for k in 0..2 {
            // σ² of the roll centre (1 m of position, 0.05 rad of tilt on a 2 m arm) + 4.
            let t = p[(I_TRACK + k, I_TRACK + k)];
            assert!(t > 1.0 + 4.0 && t < 1.0 + 4.0 + 0.1, "{t}");
            assert!((p[(I_TRACK + k, I_POS + k)] - p[(I_POS + k, I_POS + k)]).abs() < 1e-12);
        }
        assert!(p.symmetric_eigen().eigenvalues.min() > 0.0);
    }

    /// An update that spares the heading moves neither the yaw nor the compass's states, nor
    /// their variances, where the same update without it would.
    #[test]
    fn an_update_sparing_the_heading_leaves_yaw_and_deviation_alone() {
        let x = Nominal::at_rest(quaternion_of(&Vector3::new(0.0, 0.0, 0.4)));
        let mut n = noise();
        n.init_yaw = 0.1;
        let mut row = Row::zeros();
        row[I_VEL + 1] = 1.0;
        row[I_THETA + 2] = 2.0;
        row[I_THETA] = 1.5;
        let s = Scalar {
            row,
            innovation: 0.3,
            variance: 0.01,
        };
        let mut spared = Ins::new(x.clone(), n, 9.81, 0.0, 0.05);
        let mut p = *spared.covariance();
        p[(I_THETA + 2, I_DEVIATION)] =
            0.5 * (p[(I_THETA + 2, I_THETA + 2)] * p[(I_DEVIATION, I_DEVIATION)]).sqrt();
        p[(I_DEVIATION, I_THETA + 2)] = p[(I_THETA + 2, I_DEVIATION)];
        spared.p = p;
        let mut plain = spared.clone();
        assert!(matches!(
            spared.update_sparing_heading(&[s], 1e9),
            Outcome::Applied { .. }
        ));
        assert!(matches!(plain.update(&[s], 1e9), Outcome::Applied { .. }));
        let (ps, pp) = (*spared.covariance(), *plain.covariance());
        assert!((spared.state().euler().z - 0.4).abs() < 1e-12);
        assert!((plain.state().euler().z - 0.4).abs() > 1e-3);
        assert_eq!(spared.state().deviation, x.deviation);
        assert_eq!(
            ps[(I_THETA + 2, I_THETA + 2)],
            p[(I_THETA + 2, I_THETA + 2)]
        );
        assert_eq!(
            ps[(I_DEVIATION, I_DEVIATION)],
            p[(I_DEVIATION, I_DEVIATION)]
        );
        assert!(pp[(I_THETA + 2, I_THETA + 2)] < p[(I_THETA + 2, I_THETA + 2)]);
        // The roll is still taught, a little less than by the optimal gain.
        assert!(ps[(I_THETA, I_THETA)] < p[(I_THETA, I_THETA)]);
        assert!(ps[(I_THETA, I_THETA)] >= pp[(I_THETA, I_THETA)]);
        assert!(ps.symmetric_eigen().eigenvalues.min() > 0.0);
    }

    /// A yaw-only update moves the yaw and the gyro bias about the vertical and nothing else,
    /// and its covariance is the Joseph form's of that gain, positive definite.
    #[test]
    fn a_yaw_only_update_moves_the_yaw_and_the_vertical_bias_alone() {
        // Rolled 20°: the body's vertical is not its z axis.
        let x = Nominal::at_rest(quaternion_of(&Vector3::new(0.35, 0.1, 0.4)));
        let mut ins = Ins::new(x.clone(), noise(), 9.81, 0.0, 0.05);
        // Correlate everything with the yaw, so that a full gain would move it all.
        let mut p = *ins.covariance();
        for i in 0..N {
            if i != I_THETA + 2 {
                // At most 0.9 / √(N − 1) each, so that P stays positive definite.
                let c = 0.9 / ((N - 1) as f64).sqrt()
                    * (p[(I_THETA + 2, I_THETA + 2)] * p[(i, i)]).sqrt();
                p[(I_THETA + 2, i)] = c;
                p[(i, I_THETA + 2)] = c;
            }
        }
        ins.p = p;
        let (_, row) = crate::filter::ins::measure::yaw_and_row(ins.state()).unwrap();
        let s = Scalar {
            row,
            innovation: 0.01,
            variance: 1e-6,
        };
        let before = ins.state().clone();
        assert!(matches!(
            ins.update_yaw_only(&[s], 1e9),
            Outcome::Applied { .. }
        ));
        let after = ins.state().clone();
        let up = before.rotation().row(2).transpose();
        // The attitude turned about the vertical only: the tilt is the same.
        let tilt = |x: &Nominal| x.rotation().row(2).transpose();
        assert!((tilt(&after) - tilt(&before)).norm() < 1e-9);
        assert!((after.euler().z - before.euler().z).abs() > 1e-4);
        // The bias moved along the vertical only.
        let db = after.bg - before.bg;
        assert!((db - up * up.dot(&db)).norm() < 1e-12);
        assert_eq!(after.vel, before.vel);
        assert_eq!(after.ba, before.ba);
        assert_eq!(after.deviation, before.deviation);
        // Joseph form of the gain used, k = (yaw and vertical-bias parts of P h / s).
        let b = p * row;
        let total = row.dot(&b) + 1e-6;
        let mut k = b / total;
        let along = up.dot(&k.fixed_rows::<3>(I_THETA));
        let bias_along = up.dot(&k.fixed_rows::<3>(I_BG));
        k.fill(0.0);
        for j in 0..3 {
            k[I_THETA + j] = up[j] * along;
            k[I_BG + j] = up[j] * bias_along;
        }
        let i_kh = Covariance::identity() - k * row.transpose();
        let joseph = i_kh * p * i_kh.transpose() + k * k.transpose() * 1e-6;
        let got = *ins.covariance();
        assert!(
            (got - joseph).amax() < 1e-12 * p.amax().max(1.0),
            "{}",
            (got - joseph).amax()
        );
        assert!(got.symmetric_eigen().eigenvalues.min() > 0.0);
    }

    #[test]
    fn a_gated_update_changes_nothing_and_an_applied_one_shrinks_the_variance() {
        let mut ins = Ins::new(
            Nominal::at_rest(quaternion_of(&Vector3::zeros())),
            noise(),
            9.81,
            0.0,
            0.02,
        );
        let mut row = Row::zeros();
        row[I_VEL] = 1.0;
        let before = ins.state().clone();
        let out = ins.update(
            &[Scalar {
                row,
                innovation: 100.0,
                variance: 0.01,
            }],
            10.0,
        );
        assert!(matches!(out, Outcome::Rejected { .. }));
        assert_eq!(ins.state(), &before);
        let out = ins.update(
            &[Scalar {
                row,
                innovation: 0.5,
                variance: 0.01,
            }],
            10.0,
        );
        assert!(matches!(out, Outcome::Applied { .. }));
        assert!((ins.state().vel.x - 0.5 / 1.01).abs() < 1e-12);
        assert!((ins.covariance()[(I_VEL, I_VEL)] - 0.01 / 1.01).abs() < 1e-12);
    }
}
