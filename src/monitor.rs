//! The live view of `attituded monitor`: what the monitor has received from a daemon
//! (`MonitorState`, fed one zenoh payload at a time by `apply`) and the screen drawn from it
//! (`render`, a pure function of the state and the time, at most 80 columns × 24 lines).
//! It also judges who publishes: the `zid` each payload names against the id in the daemon's
//! liveliness token `{prefix}/alive/<zid>`; a payload naming another id is counted, never shown,
//! and two ids on the prefix are said loudly. No I/O here: the zenoh session, the terminal and the keys are in the binary's
//! `commands/monitor.rs`.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

pub use crate::contract::Topic;
use crate::contract::keys::Token;
use crate::contract::messages::{
    AttitudeMsg, GyroBiasMsg, MotionMsg, PortState, SensorStatus, StatusMsg, TelemetryMsg,
};
use crate::contract::{Message, json};

/// Attitude is published on every filter output, up to 100 Hz (docs/interface.md §1.2): a second without
/// one means the filter or the link has stopped.
pub const ATTITUDE_STALE_AFTER: Duration = Duration::from_secs(1);
/// gyro_bias, status and telemetry come at 1 Hz by default (docs/interface.md §1.2): three periods missed.
pub const SLOW_STALE_AFTER: Duration = Duration::from_secs(3);
/// Widest line `render` draws: one less than the classic 80-column terminal, so that no line
/// ends in the last column (where autowrap or erase-to-end would eat the last character).
pub const SCREEN_COLS: usize = 79;
/// Over how long the message rates are measured.
const RATE_WINDOW: Duration = Duration::from_secs(2);

/// How long without a message of `topic` before its values are marked stale.
pub fn stale_after(topic: Topic) -> Duration {
    match topic {
        // Heave comes at the attitude rate.
        Topic::Attitude | Topic::Motion => ATTITUDE_STALE_AFTER,
        _ => SLOW_STALE_AFTER,
    }
}

/// How a payload reached the monitor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// Published while we were subscribed.
    Live,
    /// The daemon's queryable answering the start-up `get` (its latest value).
    Query,
}

/// A message with when it arrived.
#[derive(Clone, Debug)]
pub struct Received<T> {
    pub msg: T,
    /// Host (monitor) time of reception.
    pub at: Instant,
    /// Monitor's UNIX time at reception minus the daemon's stamp, s (clock offset included
    /// when the daemon is on another host).
    pub lag_s: Option<f64>,
    pub source: Source,
}

impl<T> Received<T> {
    fn new(msg: T, (at, lag_s, source): (Instant, Option<f64>, Source)) -> Self {
        Self {
            msg,
            at,
            lag_s,
            source,
        }
    }
}

/// Counts of one key.
#[derive(Clone, Debug, Default)]
pub struct KeyStats {
    /// Live messages received.
    pub count: u64,
    /// Live messages per host second over the last window (None until one has passed).
    pub rate_hz: Option<f64>,
    /// Reception time of the last message, live or queried.
    pub last_at: Option<Instant>,
    /// How old the last message already was when it came, s: 0 for a live one; for a reply to
    /// the query, the daemon's latest value, its lag (which may be minutes when the IMU died).
    pub last_age_at_reception_s: f64,
    pub last_source: Option<Source>,
    pub last_lag_s: Option<f64>,
    /// The usual time between live messages, s (None before two): what a key sent less often
    /// than on the boat (status once every 5 s over the shore link) is judged stale by.
    pub interval_s: Option<f64>,
    last_live_at: Option<Instant>,
    window_start: Option<Instant>,
    window_count: u64,
}

/// A key is stale once its last message is this many usual intervals old (and at least its
/// `stale_after`).
const STALE_INTERVALS: f64 = 2.5;

impl KeyStats {
    /// The last message's age at `now`, s: since it came, plus how old it was when it came.
    pub fn age_s(&self, now: Instant) -> Option<f64> {
        self.last_at.map(|at| {
            now.saturating_duration_since(at).as_secs_f64() + self.last_age_at_reception_s
        })
    }

    fn record(&mut self, source: Source, at: Instant, lag_s: Option<f64>) {
        self.last_at = Some(at);
        self.last_source = Some(source);
        self.last_lag_s = lag_s;
        if source == Source::Query {
            // The queryable answers with the latest value, however old: it is as old as its
            // stamp says (a clock behind the daemon's counts as no age).
            self.last_age_at_reception_s = lag_s.unwrap_or(0.0).clamp(0.0, 1e9);
            return;
        }
        self.last_age_at_reception_s = 0.0;
        self.count += 1;
        // A running mean of the intervals, each taken within 1/4-4 × the mean so far: an
        // outage's gap (or a burst's) moves it a step, not all the way.
        if let Some(prev) = self.last_live_at.replace(at) {
            let dt = at.saturating_duration_since(prev).as_secs_f64();
            self.interval_s = Some(match self.interval_s {
                None => dt,
                Some(i) => i + 0.2 * (dt.clamp(i / 4.0, 4.0 * i) - i),
            });
        }
        // The message that opens a window only marks its start.
        let Some(start) = self.window_start else {
            self.window_start = Some(at);
            return;
        };
        self.window_count += 1;
        let span = at.saturating_duration_since(start);
        if span >= RATE_WINDOW {
            self.rate_hz = Some(self.window_count as f64 / span.as_secs_f64());
            self.window_start = Some(at);
            self.window_count = 0;
        }
    }
}

/// A payload the monitor does not show; it is counted and shown, never fatal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ApplyError {
    /// It does not decode as the key's message.
    #[error("{key}: bad payload: {reason}")]
    Bad { key: String, reason: String },
    /// It names another publisher id (or none) than the daemon's liveliness token.
    #[error("{key}: from {from}, not the daemon's token id {daemon}: not shown")]
    Foreign {
        key: String,
        from: String,
        daemon: String,
    },
}

/// A publisher id heard in the payloads' `zid`.
#[derive(Clone, Debug, PartialEq)]
pub struct Publisher {
    /// None: payloads that name no id.
    pub zid: Option<String>,
    pub count: u64,
    pub last_key: String,
    pub last_at: Instant,
}

/// Everything the monitor knows about the daemon.
#[derive(Clone, Debug)]
pub struct MonitorState {
    /// Key prefix watched, e.g. umv/umv1/nav.
    pub prefix: String,
    /// How the session reaches the daemon, for the title line ("tcp/10.0.0.2:7447 (client)").
    pub via: String,
    pub attitude: Option<Received<AttitudeMsg>>,
    pub gyro_bias: Option<Received<GyroBiasMsg>>,
    pub status: Option<Received<StatusMsg>>,
    pub telemetry: Option<Received<TelemetryMsg>>,
    pub motion: Option<Received<MotionMsg>>,
    /// Indexed by `Topic as usize`.
    pub stats: [KeyStats; 5],
    /// The liveliness token `{prefix}/alive`: None until known.
    pub alive: Option<bool>,
    /// The ids in the tokens `{prefix}/alive/<zid>` present now (the daemon declares one naming
    /// its session), in the order they appeared.
    pub token_ids: Vec<String>,
    /// Ids whose token went (a daemon that stopped or restarted): no longer counted as heard.
    gone_ids: Vec<String>,
    /// Token keys the liveliness subscriber has spoken of (the start-up get yields to it).
    heard_tokens: Vec<String>,
    /// Every publisher id heard in payloads, in the order first heard.
    pub publishers: Vec<Publisher>,
    /// Payloads that decode but name another id than the daemon's token: never shown.
    pub foreign: u64,
    /// The key of the last one and the id it named (None: no id).
    pub last_foreign: Option<(String, Option<String>)>,
    pub bad_payloads: u64,
    pub last_bad_key: Option<String>,
    pub last_error: Option<String>,
}

/// How long after its last payload a publisher id still counts as heard on the prefix (unless
/// its token is seen to go): long enough to see a forger between two 1 Hz statuses, short
/// enough that a restarted daemon's old id leaves.
pub const PUBLISHER_WINDOW: Duration = Duration::from_secs(10);
/// At most this many publisher ids, gone ids and token keys are remembered (the least recent
/// go first): a forger sending a new id each time must not grow the monitor without bound.
pub const MAX_IDS: usize = 32;

/// Keeps the last `MAX_IDS` of a list kept in the order things were last seen.
fn cap<T>(v: &mut Vec<T>) {
    if v.len() > MAX_IDS {
        v.drain(..v.len() - MAX_IDS);
    }
}

impl MonitorState {
    pub fn new(prefix: &str, via: &str) -> Self {
        Self {
            prefix: prefix.to_string(),
            via: via.to_string(),
            attitude: None,
            gyro_bias: None,
            status: None,
            telemetry: None,
            motion: None,
            stats: Default::default(),
            alive: None,
            token_ids: Vec::new(),
            gone_ids: Vec::new(),
            heard_tokens: Vec::new(),
            publishers: Vec::new(),
            foreign: 0,
            last_foreign: None,
            bad_payloads: 0,
            last_bad_key: None,
            last_error: None,
        }
    }

    /// Takes in one payload of `key`. Keys that are not the daemon's five are ignored
    /// (Ok(None)); added fields are ignored. A payload that does not decode, or that names
    /// another publisher id than the daemon's liveliness token, is counted, remembered, not
    /// shown, and returned as the error.
    pub fn apply(
        &mut self,
        key: &str,
        payload: &[u8],
        source: Source,
        at: Instant,
        now_unix_s: f64,
    ) -> Result<Option<Topic>, ApplyError> {
        let Some(topic) = Topic::from_key(&self.prefix, key) else {
            return Ok(None);
        };
        let msg = match json::decode(topic, payload) {
            Ok(m) => m,
            Err(e) => {
                let reason = e.to_string();
                let e = ApplyError::Bad {
                    key: key.to_string(),
                    reason,
                };
                self.bad_payloads += 1;
                self.last_bad_key = Some(key.to_string());
                self.last_error = Some(e.to_string());
                return Err(e);
            }
        };
        let zid = msg.zid().map(str::to_string);
        self.heard(&zid, key, at);
        if let Some(daemon) = self.daemon_id() {
            if zid.as_deref() != Some(daemon) {
                let e = ApplyError::Foreign {
                    key: key.to_string(),
                    from: zid.clone().unwrap_or_else(|| "no id".into()),
                    daemon: daemon.to_string(),
                };
                self.foreign += 1;
                self.last_foreign = Some((key.to_string(), zid));
                return Err(e);
            }
        }
        // A reply from the publisher already shown replaces what is shown only if it is newer
        // by its own stamp: a reply to the start-up query is older than what came live since,
        // but after the link was down, the query made when the daemon's token returns brings
        // values newer than the last that came before the outage.
        let stamp = msg.time_unix_s();
        let newer = |shown_stamp: f64| stamp > shown_stamp;
        if source == Source::Query
            && self
                .shown(topic)
                .is_some_and(|(z, shown_stamp)| z == zid.as_deref() && !newer(shown_stamp))
        {
            return Ok(Some(topic));
        }
        let lag_s = (stamp.is_finite() && stamp > 0.0).then_some(now_unix_s - stamp);
        let r = (at, lag_s, source);
        match msg {
            Message::Attitude(m) => self.attitude = Some(Received::new(m, r)),
            Message::GyroBias(m) => self.gyro_bias = Some(Received::new(m, r)),
            Message::Status(m) => self.status = Some(Received::new(*m, r)),
            Message::Telemetry(m) => self.telemetry = Some(Received::new(m, r)),
            Message::Motion(m) => self.motion = Some(Received::new(*m, r)),
        }
        self.stats[topic.index()].record(source, at, lag_s);
        Ok(Some(topic))
    }

    fn heard(&mut self, zid: &Option<String>, key: &str, at: Instant) {
        match self.publishers.iter_mut().find(|p| p.zid == *zid) {
            Some(p) => {
                p.count += 1;
                p.last_key.clear();
                p.last_key.push_str(key);
                p.last_at = p.last_at.max(at);
            }
            None => {
                if self.publishers.len() >= MAX_IDS {
                    // The least recently heard goes.
                    if let Some(i) =
                        (0..self.publishers.len()).min_by_key(|&i| self.publishers[i].last_at)
                    {
                        self.publishers.remove(i);
                    }
                }
                self.publishers.push(Publisher {
                    zid: zid.clone(),
                    count: 1,
                    last_key: key.to_string(),
                    last_at: at,
                });
            }
        }
    }

    /// The id of the message shown for `topic`: None when none is shown.
    fn shown_zid(&self, topic: Topic) -> Option<Option<&str>> {
        self.shown(topic).map(|(zid, _)| zid)
    }

    /// The id and host time stamp of the message shown for `topic`.
    fn shown(&self, topic: Topic) -> Option<(Option<&str>, f64)> {
        match topic {
            Topic::Attitude => self
                .attitude
                .as_ref()
                .map(|r| (r.msg.zid.as_deref(), r.msg.time_unix_s)),
            Topic::GyroBias => self
                .gyro_bias
                .as_ref()
                .map(|r| (r.msg.zid.as_deref(), r.msg.time_unix_s)),
            Topic::Status => self
                .status
                .as_ref()
                .map(|r| (r.msg.zid.as_deref(), r.msg.time_unix_s)),
            Topic::Telemetry => self
                .telemetry
                .as_ref()
                .map(|r| (r.msg.zid.as_deref(), r.msg.utc)),
            Topic::Motion => self
                .motion
                .as_ref()
                .map(|r| (r.msg.zid.as_deref(), r.msg.time_unix_s)),
        }
    }

    /// A liveliness token under `{prefix}/alive` appeared (`present`) or went, as the
    /// liveliness subscriber tells it.
    pub fn token(&mut self, key: &str, present: bool) {
        if !self.heard_tokens.iter().any(|k| k == key) {
            self.heard_tokens.push(key.to_string());
            cap(&mut self.heard_tokens);
        }
        self.set_token(key, present);
    }

    /// The tokens the start-up liveliness query found; for each key the subscriber has not
    /// spoken of yet.
    pub fn tokens_at_start(&mut self, keys: &[String]) {
        let alive = keys
            .iter()
            .any(|k| Token::from_key(&self.prefix, k) == Some(Token::Alive));
        self.alive.get_or_insert(alive);
        for k in keys {
            if !self.heard_tokens.contains(k) {
                self.set_token(k, true);
            }
        }
    }

    fn set_token(&mut self, key: &str, present: bool) {
        let id = match Token::from_key(&self.prefix, key) {
            None => return,
            Some(Token::Alive) => {
                self.alive = Some(present);
                return;
            }
            Some(Token::Id(id)) => id,
        };
        self.token_ids.retain(|t| t != id);
        self.gone_ids.retain(|t| t != id);
        if present {
            self.token_ids.push(id.to_string());
        } else {
            self.gone_ids.push(id.to_string());
            cap(&mut self.gone_ids);
        }
        // Once the daemon's id is known, what another id published is not shown.
        if let Some(daemon) = self.daemon_id().map(str::to_string) {
            for t in Topic::ALL {
                if self
                    .shown_zid(t)
                    .is_some_and(|z| z != Some(daemon.as_str()))
                {
                    match t {
                        Topic::Attitude => self.attitude = None,
                        Topic::GyroBias => self.gyro_bias = None,
                        Topic::Status => self.status = None,
                        Topic::Telemetry => self.telemetry = None,
                        Topic::Motion => self.motion = None,
                    }
                    let st = &mut self.stats[t.index()];
                    st.last_at = None;
                    st.last_source = None;
                    st.last_lag_s = None;
                }
            }
        }
    }

    /// The daemon's id: the one id in the tokens `{prefix}/alive/<zid>` (None with none or
    /// several).
    pub fn daemon_id(&self) -> Option<&str> {
        match self.token_ids.as_slice() {
            [one] => Some(one),
            _ => None,
        }
    }

    /// Whether a message naming `zid` is vouched for by the daemon's token.
    pub fn vouched(&self, zid: Option<&str>) -> bool {
        self.daemon_id().is_some_and(|d| zid == Some(d))
    }

    /// The publisher ids on the prefix: those of the tokens present, then those heard in
    /// payloads within `PUBLISHER_WINDOW` of `now` (None: payloads naming none) except ids whose
    /// token went. More than one is a forgery or a second daemon.
    pub fn publisher_ids(&self, now: Instant) -> Vec<Option<&str>> {
        let mut ids: Vec<Option<&str>> = self.token_ids.iter().map(|t| Some(t.as_str())).collect();
        for p in &self.publishers {
            let id = p.zid.as_deref();
            let recent = now.saturating_duration_since(p.last_at) <= PUBLISHER_WINDOW;
            let gone = id.is_some_and(|z| self.gone_ids.iter().any(|g| g == z));
            if recent && !gone && !ids.contains(&id) {
                ids.push(id);
            }
        }
        ids
    }

    /// Whether both an attitude and a status have arrived (enough for a snapshot).
    pub fn complete(&self) -> bool {
        self.attitude.is_some() && self.status.is_some()
    }

    /// Whether anything at all has arrived.
    pub fn any(&self) -> bool {
        self.stats.iter().any(|s| s.last_at.is_some())
    }

    /// Whether the last message of `topic` is older than it should be (or never came): older
    /// than `stale_after(topic)`, or than 2.5 of its usual intervals if it comes less often.
    pub fn stale(&self, topic: Topic, now: Instant) -> bool {
        let st = &self.stats[topic.index()];
        let limit = st.interval_s.map_or(stale_after(topic), |i| {
            stale_after(topic).max(Duration::from_secs_f64(
                (STALE_INTERVALS * i).clamp(0.0, 3600.0),
            ))
        });
        match st.age_s(now) {
            Some(age) => age > limit.as_secs_f64(),
            None => true,
        }
    }
}

/// ANSI SGR colours used by `render`.
#[derive(Clone, Copy)]
enum Paint {
    Good,
    Warn,
    Bad,
    Bold,
}

fn paint(text: &str, p: Paint, colour: bool) -> String {
    if !colour {
        return text.to_string();
    }
    let code = match p {
        Paint::Good => "32",
        Paint::Warn => "33",
        Paint::Bad => "1;31",
        Paint::Bold => "1",
    };
    format!("\x1b[{code}m{text}\x1b[0m")
}

/// The colour of a filter status or health word.
fn status_paint(s: &str) -> Paint {
    match s {
        "converged" | "ok" => Paint::Good,
        "initializing" | "converging" | UNVERIFIED => Paint::Warn,
        _ => Paint::Bad,
    }
}

/// The status word of a message no token vouches for.
pub const UNVERIFIED: &str = "unverified";

/// `word` when the daemon's token vouches for `zid`, else "unverified".
fn vouched_word<'a>(state: &MonitorState, zid: Option<&str>, word: &'a str) -> &'a str {
    if state.vouched(zid) { word } else { UNVERIFIED }
}

/// The first `n` characters of a zenoh id.
fn short(id: Option<&str>, n: usize) -> String {
    match id {
        Some(id) => id.chars().take(n).collect(),
        None => "no id".into(),
    }
}

/// "from <zid> (token and data)", or with two ids or more, the loud line naming them.
fn from_line(state: &MonitorState, now: Instant, colour: bool) -> String {
    let ids = state.publisher_ids(now);
    let is_token = |id: Option<&str>| id.is_some_and(|z| state.token_ids.iter().any(|t| t == z));
    if ids.len() > 1 {
        let named: Vec<String> = ids
            .iter()
            .map(|&id| {
                let tag = if is_token(id) { " (token)" } else { "" };
                format!("{}{tag}", short(id, 12))
            })
            .collect();
        let text = format!(
            "!! {} PUBLISHERS: {} - forged, or a second daemon !!",
            ids.len(),
            named.join(", ")
        );
        let text: String = text.chars().take(SCREEN_COLS).collect();
        return paint(&text, Paint::Bad, colour);
    }
    let Some(&id) = ids.first() else {
        return "from      - (no token, no data)".into();
    };
    let in_data = state.publishers.iter().any(|p| {
        p.zid.as_deref() == id && now.saturating_duration_since(p.last_at) <= PUBLISHER_WINDOW
    });
    let how = match (is_token(id), in_data) {
        (true, true) => "token and data",
        (true, false) => "token, no data",
        _ => "data, no token",
    };
    format!("from      {} ({how})", short(id, 32))
}

/// Counts of what was not shown: payloads that do not decode ("bad"), payloads naming another
/// id than the daemon's token ("foreign"), each with the key of the last one.
fn payloads_line(state: &MonitorState, colour: bool) -> String {
    let suffix = |key: &str| {
        key.strip_prefix(state.prefix.as_str())
            .map(|k| k.trim_start_matches('/').to_string())
            .unwrap_or_else(|| key.to_string())
    };
    let mut text = format!("payloads  bad {}", state.bad_payloads);
    if let Some(k) = &state.last_bad_key {
        let _ = write!(text, " (last: {})", suffix(k));
    }
    let _ = write!(text, "   foreign {}", state.foreign);
    if let Some((k, id)) = &state.last_foreign {
        let _ = write!(text, " (last: {}, {})", suffix(k), short(id.as_deref(), 8));
    }
    let text: String = text.chars().take(SCREEN_COLS).collect();
    if state.bad_payloads > 0 || state.foreign > 0 {
        paint(&text, Paint::Warn, colour)
    } else {
        text
    }
}

/// Pads `plain` (no escapes) to `width` chars on the right, then paints it.
fn cell(plain: &str, width: usize, p: Option<Paint>, colour: bool) -> String {
    let padded = format!("{plain:<width$}");
    match p {
        Some(p) => paint(&padded, p, colour),
        None => padded,
    }
}

/// "0.4 s ago" or "STALE 12.3 s" or "none yet", and whether it is stale.
fn age_text(state: &MonitorState, topic: Topic, now: Instant) -> (String, bool) {
    let st = &state.stats[topic.index()];
    match st.age_s(now) {
        None => ("none yet".into(), true),
        Some(age) => {
            let stale = state.stale(topic, now);
            let via = if st.last_source == Some(Source::Query) {
                " (get)"
            } else {
                ""
            };
            if stale {
                (format!("STALE {age:.1} s ago{via}"), true)
            } else {
                (format!("{age:.1} s ago{via}"), false)
            }
        }
    }
}

fn age_cell(state: &MonitorState, topic: Topic, now: Instant, colour: bool) -> String {
    let (text, stale) = age_text(state, topic, now);
    if stale {
        paint(&text, Paint::Bad, colour)
    } else {
        text
    }
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String, width: usize) -> String {
    match v {
        Some(v) => format!("{:>width$}", f(v)),
        None => format!("{:>width$}", "-"),
    }
}

fn sensor_row(out: &mut String, name: &str, s: Option<&SensorStatus>, imu: bool, colour: bool) {
    let Some(s) = s else {
        let _ = writeln!(out, "{name:<9} -");
        return;
    };
    let state_paint = match s.state {
        PortState::Open => Paint::Good,
        PortState::Opening => Paint::Warn,
        PortState::Off => Paint::Bold,
        PortState::Lost | PortState::Unknown => Paint::Bad,
    };
    // IMU samples come at hundreds of Hz, compass headings at 1-20 Hz.
    let late_after_s = if imu { 0.1 } else { 2.0 };
    let age = match s.last_sample_age_s {
        Some(a) => {
            let t = format!("{a:>7.3}");
            if a > late_after_s {
                paint(&t, Paint::Warn, colour)
            } else {
                t
            }
        }
        None => format!("{:>7}", "-"),
    };
    let (gaps, lost) = if imu {
        (s.seq_gaps.to_string(), s.frames_lost.to_string())
    } else {
        ("-".into(), "-".into())
    };
    let _ = writeln!(
        out,
        "{name:<9} {} {:>9} {:>8.1} {:>6} {:>6} {:>6} {:>6} {age} {:>6}",
        cell(s.state.as_str(), 7, Some(state_paint), colour),
        s.frames,
        s.rate_hz,
        s.checksum_errors,
        s.bad_input,
        gaps,
        lost,
        s.opens
    );
}

/// The compass port's instruments when it carries more than one: `*` marks the one in use;
/// the others show what they gave and how far they are from it, and whether they disagree.
fn sources_line(name: &str, s: &SensorStatus) -> Option<(String, bool)> {
    if s.sources.len() < 2 {
        return None;
    }
    let mut line = format!("{name} sources");
    for src in &s.sources {
        if src.selected {
            let _ = write!(line, "  {}* {}", src.name, src.used);
        } else {
            let _ = write!(line, "  {} {}", src.name, src.ignored);
            if let Some(d) = src.mean_difference_deg {
                let _ = write!(line, " {d:+.1} deg");
            }
            if src.disagrees {
                line.push_str(" DISAGREES");
            }
        }
    }
    if s.source_switches > 0 {
        let _ = write!(line, "  switches {}", s.source_switches);
    }
    Some((line, s.sources.iter().any(|x| x.disagrees)))
}

/// What the middle of the screen shows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// Gyro bias and the attitude table (the start).
    #[default]
    Attitude,
    /// Heave, periods and roll amplitudes (`{prefix}/motion`) in the place of the gyro bias
    /// and the angle rows; the messages table lists motion in the place of gyro_bias.
    Motion,
}

impl View {
    /// The other view (the monitor's `m` key).
    pub fn toggled(self) -> Self {
        match self {
            Self::Attitude => Self::Motion,
            Self::Motion => Self::Attitude,
        }
    }
}

/// The attitude view of [`render_view`].
pub fn render(state: &MonitorState, now: Instant, colour: bool) -> String {
    render_view(state, now, colour, View::Attitude)
}

/// The motion view's five lines alone (`monitor --once` prints them after the screen).
pub fn motion_lines(state: &MonitorState, now: Instant, colour: bool) -> String {
    let mut out = String::new();
    motion_block(&mut out, state, now, colour);
    out
}

/// Heave (positive up), its velocity and the sea's periods and amplitudes: five lines, as many
/// as the gyro-bias line, the table's header and its three rows they replace.
fn motion_block(out: &mut String, state: &MonitorState, now: Instant, colour: bool) {
    let bold = |s: &str| paint(s, Paint::Bold, colour);
    let m = state.motion.as_ref().map(|r| &r.msg);
    let word = m
        .map(|m| vouched_word(state, m.zid.as_deref(), m.status.as_str()))
        .unwrap_or("-");
    let paint_word = match word {
        "valid" => Paint::Good,
        "settling" => Paint::Warn,
        "-" => Paint::Bold,
        _ => Paint::Bad,
    };
    let _ = writeln!(
        out,
        "{} {} {}",
        bold("MOTION   "),
        cell(word, 13, Some(paint_word), colour),
        age_cell(state, Topic::Motion, now, colour),
    );
    let _ = writeln!(
        out,
        "heave up {} m  velocity {} m/s  significant {} m  delayed {} m",
        opt(m.map(|m| m.heave_m), |v| format!("{v:+.3}"), 7),
        opt(m.map(|m| m.heave_velocity_mps), |v| format!("{v:+.3}"), 6),
        opt(m.map(|m| m.significant_heave_m), |v| format!("{v:.2}"), 5),
        opt(m.and_then(|m| m.delayed_heave_m), |v| format!("{v:+.3}"), 6),
    );
    let period = |v: Option<Option<f64>>| opt(v.flatten(), |v| format!("{v:.1}"), 5);
    let _ = writeln!(
        out,
        "period s  heave {}   roll {}   pitch {}",
        period(m.map(|m| m.heave_period_s)),
        period(m.map(|m| m.roll_period_s)),
        period(m.map(|m| m.pitch_period_s)),
    );
    let amp = |v: Option<Option<f64>>| opt(v.flatten(), |v| format!("{v:.2}"), 6);
    let _ = writeln!(
        out,
        "roll deg  heel {}   amplitude port {}   starboard {}",
        opt(m.map(|m| m.heel_deg), |v| format!("{v:+.2}"), 6),
        amp(m.map(|m| m.roll_amplitude_port_deg)),
        amp(m.map(|m| m.roll_amplitude_starboard_deg)),
    );
    let points = match m.map(|m| m.points_heave_m.as_slice()) {
        Some(p) if !p.is_empty() => p
            .iter()
            .enumerate()
            .map(|(i, h)| format!("#{} {h:+.3}", i + 1))
            .collect::<Vec<_>>()
            .join("   "),
        _ => "-".into(),
    };
    let line = format!("points m  {points}");
    let _ = writeln!(
        out,
        "{}",
        line.chars().take(SCREEN_COLS).collect::<String>()
    );
}

/// The screen: lines of at most `SCREEN_COLS` visible characters, 23 lines at most (a 24th
/// is left for the caller's key help), each ending in '\n'. `colour` adds ANSI colours (and
/// nothing else).
pub fn render_view(state: &MonitorState, now: Instant, colour: bool, view: View) -> String {
    let mut out = String::new();
    let bold = |s: &str| paint(s, Paint::Bold, colour);

    // Title: prefix and route on the left, the liveliness token on the right.
    let left = format!("attituded monitor  {}  via {}", state.prefix, state.via);
    let (alive, alive_paint) = match state.alive {
        Some(true) => ("daemon: alive", Paint::Good),
        Some(false) => ("daemon: gone", Paint::Bad),
        None => ("daemon: ?", Paint::Warn),
    };
    let room = SCREEN_COLS.saturating_sub(alive.len() + 1);
    let left: String = left.chars().take(room).collect();
    let _ = writeln!(
        out,
        "{}{:pad$} {}",
        bold(&left),
        "",
        paint(alive, alive_paint, colour),
        pad = room - left.chars().count()
    );
    // Who publishes, and what was not shown.
    let _ = writeln!(out, "{}", from_line(state, now, colour));
    let _ = writeln!(out, "{}", payloads_line(state, colour));

    // Attitude and gyro bias side by side. A status word is shown only for a message whose id
    // is the daemon's token's; any other reads "unverified".
    let att = state.attitude.as_ref().map(|r| &r.msg);
    let bias = state.gyro_bias.as_ref().map(|r| &r.msg);
    let att_status = att
        .map(|a| vouched_word(state, a.zid.as_deref(), a.status.as_str()))
        .unwrap_or("-");
    let bias_conv = match bias.map(|b| (b.converged, state.vouched(b.zid.as_deref()))) {
        Some((_, false)) => cell(UNVERIFIED, 13, Some(Paint::Warn), colour),
        Some((true, true)) => cell("converged", 13, Some(Paint::Good), colour),
        Some((false, true)) => cell("not converged", 13, Some(Paint::Warn), colour),
        None => cell("-", 13, None, colour),
    };
    let _ = writeln!(
        out,
        "{} {} {}",
        bold("ATTITUDE "),
        cell(att_status, 13, Some(status_paint(att_status)), colour),
        age_cell(state, Topic::Attitude, now, colour),
    );
    if view == View::Motion {
        motion_block(&mut out, state, now, colour);
    } else {
        let _ = writeln!(
            out,
            "{} {} {}",
            bold("GYRO BIAS"),
            bias_conv,
            age_cell(state, Topic::GyroBias, now, colour),
        );
        let _ = writeln!(
            out,
            "{:9}{:>10}{:>8}{:>14}{:>18}{:>11}",
            "", "angle deg", "σ deg", "rate deg/s", "bias deg/s", "σ deg/s"
        );
        let rows = [
            ("roll", "p", "b_r"),
            ("pitch", "q", "b_p"),
            ("yaw", "r", "b_y"),
        ];
        for (i, (angle, rate, b)) in rows.into_iter().enumerate() {
            let value = att.map(|a| [a.roll_deg, a.pitch_deg, a.yaw_deg][i]);
            // Yaw is a heading in [0, 360) (docs/interface.md §2.1): no sign.
            let angle_text = |v: f64| {
                if i == 2 {
                    format!("{v:.3}")
                } else {
                    format!("{v:+.3}")
                }
            };
            let _ = writeln!(
                out,
                "{angle:<9}{}{}   {rate} {}       {b} {}{}",
                opt(value, angle_text, 10),
                opt(att.map(|a| a.std_deg[i]), |v| format!("{v:.3}"), 8),
                opt(att.map(|a| a.rate_dps[i]), |v| format!("{v:+.3}"), 9),
                opt(bias.map(|b| b.bias_dps[i]), |v| format!("{v:+.5}"), 10),
                opt(bias.map(|b| b.std_dps[i]), |v| format!("{v:.5}"), 11),
            );
        }
    }

    // Status: health, filter counters, sensors, queue.
    let status = state.status.as_ref().map(|r| &r.msg);
    let health = status
        .map(|s| vouched_word(state, s.zid.as_deref(), s.health.as_str()))
        .unwrap_or("-");
    let _ = writeln!(
        out,
        "{} health {} up {}  imu t {}  {}",
        bold("STATUS   "),
        cell(health, 12, Some(status_paint(health)), colour),
        opt(status.map(|s| s.uptime_s), |v| format!("{v:.0} s"), 7),
        opt(status.map(|s| s.imu_time_s), |v| format!("{v:.1} s"), 8),
        age_cell(state, Topic::Status, now, colour),
    );
    match status {
        Some(s) => {
            let f = &s.filter;
            let word = vouched_word(state, s.zid.as_deref(), f.status.as_str());
            let _ = writeln!(
                out,
                "filter    {} accel {} ({} rej)  compass {} ({} rej)  reinit {}",
                cell(word, 12, Some(status_paint(word)), colour),
                f.accel_updates,
                f.accel_rejected,
                f.compass_updates,
                f.compass_rejected,
                f.reinitializations
            );
        }
        None => out.push_str("filter    -\n"),
    }
    out.push_str(
        "sensor    state      frames  rate Hz  cksum    bad   gaps   lost   age s  opens\n",
    );
    sensor_row(&mut out, "imu", status.map(|s| &s.imu), true, colour);
    sensor_row(
        &mut out,
        "compass",
        status.map(|s| &s.compass),
        false,
        colour,
    );
    sensor_row(&mut out, "gnss", status.map(|s| &s.gnss), false, colour);
    if let Some(a) = status.map(|s| &s.aiding) {
        let aiding = if a.aiding.is_empty() { "-" } else { &a.aiding };
        let _ = writeln!(
            out,
            "aiding    {:<10} fix {:<4} {} m/s  {} deg  lapses {}  bad speeds {}",
            aiding,
            a.fix.as_deref().unwrap_or("-"),
            opt(a.speed_mps, |v| format!("{v:.2}"), 5),
            opt(a.track_deg, |v| format!("{v:.1}"), 5),
            a.lapses,
            a.speeds_refused
        );
    }
    match status {
        Some(s) => {
            let drops = format!("{}", s.queue.drops);
            let _ = writeln!(
                out,
                "queue     drops {}  max depth {} of {}   invalid gyro {} accel {}",
                if s.queue.drops > 0 {
                    paint(&drops, Paint::Warn, colour)
                } else {
                    drops
                },
                s.queue.max_depth,
                s.queue.capacity,
                s.filter.gyro_invalid_frames,
                s.filter.accel_invalid_frames,
            );
        }
        None => out.push_str("queue     -\n"),
    }

    // Messages: count, rate, age, lag per key.
    let _ = writeln!(
        out,
        "{}{:>9} {:>8} {:>7}   last",
        bold("MESSAGES  "),
        "count",
        "rate/s",
        "lag s"
    );
    // Four rows: the view's own key (gyro_bias or motion) and the other three.
    let hidden = match view {
        View::Attitude => Topic::Motion,
        View::Motion => Topic::GyroBias,
    };
    for t in Topic::ALL.into_iter().filter(|&t| t != hidden) {
        let st = &state.stats[t.index()];
        let _ = writeln!(
            out,
            "{:<10}{:>9} {} {}   {}",
            t.name(),
            st.count,
            // A rate measured before the key went quiet is no longer its rate.
            opt(
                st.rate_hz.filter(|_| !state.stale(t, now)),
                |v| format!("{v:.1}"),
                8
            ),
            opt(st.last_lag_s, |v| format!("{v:.3}"), 7),
            age_cell(state, t, now, colour),
        );
    }

    // One line of trouble, if any: instruments on the compass port that disagree, a sensor's
    // last error, or a payload we could not read; else the compass port's instruments, if
    // several.
    // The compass's instruments first (they can disagree), else the GNSS receivers.
    let sources = status.and_then(|s| {
        sources_line("compass", &s.compass).or_else(|| sources_line("gnss", &s.gnss))
    });
    let disagree = sources.clone().filter(|(_, d)| *d).map(|(l, _)| l);
    let trouble = disagree
        .or_else(|| {
            status.and_then(|s| {
                [("imu", &s.imu), ("compass", &s.compass), ("gnss", &s.gnss)]
                    .into_iter()
                    .find(|(_, p)| !p.last_error.is_empty())
                    .map(|(n, p)| format!("{n} {} last error: {}", p.port, p.last_error))
            })
        })
        .or_else(|| {
            state
                .last_error
                .as_ref()
                .map(|e| format!("{} bad payloads; last: {e}", state.bad_payloads))
        });
    let info = sources.map(|(l, _)| l).filter(|_| trouble.is_none());
    match trouble {
        Some(t) => {
            let t: String = t.chars().take(SCREEN_COLS).collect();
            let _ = writeln!(out, "{}", paint(&t, Paint::Warn, colour));
        }
        None => match info {
            Some(i) => {
                let i: String = i.chars().take(SCREEN_COLS).collect();
                let _ = writeln!(out, "{i}");
            }
            None => out.push('\n'),
        },
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::Keys;
    use crate::contract::keys::default_prefix;
    use crate::contract::messages::{FilterState, FilterStatusMsg, Health, QueueStatus};

    /// The keys of the default prefix, `umv/umv1/nav`.
    fn keys() -> Keys {
        Keys::new(&default_prefix())
    }
    /// The daemon's zenoh id in these tests.
    const DAEMON: &str = "5e1f00d1a2b3c4d5e6f708192a3b4c5d";

    fn attitude() -> AttitudeMsg {
        AttitudeMsg {
            imu_time_s: 42.5,
            time_unix_s: 1_700_000_000.0,
            roll_deg: 12.345,
            pitch_deg: -1.234,
            yaw_deg: 271.5,
            rate_dps: [1.5, -0.25, 0.125],
            std_deg: [0.045, 0.046, 0.512],
            status: FilterState::Converged,
            zid: Some(DAEMON.into()),
        }
    }

    fn bias() -> GyroBiasMsg {
        GyroBiasMsg {
            imu_time_s: 42.0,
            time_unix_s: 1_700_000_000.0,
            bias_dps: [0.01234, -0.00345, 0.001],
            std_dps: [0.001, 0.0011, 0.003],
            converged: true,
            zid: Some(DAEMON.into()),
        }
    }

    fn status() -> StatusMsg {
        StatusMsg {
            time_unix_s: 1_700_000_000.0,
            imu_time_s: 42.0,
            uptime_s: 50.0,
            health: Health::Ok,
            imu: SensorStatus {
                port: "/dev/umv-imu".into(),
                state: PortState::Open,
                frames: 42_000,
                rate_hz: 1000.0,
                checksum_errors: 7,
                bad_input: 3,
                seq_gaps: 2,
                frames_lost: 5,
                last_sample_age_s: Some(0.002),
                opens: 1,
                ..SensorStatus::default()
            },
            compass: SensorStatus {
                port: "/dev/umv-compass".into(),
                state: PortState::Lost,
                frames: 420,
                rate_hz: 10.0,
                last_sample_age_s: Some(3.5),
                opens: 2,
                losses: 1,
                last_error: "no bytes for 5 s".into(),
                sources: vec![
                    crate::contract::messages::SourceStatus {
                        name: "24HDG".into(),
                        selected: true,
                        used: 400,
                        ..Default::default()
                    },
                    crate::contract::messages::SourceStatus {
                        name: "04HDM".into(),
                        ignored: 20,
                        mean_difference_deg: Some(1.2),
                        disagrees: false,
                        ..Default::default()
                    },
                ],
                source_switches: 1,
                ..SensorStatus::default()
            },
            gnss: SensorStatus {
                port: "gpsd://127.0.0.1:2947".into(),
                state: PortState::Open,
                frames: 1500,
                rate_hz: 15.0,
                last_sample_age_s: Some(0.05),
                opens: 1,
                ..SensorStatus::default()
            },
            aiding: crate::contract::messages::GnssStatus {
                source: "gpsd".into(),
                aiding: "gnss".into(),
                fix: Some("3d".into()),
                speed_mps: Some(1.52),
                track_deg: Some(30.4),
                speeds_used: 1000,
                no_fix: 0,
                lapses: 1,
                speeds_refused: 4,
                fix_delay_s: Some(0.2),
                ..crate::contract::messages::GnssStatus::default()
            },
            filter: FilterStatusMsg {
                kind: "report".into(),
                status: FilterState::Converged,
                converged: true,
                accel_updates: 4200,
                accel_rejected: 12,
                compass_updates: 400,
                compass_rejected: 1,
                ..FilterStatusMsg::default()
            },
            queue: QueueStatus {
                capacity: 4096,
                drops: 9,
                max_depth: 3,
                wakeups: 0,
            },
            zid: Some(DAEMON.into()),
            ..StatusMsg::default()
        }
    }

    /// A state with the daemon's tokens, fed one of each message at `t0`.
    fn full_state(t0: Instant) -> MonitorState {
        let mut s = MonitorState::new(keys().prefix(), "tcp/127.0.0.1:7447 (peer)");
        s.token(&keys().alive(), true);
        s.token(&keys().alive_id(DAEMON), true);
        let msgs: [(Topic, Vec<u8>); 3] = [
            (Topic::Attitude, serde_json::to_vec(&attitude()).unwrap()),
            (Topic::GyroBias, serde_json::to_vec(&bias()).unwrap()),
            (Topic::Status, serde_json::to_vec(&status()).unwrap()),
        ];
        for (k, p) in msgs {
            let key = keys().topic(k);
            s.apply(&key, &p, Source::Live, t0, 1_700_000_000.01)
                .unwrap();
        }
        s
    }

    #[test]
    fn the_compass_instruments_show_where_there_is_no_trouble_and_first_when_they_disagree() {
        let t0 = Instant::now();
        let now = t0 + Duration::from_millis(300);
        let bottom = |st: &StatusMsg| {
            let mut s = full_state(t0);
            let p = serde_json::to_vec(st).unwrap();
            s.apply(&keys().topic(Topic::Status), &p, Source::Live, t0, 1.7e9)
                .unwrap();
            let screen = render(&s, now, false);
            assert!(screen.lines().count() <= 23, "{screen}");
            screen.lines().last().unwrap().to_owned()
        };
        let mut st = status();
        // A last error comes before agreeing instruments.
        assert_eq!(
            bottom(&st),
            "compass /dev/umv-compass last error: no bytes for 5 s"
        );
        st.compass.last_error.clear();
        assert_eq!(
            bottom(&st),
            "compass sources  24HDG* 400  04HDM 20 +1.2 deg  switches 1"
        );
        st.compass.last_error = "no bytes for 5 s".into();
        st.compass.sources[1].mean_difference_deg = Some(4.4);
        st.compass.sources[1].disagrees = true;
        assert_eq!(
            bottom(&st),
            "compass sources  24HDG* 400  04HDM 20 +4.4 deg DISAGREES  switches 1"
        );
        // One instrument: no line; two GNSS receivers then show.
        st.compass.sources.truncate(1);
        st.compass.last_error.clear();
        assert_eq!(bottom(&st), "");
        st.gnss.sources = vec![
            crate::contract::messages::SourceStatus {
                name: "GN".into(),
                selected: true,
                used: 600,
                ..Default::default()
            },
            crate::contract::messages::SourceStatus {
                name: "GP".into(),
                ignored: 590,
                ..Default::default()
            },
        ];
        assert_eq!(bottom(&st), "gnss sources  GN* 600  GP 590");
    }

    #[test]
    fn known_values_are_rendered() {
        let t0 = Instant::now();
        let s = full_state(t0);
        let screen = render(&s, t0 + Duration::from_millis(300), false);
        for needle in [
            "umv/umv1/nav",
            "daemon: alive",
            "+12.345",
            "-1.234",
            "271.500",
            "0.045",
            "0.512",
            "+1.500",
            "-0.250",
            "+0.01234",
            "-0.00345",
            "0.00300",
            "converged",
            "health ok",
            "42000",
            "1000.0",
            "/dev/umv-compass last error: no bytes for 5 s",
            "drops 9",
            "0.3 s ago",
            "from      5e1f00d1a2b3c4d5e6f708192a3b4c5d (token and data)",
            "payloads  bad 0   foreign 0",
        ] {
            assert!(screen.contains(needle), "{needle:?} not in\n{screen}");
        }
        assert!(!screen.contains("STALE"), "{screen}");
        assert!(!screen.contains('\x1b'), "escapes without colour");
        // The imu row: state, frames, rate, cksum, bad, gaps, lost.
        let imu = screen.lines().find(|l| l.starts_with("imu ")).unwrap();
        let cols: Vec<&str> = imu.split_whitespace().collect();
        assert_eq!(
            &cols[..8],
            ["imu", "open", "42000", "1000.0", "7", "3", "2", "5"]
        );
        // lag = reception's UNIX time minus the daemon's stamp.
        let att_row = screen.lines().find(|l| l.starts_with("attitude ")).unwrap();
        assert!(att_row.contains("0.010"), "{att_row}");
        let gnss = screen.lines().find(|l| l.starts_with("gnss ")).unwrap();
        let cols: Vec<&str> = gnss.split_whitespace().collect();
        assert_eq!(&cols[..4], ["gnss", "open", "1500", "15.0"], "{gnss}");
        let aiding = screen.lines().find(|l| l.starts_with("aiding ")).unwrap();
        let cols: Vec<&str> = aiding.split_whitespace().collect();
        assert_eq!(
            cols,
            [
                "aiding", "gnss", "fix", "3d", "1.52", "m/s", "30.4", "deg", "lapses", "1", "bad",
                "speeds", "4"
            ],
            "{aiding}"
        );
    }

    fn motion_msg() -> MotionMsg {
        MotionMsg {
            imu_time_s: 42.5,
            time_unix_s: 1_700_000_000.0,
            heave_m: -0.4321,
            heave_velocity_mps: 0.2468,
            heave_period_s: Some(8.04),
            roll_period_s: Some(6.12),
            pitch_period_s: None,
            significant_heave_m: 1.234,
            heel_deg: -2.345,
            roll_amplitude_port_deg: Some(3.456),
            roll_amplitude_starboard_deg: Some(7.891),
            points_heave_m: vec![-0.5123, 0.0456],
            delayed_heave_m: Some(-0.3456),
            delay_s: 90.0,
            status: crate::contract::messages::HeaveState::Valid,
            zid: Some(DAEMON.into()),
        }
    }

    fn with_motion(t0: Instant) -> MonitorState {
        let mut s = full_state(t0);
        let p = serde_json::to_vec(&motion_msg()).unwrap();
        s.apply(
            &keys().topic(Topic::Motion),
            &p,
            Source::Live,
            t0,
            1_700_000_000.01,
        )
        .unwrap();
        s
    }

    #[test]
    fn fits_in_79_by_23() {
        let t0 = Instant::now();
        let states = [
            MonitorState::new(keys().prefix(), "x"),
            full_state(t0),
            with_motion(t0),
        ];
        for s in states {
            for view in [View::Attitude, View::Motion] {
                let screen = render_view(&s, t0 + Duration::from_secs(100), false, view);
                assert!(screen.lines().count() <= 23, "{screen}");
                for l in screen.lines() {
                    assert!(l.chars().count() <= SCREEN_COLS, "{} chars: {l}", l.len());
                }
            }
        }
    }

    #[test]
    fn the_motion_view_shows_heave_periods_and_amplitudes_in_the_place_of_the_bias() {
        let t0 = Instant::now();
        let s = with_motion(t0);
        let now = t0 + Duration::from_millis(300);
        let attitude = render(&s, now, false);
        let motion = render_view(&s, now, false, View::Motion);
        assert_eq!(attitude.lines().count(), motion.lines().count());
        for needle in [
            "MOTION    valid",
            "heave up  -0.432 m",
            "velocity +0.247 m/s",
            "significant  1.23 m",
            "delayed -0.346 m",
            "heave   8.0",
            "roll   6.1",
            "pitch     -",
            "heel  -2.35",
            "port   3.46",
            "starboard   7.89",
            "#1 -0.512   #2 +0.046",
            "motion",
        ] {
            assert!(motion.contains(needle), "{needle:?} not in\n{motion}");
        }
        // The attitude view has the bias, not heave; the motion view the other way round.
        assert!(!attitude.contains("MOTION") && attitude.contains("GYRO BIAS"));
        assert!(!motion.contains("GYRO BIAS") && !motion.contains("+0.01234"));
        let rows = |screen: &str, key: &str| screen.lines().filter(|l| l.starts_with(key)).count();
        assert_eq!(
            (rows(&attitude, "motion "), rows(&attitude, "gyro_bias ")),
            (0, 1)
        );
        assert_eq!(
            (rows(&motion, "motion "), rows(&motion, "gyro_bias ")),
            (1, 0)
        );
        assert_eq!(motion_lines(&s, now, false).lines().count(), 5);
        // A motion message from another id than the daemon's token is not shown as valid.
        let mut forged = full_state(t0);
        let p = serde_json::to_vec(&MotionMsg {
            zid: Some("f0f0f0f0".into()),
            ..motion_msg()
        })
        .unwrap();
        assert!(
            forged
                .apply(
                    &keys().topic(Topic::Motion),
                    &p,
                    Source::Live,
                    t0,
                    1_700_000_000.01
                )
                .is_err()
        );
        let screen = render_view(&forged, now, false, View::Motion);
        assert!(
            screen.contains("MOTION    -") && screen.contains("none yet"),
            "{screen}"
        );
    }

    #[test]
    fn stale_messages_are_marked() {
        let t0 = Instant::now();
        let mut s = full_state(t0);
        // 2 s later a fresh status arrives but no attitude: attitude alone is stale.
        let t1 = t0 + Duration::from_secs(2);
        let p = serde_json::to_vec(&status()).unwrap();
        s.apply(&keys().topic(Topic::Status), &p, Source::Live, t1, 0.0)
            .unwrap();
        let screen = render(&s, t1, false);
        let line = |start: &str| screen.lines().find(|l| l.starts_with(start)).unwrap();
        assert!(line("ATTITUDE").contains("STALE 2.0 s ago"), "{screen}");
        assert!(line("attitude ").contains("STALE"), "{screen}");
        assert!(!line("STATUS").contains("STALE"), "{screen}");
        assert!(!line("GYRO BIAS").contains("STALE"), "{screen}");
        assert!(line("telemetry").contains("none yet"), "{screen}");
        s.stats[Topic::Attitude as usize].rate_hz = Some(100.0);
        let quiet = render(&s, t1, false);
        let cols: Vec<&str> = quiet
            .lines()
            .find(|l| l.starts_with("attitude "))
            .unwrap()
            .split_whitespace()
            .collect();
        assert_eq!(cols[2], "-", "the rate of a stale key: {cols:?}");
        // In colour the stale age is red.
        let coloured = render(&s, t1, true);
        assert!(coloured.contains("\x1b[1;31mSTALE 2.0 s ago"), "{coloured}");
        assert!(s.stale(Topic::Attitude, t1) && !s.stale(Topic::Status, t1));
    }

    /// The daemon's queryable answers with its latest value however old it is: 12 s after the
    /// IMU died that value is 12 s old on arrival, and marked so at once; a fresh reply is not.
    #[test]
    fn a_queried_value_is_as_old_as_its_stamp_says() {
        let t0 = Instant::now();
        let mut s = MonitorState::new(keys().prefix(), "test");
        s.token(&keys().alive(), true);
        s.token(&keys().alive_id(DAEMON), true);
        let stamp = attitude().time_unix_s;
        let p = serde_json::to_vec(&attitude()).unwrap();
        let key = keys().topic(Topic::Attitude);
        s.apply(&key, &p, Source::Query, t0, stamp + 12.0).unwrap();
        assert!(s.stale(Topic::Attitude, t0));
        let screen = render(&s, t0, false);
        let line = screen.lines().find(|l| l.starts_with("ATTITUDE")).unwrap();
        assert!(line.contains("STALE 12.0 s ago (get)"), "{screen}");
        let later = t0 + Duration::from_millis(500);
        assert!((s.stats[0].age_s(later).unwrap() - 12.5).abs() < 1e-9);
        // A live message is as old as the time since it came.
        s.apply(&key, &p, Source::Live, later, stamp + 12.5)
            .unwrap();
        assert!(!s.stale(Topic::Attitude, later));
        // A reply 0.3 s old is fresh; one stamped ahead of this clock counts as no age.
        let mut s2 = MonitorState::new(keys().prefix(), "test");
        s2.apply(&key, &p, Source::Query, t0, stamp + 0.3).unwrap();
        assert!(!s2.stale(Topic::Attitude, t0));
        let mut s3 = MonitorState::new(keys().prefix(), "test");
        s3.apply(&key, &p, Source::Query, t0, stamp - 5.0).unwrap();
        assert_eq!(s3.stats[0].age_s(t0), Some(0.0));
    }

    /// Status once every 5 s (over the shore link) is not stale 6 s after the last; it is
    /// after 13 s (2.5 intervals), and attitude at 10 Hz still after its 1 s. One gap of 60 s
    /// (an outage) moves the usual interval a step, not to 60 s.
    #[test]
    fn a_key_sent_less_often_is_judged_stale_by_its_own_interval() {
        let t0 = Instant::now();
        let mut s = MonitorState::new(keys().prefix(), "x");
        let status = serde_json::to_vec(&status()).unwrap();
        let att = serde_json::to_vec(&attitude()).unwrap();
        let at = |secs: f64| t0 + Duration::from_secs_f64(secs);
        for i in 0..6 {
            s.apply(
                &keys().topic(Topic::Status),
                &status,
                Source::Live,
                at(5.0 * i as f64),
                0.0,
            )
            .unwrap();
        }
        for i in 0..260 {
            s.apply(
                &keys().topic(Topic::Attitude),
                &att,
                Source::Live,
                at(0.1 * i as f64),
                0.0,
            )
            .unwrap();
        }
        assert!(!s.stale(Topic::Status, at(31.0)));
        assert!(s.stale(Topic::Status, at(38.5)));
        assert!(!s.stale(Topic::Attitude, at(26.5)));
        assert!(s.stale(Topic::Attitude, at(27.1)));
        s.apply(
            &keys().topic(Topic::Status),
            &status,
            Source::Live,
            at(85.0),
            0.0,
        )
        .unwrap();
        let i = s.stats[Topic::Status.index()].interval_s.unwrap();
        assert!((5.0..=8.0).contains(&i), "interval after the gap {i} s");
    }

    #[test]
    fn an_empty_state_renders_placeholders() {
        let s = MonitorState::new(keys().prefix(), "tcp/10.0.0.2:7447 (client)");
        let screen = render(&s, Instant::now(), false);
        assert!(screen.contains("daemon: ?"), "{screen}");
        assert!(screen.contains("none yet"), "{screen}");
        assert!(!s.any() && !s.complete());
    }

    #[test]
    fn payloads_are_decoded_tolerantly_and_bad_ones_counted() {
        let t0 = Instant::now();
        let mut s = MonitorState::new(keys().prefix(), "x");
        // An added field is ignored.
        let mut v = serde_json::to_value(attitude()).unwrap();
        v["new_field"] = serde_json::json!(1);
        let p = serde_json::to_vec(&v).unwrap();
        let key = keys().topic(Topic::Attitude);
        assert_eq!(
            s.apply(&key, &p, Source::Query, t0, 0.0),
            Ok(Some(Topic::Attitude))
        );
        // A queried value is shown but not counted as a live message.
        assert_eq!(s.stats[0].count, 0);
        assert!(render(&s, t0, false).contains("(get)"));
        // A queried value never replaces one already received that is as new or newer...
        let mut old = attitude();
        old.roll_deg = -99.0;
        let p_old = serde_json::to_vec(&old).unwrap();
        s.apply(&key, &p_old, Source::Query, t0, 0.0).unwrap();
        assert_eq!(s.attitude.as_ref().unwrap().msg.roll_deg, 12.345);
        // ...but a newer one does (the query made when the daemon's token returns after an
        // outage of the link).
        let mut newer = attitude();
        newer.roll_deg = 1.5;
        newer.time_unix_s += 30.0;
        s.apply(
            &key,
            &serde_json::to_vec(&newer).unwrap(),
            Source::Query,
            t0,
            0.0,
        )
        .unwrap();
        assert_eq!(s.attitude.as_ref().unwrap().msg.roll_deg, 1.5);
        // Other keys are ignored; a broken payload is an error, counted.
        assert_eq!(
            s.apply("umv/umv1/navx/attitude", b"{}", Source::Live, t0, 0.0),
            Ok(None)
        );
        assert_eq!(
            s.apply(
                &format!("{}/other", keys().prefix()),
                b"{}",
                Source::Live,
                t0,
                0.0
            ),
            Ok(None)
        );
        let e = s
            .apply(&key, b"{\"roll_deg\": 1}", Source::Live, t0, 0.0)
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("umv/umv1/nav/attitude: bad payload: "),
            "{e}"
        );
        assert_eq!(s.bad_payloads, 1);
        assert!(s.attitude.as_ref().is_some_and(|a| a.msg.roll_deg == 1.5));
    }

    #[test]
    fn rates_are_measured_over_the_window() {
        let t0 = Instant::now();
        let mut s = MonitorState::new(keys().prefix(), "x");
        let p = serde_json::to_vec(&bias()).unwrap();
        let key = keys().topic(Topic::GyroBias);
        for i in 0..=20 {
            let at = t0 + Duration::from_millis(100 * i);
            s.apply(&key, &p, Source::Live, at, 0.0).unwrap();
        }
        let r = s.stats[Topic::GyroBias as usize].rate_hz.unwrap();
        assert!((r - 10.0).abs() < 0.01, "{r}");
        assert_eq!(s.stats[Topic::GyroBias as usize].count, 21);
    }

    fn forged() -> Vec<u8> {
        let mut a = attitude();
        a.roll_deg = 45.0;
        a.zid = None;
        serde_json::to_vec(&a).unwrap()
    }

    fn line<'a>(screen: &'a str, start: &str) -> &'a str {
        screen
            .lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no {start:?} line in\n{screen}"))
    }

    #[test]
    fn a_payload_from_another_id_than_the_token_is_not_shown_and_said_loudly() {
        let t0 = Instant::now();
        let mut s = full_state(t0);
        let key = keys().topic(Topic::Attitude);
        let e = s.apply(&key, &forged(), Source::Live, t0, 0.0).unwrap_err();
        assert!(
            matches!(&e, ApplyError::Foreign { from, daemon, .. } if from == "no id" && daemon == DAEMON),
            "{e}"
        );
        // Another id, with a token of its own or not, is the same.
        let mut other = attitude();
        other.zid = Some("f0f0f0f0f0f0f0f0".into());
        let p = serde_json::to_vec(&other).unwrap();
        assert!(s.apply(&key, &p, Source::Query, t0, 0.0).is_err());
        assert_eq!(s.attitude.as_ref().unwrap().msg.roll_deg, 12.345);
        assert_eq!(s.foreign, 2);
        let screen = render(&s, t0 + Duration::from_millis(100), false);
        let from = screen.lines().nth(1).unwrap();
        assert_eq!(
            from,
            "!! 3 PUBLISHERS: 5e1f00d1a2b3 (token), no id, f0f0f0f0f0f0 - forged, or a second daemon !!"
                .chars()
                .take(SCREEN_COLS)
                .collect::<String>(),
            "{screen}"
        );
        assert!(
            line(&screen, "payloads").ends_with("foreign 2 (last: attitude, f0f0f0f0)"),
            "{screen}"
        );
        assert!(line(&screen, "ATTITUDE").contains("converged"), "{screen}");
        assert!(line(&screen, "roll").contains("+12.345"), "{screen}");
        let coloured = render(&s, t0, true);
        assert!(coloured.contains("\x1b[1;31m!! 3 PUBLISHERS"), "{coloured}");
        // Ten seconds after the others were last heard, the daemon alone is left.
        let later = render(&s, t0 + PUBLISHER_WINDOW + Duration::from_secs(1), false);
        assert!(!later.contains("PUBLISHERS"), "{later}");
        assert!(line(&later, "payloads").contains("foreign 2"));
    }

    #[test]
    fn nothing_is_shown_as_converged_until_the_token_vouches_for_it() {
        let t0 = Instant::now();
        let mut s = MonitorState::new(keys().prefix(), "x");
        let key = keys().topic(Topic::Attitude);
        // No token yet: the forgery is shown, but as unverified.
        s.apply(&key, &forged(), Source::Live, t0, 0.0).unwrap();
        let screen = render(&s, t0, false);
        assert!(line(&screen, "roll").contains("+45.000"), "{screen}");
        assert!(
            line(&screen, "ATTITUDE").contains("unverified")
                && !line(&screen, "ATTITUDE").contains("converged"),
            "{screen}"
        );
        assert!(
            line(&screen, "from").contains("no id (data, no token)"),
            "{screen}"
        );
        // The daemon's token: what another id published goes from the screen.
        s.tokens_at_start(&[keys().alive(), keys().alive_id(DAEMON)]);
        assert_eq!(s.alive, Some(true));
        assert_eq!(s.daemon_id(), Some(DAEMON));
        assert!(s.attitude.is_none() && s.stale(Topic::Attitude, t0));
        let screen = render(&s, t0, false);
        assert!(!screen.contains("+45.000"), "{screen}");
        assert!(screen.contains("PUBLISHERS"), "{screen}");
        // The daemon's own attitude (here from the start-up query) is shown as it says.
        let p = serde_json::to_vec(&attitude()).unwrap();
        s.apply(&key, &p, Source::Query, t0, 0.0).unwrap();
        let screen = render(&s, t0, false);
        assert!(line(&screen, "ATTITUDE").contains("converged"), "{screen}");
        // Two tokens naming two ids: nobody is vouched for.
        s.token(&keys().alive_id("abcdef"), true);
        assert_eq!(s.daemon_id(), None);
        let screen = render(&s, t0, false);
        assert!(line(&screen, "ATTITUDE").contains("unverified"), "{screen}");
        assert!(screen.contains("PUBLISHERS"), "{screen}");
    }

    #[test]
    fn bad_payloads_are_counted_with_the_last_key_and_never_shown() {
        let t0 = Instant::now();
        let mut s = full_state(t0);
        for (k, p) in [
            (Topic::Status, &b"{}"[..]),
            (Topic::GyroBias, b"\xff\xfe"),
            (Topic::Status, b"not json"),
        ] {
            let e = s
                .apply(&keys().topic(k), p, Source::Live, t0, 0.0)
                .unwrap_err();
            assert!(matches!(e, ApplyError::Bad { .. }), "{e}");
        }
        assert_eq!(s.bad_payloads, 3);
        assert_eq!(s.last_bad_key.as_deref(), Some("umv/umv1/nav/status"));
        let screen = render(&s, t0, false);
        assert!(
            line(&screen, "payloads").starts_with("payloads  bad 3 (last: status)"),
            "{screen}"
        );
        assert!(line(&screen, "STATUS").contains("health ok"), "{screen}");
        // A bad payload names no publisher: no second one is made up.
        assert!(!screen.contains("PUBLISHERS"), "{screen}");
    }

    #[test]
    fn a_new_id_in_every_payload_does_not_grow_the_state() {
        let t0 = Instant::now();
        let mut s = full_state(t0);
        let key = keys().topic(Topic::Attitude);
        for i in 0..1000u64 {
            let mut a = attitude();
            a.zid = Some(format!("{i:x}"));
            let p = serde_json::to_vec(&a).unwrap();
            let at = t0 + Duration::from_millis(i);
            assert!(s.apply(&key, &p, Source::Live, at, 0.0).is_err());
            s.token(&keys().alive_id(&format!("{i:x}")), false);
        }
        assert_eq!(s.foreign, 1000);
        assert!(s.publishers.len() <= MAX_IDS && s.gone_ids.len() <= MAX_IDS);
        assert!(s.publishers.iter().any(|p| p.zid.as_deref() == Some("3e7")));
        assert_eq!(s.daemon_id(), Some(DAEMON));
    }

    #[test]
    fn a_restarted_daemon_is_one_publisher() {
        let t0 = Instant::now();
        let mut s = full_state(t0);
        s.token(&keys().alive_id(DAEMON), false);
        s.token(&keys().alive_id("77aa"), true);
        let mut a = attitude();
        a.zid = Some("77aa".into());
        let p = serde_json::to_vec(&a).unwrap();
        let t1 = t0 + Duration::from_secs(2);
        s.apply(&keys().topic(Topic::Attitude), &p, Source::Live, t1, 0.0)
            .unwrap();
        assert_eq!(s.publisher_ids(t1), vec![Some("77aa")]);
        let screen = render(&s, t1, false);
        assert!(
            line(&screen, "from").starts_with("from      77aa (token and data)"),
            "{screen}"
        );
        // The old daemon's status went with its token.
        assert!(s.status.is_none());
    }
}
