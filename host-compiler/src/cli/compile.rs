//! `shieldc compile`.

use std::process::ExitCode;

/// Arguments of `shieldc compile`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc compile`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc compile` is not implemented yet"))
}
