//! The one integration-test binary of gap_executor (one link, many areas).

mod support;

mod executor_semantics;
mod bundle_stdio;
mod trace_layout;
mod validation;
mod cli_run_graph;
