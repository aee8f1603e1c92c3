//! `sitetwin`: the one command-line interface of the system.

mod align;
mod archive;
mod bench;
mod calibrate;
mod certs;
mod cli;
mod config;
mod demo;
mod export;
mod import;
mod inspect;
mod live_foxglove;
mod ops;
mod pipeline;
mod record;
mod registration;
mod replay;
mod report;
mod scene;
mod services;
mod site_frame;
mod wire;

use clap::Parser;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    init_tracing(cli.verbose);
    // Commands that host the whole pipeline in one process size zenoh's receive pool to their sessions.
    // Puts never park the async workers (sitetwin-bus runs them on the blocking pool), so the Tokio
    // runtime keeps its default of one worker per core.
    if let Some(sessions) = cli.command.sessions_in_process() {
        sitetwin_bus::size_rx_pool(sessions);
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = runtime.block_on(cli::run(cli.command));
    finish(runtime, result)
}

/// How long the end of a run waits for work still on the runtime's blocking pool.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

/// Reports `result` and stops `runtime` without waiting past [`SHUTDOWN_GRACE`] for its blocking
/// pool: a put blocked on a lost link (reliable, congestion control Block, run there by sitetwin-bus)
/// may never return, and dropping the runtime would wait for it, keeping a finished or failed run alive.
fn finish(runtime: tokio::runtime::Runtime, result: anyhow::Result<()>) -> ExitCode {
    let code = match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    };
    runtime.shutdown_timeout(SHUTDOWN_GRACE);
    code
}

/// Logs go to stderr; `RUST_LOG` overrides the level chosen by `-v`.
fn init_tracing(verbose: u8) {
    let default = match verbose {
        0 => "warn,sitetwin=info",
        1 => "info",
        2 => "debug,zenoh=info",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_ends_though_a_blocking_task_never_returns() {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .expect("a runtime");
        // A put stuck on a dead link, as seen after a replay failed under load (the process stayed
        // alive for an hour after its error).
        runtime.spawn_blocking(|| loop {
            std::thread::park();
        });
        let started = std::time::Instant::now();
        let code = finish(runtime, Err(anyhow::anyhow!("the run failed")));
        assert_eq!(code, ExitCode::FAILURE);
        assert!(
            started.elapsed() < SHUTDOWN_GRACE * 4,
            "{:?}",
            started.elapsed()
        );
    }
}
