//! `sitetwin`: the one command-line interface of the system.

mod align;
mod archive;
mod bench;
mod cli;
mod config;
mod demo;
mod export;
mod import;
mod inspect;
mod pipeline;
mod record;
mod registration;
mod replay;
mod report;
mod services;
mod wire;

use clap::Parser;
use std::process::ExitCode;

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
    match runtime.block_on(cli::run(cli.command)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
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
