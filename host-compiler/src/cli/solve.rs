//! `shieldc solve`.

use std::process::ExitCode;

/// Arguments of `shieldc solve`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc solve`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc solve` is not implemented yet"))
}
