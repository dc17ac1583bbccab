//! The wire contract, in one place: the keys the daemon publishes under (`keys`: the default
//! prefix, the prefix rule, the five message keys and the liveliness tokens), the typed
//! messages and their enum words (`messages`), and the output seam (`encode`: the daemon's
//! outputs as one `Message`, and `Encoder`, one output format; `json` is the native one;
//! `formats` finds one by its name).
//! The publisher, `attituded monitor`, the demo, the benches and the tests take key names and
//! message shapes from here and never spell them. No zenoh and no I/O here, so it builds
//! without the `daemon` feature. What it says is documented for users in docs/interface.md.

pub mod encode;
pub mod formats;
pub mod json;
pub mod keys;
pub mod messages;

pub use encode::{EncodeError, Encoder, Message};
pub use keys::{Keys, Topic};
