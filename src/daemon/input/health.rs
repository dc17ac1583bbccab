//! Port health shared between a serial task (which opens, reads and loses the port) and the
//! filter thread (which reports it in `status`). The port's state is the contract's
//! `PortState`.

use std::sync::Mutex;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};

pub use crate::contract::messages::PortState;

#[derive(Debug)]
pub struct PortHealth {
    pub name: &'static str,
    pub path: String,
    state: AtomicU8,
    pub opens: AtomicU64,
    pub losses: AtomicU64,
    pub bytes: AtomicU64,
    last_error: Mutex<String>,
}

impl PortHealth {
    pub fn new(name: &'static str, path: String) -> Self {
        Self {
            name,
            path,
            state: AtomicU8::new(0),
            opens: AtomicU64::new(0),
            losses: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            last_error: Mutex::new(String::new()),
        }
    }

    pub fn state(&self) -> PortState {
        match self.state.load(Ordering::Relaxed) {
            1 => PortState::Open,
            2 => PortState::Lost,
            3 => PortState::Off,
            _ => PortState::Opening,
        }
    }

    pub fn set_open(&self) {
        self.opens.fetch_add(1, Ordering::Relaxed);
        self.state.store(1, Ordering::Relaxed);
    }

    /// The stream is not configured (`gnss.source = "none"`): nothing reads it.
    pub fn set_off(&self) {
        self.state.store(3, Ordering::Relaxed);
    }

    pub fn set_lost(&self, why: &str) {
        self.losses.fetch_add(1, Ordering::Relaxed);
        self.state.store(2, Ordering::Relaxed);
        if let Ok(mut e) = self.last_error.lock() {
            *e = why.to_string();
        }
    }

    /// Records a failed open attempt without counting a loss.
    pub fn set_error(&self, why: &str) {
        if let Ok(mut e) = self.last_error.lock() {
            *e = why.to_string();
        }
    }

    pub fn last_error(&self) -> String {
        self.last_error
            .lock()
            .map(|e| e.clone())
            .unwrap_or_default()
    }
}
