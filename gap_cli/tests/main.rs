//! End-to-end and repository-level tests of gap.

mod architecture;
mod run;
