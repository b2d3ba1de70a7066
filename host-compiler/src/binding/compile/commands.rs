//! Commands: the shielded command signal, its bins (one per action) and
//! the representative raw value sent for each action, certified to
//! classify back into its own action.

use super::*;
use shield_core::binding::MAX_MESSAGE_LEN;

impl<'b> Compiler<'b> {
    #[allow(clippy::type_complexity)]
    pub(super) fn command(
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
        let descending = r.factor < 0.0;
        let mut raw_thr = Vec::new();
        for &t in thr {
            raw_thr.push(threshold_of(t, &r).map_err(|why| {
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
            let raw = self.encode_send(x, name, v, &c.signal, &r)?;
            // Floats are classified by their key, integers by their value.
            let read = if r.layout.float {
                r.layout.float_key(raw as u64)
            } else {
                raw
            };
            let bin = bin_of(read, &raw_thr, descending);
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

impl Compiler<'_> {
    /// The raw value of physical value `x` (given for action `name` at
    /// `at`) in signal `signal`, or a diagnostic naming the signal's range
    /// or the nearest values it can carry.
    fn encode_send(
        &self,
        x: f64,
        name: &str,
        at: &Spanned<f64>,
        signal: &Spanned<SignalRef>,
        r: &Resolved,
    ) -> Result<i64, BindingFileError> {
        let raw = if r.layout.float {
            float_bits(x, &r.layout).map(|bits| bits as i64)
        } else {
            send_raw(x, r.factor, r.offset, r.layout.raw_range())
        };
        raw.map_err(|e| {
            let sig = signal_name(signal);
            let scale = format!("factor {:?}, offset {:?}", r.factor, r.offset);
            let shown = |p: f64| format!("{:?}", rounded(p, r.factor, r.offset));
            match e {
                SendError::OutOfRange { lo, hi } => self.err(
                    span(at),
                    format!(
                        "send = {x:?} for `{name}` cannot be encoded in {sig}: its values are \
                         {} to {} ({}-bit {}, {scale})",
                        shown(lo),
                        shown(hi),
                        r.layout.len,
                        if r.layout.signed {
                            "signed"
                        } else {
                            "unsigned"
                        }
                    ),
                    "out of range",
                    None,
                ),
                SendError::Inexact { below, above } => {
                    let nearest: Vec<String> = below.into_iter().chain(above).map(shown).collect();
                    self.err(
                        span(at),
                        format!(
                            "send = {x:?} for `{name}` is not a value of {sig} ({scale}): the \
                             nearest {} {}",
                            if nearest.len() == 1 { "is" } else { "are" },
                            nearest.join(" and ")
                        ),
                        "not encodable",
                        Some(
                            "the gateway writes raw values: give a value raw * factor + offset \
                             that the signal can carry"
                                .into(),
                        ),
                    )
                }
            }
        })
    }

    /// The `[[command.set]]` signals of the command's message `message`
    /// (whose command signal is at `command`) and their raw values, `sets`
    /// per action, action-major. Every action the shield may emit needs a
    /// value in every set; a set may not overlap the command signal,
    /// another set, or the message's checksum or counter (a later write
    /// would silently undo an earlier one).
    pub(super) fn command_sets(
        &mut self,
        target: &BindingTarget,
        message: u8,
        command: Layout,
    ) -> Result<(Vec<Layout>, Vec<i64>), BindingFileError> {
        let decls = &self.b.file.command.get_ref().set;
        if decls.len() > MAX_COMMAND_SETS {
            return Err(self.b.capacity("command sets", MAX_COMMAND_SETS));
        }
        let msg = self.messages[message as usize];
        let mut taken: Vec<(PayloadBits, String)> =
            vec![(frame_bits(&command), "the command signal".to_string())];
        if let Some(cs) = &msg.checksum {
            taken.push((frame_bits(&cs.layout), "the message's checksum".into()));
        }
        if let Some(cn) = &msg.counter {
            taken.push((frame_bits(&cn.layout), "the message's counter".into()));
        }
        let mut resolved = Vec::new();
        for d in decls {
            let r = self.resolve(&d.signal)?;
            if r.message != message {
                return Err(self.err(
                    span(&d.signal),
                    "a `[[command.set]]` signal must be in the command signal's message",
                    "in another message",
                    Some("the shield rewrites one frame per command".into()),
                ));
            }
            if r.factor == 0.0 || !r.factor.is_finite() {
                return Err(self.err(
                    span(&d.signal),
                    "a set signal's factor must be a non-zero number",
                    "here",
                    None,
                ));
            }
            let bits = frame_bits(&r.layout);
            if let Some((_, what)) = taken.iter().find(|(t, _)| t.overlaps(&bits)) {
                return Err(self.err(
                    span(&d.signal),
                    format!("this signal shares bits with {what}"),
                    "overlaps",
                    Some("each bit of the command frame is written by one field".into()),
                ));
            }
            taken.push((bits, signal_name(&d.signal)));
            resolved.push(r);
        }
        let mut per_set = Vec::new();
        for (d, r) in decls.iter().zip(&resolved) {
            let map = d.send.get_ref();
            if let Some(name) = map.keys().find(|n| !target.action_names.contains(n)) {
                return Err(self.err(
                    span(&d.send),
                    format!("`send` names `{name}`, which is not an action of the table"),
                    "here",
                    Some(format!(
                        "the table's actions are: {}",
                        target.action_names.join(", ")
                    )),
                ));
            }
            let mut raws = Vec::new();
            for (id, name) in target.action_names.iter().enumerate() {
                let can_emit = target
                    .emittable
                    .as_ref()
                    .is_none_or(|e| e.get(id).copied().unwrap_or(true));
                let Some(v) = map.get(name) else {
                    if can_emit {
                        return Err(self.err(
                            span(&d.send),
                            format!("`send` of this set has no value for action `{name}`"),
                            "here",
                            Some("every action the shield may emit writes every set signal".into()),
                        ));
                    }
                    // Never emitted: the entry is never read.
                    raws.push(0);
                    continue;
                };
                raws.push(self.encode_send(*v.get_ref(), name, v, &d.signal, r)?);
            }
            per_set.push(raws);
        }
        let mut set_send = Vec::new();
        for a in 0..target.action_names.len() {
            set_send.extend(per_set.iter().map(|raws| raws[a]));
        }
        Ok((resolved.iter().map(|r| r.layout).collect(), set_send))
    }
}

/// The bits of the payload that `layout` occupies, as a mask over the
/// longest payload.
fn frame_bits(layout: &Layout) -> PayloadBits {
    let mut data = [0u8; MAX_MESSAGE_LEN];
    let ones = if layout.len >= 64 {
        u64::MAX
    } else {
        (1u64 << layout.len) - 1
    };
    layout.insert(&mut data, ones);
    PayloadBits(data)
}

/// A set of payload bits.
#[derive(Clone, Copy)]
struct PayloadBits([u8; MAX_MESSAGE_LEN]);

impl PayloadBits {
    /// Whether the two sets share a bit.
    fn overlaps(&self, other: &PayloadBits) -> bool {
        self.0.iter().zip(&other.0).any(|(a, b)| a & b != 0)
    }
}

/// Why a `send` value has no raw value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::binding) enum SendError {
    /// Outside the signal's physical range `lo..=hi` (or not finite).
    OutOfRange { lo: f64, hi: f64 },
    /// Between two values of the signal (`None`: none on that side).
    Inexact {
        below: Option<f64>,
        above: Option<f64>,
    },
}

/// The raw value whose physical value `raw * factor + offset` is `x`: exact
/// up to the rounding of that formula in `f64` (4 units of the last place
/// of its largest term: the DBC's decimal factor and offset and the value
/// itself are rounded to binary, so `1644 * 0.005 - 7.22` is
/// `1.0000000000000009`), within the raw range `lo..=hi`. `factor` is
/// finite and non-zero.
pub(super) fn send_raw(
    x: f64,
    factor: f64,
    offset: f64,
    (lo, hi): (i128, i128),
) -> Result<i64, SendError> {
    let (p_lo, p_hi) = {
        let (a, b) = (phys(lo, factor, offset), phys(hi, factor, offset));
        (a.min(b), a.max(b))
    };
    let out = SendError::OutOfRange { lo: p_lo, hi: p_hi };
    if !x.is_finite() {
        return Err(out);
    }
    let est = (x - offset) / factor;
    if !est.is_finite() || est < lo as f64 - 2.0 || est > hi as f64 + 2.0 {
        return Err(out);
    }
    let base = est.floor() as i128;
    let near = |raw: i128| {
        let p = phys(raw, factor, offset);
        let m = (raw as f64 * factor).abs().max(offset.abs()).max(x.abs());
        (p - x).abs() <= 4.0 * f64::EPSILON * m
    };
    let candidates = (base - 2..=base + 2).filter(|r| (lo..=hi).contains(r));
    if let Some(raw) = candidates.clone().find(|&r| near(r)) {
        return i64::try_from(raw).map_err(|_| out);
    }
    if x < p_lo || x > p_hi {
        return Err(out);
    }
    let values = candidates.map(|r| phys(r, factor, offset));
    let below = values.clone().filter(|&p| p < x).reduce(f64::max);
    let above = values.filter(|&p| p > x).reduce(f64::min);
    Err(SendError::Inexact { below, above })
}

/// How the binding names the command signal, for messages.
fn signal_name(s: &Spanned<SignalRef>) -> String {
    match s.get_ref() {
        SignalRef::Name(n) => format!("`{}`", n.rsplit('.').next().unwrap_or(n)),
        SignalRef::Inline(_) => "the command signal".into(),
    }
}

/// `p` with as many decimals as the DBC factor and offset have (so that
/// `-301 * 0.01` shows as `-3.01`, not `-3.0100000000000002`).
pub(super) fn rounded(p: f64, factor: f64, offset: f64) -> f64 {
    let decimals = |v: f64| {
        (0..=17usize)
            .find(|&d| format!("{v:.d$}").parse::<f64>() == Ok(v))
            .unwrap_or(17)
    };
    let d = decimals(factor).max(decimals(offset));
    format!("{p:.d$}").parse().unwrap_or(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn send_values_encode_up_to_the_rounding_of_the_formula() {
        let i16r = (-32768, 32767);
        assert_eq!(send_raw(-3.0, 0.001, 0.0, i16r), Ok(-3000));
        assert_eq!(send_raw(-3.01, 0.001, 0.0, i16r), Ok(-3010));
        assert_eq!(send_raw(-3.01, 0.01, 0.0, i16r), Ok(-301));
        // VW ACS_Sollbeschl: 1644 * 0.005 - 7.22 = 1.0000000000000009.
        assert_eq!(send_raw(1.0, 0.005, -7.22, (0, 2047)), Ok(1644));
        assert_eq!(
            send_raw(-3.005, 0.01, 0.0, i16r),
            Err(SendError::Inexact {
                below: Some(-301.0 * 0.01),
                above: Some(-3.0)
            })
        );
        assert!(matches!(
            send_raw(-40.0, 0.001, 0.0, i16r),
            Err(SendError::OutOfRange { .. })
        ));
        assert!(matches!(
            send_raw(f64::NAN, 0.001, 0.0, i16r),
            Err(SendError::OutOfRange { .. })
        ));
        // Negative factor.
        assert_eq!(send_raw(2.0, -0.5, 0.0, (-128, 127)), Ok(-4));
        assert!(matches!(
            send_raw(0.2, -0.5, 0.0, (-128, 127)),
            Err(SendError::Inexact { .. })
        ));
        assert_eq!(rounded(-301.0 * 0.01, 0.01, 0.0), -3.01);
        assert_eq!(format!("{:?}", rounded(-3.0, 0.01, 0.0)), "-3.0");
    }
}
