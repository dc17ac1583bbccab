//! `[zenoh]`: the session's mode and endpoints, and the zenoh configuration the daemon opens
//! its session with (`zenoh_config`: a JSON5 file first, the section's keys on top), which
//! the configuration's check also builds, so that zenoh's own refusals name the daemon's key.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use zenoh::Config as ZConfig;

use super::{DEFAULT_LISTEN, Refusal};
use crate::validate::abridged;

/// A `[zenoh]` value zenoh refuses, named by the daemon's dotted key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("config: key `{key}`: {reason}")]
pub struct ZenohConfigError {
    pub key: &'static str,
    pub reason: String,
}

/// Zenoh session mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZenohMode {
    #[default]
    Peer,
    Client,
    Router,
}

impl ZenohMode {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
            Self::Router => "router",
        }
    }
}

/// `[zenoh]`. Without a `config_file`, these are what zenoh gets, so none of zenoh's own
/// defaults (listen on every interface, multicast scouting on) applies. With one, `mode` and
/// `listen` left at their defaults are the file's (`zenoh_config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohSection {
    pub mode: ZenohMode,
    /// Endpoints to listen on, e.g. "tcp/0.0.0.0:7447" (every interface).
    pub listen: Vec<String>,
    /// Endpoints to connect to, e.g. "tcp/192.168.1.10:7447".
    pub connect: Vec<String>,
    /// Multicast scouting; applied over a `config_file` too (None: the file's, or zenoh's
    /// default, on; only the monitor leaves it so, with a file).
    pub multicast_scouting: Option<bool>,
    /// A zenoh JSON5 configuration file (TLS, ACL, downsampling); the keys above override it.
    pub config_file: Option<PathBuf>,
}

impl Default for ZenohSection {
    fn default() -> Self {
        Self {
            mode: ZenohMode::Peer,
            listen: vec![DEFAULT_LISTEN.to_string()],
            connect: Vec::new(),
            multicast_scouting: Some(false),
            config_file: None,
        }
    }
}

/// zenoh's key for the number of batches the attitude's priority may queue on a link.
pub const ATTITUDE_QUEUE_KEY: &str = "transport/link/tx/queue/size/interactive_high";
/// The daemon's value for it: zenoh's most (its default is 2). Batches are allocated when a
/// burst first needs them, 64 KiB each.
pub const ATTITUDE_QUEUE_BATCHES: usize = 16;

/// Builds the zenoh configuration from `[zenoh]` (a JSON5 file first, the keys on top).
pub fn zenoh_config(z: &ZenohSection) -> Result<ZConfig, ZenohConfigError> {
    let mut c = match &z.config_file {
        Some(p) => {
            let refused = |reason: String| ZenohConfigError {
                key: "zenoh.config_file",
                reason: format!("{}: {reason}", p.display()),
            };
            let bytes = crate::daemon::plumbing::files::read_capped(p, super::MAX_BYTES)
                .map_err(|e| refused(e.to_string()))?;
            let text = String::from_utf8(bytes).map_err(|_| refused("not UTF-8 text".into()))?;
            ZConfig::from_json5(&text)
                .map_err(|e| refused(first_line(&e.to_string()).to_string()))?
        }
        None => ZConfig::default(),
    };
    // Whether the file (if any) sets `listen` to anything but zenoh's own default.
    let zenohs_listen = |c: &ZConfig| c.get_json("listen/endpoints").ok();
    let file_listens = zenohs_listen(&c) != zenohs_listen(&ZConfig::default());
    let queue = |c: &ZConfig| c.get_json(ATTITUDE_QUEUE_KEY).ok();
    let file_sizes_queue = queue(&c) != queue(&ZConfig::default());
    let mut set = |ours: &'static str, theirs: &str, json: String| {
        c.insert_json5(theirs, &json).map_err(|e| ZenohConfigError {
            key: ours,
            reason: format!(
                "zenoh refuses {theirs} = {json}: {}",
                first_line(&e.to_string())
            ),
        })
    };
    let quote = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    // Without a zenoh file every key is set, so that none of zenoh's own defaults applies (a
    // peer would listen on every interface and scout). With one, `mode` and `listen` left at
    // their defaults are the file's, unless the file leaves `listen` at zenoh's default too;
    // `multicast_scouting` always applies (off unless asked for).
    let defaults = ZenohSection::default();
    let ours = |differs: bool| z.config_file.is_none() || differs;
    if ours(z.mode != defaults.mode) {
        set("zenoh.mode", "mode", format!("\"{}\"", z.mode.as_str()))?;
    }
    // An empty list listens on nothing.
    if ours(z.listen != defaults.listen) || !file_listens {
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
    // The attitude's queue (express: one batch a message) holds zenoh's 2 batches unless the
    // file says otherwise: a burst of attitudes (a chunk of frames read at once, a replay)
    // would otherwise lose all but two of them behind a 1 ms stall of zenoh's tx task.
    if !file_sizes_queue {
        set(
            "zenoh.config_file",
            ATTITUDE_QUEUE_KEY,
            ATTITUDE_QUEUE_BATCHES.to_string(),
        )?;
    }
    Ok(c)
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or(s).trim()
}

impl ZenohSection {
    /// At most 32 endpoints each way, each one zenoh parses over TCP or TLS; a non-empty config file; and the configuration zenoh itself accepts.
    pub(super) fn check(&self) -> Result<(), Refusal> {
        let bad = |key: &str, reason: String| (key.to_string(), reason);
        for (k, list) in [
            ("zenoh.listen", &self.listen),
            ("zenoh.connect", &self.connect),
        ] {
            if list.len() > 32 {
                return Err(bad(k, format!("{} endpoints: at most 32", list.len())));
            }
            for e in list.iter() {
                validate_endpoint(e).map_err(|reason| bad(k, reason))?;
            }
        }
        if let Some(p) = &self.config_file {
            if p.as_os_str().is_empty() {
                return Err(bad("zenoh.config_file", "must not be empty".into()));
            }
        }
        // The zenoh configuration as the session will get it: reads and parses the zenoh
        // file, and has zenoh check every value set on top of it.
        zenoh_config(self).map_err(|e| bad(e.key, e.reason))?;
        Ok(())
    }
}

/// Endpoint protocols this build of zenoh carries.
const ENDPOINT_PROTOCOLS: [&str; 2] = ["tcp", "tls"];

/// An endpoint zenoh can use: its own syntax, a protocol of this build, and for the IP
/// protocols a `host:port` with a port in 0-65535 (zenoh parses the address only when the
/// session opens).
fn validate_endpoint(e: &str) -> Result<(), String> {
    let shown = abridged(e);
    let ep: zenoh::config::EndPoint = e.parse().map_err(|err| {
        format!("{shown} is not a zenoh endpoint (like \"tcp/127.0.0.1:7447\"): {err}")
    })?;
    let proto = ep.protocol();
    if !ENDPOINT_PROTOCOLS.contains(&proto.as_str()) {
        return Err(format!(
            "{shown}: protocol {:?} is not built in (use {})",
            proto.as_str(),
            ENDPOINT_PROTOCOLS.join(" or ")
        ));
    }
    let addr = ep.address();
    let (host, port) = addr
        .as_str()
        .rsplit_once(':')
        .ok_or_else(|| format!("{shown}: the address must be host:port"))?;
    if host.is_empty() || host == "[]" {
        return Err(format!("{shown}: the address must be host:port (no host)"));
    }
    if port.parse::<u16>().is_err() {
        return Err(format!("{shown}: port {port} is not 0-65535"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::config::Config;

    /// With no configuration at all: loopback only, no multicast scouting, whatever zenoh's
    /// own defaults are (a peer would listen on every interface and scout).
    #[test]
    fn the_defaults_are_loopback_only_without_scouting() {
        let z = zenoh_config(&Config::default().zenoh).unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&z.get_json("listen/endpoints").unwrap()).unwrap();
        assert_eq!(listen, vec![DEFAULT_LISTEN.to_string()]);
        for e in &listen {
            assert!(e.starts_with("tcp/127.0.0.1:"), "{e}");
            assert!(!e.contains("0.0.0.0") && !e.contains("[::]"), "{e}");
        }
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(z.get_json("mode").unwrap(), "\"peer\"");
        let connect: Vec<String> =
            serde_json::from_str(&z.get_json("connect/endpoints").unwrap()).unwrap();
        assert!(connect.is_empty(), "{connect:?}");
        assert_eq!(
            z.get_json(ATTITUDE_QUEUE_KEY).unwrap(),
            ATTITUDE_QUEUE_BATCHES.to_string()
        );
    }

    /// With a zenoh file, `mode` and `listen` left at their defaults are the file's (unless
    /// the file leaves `listen` to zenoh's every-interface default); scouting stays off unless
    /// `[zenoh]` turns it on.
    #[test]
    fn a_zenoh_file_keeps_what_the_section_leaves_at_its_default() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zenoh.json5");
        std::fs::write(
            &path,
            r#"{ mode: "client", listen: { endpoints: ["tcp/127.0.0.1:9999"] },
                 scouting: { multicast: { enabled: true } } }"#,
        )
        .unwrap();
        let mut section = ZenohSection {
            config_file: Some(path),
            ..ZenohSection::default()
        };
        let z = zenoh_config(&section).unwrap();
        assert_eq!(z.get_json("mode").unwrap(), "\"client\"");
        assert!(z.get_json("listen/endpoints").unwrap().contains("9999"));
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(
            z.get_json(ATTITUDE_QUEUE_KEY).unwrap(),
            "16",
            "a file silent on the queue gets ours"
        );
        let sized = dir.path().join("sized.json5");
        std::fs::write(
            &sized,
            "{ transport: { link: { tx: { queue: { size: { interactive_high: 4 } } } } } }",
        )
        .unwrap();
        let z = zenoh_config(&ZenohSection {
            config_file: Some(sized),
            ..ZenohSection::default()
        })
        .unwrap();
        assert_eq!(
            z.get_json(ATTITUDE_QUEUE_KEY).unwrap(),
            "4",
            "the file's own size is kept"
        );
        section.listen = vec!["tcp/127.0.0.1:8888".into()];
        section.multicast_scouting = Some(true);
        section.mode = ZenohMode::Router;
        let z = zenoh_config(&section).unwrap();
        assert_eq!(z.get_json("mode").unwrap(), "\"router\"");
        assert!(z.get_json("listen/endpoints").unwrap().contains("8888"));
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "true");
        // A file that says nothing of listen gets ours, never zenoh's every-interface default.
        let bare = dir.path().join("bare.json5");
        std::fs::write(&bare, "{ }").unwrap();
        let z = zenoh_config(&ZenohSection {
            config_file: Some(bare),
            ..ZenohSection::default()
        })
        .unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&z.get_json("listen/endpoints").unwrap()).unwrap();
        assert_eq!(listen, [DEFAULT_LISTEN]);
        // No file: an empty list listens on nothing (never zenoh's every-interface default).
        let none = ZenohSection {
            listen: Vec::new(),
            ..ZenohSection::default()
        };
        let z = zenoh_config(&none).unwrap();
        assert_eq!(z.get_json("listen/endpoints").unwrap(), "[]");
    }
}
