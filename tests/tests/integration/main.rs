//! Workspace integration tests, compiled into one binary (as ripgrep does).

mod multiprocess;
