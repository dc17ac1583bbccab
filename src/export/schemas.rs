//! The MCAP file's topics and their schemas: one JSON Schema per topic, so that Foxglove and
//! PlotJuggler list every field with its unit. The daemon's own messages keep their wire
//! shape (docs/interface.md); the attitude is also given as Foxglove's well-known
//! `foxglove.FrameTransform` (vendored unchanged in `foxglove/`, MIT), which its 3D panel
//! draws.

use serde_json::{Value, json};

/// A topic of the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    Attitude,
    GyroBias,
    Motion,
    FilterStatus,
    Transform,
    RawImu,
    RawHeading,
    RawGnss,
}

impl Topic {
    pub const ALL: [Topic; 8] = [
        Topic::Attitude,
        Topic::GyroBias,
        Topic::Motion,
        Topic::FilterStatus,
        Topic::Transform,
        Topic::RawImu,
        Topic::RawHeading,
        Topic::RawGnss,
    ];

    /// The channel's topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Attitude => "/attitude",
            Topic::GyroBias => "/gyro_bias",
            Topic::Motion => "/motion",
            Topic::FilterStatus => "/status/filter",
            Topic::Transform => "/tf",
            Topic::RawImu => "/raw/imu",
            Topic::RawHeading => "/raw/compass",
            Topic::RawGnss => "/raw/gnss",
        }
    }

    /// The schema's name (Foxglove recognises `foxglove.*` names as its own).
    pub fn schema_name(self) -> &'static str {
        match self {
            Topic::Attitude => "attituded.Attitude",
            Topic::GyroBias => "attituded.GyroBias",
            Topic::Motion => "attituded.Motion",
            Topic::FilterStatus => "attituded.FilterStatus",
            Topic::Transform => "foxglove.FrameTransform",
            Topic::RawImu => "attituded.RawImu",
            Topic::RawHeading => "attituded.RawHeading",
            Topic::RawGnss => "attituded.RawGnss",
        }
    }

    /// The JSON Schema text.
    pub fn schema(self) -> String {
        match self {
            Topic::Transform => FRAME_TRANSFORM.to_string(),
            Topic::FilterStatus => open_object(self.schema_name(), self.description()),
            _ => {
                let props: serde_json::Map<String, Value> = self
                    .table()
                    .iter()
                    .map(|f| (f.name.to_string(), f.ty.schema(f.desc)))
                    .collect();
                json!({
                    "title": self.schema_name(),
                    "description": self.description(),
                    "type": "object",
                    "properties": props,
                })
                .to_string()
            }
        }
    }

    /// The names of the fields the schema lists (empty: an open object).
    pub fn fields(self) -> Vec<&'static str> {
        self.table().iter().map(|f| f.name).collect()
    }

    /// What the topic carries (Foxglove's schema for `/tf` has its own).
    fn description(self) -> &'static str {
        match self {
            Topic::Attitude => {
                "The published attitude (key {prefix}/attitude, docs/interface.md): roll, pitch, \
                 yaw of the body (x forward, y starboard, z down) against local NED, ZYX."
            }
            Topic::GyroBias => "The learnt gyro biases (key {prefix}/gyro_bias).",
            Topic::Motion => {
                "Heave, positive up, and the sea's periods (key {prefix}/motion, docs/model.md §15)."
            }
            Topic::RawImu => {
                "One IMU frame as decoded from the IMU port's bytes, in the IMU's own axes."
            }
            Topic::RawHeading => "One compass heading as decoded from the compass port's bytes.",
            Topic::RawGnss => "One GNSS report (an NMEA sentence or a gpsd report) as decoded.",
            Topic::FilterStatus => {
                "The filter's counters, as `filter` in {prefix}/status (docs/interface.md), \
                 with imu_time_s and time_unix_s."
            }
            Topic::Transform => "",
        }
    }

    /// The fields the schema lists, with their types and units (none: an open object).
    fn table(self) -> &'static [Field] {
        match self {
            Topic::Attitude => ATTITUDE,
            Topic::GyroBias => GYRO_BIAS,
            Topic::Motion => MOTION,
            Topic::RawImu => RAW_IMU,
            Topic::RawHeading => RAW_HEADING,
            Topic::RawGnss => RAW_GNSS,
            Topic::FilterStatus | Topic::Transform => &[],
        }
    }
}

/// Foxglove's schema for `foxglove.FrameTransform`, unchanged.
const FRAME_TRANSFORM: &str = include_str!("foxglove/FrameTransform.json");

fn open_object(title: &str, desc: &str) -> String {
    json!({"title": title, "description": desc, "type": "object"}).to_string()
}

/// A field's JSON type.
#[derive(Clone, Copy)]
enum Ty {
    Number,
    /// A number, or null when not known.
    NumberOrNull,
    Integer,
    Bool,
    Text,
    TextOrNull,
    /// Three numbers (x, y, z or roll, pitch, yaw axes).
    Numbers3,
    Bools3,
    /// Any number of numbers.
    Numbers,
}

impl Ty {
    fn schema(self, desc: &str) -> Value {
        let three = |item: &str| json!({"type": "array", "items": {"type": item}, "minItems": 3, "maxItems": 3, "description": desc});
        match self {
            Ty::Number => json!({"type": "number", "description": desc}),
            Ty::NumberOrNull => json!({"type": ["number", "null"], "description": desc}),
            Ty::Integer => json!({"type": "integer", "description": desc}),
            Ty::Bool => json!({"type": "boolean", "description": desc}),
            Ty::Text => json!({"type": "string", "description": desc}),
            Ty::TextOrNull => json!({"type": ["string", "null"], "description": desc}),
            Ty::Numbers3 => three("number"),
            Ty::Bools3 => three("boolean"),
            Ty::Numbers => {
                json!({"type": "array", "items": {"type": "number"}, "description": desc})
            }
        }
    }
}

struct Field {
    name: &'static str,
    ty: Ty,
    desc: &'static str,
}

const fn f(name: &'static str, ty: Ty, desc: &'static str) -> Field {
    Field { name, ty, desc }
}

const IMU_TIME: Field = f(
    "imu_time_s",
    Ty::Number,
    "IMU time of the frame, s (counted from the IMU's sample counter)",
);
const UNIX_TIME: Field = f(
    "time_unix_s",
    Ty::Number,
    "Host UTC when the frame's bytes were read, s since 1970 (a capture without a clock: the \
     capture's own seconds)",
);
const ZID: Field = f(
    "zid",
    Ty::Text,
    "The publishing daemon's zenoh id (absent offline)",
);
const ARRIVAL: Field = f(
    "arrival_s",
    Ty::Number,
    "When the bytes arrived, host monotonic s (the capture's timeline t_s)",
);

const ATTITUDE: &[Field] = &[
    IMU_TIME,
    UNIX_TIME,
    f("roll_deg", Ty::Number, "Roll, deg, starboard down positive"),
    f("pitch_deg", Ty::Number, "Pitch, deg, bow up positive"),
    f("yaw_deg", Ty::Number, "Yaw (true heading), deg in [0, 360)"),
    f(
        "rate_dps",
        Ty::Numbers3,
        "Body rates p, q, r, deg/s, bias removed",
    ),
    f(
        "std_deg",
        Ty::Numbers3,
        "1σ of roll, pitch, yaw, deg: what the filter vouches for",
    ),
    f(
        "status",
        Ty::Text,
        "initializing, converging, converged or degraded",
    ),
    ZID,
];

const GYRO_BIAS: &[Field] = &[
    IMU_TIME,
    UNIX_TIME,
    f(
        "bias_dps",
        Ty::Numbers3,
        "Gyro bias, roll, pitch, yaw axes, deg/s",
    ),
    f("std_dps", Ty::Numbers3, "1σ of the biases, deg/s"),
    f("converged", Ty::Bool, "The biases met the convergence test"),
    ZID,
];

const MOTION: &[Field] = &[
    IMU_TIME,
    UNIX_TIME,
    f(
        "heave_m",
        Ty::Number,
        "Heave of the reference point, m, positive up",
    ),
    f(
        "heave_velocity_mps",
        Ty::Number,
        "Heave rate, m/s, positive up",
    ),
    f(
        "heave_period_s",
        Ty::NumberOrNull,
        "Zero up-crossing period of heave, s",
    ),
    f("roll_period_s", Ty::NumberOrNull, "Mean roll period, s"),
    f("pitch_period_s", Ty::NumberOrNull, "Mean pitch period, s"),
    f(
        "significant_heave_m",
        Ty::Number,
        "4 × the heave's standard deviation over the window, m",
    ),
    f("heel_deg", Ty::Number, "Mean roll over the window, deg"),
    f(
        "roll_amplitude_port_deg",
        Ty::NumberOrNull,
        "Mean greatest roll of a cycle to port, deg",
    ),
    f(
        "roll_amplitude_starboard_deg",
        Ty::NumberOrNull,
        "Mean greatest roll of a cycle to starboard, deg",
    ),
    f(
        "points_heave_m",
        Ty::Numbers,
        "Heave of each configured output point, m, positive up",
    ),
    f(
        "delayed_heave_m",
        Ty::NumberOrNull,
        "Smoothed heave of the frame delay_s before this one, m, positive up",
    ),
    f("delay_s", Ty::Number, "The delayed heave's delay, s"),
    f(
        "status",
        Ty::Text,
        "Heave status: valid, settling or invalid",
    ),
    ZID,
];

const RAW_IMU: &[Field] = &[
    ARRIVAL,
    f(
        "counter",
        Ty::Integer,
        "The frame's sample counter, as sent",
    ),
    f(
        "gyro_dps",
        Ty::Numbers3,
        "Gyro x, y, z in the IMU's axes, deg/s (as sent, scaled by the configured gyro units); \
         null when not finite",
    ),
    f(
        "accel_g",
        Ty::Numbers3,
        "Specific force x, y, z in the IMU's axes, g; null when not finite",
    ),
    f(
        "gyro_valid",
        Ty::Bools3,
        "Whether the unit says each gyro axis is valid",
    ),
    f(
        "accel_valid",
        Ty::Bools3,
        "Whether the unit says each accelerometer axis is valid",
    ),
    f("temperature_c", Ty::NumberOrNull, "Unit temperature, °C"),
];

const RAW_HEADING: &[Field] = &[
    ARRIVAL,
    f(
        "true_heading_deg",
        Ty::Number,
        "True heading, deg in [0, 360), after the configured deviation and declination",
    ),
    f("sentence", Ty::Text, "HDT, HDM, HDG, THS or PASHR"),
];

const RAW_GNSS: &[Field] = &[
    ARRIVAL,
    f(
        "sentence",
        Ty::Text,
        "RMC, VTG, GGA, ZDA (NMEA) or TPV, SKY (gpsd)",
    ),
    f("mode", Ty::TextOrNull, "Fix: none, 2d or 3d"),
    f(
        "fix_time_unix_s",
        Ty::NumberOrNull,
        "UTC of the fix, s since 1970",
    ),
    f("speed_mps", Ty::NumberOrNull, "Speed over ground, m/s"),
    f(
        "track_deg",
        Ty::NumberOrNull,
        "Course over ground, true, deg",
    ),
    f(
        "climb_mps",
        Ty::NumberOrNull,
        "Vertical speed, m/s, up positive",
    ),
    f(
        "speed_err_mps",
        Ty::NumberOrNull,
        "Speed error estimate (95 %), m/s",
    ),
    f(
        "satellites_used",
        Ty::NumberOrNull,
        "Satellites used in the fix",
    ),
    f("hdop", Ty::NumberOrNull, "Horizontal dilution of precision"),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_with_its_title_and_topic_names_are_distinct() {
        let mut names = std::collections::BTreeSet::new();
        for t in Topic::ALL {
            let v: Value = serde_json::from_str(&t.schema()).unwrap();
            assert_eq!(v["title"], t.schema_name(), "{t:?}");
            assert_eq!(v["type"], "object");
            assert!(names.insert(t.name()), "{t:?}");
            let props: Vec<String> = v["properties"]
                .as_object()
                .map(|o| o.keys().cloned().collect())
                .unwrap_or_default();
            if t != Topic::Transform {
                let mut want: Vec<String> = t.fields().iter().map(|s| s.to_string()).collect();
                want.sort();
                assert_eq!(props, want, "{t:?}");
            }
        }
    }

    #[test]
    fn the_frame_transform_schema_is_foxgloves() {
        let v: Value = serde_json::from_str(FRAME_TRANSFORM).unwrap();
        for k in [
            "timestamp",
            "parent_frame_id",
            "child_frame_id",
            "translation",
            "rotation",
        ] {
            assert!(v["properties"].get(k).is_some(), "{k}");
        }
    }
}
