//! `attituded monitor`: a live terminal view of a running daemon, local or remote, like
//! gpsd's cgps. The I/O shell around `attituded::monitor`: the zenoh session (a `get` on the
//! prefix for the daemon's latest values, a subscriber, the liveliness tokens), the terminal
//! (raw mode and cursor restored by a `Drop` guard on every exit path), the keys (q, Q,
//! Ctrl-C; m toggles the heave view), SIGINT/SIGTERM, and a redraw at 5 Hz. `--once` prints
//! one snapshot instead.

use std::io::{IsTerminal, Read, Write};
use std::os::fd::AsFd;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, anyhow};
use nix::sys::termios::{self, LocalFlags, SetArg, SpecialCharacterIndices, Termios};
use tokio::signal::unix::{SignalKind, signal};
use tokio::sync::mpsc;
use zenoh::sample::SampleKind;

use attituded::contract::{Keys, Topic, keys};
use attituded::daemon::config::zenoh_config;
use attituded::daemon::config::{ZenohMode, ZenohSection};
use attituded::monitor::{
    ATTITUDE_STALE_AFTER, MonitorState, Source, View, motion_lines, render, render_view,
};

use crate::cli::{MonitorArgs, SessionMode};

/// Redraw period: 5 Hz is smooth to read and cheap over a 3G link (the screen is local).
const REDRAW: Duration = Duration::from_millis(200);

/// Off a terminal (stdout to a file or pipe), a screen a second is plenty.
const PLAIN_EVERY: Duration = Duration::from_secs(1);
/// The last line of the live screen.
const KEY_HELP: &str = "q or Ctrl-C quits, m shows heave and periods or attitude";

/// What the zenoh callbacks, the key reader and the start-up query tell the main loop.
enum Event {
    Sample {
        key: String,
        payload: Vec<u8>,
        source: Source,
        at: Instant,
        unix_s: f64,
    },
    /// The liveliness subscriber: a token under `{prefix}/alive` appeared (true) or went.
    Token {
        key: String,
        present: bool,
    },
    /// The start-up liveliness get: the keys of the tokens that answered (used only for keys
    /// the subscriber has not spoken of).
    TokensAtStart(Vec<String>),
    /// The start-up `get` on the prefix has delivered all its replies.
    QueryDone,
    Key(u8),
}

fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

pub fn run(args: &MonitorArgs) -> Result<()> {
    // Log lines would scroll the screen away: silent unless RUST_LOG asks.
    attituded::logging::init(if args.once { "error" } else { "off" });
    anyhow::ensure!(
        args.timeout.is_finite() && args.timeout > 0.0,
        "monitor: --timeout {}: must be > 0",
        args.timeout
    );
    let prefix = match (&args.prefix, &args.vehicle) {
        (Some(p), _) => p.trim_end_matches('/').to_string(),
        (None, Some(v)) => keys::vehicle_prefix(v),
        (None, None) => keys::default_prefix(),
    };
    keys::check_prefix(&prefix).map_err(|e| anyhow!("monitor: key prefix {e}"))?;
    let mode = match args.mode {
        SessionMode::Peer => ZenohMode::Peer,
        SessionMode::Client => ZenohMode::Client,
    };
    let connect = args.endpoints();
    let section = ZenohSection {
        mode,
        // A viewer only connects out; it listens on nothing, whatever a zenoh file says.
        listen: Vec::new(),
        connect: connect.clone(),
        // Off unless asked for; with a zenoh file and no flag, the file's.
        multicast_scouting: match (args.multicast_scouting, args.no_multicast_scouting) {
            (true, _) => Some(true),
            (false, false) if args.zenoh_config.is_some() => None,
            _ => Some(false),
        },
        config_file: args.zenoh_config.clone(),
    };
    let zc = zenoh_config(&section).context("monitor")?;
    // The mode the session gets: a --zenoh-config file's unless --mode changes it.
    let mode_name = zc
        .get_json("mode")
        .map(|m| m.trim_matches('"').to_string())
        .unwrap_or_else(|_| mode.as_str().to_string());
    let via = match (connect.is_empty(), &args.zenoh_config) {
        (false, _) => format!("{} ({mode_name})", connect.join(",")),
        (true, Some(f)) => format!("{} ({mode_name})", f.display()),
        (true, None) => format!("scouting ({mode_name})"),
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("monitor: tokio runtime")?;
    let state = MonitorState::new(&prefix, &via);
    if args.once {
        rt.block_on(once(zc, state, Duration::from_secs_f64(args.timeout)))
    } else {
        rt.block_on(live(zc, state))
    }
}

/// The zenoh side: the session with the subscriber, the liveliness watch and the start-up
/// queries, all feeding `tx`. Dropping it undeclares everything.
struct Watch {
    session: zenoh::Session,
    sub: zenoh::pubsub::Subscriber<()>,
    alive: zenoh::pubsub::Subscriber<()>,
}

impl Watch {
    /// Undeclares the subscribers before the session closes. Closing first empties the
    /// session's table of the daemon's key-expression ids while its samples still arrive, and
    /// zenoh logs each one that comes then as an ERROR ("Received Data for unknown key_expr:
    /// Remote resource 1 not found"). Undeclared first, the daemon stops sending, and what
    /// is already in flight finds its id and no subscriber.
    async fn close(self) {
        let _ = self.sub.undeclare().await;
        let _ = self.alive.undeclare().await;
        let _ = tokio::time::timeout(Duration::from_millis(500), self.session.close()).await;
    }
}

/// Asks the daemon's queryable for the latest value of every key under `all`: every reply,
/// not one per key (which publisher gave each is for the state to judge).
async fn ask(
    session: &zenoh::Session,
    all: &str,
) -> zenoh::Result<zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>> {
    session
        .get(all)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .await
}

/// Hands each reply to the screen's loop as a queried sample, until the query ends.
async fn forward_replies(
    replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>,
    tx: &mpsc::UnboundedSender<Event>,
) {
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(s) = reply.result() {
            let _ = tx.send(Event::Sample {
                key: s.key_expr().as_str().to_string(),
                payload: s.payload().to_bytes().into_owned(),
                source: Source::Query,
                at: Instant::now(),
                unix_s: unix_now_s(),
            });
        }
    }
}

async fn open(zc: zenoh::Config, prefix: &str, tx: mpsc::UnboundedSender<Event>) -> Result<Watch> {
    let zerr = |step: &'static str| move |e: zenoh::Error| anyhow!("monitor: zenoh: {step}: {e}");
    let session = zenoh::open(zc).await.map_err(zerr("open session"))?;
    let keys = Keys::new(prefix);
    let all = keys.all();
    // `{prefix}/alive` and `{prefix}/alive/<zid>`, the token that names the daemon's session.
    let alive_key = keys.alive_all();
    let sample_tx = tx.clone();
    let sub = session
        .declare_subscriber(all.clone())
        .callback(move |s: zenoh::sample::Sample| {
            let _ = sample_tx.send(Event::Sample {
                key: s.key_expr().as_str().to_string(),
                payload: s.payload().to_bytes().into_owned(),
                source: Source::Live,
                at: Instant::now(),
                unix_s: unix_now_s(),
            });
        })
        .await
        .map_err(zerr("subscribe"))?;
    let alive_tx = tx.clone();
    // The daemon's own token `{prefix}/alive`, gone (false) or back (true), for the re-query.
    let (token_tx, mut token_rx) = mpsc::unbounded_channel::<bool>();
    let daemon_token = keys.alive();
    let alive = session
        .liveliness()
        .declare_subscriber(alive_key.clone())
        .history(true)
        .callback(move |s: zenoh::sample::Sample| {
            let key = s.key_expr().as_str().to_string();
            let present = s.kind() == SampleKind::Put;
            if key == daemon_token {
                let _ = token_tx.send(present);
            }
            let _ = alive_tx.send(Event::Token { key, present });
        })
        .await
        .map_err(zerr("liveliness subscriber"))?;
    // When the daemon's token returns after it went (the link was down, or the daemon
    // restarted), its queryable is asked again: the latest values come at once instead of
    // with each key's next sample (status once every 5 s over the link).
    let requery_session = session.clone();
    let requery_tx = tx.clone();
    let requery_all = all.clone();
    tokio::spawn(async move {
        let mut gone = false;
        while let Some(present) = token_rx.recv().await {
            if !present {
                gone = true;
                continue;
            }
            if !std::mem::take(&mut gone) {
                continue;
            }
            if let Ok(replies) = ask(&requery_session, &requery_all).await {
                forward_replies(replies, &requery_tx).await;
            }
        }
    });
    // The daemon's queryable answers with its latest values: the screen fills at once.
    let replies = ask(&session, &all).await.map_err(zerr("get"))?;
    let query_tx = tx.clone();
    tokio::spawn(async move {
        forward_replies(replies, &query_tx).await;
        let _ = query_tx.send(Event::QueryDone);
    });
    let tokens = session
        .liveliness()
        .get(alive_key)
        .await
        .map_err(zerr("liveliness get"))?;
    tokio::spawn(async move {
        let mut keys = Vec::new();
        while let Ok(reply) = tokens.recv_async().await {
            if let Ok(s) = reply.result() {
                keys.push(s.key_expr().as_str().to_string());
            }
        }
        let _ = tx.send(Event::TokensAtStart(keys));
    });
    Ok(Watch {
        session,
        sub,
        alive,
    })
}

/// What the start-up queries have delivered so far.
#[derive(Default)]
struct StartUp {
    /// All replies of the `get` on the prefix.
    query_done: bool,
    /// The liveliness get's tokens.
    tokens_done: bool,
}

/// Applies one event to the state; returns the key byte for the caller to act on.
fn apply(state: &mut MonitorState, ev: Event, start: &mut StartUp) -> Option<u8> {
    match ev {
        Event::Sample {
            key,
            payload,
            source,
            at,
            unix_s,
        } => {
            // A bad or foreign payload is counted and shown on the screen by the state itself.
            let _ = state.apply(&key, &payload, source, at, unix_s);
        }
        Event::Token { key, present } => state.token(&key, present),
        Event::TokensAtStart(keys) => {
            state.tokens_at_start(&keys);
            start.tokens_done = true;
        }
        Event::QueryDone => start.query_done = true,
        Event::Key(k) => return Some(k),
    }
    None
}

fn colour_ok() -> bool {
    std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

/// `monitor --once` printed its snapshot, but the attitude on it is not current: a script
/// must not take it for the boat's attitude now. The exit code is 3.
#[derive(Debug)]
pub struct NotCurrent(pub String);

impl std::fmt::Display for NotCurrent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotCurrent {}

/// `--once`: one snapshot when attitude and status are in, the start-up liveliness query has
/// answered (so that the daemon's id is known) and the start-up query has too (or all four
/// keys came), or at the timeout; an error if nothing came at all. A queried attitude that is
/// already stale by its own stamp gets `ATTITUDE_STALE_AFTER` more for a live one to replace
/// it. The snapshot is printed in every case; the exit says whether it is current: an error
/// if nothing came, `NotCurrent` if the attitude is stale or the daemon's token is absent.
async fn once(zc: zenoh::Config, mut state: MonitorState, timeout: Duration) -> Result<()> {
    let (tx, mut rx) = mpsc::unbounded_channel();
    let mut sigint = signal(SignalKind::interrupt()).context("monitor: SIGINT handler")?;
    let mut sigterm = signal(SignalKind::terminate()).context("monitor: SIGTERM handler")?;
    let deadline = tokio::time::Instant::now() + timeout;
    let prefix = state.prefix.clone();
    let watch = tokio::select! {
        w = open(zc, &prefix, tx) => w?,
        _ = tokio::time::sleep_until(deadline) => {
            anyhow::bail!("monitor: zenoh session not open within {:.1} s", timeout.as_secs_f64())
        }
        _ = sigint.recv() => return Ok(()),
        _ = sigterm.recv() => return Ok(()),
    };
    let mut start = StartUp::default();
    let mut ready_at: Option<Instant> = None;
    loop {
        let all_keys = state.stats.iter().all(|s| s.last_at.is_some());
        if state.complete() && start.tokens_done && (start.query_done || all_keys) {
            let now = Instant::now();
            let ready = *ready_at.get_or_insert(now);
            if !state.stale(Topic::Attitude, now)
                || now.saturating_duration_since(ready) >= ATTITUDE_STALE_AFTER
            {
                break;
            }
        }
        tokio::select! {
            ev = rx.recv() => match ev {
                Some(ev) => { apply(&mut state, ev, &mut start); }
                None => break,
            },
            _ = tokio::time::sleep_until(deadline) => break,
            // While waiting for a live attitude to replace a stale queried one.
            _ = tokio::time::sleep(Duration::from_millis(50)), if ready_at.is_some() => {}
            _ = sigint.recv() => break,
            _ = sigterm.recv() => break,
        }
    }
    let mut out = std::io::stdout().lock();
    let now = Instant::now();
    let mut text = render(&state, now, colour_ok());
    // With heave on, its lines follow the screen (no screen height to keep to here).
    if state.motion.is_some() {
        text.push_str(&motion_lines(&state, now, colour_ok()));
    }
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("monitor: stdout")?;
    watch.close().await;
    anyhow::ensure!(
        state.any(),
        "monitor: nothing on {}/** within {:.1} s (daemon running? endpoint right?)",
        state.prefix,
        timeout.as_secs_f64()
    );
    if state.alive != Some(true) {
        return Err(NotCurrent(format!(
            "monitor: the daemon's liveliness token {}/alive is absent: what is shown is not \
             vouched for by a running daemon",
            state.prefix
        ))
        .into());
    }
    if state.stale(Topic::Attitude, now) {
        let age = state.stats[Topic::Attitude.index()]
            .age_s(now)
            .map_or("none came".to_string(), |a| {
                format!("the last is {a:.1} s old")
            });
        return Err(NotCurrent(format!("monitor: the attitude is STALE ({age})")).into());
    }
    Ok(())
}

/// The live screen until q, Ctrl-C, SIGINT or SIGTERM.
async fn live(zc: zenoh::Config, mut state: MonitorState) -> Result<()> {
    let (tx, mut rx) = mpsc::unbounded_channel();
    let mut sigint = signal(SignalKind::interrupt()).context("monitor: SIGINT handler")?;
    let mut sigterm = signal(SignalKind::terminate()).context("monitor: SIGTERM handler")?;
    let mut screen = Screen::enter()?;
    spawn_key_reader(tx.clone());
    screen.draw(&render(&state, Instant::now(), screen.colour))?;

    let prefix = state.prefix.clone();
    let opening = open(zc, &prefix, tx);
    tokio::pin!(opening);
    let mut watch = None;
    let mut tick = tokio::time::interval(REDRAW);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut start = StartUp::default();
    let mut view = View::default();
    loop {
        tokio::select! {
            w = &mut opening, if watch.is_none() => watch = Some(w?),
            ev = rx.recv() => {
                let Some(ev) = ev else { break };
                if let Some(k) = apply(&mut state, ev, &mut start) {
                    // q, Q, Ctrl-C (a byte in raw mode), Ctrl-D.
                    if matches!(k, b'q' | b'Q' | 0x03 | 0x04) {
                        break;
                    }
                    if matches!(k, b'm' | b'M') {
                        view = view.toggled();
                        screen.draw(&render_view(&state, Instant::now(), screen.colour, view))?;
                    }
                }
            }
            _ = tick.tick() => screen.draw(&render_view(&state, Instant::now(), screen.colour, view))?,
            _ = sigint.recv() => break,
            _ = sigterm.recv() => break,
        }
    }
    screen.draw(&render_view(&state, Instant::now(), screen.colour, view))?;
    drop(screen);
    if let Some(w) = watch {
        w.close().await;
    }
    Ok(())
}

/// Reads stdin in a thread and sends each byte. At end of input it just stops: a monitor
/// started with stdin on /dev/null runs until a signal.
fn spawn_key_reader(tx: mpsc::UnboundedSender<Event>) {
    std::thread::spawn(move || {
        let mut stdin = std::io::stdin();
        let mut buf = [0u8; 64];
        loop {
            match stdin.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    for &b in &buf[..n] {
                        if tx.send(Event::Key(b)).is_err() {
                            return;
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => return,
            }
        }
    });
}

/// The terminal while the live screen is up: stdin in raw mode (when it is a terminal), the
/// cursor hidden and line wrap off (when stdout is one). `Drop` puts everything back and
/// ends with a newline below the last screen, which stays visible.
struct Screen {
    saved: Option<Termios>,
    tty_out: bool,
    colour: bool,
    rows: usize,
    /// Off a terminal: when the last screen was written.
    last_plain: Option<Instant>,
}

impl Screen {
    fn enter() -> Result<Self> {
        let stdin = std::io::stdin();
        let saved = if stdin.is_terminal() {
            let saved = termios::tcgetattr(stdin.as_fd()).context("monitor: stdin termios")?;
            let mut raw = saved.clone();
            // Keys one at a time, unechoed, ^C as a byte; output processing left alone.
            raw.local_flags.remove(
                LocalFlags::ICANON | LocalFlags::ECHO | LocalFlags::ISIG | LocalFlags::IEXTEN,
            );
            raw.control_chars[SpecialCharacterIndices::VMIN as usize] = 1;
            raw.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
            termios::tcsetattr(stdin.as_fd(), SetArg::TCSANOW, &raw)
                .context("monitor: stdin raw mode")?;
            Some(saved)
        } else {
            None
        };
        let tty_out = std::io::stdout().is_terminal();
        let s = Self {
            saved,
            tty_out,
            colour: colour_ok(),
            rows: window_rows().unwrap_or(24),
            last_plain: None,
        };
        if tty_out {
            // Hide the cursor, no autowrap (a narrow terminal clips), clear.
            s.write("\x1b[?25l\x1b[?7l\x1b[H\x1b[2J")?;
        }
        Ok(s)
    }

    fn write(&self, text: &str) -> Result<()> {
        let mut out = std::io::stdout().lock();
        out.write_all(text.as_bytes())
            .and_then(|()| out.flush())
            .context("monitor: stdout")
    }

    /// Redraws in place: home, each line then erase-to-end, erase below. Off a terminal
    /// each screen is written plainly, separated by a blank line.
    fn draw(&mut self, screen: &str) -> Result<()> {
        if !self.tty_out {
            let now = Instant::now();
            if self.last_plain.is_some_and(|t| now - t < PLAIN_EVERY) {
                return Ok(());
            }
            self.last_plain = Some(now);
            return self.write(&format!("{screen}\n"));
        }
        self.rows = window_rows().unwrap_or(self.rows);
        let mut frame = String::from("\x1b[H");
        let lines = screen.lines().chain(std::iter::once(KEY_HELP));
        for (i, line) in lines.take(self.rows).enumerate() {
            if i > 0 {
                frame.push('\n');
            }
            frame.push_str(line);
            frame.push_str("\x1b[K");
        }
        frame.push_str("\x1b[J");
        self.write(&frame)
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        if self.tty_out {
            let _ = self.write("\x1b[0m\x1b[?7h\x1b[?25h\n");
        }
        if let Some(saved) = &self.saved {
            let _ = termios::tcsetattr(std::io::stdin().as_fd(), SetArg::TCSANOW, saved);
        }
    }
}

/// The terminal's height, from TIOCGWINSZ on stdout.
fn window_rows() -> Option<usize> {
    let mut ws = libc::winsize {
        ws_row: 0,
        ws_col: 0,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: TIOCGWINSZ writes one `winsize` through the pointer, which is valid for it.
    let r = unsafe { libc::ioctl(libc::STDOUT_FILENO, libc::TIOCGWINSZ, &mut ws) };
    (r == 0 && ws.ws_row > 0).then_some(ws.ws_row as usize)
}
