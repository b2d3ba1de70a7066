//! Signals: a binding's signal references resolved against the DBC
//! (layout, factor, offset), observed variables' thresholds turned into
//! raw thresholds with the DBC formula, and raw fields of messages
//! without a DBC.

use super::*;

pub(super) fn byte_order(text: &str) -> Option<ByteOrder> {
    match text {
        "intel" | "little_endian" | "little" => Some(ByteOrder::Intel),
        "motorola" | "big_endian" | "big" => Some(ByteOrder::Motorola),
        _ => None,
    }
}

/// `raw * factor + offset`.
pub(super) fn phys(raw: i128, factor: f64, offset: f64) -> f64 {
    raw as f64 * factor + offset
}

/// The raw threshold equivalent to the physical threshold `t` for a signal
/// of raw range `lo..=hi`: with a positive factor the smallest raw value
/// whose physical value is `>= t`, with a negative factor the largest.
/// `Err` with a reason when the threshold is passed by every raw value or by
/// none (a bin that can never be observed).
pub(super) fn raw_threshold(
    t: f64,
    factor: f64,
    offset: f64,
    (lo, hi): (i128, i128),
) -> Result<i64, String> {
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
pub(super) fn bin_of(raw: i64, thresholds: &[i64], descending: bool) -> usize {
    thresholds
        .iter()
        .filter(|&&t| if descending { raw <= t } else { raw >= t })
        .count()
}

/// The float key of the smallest value of the float field `layout` that
/// is `>= t`: a value passes the threshold exactly when its key is `>=` the
/// result (the key order is the value order, `Layout::float_key`).
pub(super) fn float_threshold(t: f64, layout: &Layout) -> Result<i64, String> {
    if !t.is_finite() {
        return Err("a threshold must be a finite number".into());
    }
    let (lo, hi) = float_key_range(layout);
    // The smallest key whose value is >= t, by bisection over the keys
    // (values are nondecreasing in the key); +infinity passes every finite t.
    let (mut a, mut b) = (lo, hi);
    while a < b {
        let mid = a + (b - a) / 2;
        if float_value(mid, layout) >= t {
            b = mid;
        } else {
            a = mid + 1;
        }
    }
    if a == lo {
        return Err(format!("every value of the field is at least {t}"));
    }
    Ok(a)
}

/// The keys of the non-NaN values of a float field: `-infinity..=+infinity`.
fn float_key_range(layout: &Layout) -> (i64, i64) {
    let inf = if layout.len == 16 {
        0x7c00
    } else {
        0x7f80_0000
    };
    (-inf, inf)
}

/// The value of float key `key` of a float field (NaN keys excluded).
pub(super) fn float_value(key: i64, layout: &Layout) -> f64 {
    let magnitude = key.unsigned_abs();
    let sign = u64::from(key < 0) << (layout.len - 1);
    let bits = sign | magnitude;
    if layout.len == 16 {
        f64::from(shield_core::dronecan::float16_to_f32(bits as u16))
    } else {
        f64::from(f32::from_bits(bits as u32))
    }
}

/// The IEEE bits a float field carries for `x`: the nearest value (ties to
/// even), refused when `x` is not finite or beyond the type's largest value.
pub(super) fn float_bits(x: f64, layout: &Layout) -> Result<u64, SendError> {
    let (lo, hi) = float_key_range(layout);
    let (min, max) = (float_value(lo + 1, layout), float_value(hi - 1, layout));
    if !x.is_finite() || x < min || x > max {
        return Err(SendError::OutOfRange { lo: min, hi: max });
    }
    // The nearest key: bisect for the first key whose value is >= x, then
    // take the closer of it and its predecessor.
    let (mut a, mut b) = (lo + 1, hi - 1);
    while a < b {
        let mid = a + (b - a) / 2;
        if float_value(mid, layout) >= x {
            b = mid;
        } else {
            a = mid + 1;
        }
    }
    let above = a;
    let below = (a - 1).max(lo + 1);
    let key = if (x - float_value(below, layout)).abs() < (float_value(above, layout) - x).abs() {
        below
    } else {
        above
    };
    let magnitude = key.unsigned_abs();
    Ok((u64::from(key < 0) << (layout.len - 1)) | magnitude)
}

/// The raw threshold of physical threshold `t` for resolved signal `r`:
/// the float key for float fields, the DBC formula otherwise.
pub(super) fn threshold_of(t: f64, r: &Resolved) -> Result<i64, String> {
    if r.layout.float {
        float_threshold(t, &r.layout)
    } else {
        raw_threshold(t, r.factor, r.offset, r.layout.raw_range())
    }
}

impl<'b> Compiler<'b> {
    /// A MAVLink or DroneCAN binding takes its messages from the catalogue:
    /// no DBC, no `[[message]]` (the transports protect their own frames).
    pub(super) fn drone_transport_checks(&self) -> Result<(), BindingFileError> {
        let Some((protocol, _)) = &self.catalog else {
            return Ok(());
        };
        let what = match protocol {
            Protocol::Mavlink => "a MAVLink binding",
            Protocol::DroneCan => "a DroneCAN binding",
        };
        if let Some(d) = &self.b.file.dbc {
            return Err(self.err(
                span(d),
                format!("{what} names its messages from the built-in catalogue, not a DBC file"),
                "remove this",
                Some("see docs/binding-format.md, \"MAVLink and DroneCAN\"".into()),
            ));
        }
        if let Some(m) = self.b.file.message.first() {
            let at = m
                .name
                .as_ref()
                .map(|n| n.span())
                .or(m.id.as_ref().map(|i| i.span()));
            return Err(self.err(
                at,
                format!(
                    "{what} has no [[message]] entries: checksums and counters are CAN fields, \
                     and the transport checks its own frames (MAVLink's CRC, DroneCAN's \
                     transfer CRC)"
                ),
                "remove this",
                None,
            ));
        }
        Ok(())
    }

    /// The keys of the file's `block` list (after the messages are known:
    /// a blocked message may not be one the binding reads or shields).
    pub(super) fn blocked(&self) -> Result<Vec<u32>, BindingFileError> {
        let Some(list) = &self.b.file.block else {
            return Ok(Vec::new());
        };
        let Some((protocol, messages)) = &self.catalog else {
            return Err(self.err(
                span(list),
                "`block` is for MAVLink and DroneCAN bindings",
                "here",
                Some("a CAN binding drops unknown frames with `unknown_frames = \"drop\"`".into()),
            ));
        };
        let extra = catalog::blockable(*protocol);
        let mut keys = Vec::new();
        for entry in list.get_ref() {
            let key = match entry.get_ref() {
                BlockedMessage::Key(k) => *k,
                BlockedMessage::Name(n) => messages
                    .iter()
                    .map(|m| (m.name, m.key))
                    .chain(extra.iter().copied())
                    .find(|(name, _)| name == n)
                    .map(|(_, k)| k)
                    .ok_or_else(|| {
                        let names = messages
                            .iter()
                            .map(|m| m.name)
                            .chain(extra.iter().map(|e| e.0));
                        self.err(
                            span(entry),
                            format!("no message `{n}` to block"),
                            "unknown message",
                            similar(n, names).or_else(|| Some("give its ID as a number".into())),
                        )
                    })?,
            };
            if self.messages.iter().any(|m| m.key == key) {
                return Err(self.err(
                    span(entry),
                    "the binding reads or shields this message; it cannot also block it",
                    "bound message",
                    None,
                ));
            }
            if keys.contains(&key) {
                return Err(self.err(span(entry), "this message is blocked twice", "again", None));
            }
            keys.push(key);
        }
        Ok(keys)
    }

    /// A `MESSAGE.field` of the MAVLink or DroneCAN catalogue.
    fn resolve_catalog(
        &mut self,
        name: &str,
        at: Option<Range<usize>>,
    ) -> Result<Resolved, BindingFileError> {
        let Some((protocol, messages)) = &self.catalog else {
            unreachable!("resolve_catalog without a catalogue")
        };
        let protocol = *protocol;
        let Some((msg_name, field_name)) = name.rsplit_once('.') else {
            return Err(self.err(
                at,
                format!("`{name}` is not of the form MESSAGE.field"),
                "here",
                None,
            ));
        };
        let Some(msg) = messages.iter().find(|m| m.name == msg_name) else {
            return Err(self.err(
                at,
                format!("the {protocol:?} catalogue has no message `{msg_name}`"),
                "unknown message",
                similar(msg_name, messages.iter().map(|m| m.name)).or_else(|| {
                    Some(format!(
                        "the messages are: {}",
                        messages
                            .iter()
                            .map(|m| m.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                }),
            ));
        };
        let Some(field) = msg.fields.iter().find(|f| f.name == field_name) else {
            return Err(self.err(
                at,
                format!("message `{msg_name}` has no field `{field_name}`"),
                "unknown field",
                similar(field_name, msg.fields.iter().map(|f| f.name.as_str())),
            ));
        };
        let layout = field.layout(protocol).ok_or_else(|| {
            self.err(
                at.clone(),
                format!("`{name}` lies past the payload bytes a binding can address"),
                "here",
                None,
            )
        })?;
        let (key, signature, end) = (msg.key, msg.signature, field.end_byte() as u8);
        let m = self.message(key, end, at);
        let spec = &mut self.messages[m as usize];
        // The message's length: up to the end of its last bound field.
        spec.len = spec.len.max(end);
        spec.signature = signature;
        Ok(Resolved {
            message: m,
            layout,
            factor: 1.0,
            offset: 0.0,
        })
    }

    pub(super) fn resolve(&mut self, r: &Spanned<SignalRef>) -> Result<Resolved, BindingFileError> {
        let at = span(r);
        if self.catalog.is_some() {
            return match r.get_ref() {
                SignalRef::Name(name) => self.resolve_catalog(name, at),
                SignalRef::Inline(_) => Err(self.err(
                    at,
                    "a MAVLink or DroneCAN binding names its fields as MESSAGE.field",
                    "inline signal",
                    Some(
                        "the catalogue lists the messages and fields (docs/binding-format.md)"
                            .into(),
                    ),
                )),
            };
        }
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
                let m = self.message(msg.key, msg.len, at);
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
                    offset: 0,
                    float: false,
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
                let m = self.message(key, len, at);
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
    pub(super) fn observed(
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

    pub(super) fn field(
        &mut self,
        msg: u8,
        decl: &Spanned<FieldDecl>,
    ) -> Result<Layout, BindingFileError> {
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
                offset: 0,
                float: false,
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
}
