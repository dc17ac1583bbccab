//! The zenoh side (SPEC §4): one session, publishers declared once, the liveliness tokens
//! (`{prefix}/alive`, and `{prefix}/alive/<zid>` naming the session), and a queryable on the
//! prefix that answers late joiners with the latest values.

use std::sync::{Arc, Mutex};

use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Queryable;
use zenoh::{Config as ZConfig, Session};

use super::config::{Config, ZenohSection};

/// Failures setting up zenoh; each says which step, and a configuration error the dotted key
/// of the daemon's file.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    #[error("config: key `{key}`: {reason}")]
    Config { key: &'static str, reason: String },
    #[error("config: key `publish.key_prefix`: zenoh refuses the key {key:?}: {reason}")]
    Key { key: String, reason: String },
    #[error("zenoh: {step}: {reason}")]
    Session { step: String, reason: String },
}

impl ZenohError {
    /// A configuration the daemon cannot use as it is (exit code 2): restarting cannot help.
    /// A session that does not open (an address in use, no network yet) may open later.
    pub fn is_config(&self) -> bool {
        matches!(self, Self::Config { .. } | Self::Key { .. })
    }
}

/// A key as zenoh takes it, or the configuration error naming it.
fn key_expr(key: &str) -> Result<KeyExpr<'static>, ZenohError> {
    KeyExpr::try_from(key.to_string()).map_err(|e| ZenohError::Key {
        key: key.to_string(),
        reason: e.to_string(),
    })
}

fn session_err(step: &str) -> impl FnOnce(zenoh::Error) -> ZenohError + '_ {
    move |e| ZenohError::Session {
        step: step.to_string(),
        reason: e.to_string(),
    }
}

/// Builds the zenoh configuration from `[zenoh]` (a JSON5 file first, the keys on top).
pub fn zenoh_config(z: &ZenohSection) -> Result<ZConfig, ZenohError> {
    let mut c = match &z.config_file {
        Some(p) => ZConfig::from_file(p).map_err(|e| ZenohError::Config {
            key: "zenoh.config_file",
            reason: format!("{}: {}", p.display(), first_line(&e.to_string())),
        })?,
        None => ZConfig::default(),
    };
    let mut set = |ours: &'static str, theirs: &str, json: String| {
        c.insert_json5(theirs, &json)
            .map_err(|e| ZenohError::Config {
                key: ours,
                reason: format!(
                    "zenoh refuses {theirs} = {json}: {}",
                    first_line(&e.to_string())
                ),
            })
    };
    let quote = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    if z.config_file.is_none() || z.mode != Default::default() {
        set("zenoh.mode", "mode", format!("\"{}\"", z.mode.as_str()))?;
    }
    if !z.listen.is_empty() {
        set("zenoh.listen", "listen/endpoints", quote(&z.listen))?;
    }
    if !z.connect.is_empty() {
        set("zenoh.connect", "connect/endpoints", quote(&z.connect))?;
    }
    if let Some(m) = z.multicast_scouting {
        set(
            "zenoh.multicast_scouting",
            "scouting/multicast/enabled",
            m.to_string(),
        )?;
    }
    Ok(c)
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or(s).trim()
}

/// The latest payload of each key, for the queryable.
#[derive(Default)]
pub struct Latest {
    pub values: Vec<(String, Vec<u8>)>,
}

impl Latest {
    pub fn set(&mut self, key: &str, payload: &[u8]) {
        match self.values.iter_mut().find(|(k, _)| k == key) {
            Some((_, v)) => {
                v.clear();
                v.extend_from_slice(payload);
            }
            None => self.values.push((key.to_string(), payload.to_vec())),
        }
    }
}

/// Keys under the prefix.
pub struct Keys {
    pub attitude: String,
    pub gyro_bias: String,
    pub status: String,
    pub telemetry: String,
    pub alive: String,
}

impl Keys {
    pub fn new(prefix: &str) -> Self {
        Self {
            attitude: format!("{prefix}/attitude"),
            gyro_bias: format!("{prefix}/gyro_bias"),
            status: format!("{prefix}/status"),
            telemetry: format!("{prefix}/telemetry"),
            alive: format!("{prefix}/alive"),
        }
    }
}

/// The four publishers, used from the filter thread.
pub struct Publishers {
    pub attitude: Publisher<'static>,
    pub gyro_bias: Publisher<'static>,
    pub status: Publisher<'static>,
    pub telemetry: Publisher<'static>,
    pub latest: Arc<Mutex<Latest>>,
    /// The session's zenoh id, put into every message (`zid`).
    pub zid: String,
}

impl Publishers {
    /// The `zid` field of a message.
    pub fn zid(&self) -> Option<String> {
        Some(self.zid.clone())
    }

    /// Publishes and remembers the payload for late joiners. A failed put is returned for the
    /// caller to count; it never stops the filter.
    pub fn put(&self, which: Which, payload: Vec<u8>) -> Result<(), String> {
        let p = match which {
            Which::Attitude => &self.attitude,
            Which::GyroBias => &self.gyro_bias,
            Which::Status => &self.status,
            Which::Telemetry => &self.telemetry,
        };
        if let Ok(mut l) = self.latest.lock() {
            l.set(p.key_expr().as_str(), &payload);
        }
        p.put(payload).wait().map_err(|e| e.to_string())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Which {
    Attitude,
    GyroBias,
    Status,
    Telemetry,
}

/// The open session and everything declared on it.
pub struct ZenohSide {
    pub session: Session,
    pub publishers: Publishers,
    pub token: LivelinessToken,
    /// `{prefix}/alive/<zid>`: says which session holds the token (a token carries no id).
    pub id_token: LivelinessToken,
    pub queryable: Queryable<()>,
    pub keys: Keys,
}

/// Opens the session and declares publishers, token and queryable.
pub async fn open(cfg: &Config) -> Result<ZenohSide, ZenohError> {
    let zc = zenoh_config(&cfg.zenoh)?;
    let prefix = cfg.key_prefix();
    let keys = Keys::new(&prefix);
    // Every key checked before the session opens: a refused key is a configuration error.
    let [
        attitude_key,
        gyro_bias_key,
        status_key,
        telemetry_key,
        alive_key,
        all_key,
    ] = [
        &keys.attitude,
        &keys.gyro_bias,
        &keys.status,
        &keys.telemetry,
        &keys.alive,
        &format!("{prefix}/**"),
    ]
    .map(|k| key_expr(k));
    let (attitude_key, gyro_bias_key, status_key, telemetry_key, alive_key, all_key) = (
        attitude_key?,
        gyro_bias_key?,
        status_key?,
        telemetry_key?,
        alive_key?,
        all_key?,
    );
    let session = zenoh::open(zc).await.map_err(session_err("open session"))?;
    let json = Encoding::APPLICATION_JSON;
    let attitude = session
        .declare_publisher(attitude_key)
        .encoding(json.clone())
        .priority(Priority::InteractiveHigh)
        .congestion_control(CongestionControl::Drop)
        .express(true)
        .await
        .map_err(session_err("declare attitude publisher"))?;
    let gyro_bias = session
        .declare_publisher(gyro_bias_key)
        .encoding(json.clone())
        .priority(Priority::DataHigh)
        .congestion_control(CongestionControl::Drop)
        .await
        .map_err(session_err("declare gyro_bias publisher"))?;
    let status = session
        .declare_publisher(status_key)
        .encoding(json.clone())
        .priority(Priority::Data)
        .congestion_control(CongestionControl::Drop)
        .await
        .map_err(session_err("declare status publisher"))?;
    let telemetry = session
        .declare_publisher(telemetry_key)
        .encoding(json.clone())
        .priority(Priority::DataLow)
        .congestion_control(CongestionControl::Drop)
        .await
        .map_err(session_err("declare telemetry publisher"))?;
    let token = session
        .liveliness()
        .declare_token(alive_key)
        .await
        .map_err(session_err("declare liveliness token"))?;
    let zid = session.zid().to_string();
    let id_token = session
        .liveliness()
        .declare_token(key_expr(&format!("{}/{zid}", keys.alive))?)
        .await
        .map_err(session_err("declare liveliness token with the id"))?;
    let latest = Arc::new(Mutex::new(Latest::default()));
    let answers = latest.clone();
    let queryable = session
        .declare_queryable(all_key)
        .callback(move |query| {
            let Ok(latest) = answers.lock() else {
                return;
            };
            for (key, payload) in &latest.values {
                let Ok(k) = KeyExpr::try_from(key.as_str()) else {
                    continue;
                };
                if query.key_expr().intersects(&k) {
                    let _ = query
                        .reply(k, payload.clone())
                        .encoding(Encoding::APPLICATION_JSON)
                        .wait();
                }
            }
        })
        .await
        .map_err(session_err("declare queryable"))?;
    Ok(ZenohSide {
        session,
        publishers: Publishers {
            attitude,
            gyro_bias,
            status,
            telemetry,
            latest,
            zid,
        },
        token,
        id_token,
        queryable,
        keys,
    })
}
