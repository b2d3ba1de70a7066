//! The command certificate of a compiled binding: proof that the gateway
//! reads every command the shield can emit back as that same action.
//!
//! The gateway classifies a command frame by decoding the command signal
//! and looking up its bin (`CommandSpec::classify`), and it rewrites a
//! frame by inserting the emitted action's raw value (`CommandSpec::send_raw`).
//! If the value sent for one action falls into another action's bin, the
//! shield's view of what the controller proposes is wrong: with
//! `actions = ["brake", "brake", "accel"]` every "coast" command is read as
//! "brake" and forwarded, so the shield never blocks it. The table is then
//! still correct (`shieldc check` of the table alone passes), but the
//! binding switches the shield off for that action.
//!
//! [`certify_command`] decides this exactly for a compiled section, with the
//! target's own functions: no action names two bins (a bin maps to exactly
//! one action, and an action to at most one bin), and for every action the
//! shield can emit, its raw value inserted into a frame (over all-zero and
//! over all-one bytes, since the rest of the frame is the controller's)
//! decodes to the same raw value and classifies as that action.
//! `shieldc compile` refuses a binding that fails it and `shieldc check`
//! re-runs it on the table's own section.

use shield_core::binding::BindingSpec;

use super::{BindingFileError, BindingTarget};

/// One emitted action read back through the gateway's decoder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadBack {
    /// The action's name.
    pub action: String,
    /// The raw value the gateway writes for it.
    pub raw: i64,
}

/// What [`certify_command`] proved: each of these actions, sent, reads back
/// as itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommandCertificate {
    /// The actions the shield can emit, in table order.
    pub actions: Vec<ReadBack>,
    /// Number of proposal bins, each mapped to a different action.
    pub bins: usize,
}

/// Certifies the command decoding and re-encoding of `spec` for the
/// table described by `target` (see the module docs).
///
/// Errors name the first action that does not read back as itself, or the
/// action that owns two bins.
pub fn certify_command(
    spec: &BindingSpec<'_>,
    target: &BindingTarget,
) -> Result<CommandCertificate, BindingFileError> {
    let c = &spec.command;
    let name = |a: u8| {
        target
            .action_names
            .get(a as usize)
            .cloned()
            .unwrap_or_else(|| format!("#{a}"))
    };
    for (i, &a) in c.bin_action.iter().enumerate() {
        if let Some(j) = c.bin_action[..i].iter().position(|&b| b == a) {
            return Err(BindingFileError::Table(format!(
                "action `{}` owns proposal bins {j} and {i} of the command signal: an action \
                 may own one bin, or a value sent for a bin-less action is read as another",
                name(a)
            )));
        }
    }
    let k = target.action_names.len();
    let mut actions = Vec::new();
    for a in 0..k.min(u8::MAX as usize) as u8 {
        let emitted = target
            .emittable
            .as_ref()
            .is_none_or(|e| e.get(a as usize).copied().unwrap_or(true));
        if !emitted {
            continue;
        }
        let sent = c.send_raw(a);
        const LEN: usize = shield_core::binding::MAX_MESSAGE_LEN;
        for base in [[0u8; LEN], [0xFF; LEN]] {
            let mut data = base;
            c.layout.insert(&mut data, sent);
            let raw = c.layout.decode(&data);
            // A float field carries the bits; it reads as their key.
            let back = if c.layout.float {
                c.layout.extract(&data)
            } else {
                raw as u64
            };
            if back != sent {
                return Err(BindingFileError::Table(format!(
                    "the raw value sent for `{}` ({}) does not fit the command signal: it \
                     reads back as {raw}",
                    name(a),
                    sent as i64
                )));
            }
            match c.classify(&data) {
                Some(b) if b == a => {}
                Some(b) => {
                    return Err(BindingFileError::Table(format!(
                        "the value sent for `{}` (raw {raw}) is read back as `{}`: every `{}` \
                         command would be taken for `{}` and the shield could not block it",
                        name(a),
                        name(b),
                        name(a),
                        name(b)
                    )))
                }
                None => {
                    return Err(BindingFileError::Table(format!(
                        "the value sent for `{}` (raw {raw}) falls in no bin of the command \
                         signal",
                        name(a)
                    )))
                }
            }
        }
        actions.push(ReadBack {
            action: name(a),
            raw: sent as i64,
        });
    }
    Ok(CommandCertificate {
        actions,
        bins: c.bin_action.len(),
    })
}
