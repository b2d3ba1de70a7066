//! Variables: each of the table encoder's variables sourced from a
//! binding signal (observed with thresholds or bins), checked against the
//! encoder's names and put in its order.

use super::*;

impl<'b> Compiler<'b> {
    pub(super) fn variable_source(
        &mut self,
        v: &VariableDecl,
        lo: i32,
        hi: i32,
        maps: &[crate::binding::file::AffineDecl],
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
                    let raw = threshold_of(t, &r).map_err(|why| {
                        self.err(
                            span(thr),
                            format!("threshold {t} cannot separate values: {why}"),
                            "here",
                            None,
                        )
                    })?;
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
    pub(super) fn in_encoder_order(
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
}
