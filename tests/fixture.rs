//! Fixtures for the daemon tests: pseudo-terminal sensors behind udev-like symlinks, the built
//! binary started as systemd starts it (no terminal, a bare environment), a zenoh subscriber on
//! 127.0.0.1 (multicast scouting off, a free port), and a raw `Recorder` on any session.
//! Everything is cleaned up in `Drop`: the daemon is killed, the ptys closed, the temporary
//! directory removed.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use attituded::contract::keys::default_prefix;
use attituded::contract::{Keys, Topic};
use attituded::daemon::config::Config;
use attituded::stream::pty::{self, Pty};
use serde_json::Value;

/// A free TCP port on 127.0.0.1, never the same twice in this test process (the kernel may
/// hand a just-released ephemeral port out again, and tests run in parallel).
pub fn free_port() -> u16 {
    static GIVEN: Mutex<Vec<u16>> = Mutex::new(Vec::new());
    let mut given = GIVEN.lock().unwrap();
    loop {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        if !given.contains(&port) {
            given.push(port);
            return port;
        }
    }
}

/// Three pty sensors linked as `dir/imu`, `dir/compass` and `dir/gnss`.
pub struct Sensors {
    pub dir: tempfile::TempDir,
    pub imu: Option<Pty>,
    pub compass: Pty,
    pub gnss: Pty,
}

impl Sensors {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let imu = Pty::open().unwrap();
        let compass = Pty::open().unwrap();
        let gnss = Pty::open().unwrap();
        pty::link(imu.path(), &dir.path().join("imu")).unwrap();
        pty::link(compass.path(), &dir.path().join("compass")).unwrap();
        pty::link(gnss.path(), &dir.path().join("gnss")).unwrap();
        Self {
            dir,
            imu: Some(imu),
            compass,
            gnss,
        }
    }

    pub fn imu_link(&self) -> PathBuf {
        self.dir.path().join("imu")
    }

    pub fn compass_link(&self) -> PathBuf {
        self.dir.path().join("compass")
    }

    pub fn gnss_link(&self) -> PathBuf {
        self.dir.path().join("gnss")
    }

    /// Unplugs the IMU (closes the pty: the daemon's reads fail, and its reopens find no
    /// device). The link goes first: the kernel gives a closed pty's number to the next pty
    /// opened, often another test's (the monitor's terminal), and a daemon reopening a link to
    /// /dev/pts/N would take that pty over and put it in raw mode.
    pub fn unplug_imu(&mut self) {
        let _ = std::fs::remove_file(self.imu_link());
        self.imu = None;
    }

    /// Plugs a new IMU pty in under the same link.
    pub fn plug_imu(&mut self) {
        let p = Pty::open().unwrap();
        pty::link(p.path(), &self.imu_link()).unwrap();
        self.imu = Some(p);
    }
}

/// The example configuration pointed at the sensors and a loopback zenoh endpoint, with the
/// simulated installation (`SimConfig::default()`'s) in `[estimator]`.
pub fn config_for(sensors: &Sensors, port: u16) -> Config {
    let mut c = Config::parse(include_str!("../config/attituded.toml"), "example").unwrap();
    c.estimator = attituded::settings::ReplaySettings::for_simulation(
        &attituded::tools::sim::SimConfig::default(),
    )
    .estimator;
    c.imu.port = sensors.imu_link();
    c.compass.port = sensors.compass_link();
    // The GNSS pty is there, off unless a test turns it on (`with_gnss`): a daemon reading an
    // idle port would report it lost every few seconds.
    c.gnss.source = attituded::daemon::config::GnssSource::None;
    c.gnss.port = sensors.gnss_link();
    c.zenoh.listen = vec![format!("tcp/127.0.0.1:{port}")];
    c.zenoh.multicast_scouting = Some(false);
    c.log_level = "info".into();
    c
}

/// `c` reading the sensors' GNSS pty.
pub fn with_gnss(mut c: Config) -> Config {
    c.gnss.source = attituded::daemon::config::GnssSource::Serial;
    c
}

/// Collects what `pipe` gives (a child's stdout or stderr) into a string, on a thread.
pub fn collect(mut pipe: impl Read + Send + 'static) -> Arc<Mutex<String>> {
    let out: Arc<Mutex<String>> = Arc::default();
    let sink = out.clone();
    std::thread::spawn(move || {
        let mut buf = [0u8; 8192];
        while let Ok(n) = pipe.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink.lock()
                .unwrap()
                .push_str(&String::from_utf8_lossy(&buf[..n]));
        }
    });
    out
}

/// The daemon process.
pub struct Daemon {
    pub child: Option<Child>,
    stderr: Arc<Mutex<String>>,
}

impl Daemon {
    /// Starts `attituded run --config <file>` like systemd: stdin /dev/null, no terminal,
    /// an environment of PATH alone.
    pub fn start(cfg: &Config, dir: &Path) -> Self {
        let config_path = dir.join("attituded.toml");
        std::fs::write(&config_path, toml::to_string(cfg).unwrap()).unwrap();
        Self::start_with_file(&config_path)
    }

    pub fn start_with_file(config_path: &Path) -> Self {
        Self::start_with_env(config_path, &[])
    }

    /// `start_with_file` with extra environment variables (NOTIFY_SOCKET, WATCHDOG_USEC, …).
    pub fn start_with_env(config_path: &Path, env: &[(&str, String)]) -> Self {
        Self::spawn(config_path, &[], env)
    }

    /// `attituded run --config <file> <args>` with a bare environment plus `env`.
    pub fn spawn(config_path: &Path, args: &[&std::ffi::OsStr], env: &[(&str, String)]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_attituded"))
            .args(["run", "--config"])
            .arg(config_path)
            .args(args)
            .env_clear()
            .env("PATH", "/usr/bin:/bin")
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = collect(child.stderr.take().unwrap());
        Self {
            child: Some(child),
            stderr,
        }
    }

    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    /// Sends SIGTERM and waits for the exit; returns the status and how long it took.
    pub fn terminate(&mut self) -> (ExitStatus, Duration) {
        let pid = nix::unistd::Pid::from_raw(self.pid());
        let t0 = Instant::now();
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
        let mut child = self.child.take().unwrap();
        loop {
            if let Some(st) = child.try_wait().unwrap() {
                return (st, t0.elapsed());
            }
            if t0.elapsed() > Duration::from_secs(10) {
                let _ = child.kill();
                panic!("daemon did not stop within 10 s after SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Daemon {
    /// SIGKILL (a crash: no shutdown code runs) and reap.
    pub fn kill9(&mut self) -> ExitStatus {
        let mut child = self.child.take().unwrap();
        let pid = nix::unistd::Pid::from_raw(child.id() as i32);
        nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL).unwrap();
        child.wait().unwrap()
    }

    /// Whether the process is still running.
    pub fn running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| c.try_wait().unwrap().is_none())
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("--- daemon stderr ---\n{}", self.stderr());
        }
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The keys under the default prefix (`umv/umv1/nav`), the one the tests' daemons use.
pub fn keys() -> Keys {
    Keys::new(&default_prefix())
}

/// Whether `key` is the key of `topic` (under any prefix).
fn is_topic(key: &str, topic: Topic) -> bool {
    key.rsplit_once('/')
        .is_some_and(|(_, last)| last == topic.name())
}

/// One received message.
#[derive(Clone, Debug)]
pub struct Msg {
    pub key: String,
    pub json: Value,
    pub encoding: String,
    /// When the subscriber's callback took it.
    pub at: Instant,
}

impl Msg {
    /// Whether this is a message of `topic`.
    pub fn is(&self, topic: Topic) -> bool {
        is_topic(&self.key, topic)
    }
}

/// A zenoh subscriber to everything under the prefix.
pub struct Subscriber {
    pub rt: tokio::runtime::Runtime,
    pub session: zenoh::Session,
    pub msgs: Arc<Mutex<Vec<Msg>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

pub fn peer_config(port: u16) -> zenoh::Config {
    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", "\"peer\"").unwrap();
    zc.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    zc.insert_json5("listen/endpoints", "[]").unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    zc
}

impl Subscriber {
    pub fn new(port: u16, key: &str) -> Self {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let session = rt
            .block_on(async { zenoh::open(peer_config(port)).await })
            .unwrap();
        let msgs: Arc<Mutex<Vec<Msg>>> = Arc::default();
        let sink = msgs.clone();
        let sub = rt
            .block_on(async {
                session
                    .declare_subscriber(key.to_string())
                    .callback(move |s: zenoh::sample::Sample| {
                        let Ok(text) = s.payload().try_to_string() else {
                            return;
                        };
                        let Ok(json) = serde_json::from_str::<Value>(&text) else {
                            return;
                        };
                        sink.lock().unwrap().push(Msg {
                            key: s.key_expr().as_str().to_string(),
                            json,
                            encoding: s.encoding().to_string(),
                            at: Instant::now(),
                        });
                    })
                    .await
            })
            .unwrap();
        Self {
            rt,
            session,
            msgs,
            _sub: sub,
        }
    }

    pub fn all(&self) -> Vec<Msg> {
        self.msgs.lock().unwrap().clone()
    }

    /// The messages of `topic` so far.
    pub fn of(&self, topic: Topic) -> Vec<Msg> {
        self.msgs
            .lock()
            .unwrap()
            .iter()
            .filter(|m| m.is(topic))
            .cloned()
            .collect()
    }

    /// Waits until `pred` holds on the messages so far, or panics after `timeout`.
    pub fn wait_for(&self, timeout: Duration, what: &str, pred: impl Fn(&[Msg]) -> bool) {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if pred(&self.msgs.lock().unwrap()) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("timed out after {timeout:?} waiting for {what}");
    }

    /// Waits until a `topic` message of IMU time `t_s` or later has come, or panics after
    /// `timeout`.
    pub fn wait_for_imu_time(&self, topic: Topic, t_s: f64, timeout: Duration) {
        self.wait_for(timeout, &format!("{topic:?} at {t_s} s"), |m| {
            m.iter()
                .any(|m| m.is(topic) && m.json["imu_time_s"].as_f64().unwrap_or(0.0) >= t_s)
        });
    }

    /// Waits until a status message shows both serial ports open (feed only then: the
    /// daemon's open flushes what was written before, and a silent IMU is reopened after 1 s).
    pub fn wait_ports_open(&self) {
        self.wait_for(Duration::from_secs(15), "both ports open in status", |m| {
            m.iter().any(|m| {
                m.is(Topic::Status)
                    && m.json["imu"]["state"] == "open"
                    && m.json["compass"]["state"] == "open"
            })
        });
    }

    /// A zenoh `get` on `selector`: the replies' keys and payloads.
    pub fn get(&self, selector: &str) -> Vec<(String, Value, String)> {
        self.rt.block_on(async {
            let replies = self.session.get(selector.to_string()).await.unwrap();
            let mut out = Vec::new();
            while let Ok(r) = replies.recv_async().await {
                if let Ok(s) = r.result() {
                    let text = s.payload().try_to_string().unwrap().to_string();
                    out.push((
                        s.key_expr().as_str().to_string(),
                        serde_json::from_str(&text).unwrap(),
                        s.encoding().to_string(),
                    ));
                }
            }
            out
        })
    }

    /// Whether a liveliness token matches `key`.
    pub fn alive(&self, key: &str) -> bool {
        self.rt.block_on(async {
            let replies = self
                .session
                .liveliness()
                .get(key.to_string())
                .await
                .unwrap();
            let mut n = 0;
            while let Ok(r) = replies.recv_async().await {
                if r.result().is_ok() {
                    n += 1;
                }
            }
            n > 0
        })
    }
}

/// Feeds simulated chunks into the sensors in a thread.
pub fn feed_in_background(
    chunks: Vec<attituded::tools::sim::Chunk>,
    imu: &Pty,
    compass: &Pty,
    gnss: &Pty,
    speed: f64,
) -> std::thread::JoinHandle<attituded::stream::feeder::FeedStats> {
    let (i, c, g) = (
        imu.master().try_clone().unwrap(),
        compass.master().try_clone().unwrap(),
        gnss.master().try_clone().unwrap(),
    );
    std::thread::spawn(move || {
        let stop = std::sync::atomic::AtomicBool::new(false);
        attituded::stream::feeder::feed(chunks, &outs(&i, &c, &g), speed, &stop, |_, _| {}).unwrap()
    })
}

/// The streams' pty masters, as the feeder takes them.
pub fn outs<'a>(
    imu: &'a std::fs::File,
    compass: &'a std::fs::File,
    gnss: &'a std::fs::File,
) -> attituded::stream::PerPort<&'a std::fs::File> {
    use attituded::stream::{PerPort, Port};
    PerPort::from_fn(|p| match p {
        Port::Imu => imu,
        Port::Compass => compass,
        Port::Gnss => gnss,
    })
}

/// Splits a simulation into its chunks and truth rows.
pub fn simulate(
    cfg: attituded::tools::sim::SimConfig,
) -> (
    Vec<attituded::tools::sim::Chunk>,
    Vec<attituded::tools::sim::TruthRow>,
) {
    let (mut chunks, mut truth) = (Vec::new(), Vec::new());
    for ev in attituded::tools::sim::Simulator::new(cfg) {
        match ev {
            attituded::tools::sim::SimEvent::Chunk(c) => chunks.push(c),
            attituded::tools::sim::SimEvent::Truth(t) => truth.push(t),
        }
    }
    (chunks, truth)
}

/// What a session's subscriber received: key, payload (lossy UTF-8), kind, arrival.
#[derive(Clone, Debug)]
pub struct Got {
    pub key: String,
    pub text: String,
    pub kind: zenoh::sample::SampleKind,
    pub at: Instant,
}

impl Got {
    /// Whether this is a sample of `topic`.
    pub fn is(&self, topic: Topic) -> bool {
        is_topic(&self.key, topic)
    }
}

/// A subscriber on a session of the test's own that keeps every sample as it came, JSON or not.
pub struct Recorder {
    pub got: Arc<Mutex<Vec<Got>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Recorder {
    pub fn new(s: &zenoh::Session, key: &str) -> Self {
        use zenoh::Wait;
        let got: Arc<Mutex<Vec<Got>>> = Arc::default();
        let sink = got.clone();
        let sub = s
            .declare_subscriber(key.to_string())
            .callback(move |s: zenoh::sample::Sample| {
                sink.lock().unwrap().push(Got {
                    key: s.key_expr().as_str().to_string(),
                    text: String::from_utf8_lossy(&s.payload().to_bytes()).into_owned(),
                    kind: s.kind(),
                    at: Instant::now(),
                })
            })
            .wait()
            .unwrap();
        Self { got, _sub: sub }
    }

    pub fn all(&self) -> Vec<Got> {
        self.got.lock().unwrap().clone()
    }

    /// The samples of `topic` so far.
    pub fn of(&self, topic: Topic) -> Vec<Got> {
        let g = self.got.lock().unwrap();
        g.iter().filter(|m| m.is(topic)).cloned().collect()
    }

    /// Waits until `pred` holds on the samples so far, or panics after `timeout`.
    pub fn wait_for(&self, timeout: Duration, what: &str, pred: impl Fn(&[Got]) -> bool) {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if pred(&self.got.lock().unwrap()) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("timed out after {timeout:?} waiting for {what}");
    }
}

#[test]
fn an_unplugged_imu_leaves_no_way_to_a_reused_pty_number() {
    let mut sensors = Sensors::new();
    let old = std::fs::read_link(sensors.imu_link()).unwrap();
    sensors.unplug_imu();
    // The next pty opened is likely the old number: the link must not lead there.
    let next = Pty::open().unwrap();
    assert!(
        std::fs::symlink_metadata(sensors.imu_link()).is_err(),
        "{} still links to {} (the next pty is {})",
        sensors.imu_link().display(),
        old.display(),
        next.path().display()
    );
    sensors.plug_imu();
    assert!(std::fs::File::open(sensors.imu_link()).is_ok());
}

/// The entries of directory `p`, sorted by path (the source-tree checks walk the tree in a
/// fixed order, so their messages list files the same way every run).
pub fn sorted_entries(p: &Path) -> Vec<PathBuf> {
    let mut entries: Vec<_> = std::fs::read_dir(p)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    entries
}
