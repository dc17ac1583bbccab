//! The zenoh side: one session, publishers declared once for every output format and topic,
//! the liveliness tokens (`{prefix}/alive`, and `{prefix}/alive/<zid>` naming the session),
//! and a queryable on the prefix whose queries the answering thread (`outbox`) answers with
//! the latest values. Key names and formats come from `crate::contract`.

use std::sync::{Arc, Mutex};

use zenoh::Session;
use zenoh::Wait;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Queryable;

use crate::contract::encode::{Delivery, Put};
use crate::contract::{EncodeError, Encoder, Keys, Message, Topic};
use crate::daemon::bus::latest::Latest;
use crate::daemon::config::{Config, ZenohConfigError, zenoh_config};

/// Failures setting up zenoh; each says which step, and a configuration error the dotted key
/// of the daemon's file.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    #[error(transparent)]
    Config(#[from] ZenohConfigError),
    #[error("config: key `publish.key_prefix`: zenoh refuses the key {key:?}: {reason}")]
    Key { key: String, reason: String },
    /// zenoh refused a step of opening the session or declaring on it (the reason is the
    /// source).
    #[error("zenoh: {step}")]
    Session {
        step: Step,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The steps of opening the zenoh side, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    OpenSession,
    /// A format's publisher of a topic.
    DeclarePublisher(&'static str, Topic),
    DeclareToken,
    DeclareIdToken,
    DeclareQueryable,
    /// A format's own liveliness token.
    DeclareFormatToken(&'static str),
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::OpenSession => f.write_str("open session"),
            Self::DeclarePublisher(format, t) => {
                write!(f, "declare {} publisher ({format})", t.name())
            }
            Self::DeclareToken => f.write_str("declare liveliness token"),
            Self::DeclareIdToken => f.write_str("declare liveliness token with the id"),
            Self::DeclareQueryable => f.write_str("declare queryable"),
            Self::DeclareFormatToken(format) => {
                write!(f, "declare liveliness token ({format})")
            }
        }
    }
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

fn session_err(step: Step) -> impl FnOnce(zenoh::Error) -> ZenohError {
    move |source| ZenohError::Session { step, source }
}

/// zenoh's runtime sizes, unless `ZENOH_RUNTIME` is set: two transmit threads instead of one.
/// A message that waits on a stalled link (a reply to a `get`, whose congestion control is the
/// querier's) holds that link's transmit lock; when zenoh closes the link, its transmit task
/// blocks on that lock, and with one transmit thread every other link stops with it.
pub const ZENOH_RUNTIME_DEFAULT: &str = "(tx: (worker_threads: 2))";

/// Sets [`ZENOH_RUNTIME_DEFAULT`] unless the environment already says otherwise.
///
/// # Safety
/// Changes the process environment: call it before any other thread starts.
pub unsafe fn default_zenoh_runtime() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        // SAFETY: the caller guarantees no other thread runs yet.
        unsafe { std::env::set_var("ZENOH_RUNTIME", ZENOH_RUNTIME_DEFAULT) };
    }
}

/// Where zenoh puts each key: the daemon's own attitude first and without batching (the
/// latency-critical output), telemetry and status behind it; other stacks' keys at zenoh's
/// default priority, batched. Every publisher drops rather than blocks. Status (about 2.4 kB)
/// is last: on a slow shore link the compact telemetry (about 200 bytes, the summary meant for
/// it) goes out before it, not 0.6 s behind it at 32 kbit/s.
fn qos(topic: Topic, delivery: Delivery) -> (Priority, bool) {
    if delivery == Delivery::Bulk {
        return (Priority::Data, false);
    }
    match topic {
        Topic::Attitude => (Priority::InteractiveHigh, true),
        Topic::GyroBias => (Priority::DataHigh, false),
        Topic::Status => (Priority::DataLow, false),
        Topic::Telemetry => (Priority::Data, false),
        // Stamped with its IMU time, so a sonar aligns it; it never delays the attitude.
        Topic::Motion => (Priority::DataHigh, false),
    }
}

/// A put that did not go out (counted, logged rate-limited, never fatal).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PutError {
    #[error(transparent)]
    Encode(#[from] EncodeError),
    #[error("zenoh put {key}: {reason}")]
    Zenoh { key: String, reason: String },
}

/// One key a format puts on: its publisher, its payloads' encoding, and whether the latest
/// payload is kept for the queryable (only keys under the prefix, which it answers for).
struct Slot {
    publisher: Publisher<'static>,
    encoding: Encoding,
    remembered: bool,
}

/// One output format and its publishers, one per key it puts on (indexed by slot).
struct Output {
    encoder: Box<dyn Encoder>,
    slots: Vec<Slot>,
}

/// The publishers of every output format, used from the publishing thread (`outbox`).
pub struct Publishers {
    outputs: Vec<Output>,
    /// The session's zenoh id, put into every message (`zid`).
    zid: String,
    /// The payloads of one message, kept across messages.
    puts: Vec<Put>,
}

impl Publishers {
    /// Names the session in `msg`, encodes it in every format, remembers each payload for late
    /// joiners and publishes it. Every format is tried; the first failure is returned, for the
    /// caller to count. A failure never stops anything.
    pub fn put(&mut self, mut msg: Message, latest: &Mutex<Latest>) -> Result<(), PutError> {
        msg.set_zid(Some(self.zid.clone()));
        let mut first_error = None;
        for out in &mut self.outputs {
            self.puts.clear();
            if let Err(e) = out.encoder.encode(&msg, &mut self.puts) {
                first_error.get_or_insert(PutError::from(e));
            }
            for put in self.puts.drain(..) {
                let Some(slot) = out.slots.get(put.slot) else {
                    continue;
                };
                let (p, encoding) = (&slot.publisher, &slot.encoding);
                let bytes = ZBytes::from(put.payload);
                if slot.remembered {
                    match latest.lock() {
                        Ok(mut l) => l.set(p.key_expr(), bytes.clone(), encoding),
                        Err(poisoned) => {
                            poisoned
                                .into_inner()
                                .set(p.key_expr(), bytes.clone(), encoding)
                        }
                    }
                }
                let mut builder = p.put(bytes);
                if let Some(a) = put.attachment {
                    builder = builder.attachment(a);
                }
                if let Err(e) = builder.wait() {
                    first_error.get_or_insert(PutError::Zenoh {
                        key: p.key_expr().as_str().to_string(),
                        reason: e.to_string(),
                    });
                }
            }
        }
        first_error.map_or(Ok(()), Err)
    }
}

/// The open session and everything declared on it.
pub struct ZenohSide {
    pub session: Session,
    pub publishers: Publishers,
    /// The session's zenoh id, put into every message (`zid`).
    pub zid: String,
    /// The latest payload of each key, written by the publishing thread, read by the
    /// answering thread.
    pub latest: Arc<Mutex<Latest>>,
    pub token: LivelinessToken,
    /// `{prefix}/alive/<zid>`: says which session holds the token (a token carries no id).
    pub id_token: LivelinessToken,
    pub queryable: Queryable<()>,
    /// The output formats' own tokens (ROS 2's node and publisher).
    pub format_tokens: Vec<LivelinessToken>,
    pub keys: Keys,
    /// The remote `connect` endpoints without the telemetry link's settings (warned of).
    pub connects_without_link_settings: Vec<String>,
}

/// The output formats `publish.formats` names (checked when the configuration was loaded, so
/// a name no format has cannot reach here; it would be skipped), then the zenoh profiles of
/// `[outputs]` that are on.
fn formats(cfg: &Config) -> Vec<Box<dyn Encoder>> {
    let mut f: Vec<Box<dyn Encoder>> = cfg
        .publish
        .formats
        .iter()
        .filter_map(|name| crate::contract::formats::by_name(name))
        .collect();
    if cfg.outputs.keelson.enabled {
        f.push(Box::new(crate::outputs::keelson::Keelson::new(
            &cfg.outputs.keelson,
            &cfg.vehicle,
        )));
    }
    if cfg.outputs.ros2.enabled {
        f.push(Box::new(crate::outputs::ros2::Ros2Imu::new(
            &cfg.outputs.ros2,
        )));
    }
    f
}

/// Opens the session and declares publishers, token and queryable.
/// Opens the session and declares everything on it; each query on the prefix goes to
/// `on_query`, which must only queue it (it runs on zenoh's receive threads).
pub async fn open(
    cfg: &Config,
    on_query: impl Fn(zenoh::query::Query) + Send + Sync + 'static,
) -> Result<ZenohSide, ZenohError> {
    let zc = zenoh_config(&cfg.zenoh)?;
    let unshaped = crate::daemon::bus::zenoh_links::without_link_settings(&zc);
    for u in &unshaped {
        tracing::warn!(
            "zenoh.connect {}: off this host without the telemetry link's settings ({}): over a \
             slow link its samples queue for tens of seconds and stay late after an outage; \
             config/zenoh/vehicle-link.json5 has them (docs/telemetry-link.md)",
            u.endpoint,
            u.missing.join(", ")
        );
    }
    let keys = Keys::new(&cfg.key_prefix());
    // Every key checked before the session opens: a refused key is a configuration error.
    let mut planned = Vec::new();
    for encoder in formats(cfg) {
        let mut declared = Vec::new();
        for k in encoder.keys(&keys) {
            declared.push((key_expr(&k.key)?, k));
        }
        planned.push((encoder, declared));
    }
    let alive_key = key_expr(&keys.alive())?;
    let all_key = key_expr(&keys.all())?;
    let session = zenoh::open(zc)
        .await
        .map_err(session_err(Step::OpenSession))?;
    let mut outputs = Vec::new();
    for (encoder, declared) in planned {
        let mut slots = Vec::new();
        for (key, k) in declared {
            let remembered = all_key.includes(&key);
            let encoding = Encoding::from(k.media_type);
            let (priority, express) = qos(k.topic, k.delivery);
            let p = session
                .declare_publisher(key)
                .encoding(encoding.clone())
                .priority(priority)
                .congestion_control(CongestionControl::Drop)
                .express(express)
                .await
                .map_err(session_err(Step::DeclarePublisher(encoder.name(), k.topic)))?;
            slots.push(Slot {
                publisher: p,
                encoding,
                remembered,
            });
        }
        outputs.push(Output { encoder, slots });
    }
    let token = session
        .liveliness()
        .declare_token(alive_key)
        .await
        .map_err(session_err(Step::DeclareToken))?;
    let zid = session.zid().to_string();
    let id_token = session
        .liveliness()
        .declare_token(key_expr(&keys.alive_id(&zid))?)
        .await
        .map_err(session_err(Step::DeclareIdToken))?;
    // The callback only queues the query: answering (which may block on the querier's link)
    // happens on the answering thread.
    let queryable = session
        .declare_queryable(all_key)
        .callback(on_query)
        .await
        .map_err(session_err(Step::DeclareQueryable))?;
    let mut format_tokens = Vec::new();
    for out in &mut outputs {
        for t in out.encoder.tokens(&zid) {
            let token = session
                .liveliness()
                .declare_token(key_expr(&t)?)
                .await
                .map_err(session_err(Step::DeclareFormatToken(out.encoder.name())))?;
            format_tokens.push(token);
        }
    }
    Ok(ZenohSide {
        session,
        publishers: Publishers {
            outputs,
            zid: zid.clone(),
            puts: Vec::new(),
        },
        zid,
        latest: Arc::default(),
        token,
        id_token,
        queryable,
        format_tokens,
        keys,
        connects_without_link_settings: unshaped.into_iter().map(|u| u.endpoint).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compact_telemetry_goes_before_the_bulky_status() {
        let rank = |t| qos(t, Delivery::Topic).0 as u8;
        assert!(rank(Topic::Attitude) < rank(Topic::GyroBias));
        assert!(rank(Topic::GyroBias) < rank(Topic::Telemetry));
        assert!(rank(Topic::Telemetry) < rank(Topic::Status));
    }

    #[test]
    fn only_the_daemons_own_attitude_skips_batching() {
        assert_eq!(
            qos(Topic::Attitude, Delivery::Topic),
            (Priority::InteractiveHigh, true)
        );
        // Keelson's eleven subjects a tick, or a ROS 2 message, each express would take a
        // batch of their own from the attitude's queue of two and be dropped behind a stall.
        for topic in Topic::ALL {
            assert_eq!(
                qos(topic, Delivery::Bulk),
                (Priority::Data, false),
                "{topic:?}"
            );
        }
    }
}
