//! `shieldc inspect`: what a table holds.

use host_compiler::names::display;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use miette::{miette, IntoDiagnostic, WrapErr};
use shield_core::binding::BindingSpec;
use shield_core::{Table, MASK_LOSING, MASK_UNKNOWN};

/// Arguments of `shieldc inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The table file.
    pub table: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// The model's initial abstract state(s), for `initial_winning` (a table
    /// does not record them); comma separated.
    #[arg(long, value_delimiter = ',')]
    pub initial: Vec<u32>,
    /// Verify the table's signature with this public key (from `shieldc
    /// keygen`); without it a signature is reported as not verified.
    #[arg(long, value_name = "KEY")]
    pub public_key: Option<PathBuf>,
}

/// Runs `shieldc inspect`.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let bytes = std::fs::read(&args.table)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {}", args.table.display()))?;
    let table = Table::from_bytes(&bytes)
        .map_err(|e| miette!("{} is not a valid shield table: {e}", args.table.display()))?;
    let b = table.body();
    let (s_n, q_n) = (table.num_states(), table.dfa_states());
    let (mut product, mut winning, mut pairs) = (0u64, 0u64, 0u64);
    for s in 0..s_n {
        for q in 0..q_n {
            let id = table.mask_id(s, q);
            if id != MASK_UNKNOWN {
                product += 1;
            }
            if id > MASK_LOSING {
                winning += 1;
                pairs += table.allowed_in(s, q).len() as u64;
            }
        }
    }
    if let Some(&s0) = args.initial.iter().find(|&&s0| s0 >= s_n) {
        return Err(miette!(
            "--initial {s0} is out of range: the table has {s_n} model states (0..{})",
            s_n.saturating_sub(1)
        ));
    }
    let signature = signature_status(&table, args.public_key.as_deref())?;
    let binding = binding_summary(&table);
    let initial_winning = if args.initial.is_empty() {
        serde_json::Value::Null
    } else {
        args.initial
            .iter()
            .all(|&s0| {
                table
                    .dfa_step(b.dfa_initial, s0)
                    .is_some_and(|q| table.mask_id(s0, q) > MASK_LOSING)
            })
            .into()
    };
    let enc = table.encoder();
    let form = match enc.map {
        shield_core::EncoderMap::Identity => "identity",
        shield_core::EncoderMap::Dense { .. } => "dense",
        shield_core::EncoderMap::Diagram { .. } => "diagram",
    };
    let variables: Vec<serde_json::Value> = enc
        .variables()
        .map(|(n, lo, hi)| serde_json::json!({"name": n, "lo": lo, "hi": hi}))
        .collect();
    let h = table.header();
    let v = serde_json::json!({
        "rows": s_n,
        "encoder": {
            "form": form,
            "bytes": enc.map_bytes(),
            "variables": variables,
            "valuations": enc.valuations(),
        },
        "format_version": h.version,
        "fingerprint": format!("{:016x}", h.fingerprint),
        "compiler_version": format!("{}.{}.{}", h.compiler_version.0, h.compiler_version.1, h.compiler_version.2),
        "model_states": s_n,
        "dfa_states": q_n,
        "letter_classes": b.num_classes,
        "product_states": product,
        "winning_states": winning,
        "winning_pairs": pairs,
        "actions": b.action_names.iter().collect::<Vec<_>>(),
        "fail_safe": table.action_name(table.fail_safe()),
        "masks": b.masks.len() / 4,
        "bytes": bytes.len(),
        "initial_winning": initial_winning,
        "quantitative": b.quant.as_ref().map(|q| serde_json::json!({"horizon": q.horizon})),
        "signed": table.signature().is_some(),
        "signature": signature.code(),
        "signature_key": match &signature {
            Signature::Verified(p) => Some(p.display().to_string()),
            _ => None,
        },
        "security": table.security().map(|s| host_compiler::signing::security_json(&s)),
        "binding": binding,
    });
    if args.json {
        println!("{v}");
    } else {
        println!("format version   {}", h.version);
        println!("fingerprint      {:016x}", h.fingerprint);
        println!("rows             {s_n} (model states or their classes)");
        let vars: Vec<String> = enc
            .variables()
            .map(|(n, lo, hi)| format!("{} [{lo}..{hi}]", display(n)))
            .collect();
        println!("variables        {}", vars.join(", "));
        println!(
            "encoder          {form}, {} B ({} valuations -> {s_n} rows)",
            enc.map_bytes(),
            enc.valuations()
                .map_or("> 2^64".to_string(), |v| v.to_string())
        );
        println!("DFA states       {q_n}");
        println!("product states   {product} (reachable at compile time)");
        println!("winning states   {winning}");
        println!("winning pairs    {pairs}");
        // Names come from whatever tool wrote the table: a control
        // character or an ANSI escape is shown escaped, never sent to the
        // terminal (`host_compiler::names`).
        let actions: Vec<_> = b.action_names.iter().map(|a| display(a)).collect();
        println!("actions          {}", actions.join(", "));
        println!(
            "fail-safe        {}",
            display(table.action_name(table.fail_safe()).unwrap_or("?"))
        );
        println!("masks            {}", b.masks.len() / 4);
        println!("bytes            {}", bytes.len());
        if let Some(q) = &b.quant {
            println!(
                "values           per action, horizon {}",
                if q.horizon == 0 {
                    "unbounded".to_string()
                } else {
                    q.horizon.to_string()
                }
            );
        }
        if !args.initial.is_empty() {
            println!("initial winning  {initial_winning}");
        }
        println!("signature        {}", signature.text());
        println!(
            "security         {}",
            table.security().map_or_else(
                || "none (security version 0, no key id, any product)".to_string(),
                |s| host_compiler::signing::security_text(&s)
            )
        );
        println!("binding          {binding}");
    }
    if let Signature::Bad(why) = signature {
        return Err(miette!("BAD signature: {why}"));
    }
    Ok(ExitCode::SUCCESS)
}

/// What `inspect` established about the signature. Without a key
/// nothing is claimed about a signature beyond its presence.
enum Signature {
    /// No signature trailer.
    None,
    /// A trailer, not checked (no `--public-key`).
    NotVerified,
    /// Verifies with the key file.
    Verified(PathBuf),
    /// Does not verify with the key file, or the table is unsigned although
    /// a key was given: why.
    Bad(String),
}

impl Signature {
    /// The JSON value of `"signature"`.
    fn code(&self) -> &'static str {
        match self {
            Signature::None => "none",
            Signature::NotVerified => "not verified",
            Signature::Verified(_) => "verified",
            Signature::Bad(_) => "BAD",
        }
    }

    /// The text line.
    fn text(&self) -> String {
        match self {
            Signature::None => "none (unsigned)".to_string(),
            Signature::NotVerified => {
                "present (Ed25519), not verified: give --public-key FILE to verify it".to_string()
            }
            Signature::Verified(p) => format!("verified with {}", p.display()),
            Signature::Bad(why) => format!("BAD: {why}"),
        }
    }
}

/// Whether the table is signed and, with a public key, whether the
/// signature verifies with it.
fn signature_status(table: &Table<'_>, key: Option<&Path>) -> miette::Result<Signature> {
    let Some(path) = key else {
        return Ok(if table.signature().is_some() {
            Signature::NotVerified
        } else {
            Signature::None
        });
    };
    let public = host_compiler::signing::read_public(path)?;
    if table.signature().is_none() {
        return Ok(Signature::Bad(format!(
            "the table is not signed (--public-key {} given)",
            path.display()
        )));
    }
    Ok(match table.verify_signature(&public) {
        Ok(()) => Signature::Verified(path.to_path_buf()),
        Err(e) => {
            // Name a key id mismatch: the usual cause after a key rotation.
            let id = shield_core::security::key_id(&public);
            let names = match table.security() {
                Some(s) if s.key_id != id => format!(
                    "; the table names key id {}, {} has key id {}",
                    host_compiler::signing::key_id_text(s.key_id),
                    path.display(),
                    host_compiler::signing::key_id_text(id)
                ),
                _ => String::new(),
            };
            Signature::Bad(format!(
                "the signature does not verify with {}: {e}{names}",
                path.display()
            ))
        }
    })
}

/// A one-line summary of the table's CAN binding section.
fn binding_summary(table: &Table<'_>) -> String {
    let Some(section) = table.body().binding else {
        return "none".to_string();
    };
    match BindingSpec::from_bytes(section) {
        Ok(spec) => {
            let ids: Vec<String> = spec
                .messages
                .iter()
                .map(|m| format!("0x{:x}", m.key & 0x1fff_ffff))
                .collect();
            format!(
                "{} message(s) ({}), {} signal(s), {} variable(s) ({} valuations) into the encoder, command in message {}",
                spec.messages.len(),
                ids.join(", "),
                spec.signals.len(),
                spec.variables.len(),
                spec.num_valuations(),
                ids.get(spec.command.message as usize).map_or("?", String::as_str)
            )
        }
        Err(e) => format!("{} bytes, invalid: {e}", section.len()),
    }
}
