//! The input streams: the vocabulary the simulator, the capture, the daemon and the replay
//! share, and the tools that move a stream's bytes (captures on disk, paced feeding, pseudo-
//! terminals). Nothing here knows how a stream's bytes are framed (`crate::protocol`) or what
//! the estimator makes of them (`crate::pipeline`).
//!
//! The set of streams is data: [`Port::ALL`] lists them, and each has a [`StreamSpec`] (its
//! name, the file that holds its bytes in a capture). Code that treats every stream alike
//! iterates `Port::ALL` and keeps per-stream state in a [`PerPort`]; only the places that give
//! a stream its meaning (its framer in the pipeline, its config section, its sensor model in
//! the simulator, its status fields) name a port.
//!
//! - `capture`: the on-disk capture of a trial (one byte file per stream, a timeline);
//! - `feeder`: paced writing of chunks into each stream's pseudo-terminal;
//! - `pty`: pseudo-terminal pairs that stand in for serial ports.

pub mod capture;
pub mod feeder;
pub mod pty;

use serde::Serialize;

/// One input stream: a serial port and the sensor on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Port {
    /// The inertial unit (KVH-style binary frames).
    Imu,
    /// The heading sensor (NMEA 0183 sentences).
    Compass,
    /// The GNSS receiver: NMEA 0183 sentences from a serial port, or gpsd's JSON reports.
    /// Optional: the filter runs unaided without it.
    Gnss,
}

/// What the layers below the daemon know of a stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamSpec {
    /// The name in logs, the capture's timeline and the status message (`imu`).
    pub name: &'static str,
    /// The file that holds the stream's bytes in a capture directory.
    pub capture_file: &'static str,
}

impl Port {
    /// Every stream, in the order the daemon opens their ports and a capture lists their
    /// files. The index of a port in this list is [`Port::index`].
    pub const ALL: [Port; 3] = [Port::Imu, Port::Compass, Port::Gnss];

    /// How many streams there are.
    pub const COUNT: usize = Self::ALL.len();

    /// The stream's description. Capture file names are fixed by the captures already on disk.
    pub const fn spec(self) -> StreamSpec {
        match self {
            Self::Imu => StreamSpec {
                name: "imu",
                capture_file: "imu.bin",
            },
            Self::Compass => StreamSpec {
                name: "compass",
                capture_file: "compass.nmea",
            },
            Self::Gnss => StreamSpec {
                name: "gnss",
                capture_file: "gnss.log",
            },
        }
    }

    /// Whether the estimate needs the stream: the daemon is ready once every required port is
    /// open. An optional stream (GNSS) aids the filter while it talks.
    pub const fn required(self) -> bool {
        match self {
            Self::Imu | Self::Compass => true,
            Self::Gnss => false,
        }
    }

    /// The stream's position in [`Port::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The stream's name (`imu`, `compass`, `gnss`).
    pub const fn as_str(self) -> &'static str {
        self.spec().name
    }

    /// The stream named `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == name)
    }
}

impl std::fmt::Display for Port {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One value per stream, indexed by [`Port`]: always exactly one for each of `Port::ALL`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PerPort<T>(Vec<T>);

impl<T: Default> Default for PerPort<T> {
    fn default() -> Self {
        Self::from_fn(|_| T::default())
    }
}

impl<T> PerPort<T> {
    /// A value for each stream, made by `f` in `Port::ALL` order.
    pub fn from_fn(f: impl FnMut(Port) -> T) -> Self {
        Self(Port::ALL.into_iter().map(f).collect())
    }

    /// A value for each stream, made by `f` in `Port::ALL` order; the first error stops it.
    pub fn try_from_fn<E>(f: impl FnMut(Port) -> Result<T, E>) -> Result<Self, E> {
        Port::ALL
            .into_iter()
            .map(f)
            .collect::<Result<_, _>>()
            .map(Self)
    }

    /// Each stream with its value, in `Port::ALL` order.
    pub fn iter(&self) -> impl Iterator<Item = (Port, &T)> {
        Port::ALL.into_iter().zip(self.0.iter())
    }

    /// Each stream with its value, mutable, in `Port::ALL` order.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (Port, &mut T)> {
        Port::ALL.into_iter().zip(self.0.iter_mut())
    }

    /// The values in `Port::ALL` order.
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.0.iter()
    }

    /// A value for each stream, made from this one's.
    pub fn map<'a, U>(&'a self, mut f: impl FnMut(Port, &'a T) -> U) -> PerPort<U> {
        PerPort(self.iter().map(|(p, v)| f(p, v)).collect())
    }
}

impl<T> std::ops::Index<Port> for PerPort<T> {
    type Output = T;
    fn index(&self, port: Port) -> &T {
        &self.0[port.index()]
    }
}

impl<T> std::ops::IndexMut<Port> for PerPort<T> {
    fn index_mut(&mut self, port: Port) -> &mut T {
        &mut self.0[port.index()]
    }
}

/// Bytes as they arrived on one stream at `t_s`: host arrival time in the clock of whoever
/// made the chunk (the daemon's monotonic epoch, or a simulated trial's start).
#[derive(Clone, Debug, PartialEq)]
pub struct Chunk {
    pub t_s: f64,
    pub port: Port,
    pub bytes: Vec<u8>,
}

/// The true state at `t_s` (IMU time), in the units of the published contract.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    pub t_s: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// True heading, [0, 360).
    pub yaw_deg: f64,
    pub rate_dps: [f64; 3],
    pub bias_dps: [f64; 3],
    /// Heave of the reference point (the roll/pitch centre), m, **positive up**, and its
    /// velocity, m/s (NaN in a capture written before heave was recorded).
    pub heave_m: f64,
    pub heave_velocity_mps: f64,
}

impl TruthRow {
    /// The true heave of a point `p_m` fixed in the boat (body axes from the reference point:
    /// x forward, y starboard, z down, m), m, positive up: the reference point's heave less how
    /// far the true attitude lowers the point from where it sits when the boat is level.
    pub fn heave_at_m(&self, p_m: [f64; 3]) -> f64 {
        let r = nalgebra::Rotation3::from_euler_angles(
            self.roll_deg.to_radians(),
            self.pitch_deg.to_radians(),
            self.yaw_deg.to_radians(),
        );
        let p = nalgebra::Vector3::from(p_m);
        let lowered = (r * p)[2] - p[2];
        self.heave_m - lowered
    }
}

/// A simulated trial, one event at a time: the chunks the streams carry and the truth.
#[derive(Clone, Debug, PartialEq)]
pub enum SimEvent {
    Chunk(Chunk),
    Truth(TruthRow),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_to_starboard_heaves_down_as_the_boat_rolls_to_starboard() {
        let row = |roll_deg: f64, pitch_deg: f64| TruthRow {
            t_s: 0.0,
            roll_deg,
            pitch_deg,
            yaw_deg: 123.0,
            rate_dps: [0.0; 3],
            bias_dps: [0.0; 3],
            heave_m: 0.25,
            heave_velocity_mps: 0.0,
        };
        // Level: every point heaves with the reference point, whatever the heading.
        assert!((row(0.0, 0.0).heave_at_m([3.0, -2.0, 1.0]) - 0.25).abs() < 1e-12);
        // Roll 10° starboard down: 2 m to starboard goes down 2 sin 10°; 1 m below comes up
        // toward starboard side only by 1 - cos 10°.
        let h = row(10.0, 0.0).heave_at_m([0.0, 2.0, 0.0]);
        assert!(
            (h - (0.25 - 2.0 * 10f64.to_radians().sin())).abs() < 1e-12,
            "{h}"
        );
        let h = row(10.0, 0.0).heave_at_m([0.0, 0.0, 1.0]);
        assert!(
            (h - (0.25 + (1.0 - 10f64.to_radians().cos()))).abs() < 1e-12,
            "{h}"
        );
        // Pitch 5° bow up: 10 m forward goes up 10 sin 5°.
        let h = row(0.0, 5.0).heave_at_m([10.0, 0.0, 0.0]);
        assert!(
            (h - (0.25 + 10.0 * 5f64.to_radians().sin())).abs() < 1e-12,
            "{h}"
        );
    }

    #[test]
    fn every_stream_has_its_index_a_unique_name_and_a_unique_capture_file() {
        for (i, p) in Port::ALL.into_iter().enumerate() {
            assert_eq!(p.index(), i);
            assert_eq!(Port::from_name(p.as_str()), Some(p));
            for q in Port::ALL.into_iter().filter(|q| *q != p) {
                assert_ne!(p.as_str(), q.as_str());
                assert_ne!(p.spec().capture_file, q.spec().capture_file);
            }
        }
        assert_eq!(Port::from_name("gps"), None);
        // Captures already on disk name these files.
        assert_eq!(Port::Imu.spec().capture_file, "imu.bin");
        assert_eq!(Port::Compass.spec().capture_file, "compass.nmea");
        assert!(Port::Imu.required() && Port::Compass.required() && !Port::Gnss.required());
    }

    #[test]
    fn per_port_indexes_by_stream() {
        let mut m = PerPort::from_fn(|p| p.index() * 10);
        m[Port::Compass] += 1;
        assert_eq!(m[Port::Imu], 0);
        assert_eq!(m[Port::Compass], 11);
        let names: Vec<_> = m.iter().map(|(p, v)| format!("{p}={v}")).collect();
        assert_eq!(names, ["imu=0", "compass=11", "gnss=20"]);
    }
}
