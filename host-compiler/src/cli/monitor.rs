//! `shieldc monitor`.

use std::process::ExitCode;

/// Arguments of `shieldc monitor`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc monitor`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc monitor` is not implemented yet"))
}
