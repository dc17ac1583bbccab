//! `sensor_msgs/msg/Imu` in CDR as ROS 2 puts it on the wire: the 4-byte encapsulation header
//! (CDR little-endian, options 0), then the fields in declaration order, each aligned to its
//! own size (at most 8) counted from the first byte after the header. Holds the message and
//! its byte layout only; what goes into it is `super`'s business.
//!
//! The field order is the message's (`sensor_msgs/msg/Imu.msg`, Jazzy and Kilted alike):
//! `std_msgs/Header header` (`builtin_interfaces/Time stamp` = int32 sec, uint32 nanosec;
//! `string frame_id`), `geometry_msgs/Quaternion orientation` (float64 x, y, z, w),
//! `float64[9] orientation_covariance`, `geometry_msgs/Vector3 angular_velocity` (float64 x,
//! y, z), `float64[9] angular_velocity_covariance`, `geometry_msgs/Vector3
//! linear_acceleration`, `float64[9] linear_acceleration_covariance`. A fixed-size array has
//! no length prefix; a string is a uint32 length counting its terminating NUL, then the bytes
//! and the NUL.

/// The encapsulation header of CDR little-endian (representation id 0x0001, options 0).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// One `sensor_msgs/msg/Imu`, in the units and frames the message states (rad, rad/s, m/s²).
#[derive(Clone, Debug, PartialEq)]
pub struct ImuMsg {
    pub stamp_sec: i32,
    pub stamp_nanosec: u32,
    pub frame_id: String,
    /// x, y, z, w.
    pub orientation: [f64; 4],
    /// Row-major 3×3, about x, y, z.
    pub orientation_covariance: [f64; 9],
    pub angular_velocity: [f64; 3],
    pub angular_velocity_covariance: [f64; 9],
    pub linear_acceleration: [f64; 3],
    pub linear_acceleration_covariance: [f64; 9],
}

/// A CDR little-endian writer; alignment counts from the end of the encapsulation header.
struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    fn new(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity);
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let body = self.buf.len() - CDR_LE_HEADER.len();
        let pad = (n - body % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64s(&mut self, v: &[f64]) {
        self.align(8);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// A string: uint32 length with the NUL, the bytes, the NUL. `s` holds no NUL (the
    /// configuration checks the frame id's characters).
    fn string(&mut self, s: &str) {
        let len = u32::try_from(s.len() + 1).unwrap_or(u32::MAX);
        self.u32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
}

impl ImuMsg {
    /// The message as CDR little-endian, header included.
    pub fn to_cdr(&self) -> Vec<u8> {
        // 4 header + 8 stamp + 4 length + frame id + NUL + ≤7 padding + 37 doubles.
        let mut w = Writer::new(4 + 8 + 4 + self.frame_id.len() + 1 + 7 + 37 * 8);
        w.i32(self.stamp_sec);
        w.u32(self.stamp_nanosec);
        w.string(&self.frame_id);
        w.f64s(&self.orientation);
        w.f64s(&self.orientation_covariance);
        w.f64s(&self.angular_velocity);
        w.f64s(&self.angular_velocity_covariance);
        w.f64s(&self.linear_acceleration);
        w.f64s(&self.linear_acceleration_covariance);
        w.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq<const N: usize>(k: f64) -> [f64; N] {
        std::array::from_fn(|i| k + i as f64)
    }

    fn msg(frame_id: &str) -> ImuMsg {
        ImuMsg {
            stamp_sec: 1_700_000_000,
            stamp_nanosec: 123_456_789,
            frame_id: frame_id.into(),
            orientation: seq(1.0),
            orientation_covariance: seq(10.0),
            angular_velocity: seq(20.0),
            angular_velocity_covariance: seq(30.0),
            linear_acceleration: seq(40.0),
            linear_acceleration_covariance: seq(50.0),
        }
    }

    fn f64_at(b: &[u8], at: usize) -> f64 {
        f64::from_le_bytes(b[at..at + 8].try_into().unwrap())
    }

    #[test]
    fn imu_layout_offsets_and_padding() {
        // "imu_link": length 9 at body 8, bytes at 12..21, padding to body 24.
        let b = msg("imu_link").to_cdr();
        assert_eq!(&b[..4], &CDR_LE_HEADER);
        let body = &b[4..];
        assert_eq!(&body[0..4], &1_700_000_000i32.to_le_bytes());
        assert_eq!(&body[4..8], &123_456_789u32.to_le_bytes());
        assert_eq!(&body[8..12], &9u32.to_le_bytes());
        assert_eq!(&body[12..21], b"imu_link\0");
        assert_eq!(&body[21..24], &[0, 0, 0], "padding to 8");
        assert_eq!(body.len(), 24 + 37 * 8);
        // orientation x at 24, w at 48; covariances after.
        assert_eq!(f64_at(body, 24), 1.0);
        assert_eq!(f64_at(body, 48), 4.0);
        assert_eq!(f64_at(body, 56), 10.0);
        assert_eq!(f64_at(body, 56 + 8 * 8), 18.0);
        assert_eq!(f64_at(body, 128), 20.0, "angular_velocity.x");
        assert_eq!(f64_at(body, 152), 30.0);
        assert_eq!(f64_at(body, 224), 40.0, "linear_acceleration.x");
        assert_eq!(f64_at(body, 248), 50.0);
        assert_eq!(f64_at(body, 248 + 8 * 8), 58.0);
    }

    #[test]
    fn the_frame_id_length_moves_the_padding() {
        // Length with NUL: 1 → doubles at 16 (3 bytes padding); 4 → 16 (0); 5 → 24 (7).
        for (id, first_double) in [("", 16), ("imu", 16), ("base", 24), ("imu_lnk", 24)] {
            let b = msg(id).to_cdr();
            let body = &b[4..];
            assert_eq!(body.len(), first_double + 37 * 8, "{id:?}");
            assert_eq!(f64_at(body, first_double), 1.0, "{id:?}");
            let end_of_string = 12 + id.len() + 1;
            assert!(body[end_of_string..first_double].iter().all(|&x| x == 0));
        }
    }
}
