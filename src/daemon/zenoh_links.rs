//! The daemon's zenoh connections, looked at once a second: how many routers (the shore router
//! across the telemetry link, a boat router) and peers the session is connected to now, and
//! how often the routers came and went. `{prefix}/status` carries it (`zenoh`), so the boat
//! can tell whether the shore router is reachable; the log says when it goes and returns.
//!
//! The look is zenoh's `SessionInfo::routers_zid` / `peers_zid`, which read the session's
//! transports without waiting on any link; it runs on a tokio task of its own, so a slow link
//! delays nothing else, and the publishing thread only reads the counters.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use zenoh::Session;

use crate::contract::messages::ZenohStatus;

/// How often the session's connections are looked at.
pub const LOOK_EVERY: Duration = Duration::from_secs(1);

/// The counters, written by the watching task, read by the publishing thread.
#[derive(Debug, Default)]
pub struct LinkWatch {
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

    pub fn status(&self) -> ZenohStatus {
        ZenohStatus {
            routers: self.routers.load(Ordering::Relaxed),
            peers: self.peers.load(Ordering::Relaxed),
            router_connects: self.router_connects.load(Ordering::Relaxed),
            router_losses: self.router_losses.load(Ordering::Relaxed),
        }
    }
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
            }
        );
    }
}
