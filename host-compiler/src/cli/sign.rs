//! `shieldc sign`: sign an existing table.

use std::path::PathBuf;
use std::process::ExitCode;

use host_compiler::signing;
use miette::IntoDiagnostic;

/// Arguments of `shieldc sign`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The table to sign.
    table: PathBuf,
    /// The secret key file (from `shieldc keygen`).
    #[arg(long)]
    key: PathBuf,
    /// Where to write the signed table (default: in place).
    #[arg(short, long)]
    out: Option<PathBuf>,
}

/// Runs `shieldc sign`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let table = std::fs::read(&args.table).into_diagnostic()?;
    let pair = signing::read_secret(&args.key)?;
    let signed = signing::sign_table(&table, &pair)?;
    let out = args.out.unwrap_or(args.table);
    std::fs::write(&out, &signed).into_diagnostic()?;
    println!("signed {} ({} bytes)", out.display(), signed.len());
    Ok(ExitCode::SUCCESS)
}
