//! State, covariance and the two EKF steps (docs/model.md §3-§4).
//!
//! The covariance is kept as three 3×3 blocks (attitude, attitude-bias, bias): the process
//! Jacobian is F = [[I + J dt, −E dt], [0, I]] and every observation row touches only the
//! attitude and (for the latency-compensated heading) the bias, so the predict is five 3×3
//! products and each update is a rank-one downdate. Measurements are applied as sequential
//! scalar updates (diagonal noise), with the innovation corrected for the earlier rows so
//! the result equals the batch update.

use nalgebra::{Matrix3, Matrix6, Vector3};

use super::model::{self, Trig};
use super::params::NoiseParams;

/// What became of an update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpdateOutcome {
    /// Applied; `nis` is the normalised innovation squared.
    Applied { nis: f64 },
    /// Rejected by the χ² gate; the state is unchanged.
    Rejected { nis: f64 },
}

/// The 6-state filter: attitude (rad) and gyro bias (rad/s).
#[derive(Clone, Debug)]
pub struct Ekf {
    /// Roll, pitch, yaw (rad); yaw in (−π, π].
    att: Vector3<f64>,
    /// Gyro bias b_r, b_p, b_y (rad/s).
    bias: Vector3<f64>,
    p_aa: Matrix3<f64>,
    p_ab: Matrix3<f64>,
    p_bb: Matrix3<f64>,
    /// Trig of the current roll and pitch.
    trig: Trig,
    /// Steps since `trig` was last computed exactly.
    trig_steps: u32,
    gyro_psd: f64,
    bias_psd: f64,
    /// Variance floors (rad², (rad/s)²).
    att_var_floor: f64,
    bias_var_floor: f64,
}

/// `trig` is recomputed exactly at least this often (bounds the rounding drift of `advance`).
const TRIG_REFRESH: u32 = 1024;

impl Ekf {
    /// A filter at `att_rad` with bias `bias_rps`, with the initial σ from `noise`.
    pub fn new(att_rad: Vector3<f64>, bias_rps: Vector3<f64>, noise: &NoiseParams) -> Self {
        let std = Vector3::repeat(noise.init_bias_std_dps.to_radians());
        Self::with_bias_std(att_rad, bias_rps, std, noise)
    }

    /// A filter at `att_rad` whose bias starts at `bias_rps` with σ `bias_std_rps` per axis
    /// (a bias carried across a re-initialisation or a restart); attitude σ from `noise`.
    pub fn with_bias_std(
        att_rad: Vector3<f64>,
        bias_rps: Vector3<f64>,
        bias_std_rps: Vector3<f64>,
        noise: &NoiseParams,
    ) -> Self {
        let tilt = noise.init_tilt_std_deg.to_radians().powi(2);
        let yaw = noise.init_yaw_std_deg.to_radians().powi(2);
        Self {
            att: Vector3::new(att_rad.x, att_rad.y, model::wrap_pi(att_rad.z)),
            bias: bias_rps,
            p_aa: Matrix3::from_diagonal(&Vector3::new(tilt, tilt, yaw)),
            p_ab: Matrix3::zeros(),
            p_bb: Matrix3::from_diagonal(&bias_std_rps.map(|v| v * v)),
            trig: Trig::new(att_rad.x, att_rad.y),
            trig_steps: 0,
            gyro_psd: noise.gyro_psd(),
            bias_psd: noise.bias_psd(),
            att_var_floor: noise.attitude_std_floor_deg.to_radians().powi(2),
            bias_var_floor: noise.bias_std_floor_dps.to_radians().powi(2),
        }
    }

    /// Roll, pitch, yaw in radians (yaw in (−π, π]).
    pub fn attitude(&self) -> Vector3<f64> {
        self.att
    }

    /// Gyro bias estimate, rad/s.
    pub fn bias(&self) -> Vector3<f64> {
        self.bias
    }

    /// σ of roll, pitch, yaw (rad).
    pub fn attitude_std(&self) -> Vector3<f64> {
        self.p_aa.diagonal().map(|v| v.max(0.0).sqrt())
    }

    /// σ of the three biases (rad/s).
    pub fn bias_std(&self) -> Vector3<f64> {
        self.p_bb.diagonal().map(|v| v.max(0.0).sqrt())
    }

    /// The 3×3 bias covariance ((rad/s)²).
    pub fn bias_covariance(&self) -> Matrix3<f64> {
        self.p_bb
    }

    /// The full 6×6 covariance (for tests and diagnostics).
    pub fn covariance(&self) -> Matrix6<f64> {
        let mut p = Matrix6::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.p_aa);
        p.fixed_view_mut::<3, 3>(0, 3).copy_from(&self.p_ab);
        p.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&self.p_ab.transpose());
        p.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.p_bb);
        p
    }

    /// Trig of the current roll and pitch (shared with callers that need R_bn).
    pub fn trig(&self) -> &Trig {
        &self.trig
    }

    /// Bias-corrected body rate for a raw gyro sample, rad/s.
    #[inline]
    pub fn corrected_rate(&self, gyro_rps: &Vector3<f64>) -> Vector3<f64> {
        gyro_rps - self.bias
    }

    /// Euler angle rates (φ', θ', ψ') for a raw gyro sample, rad/s.
    #[inline]
    pub fn euler_rates(&self, gyro_rps: &Vector3<f64>) -> Vector3<f64> {
        model::euler_rate_matrix(&self.trig) * (gyro_rps - self.bias)
    }

    /// True when the state and the covariance diagonal are finite and the diagonal positive.
    pub fn is_healthy(&self) -> bool {
        let diag_ok = |m: &Matrix3<f64>| m.diagonal().iter().all(|v| v.is_finite() && *v > 0.0);
        self.att.iter().all(|v| v.is_finite())
            && self.bias.iter().all(|v| v.is_finite())
            && diag_ok(&self.p_aa)
            && diag_ok(&self.p_bb)
            && self.p_ab.iter().all(|v| v.is_finite())
    }

    /// Propagates over `dt_s` with the gyro sample `gyro_rps` (ω_m, Earth rate already removed).
    ///
    /// The covariance takes the discrete step P ← Φ P Φᵀ + Q with Φ = I + F dt,
    /// F = [[J, −E], [0, 0]], and Q = [E Eᵀ qω dt, 0; 0, q_b dt I]. A congruence plus a
    /// positive semi-definite Q keeps P positive semi-definite for any dt and rate; the Euler
    /// step of the Riccati equation used before (Φ P Φᵀ less its dt² F P Fᵀ term) did not, and
    /// lost definiteness at 100-200 Hz on a rough sea. Block form: with a = J Paa − E Pabᵀ and
    /// c = J Pab − E Pbb, Paa ← Paa + (a + aᵀ) dt + (a Jᵀ − c Eᵀ) dt² + Qa, Pab ← Pab + c dt.
    /// Only the upper triangle is computed and mirrored (the update rows keep P exactly
    /// symmetric too), and the variances are held at their floors.
    #[inline]
    pub fn predict(&mut self, gyro_rps: &Vector3<f64>, dt_s: f64) {
        let w = gyro_rps - self.bias;
        let (e, j) = model::euler_rate_matrix_and_jacobian(&self.trig, &w);
        let d_att = e * w * dt_s;
        self.att += d_att;
        self.att.z = model::wrap_pi(self.att.z);

        let a = jacobian_mul(&j, &self.p_aa) - euler_mul(&e, &self.p_ab.transpose());
        let c = jacobian_mul(&j, &self.p_ab) - euler_mul(&e, &self.p_bb);
        let q = euler_gram(&e) * (self.gyro_psd * dt_s);
        // a Jᵀ = (J aᵀ)ᵀ and c Eᵀ = (E cᵀ)ᵀ use the zeros of J and E.
        let second = (jacobian_mul(&j, &a.transpose()) - euler_mul(&e, &c.transpose())).transpose();
        // Upper triangle, mirrored: the result is exactly symmetric.
        let dt2 = dt_s * dt_s;
        for (i, k) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)] {
            let v = self.p_aa[(i, k)]
                + (a[(i, k)] + a[(k, i)]) * dt_s
                + second[(i, k)] * dt2
                + q[(i, k)];
            self.p_aa[(i, k)] = v;
            self.p_aa[(k, i)] = v;
        }
        self.p_ab += c * dt_s;
        let q_b = self.bias_psd * dt_s;
        self.p_bb[(0, 0)] += q_b;
        self.p_bb[(1, 1)] += q_b;
        self.p_bb[(2, 2)] += q_b;
        self.hold_floors();
        self.advance_trig(d_att.x, d_att.y);
    }

    /// Raises any variance below its floor to the floor. Adding to a diagonal element keeps P
    /// positive semi-definite; the floors stand for model error the filter does not carry
    /// (the bias is never known better than its in-run stability over the wave band).
    #[inline]
    fn hold_floors(&mut self) {
        for i in 0..3 {
            if self.p_aa[(i, i)] < self.att_var_floor {
                self.p_aa[(i, i)] = self.att_var_floor;
            }
            if self.p_bb[(i, i)] < self.bias_var_floor {
                self.p_bb[(i, i)] = self.bias_var_floor;
            }
        }
    }

    /// Adds `var_rad2` to the roll, pitch and yaw variances: the motion during an IMU outage
    /// is unknown, so the attitude is less certain than the propagation claims.
    pub fn inflate_attitude(&mut self, var_rad2: f64) {
        for i in 0..3 {
            self.p_aa[(i, i)] += var_rad2;
        }
    }

    /// Carries the filter over `dt_s` without gyro samples (an IMU gap): the attitude moves by
    /// `d_att_rad`, what is assumed of the motion, and each attitude variance grows by
    /// `var_rad2`, what is not known of it; the bias's random walk over the gap is added. The
    /// linearised step of `predict` is not taken: over seconds it would integrate one sample's
    /// rate (a wave's roll rate) into the attitude, and its Jacobian would be meaningless.
    /// Adding to the diagonal keeps P positive semi-definite.
    pub fn coast(&mut self, d_att_rad: &Vector3<f64>, var_rad2: &Vector3<f64>, dt_s: f64) {
        self.att += d_att_rad;
        self.att.z = model::wrap_pi(self.att.z);
        let q_b = self.bias_psd * dt_s.max(0.0);
        for i in 0..3 {
            self.p_aa[(i, i)] += var_rad2[i].max(0.0);
            self.p_bb[(i, i)] += q_b;
        }
        self.hold_floors();
        self.trig = Trig::new(self.att.x, self.att.y);
        self.trig_steps = 0;
    }

    /// Adds `var_rad2` to the variance of attitude axis `axis` (0 roll, 1 pitch, 2 yaw): an
    /// angle a measurement contradicts.
    pub fn inflate_attitude_axis(&mut self, axis: usize, var_rad2: f64) {
        if axis < 3 {
            self.p_aa[(axis, axis)] += var_rad2;
        }
    }

    /// Adds `var_rps2` to the variance of gyro bias axis `axis`: a bias learnt against a
    /// measurement model that has since changed (the compass's deviation, once learnt).
    pub fn inflate_bias_axis(&mut self, axis: usize, var_rps2: f64) {
        if axis < 3 {
            self.p_bb[(axis, axis)] += var_rps2;
        }
    }

    /// Keeps `trig` in step with roll and pitch: small steps rotate it, a large step or every
    /// `TRIG_REFRESH` steps recomputes it exactly.
    #[inline]
    fn advance_trig(&mut self, d_roll: f64, d_pitch: f64) {
        self.trig_steps += 1;
        if self.trig_steps >= TRIG_REFRESH || !self.trig.advance(d_roll, d_pitch) {
            self.trig = Trig::new(self.att.x, self.att.y);
            self.trig_steps = 0;
        }
    }

    /// Accelerometer update (docs/model.md §4.3) with the specific force `accel_mps2` already cleared
    /// of known non-gravity terms, per-axis variance `var_mps2`, gravity `g`, and a χ² gate.
    /// Axes with `valid[i] == false` are skipped.
    ///
    /// With all three axes valid the noise is isotropic and HᵀH = g² diag(cos²θ, 1), so the
    /// three rows carry exactly the information of two independent pseudo-measurements, of
    /// roll and of pitch, plus a residual orthogonal to H that only enters the NIS. That is
    /// applied as two scalar updates on unit rows. Otherwise the valid rows are applied one by
    /// one. Both give the batch EKF update (tested).
    #[inline]
    pub fn update_accel(
        &mut self,
        accel_mps2: &Vector3<f64>,
        valid: [bool; 3],
        var_mps2: f64,
        g: f64,
        gate_chi2: f64,
    ) -> UpdateOutcome {
        let h = model::gravity_specific_force(&self.trig, g);
        let rows = model::gravity_jacobian(&self.trig, g);
        let nu = accel_mps2 - h;
        if valid == [true; 3] {
            return self.update_tilt_pseudo(&nu, &rows, var_mps2, gate_chi2);
        }

        // Dry run on the (φ, θ) block: the sequential innovations and their variances give
        // the NIS of the batch update without touching the state.
        let mut pa = [
            [self.p_aa[(0, 0)], self.p_aa[(0, 1)]],
            [self.p_aa[(1, 0)], self.p_aa[(1, 1)]],
        ];
        let mut d = [0.0f64; 2];
        let mut nis = 0.0;
        for i in 0..3 {
            if !valid[i] {
                continue;
            }
            let hr = rows[i];
            let u = [
                pa[0][0] * hr[0] + pa[0][1] * hr[1],
                pa[1][0] * hr[0] + pa[1][1] * hr[1],
            ];
            let s = hr[0] * u[0] + hr[1] * u[1] + var_mps2;
            let v = nu[i] - hr[0] * d[0] - hr[1] * d[1];
            nis += v * v / s;
            let inv = 1.0 / s;
            d[0] += u[0] * v * inv;
            d[1] += u[1] * v * inv;
            for (r, ur) in pa.iter_mut().zip(u) {
                r[0] -= ur * u[0] * inv;
                r[1] -= ur * u[1] * inv;
            }
        }
        if !within_gate(nis, gate_chi2) {
            return UpdateOutcome::Rejected { nis };
        }

        let att0 = self.att;
        for i in 0..3 {
            if !valid[i] {
                continue;
            }
            let hr = rows[i];
            let da = self.att - att0;
            let v = nu[i] - hr[0] * da.x - hr[1] * da.y;
            let ua = self.p_aa.column(0) * hr[0] + self.p_aa.column(1) * hr[1];
            let ub = self.p_ab.row(0).transpose() * hr[0] + self.p_ab.row(1).transpose() * hr[1];
            let s = hr[0] * ua.x + hr[1] * ua.y + var_mps2;
            self.apply_scalar(&ua, &ub, s, v);
        }
        self.finish_update(&att0);
        UpdateOutcome::Applied { nis }
    }

    /// The all-axes accelerometer update as roll and pitch pseudo-measurements.
    #[inline]
    fn update_tilt_pseudo(
        &mut self,
        nu: &Vector3<f64>,
        rows: &[[f64; 2]; 3],
        var_mps2: f64,
        gate_chi2: f64,
    ) -> UpdateOutcome {
        // Hᵀν and the diagonal of HᵀH (its off-diagonal is zero).
        let a_roll = rows[0][0] * nu.x + rows[1][0] * nu.y + rows[2][0] * nu.z;
        let a_pitch = rows[0][1] * nu.x + rows[1][1] * nu.y + rows[2][1] * nu.z;
        let n_roll = rows[0][0] * rows[0][0] + rows[1][0] * rows[1][0] + rows[2][0] * rows[2][0];
        let n_pitch = rows[0][1] * rows[0][1] + rows[1][1] * rows[1][1] + rows[2][1] * rows[2][1];
        // Roll is unobservable from gravity at θ = ±90°; the pitch guard re-initialises first.
        let use_roll = n_roll > 1e-9 * n_pitch;
        let inv_var = 1.0 / var_mps2;
        let inv_n_pitch = 1.0 / n_pitch;
        let (z_roll, r_roll) = if use_roll {
            let inv_n_roll = 1.0 / n_roll;
            (a_roll * inv_n_roll, var_mps2 * inv_n_roll)
        } else {
            (0.0, f64::INFINITY)
        };
        let (z_pitch, r_pitch) = (a_pitch * inv_n_pitch, var_mps2 * inv_n_pitch);
        let explained = if use_roll { a_roll * z_roll } else { 0.0 } + a_pitch * z_pitch;
        let mut nis = (nu.norm_squared() - explained).max(0.0) * inv_var;

        // Dry run of the two scalar updates on the (φ, θ) block for the rest of the NIS; its
        // innovation variances are exactly those the real updates will see.
        let (p00, p01, p11) = (self.p_aa[(0, 0)], self.p_aa[(0, 1)], self.p_aa[(1, 1)]);
        let (mut p11_after, mut d_pitch, mut inv_s1) = (p11, 0.0, 0.0);
        if use_roll {
            inv_s1 = 1.0 / (p00 + r_roll);
            nis += z_roll * z_roll * inv_s1;
            p11_after -= p01 * p01 * inv_s1;
            d_pitch = p01 * z_roll * inv_s1;
        }
        let v2 = z_pitch - d_pitch;
        let inv_s2 = 1.0 / (p11_after + r_pitch);
        nis += v2 * v2 * inv_s2;
        if !within_gate(nis, gate_chi2) {
            return UpdateOutcome::Rejected { nis };
        }

        let att0 = self.att;
        if use_roll {
            let ua: Vector3<f64> = self.p_aa.column(0).into();
            let ub: Vector3<f64> = self.p_ab.row(0).transpose();
            self.apply_scalar_inv(&ua, &ub, inv_s1, z_roll);
        }
        let ua: Vector3<f64> = self.p_aa.column(1).into();
        let ub: Vector3<f64> = self.p_ab.row(1).transpose();
        self.apply_scalar_inv(&ua, &ub, inv_s2, v2);
        self.finish_update(&att0);
        UpdateOutcome::Applied { nis }
    }

    /// Wraps yaw and moves the trig cache by the update's attitude change.
    #[inline]
    fn finish_update(&mut self, att0: &Vector3<f64>) {
        let d = self.att - att0;
        self.att.z = model::wrap_pi(self.att.z);
        self.advance_trig(d.x, d.y);
    }

    /// Compass update: `heading_rad` (true heading) observed `latency_s` ago, with the
    /// current raw gyro sample `gyro_rps` used to project the heading back over the latency.
    /// The innovation is wrapped to (−π, π] (docs/model.md §4.4).
    pub fn update_heading(
        &mut self,
        heading_rad: f64,
        latency_s: f64,
        gyro_rps: &Vector3<f64>,
        var_rad2: f64,
        gate_chi2: f64,
    ) -> UpdateOutcome {
        let w = gyro_rps - self.bias;
        let (e, j) = model::euler_rate_matrix_and_jacobian(&self.trig, &w);
        let e_row = e.row(2).transpose();
        let yaw_rate = e_row.dot(&w);
        // h = ψ − τ ψ'(φ, θ, b)
        let predicted = self.att.z - latency_s * yaw_rate;
        let ha = Vector3::new(-latency_s * j[(2, 0)], -latency_s * j[(2, 1)], 1.0);
        let hb = e_row * latency_s;
        let ua = self.p_aa * ha + self.p_ab * hb;
        let ub = self.p_ab.transpose() * ha + self.p_bb * hb;
        let s = ha.dot(&ua) + hb.dot(&ub) + var_rad2;
        let v = model::wrap_pi(heading_rad - predicted);
        let nis = v * v / s;
        if !within_gate(nis, gate_chi2) {
            return UpdateOutcome::Rejected { nis };
        }
        let att0 = self.att;
        self.apply_scalar(&ua, &ub, s, v);
        self.finish_update(&att0);
        UpdateOutcome::Applied { nis }
    }

    /// A heading of the instant since which the yaw turned by `yaw_change_rad`
    /// (h = ψ − Δψ, Δψ given), correcting only the yaw and the gyro bias about the vertical:
    /// the gain's other parts are zeroed, and the covariance follows in the Joseph form, which
    /// holds for any gain (a Schmidt update). For a heading far more precise than the roll and
    /// pitch's coupling to it is known (a dual antenna's): the filter's tilt σ is kept wide
    /// for the waves, and its full gain would hand the heading's noise to the roll.
    pub fn update_heading_yaw_only(
        &mut self,
        heading_rad: f64,
        yaw_change_rad: f64,
        var_rad2: f64,
        gate_chi2: f64,
    ) -> UpdateOutcome {
        let v = model::wrap_pi(heading_rad - (self.att.z - yaw_change_rad));
        // b = P h for h = (0, 0, 1 | 0).
        let ua = self.p_aa.column(2).into_owned();
        let ub = self.p_ab.row(2).transpose();
        let s = ua.z + var_rad2;
        let nis = v * v / s;
        if !within_gate(nis, gate_chi2) {
            return UpdateOutcome::Rejected { nis };
        }
        // The vertical (up) in body axes, the direction of −g's specific force: the bias
        // about it is what a heading teaches.
        let up = -model::gravity_specific_force(&self.trig, 1.0);
        let ka = Vector3::new(0.0, 0.0, ua.z / s);
        let kb = up * (up.dot(&ub) / s);
        let att0 = self.att;
        self.att += ka * v;
        self.bias += kb * v;
        // Joseph form, P − k bᵀ − b kᵀ + s k kᵀ, by blocks.
        self.p_aa += -ka * ua.transpose() - ua * ka.transpose() + ka * ka.transpose() * s;
        self.p_ab += -ka * ub.transpose() - ua * kb.transpose() + ka * kb.transpose() * s;
        self.p_bb += -kb * ub.transpose() - ub * kb.transpose() + kb * kb.transpose() * s;
        self.finish_update(&att0);
        UpdateOutcome::Applied { nis }
    }

    /// x += u v / s, P −= u uᵀ / s, with u = P Hᵀ split into attitude and bias parts.
    #[inline]
    fn apply_scalar(&mut self, ua: &Vector3<f64>, ub: &Vector3<f64>, s: f64, v: f64) {
        self.apply_scalar_inv(ua, ub, 1.0 / s, v);
    }

    /// `apply_scalar` with 1/s given.
    #[inline]
    fn apply_scalar_inv(&mut self, ua: &Vector3<f64>, ub: &Vector3<f64>, inv: f64, v: f64) {
        self.att += ua * (v * inv);
        self.bias += ub * (v * inv);
        self.p_aa -= ua * ua.transpose() * inv;
        self.p_ab -= ua * ub.transpose() * inv;
        self.p_bb -= ub * ub.transpose() * inv;
    }
}

/// True when the NIS passes the χ² gate; a NaN NIS never does.
#[inline]
fn within_gate(nis: f64, gate_chi2: f64) -> bool {
    matches!(
        nis.partial_cmp(&gate_chi2),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// E · M for the Euler-rate matrix's structure (first column (1, 0, 0)ᵀ).
#[inline]
fn euler_mul(e: &Matrix3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    let (r0, r1, r2) = (m.row(0), m.row(1), m.row(2));
    let mut out = Matrix3::zeros();
    out.set_row(0, &(r0 + r1 * e[(0, 1)] + r2 * e[(0, 2)]));
    out.set_row(1, &(r1 * e[(1, 1)] + r2 * e[(1, 2)]));
    out.set_row(2, &(r1 * e[(2, 1)] + r2 * e[(2, 2)]));
    out
}

/// E · Eᵀ for the same structure, exactly symmetric.
#[inline]
fn euler_gram(e: &Matrix3<f64>) -> Matrix3<f64> {
    let (e01, e02, e11, e12, e21, e22) = (
        e[(0, 1)],
        e[(0, 2)],
        e[(1, 1)],
        e[(1, 2)],
        e[(2, 1)],
        e[(2, 2)],
    );
    let g01 = e01 * e11 + e02 * e12;
    let g02 = e01 * e21 + e02 * e22;
    let g12 = e11 * e21 + e12 * e22;
    Matrix3::new(
        1.0 + e01 * e01 + e02 * e02,
        g01,
        g02,
        g01,
        e11 * e11 + e12 * e12,
        g12,
        g02,
        g12,
        e21 * e21 + e22 * e22,
    )
}

/// J · M for the attitude Jacobian's sparsity (third column zero, row 1 only in column 0).
#[inline]
fn jacobian_mul(j: &Matrix3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    let r0 = m.row(0);
    let r1 = m.row(1);
    let mut out = Matrix3::zeros();
    out.set_row(0, &(r0 * j[(0, 0)] + r1 * j[(0, 1)]));
    out.set_row(1, &(r0 * j[(1, 0)]));
    out.set_row(2, &(r0 * j[(2, 0)] + r1 * j[(2, 1)]));
    out
}

#[cfg(test)]
mod tests {

    #[test]
    fn inflating_one_bias_axis_widens_only_its_sigma() {
        let mut ekf = Ekf::new(Vector3::zeros(), Vector3::zeros(), &NoiseParams::default());
        let before = ekf.bias_std();
        ekf.inflate_bias_axis(2, 1e-6);
        let after = ekf.bias_std();
        assert_eq!((after.x, after.y), (before.x, before.y));
        assert!((after.z.powi(2) - before.z.powi(2) - 1e-6).abs() < 1e-15);
        ekf.inflate_bias_axis(3, 1.0);
        assert_eq!(ekf.bias_std(), after);
    }

    use super::*;
    use crate::filter::model::gravity_specific_force;

    /// A yaw-only heading update moves the yaw and the gyro bias about the vertical alone,
    /// and its covariance is the Joseph form's of that gain.
    #[test]
    fn a_yaw_only_heading_update_moves_the_yaw_and_the_vertical_bias_alone() {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::new(0.3, -0.1, 1.0), Vector3::zeros(), &noise);
        // Correlate the yaw with every other state.
        let mut p = ekf.covariance();
        for i in [0, 1, 3, 4, 5] {
            let c = 0.4 * (p[(2, 2)] * p[(i, i)]).sqrt();
            p[(2, i)] = c;
            p[(i, 2)] = c;
        }
        ekf.p_aa = p.fixed_view::<3, 3>(0, 0).into_owned();
        ekf.p_ab = p.fixed_view::<3, 3>(0, 3).into_owned();
        ekf.p_bb = p.fixed_view::<3, 3>(3, 3).into_owned();
        let (att, bias) = (ekf.attitude(), ekf.bias());
        let var = 1e-6;
        let out = ekf.update_heading_yaw_only(1.01, 0.0, var, 1e9);
        assert!(matches!(out, UpdateOutcome::Applied { .. }));
        assert_eq!((ekf.attitude().x, ekf.attitude().y), (att.x, att.y));
        assert!(ekf.attitude().z > att.z + 1e-3);
        let (sr, cr, sp, cp) = (0.3f64.sin(), 0.3f64.cos(), (-0.1f64).sin(), (-0.1f64).cos());
        let up = Vector3::new(-sp, sr * cp, cr * cp);
        let db = ekf.bias() - bias;
        assert!(db.norm() > 0.0);
        assert!((db - up * up.dot(&db)).norm() < 1e-15);
        let h = nalgebra::Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let b = p * h;
        let s = b[2] + var;
        let kb = up * (up.dot(&b.fixed_rows::<3>(3)) / s);
        let k = nalgebra::Vector6::new(0.0, 0.0, b[2] / s, kb.x, kb.y, kb.z);
        let i_kh = Matrix6::identity() - k * h.transpose();
        let joseph = i_kh * p * i_kh.transpose() + k * k.transpose() * var;
        assert!((ekf.covariance() - joseph).amax() < 1e-15);
        assert!(ekf.covariance().symmetric_eigen().eigenvalues.min() > 0.0);
    }

    const G: f64 = 9.80665;

    fn level_still_run(bias_dps: Vector3<f64>, seconds: f64) -> Ekf {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::zeros(), Vector3::zeros(), &noise);
        let dt = 0.001;
        let gyro = bias_dps.map(f64::to_radians);
        let accel = Vector3::new(0.0, 0.0, -G);
        let steps = (seconds / dt) as usize;
        for k in 0..steps {
            ekf.predict(&gyro, dt);
            ekf.update_accel(&accel, [true; 3], noise.accel_variance(0.0, 0.0), G, 1e9);
            if k % 100 == 0 {
                ekf.update_heading(0.0, 0.0, &gyro, noise.compass_variance(), 1e9);
            }
        }
        ekf
    }

    #[test]
    fn level_and_still_bias_converges_to_injected_value() {
        let injected = Vector3::new(0.5, -0.7, 0.9);
        let ekf = level_still_run(injected, 120.0);
        let est = ekf.bias().map(f64::to_degrees);
        for i in 0..3 {
            assert!(
                (est[i] - injected[i]).abs() < 0.005,
                "axis {i}: {} vs {}",
                est[i],
                injected[i]
            );
        }
        let att = ekf.attitude().map(f64::to_degrees);
        assert!(att.norm() < 0.1, "attitude {att:?}");
    }

    #[test]
    fn steady_turn_keeps_attitude_and_bias() {
        // Level, constant yaw rate 3 deg/s, heading measured exactly.
        let noise = NoiseParams::default();
        let bias = Vector3::new(0.2, -0.3, 0.4).map(f64::to_radians);
        let rate = 3f64.to_radians();
        let mut ekf = Ekf::new(Vector3::zeros(), Vector3::zeros(), &noise);
        let dt = 0.001;
        let gyro = Vector3::new(0.0, 0.0, rate) + bias;
        let accel = Vector3::new(0.0, 0.0, -G);
        for k in 1..=180_000usize {
            ekf.predict(&gyro, dt);
            ekf.update_accel(&accel, [true; 3], noise.accel_variance(0.0, 0.0), G, 1e9);
            if k % 100 == 0 {
                let heading = model::wrap_pi(rate * k as f64 * dt);
                ekf.update_heading(heading, 0.0, &gyro, noise.compass_variance(), 1e9);
            }
        }
        let err = (ekf.bias() - bias).map(f64::to_degrees);
        assert!(err.amax() < 0.005, "bias error {err:?} deg/s");
        let yaw_truth = model::wrap_pi(rate * 180.0);
        assert!(
            model::wrap_pi(ekf.attitude().z - yaw_truth)
                .abs()
                .to_degrees()
                < 0.05
        );
    }

    #[test]
    fn covariance_stays_symmetric_positive_definite() {
        let ekf = level_still_run(Vector3::new(0.3, 0.1, -0.2), 30.0);
        let p = ekf.covariance();
        assert!((p - p.transpose()).amax() < 1e-15);
        assert!(p.cholesky().is_some(), "P not positive definite: {p}");
        assert!(ekf.is_healthy());
    }

    #[test]
    fn accel_gate_rejects_a_gross_outlier_and_leaves_state() {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::zeros(), Vector3::zeros(), &noise);
        let before = ekf.attitude();
        let out = ekf.update_accel(
            &Vector3::new(30.0, 0.0, -G),
            [true; 3],
            0.25,
            G,
            noise.accel_gate_chi2,
        );
        assert!(matches!(out, UpdateOutcome::Rejected { nis } if nis > noise.accel_gate_chi2));
        assert_eq!(ekf.attitude(), before);
    }

    #[test]
    fn invalid_axes_do_not_enter() {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::zeros(), Vector3::zeros(), &noise);
        // A wildly wrong y axis flagged invalid must not move roll.
        let tilted = gravity_specific_force(&Trig::new(0.0, 0.02), G);
        let accel = Vector3::new(tilted.x, 50.0, tilted.z);
        let out = ekf.update_accel(&accel, [true, false, true], 0.01, G, 1e9);
        assert!(matches!(out, UpdateOutcome::Applied { .. }));
        assert!(ekf.attitude().x.abs() < 1e-9);
        assert!(ekf.attitude().y > 0.01);
    }

    #[test]
    fn sequential_update_equals_batch_update() {
        for valid in [[true; 3], [true, false, true], [false, true, true]] {
            check_against_batch(valid);
        }
    }

    #[test]
    fn sparse_jacobian_product_matches_dense() {
        let t = Trig::new(0.3, -0.4);
        let j = model::euler_rate_jacobian(&t, &Vector3::new(0.5, -0.2, 0.9));
        let m = Matrix3::new(1.0, 2.0, 3.0, -4.0, 5.0, 0.5, 0.25, -1.5, 7.0);
        assert!((jacobian_mul(&j, &m) - j * m).amax() < 1e-15);
        let e = model::euler_rate_matrix(&t);
        assert!((euler_mul(&e, &m) - e * m).amax() < 1e-14);
        assert!((euler_gram(&e) - e * e.transpose()).amax() < 1e-14);
    }

    #[test]
    fn coast_moves_the_attitude_and_only_widens_p() {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::new(0.1, -0.05, 3.1), Vector3::zeros(), &noise);
        for _ in 0..1000 {
            ekf.predict(&Vector3::new(0.2, -0.1, 0.05), 0.001);
        }
        let (p0, att0) = (ekf.covariance(), ekf.attitude());
        ekf.coast(
            &Vector3::new(0.0, 0.0, 0.2),
            &Vector3::new(0.01, 0.01, 0.04),
            5.0,
        );
        let att = ekf.attitude();
        assert!((att.x - att0.x).abs() < 1e-15 && (att.y - att0.y).abs() < 1e-15);
        // Yaw wrapped past π.
        assert!((model::wrap_pi(att.z - att0.z) - 0.2).abs() < 1e-12 && att.z < 0.0);
        let d = ekf.covariance() - p0;
        for i in 0..6 {
            for k in 0..6 {
                if i != k {
                    assert_eq!(d[(i, k)], 0.0);
                }
            }
        }
        assert!((d[(2, 2)] - 0.04).abs() < 1e-15 && d[(3, 3)] > 0.0);
        assert!(ekf.is_healthy());
    }

    #[test]
    fn predict_matches_discrete_covariance_propagation() {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::new(0.2, -0.1, 0.3), Vector3::zeros(), &noise);
        for _ in 0..100 {
            ekf.predict(&Vector3::new(0.5, -0.3, 0.2), 0.001);
        }
        let p0 = ekf.covariance();
        let t = *ekf.trig();
        let w = Vector3::new(0.8, 0.4, -0.3) - ekf.bias();
        let dt = 0.001;
        let e = model::euler_rate_matrix(&t);
        let j = model::euler_rate_jacobian(&t, &w);
        let mut f = Matrix6::identity();
        f.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() + j * dt));
        f.fixed_view_mut::<3, 3>(0, 3).copy_from(&(e * -dt));
        let mut q = Matrix6::zeros();
        q.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(e * e.transpose() * (noise.gyro_psd() * dt)));
        q.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * (noise.bias_psd() * dt)));
        let discrete = f * p0 * f.transpose() + q;
        ekf.predict(&Vector3::new(0.8, 0.4, -0.3), dt);
        let p1 = ekf.covariance();
        // The block form is the discrete propagation itself, to rounding.
        let scale = p0.amax();
        assert!(
            (p1 - discrete).amax() < 1e-13 * scale,
            "{}",
            (p1 - discrete).amax() / scale
        );
        assert_eq!(p1, p1.transpose());
    }

    fn check_against_batch(valid: [bool; 3]) {
        let noise = NoiseParams::default();
        let mut ekf = Ekf::new(Vector3::new(0.1, -0.05, 0.3), Vector3::zeros(), &noise);
        for _ in 0..50 {
            ekf.predict(&Vector3::new(0.3, -0.2, 0.1), 0.01);
        }
        let p0 = ekf.covariance();
        let t = *ekf.trig();
        let y = Vector3::new(0.5, 0.4, -9.7);
        let r = 0.2;
        // Batch EKF update with the full 3×6 H.
        let rows = model::gravity_jacobian(&t, G);
        let used: Vec<usize> = (0..3).filter(|&i| valid[i]).collect();
        let mut hm = nalgebra::DMatrix::<f64>::zeros(used.len(), 6);
        for (k, &i) in used.iter().enumerate() {
            hm[(k, 0)] = rows[i][0];
            hm[(k, 1)] = rows[i][1];
        }
        let p0d = nalgebra::DMatrix::from_column_slice(6, 6, p0.as_slice());
        let s =
            &hm * &p0d * hm.transpose() + nalgebra::DMatrix::identity(used.len(), used.len()) * r;
        let s_inv = s.clone().try_inverse().unwrap();
        let k = &p0d * hm.transpose() * &s_inv;
        let full_nu = y - model::gravity_specific_force(&t, G);
        let nu = nalgebra::DVector::from_iterator(used.len(), used.iter().map(|&i| full_nu[i]));
        let mut x0 = nalgebra::DVector::zeros(6);
        x0.rows_mut(0, 3).copy_from(&ekf.attitude());
        let x_batch = x0 + &k * &nu;
        let p_batch = (nalgebra::DMatrix::identity(6, 6) - &k * &hm) * &p0d;
        let nis_batch = nu.dot(&(&s_inv * &nu));

        let out = ekf.update_accel(&y, valid, r, G, 1e9);
        let UpdateOutcome::Applied { nis } = out else {
            panic!("rejected")
        };
        assert!((nis - nis_batch).abs() < 1e-9 * nis_batch.max(1.0));
        let att = ekf.attitude();
        for i in 0..3 {
            assert!((att[i] - x_batch[i]).abs() < 1e-12, "state {i} {valid:?}");
        }
        let p1 = ekf.covariance();
        for i in 0..6 {
            for j in 0..6 {
                assert!(
                    (p1[(i, j)] - p_batch[(i, j)]).abs() < 1e-12,
                    "P[{i},{j}] {valid:?}"
                );
            }
        }
    }
}
