//! `shieldc fail-safe-record`: the fail-safe record of a table's binding
//! (`docs/firmware.md`, "Fail-safe semantics"), flashed once per vehicle
//! into the gateway's fail-safe region.

use std::path::PathBuf;
use std::process::ExitCode;

use ed25519_compact::Noise;
use host_compiler::signing;
use miette::{miette, IntoDiagnostic, WrapErr};
use shield_core::failsafe::{self, FailSafeRecord};
use shield_core::Table;

/// Arguments of `shieldc fail-safe-record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A table compiled with `--binding`.
    pub table: PathBuf,
    /// Where to write the record.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Sign the record with this secret key (from `shieldc keygen`); a
    /// gateway built with public keys refuses an unsigned record.
    #[arg(long, value_name = "KEY")]
    pub sign: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `shieldc fail-safe-record`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let bytes = std::fs::read(&args.table)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {}", args.table.display()))?;
    let table = Table::from_bytes(&bytes)
        .map_err(|e| miette!("{} is not a valid shield table: {e}", args.table.display()))?;
    let frames = failsafe::frames_for(&table).map_err(|e| miette!("{e}"))?;
    let product = table.security().map(|s| s.product_id).unwrap_or(0);
    let record = match &args.sign {
        None => failsafe::encode(&frames, product),
        Some(key) => {
            let pair = signing::read_secret(key)?;
            let id = shield_core::security::key_id(&pair.pk);
            failsafe::sign(&frames, product, id, |m| {
                let s = pair.sk.sign(m, Some(Noise::generate()));
                let mut out = [0u8; 64];
                out.copy_from_slice(s.as_ref());
                out
            })
        }
    }
    .map_err(|e| miette!("cannot encode the record: {e}"))?;
    let parsed = FailSafeRecord::parse(&record).map_err(|e| miette!("{e}"))?;
    std::fs::write(&args.output, &record)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write {}", args.output.display()))?;
    let action = table.fail_safe();
    let action_name = table
        .action_name(action)
        .map(str::to_owned)
        .unwrap_or_else(|| action.to_string());
    let list: Vec<serde_json::Value> = frames
        .iter()
        .map(|f| {
            serde_json::json!({
                "id": f.key & !(1 << 31),
                "extended": f.key >> 31 == 1,
                "len": f.len,
                "payloads": f.payloads.len(),
                "follows_counter": f.counter.is_some(),
                "first": hex(&f.payloads[0][..f.len as usize]),
            })
        })
        .collect();
    if args.json {
        let summary = serde_json::json!({
            "output": args.output.display().to_string(),
            "bytes": record.len(),
            "signed": parsed.is_signed(),
            "product_id": product,
            "fail_safe_action": action_name,
            "frames": list,
        });
        println!("{summary:#}");
    } else {
        println!(
            "wrote {} ({} bytes, {}), fail-safe action `{action_name}`",
            args.output.display(),
            record.len(),
            if parsed.is_signed() {
                "signed"
            } else {
                "unsigned"
            }
        );
        for f in &frames {
            println!(
                "  frame 0x{:x}{}: {} bytes, {} payload(s){}, first {}",
                f.key & !(1 << 31),
                if f.key >> 31 == 1 { " (extended)" } else { "" },
                f.len,
                f.payloads.len(),
                if f.counter.is_some() {
                    " picked by the replaced frame's counter"
                } else {
                    ""
                },
                hex(&f.payloads[0][..f.len as usize])
            );
        }
        println!(
            "  signals the binding does not write are raw 0 in these frames: \
             check them against the DBC, or write them with [[command.set]]"
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect::<Vec<_>>()
        .join(" ")
}
