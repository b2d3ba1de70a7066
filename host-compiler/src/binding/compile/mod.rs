//! Compiling a binding file into the table's binding section.
//!
//! Everything physical is resolved here, on the host: DBC signal names
//! become layouts, physical thresholds become raw thresholds, DBC factors
//! and offsets are folded into fixed-point affine maps, representative
//! command values become raw values, and the binding's variables are
//! checked against the table's state encoder (same names) and put in the
//! encoder's order, so that the gateway's values feed the encoder directly.
//! The target then works on raw integers only.

mod commands;
mod messages;
mod protection;
mod signals;
mod variables;

use commands::SendError;
use signals::*;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use miette::NamedSource;
use nalgebra::{DMatrix, DVector};
use shield_core::binding::{
    AffineSpec, BindingSpec, ByteOrder, ChecksumKind, ChecksumSpec, CommandSpec, CounterMode,
    CounterSpec, Layout, MessageSpec, SignalSpec, Source, Transport, VariableSpec, AFFINE_DIM,
    AFFINE_FRAC, BINDING_VERSION, MAX_AFFINE_MAPS, MAX_BLOCKED, MAX_COMMAND_SETS, MAX_MESSAGES,
    MAX_SIGNALS, MAX_THRESHOLDS, MAX_VARIABLES, OPT_PASS_UNKNOWN, OPT_RESET_ON_RECOVERY,
};
use toml::Spanned;

use super::catalog::{self, Protocol};
use super::dbc::Dbc;
use super::error::BindingFileError;
use super::file::{
    BindingFile, BlockedMessage, FieldDecl, FieldSignal, OnRecovery, SignalRef, TransportDecl,
    UnknownFrames, VariableDecl,
};
use shield_core::writer::{OwnedBody, OwnedEncoder};

/// What a binding is compiled against: the table's actions and the
/// variables of its state encoder.
#[derive(Debug, Clone, Default)]
pub struct BindingTarget {
    /// The table's action names, in table order.
    pub action_names: Vec<String>,
    /// The variables of the table's state encoder, `(name, lo, hi)` in the
    /// encoder's order. The binding must bind exactly these (by name); its
    /// compiled variables are put in this order, so that the gateway's
    /// values go straight into the encoder (`Table::row_of`).
    pub variables: Vec<(String, i32, i32)>,
    /// Why the encoder's variables are not the model's, when they are not
    /// (the encoder's note, e.g. a model without valuations has the one
    /// variable `state`): shown with a variable mismatch.
    pub variables_note: Option<String>,
    /// Which actions the shield can ever emit (allowed somewhere, or the
    /// fail-safe); `send` may omit the others (such as PRISM's unlabelled
    /// action when no state has it). `None`: every action needs a value.
    pub emittable: Option<Vec<bool>>,
}

impl BindingTarget {
    /// The target for an existing table: its actions and its encoder's
    /// variables.
    pub fn from_table(table: &shield_core::Table<'_>) -> Self {
        BindingTarget {
            action_names: (0..table.num_actions() as u8)
                .map(|a| table.action_name(a).unwrap_or("").to_owned())
                .collect(),
            variables: table
                .encoder()
                .variables()
                .map(|(n, lo, hi)| (n.to_owned(), lo, hi))
                .collect(),
            variables_note: None,
            emittable: Some(emittable(
                table
                    .body()
                    .masks
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
                table.fail_safe() as u32,
                table.num_actions() as usize,
            )),
        }
    }

    /// The target for a body being built by `shieldc compile`, before its
    /// binding is attached (its encoder already is; `note`: why the
    /// encoder's variables are what they are, if not the model's).
    pub fn from_body(body: &OwnedBody, note: Option<String>) -> Self {
        let encoder = body
            .encoder
            .clone()
            .unwrap_or_else(|| OwnedEncoder::identity(body.num_states));
        BindingTarget {
            action_names: body.action_names.clone(),
            variables: encoder.variables,
            variables_note: note,
            emittable: Some(emittable(
                body.masks.iter().copied(),
                body.fail_safe,
                body.action_names.len(),
            )),
        }
    }
}

/// Actions in some mask, plus the fail-safe.
fn emittable(masks: impl Iterator<Item = u32>, fail_safe: u32, k: usize) -> Vec<bool> {
    let all = masks.fold(0u32, |a, m| a | m) | (1u32 << (fail_safe & 31));
    (0..k).map(|a| a < 32 && (all >> a) & 1 == 1).collect()
}

/// A parsed binding file with its DBC, ready to compile.
#[derive(Debug, Clone)]
pub struct LoadedBinding {
    /// The parsed file.
    pub file: BindingFile,
    /// The file's text, for diagnostics.
    pub src: Arc<NamedSource<String>>,
    /// The DBC named by the file.
    pub dbc: Option<Dbc>,
}

/// Reads a binding file and the DBC file it names.
pub fn load(path: &Path) -> Result<LoadedBinding, BindingFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| BindingFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse(&path.display().to_string(), text, &base)
}

/// Parses binding text; a `dbc = "..."` path is resolved against `base_dir`.
pub fn parse(name: &str, text: String, base_dir: &Path) -> Result<LoadedBinding, BindingFileError> {
    let src = Arc::new(NamedSource::new(name, text));
    let file: BindingFile = toml::from_str(src.inner()).map_err(|e| BindingFileError::Invalid {
        message: format!("invalid binding file: {}", e.message()),
        span: e.span().map(Into::into),
        label: "here".into(),
        src: src.clone(),
        help: None,
    })?;
    let can = file
        .transport
        .as_ref()
        .is_none_or(|t| *t.get_ref() == TransportDecl::Can);
    let dbc = match &file.dbc {
        // A drone binding naming a DBC is refused with a span when it is
        // compiled; the file is not read.
        Some(p) if can => {
            let path: PathBuf = base_dir.join(p.get_ref());
            Some(Dbc::load(&path)?)
        }
        _ => None,
    };
    Ok(LoadedBinding { file, src, dbc })
}

/// Reads and compiles a binding file into the postcard section bytes that go
/// into the table body's `binding` field.
pub fn compile_binding(path: &Path, target: &BindingTarget) -> Result<Vec<u8>, BindingFileError> {
    load(path)?.compile(target)
}

/// A resolved signal: where it is and how to scale it.
#[derive(Debug, Clone, Copy)]
struct Resolved {
    message: u8,
    layout: Layout,
    factor: f64,
    offset: f64,
}

/// Working state of one compilation.
struct Compiler<'b> {
    b: &'b LoadedBinding,
    /// The message catalogue of a MAVLink or DroneCAN binding (`None` on
    /// CAN, whose messages come from the DBC or the file).
    catalog: Option<(Protocol, Vec<catalog::Message>)>,
    messages: Vec<MessageSpec>,
    /// Where each message of `messages` comes from (same index).
    origins: Vec<Origin>,
    signals: Vec<SignalSpec>,
}

/// Where the binding file names a message: its `[[message]]` entry, and
/// the first place that pulled it in (for diagnostics).
#[derive(Debug, Clone, Default)]
struct Origin {
    /// Index of the message's `[[message]]` entry, if it has one.
    decl: Option<usize>,
    /// The span of that entry's `name`/`id`, or of the first signal
    /// reference into the message.
    at: Option<Range<usize>>,
}

impl LoadedBinding {
    fn err(
        &self,
        span: Option<Range<usize>>,
        message: impl Into<String>,
        label: &str,
        help: Option<String>,
    ) -> BindingFileError {
        BindingFileError::Invalid {
            message: message.into(),
            src: self.src.clone(),
            span: span.map(Into::into),
            label: label.into(),
            help,
        }
    }

    /// Compiles the binding for `target` into the section bytes.
    pub fn compile(&self, target: &BindingTarget) -> Result<Vec<u8>, BindingFileError> {
        let transport = self.transport();
        let catalog = match transport {
            Transport::Can => None,
            Transport::Mavlink => Some((Protocol::Mavlink, catalog::mavlink())),
            Transport::DroneCan => Some((Protocol::DroneCan, catalog::dronecan())),
        };
        let spec_parts = Compiler {
            b: self,
            catalog,
            messages: Vec::new(),
            origins: Vec::new(),
            signals: Vec::new(),
        }
        .run(target)?;
        let Parts {
            blocked,
            options,
            messages,
            signals,
            variables,
            affine,
            thresholds,
            command_message,
            command_layout,
            command_descending,
            command_thresholds,
            bin_action,
            send,
            sets,
            set_send,
        } = spec_parts;
        let le_i64 = |v: &[i64]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let thresholds = le_i64(&thresholds);
        let command_thresholds = le_i64(&command_thresholds);
        let send = le_i64(&send);
        let set_send = le_i64(&set_send);
        let spec = BindingSpec {
            version: BINDING_VERSION,
            options,
            messages: heapless::Vec::from_slice(&messages)
                .map_err(|_| self.capacity("messages", MAX_MESSAGES))?,
            signals: heapless::Vec::from_slice(&signals)
                .map_err(|_| self.capacity("signals", MAX_SIGNALS))?,
            variables: heapless::Vec::from_slice(&variables)
                .map_err(|_| self.capacity("variables", MAX_VARIABLES))?,
            affine: heapless::Vec::from_slice(&affine)
                .map_err(|_| self.capacity("affine maps", MAX_AFFINE_MAPS))?,
            thresholds: &thresholds,
            command: CommandSpec {
                message: command_message,
                layout: command_layout,
                descending: command_descending,
                thresholds: &command_thresholds,
                bin_action: heapless::Vec::from_slice(&bin_action)
                    .map_err(|_| self.capacity("command bins", 32))?,
                send: &send,
                sets: heapless::Vec::from_slice(&sets)
                    .map_err(|_| self.capacity("command sets", MAX_COMMAND_SETS))?,
                set_send: &set_send,
            },
            transport,
            blocked: heapless::Vec::from_slice(&blocked)
                .map_err(|_| self.capacity("blocked messages", MAX_BLOCKED))?,
        };
        spec.validate_for(target.variables.len(), target.action_names.len() as u32)
            .map_err(BindingFileError::Section)?;
        // The checks in `command` refuse aliasing with a span; the
        // certificate re-proves it on the section as the gateway reads it.
        super::certify::certify_command(&spec, target)?;
        let bytes =
            postcard::to_stdvec(&spec).map_err(|e| BindingFileError::Table(e.to_string()))?;
        Ok(bytes)
    }

    /// The file's transport (CAN unless it says otherwise).
    fn transport(&self) -> Transport {
        match self.file.transport.as_ref().map(|t| *t.get_ref()) {
            None | Some(TransportDecl::Can) => Transport::Can,
            Some(TransportDecl::Mavlink) => Transport::Mavlink,
            Some(TransportDecl::Dronecan) => Transport::DroneCan,
        }
    }

    fn capacity(&self, what: &str, max: usize) -> BindingFileError {
        self.err(
            None,
            format!("the binding has more {what} than the runtime holds (at most {max})"),
            "",
            None,
        )
    }
}

/// The pieces of a [`BindingSpec`] in owned form.
struct Parts {
    blocked: Vec<u32>,
    options: u8,
    messages: Vec<MessageSpec>,
    signals: Vec<SignalSpec>,
    variables: Vec<VariableSpec>,
    affine: Vec<AffineSpec>,
    thresholds: Vec<i64>,
    command_message: u8,
    command_layout: Layout,
    command_descending: bool,
    command_thresholds: Vec<i64>,
    bin_action: Vec<u8>,
    send: Vec<i64>,
    sets: Vec<Layout>,
    /// `sets.len()` raw values per action, action-major.
    set_send: Vec<i64>,
}

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

impl<'b> Compiler<'b> {
    pub(super) fn err(
        &self,
        span: Option<Range<usize>>,
        message: impl Into<String>,
        label: &str,
        help: Option<String>,
    ) -> BindingFileError {
        self.b.err(span, message, label, help)
    }

    pub(super) fn dbc_for(&self, at: Option<Range<usize>>) -> Result<&'b Dbc, BindingFileError> {
        self.b.dbc.as_ref().ok_or_else(|| {
            self.err(
                at,
                "a signal name needs a DBC file",
                "named here",
                Some(
                    "add `dbc = \"path/to/file.dbc\"` at the top, or define the signal inline"
                        .into(),
                ),
            )
        })
    }

    pub(super) fn run(mut self, target: &BindingTarget) -> Result<Parts, BindingFileError> {
        let f = &self.b.file;
        if let Some(v) = &f.version {
            if *v.get_ref() != 1 {
                return Err(self.err(
                    span(v),
                    format!("unsupported binding file version {}", v.get_ref()),
                    "here",
                    Some("this shieldc reads version 1".into()),
                ));
            }
        }
        let mut options = 0u8;
        if f.unknown_frames
            .as_ref()
            .map(|u| *u.get_ref())
            .unwrap_or(UnknownFrames::Pass)
            == UnknownFrames::Pass
        {
            options |= OPT_PASS_UNKNOWN;
        }
        if f.on_recovery.as_ref().map(|u| *u.get_ref()) == Some(OnRecovery::Reset) {
            options |= OPT_RESET_ON_RECOVERY;
        }
        self.drone_transport_checks()?;
        self.messages()?;

        // Affine maps.
        let mut affine = Vec::new();
        for (mi, a) in f.affine.iter().enumerate() {
            if f.affine[..mi]
                .iter()
                .any(|o| o.name.get_ref() == a.name.get_ref())
            {
                return Err(self.err(
                    span(&a.name),
                    format!("affine map `{}` is defined twice", a.name.get_ref()),
                    "again here",
                    None,
                ));
            }
            let inputs = a.signals.get_ref();
            let n = inputs.len();
            if n == 0 || n > AFFINE_DIM {
                return Err(self.err(
                    span(&a.signals),
                    format!("an affine map has 1 to {AFFINE_DIM} input signals"),
                    "here",
                    None,
                ));
            }
            let rows = a.matrix.get_ref();
            if rows.is_empty() || rows.len() > AFFINE_DIM || rows.iter().any(|r| r.len() != n) {
                return Err(self.err(span(&a.matrix), format!("the matrix must have 1 to {AFFINE_DIM} rows of {n} coefficients (one per input signal)"), "here", None));
            }
            let offset = match &a.offset {
                Some(o) if o.get_ref().len() != rows.len() => {
                    return Err(self.err(
                        span(o),
                        format!("one offset per matrix row ({}) is needed", rows.len()),
                        "here",
                        None,
                    ));
                }
                Some(o) => o.get_ref().clone(),
                None => vec![0.0; rows.len()],
            };
            let mut sig_idx = [0u8; AFFINE_DIM];
            let mut factors = Vec::new();
            let mut offsets = Vec::new();
            let mut ranges = Vec::new();
            for (j, s) in inputs.iter().enumerate() {
                let r = self.resolve(s)?;
                if r.layout.float {
                    return Err(self.err(
                        span(s),
                        "an affine map takes integer fields; this field is a float",
                        "float field",
                        Some(
                            "bin a float field with `thresholds` in a [[variable]] instead \
                             (the target compares floats as ordered keys; it does no float \
                             arithmetic)"
                                .into(),
                        ),
                    ));
                }
                sig_idx[j] = self.observed(&r, a.timeout_ms, span(s))?;
                factors.push(r.factor);
                offsets.push(r.offset);
                let (lo, hi) = r.layout.raw_range();
                ranges.push(lo.unsigned_abs().max(hi.unsigned_abs()));
            }
            // y = M (f ∘ raw + o) + b = (M diag f) raw + (M o + b).
            let m = DMatrix::from_fn(rows.len(), n, |r, c| rows[r][c]);
            let w = &m * DMatrix::from_diagonal(&DVector::from_vec(factors));
            let c = &m * DVector::from_vec(offsets) + DVector::from_vec(offset);
            let scale = (1u64 << AFFINE_FRAC) as f64;
            let fixed = |x: f64| -> Option<i64> {
                let v = (x * scale).round();
                (v.is_finite() && v.abs() < 9.0e18).then_some(v as i64)
            };
            let mut weights = [[0i64; AFFINE_DIM]; AFFINE_DIM];
            let mut bias = [0i64; AFFINE_DIM];
            for r in 0..rows.len() {
                let mut bound: u128 = 0;
                for j in 0..n {
                    weights[r][j] = fixed(w[(r, j)]).ok_or_else(|| {
                        self.err(
                            span(&a.matrix),
                            "a coefficient is too large for 64-bit fixed point",
                            "here",
                            None,
                        )
                    })?;
                    bound = bound.saturating_add(
                        (weights[r][j].unsigned_abs() as u128).saturating_mul(ranges[j]),
                    );
                }
                // Rounding each weight to the nearest fixed-point unit errs by
                // at most 1/2 unit per unit of |raw|; adding that bound (plus
                // one unit for the bias) makes the fixed-point result never
                // smaller than the exact one, so a value exactly on a grid
                // line floors to that line. The result exceeds the exact
                // value by at most twice the slack (about 2^-16 for 16-bit
                // inputs), far below any factor's resolution.
                let slack: u128 = ranges.iter().map(|&r| r.div_ceil(2)).sum::<u128>() + 1;
                let slack = i64::try_from(slack).map_err(|_| {
                    self.err(
                        span(&a.matrix),
                        "the input signals are too wide for an affine map",
                        "here",
                        None,
                    )
                })?;
                bias[r] = fixed(c[r])
                    .and_then(|b| b.checked_add(slack))
                    .ok_or_else(|| {
                        self.err(
                            span(&a.matrix),
                            "an offset is too large for 64-bit fixed point",
                            "here",
                            None,
                        )
                    })?;
                bound = bound.saturating_add(bias[r].unsigned_abs() as u128);
                if bound > i64::MAX as u128 {
                    return Err(self.err(span(&a.matrix), format!("row {r} of the map can overflow 64-bit fixed-point arithmetic for some raw input"), "here", Some("scale the map down or use shorter signals".into())));
                }
            }
            affine.push(AffineSpec {
                num_inputs: n as u8,
                inputs: sig_idx,
                weights,
                bias,
            });
        }

        // Variables.
        if f.variable.is_empty() {
            return Err(self.err(
                None,
                "the binding has no [[variable]]",
                "",
                Some("list the model's variables in order, each with its range and source".into()),
            ));
        }
        let mut variables = Vec::new();
        let mut thresholds: Vec<i64> = Vec::new();
        for (vi, v) in f.variable.iter().enumerate() {
            if f.variable[..vi]
                .iter()
                .any(|o| o.name.get_ref() == v.name.get_ref())
            {
                return Err(self.err(
                    span(&v.name),
                    format!("variable `{}` is bound twice", v.name.get_ref()),
                    "again here",
                    None,
                ));
            }
            let [lo, hi] = *v.range.get_ref();
            if hi < lo {
                return Err(self.err(
                    span(&v.range),
                    "the range must be [lo, hi] with lo <= hi",
                    "here",
                    None,
                ));
            }
            let source = self.variable_source(v, lo, hi, &f.affine, &mut thresholds)?;
            variables.push(VariableSpec { lo, hi, source });
        }
        if thresholds.len() > MAX_THRESHOLDS {
            return Err(self.b.capacity("thresholds", MAX_THRESHOLDS));
        }
        let variables = self.in_encoder_order(target, variables)?;
        let command = self.command(target)?;
        self.check_protection(command.0)?;
        let (sets, set_send) = self.command_sets(target, command.0, command.1)?;
        let blocked = self.blocked()?;
        Ok(Parts {
            blocked,
            options,
            messages: self.messages,
            signals: self.signals,
            variables,
            affine,
            thresholds,
            command_message: command.0,
            command_layout: command.1,
            command_descending: command.2,
            command_thresholds: command.3,
            bin_action: command.4,
            send: command.5,
            sets,
            set_send,
        })
    }
}

/// A "did you mean" help for `name` among `candidates`.
fn similar<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    let lower = name.to_ascii_lowercase();
    let close: Vec<&str> = candidates
        .filter(|c| {
            let c = c.to_ascii_lowercase();
            c.contains(&lower) || lower.contains(&c)
        })
        .take(5)
        .collect();
    (!close.is_empty()).then(|| format!("did you mean: {}", close.join(", ")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_thresholds_are_the_key_of_the_smallest_value_at_or_above() {
        for len in [16u8, 32] {
            let l = Layout {
                float: true,
                ..Layout::dbc(0, len, ByteOrder::Intel, false)
            };
            for t in [0.1, -0.1, 0.25, 0.0, -0.0, 1e-9, -3.0e4, 6.0e4, 1.0 / 3.0] {
                let k = float_threshold(t, &l).unwrap();
                assert!(float_value(k, &l) >= t, "{len} {t}");
                assert!(float_value(k - 1, &l) < t, "{len} {t}");
            }
            // Representable values are their own thresholds; sends round to
            // the nearest value.
            let k = float_threshold(0.25, &l).unwrap();
            assert_eq!(float_value(k, &l), 0.25);
            let bits = float_bits(0.1, &l).unwrap();
            let back = float_value(l.float_key(bits), &l);
            assert!((back - 0.1).abs() < if len == 16 { 1e-4 } else { 1e-8 });
            assert!(float_bits(f64::INFINITY, &l).is_err());
        }
        let f16 = Layout {
            float: true,
            ..Layout::dbc(0, 16, ByteOrder::Intel, false)
        };
        assert!(matches!(
            float_bits(1e6, &f16),
            Err(SendError::OutOfRange { .. })
        ));
    }

    #[test]
    fn raw_thresholds_follow_the_dbc_formula_exactly() {
        // SPEED: factor 0.01, 16 bits unsigned. 20 km/h is raw 2000 even
        // though 20 / 0.01 is not exact in binary.
        assert_eq!(raw_threshold(20.0, 0.01, 0.0, (0, 65535)), Ok(2000));
        assert_eq!(raw_threshold(0.005, 0.01, 0.0, (0, 65535)), Ok(1));
        // Negative factor: the largest raw whose value is still >= t.
        assert_eq!(raw_threshold(-2.0, -0.5, 0.0, (-128, 127)), Ok(4));
        assert!(raw_threshold(1000.0, 0.01, 0.0, (0, 65535)).is_err());
        assert!(raw_threshold(0.0, 0.01, 0.0, (0, 65535)).is_err());
    }
}
