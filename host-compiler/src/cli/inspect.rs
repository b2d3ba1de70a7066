//! `shieldc inspect`.

use std::process::ExitCode;

/// Arguments of `shieldc inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc inspect`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc inspect` is not implemented yet"))
}
