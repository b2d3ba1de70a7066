//! Commands: the shielded command signal, its bins (one per action) and
//! the representative raw value sent for each action, certified to
//! classify back into its own action.

use super::*;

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
