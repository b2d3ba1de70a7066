//! The table-writing half of the pipeline: [`emit_table`] takes what
//! synthesis produced and builds the body, chooses between indexing by
//! model states and by quotient classes, attaches a CAN binding,
//! fingerprints, encodes and signs.

use std::path::Path;

use crate::emit::{self, EmitOptions};
use crate::ltl::Dfa;
use crate::model::Mdp;
use crate::synth::{quotient, QuantOptions, Synthesis};

use super::{PipelineError, QuotientMode};

/// The inputs of [`emit_table`] besides the model, the DFA and the synthesis.
#[derive(Debug, Clone, Copy)]
pub struct TableRequest<'r> {
    /// The model file's bytes (fingerprinted).
    pub model_bytes: &'r [u8],
    /// The formula text (fingerprinted).
    pub formula: &'r str,
    /// The constant values the model was loaded with (fingerprinted).
    pub consts: &'r [(String, String)],
    /// The probabilistic options synthesis ran with (fingerprinted).
    pub quant: &'r Option<QuantOptions>,
    /// Fail-safe, fallback order, run-time values.
    pub emit: &'r EmitOptions,
    /// When to index by quotient classes.
    pub quotient: QuotientMode,
    /// Whether the system reports quotient classes (`--quotient-map`).
    pub quotient_map: bool,
    /// A CAN binding file to compile into the table.
    pub binding: Option<&'r Path>,
    /// A secret key to sign the table with.
    pub sign: Option<&'r Path>,
    /// The security section (`--security-version`, `--product-id`); its
    /// key id is filled in by the signing. `None`: no section, the table
    /// is byte-identical to one from before the section existed.
    pub security: Option<shield_core::Security>,
}

/// A written table and what `shieldc compile` reports about it.
#[derive(Debug)]
pub struct EmittedTable {
    /// The encoded (and, if asked, signed) table.
    pub bytes: Vec<u8>,
    /// The row classes of the model states.
    pub rows: quotient::Partition,
    /// Whether the table is indexed by the classes.
    pub use_quotient: bool,
    /// Encoded size of the table by model states and by classes, both
    /// without binding and signature, when they differ.
    pub sizes: Option<(usize, usize)>,
    /// The name of the table's fail-safe action (as displayed).
    pub fail_safe: String,
    /// The table's state encoder and the sizes of the forms considered.
    pub encoder: crate::encoder::EncoderChoice,
}

/// Builds, encodes and signs the table of a synthesis, exactly as `shieldc
/// compile` writes it.
pub fn emit_table(
    mdp: &Mdp,
    dfa: &Dfa,
    syn: &Synthesis,
    req: &TableRequest<'_>,
) -> Result<EmittedTable, PipelineError> {
    let emit_opts = req.emit;
    let full = emit::build_body(mdp, dfa, syn, emit_opts, None)?;
    let rows = quotient::table_rows(mdp, syn, |s, q| {
        full.product_mask[(s as usize) * dfa.num_states as usize + q as usize]
    });
    // Fewer rows always means a smaller table: every state-sized array
    // shrinks, and the encoder maps the same valuations to fewer distinct
    // rows. The table's own encoder leads from the system's variables to
    // the classes, so nothing outside the table is needed.
    let use_quotient = match req.quotient {
        QuotientMode::Off => false,
        QuotientMode::Auto => req.quotient_map || rows.blocks < mdp.num_states,
    };
    let (mut body, encoder, other_bytes) = if use_quotient {
        let mut q = emit::build_body(mdp, dfa, syn, emit_opts, Some(&rows))?;
        let encoder = emit::attach_encoder(&mut q, mdp, Some(&rows));
        // The table by model states, with its own encoder, only for the
        // size report (without binding or signature).
        let mut full = full;
        emit::attach_encoder(&mut full, mdp, None);
        let full_bytes = emit::write_table(&full, 0)?.len();
        (q, encoder, Some(full_bytes))
    } else {
        let mut full = full;
        let encoder = emit::attach_encoder(&mut full, mdp, None);
        (full, encoder, None)
    };
    // The class-indexed table's own unbound size, before a binding is attached.
    let unbound_classes = match other_bytes {
        Some(_) => Some(emit::write_table(&body, 0)?.len()),
        None => None,
    };
    // The binding file is read once: its text is compiled here and
    // fingerprinted below.
    let mut binding_text = String::new();
    if let Some(path) = req.binding {
        let binding = crate::binding::load(path)?;
        // The encoder is attached: the binding's variables must be its own.
        let target = crate::binding::BindingTarget::from_body(&body, encoder.note.clone());
        let section = binding.compile(&target)?;
        crate::binding::attach_to_body(&mut body, section);
        binding_text = binding.src.inner().clone();
    }
    // (table by model states, table by classes), both unbound; the size of
    // an unused class table is filled in once the table by model states is
    // encoded.
    let fail_safe = body
        .action_names
        .get(body.fail_safe as usize)
        .map_or_else(|| "?".to_string(), |n| emit::display_action(n));
    let sizes = other_bytes.zip(unbound_classes);
    let options_text = format!(
        "consts={:?};quant={:?};emit={emit_opts:?};quotient={};binding={binding_text}",
        req.consts, req.quant, use_quotient
    );
    let fp = emit::fingerprint(req.model_bytes, req.formula, &options_text);
    let mut bytes = emit::write_table(&body, fp)?;
    if let Some(security) = req.security {
        bytes = shield_core::writer::with_security(&bytes, security)
            .map_err(crate::signing::SigningError::Table)?;
    }
    if let Some(key) = req.sign {
        let pair = crate::signing::read_secret(key)?;
        bytes = crate::signing::sign_table(&bytes, &pair)?;
    }
    Ok(EmittedTable {
        bytes,
        rows,
        use_quotient,
        sizes,
        fail_safe,
        encoder,
    })
}
