//! The zenoh side: the session, publishers, liveliness tokens and queryable (`publish`), the
//! filter thread's non-blocking hand-over to the publishing thread and the answering thread for
//! late joiners (`outbox`), the latest value of each key (`latest`), and the session's routers
//! and peers (`zenoh_links`).

pub mod latest;
pub mod outbox;
pub mod publish;
pub mod zenoh_links;
