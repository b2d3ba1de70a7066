//! `shieldc explain`.

use std::process::ExitCode;

/// Arguments of `shieldc explain`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc explain`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc explain` is not implemented yet"))
}
