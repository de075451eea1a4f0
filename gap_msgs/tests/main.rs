//! gap_msgs tests: interface text ↔ Rust types, and CDR bytes against PyPI `rosbags`.

#![allow(clippy::unwrap_used)] // helpers outside #[test] fns panic on purpose

mod cdr_bytes;
mod lifecycle_diagnostic_msgs;
mod msg_fields;
