//! Messages: the CAN messages the binding reads or writes, their slots in
//! the section, staleness and integrity settings.

use super::*;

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
}
