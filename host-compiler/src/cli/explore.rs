//! `shieldc explore`.

use std::process::ExitCode;

/// Arguments of `shieldc explore`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc explore`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc explore` is not implemented yet"))
}
