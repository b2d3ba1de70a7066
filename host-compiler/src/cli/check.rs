//! `shieldc check`.

use std::process::ExitCode;

/// Arguments of `shieldc check`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc check`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc check` is not implemented yet"))
}
