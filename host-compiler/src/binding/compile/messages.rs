//! Messages: the CAN messages the binding reads or writes, their slots in
//! the section, staleness and integrity settings.

use super::*;
use shield_core::binding::{DataIdMode, DATA_ID_LIST_LEN};

impl<'b> Compiler<'b> {
    /// The index of the message with identifier key `key`, added if new.
    /// `at`: where the binding names it (kept from the first caller).
    pub(super) fn message(&mut self, key: u32, len: u8, at: Option<Range<usize>>) -> u8 {
        if let Some(i) = self.messages.iter().position(|m| m.key == key) {
            if self.origins[i].at.is_none() {
                self.origins[i].at = at;
            }
            return i as u8;
        }
        self.messages.push(MessageSpec {
            key,
            len,
            checksum: None,
            counter: None,
            signature: 0,
        });
        self.origins.push(Origin { decl: None, at });
        (self.messages.len() - 1) as u8
    }

    pub(super) fn messages(&mut self) -> Result<(), BindingFileError> {
        for (di, decl) in self.b.file.message.iter().enumerate() {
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
            let at = decl
                .name
                .as_ref()
                .map(|n| n.span())
                .or(decl.id.as_ref().map(|i| i.span()));
            let m = self.message(key, len, at);
            self.origins[m as usize].decl = Some(di);
            // The counter first: profile 2 and profile 1's `alt` mode read it.
            if let Some(c) = &decl.counter {
                let counter = self.counter_decl(m, c)?;
                self.messages[m as usize].counter = Some(counter);
            }
            if let Some(c) = &decl.checksum {
                let checksum = self.checksum_decl(m, c)?;
                self.messages[m as usize].checksum = Some(checksum);
            }
        }
        Ok(())
    }
}

/// The checksum algorithms of the binding file, for diagnostics.
const ALGORITHMS: &str = "\"toyota\", \"xor\", \"sum\", \"autosar_p1\", \"autosar_p2\" (alias \
                          \"volkswagen_mqb\"), \"honda\", \"hyundai_nibble\", \"hyundai_crc8\" or \
                          \"tesla\"";

impl<'b> Compiler<'b> {
    /// A message's `counter = { ... }`.
    fn counter_decl(
        &mut self,
        m: u8,
        c: &Spanned<FieldDecl>,
    ) -> Result<CounterSpec, BindingFileError> {
        let d = c.get_ref();
        for (name, at) in [
            ("algorithm", d.algorithm.as_ref().map(|x| x.span())),
            ("init", d.init.as_ref().map(|x| x.span())),
            ("data_id", d.data_id.as_ref().map(|x| x.span())),
            ("data_id_mode", d.data_id_mode.as_ref().map(|x| x.span())),
            ("data_id_list", d.data_id_list.as_ref().map(|x| x.span())),
        ] {
            if let Some(at) = at {
                return Err(self.err(
                    Some(at),
                    format!("`{name}` is a checksum parameter, not a counter's"),
                    "here",
                    Some("move it to the message's `checksum = { ... }`".into()),
                ));
            }
        }
        let layout = self.field(m, c)?;
        if layout.len > 32 || layout.signed {
            return Err(self.err(
                span(c),
                "a counter is an unsigned field of at most 32 bits",
                "here",
                None,
            ));
        }
        let mode = match d.mode.as_ref().map(|m| m.get_ref().as_str()) {
            None | Some("keep") => CounterMode::Keep,
            Some("own") => CounterMode::Own,
            Some("check") => {
                let Some(gap) = &d.max_gap else {
                    return Err(self.err(
                        d.mode.as_ref().and_then(span),
                        "a counter check needs `max_gap`, the largest step from one frame's \
                         counter to the next it accepts",
                        "here",
                        Some(
                            "`max_gap = 1` accepts only consecutive frames; `max_gap = 2` \
                             tolerates one lost frame (and the wrap 14 -> 0 of an AUTOSAR \
                             profile 1 counter)"
                                .into(),
                        ),
                    ));
                };
                if layout.len > 8 {
                    return Err(self.err(
                        span(c),
                        format!(
                            "a checked counter has at most 8 bits; this one has {}",
                            layout.len
                        ),
                        "here",
                        Some(
                            "wider counters would take too long to resynchronise after a \
                             jump; use `mode = \"keep\"` to leave it unchecked"
                                .into(),
                        ),
                    ));
                }
                let limit = (1i64 << layout.len) - 1;
                let g = *gap.get_ref();
                if !(1..=limit).contains(&g) {
                    return Err(self.err(
                        span(gap),
                        format!(
                            "max_gap = {g} is out of range for a {}-bit counter: it must be 1 to \
                             {limit}",
                            layout.len
                        ),
                        "here",
                        None,
                    ));
                }
                CounterMode::Check { max_gap: g as u8 }
            }
            Some(other) => {
                return Err(self.err(
                    d.mode.as_ref().and_then(span),
                    format!("unknown counter mode `{other}`"),
                    "here",
                    Some("\"keep\", \"own\" or \"check\"".into()),
                ))
            }
        };
        if let (Some(gap), false) = (&d.max_gap, matches!(mode, CounterMode::Check { .. })) {
            return Err(self.err(
                span(gap),
                "`max_gap` only applies to `mode = \"check\"`",
                "here",
                None,
            ));
        }
        Ok(CounterSpec { layout, mode })
    }

    /// A message's `checksum = { ... }` (after its counter).
    fn checksum_decl(
        &mut self,
        m: u8,
        c: &Spanned<FieldDecl>,
    ) -> Result<ChecksumSpec, BindingFileError> {
        let d = c.get_ref();
        for (name, at) in [
            ("mode", d.mode.as_ref().map(|x| x.span())),
            ("max_gap", d.max_gap.as_ref().map(|x| x.span())),
        ] {
            if let Some(at) = at {
                return Err(self.err(
                    Some(at),
                    format!("`{name}` is a counter parameter, not a checksum's"),
                    "here",
                    Some("move it to the message's `counter = { ... }`".into()),
                ));
            }
        }
        let layout = self.field(m, c)?;
        let alg = d.algorithm.as_ref().ok_or_else(|| {
            self.err(
                span(c),
                "a checksum needs an `algorithm`",
                "here",
                Some(ALGORITHMS.into()),
            )
        })?;
        let name = alg.get_ref().as_str();
        // Which parameters the algorithm takes.
        let (takes_init, takes_id, takes_list) = match name {
            "xor" | "sum" => (true, false, false),
            "autosar_p1" => (false, true, false),
            "autosar_p2" | "volkswagen_mqb" => (false, false, true),
            _ => (false, false, false),
        };
        for (param, at, ok) in [
            ("init", d.init.as_ref().map(|x| x.span()), takes_init),
            ("data_id", d.data_id.as_ref().map(|x| x.span()), takes_id),
            (
                "data_id_mode",
                d.data_id_mode.as_ref().map(|x| x.span()),
                takes_id,
            ),
            (
                "data_id_list",
                d.data_id_list.as_ref().map(|x| x.span()),
                takes_list,
            ),
        ] {
            if let (Some(at), false) = (at, ok) {
                return Err(self.err(
                    Some(at),
                    format!("algorithm `{name}` takes no `{param}`"),
                    "here",
                    Some(
                        "`init` is for \"xor\" and \"sum\", `data_id` and `data_id_mode` for \
                         \"autosar_p1\", `data_id_list` for \"autosar_p2\""
                            .into(),
                    ),
                ));
            }
        }
        let counter = self.messages[m as usize].counter.map(|c| c.layout);
        let need_counter = |this: &Self, what: &str| -> Result<Layout, BindingFileError> {
            counter.ok_or_else(|| {
                this.err(
                    span(c),
                    format!(
                        "{what} reads the message's alive counter, but the message declares none"
                    ),
                    "here",
                    Some(
                        "add `counter = { signal = \"...\", mode = \"check\", max_gap = 1 }`"
                            .into(),
                    ),
                )
            })
        };
        let kind = match name {
            "toyota" => ChecksumKind::Toyota,
            "xor" => ChecksumKind::Xor,
            "sum" => ChecksumKind::Sum,
            "honda" => ChecksumKind::Honda,
            "hyundai_nibble" => ChecksumKind::HyundaiNibble,
            "hyundai_crc8" => ChecksumKind::HyundaiCrc8,
            "tesla" => ChecksumKind::Tesla,
            "autosar_p1" => {
                let id = d.data_id.as_ref().ok_or_else(|| {
                    self.err(
                        span(c),
                        "an AUTOSAR profile 1 checksum needs its 16-bit `data_id`",
                        "here",
                        Some("e.g. `data_id = 0x123` (from the communication matrix)".into()),
                    )
                })?;
                let data_id = u16::try_from(*id.get_ref()).map_err(|_| {
                    self.err(
                        span(id),
                        format!(
                            "data_id = {} does not fit 16 bits (0 to 0xFFFF)",
                            id.get_ref()
                        ),
                        "here",
                        None,
                    )
                })?;
                let mode = match d.data_id_mode.as_ref().map(|x| x.get_ref().as_str()) {
                    None | Some("both") => DataIdMode::Both,
                    Some("low") => DataIdMode::Low,
                    Some("alt") => DataIdMode::Alt,
                    Some(other) => {
                        let help = if other == "nibble" {
                            "the `nibble` mode (the data ID's high nibble sent in the frame) is \
                             not supported; \"both\", \"alt\" or \"low\""
                        } else {
                            "\"both\", \"alt\" or \"low\""
                        };
                        return Err(self.err(
                            d.data_id_mode.as_ref().and_then(span),
                            format!("unknown data_id_mode `{other}`"),
                            "here",
                            Some(help.into()),
                        ));
                    }
                };
                let counter = if mode == DataIdMode::Alt {
                    need_counter(self, "data_id_mode = \"alt\"")?
                } else {
                    counter.unwrap_or(Layout {
                        start: 0,
                        len: 0,
                        order: ByteOrder::Intel,
                        signed: false,
                        offset: 0,
                        float: false,
                    })
                };
                ChecksumKind::E2eP1 {
                    data_id,
                    mode,
                    counter,
                }
            }
            "autosar_p2" | "volkswagen_mqb" => {
                let list = d.data_id_list.as_ref().ok_or_else(|| {
                    self.err(
                        span(c),
                        format!("algorithm `{name}` needs its `data_id_list` of 16 bytes"),
                        "here",
                        Some(
                            "one data-ID byte per counter value 0..15 (VW MQB: the message's \
                             magic bytes, e.g. opendbc's `volkswagen_mqb_checksum`)"
                                .into(),
                        ),
                    )
                })?;
                if list.get_ref().len() != DATA_ID_LIST_LEN {
                    return Err(self.err(
                        span(list),
                        format!(
                            "data_id_list has {} entries; it needs one per counter value, {}",
                            list.get_ref().len(),
                            DATA_ID_LIST_LEN
                        ),
                        "here",
                        None,
                    ));
                }
                let mut data_ids = [0u8; DATA_ID_LIST_LEN];
                for (slot, v) in data_ids.iter_mut().zip(list.get_ref()) {
                    *slot = u8::try_from(*v.get_ref()).map_err(|_| {
                        self.err(
                            span(v),
                            format!("{} is not a byte (0 to 255)", v.get_ref()),
                            "here",
                            None,
                        )
                    })?;
                }
                ChecksumKind::E2eP2 {
                    data_ids,
                    counter: need_counter(self, &format!("algorithm `{name}`"))?,
                }
            }
            other => {
                return Err(self.err(
                    span(alg),
                    format!("unknown checksum algorithm `{other}`"),
                    "here",
                    Some(ALGORITHMS.into()),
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
        let spec = ChecksumSpec {
            layout,
            kind,
            init: d.init.as_ref().map(|i| *i.get_ref()).unwrap_or(0),
        };
        let len = self.messages[m as usize].len;
        if kind.needs_whole_byte() && !spec.is_whole_byte(len) {
            return Err(self.err(
                span(c),
                format!(
                    "algorithm `{name}` leaves the checksum byte out of its computation, so its \
                     field must be one whole data byte (8 bits, byte aligned); this one is \
                     {}|{}@{}",
                    layout.start,
                    layout.len,
                    if layout.order == ByteOrder::Intel {
                        1
                    } else {
                        0
                    }
                ),
                "here",
                None,
            ));
        }
        Ok(spec)
    }
}
