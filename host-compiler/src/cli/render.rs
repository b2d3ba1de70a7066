//! `shieldc render`.

use std::process::ExitCode;

/// Arguments of `shieldc render`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `shieldc render`.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`shieldc render` is not implemented yet"))
}
