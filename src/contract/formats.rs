//! The formats `[publish] formats` chooses by name: a registry above the encoder seam
//! (`encode`) and the formats that implement it (`json`), so that neither imports the other
//! both ways.

use super::encode::Encoder;
use super::json;

/// The format called `name`, or None for a name no format has.
pub fn by_name(name: &str) -> Option<Box<dyn Encoder>> {
    match name {
        json::NAME => Some(Box::new(json::Json)),
        _ => None,
    }
}

/// The names [`by_name`] knows, for an error message.
pub const FORMATS: [&str; 1] = [json::NAME];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_format_is_found_by_its_name() {
        for name in FORMATS {
            let e = by_name(name).unwrap();
            assert_eq!(e.name(), name);
        }
        assert!(by_name("nmea0183").is_none());
    }
}
