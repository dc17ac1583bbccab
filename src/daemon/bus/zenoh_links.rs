//! The daemon's zenoh connections, looked at four times a second: how many routers (the shore router
//! across the telemetry link, a boat router) and peers the session is connected to now, and
//! how often the routers came and went. `{prefix}/status` carries it (`zenoh`), so the boat
//! can tell whether the shore router is reachable; the log says when it goes and returns.
//!
//! The look is zenoh's `SessionInfo::routers_zid` / `peers_zid`, which read the session's
//! transports without waiting on any link; it runs on a tokio task of its own, so a slow link
//! delays nothing else, and the publishing thread only reads the counters.
//!
//! At start, `without_link_settings` finds the `connect` endpoints off this host that run
//! without the telemetry link's settings (config/zenoh/vehicle-link.json5): the daemon warns
//! of each, and `status` names them, since over a slow link their samples queue for tens of
//! seconds and stay late after an outage.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use zenoh::Session;

use crate::contract::messages::ZenohStatus;

/// How often the session's connections are looked at: a returning shore router is seen
/// within this, and the last telemetry sample sent to it then (`outbox::run_publisher`).
pub const LOOK_EVERY: Duration = Duration::from_millis(250);

/// The counters, written by the watching task, read by the publishing thread.
#[derive(Debug, Default)]
pub struct LinkWatch {
    /// The remote `connect` endpoints without the link settings (fixed at start).
    without_link_settings: Vec<String>,
    routers: AtomicU64,
    peers: AtomicU64,
    router_connects: AtomicU64,
    router_losses: AtomicU64,
}

/// What a look found that changed since the one before.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RouterChange {
    /// From no router to `n`.
    Connected(u64),
    /// From some to none.
    Lost,
}

impl LinkWatch {
    /// A watch whose status names `without_link_settings`, the remote endpoints found at start.
    pub fn new(without_link_settings: Vec<String>) -> Self {
        Self {
            without_link_settings,
            ..Self::default()
        }
    }

    /// Records one look: `routers` and `peers` connected now. Says whether the session went
    /// from no router to some, or from some to none. (One writer: the watching task.)
    pub fn observe(&self, routers: u64, peers: u64) -> Option<RouterChange> {
        let before = self.routers.swap(routers, Ordering::Relaxed);
        self.peers.store(peers, Ordering::Relaxed);
        match (before, routers) {
            (0, n) if n > 0 => {
                self.router_connects.fetch_add(1, Ordering::Relaxed);
                Some(RouterChange::Connected(n))
            }
            (b, 0) if b > 0 => {
                self.router_losses.fetch_add(1, Ordering::Relaxed);
                Some(RouterChange::Lost)
            }
            _ => None,
        }
    }

    /// How many times a router came back (or first came) so far.
    pub fn router_connects(&self) -> u64 {
        self.router_connects.load(Ordering::Relaxed)
    }

    pub fn status(&self) -> ZenohStatus {
        ZenohStatus {
            routers: self.routers.load(Ordering::Relaxed),
            peers: self.peers.load(Ordering::Relaxed),
            router_connects: self.router_connects.load(Ordering::Relaxed),
            router_losses: self.router_losses.load(Ordering::Relaxed),
            connects_without_link_settings: self.without_link_settings.clone(),
        }
    }
}

/// zenoh's link lease when nothing sets it, ms: 10 s of a dead link before its queue goes.
const ZENOH_DEFAULT_LEASE_MS: u64 = 10_000;

/// A `connect` endpoint off this host, with what it lacks of the telemetry link's settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unshaped {
    pub endpoint: String,
    /// Each missing setting, said as a user would look for it.
    pub missing: Vec<&'static str>,
}

/// The `connect` endpoints of `c` that leave this host (not loopback, not a Unix socket) and
/// lack one of the telemetry link's settings: a send buffer capped for their protocol
/// (`transport/link/<tcp|tls>/so_sndbuf`), a downsampling rule applied to their protocol, or a
/// link lease shorter than zenoh's 10 s.
pub fn without_link_settings(c: &zenoh::Config) -> Vec<Unshaped> {
    let json = |key: &str| {
        c.get_json(key)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .unwrap_or(serde_json::Value::Null)
    };
    // A list, or zenoh's per-mode object of lists.
    let endpoints: Vec<String> = match json("connect/endpoints") {
        serde_json::Value::Array(a) => a
            .into_iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect(),
        serde_json::Value::Object(m) => m
            .into_values()
            .filter_map(|v| v.as_array().cloned())
            .flatten()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect(),
        _ => Vec::new(),
    };
    let lease_ms = json("transport/link/tx/lease")
        .as_u64()
        .unwrap_or(ZENOH_DEFAULT_LEASE_MS);
    let downsampling = json("downsampling");
    let downsampled = |proto: &str| {
        downsampling.as_array().is_some_and(|items| {
            items.iter().any(|item| {
                let applies = |field: &str, want: &str| match item[field].as_array() {
                    None => true,
                    Some(list) => list.iter().any(|v| v.as_str() == Some(want)),
                };
                applies("link_protocols", proto) && applies("flows", "egress")
            })
        })
    };
    let mut out = Vec::new();
    for endpoint in endpoints {
        let (proto, rest) = endpoint.split_once('/').unwrap_or(("", endpoint.as_str()));
        let addr = rest.split(['#', '?']).next().unwrap_or("");
        if is_local(proto, addr) {
            continue;
        }
        let mut missing = Vec::new();
        if matches!(proto, "tcp" | "tls")
            && json(&format!("transport/link/{proto}/so_sndbuf")).is_null()
        {
            missing.push("a capped send buffer (transport/link/<tcp|tls>/so_sndbuf)");
        }
        if !downsampled(proto) {
            missing.push("downsampling of the attitude (downsampling)");
        }
        if lease_ms >= ZENOH_DEFAULT_LEASE_MS {
            missing.push("a short link lease (transport/link/tx/lease)");
        }
        if !missing.is_empty() {
            out.push(Unshaped {
                endpoint: endpoint.clone(),
                missing,
            });
        }
    }
    out
}

/// Whether an endpoint's address stays on this host.
fn is_local(proto: &str, addr: &str) -> bool {
    if proto.starts_with("unixsock") || proto == "unixpipe" || proto == "vsock" {
        return true;
    }
    let host = match addr.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => addr.rsplit_once(':').map_or(addr, |(h, _)| h),
    };
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Looks at `session`'s connections every [`LOOK_EVERY`], logging when the routers come and
/// go, until the task is aborted (at the daemon's stop).
pub async fn watch(session: Session, links: Arc<LinkWatch>) {
    let mut tick = tokio::time::interval(LOOK_EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        let info = session.info();
        let routers: Vec<String> = info.routers_zid().await.map(|z| z.to_string()).collect();
        let peers = info.peers_zid().await.count() as u64;
        match links.observe(routers.len() as u64, peers) {
            Some(RouterChange::Connected(_)) => {
                tracing::info!("zenoh: router connected: {}", routers.join(", "));
            }
            Some(RouterChange::Lost) => {
                tracing::warn!(
                    "zenoh: no router connected any more (the shore link is down?); \
                     retrying as the zenoh configuration says"
                );
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routers_coming_and_going_are_counted_once_each_way() {
        let w = LinkWatch::default();
        assert_eq!(w.observe(0, 2), None);
        assert_eq!(w.observe(1, 2), Some(RouterChange::Connected(1)));
        assert_eq!(w.observe(2, 2), None);
        assert_eq!(w.observe(0, 1), Some(RouterChange::Lost));
        assert_eq!(w.observe(0, 1), None);
        assert_eq!(w.observe(1, 1), Some(RouterChange::Connected(1)));
        assert_eq!(
            w.status(),
            ZenohStatus {
                routers: 1,
                peers: 1,
                router_connects: 2,
                router_losses: 1,
                connects_without_link_settings: Vec::new(),
            }
        );
    }

    fn config(json5: &str) -> zenoh::Config {
        zenoh::Config::from_json5(json5).unwrap()
    }

    /// `-e tcp/shore:7447` alone (what a user tried): every setting missing, said; loopback
    /// and Unix sockets never; the committed vehicle-link file has them all for its TLS link.
    #[test]
    fn a_remote_connect_without_the_link_settings_is_found_and_a_local_one_is_not() {
        let bare = config(
            r#"{ connect: { endpoints: ["tcp/10.0.0.2:7447", "tcp/127.0.0.1:7447",
                 "tcp/[::1]:7447", "tcp/localhost:7447", "unixsock-stream//tmp/z.sock",
                 "tls/shore.example.org:7447"] } }"#,
        );
        let found = without_link_settings(&bare);
        let names: Vec<&str> = found.iter().map(|u| u.endpoint.as_str()).collect();
        assert_eq!(names, ["tcp/10.0.0.2:7447", "tls/shore.example.org:7447"]);
        assert_eq!(found[0].missing.len(), 3, "{found:?}");

        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/zenoh/vehicle-link.json5"
        ))
        .unwrap();
        let link = config(&text);
        assert_eq!(without_link_settings(&link), Vec::new());
        // The same file with its TLS endpoint swapped for plain TCP: its send buffer and
        // downsampling are the TLS link's, so that connect lacks both.
        let mut tcp = config(&text);
        tcp.insert_json5("connect/endpoints", r#"["tcp/shore.example.org:7447"]"#)
            .unwrap();
        let found = without_link_settings(&tcp);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].missing.len(), 2, "{found:?}");
        assert!(found[0].missing[0].contains("so_sndbuf"), "{found:?}");
    }
}
