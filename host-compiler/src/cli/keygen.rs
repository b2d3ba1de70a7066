//! `shieldc keygen`: an Ed25519 key pair for signing tables.

use std::path::PathBuf;
use std::process::ExitCode;

use host_compiler::signing;
use miette::IntoDiagnostic;

/// Arguments of `shieldc keygen`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Base name of the key files: writes `NAME.secret` and `NAME.pub`.
    #[arg(short, long, default_value = "shield-key")]
    out: PathBuf,
    /// Overwrite existing key files.
    #[arg(long)]
    force: bool,
}

/// Runs `shieldc keygen`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let secret = args.out.with_extension("secret");
    let public = args.out.with_extension("pub");
    for path in [&secret, &public] {
        if path.exists() && !args.force {
            miette::bail!("{} exists; pass --force to overwrite it", path.display());
        }
    }
    let pair = signing::generate();
    write_private(&secret, &signing::secret_key_text(&pair))?;
    std::fs::write(&public, signing::public_key_text(&pair.pk)).into_diagnostic()?;
    println!(
        "wrote {} (keep it secret) and {} (build the firmware with it)",
        secret.display(),
        public.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Writes the secret key readable by its owner only (on Unix).
fn write_private(path: &std::path::Path, text: &str) -> miette::Result<()> {
    std::fs::write(path, text).into_diagnostic()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).into_diagnostic()?;
    }
    Ok(())
}
