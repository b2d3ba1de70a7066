//! Compiling a binding file into the table's binding section.
//!
//! Everything physical is resolved here, on the host: DBC signal names
//! become layouts, physical thresholds become raw thresholds, DBC factors
//! and offsets are folded into fixed-point affine maps, representative
//! command values become raw values, and the binding's variables are
//! checked against the table's state encoder (same names) and put in the
//! encoder's order, so that the gateway's values feed the encoder directly.
//! The target then works on raw integers only.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use miette::NamedSource;
use nalgebra::{DMatrix, DVector};
use shield_core::binding::{
    AffineSpec, BindingSpec, ByteOrder, ChecksumKind, ChecksumSpec, CommandSpec, CounterMode,
    CounterSpec, Layout, MessageSpec, SignalSpec, Source, VariableSpec, AFFINE_DIM, AFFINE_FRAC,
    BINDING_VERSION, MAX_AFFINE_MAPS, MAX_MESSAGES, MAX_SIGNALS, MAX_THRESHOLDS, MAX_VARIABLES,
    OPT_PASS_UNKNOWN, OPT_RESET_ON_RECOVERY,
};
use toml::Spanned;

use super::dbc::Dbc;
use super::error::BindingFileError;
use super::file::{
    BindingFile, FieldDecl, FieldSignal, OnRecovery, SignalRef, UnknownFrames, VariableDecl,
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
    let dbc = match &file.dbc {
        Some(p) => {
            let path: PathBuf = base_dir.join(p.get_ref());
            Some(Dbc::load(&path)?)
        }
        None => None,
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
    messages: Vec<MessageSpec>,
    signals: Vec<SignalSpec>,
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
        let spec_parts = Compiler {
            b: self,
            messages: Vec::new(),
            signals: Vec::new(),
        }
        .run(target)?;
        let Parts {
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
        } = spec_parts;
        let le_i64 = |v: &[i64]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let thresholds = le_i64(&thresholds);
        let command_thresholds = le_i64(&command_thresholds);
        let send = le_i64(&send);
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
            },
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
}

fn span<T>(s: &Spanned<T>) -> Option<Range<usize>> {
    Some(s.span())
}

fn byte_order(text: &str) -> Option<ByteOrder> {
    match text {
        "intel" | "little_endian" | "little" => Some(ByteOrder::Intel),
        "motorola" | "big_endian" | "big" => Some(ByteOrder::Motorola),
        _ => None,
    }
}

/// `raw * factor + offset`.
fn phys(raw: i128, factor: f64, offset: f64) -> f64 {
    raw as f64 * factor + offset
}

/// The raw threshold equivalent to the physical threshold `t` for a signal
/// of raw range `lo..=hi`: with a positive factor the smallest raw value
/// whose physical value is `>= t`, with a negative factor the largest.
/// `Err` with a reason when the threshold is passed by every raw value or by
/// none (a bin that can never be observed).
fn raw_threshold(t: f64, factor: f64, offset: f64, (lo, hi): (i128, i128)) -> Result<i64, String> {
    if !t.is_finite() {
        return Err("a threshold must be a finite number".into());
    }
    let est = (t - offset) / factor;
    let clamp = |x: f64| -> i128 { (x.clamp(lo as f64 - 1.0, hi as f64 + 1.0)) as i128 };
    let r = if factor > 0.0 {
        let mut r = clamp(est.ceil());
        // The estimate is within a rounding error; settle it on exact f64
        // evaluations of the DBC formula.
        while r > lo && phys(r - 1, factor, offset) >= t {
            r -= 1;
        }
        while r <= hi && phys(r, factor, offset) < t {
            r += 1;
        }
        if r <= lo {
            return Err(format!("every value of the signal is at least {t}"));
        }
        if r > hi {
            return Err(format!("no value of the signal reaches {t}"));
        }
        r
    } else {
        let mut r = clamp(est.floor());
        while r < hi && phys(r + 1, factor, offset) >= t {
            r += 1;
        }
        while r >= lo && phys(r, factor, offset) < t {
            r -= 1;
        }
        if r >= hi {
            return Err(format!("every value of the signal is at least {t}"));
        }
        if r < lo {
            return Err(format!("no value of the signal reaches {t}"));
        }
        r
    };
    i64::try_from(r).map_err(|_| "threshold out of range".to_string())
}

/// Bin index of a raw value: thresholds passed (as on the target).
fn bin_of(raw: i64, thresholds: &[i64], descending: bool) -> usize {
    thresholds
        .iter()
        .filter(|&&t| if descending { raw <= t } else { raw >= t })
        .count()
}

impl<'b> Compiler<'b> {
    fn err(
        &self,
        span: Option<Range<usize>>,
        message: impl Into<String>,
        label: &str,
        help: Option<String>,
    ) -> BindingFileError {
        self.b.err(span, message, label, help)
    }

    fn dbc_for(&self, at: Option<Range<usize>>) -> Result<&'b Dbc, BindingFileError> {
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

    /// The index of the message with identifier key `key`, added if new.
    fn message(&mut self, key: u32, len: u8) -> u8 {
        if let Some(i) = self.messages.iter().position(|m| m.key == key) {
            return i as u8;
        }
        self.messages.push(MessageSpec {
            key,
            len,
            checksum: None,
            counter: None,
        });
        (self.messages.len() - 1) as u8
    }

    fn resolve(&mut self, r: &Spanned<SignalRef>) -> Result<Resolved, BindingFileError> {
        let at = span(r);
        match r.get_ref() {
            SignalRef::Name(name) => {
                let dbc = self.dbc_for(at.clone())?;
                let Some((msg_name, sig_name)) = name.split_once('.') else {
                    return Err(self.err(
                        at,
                        format!("`{name}` is not of the form MESSAGE.SIGNAL"),
                        "here",
                        None,
                    ));
                };
                let Some(msg) = dbc.message(msg_name) else {
                    return Err(self.err(
                        at,
                        format!("the DBC file has no message `{msg_name}`"),
                        "unknown message",
                        similar(msg_name, dbc.messages.iter().map(|m| m.name.as_str())),
                    ));
                };
                let Some(sig) = msg.signal(sig_name) else {
                    return Err(self.err(
                        at,
                        format!("message `{msg_name}` has no signal `{sig_name}`"),
                        "unknown signal",
                        similar(sig_name, msg.signals.iter().map(|s| s.name.as_str())),
                    ));
                };
                if sig.multiplexed {
                    return Err(self.err(
                        at,
                        format!("`{name}` is multiplexed; bindings support plain signals only"),
                        "multiplexed",
                        None,
                    ));
                }
                let layout = sig.layout().ok_or_else(|| {
                    self.err(
                        at.clone(),
                        format!("`{name}` does not fit a classic 8-byte frame"),
                        "here",
                        None,
                    )
                })?;
                if msg.len == 0 || msg.len > 8 || !layout.fits(msg.len) {
                    return Err(self.err(
                        at,
                        format!("`{name}` does not fit its {}-byte message", msg.len),
                        "here",
                        None,
                    ));
                }
                let m = self.message(msg.key, msg.len);
                Ok(Resolved {
                    message: m,
                    layout,
                    factor: sig.factor,
                    offset: sig.offset,
                })
            }
            SignalRef::Inline(s) => {
                let order = byte_order(&s.byte_order).ok_or_else(|| self.err(at.clone(), format!("unknown byte order `{}`", s.byte_order), "here", Some("use \"intel\" (little endian, DBC @1) or \"motorola\" (big endian, DBC @0)".into())))?;
                let layout = Layout {
                    start: u8::try_from(s.start).unwrap_or(u8::MAX),
                    len: u8::try_from(s.length).unwrap_or(u8::MAX),
                    order,
                    signed: s.signed,
                };
                let max = if s.extended { 0x1fff_ffff } else { 0x7ff };
                if s.message > max {
                    return Err(self.err(
                        at,
                        format!(
                            "message id {:#x} does not fit {} bits",
                            s.message,
                            if s.extended { 29 } else { 11 }
                        ),
                        "here",
                        None,
                    ));
                }
                let key = s.message | ((s.extended as u32) << 31);
                let len = self
                    .messages
                    .iter()
                    .find(|m| m.key == key)
                    .map(|m| m.len)
                    .unwrap_or(8);
                if !layout.fits(len) {
                    return Err(self.err(
                        at,
                        format!(
                            "the signal (start {}, length {}) does not fit a {len}-byte frame",
                            s.start, s.length
                        ),
                        "here",
                        None,
                    ));
                }
                let m = self.message(key, len);
                Ok(Resolved {
                    message: m,
                    layout,
                    factor: s.factor,
                    offset: s.offset,
                })
            }
        }
    }

    /// The observed-signal index of `r`, shared between users; the timeout
    /// is the smallest any user declares.
    fn observed(
        &mut self,
        r: &Resolved,
        timeout_ms: Option<u32>,
        at: Option<Range<usize>>,
    ) -> Result<u8, BindingFileError> {
        if !r.layout.signed && r.layout.len > 63 {
            return Err(self.err(
                at,
                "unsigned 64-bit signals cannot be observed",
                "here",
                None,
            ));
        }
        let timeout_us = timeout_ms.map(|t| t.saturating_mul(1000)).unwrap_or(0);
        if let Some(i) = self
            .signals
            .iter()
            .position(|s| s.message == r.message && s.layout == r.layout)
        {
            let s = &mut self.signals[i];
            if timeout_us != 0 && (s.timeout_us == 0 || timeout_us < s.timeout_us) {
                s.timeout_us = timeout_us;
            }
            return Ok(i as u8);
        }
        self.signals.push(SignalSpec {
            message: r.message,
            layout: r.layout,
            timeout_us,
        });
        Ok((self.signals.len() - 1) as u8)
    }

    fn field(&mut self, msg: u8, decl: &Spanned<FieldDecl>) -> Result<Layout, BindingFileError> {
        let at = span(&decl.get_ref().signal);
        let m = self.messages[msg as usize];
        let layout = match decl.get_ref().signal.get_ref() {
            FieldSignal::Name(name) => {
                let dbc = self.dbc_for(at.clone())?;
                let dm = dbc.message_by_key(m.key).ok_or_else(|| {
                    self.err(
                        at.clone(),
                        "this message is not in the DBC file; give the field's layout inline",
                        "here",
                        None,
                    )
                })?;
                let sig = dm.signal(name).ok_or_else(|| {
                    self.err(
                        at.clone(),
                        format!("message `{}` has no signal `{name}`", dm.name),
                        "unknown signal",
                        similar(name, dm.signals.iter().map(|s| s.name.as_str())),
                    )
                })?;
                sig.layout().ok_or_else(|| {
                    self.err(
                        at.clone(),
                        "the field does not fit an 8-byte frame",
                        "here",
                        None,
                    )
                })?
            }
            FieldSignal::Inline(l) => Layout {
                start: u8::try_from(l.start).unwrap_or(u8::MAX),
                len: u8::try_from(l.length).unwrap_or(u8::MAX),
                order: byte_order(&l.byte_order).ok_or_else(|| {
                    self.err(
                        at.clone(),
                        format!("unknown byte order `{}`", l.byte_order),
                        "here",
                        None,
                    )
                })?,
                signed: l.signed,
            },
        };
        if !layout.fits(m.len) {
            return Err(self.err(
                at,
                format!("the field does not fit the {}-byte message", m.len),
                "here",
                None,
            ));
        }
        Ok(layout)
    }

    fn messages(&mut self) -> Result<(), BindingFileError> {
        for decl in &self.b.file.message {
            let (key, len) = match (&decl.name, &decl.id) {
                (Some(name), None) => {
                    let dbc = self.dbc_for(span(name))?;
                    let m = dbc.message(name.get_ref()).ok_or_else(|| {
                        self.err(
                            span(name),
                            format!("the DBC file has no message `{}`", name.get_ref()),
                            "unknown message",
                            similar(name.get_ref(), dbc.messages.iter().map(|m| m.name.as_str())),
                        )
                    })?;
                    (m.key, m.len)
                }
                (None, Some(id)) => {
                    let max = if decl.extended { 0x1fff_ffff } else { 0x7ff };
                    if *id.get_ref() > max {
                        return Err(self.err(
                            span(id),
                            format!(
                                "message id {:#x} does not fit {} bits",
                                id.get_ref(),
                                if decl.extended { 29 } else { 11 }
                            ),
                            "here",
                            None,
                        ));
                    }
                    let len = decl.length.as_ref().map(|l| *l.get_ref()).unwrap_or(8);
                    (*id.get_ref() | ((decl.extended as u32) << 31), len)
                }
                _ => {
                    return Err(self.err(
                        None,
                        "a [[message]] needs exactly one of `name` (from the DBC) or `id`",
                        "",
                        None,
                    ))
                }
            };
            if let Some(l) = &decl.length {
                if !(1..=8).contains(l.get_ref()) {
                    return Err(self.err(
                        span(l),
                        "a classic CAN message has 1 to 8 bytes",
                        "here",
                        None,
                    ));
                }
            }
            if self.messages.iter().any(|m| m.key == key) {
                return Err(self.err(
                    decl.name
                        .as_ref()
                        .map(|n| n.span())
                        .or(decl.id.as_ref().map(|i| i.span())),
                    "this message is declared twice",
                    "again here",
                    None,
                ));
            }
            if !(1..=8).contains(&len) {
                return Err(self.err(
                    None,
                    format!(
                        "message {key:#x} has {len} bytes; only classic CAN (1..=8) is supported"
                    ),
                    "",
                    None,
                ));
            }
            let m = self.message(key, len);
            if let Some(c) = &decl.checksum {
                let layout = self.field(m, c)?;
                let alg = c.get_ref().algorithm.as_ref().ok_or_else(|| {
                    self.err(
                        span(c),
                        "a checksum needs an `algorithm`",
                        "here",
                        Some("\"toyota\", \"xor\" or \"sum\"".into()),
                    )
                })?;
                let kind = match alg.get_ref().as_str() {
                    "toyota" => ChecksumKind::Toyota,
                    "xor" => ChecksumKind::Xor,
                    "sum" => ChecksumKind::Sum,
                    other => {
                        return Err(self.err(
                            span(alg),
                            format!("unknown checksum algorithm `{other}`"),
                            "here",
                            Some("\"toyota\", \"xor\" or \"sum\"".into()),
                        ))
                    }
                };
                if layout.len > 8 || layout.signed {
                    return Err(self.err(
                        span(c),
                        "a checksum field is an unsigned field of at most 8 bits",
                        "here",
                        None,
                    ));
                }
                self.messages[m as usize].checksum = Some(ChecksumSpec {
                    layout,
                    kind,
                    init: c.get_ref().init.unwrap_or(0),
                });
            }
            if let Some(c) = &decl.counter {
                let layout = self.field(m, c)?;
                let mode = match c.get_ref().mode.as_ref().map(|m| m.get_ref().as_str()) {
                    None | Some("keep") => CounterMode::Keep,
                    Some("own") => CounterMode::Own,
                    Some(other) => {
                        return Err(self.err(
                            c.get_ref().mode.as_ref().and_then(span),
                            format!("unknown counter mode `{other}`"),
                            "here",
                            Some("\"keep\" or \"own\"".into()),
                        ))
                    }
                };
                if layout.len > 32 || layout.signed {
                    return Err(self.err(
                        span(c),
                        "a counter is an unsigned field of at most 32 bits",
                        "here",
                        None,
                    ));
                }
                self.messages[m as usize].counter = Some(CounterSpec { layout, mode });
            }
        }
        Ok(())
    }

    fn run(mut self, target: &BindingTarget) -> Result<Parts, BindingFileError> {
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
        Ok(Parts {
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
        })
    }

    fn variable_source(
        &mut self,
        v: &VariableDecl,
        lo: i32,
        hi: i32,
        maps: &[super::file::AffineDecl],
        thresholds: &mut Vec<i64>,
    ) -> Result<Source, BindingFileError> {
        match (&v.signal, &v.affine) {
            (Some(sig), None) => {
                let Some(thr) = &v.thresholds else {
                    return Err(self.err(
                        span(sig),
                        format!(
                            "variable `{}` reads a signal but has no `thresholds`",
                            v.name.get_ref()
                        ),
                        "signal here",
                        Some(format!(
                            "give {} increasing thresholds for the range [{lo}, {hi}]",
                            hi as i64 - lo as i64
                        )),
                    ));
                };
                let need = (hi as i64 - lo as i64) as usize;
                if thr.get_ref().len() != need {
                    return Err(self.err(span(thr), format!("the range [{lo}, {hi}] has {} values, so {need} thresholds are needed, not {}", need + 1, thr.get_ref().len()), "here", None));
                }
                if thr.get_ref().windows(2).any(|w| w[0] >= w[1]) {
                    return Err(self.err(
                        span(thr),
                        "thresholds must be strictly increasing",
                        "here",
                        None,
                    ));
                }
                let r = self.resolve(sig)?;
                if r.factor == 0.0 || !r.factor.is_finite() {
                    return Err(self.err(
                        span(sig),
                        "the signal's factor must be a non-zero number",
                        "here",
                        None,
                    ));
                }
                let signal = self.observed(&r, v.timeout_ms, span(sig))?;
                let first = thresholds.len();
                for &t in thr.get_ref() {
                    let raw = raw_threshold(t, r.factor, r.offset, r.layout.raw_range()).map_err(
                        |why| {
                            self.err(
                                span(thr),
                                format!("threshold {t} cannot separate values: {why}"),
                                "here",
                                None,
                            )
                        },
                    )?;
                    thresholds.push(raw);
                }
                Ok(Source::Bins {
                    signal,
                    first: u16::try_from(first)
                        .map_err(|_| self.b.capacity("thresholds", MAX_THRESHOLDS))?,
                    descending: r.factor < 0.0,
                })
            }
            (None, Some(a)) => {
                let aref = a.get_ref();
                let Some(map) = maps.iter().position(|m| m.name.get_ref() == &aref.map) else {
                    return Err(self.err(
                        span(a),
                        format!("no [[affine]] map is called `{}`", aref.map),
                        "here",
                        None,
                    ));
                };
                if aref.row >= maps[map].matrix.get_ref().len() {
                    return Err(self.err(
                        span(a),
                        format!(
                            "map `{}` has {} rows",
                            aref.map,
                            maps[map].matrix.get_ref().len()
                        ),
                        "here",
                        None,
                    ));
                }
                if v.thresholds.is_some() {
                    return Err(self.err(
                        v.thresholds.as_ref().and_then(span),
                        "an affine variable takes floor(y) directly; it has no thresholds",
                        "remove this",
                        None,
                    ));
                }
                Ok(Source::Affine {
                    map: map as u8,
                    row: aref.row as u8,
                })
            }
            _ => Err(self.err(
                span(&v.name),
                format!(
                    "variable `{}` needs exactly one of `signal` (with `thresholds`) or `affine`",
                    v.name.get_ref()
                ),
                "this variable",
                None,
            )),
        }
    }

    /// The binding's variables (`variables[i]` compiled from the file's
    /// `[[variable]]` `i`) in the order of the table's state encoder.
    ///
    /// The binding must bind exactly the encoder's variables, by name: each
    /// missing or unknown one is refused, naming it. Each encoder range
    /// must lie inside the binding's range (the encoder's ranges are those
    /// the model's reachable states span), otherwise some model states
    /// could never be observed; a binding range wider than the encoder's is
    /// fine (values outside it are no model state: `OutOfModel`).
    fn in_encoder_order(
        &self,
        target: &BindingTarget,
        variables: Vec<VariableSpec>,
    ) -> Result<Vec<VariableSpec>, BindingFileError> {
        let decls = &self.b.file.variable;
        let names: Vec<&str> = target.variables.iter().map(|v| v.0.as_str()).collect();
        let help = || {
            let mut h = format!(
                "the table's state encoder has the variables {}; bind each of them once",
                names.join(", ")
            );
            if let Some(note) = &target.variables_note {
                h.push_str(&format!(" ({note})"));
            }
            h
        };
        for d in decls {
            if !names.contains(&d.name.get_ref().as_str()) {
                return Err(self.err(
                    span(&d.name),
                    format!(
                        "the table's state encoder has no variable `{}`",
                        d.name.get_ref()
                    ),
                    "not an encoder variable",
                    Some(help()),
                ));
            }
        }
        let mut ordered = Vec::with_capacity(target.variables.len());
        for (name, lo, hi) in &target.variables {
            let Some(i) = decls.iter().position(|d| d.name.get_ref() == name) else {
                return Err(self.err(
                    None,
                    format!("the binding does not bind the table's variable `{name}`"),
                    "",
                    Some(help()),
                ));
            };
            let v = variables[i];
            if *lo < v.lo || *hi > v.hi {
                return Err(self.err(
                    span(&decls[i].range),
                    format!(
                        "variable `{name}` spans [{lo}, {hi}] in the table's state encoder (the \
                         model's reachable states) but the binding's range is [{}, {}]",
                        v.lo, v.hi
                    ),
                    "range declared here",
                    Some(format!(
                        "widen the range to cover [{lo}, {hi}], or the gateway could never \
                         report those states"
                    )),
                ));
            }
            ordered.push(v);
        }
        Ok(ordered)
    }

    #[allow(clippy::type_complexity)]
    fn command(
        &mut self,
        target: &BindingTarget,
    ) -> Result<(u8, Layout, bool, Vec<i64>, Vec<u8>, Vec<i64>), BindingFileError> {
        let c = self.b.file.command.get_ref();
        let r = self.resolve(&c.signal)?;
        if r.factor == 0.0 || !r.factor.is_finite() {
            return Err(self.err(
                span(&c.signal),
                "the command signal's factor must be a non-zero number",
                "here",
                None,
            ));
        }
        let actions = c.actions.get_ref();
        if actions.is_empty() {
            return Err(self.err(
                span(&c.actions),
                "the command needs at least one action",
                "here",
                None,
            ));
        }
        let mut bin_action = Vec::new();
        for (i, a) in actions.iter().enumerate() {
            if actions[..i].iter().any(|b| b.get_ref() == a.get_ref()) {
                return Err(self.err(
                    span(a),
                    format!(
                        "action `{}` names a second bin of the command signal",
                        a.get_ref()
                    ),
                    "named again here",
                    Some(
                        "each action owns one bin: merge the two bins (drop the threshold \
                         between them), or a value sent for another action may be read as this \
                         one and pass unblocked"
                            .into(),
                    ),
                ));
            }
            let Some(id) = target.action_names.iter().position(|n| n == a.get_ref()) else {
                return Err(self.err(
                    span(a),
                    format!("the table has no action `{}`", a.get_ref()),
                    "unknown action",
                    Some(format!(
                        "the table's actions are: {}",
                        target.action_names.join(", ")
                    )),
                ));
            };
            bin_action.push(id as u8);
        }
        let thr: &[f64] = c
            .thresholds
            .as_ref()
            .map(|t| t.get_ref().as_slice())
            .unwrap_or(&[]);
        let thr_at = c.thresholds.as_ref().and_then(span).or(span(&c.actions));
        if thr.len() + 1 != actions.len() {
            return Err(self.err(
                thr_at,
                format!(
                    "{} actions need {} thresholds, not {}",
                    actions.len(),
                    actions.len() - 1,
                    thr.len()
                ),
                "here",
                None,
            ));
        }
        if thr.windows(2).any(|w| w[0] >= w[1]) {
            return Err(self.err(
                thr_at,
                "thresholds must be strictly increasing",
                "here",
                None,
            ));
        }
        let range = r.layout.raw_range();
        let descending = r.factor < 0.0;
        let mut raw_thr = Vec::new();
        for &t in thr {
            raw_thr.push(raw_threshold(t, r.factor, r.offset, range).map_err(|why| {
                self.err(
                    thr_at.clone(),
                    format!("threshold {t} cannot separate actions: {why}"),
                    "here",
                    None,
                )
            })?);
        }
        let send_map: &BTreeMap<String, Spanned<f64>> = c.send.get_ref();
        for name in send_map.keys() {
            if !target.action_names.contains(name) {
                return Err(self.err(
                    span(&c.send),
                    format!("`send` names `{name}`, which is not an action of the table"),
                    "here",
                    Some(format!(
                        "the table's actions are: {}",
                        target.action_names.join(", ")
                    )),
                ));
            }
        }
        let mut send = Vec::new();
        for (id, name) in target.action_names.iter().enumerate() {
            let can_emit = target
                .emittable
                .as_ref()
                .is_none_or(|e| e.get(id).copied().unwrap_or(true));
            if !can_emit && !send_map.contains_key(name) {
                // Never emitted: the entry is never read.
                send.push(0);
                continue;
            }
            let Some(v) = send_map.get(name) else {
                return Err(self.err(span(&c.send), format!("`send` has no value for action `{name}`"), "here", Some("every action the shield may emit needs the command value that represents it".into())));
            };
            let x = *v.get_ref();
            let raw = ((x - r.offset) / r.factor).round();
            if !raw.is_finite() || (raw as i128) < range.0 || (raw as i128) > range.1 {
                return Err(self.err(
                    span(v),
                    format!("{x} cannot be encoded in the command signal"),
                    "out of range",
                    None,
                ));
            }
            let raw = raw as i64;
            let bin = bin_of(raw, &raw_thr, descending);
            let bins_of_action: Vec<usize> = bin_action
                .iter()
                .enumerate()
                .filter(|(_, &a)| a as usize == id)
                .map(|(b, _)| b)
                .collect();
            if bins_of_action.is_empty() {
                return Err(self.err(
                    span(&c.actions),
                    format!(
                        "the shield may emit `{name}`, but no bin of the command signal is \
                         `{name}`: the value sent for it ({x}) is read as `{}`",
                        target.action_names[bin_action[bin] as usize]
                    ),
                    "no bin for this action",
                    Some(format!(
                        "give `{name}` its own bin in `actions`, or the shield could never \
                         block a `{name}` command"
                    )),
                ));
            }
            if !bins_of_action.contains(&bin) {
                return Err(self.err(span(v), format!("the value sent for `{name}` ({x}) is classified as `{}`", target.action_names[bin_action[bin] as usize]), "here", Some("a representative value must lie in its own action's bin, or the next frame would be read as another action".into())));
            }
            send.push(raw);
        }
        Ok((r.message, r.layout, descending, raw_thr, bin_action, send))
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
