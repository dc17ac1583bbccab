//! The keys the daemon publishes under: the default prefix and how a configured prefix is
//! filled in and checked, the five message keys (`Topic`), the liveliness tokens and the
//! selectors a subscriber uses. Pure string work, no zenoh: the daemon additionally has zenoh
//! parse every key before its session opens.

use crate::validate::abridged;

/// The placeholder in a configured key prefix that the vehicle id replaces.
pub const VEHICLE_PLACEHOLDER: &str = "{vehicle}";
/// The key prefix when none is configured (`publish.key_prefix`).
pub const DEFAULT_PREFIX: &str = "umv/{vehicle}/nav";
/// The vehicle id when none is configured (`vehicle`).
pub const DEFAULT_VEHICLE: &str = "umv1";
/// The longest key prefix once the vehicle id is filled in, characters: the keys stay short
/// enough for a log line and for zenoh's own limits with room to spare.
pub const MAX_PREFIX_LEN: usize = 200;
/// The last chunk of the liveliness token `{prefix}/alive`; `{prefix}/alive/<zid>` names the
/// publishing session.
pub const ALIVE: &str = "alive";

/// A configured prefix with the vehicle id filled in.
pub fn prefix(template: &str, vehicle: &str) -> String {
    template.replace(VEHICLE_PLACEHOLDER, vehicle)
}

/// The default prefix for `vehicle`: `umv/<vehicle>/nav`.
pub fn vehicle_prefix(vehicle: &str) -> String {
    prefix(DEFAULT_PREFIX, vehicle)
}

/// The default prefix of the default vehicle: `umv/umv1/nav`.
pub fn default_prefix() -> String {
    vehicle_prefix(DEFAULT_VEHICLE)
}

/// A prefix that cannot carry the daemon's keys.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PrefixError {
    #[error("{shown} ({chars} characters): must be 1-{MAX_PREFIX_LEN} characters")]
    Length { shown: String, chars: usize },
    #[error("{shown} has an empty chunk (a leading, trailing or doubled '/')")]
    EmptyChunk { shown: String },
    #[error("{shown} is not a plain zenoh key (no wildcards, no '$', '?' or '#')")]
    NotPlain { shown: String },
}

/// The prefix rule: 1 to `MAX_PREFIX_LEN` characters, no empty chunk, no wildcard and no
/// character of zenoh's selector syntax, so that the prefix and one more chunk is a plain key.
pub fn check_prefix(prefix: &str) -> Result<(), PrefixError> {
    let shown = || abridged(prefix);
    let chars = prefix.chars().count();
    if !(1..=MAX_PREFIX_LEN).contains(&chars) {
        return Err(PrefixError::Length {
            shown: shown(),
            chars,
        });
    }
    if prefix.starts_with('/') || prefix.ends_with('/') || prefix.contains("//") {
        return Err(PrefixError::EmptyChunk { shown: shown() });
    }
    if prefix.contains(['*', '$', '?', '#']) {
        return Err(PrefixError::NotPlain { shown: shown() });
    }
    Ok(())
}

/// The five message keys under the prefix, `{prefix}/<name>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topic {
    Attitude,
    GyroBias,
    Status,
    Telemetry,
    /// Heave and the sea's periods (unless `[estimator.heave] enabled = false`).
    Motion,
}

impl Topic {
    pub const ALL: [Topic; 5] = [
        Topic::Attitude,
        Topic::GyroBias,
        Topic::Status,
        Topic::Telemetry,
        Topic::Motion,
    ];

    /// The last chunk of the key.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Attitude => "attitude",
            Topic::GyroBias => "gyro_bias",
            Topic::Status => "status",
            Topic::Telemetry => "telemetry",
            Topic::Motion => "motion",
        }
    }

    /// The position in `ALL`, for tables indexed by topic.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The topic of `key` under `prefix`, or None for any other key.
    pub fn from_key(prefix: &str, key: &str) -> Option<Topic> {
        let rest = key.strip_prefix(prefix)?.strip_prefix('/')?;
        Topic::ALL.into_iter().find(|t| t.name() == rest)
    }
}

/// A liveliness token under the prefix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Token<'a> {
    /// `{prefix}/alive`: a daemon is up.
    Alive,
    /// `{prefix}/alive/<zid>`: the session that holds it.
    Id(&'a str),
}

impl<'a> Token<'a> {
    /// The token `key` is under `prefix`, or None for any other key.
    pub fn from_key(prefix: &str, key: &'a str) -> Option<Token<'a>> {
        let rest = key.strip_prefix(prefix)?.strip_prefix('/')?;
        let rest = rest.strip_prefix(ALIVE)?;
        if rest.is_empty() {
            return Some(Token::Alive);
        }
        let id = rest.strip_prefix('/').filter(|id| !id.contains('/'))?;
        Some(Token::Id(id))
    }
}

/// The keys under one prefix, spelled out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

impl Keys {
    /// The keys under `prefix` (already filled in, see [`prefix`]).
    pub fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_string(),
        }
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `{prefix}/<topic>`.
    pub fn topic(&self, t: Topic) -> String {
        format!("{}/{}", self.prefix, t.name())
    }

    /// `{prefix}/alive`.
    pub fn alive(&self) -> String {
        format!("{}/{ALIVE}", self.prefix)
    }

    /// `{prefix}/alive/<zid>`.
    pub fn alive_id(&self, zid: &str) -> String {
        format!("{}/{ALIVE}/{zid}", self.prefix)
    }

    /// `{prefix}/alive/**`: both tokens.
    pub fn alive_all(&self) -> String {
        format!("{}/{ALIVE}/**", self.prefix)
    }

    /// `{prefix}/**`: every message key (what the daemon's queryable answers).
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_keys_are_spelled_as_documented() {
        let k = Keys::new(&default_prefix());
        let names: Vec<String> = Topic::ALL.into_iter().map(|t| k.topic(t)).collect();
        assert_eq!(
            names,
            [
                "umv/umv1/nav/attitude",
                "umv/umv1/nav/gyro_bias",
                "umv/umv1/nav/status",
                "umv/umv1/nav/telemetry",
                "umv/umv1/nav/motion"
            ]
        );
        assert_eq!(k.alive(), "umv/umv1/nav/alive");
        assert_eq!(k.alive_id("ab12"), "umv/umv1/nav/alive/ab12");
        assert_eq!(k.alive_all(), "umv/umv1/nav/alive/**");
        assert_eq!(k.all(), "umv/umv1/nav/**");
        assert_eq!(vehicle_prefix("boat7"), "umv/boat7/nav");
        assert_eq!(prefix("fleet/{vehicle}", "b"), "fleet/b");
        assert_eq!(prefix("fixed/nav", "b"), "fixed/nav");
    }

    #[test]
    fn keys_map_back_to_topics_and_tokens_only_under_their_prefix() {
        let p = "umv/umv1/nav";
        for t in Topic::ALL {
            assert_eq!(Topic::from_key(p, &Keys::new(p).topic(t)), Some(t));
            assert_eq!(Topic::ALL[t.index()], t);
        }
        for other in [
            "umv/umv1/navx/attitude",
            "umv/umv1/nav/attitude/x",
            "umv/umv1/nav/alive",
            "umv/umv1/nav",
        ] {
            assert_eq!(Topic::from_key(p, other), None, "{other}");
        }
        assert_eq!(Token::from_key(p, "umv/umv1/nav/alive"), Some(Token::Alive));
        assert_eq!(
            Token::from_key(p, "umv/umv1/nav/alive/77aa"),
            Some(Token::Id("77aa"))
        );
        for other in [
            "umv/umv1/nav/alive/a/b",
            "umv/umv1/nav/alivex",
            "umv/umv1/navalive",
            "umv/umv1/nav/attitude",
        ] {
            assert_eq!(Token::from_key(p, other), None, "{other}");
        }
    }

    #[test]
    fn the_prefix_rule_names_what_is_wrong() {
        assert_eq!(check_prefix("umv/umv1/nav"), Ok(()));
        let long = "a".repeat(MAX_PREFIX_LEN + 1);
        let cases: [(&str, &str); 7] = [
            ("", "must be 1-200 characters"),
            (&long, "(201 characters): must be 1-200"),
            ("/umv/nav", "empty chunk"),
            ("umv/nav/", "empty chunk"),
            ("umv//nav", "empty chunk"),
            ("umv/*/nav", "not a plain zenoh key"),
            ("umv/$x", "not a plain zenoh key"),
        ];
        for (p, want) in cases {
            let e = check_prefix(p).unwrap_err().to_string();
            assert!(e.contains(want), "{p:?}: {e}");
        }
        let e = check_prefix(&long).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{:?}…", "a".repeat(24))), "{e}");
    }
}
