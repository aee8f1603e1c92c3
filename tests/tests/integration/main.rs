//! Workspace integration tests, compiled into one binary (as ripgrep does).

mod hub_crash;
mod multiprocess;
mod security;
mod store_forward;
