//! End-to-end protection: a message of the binding whose DBC definition has
//! a checksum or a counter must declare it (or say that the signal only
//! looks like one), so that the gateway never forwards a rewritten frame
//! with a stale checksum or takes a frame without checking it.
//!
//! The name rule is documented in `docs/binding-format.md` ("Checksums and
//! counters of the DBC").

use super::*;

/// What a DBC signal's name says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protection {
    /// A checksum or CRC.
    Checksum,
    /// A message (alive, rolling) counter.
    Counter,
}

impl Protection {
    fn noun(self) -> &'static str {
        match self {
            Protection::Checksum => "checksum",
            Protection::Counter => "counter",
        }
    }
}

/// The words of a signal name: split at `_` (and every other character
/// that is not a letter or digit) and at camel-case boundaries
/// (`AliveCounter` → `alive`, `counter`; `PASCheck` → `pas`, `check`),
/// lower-cased, trailing digits dropped (`ChkSum3` → `chk`, `sum`).
fn words(name: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in name.split(|c: char| !c.is_ascii_alphanumeric()) {
        let chars: Vec<char> = part.chars().collect();
        let mut word = String::new();
        for (i, &c) in chars.iter().enumerate() {
            let boundary = i > 0
                && c.is_ascii_uppercase()
                && (chars[i - 1].is_ascii_lowercase()
                    || (chars[i - 1].is_ascii_uppercase()
                        && chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase())));
            if boundary && !word.is_empty() {
                out.push(std::mem::take(&mut word));
            }
            word.push(c.to_ascii_lowercase());
        }
        if !word.is_empty() {
            out.push(word);
        }
    }
    out.into_iter()
        .map(|w| w.trim_end_matches(|c: char| c.is_ascii_digit()).to_owned())
        .filter(|w| !w.is_empty())
        .collect()
}

/// Whether a DBC signal name is evidently a checksum or a counter (the
/// rule of `docs/binding-format.md`). Checksum: a word `checksum`,
/// `chksum`, `checksumme` or `crc`, a word ending in `checksum`, or the
/// words `chk`/`check` followed by `sum` (`ChkSum`, `CheckSum`). Counter: a
/// word `counter`, `cnt` or `zaehler`, a word ending in `counter`, a word
/// beginning with `alive`, or `msg` followed by `count`. Checksum wins when
/// both match.
pub fn protection_of(name: &str) -> Option<Protection> {
    let w = words(name);
    let pair = |a: &[&str], b: &str| {
        w.windows(2)
            .any(|p| a.contains(&p[0].as_str()) && p[1] == b)
    };
    let checksum = w.iter().any(|x| {
        matches!(x.as_str(), "checksum" | "chksum" | "checksumme" | "crc")
            || x.ends_with("checksum")
    }) || pair(&["chk", "check"], "sum");
    if checksum {
        return Some(Protection::Checksum);
    }
    let counter = w.iter().any(|x| {
        matches!(x.as_str(), "counter" | "cnt" | "zaehler")
            || x.ends_with("counter")
            || x.starts_with("alive")
    }) || pair(&["msg"], "count");
    counter.then_some(Protection::Counter)
}

/// The frame bits of a layout, as a mask over the 8 data bytes.
fn bits(layout: &Layout) -> u64 {
    let mut d = [0u8; 8];
    layout.insert(&mut d, u64::MAX);
    u64::from_le_bytes(d)
}

impl<'b> Compiler<'b> {
    /// Refuses a message of the binding whose DBC definition has a checksum
    /// or counter signal that the binding neither declares (a `checksum` /
    /// `counter` whose field covers the signal) nor lists in
    /// `not_protection`. `command`: the command message's index.
    pub(super) fn check_protection(&self, command: u8) -> Result<(), BindingFileError> {
        let decls = &self.b.file.message;
        // `not_protection` names signals of the message's DBC definition.
        for (m, origin) in self.messages.iter().zip(&self.origins) {
            let Some(decl) = origin.decl.map(|d| &decls[d]) else {
                continue;
            };
            let Some(list) = &decl.not_protection else {
                continue;
            };
            let dm = self.b.dbc.as_ref().and_then(|d| d.message_by_key(m.key));
            let Some(dm) = dm else {
                return Err(self.err(
                    span(list),
                    "`not_protection` lists signals of a DBC message, but this message is not in \
                     the DBC file",
                    "here",
                    None,
                ));
            };
            for name in list.get_ref() {
                let Some(sig) = dm.signal(name.get_ref()) else {
                    return Err(self.err(
                        span(name),
                        format!("message `{}` has no signal `{}`", dm.name, name.get_ref()),
                        "unknown signal",
                        similar(name.get_ref(), dm.signals.iter().map(|s| s.name.as_str())),
                    ));
                };
                let declared = [m.checksum.map(|c| c.layout), m.counter.map(|c| c.layout)];
                if let Some(layout) = sig.layout() {
                    if declared
                        .iter()
                        .flatten()
                        .any(|l| bits(l) & bits(&layout) != 0)
                    {
                        return Err(self.err(
                            span(name),
                            format!(
                                "`{}` is declared as this message's checksum or counter and \
                                 listed in `not_protection`",
                                name.get_ref()
                            ),
                            "here",
                            Some("keep one of the two".into()),
                        ));
                    }
                }
            }
        }
        let Some(dbc) = &self.b.dbc else {
            return Ok(());
        };
        for (i, (m, origin)) in self.messages.iter().zip(&self.origins).enumerate() {
            let Some(dm) = dbc.message_by_key(m.key) else {
                continue;
            };
            let decl = origin.decl.map(|d| &decls[d]);
            let exempt = |s: &str| {
                decl.and_then(|d| d.not_protection.as_ref())
                    .is_some_and(|l| l.get_ref().iter().any(|n| n.get_ref() == s))
            };
            // Checksums first: a stale checksum is the worse loss.
            let kinds = [Protection::Checksum, Protection::Counter];
            for (kind, sig) in kinds
                .iter()
                .flat_map(|&k| dm.signals.iter().map(move |s| (k, s)))
            {
                if protection_of(&sig.name) != Some(kind) || exempt(&sig.name) {
                    continue;
                }
                let field = match kind {
                    Protection::Checksum => m.checksum.map(|c| c.layout),
                    Protection::Counter => m.counter.map(|c| c.layout),
                };
                // The declared field covers every bit of the signal. (A
                // signal that fits no classic frame is never bound.)
                let covered = match (field, sig.layout()) {
                    (Some(f), Some(s)) => bits(&s) & !bits(&f) == 0,
                    (_, None) => true,
                    (None, Some(_)) => false,
                };
                if covered {
                    continue;
                }
                let noun = kind.noun();
                let what = if field.is_some() {
                    format!("the binding's {noun} field does not cover it")
                } else {
                    format!("the binding declares no {noun} for it")
                };
                let why = match (kind, i as u8 == command) {
                    (Protection::Checksum, true) => {
                        "command frames the gateway rewrites would carry a stale checksum, and \
                         command frames with a wrong one would be taken as proposals"
                    }
                    (Protection::Checksum, false) => {
                        "frames with a wrong checksum would be taken as valid signal values"
                    }
                    (Protection::Counter, true) => {
                        "the binding would not say whether rewritten command frames keep the \
                         controller's counter (`mode = \"keep\"`) or carry the gateway's own \
                         (`mode = \"own\"`)"
                    }
                    (Protection::Counter, false) => {
                        "the binding would not account for the message's end-to-end counter"
                    }
                };
                let example = match kind {
                    Protection::Checksum => format!(
                        "checksum = {{ signal = \"{}\", algorithm = \"toyota\" }}` (or the \
                         message's algorithm: \"xor\", \"sum\", \"autosar_p1\", \
                         \"autosar_p2\", \"honda\", \"hyundai_nibble\", \"hyundai_crc8\", \
                         \"tesla\"; see docs/binding-format.md",
                        sig.name
                    ),
                    Protection::Counter => format!(
                        "counter = {{ signal = \"{}\", mode = \"keep\" }}` (or `mode = \"own\"` \
                         for the gateway's own numbering",
                        sig.name
                    ),
                };
                let entry = if decl.is_some() {
                    "its [[message]]".to_string()
                } else {
                    format!("a [[message]] with name = \"{}\"", dm.name)
                };
                return Err(self.err(
                    origin.at.clone(),
                    format!(
                        "message `{}` ({:#x}) has a {noun} signal `{}` in the DBC, but {what}: \
                         {why}",
                        dm.name,
                        m.key & 0x1fff_ffff,
                        sig.name
                    ),
                    if decl.is_some() {
                        "declared here"
                    } else {
                        "the message is used here"
                    },
                    Some(format!(
                        "add `{example}) to {entry}, or, if `{}` is no {noun}, \
                         `not_protection = [\"{}\"]`{}",
                        sig.name,
                        sig.name,
                        if kind == Protection::Counter && i as u8 != command {
                            "; `mode = \"check\", max_gap = 1` also rejects frames whose \
                             counter is frozen or replayed"
                        } else {
                            ""
                        }
                    )),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_name_rule_on_real_dbc_names() {
        use Protection::*;
        for (name, want) in [
            ("CHECKSUM", Some(Checksum)),
            ("CHKSUM", Some(Checksum)),
            ("LW1_CRC", Some(Checksum)),
            ("MOB_CHECKSUM", Some(Checksum)),
            ("CR_VSM_ChkSum", Some(Checksum)),
            ("CF_Lkas_Chksum", Some(Checksum)),
            ("CF_Tcu_ChkSum3", Some(Checksum)),
            ("CheckSum_TCS1", Some(Checksum)),
            ("WHL_SPD_Checksum_LSB", Some(Checksum)),
            ("Checksumme_Motor_6", Some(Checksum)),
            ("COUNTER", Some(Counter)),
            ("MOB_COUNTER", Some(Counter)),
            ("ROL_CNT_ESP", Some(Counter)),
            ("CR_VSM_Alive", Some(Counter)),
            ("ALIVE", Some(Counter)),
            ("ALIVECNT", Some(Counter)),
            ("ESP12_AliveCounter", Some(Counter)),
            ("CF_Spas_AliveCnt", Some(Counter)),
            ("CF_Lkas_MsgCount", Some(Counter)),
            ("CF_Mdps_MsgCount2", Some(Counter)),
            ("Zaehler_Motor_6", Some(Counter)),
            ("ACCEL_CMD", None),
            ("SPEED", None),
            ("VSC08SUM", None),
            ("SUMMER", None),
            ("C_CountryCfg", None),
            ("CF_Gway_PASCheckSound", None),
            ("FINE_CHECK__RB_", None),
            ("SA_COUNT", None),
            ("Pas_Spkr_Rcnt_Alarm", None),
            ("Zylinderzaehler__3_2_2_", None),
        ] {
            assert_eq!(protection_of(name), want, "{name}");
        }
    }
}
