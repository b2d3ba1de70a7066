//! `shieldc flash`.

use std::process::ExitCode;

/// Arguments of `shieldc flash`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc flash`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc flash` is not implemented yet"))
}
