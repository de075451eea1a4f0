//! End-to-end tests of the gap binaries.
