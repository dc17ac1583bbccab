//! The latest payload of each key with its encoding: the publishing thread sets it at each
//! put, the answering thread answers late joiners' queries from a copy of it.

use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::KeyExpr;

/// The latest payload of each key with its encoding, for late joiners.
#[derive(Default)]
pub struct Latest {
    values: Vec<(KeyExpr<'static>, ZBytes, Encoding)>,
}

impl Latest {
    pub fn set(&mut self, key: &KeyExpr<'static>, payload: ZBytes, encoding: &Encoding) {
        match self.values.iter_mut().find(|(k, _, _)| k == key) {
            Some((_, v, e)) => {
                *v = payload;
                if e != encoding {
                    *e = encoding.clone();
                }
            }
            None => self.values.push((key.clone(), payload, encoding.clone())),
        }
    }

    /// The keys, payloads and encodings matching `selector` (payloads are reference-counted,
    /// so this is a copy of a few pointers), the smallest payloads first: on a slow link (the
    /// shore's query when the vehicle comes back) one bulky value (status, about 2.4 kB) does
    /// not hold the small ones back.
    pub fn matching(&self, selector: &KeyExpr<'_>) -> Vec<(KeyExpr<'static>, ZBytes, Encoding)> {
        let mut m: Vec<_> = self
            .values
            .iter()
            .filter(|(k, _, _)| selector.intersects(k))
            .cloned()
            .collect();
        m.sort_by_key(|(_, payload, _)| payload.len());
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::keys::vehicle_prefix;
    use crate::contract::{Keys, Topic};

    #[test]
    fn latest_keeps_one_payload_per_key_and_answers_by_intersection() {
        let mut l = Latest::default();
        let keys = Keys::new(&vehicle_prefix("h1"));
        let key = |t| KeyExpr::try_from(keys.topic(t)).unwrap();
        let (a, s) = (key(Topic::Attitude), key(Topic::Status));
        let json = Encoding::APPLICATION_JSON;
        l.set(&a, ZBytes::from(b"1".to_vec()), &json);
        l.set(&s, ZBytes::from(b"2".to_vec()), &json);
        l.set(&a, ZBytes::from(b"3".to_vec()), &Encoding::TEXT_PLAIN);
        let all = l.matching(&KeyExpr::try_from(keys.all()).unwrap());
        assert_eq!(all.len(), 2);
        let att = l.matching(&KeyExpr::try_from("umv/*/nav/attitude").unwrap());
        assert_eq!(att.len(), 1);
        assert_eq!(att[0].1.to_bytes().as_ref(), b"3");
        assert_eq!(att[0].2, Encoding::TEXT_PLAIN);
        assert!(
            l.matching(&KeyExpr::try_from("umv/h2/**").unwrap())
                .is_empty()
        );
        // The smallest first.
        l.set(&s, ZBytes::from(b"22".to_vec()), &json);
        let all = l.matching(&KeyExpr::try_from(keys.all()).unwrap());
        assert_eq!((&all[0].0, &all[1].0), (&a, &s));
        l.set(&a, ZBytes::from(b"333".to_vec()), &json);
        let all = l.matching(&KeyExpr::try_from(keys.all()).unwrap());
        assert_eq!((&all[0].0, &all[1].0), (&s, &a));
    }
}
