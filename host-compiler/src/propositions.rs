//! Resolving a formula's atomic propositions against a model, before the
//! DFA is built, with diagnostics a user can act on.
//!
//! A proposition is a model label, written bare (`bad`) or quoted
//! (`"bad"`). A quoted proposition that is not a label of a PRISM model is
//! a PRISM boolean expression over the model's variables, constants and
//! formulas (`G !"x=3 & y<2"`), as in Storm and PRISM property files; it is
//! evaluated on every explored state and added to the model as a label
//! named by its text. Any other proposition that is not a label is an
//! error that points at it, lists the model's labels and suggests the
//! closest ones by edit distance. Because the lexer splits a word that
//! starts with `F`, `G` or `X` the way Spot does (`Fence` is `F ence`),
//! such a split is named in the error, with the quoted label to write.

use std::sync::Arc;

use miette::{Diagnostic, NamedSource, SourceSpan};

use crate::ltl::lexer::{lex, Tok};
use crate::model::prism::Program;
use crate::model::Mdp;

/// Why a formula's propositions do not fit the model.
#[derive(Debug, thiserror::Error, Diagnostic)]
pub enum PropositionError {
    /// A proposition that is neither a label nor (quoted, on a PRISM model)
    /// an expression.
    #[error("the formula's proposition `{name}` is not a label of the model")]
    #[diagnostic(code(shieldc::unknown_proposition), help("{help}"))]
    NotALabel {
        /// The proposition.
        name: String,
        /// The formula.
        #[source_code]
        src: Arc<NamedSource<String>>,
        /// The proposition in the formula.
        #[label("{label}")]
        span: SourceSpan,
        /// What the underline says.
        label: String,
        /// Suggestions and the model's labels.
        help: String,
    },
    /// A quoted proposition of a PRISM model that is not a valid boolean
    /// expression over the model (the inner error points into its text).
    #[error("the quoted proposition `{name}` is neither a label nor a valid PRISM expression of the model")]
    #[diagnostic(code(shieldc::bad_expression_proposition))]
    BadExpression {
        /// The proposition's text.
        name: String,
        /// Why the expression was refused.
        #[diagnostic_source]
        error: Box<dyn Diagnostic + Send + Sync>,
    },
}

/// Checks every proposition of `formula` against the labels of `mdp`.
/// With the model's PRISM `program`, a quoted proposition that is not a
/// label is evaluated as an expression and added to `mdp.labels` under its
/// text (the name the DFA gives it). A formula that does not lex is left
/// to the DFA construction to report.
pub fn resolve(
    formula: &str,
    mdp: &mut Mdp,
    program: Option<&Program>,
) -> Result<(), PropositionError> {
    let Ok(tokens) = lex(formula) else {
        return Ok(());
    };
    for (tok, span) in tokens {
        let Tok::Ap(name) = tok else { continue };
        if mdp.label(&name).is_some() {
            continue;
        }
        let quoted = formula.as_bytes().get(span.start) == Some(&b'"');
        if quoted {
            if let Some(prog) = program {
                match prog.label(mdp, &name, &name) {
                    Ok(label) => {
                        mdp.labels.push(label);
                        continue;
                    }
                    // A bare word that is no label and no valid expression
                    // (an undeclared identifier) is most likely a mistyped
                    // label: say so, with the labels and suggestions.
                    Err(_) if name.bytes().all(is_word_char) => {}
                    Err(error) => {
                        return Err(PropositionError::BadExpression {
                            name: name.clone(),
                            error: Box::new(error),
                        })
                    }
                }
            }
        }
        return Err(not_a_label(
            formula,
            mdp,
            &name,
            span.start..span.end,
            quoted,
            program.is_some(),
        ));
    }
    Ok(())
}

/// The diagnostic of proposition `name` at `start..end` of `formula`.
fn not_a_label(
    formula: &str,
    mdp: &Mdp,
    name: &str,
    span: std::ops::Range<usize>,
    quoted: bool,
    is_prism: bool,
) -> PropositionError {
    let (start, end) = (span.start, span.end);
    let labels: Vec<&str> = mdp.labels.iter().map(|l| l.name.as_str()).collect();
    let mut help = Vec::new();
    let mut label = "not a label".to_string();
    // The whole word the lexer split the proposition off, if it did: the
    // word characters directly before it are the operators `F`, `G`, `X`.
    let bytes = formula.as_bytes();
    let mut word_start = start;
    while !quoted && word_start > 0 && is_word_char(bytes[word_start - 1]) {
        word_start -= 1;
    }
    if word_start < start {
        let word = &formula[word_start..end];
        let ops: Vec<String> = formula[word_start..start]
            .chars()
            .map(String::from)
            .collect();
        label = format!("`{word}` is read as `{} {name}`", ops.join(" "));
        let fix = if labels.contains(&word) {
            format!("; for the label `{word}` write \"{word}\" (quoted)")
        } else {
            format!("; to mean a proposition `{word}`, quote it: \"{word}\"")
        };
        help.push(format!(
            "as in Spot, a word that starts with F, G or X is split into that operator and the rest{fix}"
        ));
        add_suggestions(&mut help, &labels, name, Some(word));
    } else {
        add_suggestions(&mut help, &labels, name, None);
    }
    let is_variable = mdp
        .valuations
        .as_ref()
        .is_some_and(|v| v.names.iter().any(|n| n == name));
    if quoted && !is_prism {
        help.push(
            "quoted propositions are read as PRISM expressions only for PRISM models".to_string(),
        );
    } else if !quoted && is_variable {
        help.push(format!(
            "`{name}` is a variable of the model: write a quoted PRISM expression over it, e.g. \"{name}=1\""
        ));
    }
    help.push(format!(
        "the model's labels: {}",
        if labels.is_empty() {
            "(none)".to_string()
        } else {
            labels.join(", ")
        }
    ));
    PropositionError::NotALabel {
        name: name.to_string(),
        src: Arc::new(NamedSource::new("formula", formula.to_string())),
        // A split word is underlined whole.
        span: (word_start, end - word_start).into(),
        label,
        help: help.join("\n"),
    }
}

/// Adds "did you mean" for the labels closest to `name` (or to the whole
/// `word` a split came from), if any is close.
fn add_suggestions(help: &mut Vec<String>, labels: &[&str], name: &str, word: Option<&str>) {
    let mut best: Vec<(usize, &str)> = Vec::new();
    for &l in labels {
        let d = [Some(name), word]
            .into_iter()
            .flatten()
            .map(|w| edit_distance(w, l))
            .min()
            .unwrap_or(usize::MAX);
        // Close: at most a third of the longer name's characters differ
        // (at least one edit), the usual threshold for typos.
        let allowed = (name.chars().count().max(l.chars().count()) / 3).max(1);
        if d <= allowed && word != Some(l) {
            best.push((d, l));
        }
    }
    best.sort();
    let Some(&(d0, _)) = best.first() else { return };
    let names: Vec<String> = best
        .iter()
        .filter(|(d, _)| *d == d0)
        .map(|(_, l)| format!("`{l}`"))
        .collect();
    help.push(format!("did you mean {}?", names.join(" or ")));
}

fn is_word_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_' || c == b'.'
}

/// The Levenshtein distance of `a` and `b`, in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (diag + usize::from(ca != cb)).min(up + 1).min(row[j] + 1);
            diag = up;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distances() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("crash", "crash"), 0);
        assert_eq!(edit_distance("crsh", "crash"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
    }
}
