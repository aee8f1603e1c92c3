//! Workspace integration tests, compiled into one binary (as ripgrep does).

mod multiprocess;
mod store_forward;
