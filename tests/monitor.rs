//! `attituded monitor` against the built daemon on pty sensors: the live screen on a
//! pseudo-terminal (fields and numbers shown, q quits at once, the terminal mode restored),
//! `--once` on a pipe (the daemon's id from its data and its token), `--once` with no
//! daemon, and the demo's printed monitor command finding the demo. The monitor facing
//! forgeries is in `ownership`.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::fd::AsFd;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use attituded::stream::pty::Pty;
use attituded::tools::sim::SimConfig;
use nix::sys::termios::{self, InputFlags, LocalFlags, OutputFlags, SetArg};

use crate::fixture::{
    Daemon, Sensors, Subscriber, config_for, feed_in_background, free_port, simulate,
};

use crate::fixture::keys;

/// A daemon on fresh sensors, both ports open, `duration_s` of simulated trial being fed at
/// `speed`× in the background.
fn rig(
    duration_s: f64,
    speed: f64,
) -> (
    Sensors,
    Daemon,
    u16,
    std::thread::JoinHandle<attituded::stream::feeder::FeedStats>,
) {
    let sensors = Sensors::new();
    let port = free_port();
    let daemon = Daemon::start(&config_for(&sensors, port), sensors.dir.path());
    let sub = Subscriber::new(port, &keys().all());
    sub.wait_ports_open();
    let (chunks, _) = simulate(SimConfig {
        seed: 3,
        duration_s,
        ..SimConfig::default()
    });
    let feeder = feed_in_background(
        chunks,
        sensors.imu.as_ref().unwrap(),
        &sensors.compass,
        &sensors.gnss,
        speed,
    );
    (sensors, daemon, port, feeder)
}

fn monitor(port: u16) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_attituded"));
    c.args([
        "monitor",
        "-e",
        &format!("tcp/127.0.0.1:{port}"),
        "--no-multicast-scouting",
    ])
    .env_remove("NO_COLOR")
    .env_remove("RUST_LOG");
    c
}

/// The text of the last screen drawn (after the last cursor-home), escapes and CRs removed.
pub(crate) fn last_frame(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let frame = text.rsplit("\x1b[H").next().unwrap_or("");
    strip_escapes(frame).replace('\r', "")
}

fn strip_escapes(s: &str) -> String {
    let mut out = String::new();
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c == '\x1b' {
            if chars.next() == Some('[') {
                for c in chars.by_ref() {
                    if ('\x40'..='\x7e').contains(&c) {
                        break;
                    }
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

fn line<'a>(screen: &'a str, start: &str) -> Result<&'a str, String> {
    screen
        .lines()
        .find(|l| l.starts_with(start))
        .ok_or_else(|| format!("no line starting {start:?}"))
}

fn num(tok: Option<&str>) -> Result<f64, String> {
    let t = tok.ok_or("missing number")?;
    t.parse::<f64>().map_err(|e| format!("{t:?}: {e}"))
}

/// What a screen of a running, fed daemon must show.
fn screen_is_live(s: &str) -> Result<(), String> {
    if !s.contains("daemon: alive") {
        return Err("daemon not alive".into());
    }
    for (angle, rate, bias) in [
        ("roll", "p", "b_r"),
        ("pitch", "q", "b_p"),
        ("yaw", "r", "b_y"),
    ] {
        let t: Vec<&str> = line(s, angle)?.split_whitespace().collect();
        num(t.get(1).copied())?;
        num(t.get(2).copied())?;
        if t.get(3) != Some(&rate) || t.get(5) != Some(&bias) {
            return Err(format!("{angle} row: {t:?}"));
        }
        num(t.get(4).copied())?;
        num(t.get(6).copied())?;
        num(t.get(7).copied())?;
    }
    let att = line(s, "ATTITUDE")?;
    if !att.contains("s ago") || att.contains("STALE") {
        return Err(format!("attitude age: {att}"));
    }
    line(s, "GYRO BIAS")?;
    line(s, "STATUS")?;
    let imu: Vec<&str> = line(s, "imu ")?.split_whitespace().collect();
    if imu.get(1) != Some(&"open") || num(imu.get(2).copied())? <= 0.0 {
        return Err(format!("imu row: {imu:?}"));
    }
    let count: Vec<&str> = line(s, "attitude ")?.split_whitespace().collect();
    if num(count.get(1).copied())? < 10.0 {
        return Err(format!("attitude count: {count:?}"));
    }
    Ok(())
}

/// Kills the child if a test fails half-way.
pub(crate) struct Reap(pub(crate) Option<Child>);

impl Drop for Reap {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The live monitor on a pseudo-terminal made a terminal as a shell would have it, its screen
/// collected as it draws.
pub(crate) struct LiveMonitor {
    pub(crate) pty: Pty,
    pub(crate) slave: File,
    /// The terminal's modes before the monitor ran.
    pub(crate) cooked: termios::Termios,
    pub(crate) screen: Arc<Mutex<Vec<u8>>>,
    pub(crate) child: Reap,
}

impl LiveMonitor {
    pub(crate) fn start(mut cmd: Command) -> Self {
        let pty = Pty::open().unwrap();
        let slave: File = OpenOptions::new()
            .read(true)
            .write(true)
            .open(pty.path())
            .unwrap();
        // Pty::open leaves the slave raw; make it a terminal as a shell would have it.
        let mut cooked = termios::tcgetattr(slave.as_fd()).unwrap();
        cooked.local_flags |=
            LocalFlags::ICANON | LocalFlags::ECHO | LocalFlags::ISIG | LocalFlags::IEXTEN;
        cooked.output_flags |= OutputFlags::OPOST | OutputFlags::ONLCR;
        cooked.input_flags |= InputFlags::ICRNL;
        termios::tcsetattr(slave.as_fd(), SetArg::TCSANOW, &cooked).unwrap();

        let screen: Arc<Mutex<Vec<u8>>> = Arc::default();
        let mut master = pty.master().try_clone().unwrap();
        let sink = screen.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            while let Ok(n) = master.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        });
        let child = cmd
            .stdin(Stdio::from(slave.try_clone().unwrap()))
            .stdout(Stdio::from(slave.try_clone().unwrap()))
            .stderr(Stdio::from(slave.try_clone().unwrap()))
            .spawn()
            .unwrap();
        Self {
            pty,
            slave,
            cooked,
            screen,
            child: Reap(Some(child)),
        }
    }

    /// The last screen drawn, as text.
    pub(crate) fn frame(&self) -> String {
        last_frame(&self.screen.lock().unwrap())
    }

    /// Waits until `check` passes on the last screen; the last verdict and that screen.
    pub(crate) fn wait_for(
        &self,
        timeout: Duration,
        check: impl Fn(&str) -> Result<(), String>,
    ) -> (Result<(), String>, String) {
        let t0 = Instant::now();
        let mut verdict = Err("no screen yet".to_string());
        while t0.elapsed() < timeout {
            verdict = check(&self.frame());
            if verdict.is_ok() {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        (verdict, self.frame())
    }
}

#[test]
fn live_screen_on_a_terminal_quits_on_q_and_restores_the_terminal() {
    let (_sensors, _daemon, port, _feeder) = rig(20.0, 4.0);
    let m = LiveMonitor::start(monitor(port));
    let (verdict, frame) = m.wait_for(Duration::from_secs(15), screen_is_live);
    let LiveMonitor {
        pty,
        slave,
        cooked,
        screen,
        mut child,
    } = m;
    if let Err(e) = verdict {
        panic!("{e}; last screen:\n{frame}");
    }
    println!("{frame}");
    // Raw mode while it runs: no echo, keys one at a time.
    let during = termios::tcgetattr(slave.as_fd()).unwrap();
    assert!(
        !during
            .local_flags
            .intersects(LocalFlags::ICANON | LocalFlags::ECHO)
    );

    pty.master().write_all(b"q").unwrap();
    let t_q = Instant::now();
    let status = loop {
        if let Some(st) = child.0.as_mut().unwrap().try_wait().unwrap() {
            break st;
        }
        assert!(
            t_q.elapsed() < Duration::from_secs(1),
            "monitor still running 1 s after q"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    child.0 = None;
    assert!(status.success(), "{status}");
    let after = termios::tcgetattr(slave.as_fd()).unwrap();
    assert_eq!(
        after.local_flags, cooked.local_flags,
        "local modes not restored"
    );
    assert_eq!(after.input_flags, cooked.input_flags);
    assert_eq!(after.output_flags, cooked.output_flags);
    // What the monitor wrote last reaches the master when the kernel's flip-buffer work has
    // run, which a loaded machine can delay: wait for it rather than a fixed time.
    let tail = || {
        let bytes = screen.lock().unwrap().clone();
        String::from_utf8_lossy(&bytes[bytes.len().saturating_sub(64)..]).to_string()
    };
    let t_exit = Instant::now();
    while !tail().ends_with("\x1b[?25h\r\n") && t_exit.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    // "\r\n": the terminal's own output processing (ONLCR) was on for the last write; a
    // bare "\n" means something put the pty in raw mode behind the monitor's back.
    let tail = tail();
    assert!(
        tail.ends_with("\x1b[?25h\r\n"),
        "cursor and newline at exit: {tail:?}"
    );
}

#[test]
fn once_prints_one_plain_snapshot_on_a_pipe() {
    // Fed at real time for longer than the test lasts: the attitude is current.
    let (_sensors, _daemon, port, _feeder) = rig(30.0, 1.0);
    let sub = Subscriber::new(port, &keys().topic(attituded::contract::Topic::Attitude));
    sub.wait_for(Duration::from_secs(10), "a live attitude", |m| {
        !m.is_empty()
    });
    let t0 = Instant::now();
    let out = monitor(port)
        .arg("--once")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        t0.elapsed() < Duration::from_secs(4),
        "took {:?}",
        t0.elapsed()
    );
    assert!(!text.contains('\x1b'), "escapes on a pipe:\n{text}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("ERROR"), "{err}");
    assert!(
        text.contains(keys().prefix()) && text.contains("daemon: alive"),
        "{text}"
    );
    // Who it hears: the daemon's id, in its data and in its token; nothing unverified.
    let from = line(&text, "from").unwrap();
    assert!(from.ends_with(" (token and data)"), "{from}");
    assert!(!text.contains("unverified"), "{text}");
    // The latest values came from the daemon's queryable at once.
    for start in ["ATTITUDE", "GYRO BIAS", "STATUS"] {
        let l = line(&text, start).unwrap();
        assert!(l.contains("s ago"), "{l}");
    }
    let roll: Vec<&str> = line(&text, "roll").unwrap().split_whitespace().collect();
    num(roll.get(1).copied()).unwrap();
    let imu: Vec<&str> = line(&text, "imu ").unwrap().split_whitespace().collect();
    assert!(num(imu.get(2).copied()).unwrap() >= 1000.0, "{imu:?}");
    // The attitude is current: no STALE mark.
    assert!(
        !line(&text, "ATTITUDE").unwrap().contains("STALE"),
        "{text}"
    );
}

/// 12 s after the IMU died the daemon's queryable still answers with its last attitude: the
/// snapshot marks it STALE by its own stamp and the exit is 3, which a script can test.
#[test]
fn once_marks_an_attitude_from_before_the_imu_went_silent_stale_and_exits_3() {
    let (_sensors, _daemon, port, feeder) = rig(10.0, 5.0);
    feeder.join().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let out = monitor(port)
        .arg("--once")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}\n{text}");
    assert!(text.contains("daemon: alive"), "{text}");
    let att = line(&text, "ATTITUDE").unwrap();
    let age: Vec<&str> = att.split("STALE ").collect();
    assert_eq!(age.len(), 2, "{att}");
    let age = num(age[1].split_whitespace().next()).unwrap();
    assert!(age >= 3.0, "{att}");
    assert!(err.contains("the attitude is STALE (the last is"), "{err}");
    // The session is closed without zenoh's error about the daemon's key-expression ids.
    assert!(!err.contains("ERROR"), "{err}");
}

#[test]
fn once_without_a_daemon_says_so_and_fails() {
    let out = monitor(free_port())
        .args(["--once", "--timeout", "1"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nothing on umv/umv1/nav/** within 1.0 s"),
        "{err}"
    );
}

/// The command the demo prints for watching it finds it: run as printed (plus `--once`), it
/// shows the demo's daemon alive. The demo is given a free port here (the default, 7447, may
/// be another test's); the monitor's default endpoint being the daemon's default listen is a
/// unit test in src/cli.rs.
#[test]
fn the_monitor_command_the_demo_prints_finds_the_demo() {
    use std::io::BufRead;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let link_dir = tempfile::tempdir().unwrap();
    let demo = Command::new(env!("CARGO_BIN_EXE_attituded"))
        .args(["demo", "--duration", "10", "--speed", "1", "-l", &endpoint])
        .arg("--link-dir")
        .arg(link_dir.path())
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut demo = Reap(Some(demo));
    let stdout = demo.0.as_mut().unwrap().stdout.take().unwrap();
    let lines: Arc<Mutex<Vec<String>>> = Arc::default();
    let (sink, (tx, rx)) = (lines.clone(), std::sync::mpsc::channel::<String>());
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if let Some(cmd) = line.strip_prefix("watch it from another terminal: ") {
                let _ = tx.send(cmd.to_string());
            }
            sink.lock().unwrap().push(line);
        }
    });
    let cmd = rx
        .recv_timeout(Duration::from_secs(20))
        .unwrap_or_else(|_| panic!("no monitor command; demo said {:?}", lines.lock().unwrap()));
    let words: Vec<&str> = cmd.split_whitespace().collect();
    assert_eq!(words[1..], ["monitor", "-e", endpoint.as_str()], "{cmd}");
    assert!(words[0].ends_with("attituded"), "{cmd}");
    let out = Command::new(env!("CARGO_BIN_EXE_attituded"))
        .args(&words[1..])
        .args(["--once", "--timeout", "15"])
        .env_remove("RUST_LOG")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(keys().prefix()) && text.contains("daemon: alive"),
        "{text}"
    );
    // The demo's summary describes the run, not the silence after the feed ended.
    let status = demo.0.as_mut().unwrap().wait().unwrap();
    demo.0 = None;
    assert!(status.success(), "{status}");
    let lines = lines.lock().unwrap().join("\n");
    assert!(!lines.contains("last status"), "{lines}");
    let fed = lines
        .lines()
        .find(|l| l.starts_with("status as the feed ended: "))
        .unwrap_or_else(|| panic!("{lines}"));
    // At real time nothing degrades the run; the ports go silent, and the health with them,
    // only after the feed's end.
    assert!(!fed.contains("degraded"), "{fed}");
    assert!(lines.contains("health over the run: "), "{lines}");
}
