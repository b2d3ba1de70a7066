//! Names that reach a terminal or a reviewer: action, label and variable
//! names read from model files, and their safe display.
//!
//! A name with a control character (an ANSI escape `ESC [ …`, a carriage
//! return, a backspace) or an invisible formatting character (bidirectional
//! overrides, zero-width spaces) can print as another name, so a reviewer
//! of `shieldc inspect` or of a diagnostic could read a different model
//! than the one compiled. The model readers refuse such names
//! ([`forbidden_char`]); output that shows names from a table, which any
//! tool may have written, escapes them ([`display`]).

use std::borrow::Cow;

/// The first character of `name` that may not appear in a name: a Unicode
/// control character (C0, DEL, C1) or an invisible format character that
/// reorders or hides text (U+200B–U+200F, U+202A–U+202E, U+2060–U+2069,
/// U+FEFF).
///
/// ```
/// use host_compiler::names::forbidden_char;
/// assert_eq!(forbidden_char("brake"), None);
/// assert_eq!(forbidden_char("br\u{1b}[2Jake"), Some('\u{1b}'));
/// assert_eq!(forbidden_char("safe\u{202e}"), Some('\u{202e}'));
/// ```
pub fn forbidden_char(name: &str) -> Option<char> {
    name.chars().find(|&c| is_forbidden(c))
}

fn is_forbidden(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2060}'..='\u{2069}' | '\u{feff}')
}

/// Why `name` (a `what`, e.g. "action name") is refused, or `None` when it
/// may be used.
pub fn refusal(what: &str, name: &str) -> Option<String> {
    forbidden_char(name).map(|c| {
        format!(
            "{what} {} contains the control or invisible character U+{:04X}, which could \
             print as another name",
            display(name),
            c as u32
        )
    })
}

/// `name` for display: unchanged when it has no forbidden character and no
/// backslash, else with each forbidden character written as `\u{…}` and
/// each backslash doubled, so the result is unambiguous.
///
/// ```
/// use host_compiler::names::display;
/// assert_eq!(display("brake"), "brake");
/// assert_eq!(display("br\u{1b}ake"), "br\\u{1b}ake");
/// ```
pub fn display(name: &str) -> Cow<'_, str> {
    if forbidden_char(name).is_none() && !name.contains('\\') {
        return Cow::Borrowed(name);
    }
    let mut out = String::with_capacity(name.len() + 8);
    for c in name.chars() {
        if is_forbidden(c) {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        } else if c == '\\' {
            out.push_str("\\\\");
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}
