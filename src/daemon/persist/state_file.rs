//! The warm-start state file on disk: reading it once at start, and a writer thread that
//! replaces it atomically (temporary file in the same directory, fsync, rename, fsync of the
//! directory) whenever the filter thread hands it a belief. The format and every decision
//! about a file are in `crate::state`; this module only moves bytes and counts.
//!
//! The writer is a plain thread fed by a one-slot channel: the filter thread never waits on
//! the disk (a write still in progress makes it skip that belief; the next one comes 10 s
//! later), and fsync, which can take long on an SD card, stays off the tokio workers too.
//! Write errors (read-only or full file system) are counted and logged rate-limited; they
//! never stop the daemon.

use std::fs::{self, File};
use std::io::{self, Write};
use std::os::unix::fs::DirBuilderExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::contract::messages::StateStatus;
use crate::daemon::config::Config;
use crate::daemon::input::serial::unix_now_s;
use crate::daemon::plumbing::ratelimit::RateLimit;
use crate::estimator::{BiasBelief, Estimate, Estimator, EstimatorStats};
use crate::state::{
    self, Accepted, AgeSource, ColdReason, HostClock, Installation, LoadPolicy, StateFile,
    WriteSchedule,
};

/// The file's name inside the state directory.
pub const FILE_NAME: &str = "bias-state.toml";
/// The temporary file a write goes to before the rename.
const TEMP_NAME: &str = ".bias-state.toml.tmp";
/// The largest state file read, bytes: one is about 1 KiB; anything near this is not one.
pub const MAX_STATE_BYTES: u64 = 64 * 1024;
/// Mode of a state directory this daemon creates (systemd's `StateDirectory=` creates its own).
const DIR_MODE: u32 = 0o750;

/// The path of the state file in `dir`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE_NAME)
}

/// What the host's clocks say now: the wall clock, whether the kernel holds it synchronised
/// (`adjtimex` without `STA_UNSYNC`), and this boot's id with the time since boot
/// (`CLOCK_BOOTTIME`, which counts suspend). A reading that fails is None.
pub fn host_clock() -> HostClock {
    HostClock {
        unix_s: unix_now_s(),
        synced: clock_synced(),
        boot: boot_id().zip(boot_time_s()),
    }
}

fn clock_synced() -> Option<bool> {
    // SAFETY: `tx` is a valid, zeroed `timex`; modes 0 only reads the kernel's state.
    let mut tx: libc::timex = unsafe { std::mem::zeroed() };
    let state = unsafe { libc::adjtimex(&mut tx) };
    (state >= 0).then_some(tx.status & libc::STA_UNSYNC == 0 && state != libc::TIME_ERROR)
}

/// This boot's id, read once per process (it cannot change while the process runs).
fn boot_id() -> Option<String> {
    static ID: std::sync::OnceLock<Option<String>> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        let path = Path::new("/proc/sys/kernel/random/boot_id");
        let bytes = crate::daemon::plumbing::files::read_capped(path, 64).ok()?;
        let id = String::from_utf8(bytes).ok()?.trim().to_string();
        (!id.is_empty()).then_some(id)
    })
    .clone()
}

fn boot_time_s() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the kernel to fill.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_BOOTTIME, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// Reads and judges the state file in `dir` (a missing file is `ColdReason::NoFile`).
pub fn load(
    dir: &Path,
    installation: &Installation,
    clock: &HostClock,
    policy: &LoadPolicy,
) -> Result<Accepted, ColdReason> {
    let bytes =
        match crate::daemon::plumbing::files::read_regular_capped(&path_in(dir), MAX_STATE_BYTES) {
            Ok(b) => b,
            Err(e) if e.is_not_found() => return Err(ColdReason::NoFile),
            Err(e) => return Err(ColdReason::Unreadable(e.to_string())),
        };
    let Ok(text) = String::from_utf8(bytes) else {
        return Err(ColdReason::Corrupt(state::StateFileError::Syntax(
            "not UTF-8 text".into(),
        )));
    };
    state::load(&text, installation, clock, policy)
}

/// Replaces the state file in `dir` with `text`, atomically: a reader (or a power cut) sees
/// the old file or the new one, never a part. Creates `dir` when missing.
pub fn write_atomic(dir: &Path, text: &str) -> io::Result<()> {
    fs::DirBuilder::new()
        .recursive(true)
        .mode(DIR_MODE)
        .create(dir)?;
    let temp = dir.join(TEMP_NAME);
    let mut f = crate::daemon::plumbing::files::create_fresh(&temp, 0o640)?;
    f.write_all(text.as_bytes())?;
    f.sync_all()?;
    drop(f);
    fs::rename(&temp, path_in(dir))?;
    File::open(dir)?.sync_all()
}

/// What the writer did, shared with the status message.
#[derive(Debug)]
pub struct WriterStats {
    pub writes: AtomicU64,
    pub write_errors: AtomicU64,
    /// Beliefs skipped because the previous write was still in progress.
    pub skipped: AtomicU64,
    /// Monotonic time of the last successful write (s since the daemon's epoch, f64 bits;
    /// NaN before the first).
    last_write_mono: AtomicU64,
}

impl WriterStats {
    fn new() -> Self {
        Self {
            writes: AtomicU64::new(0),
            write_errors: AtomicU64::new(0),
            skipped: AtomicU64::new(0),
            last_write_mono: AtomicU64::new(f64::NAN.to_bits()),
        }
    }

    /// Monotonic time of the last successful write, if any.
    pub fn last_write_mono_s(&self) -> Option<f64> {
        let t = f64::from_bits(self.last_write_mono.load(Ordering::Relaxed));
        t.is_finite().then_some(t)
    }
}

/// The writer thread and the channel to it.
pub struct Writer {
    dir: PathBuf,
    tx: Option<SyncSender<StateFile>>,
    handle: Option<JoinHandle<()>>,
    pub stats: Arc<WriterStats>,
}

impl Writer {
    /// Starts the writer for `dir`; `epoch` is the daemon's monotonic epoch.
    pub fn spawn(dir: PathBuf, epoch: Instant) -> io::Result<Self> {
        let (tx, rx) = mpsc::sync_channel::<StateFile>(1);
        let stats = Arc::new(WriterStats::new());
        let shared = stats.clone();
        let target = dir.clone();
        let handle = std::thread::Builder::new()
            .name("state-writer".into())
            .spawn(move || {
                let mut errors = RateLimit::default();
                for file in rx {
                    let result = file
                        .to_text()
                        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e.to_string()))
                        .and_then(|text| write_atomic(&target, &text));
                    match result {
                        Ok(()) => {
                            shared.writes.fetch_add(1, Ordering::Relaxed);
                            let t = epoch.elapsed().as_secs_f64();
                            shared.last_write_mono.store(t.to_bits(), Ordering::Relaxed);
                        }
                        Err(e) => {
                            shared.write_errors.fetch_add(1, Ordering::Relaxed);
                            if let Some(held) = errors.allow(Instant::now()) {
                                tracing::warn!(
                                    "state file {}: cannot write: {e} ({held} similar held back)",
                                    path_in(&target).display()
                                );
                            }
                        }
                    }
                }
            })?;
        Ok(Self {
            dir,
            tx: Some(tx),
            handle: Some(handle),
            stats,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Hands a record to the writer without waiting; skipped (and counted) when the previous
    /// write is still in progress.
    pub fn offer(&self, file: StateFile) {
        let Some(tx) = &self.tx else { return };
        match tx.try_send(file) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.stats.skipped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {
                self.stats.write_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Writes `last` (waiting for the writer), then stops the thread: the shutdown write.
    pub fn finish(mut self, last: Option<StateFile>) {
        if let Some(tx) = self.tx.take() {
            if let Some(f) = last {
                if tx.send(f).is_err() {
                    self.stats.write_errors.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        if let Some(h) = self.handle.take() {
            if h.join().is_err() {
                tracing::error!("state writer thread panicked");
            }
        }
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The filter thread's side of the state file: what was loaded at start, the write schedule,
/// the writer, and the `state` part of the status message.
pub struct Persistence {
    file: Option<PathBuf>,
    installation: Installation,
    schedule: WriteSchedule,
    writer: Option<Writer>,
    /// The belief to hand the estimator before its first start.
    warm: Option<BiasBelief>,
    /// The loaded file's deviation curve, for the learner's seed.
    warm_deviation: Option<crate::estimator::deviation::DeviationCurve>,
    /// The loaded file's accelerometer bias, for the navigator.
    warm_accel: Option<crate::estimator::bias_memory::AccelBelief>,
    epoch: Instant,
    status: StateStatus,
    /// `warm_start_rejected` already looked at.
    rejected_seen: u64,
}

impl Persistence {
    /// Loads the state file of `dir` (None: no state kept), logs the outcome and starts the
    /// writer. Nothing here can fail the daemon: every problem is a cold start.
    pub fn start(dir: Option<PathBuf>, cfg: &Config, epoch: Instant) -> Self {
        let installation = Installation::of(&cfg.vehicle, cfg.imu.format, &cfg.estimator);
        let policy = LoadPolicy {
            max_age_s: cfg.state.max_age_h * 3600.0,
            rw_dps_rt_s: cfg.estimator.noise.gyro_bias_rw_dps_rt_s,
            turn_on_repeatability_dps: cfg.state.turn_on_repeatability_dps,
        };
        let mut status = StateStatus {
            dir: dir.as_ref().map(|d| d.display().to_string()),
            ..StateStatus::default()
        };
        let outcome = match &dir {
            None => Err(ColdReason::NoStateDir),
            Some(d) => load(d, &installation, &host_clock(), &policy),
        };
        let file = dir.as_deref().map(path_in);
        let shown = file
            .as_ref()
            .map_or_else(String::new, |f| f.display().to_string());
        let mut warm_deviation = None;
        let mut warm_accel = None;
        let warm = match outcome {
            Ok(a) => {
                warm_deviation = a.file.deviation.filter(|c| match c.check() {
                    Ok(()) => true,
                    Err(e) => {
                        tracing::warn!(
                            "state file {shown}: its compass deviation is not used ({e}); the configured seed is"
                        );
                        false
                    }
                });
                warm_accel = a.file.accel.filter(|b| b.is_usable());
                if let Some(b) = &warm_accel {
                    tracing::info!(
                        "warm start from {shown}: accelerometer bias {:.4?} m/s², σ {:.4?} m/s²",
                        b.bias_mps2,
                        b.std_mps2
                    );
                }
                if let Some(c) = &warm_deviation {
                    tracing::info!(
                        "warm start from {shown}: compass deviation B {:.2}° C {:.2}°, lag {:.3} s",
                        c.b_deg,
                        c.c_deg,
                        c.lag_s
                    );
                }
                tracing::info!(
                    "warm start from {shown}: gyro bias {:.4?} deg/s, σ {:.4?} deg/s (written {:.0} s ago with σ {:.4?})",
                    a.belief.bias_dps,
                    a.belief.std_dps,
                    a.age_s,
                    a.file.std_dps
                );
                if a.age_from == AgeSource::Unknown {
                    tracing::warn!(
                        "state file {shown}: its date cannot be trusted (the clock was not synchronised when it was written, or is not now): taken as {:.0} h old, for the data to judge",
                        a.age_s / 3600.0
                    );
                }
                status.loaded = true;
                status.loaded_age_s = Some(a.age_s);
                status.loaded_age_from = Some(a.age_from.as_str().to_string());
                Some(a.belief)
            }
            Err(reason) => {
                match &reason {
                    ColdReason::NoStateDir => tracing::info!(
                        "no state directory ([state] dir, --state-dir or $STATE_DIRECTORY): the gyro bias is not kept across restarts"
                    ),
                    ColdReason::NoFile => {
                        tracing::info!("no state file {shown} yet: cold start")
                    }
                    r => tracing::warn!("cold start: state file {shown}: {r}"),
                }
                note_cold(&mut status, &reason);
                None
            }
        };
        let writer = dir.and_then(|d| match Writer::spawn(d, epoch) {
            Ok(w) => Some(w),
            Err(e) => {
                tracing::error!("state writer thread: {e}; the bias will not be kept");
                None
            }
        });
        Self {
            file,
            installation,
            schedule: WriteSchedule::new(cfg.state.write_interval_s),
            writer,
            warm,
            warm_deviation,
            warm_accel,
            epoch,
            status,
            rejected_seen: 0,
        }
    }

    /// The loaded belief, once: for `Estimator::warm_start` before the first frame.
    pub fn take_warm(&mut self) -> Option<BiasBelief> {
        self.warm.take()
    }

    /// The loaded deviation curve, once: for `Estimator::warm_start_deviation`.
    pub fn take_warm_deviation(&mut self) -> Option<crate::estimator::deviation::DeviationCurve> {
        self.warm_deviation.take()
    }

    /// The loaded accelerometer bias, once: for `Estimator::warm_start_accel`.
    pub fn take_warm_accel(&mut self) -> Option<crate::estimator::bias_memory::AccelBelief> {
        self.warm_accel.take()
    }

    /// After each frame with an estimate: hands the belief to the writer when due.
    pub fn on_frame(&mut self, est: &Estimator, e: &Estimate, utc_s: f64) {
        if self.writer.is_none() || !self.schedule.due(e.imu_time_s, e.converged) {
            return;
        }
        let clock = HostClock {
            unix_s: utc_s,
            ..host_clock()
        };
        if let Some(rec) = self.record(est, &clock) {
            if let Some(w) = &self.writer {
                w.offer(rec);
            }
        }
    }

    /// Notes a warm bias the estimator's first innovations rejected (logged, counted).
    pub fn on_stats(&mut self, stats: &EstimatorStats) {
        if stats.warm_start_rejected <= self.rejected_seen {
            return;
        }
        self.rejected_seen = stats.warm_start_rejected;
        // Before any re-initialisation, a rejection can only be of the file's bias.
        if self.status.loaded && stats.reinitializations == 0 {
            let shown = self
                .file
                .as_ref()
                .map_or_else(String::new, |f| f.display().to_string());
            tracing::warn!("cold start: state file {shown}: {}", ColdReason::Rejected);
            self.status.loaded = false;
            note_cold(&mut self.status, &ColdReason::Rejected);
        }
    }

    /// The `state` part of the status message at monotonic time `now_s`.
    pub fn status(&self, now_s: f64) -> StateStatus {
        let mut s = self.status.clone();
        s.clock_synced = clock_synced();
        if let Some(w) = &self.writer {
            s.writes = w.stats.writes.load(Ordering::Relaxed);
            s.write_errors = w.stats.write_errors.load(Ordering::Relaxed);
            s.last_write_age_s = w.stats.last_write_mono_s().map(|t| now_s - t);
        }
        s
    }

    /// The shutdown write (when the filter converged at some point and is healthy), then
    /// stops the writer.
    pub fn finish(mut self, est: &Estimator) {
        let Some(w) = self.writer.take() else { return };
        let last = if self.schedule.write_at_shutdown() {
            self.record(est, &host_clock())
        } else {
            None
        };
        let wanted = last.is_some();
        let path = path_in(w.dir());
        let stats = w.stats.clone();
        let before = stats.writes.load(Ordering::Relaxed);
        w.finish(last);
        if wanted && stats.writes.load(Ordering::Relaxed) > before {
            tracing::info!("state file {}: bias written at shutdown", path.display());
        }
    }

    /// What the file would say now: None while the bias is on probation (a warm or carried
    /// bias the data have not vouched for yet is not written back, so a wrong one cannot
    /// outlive its rejection in the file).
    fn record(&self, est: &Estimator, clock: &HostClock) -> Option<StateFile> {
        if est.on_probation() {
            return None;
        }
        let belief = est.bias_belief()?;
        let mut rec = StateFile::at(
            belief,
            self.installation.clone(),
            clock,
            est.imu_time_s(),
            self.epoch.elapsed().as_secs_f64(),
        );
        rec.deviation = est.deviation();
        rec.accel = est.accel_belief();
        Some(rec)
    }
}

fn note_cold(status: &mut StateStatus, reason: &ColdReason) {
    status.cold_start_reason = Some(reason.code().to_string());
    status.cold_start_detail = Some(reason.to_string());
    if reason.counts() {
        status.cold_starts += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{BiasBelief, EstimatorConfig};
    use crate::protocol::kvh::ImuFormat;

    fn record(bias: f64) -> StateFile {
        StateFile::new(
            BiasBelief {
                bias_dps: [bias; 3],
                std_dps: [0.01; 3],
            },
            Installation::of("umv1", ImuFormat::A, &EstimatorConfig::default()),
            1_700_000_000.0,
            10.0,
            12.0,
        )
    }

    fn policy() -> LoadPolicy {
        LoadPolicy {
            max_age_s: 1e12,
            rw_dps_rt_s: 0.0,
            turn_on_repeatability_dps: 0.0,
        }
    }

    #[test]
    fn atomic_write_creates_the_directory_and_replaces_the_file() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("a/b");
        let inst = Installation::of("umv1", ImuFormat::A, &EstimatorConfig::default());
        assert_eq!(
            load(&dir, &inst, &HostClock::wall(1_700_000_000.0), &policy()),
            Err(ColdReason::NoFile)
        );
        write_atomic(&dir, &record(0.1).to_text().unwrap()).unwrap();
        write_atomic(&dir, &record(0.2).to_text().unwrap()).unwrap();
        let a = load(&dir, &inst, &HostClock::wall(1_700_000_000.0), &policy()).unwrap();
        assert_eq!(a.belief.bias_dps, [0.2; 3]);
        assert!(!dir.join(TEMP_NAME).exists());
        use std::os::unix::fs::PermissionsExt;
        let mode = fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & !DIR_MODE, 0, "{mode:o}");
        fs::write(path_in(&dir), b"\xff\xfe garbage").unwrap();
        let err = load(&dir, &inst, &HostClock::wall(1_700_000_000.0), &policy()).unwrap_err();
        assert_eq!(err.code(), "corrupt", "{err}");
    }

    /// A state file that never ends (a link to /dev/zero), a huge one, or a FIFO is refused
    /// at once with what it is, never read into memory (1.1 GB RSS in a second, before).
    #[test]
    fn an_endless_huge_or_special_state_file_is_refused_unread() {
        let tmp = tempfile::tempdir().unwrap();
        let inst = Installation::of("umv1", ImuFormat::A, &EstimatorConfig::default());
        let load_here = || {
            load(
                tmp.path(),
                &inst,
                &HostClock::wall(1_700_000_000.0),
                &policy(),
            )
            .unwrap_err()
        };
        std::os::unix::fs::symlink("/dev/zero", path_in(tmp.path())).unwrap();
        let err = load_here();
        assert_eq!(err.code(), "unreadable", "{err}");
        assert!(err.to_string().contains("not a regular file"), "{err}");
        fs::remove_file(path_in(tmp.path())).unwrap();

        let mut text = record(0.1).to_text().unwrap();
        text.push_str(&format!("# {}\n", "x".repeat(MAX_STATE_BYTES as usize)));
        fs::write(path_in(tmp.path()), &text).unwrap();
        let err = load_here();
        assert_eq!(err.code(), "unreadable", "{err}");
        assert!(err.to_string().contains("larger than 64 KiB"), "{err}");
        fs::remove_file(path_in(tmp.path())).unwrap();

        let fifo =
            std::ffi::CString::new(path_in(tmp.path()).into_os_string().into_encoded_bytes())
                .unwrap();
        assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0);
        let err = load_here();
        assert!(err.to_string().contains("not a regular file"), "{err}");
    }

    /// A link placed where the temporary file will be is replaced, never written through:
    /// the file it points at keeps its text.
    #[test]
    fn a_planted_temp_link_is_not_followed() {
        let tmp = tempfile::tempdir().unwrap();
        let victim = tmp.path().join("victim");
        fs::write(&victim, b"precious").unwrap();
        let dir = tmp.path().join("state");
        fs::create_dir(&dir).unwrap();
        std::os::unix::fs::symlink(&victim, dir.join(TEMP_NAME)).unwrap();
        write_atomic(&dir, &record(0.1).to_text().unwrap()).unwrap();
        assert_eq!(fs::read(&victim).unwrap(), b"precious");
        let inst = Installation::of("umv1", ImuFormat::A, &EstimatorConfig::default());
        let a = load(&dir, &inst, &HostClock::wall(1_700_000_000.0), &policy()).unwrap();
        assert_eq!(a.belief.bias_dps, [0.1; 3]);
        assert!(fs::symlink_metadata(dir.join(TEMP_NAME)).is_err());
        // A stale temporary file from a kill mid-write does not block the next write.
        fs::write(dir.join(TEMP_NAME), b"half a fi").unwrap();
        write_atomic(&dir, &record(0.2).to_text().unwrap()).unwrap();
        let a = load(&dir, &inst, &HostClock::wall(1_700_000_000.0), &policy()).unwrap();
        assert_eq!(a.belief.bias_dps, [0.2; 3]);
    }

    #[test]
    fn writer_counts_writes_and_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let w = Writer::spawn(tmp.path().to_path_buf(), Instant::now()).unwrap();
        let stats = w.stats.clone();
        w.finish(Some(record(0.3)));
        assert_eq!(stats.writes.load(Ordering::Relaxed), 1);
        assert!(stats.last_write_mono_s().is_some());
        assert!(path_in(tmp.path()).exists());

        // A "directory" that is a file: every write fails, counted, never a panic.
        let blocked = tmp.path().join("plain-file");
        fs::write(&blocked, b"x").unwrap();
        let w = Writer::spawn(blocked, Instant::now()).unwrap();
        let stats = w.stats.clone();
        w.finish(Some(record(0.3)));
        assert_eq!(stats.writes.load(Ordering::Relaxed), 0);
        assert_eq!(stats.write_errors.load(Ordering::Relaxed), 1);
        assert!(stats.last_write_mono_s().is_none());
    }
}
