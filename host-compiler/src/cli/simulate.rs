//! `shieldc simulate`.

use std::process::ExitCode;

/// Arguments of `shieldc simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc simulate`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc simulate` is not implemented yet"))
}
