//! `shieldc keygen`.

use std::process::ExitCode;

/// Arguments of `shieldc keygen`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc keygen`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc keygen` is not implemented yet"))
}
