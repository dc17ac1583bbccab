//! The JSON format, the daemon's native output: each message as one JSON object on
//! `{prefix}/<topic>`, field names as in `messages.rs`. Also the decoder `attituded monitor`
//! reads them with.

use super::encode::{Delivery, EncodeError, Encoder, Message, OutKey, Put};
use super::keys::{Keys, Topic};

/// The format's configured name.
pub const NAME: &str = "json";
/// Its media type (zenoh's `Encoding::APPLICATION_JSON`).
pub const MEDIA_TYPE: &str = "application/json";

/// JSON on every topic.
#[derive(Clone, Copy, Debug, Default)]
pub struct Json;

impl Encoder for Json {
    fn name(&self) -> &'static str {
        NAME
    }

    /// One key per topic, slot = the topic's index.
    fn keys(&self, keys: &Keys) -> Vec<OutKey> {
        Topic::ALL
            .into_iter()
            .map(|topic| OutKey {
                key: keys.topic(topic),
                media_type: MEDIA_TYPE,
                topic,
                delivery: Delivery::Topic,
            })
            .collect()
    }

    fn encode(&mut self, msg: &Message, out: &mut Vec<Put>) -> Result<(), EncodeError> {
        let bytes = match msg {
            Message::Attitude(m) => serde_json::to_vec(m),
            Message::GyroBias(m) => serde_json::to_vec(m),
            Message::Status(m) => serde_json::to_vec(m),
            Message::Telemetry(m) => serde_json::to_vec(m),
            Message::Motion(m) => serde_json::to_vec(m),
        };
        let payload = bytes.map_err(|e| EncodeError {
            format: NAME,
            topic: msg.topic().name(),
            reason: e.to_string(),
        })?;
        out.push(Put {
            slot: msg.topic().index(),
            payload,
            attachment: None,
        });
        Ok(())
    }
}

/// A JSON payload of `topic`, decoded; fields this build does not know are ignored.
pub fn decode(topic: Topic, payload: &[u8]) -> Result<Message, serde_json::Error> {
    Ok(match topic {
        Topic::Attitude => Message::Attitude(serde_json::from_slice(payload)?),
        Topic::GyroBias => Message::GyroBias(serde_json::from_slice(payload)?),
        Topic::Status => Message::Status(Box::new(serde_json::from_slice(payload)?)),
        Topic::Telemetry => Message::Telemetry(serde_json::from_slice(payload)?),
        Topic::Motion => Message::Motion(Box::new(serde_json::from_slice(payload)?)),
    })
}
