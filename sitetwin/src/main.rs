//! `sitetwin`: the one command-line interface of the system.

mod align;
mod bench;
mod cli;
mod config;
mod demo;
mod pipeline;
mod record;
mod registration;
mod replay;
mod services;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    init_tracing(cli.verbose);
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    if matches!(cli.command, cli::Command::Demo(_)) {
        size_zenoh_rx_pool();
        // A blocking put parks its worker thread until the link has room; with one worker per core, two
        // parked producers starve the consumers that would make that room. The demo hosts a dozen services.
        builder.worker_threads(16);
    }
    let runtime = match builder.enable_all().build() {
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

/// The demo runs a dozen Zenoh sessions in one process, and zenoh's receive runtime (2 workers by default)
/// is shared by all of them. A subscriber whose bounded queue is full blocks its worker (that is the
/// backpressure to the network), so two busy consumers (hub and analytics under seven edge agents) would
/// stall every link in the process, the router's included: a deadlock. One worker per session avoids it.
/// `ZENOH_RUNTIME` set by the user wins. Called before the async runtime and any session exist.
fn size_zenoh_rx_pool() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", "(rx: (worker_threads: 16))");
    }
}
