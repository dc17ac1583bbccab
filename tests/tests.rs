//! The one integration-test binary; a module per area.
//!
//! - `accuracy`: the default trial replayed through the estimator, against the source report's
//!   0.05 deg/s target (docs/source-report.md);
//! - `faults`: damaged byte streams and silent sensors;
//! - `heave`: real-time heave and its period on a sweep of heave seas, against the truth;
//! - `ins`: the inertial navigator against the report's filter on the same bytes: a compass
//!   with deviation and lag, and nothing described;
//! - `gnss`: GNSS aiding offline (aided against unaided, an outage), the daemon on an NMEA pty
//!   with garbage, and a real gpsd fed by `gpsfake` that dies and comes back;
//! - `gpsd_corpus`: a subset of gpsd's own regression logs through the GNSS and compass
//!   readers, against gpsd's decode of them (tests/data/gpsd-corpus/);
//! - `cli`: the `simulate` and `replay` subcommands of the built binary;
//! - `declination`: a magnetic compass declined by the receiver's stated variation, else by
//!   WMM2025 at its position, else not, said in the status and the log;
//! - `daemon`: the built daemon on pty sensors with a zenoh subscriber (`fixture` has the rig);
//! - `keelson`: the daemon's Keelson profile read by the real `keelson` Python SDK
//!   (`tests/clients/keelson_sub.py`) against the JSON attitude;
//! - `notify`: systemd's READY=1 / WATCHDOG=1 protocol against a socket the test owns;
//! - `peers`: a querier on a stalled link does not stall the filter or other subscribers;
//! - `read_timing`: how far host read timing (a compass line tied to a frame somewhere in a
//!   read) moves the estimates, offline at 1× and 5×: the bounds the 1×-vs-5× daemon test uses;
//! - `record`: a recorded run replayed offline (identical) and through ptys; a recording on a
//!   full tmpfs that resumes when space returns;
//! - `mcap`: a demo run's recorded MCAP and `attituded export`'s, read by Foxglove's `mcap`
//!   package against the capture replayed offline;
//! - `monitor`: `attituded monitor` against that daemon, on a pseudo-terminal and a pipe;
//! - `link`: the TLS telemetry link (config/zenoh): ACL, credentials, downsampling;
//! - `bad_link`: the TLS link through that emulator at 32 kbit/s, cut and back: what the shore
//!   sees, how soon, and that the boat does not notice;
//! - `link_emulator`: a relay that makes loopback a slow, laggy, dropping link, and its own tests;
//! - `ownership`: the boat router whose ACL lets only the daemon publish on its prefix, an
//!   outsider's forgeries refused (and let through without the ACL), the monitor flagging them;
//! - `ros2`: sensor_msgs/msg/Imu as rmw_zenoh carries it, read by eclipse-zenoh and rosbags;
//! - `report`: the `report` subcommand's figure (SVG/PNG) and its series;
//! - `sources`: two instruments on the compass port: one used, the other counted, compared and
//!   taken over when the first stops;
//! - `seas`: seas beyond the source report's (rough beam sea at 100-1000 Hz) without a re-initialisation;
//! - `warm_start`: the state file across a `kill -9` and restart; corrupt and
//!   other-installation files give a counted cold start;
//! - `stall`: the daemon stopped (SIGSTOP) for seconds while the sensors overflow their
//!   buffers: IMU time, the frames lost and the attitude afterwards;
//! - `sweep`: the sea-state sweep harness on its short grid;
//! - `outputs`: NMEA 0183, TSS1 and Signal K out, read by real clients (Signal K's NMEA
//!   parser, pynmea2, the nmea crate, a signalk-server); `real_clients` installs them;
//! - `layers`: the import rule of the layers, checked on the source.
//! - `references`: nothing refers outside the repository; every `docs/….md` named exists.

mod accuracy;
mod bad_link;
mod cli;
mod common;
mod daemon;
mod declination;
mod faults;
mod fixture;
mod gnss;
mod gpsd_corpus;
mod heave;
mod ins;
mod keelson;
mod layers;
mod link;
mod link_emulator;
mod mcap;
mod monitor;
mod notify;
mod outputs;
mod ownership;
mod peers;
mod read_timing;
mod real_clients;
mod record;
mod references;
mod report;
mod ros2;
mod seas;
mod sources;
mod stall;
mod stalling_proxy;
mod sweep;
mod warm_start;
