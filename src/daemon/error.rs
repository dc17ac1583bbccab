//! Why the service stopped with an error, and the text of a thread's panic.

use std::any::Any;

use crate::stream::Port;

use super::bus;

/// Why the service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Zenoh(#[from] bus::publish::ZenohError),
    #[error("cannot start the {thread} thread: {source}")]
    Spawn {
        thread: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A thread of the service panicked; `payload` is what it panicked with.
    #[error("{thread} thread panicked: {payload}")]
    Panicked {
        thread: &'static str,
        payload: String,
    },
    /// A serial task panicked (`why` has the payload), or ended before the service was told
    /// to stop: its stream was not read from then on.
    #[error("{port} serial task {why}")]
    SerialTask { port: Port, why: String },
}

impl DaemonError {
    /// A configuration error found while applying the configuration (exit code 2).
    pub fn is_config(&self) -> bool {
        matches!(self, Self::Zenoh(z) if z.is_config())
    }
}

/// The text of a panic's payload (`panic!` gives a `&str` or a `String`).
pub fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(a payload that is not text)".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_payload_is_kept_as_text() {
        let s = std::panic::catch_unwind(|| panic!("static text")).unwrap_err();
        assert_eq!(panic_text(&*s), "static text");
        let n = 7;
        let f = std::panic::catch_unwind(|| panic!("formatted {n}")).unwrap_err();
        assert_eq!(panic_text(&*f), "formatted 7");
        let other = std::panic::catch_unwind(|| std::panic::panic_any(42u8)).unwrap_err();
        assert_eq!(panic_text(&*other), "(a payload that is not text)");
    }
}
