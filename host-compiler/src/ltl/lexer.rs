//! Tokens of the formula language, following Spot's lexical rules.
//!
//! Words are `[A-Za-z_.][A-Za-z0-9_.]*`. A word that is a keyword (`true`,
//! `false`, `xor`, `X F G U W R M Y O H S`) is that keyword. Otherwise, as in
//! Spot, a word that starts with `F`, `G` or `X` and is not made only of
//! those three letters is split: the first letter is the operator and the
//! rest is lexed again, unless the rest starts with a digit (`GFa` is
//! `G F a`, `Go` is `G o`, `G1` and `XF` are propositions).

use super::ast::Span;
use super::error::{source, LtlError};

/// A token kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Tok {
    /// `true`.
    True,
    /// `false`.
    False,
    /// A number (also `0`/`1` as constants, decided by the parser).
    Num(u64),
    /// An atomic proposition.
    Ap(String),
    /// `!`, `~`.
    Not,
    /// `&`, `&&`, `/\`.
    And,
    /// `|`, `||`, `\/`.
    Or,
    /// `xor`, `^`.
    Xor,
    /// `->`, `=>`.
    Implies,
    /// `<->`, `<=>`.
    Equiv,
    /// `X`.
    Next,
    /// `G`, `[]`.
    Globally,
    /// `F`, `<>`.
    Finally,
    /// `U`.
    Until,
    /// `W`.
    WeakUntil,
    /// `R`.
    Release,
    /// `M`.
    StrongRelease,
    /// `Y`.
    Yesterday,
    /// `O`.
    Once,
    /// `H`.
    Historically,
    /// `S`.
    Since,
    /// `(`.
    LParen,
    /// `)`.
    RParen,
    /// `[` (opening an interval).
    LBracket,
    /// `]`.
    RBracket,
    /// `,`, `..`, `:` (interval separators).
    Sep,
    /// End of input.
    Eof,
}

impl Tok {
    /// A human-readable description for diagnostics.
    pub fn describe(&self) -> String {
        match self {
            Tok::Ap(n) => format!("proposition `{n}`"),
            Tok::Num(n) => format!("number `{n}`"),
            Tok::Eof => "end of input".to_string(),
            other => format!("`{}`", other.text()),
        }
    }

    fn text(&self) -> &'static str {
        match self {
            Tok::True => "true",
            Tok::False => "false",
            Tok::Not => "!",
            Tok::And => "&",
            Tok::Or => "|",
            Tok::Xor => "xor",
            Tok::Implies => "->",
            Tok::Equiv => "<->",
            Tok::Next => "X",
            Tok::Globally => "G",
            Tok::Finally => "F",
            Tok::Until => "U",
            Tok::WeakUntil => "W",
            Tok::Release => "R",
            Tok::StrongRelease => "M",
            Tok::Yesterday => "Y",
            Tok::Once => "O",
            Tok::Historically => "H",
            Tok::Since => "S",
            Tok::LParen => "(",
            Tok::RParen => ")",
            Tok::LBracket => "[",
            Tok::RBracket => "]",
            Tok::Sep => ",",
            Tok::Num(_) | Tok::Ap(_) | Tok::Eof => "",
        }
    }
}

fn keyword(word: &str) -> Option<Tok> {
    Some(match word {
        "true" => Tok::True,
        "false" => Tok::False,
        "xor" => Tok::Xor,
        "X" => Tok::Next,
        "F" => Tok::Finally,
        "G" => Tok::Globally,
        "U" => Tok::Until,
        "W" => Tok::WeakUntil,
        "R" => Tok::Release,
        "M" => Tok::StrongRelease,
        "Y" => Tok::Yesterday,
        "O" => Tok::Once,
        "H" => Tok::Historically,
        "S" => Tok::Since,
        _ => return None,
    })
}

fn is_word_start(c: u8) -> bool {
    c.is_ascii_alphabetic() || c == b'_' || c == b'.'
}

fn is_word_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_' || c == b'.'
}

/// Splits `text` into tokens with spans; the last token is [`Tok::Eof`].
pub fn lex(text: &str) -> Result<Vec<(Tok, Span)>, LtlError> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let two = |s: &str| text[i..].starts_with(s);
        let (tok, len) = if two("<->") || two("<=>") {
            (Tok::Equiv, 3)
        } else if two("->") || two("=>") {
            (Tok::Implies, 2)
        } else if two("&&") || two("/\\") {
            (Tok::And, 2)
        } else if two("||") || two("\\/") {
            (Tok::Or, 2)
        } else if two("[]") {
            (Tok::Globally, 2)
        } else if two("<>") {
            (Tok::Finally, 2)
        } else if two("..") {
            (Tok::Sep, 2)
        } else {
            match c {
                b'!' | b'~' => (Tok::Not, 1),
                b'&' => (Tok::And, 1),
                b'|' => (Tok::Or, 1),
                b'^' => (Tok::Xor, 1),
                b'(' => (Tok::LParen, 1),
                b')' => (Tok::RParen, 1),
                b'[' => (Tok::LBracket, 1),
                b']' => (Tok::RBracket, 1),
                b',' | b':' => (Tok::Sep, 1),
                b'"' => {
                    let (name, end) = lex_quoted(text, i)?;
                    out.push((Tok::Ap(name), Span::new(i, end)));
                    i = end;
                    continue;
                }
                b'0'..=b'9' => {
                    let mut j = i;
                    while j < b.len() && b[j].is_ascii_digit() {
                        j += 1;
                    }
                    if j < b.len() && is_word_start(b[j]) && b[j] != b'.' {
                        return Err(unknown(text, i, word_end(b, j)));
                    }
                    let n = text[i..j].parse::<u64>().unwrap_or(u64::MAX);
                    out.push((Tok::Num(n), Span::new(i, j)));
                    i = j;
                    continue;
                }
                c if is_word_start(c) => {
                    let end = word_end(b, i);
                    lex_word(text, i, end, &mut out);
                    i = end;
                    continue;
                }
                _ => {
                    let ch_len = text[i..].chars().next().map_or(1, char::len_utf8);
                    return Err(unknown(text, i, i + ch_len));
                }
            }
        };
        out.push((tok, Span::new(i, i + len)));
        i += len;
    }
    out.push((Tok::Eof, Span::new(b.len(), b.len())));
    Ok(out)
}

fn word_end(b: &[u8], mut j: usize) -> usize {
    while j < b.len() && is_word_char(b[j]) {
        j += 1;
    }
    j
}

/// Lexes the word `text[start..end]` with Spot's prefix-splitting rule.
fn lex_word(text: &str, mut start: usize, end: usize, out: &mut Vec<(Tok, Span)>) {
    loop {
        let word = &text[start..end];
        if let Some(k) = keyword(word) {
            out.push((k, Span::new(start, end)));
            return;
        }
        let bytes = word.as_bytes();
        let splits =
            matches!(bytes[0], b'F' | b'G' | b'X') && bytes.len() > 1 && is_word_start(bytes[1]);
        if !splits {
            out.push((Tok::Ap(word.to_string()), Span::new(start, end)));
            return;
        }
        let op = match bytes[0] {
            b'F' => Tok::Finally,
            b'G' => Tok::Globally,
            _ => Tok::Next,
        };
        out.push((op, Span::new(start, start + 1)));
        start += 1;
    }
}

fn lex_quoted(text: &str, start: usize) -> Result<(String, usize), LtlError> {
    let mut name = String::new();
    let mut chars = text[start + 1..].char_indices();
    while let Some((k, ch)) = chars.next() {
        match ch {
            '"' => return Ok((name, start + 1 + k + 1)),
            '\\' => match chars.next() {
                Some((_, e)) => name.push(e),
                None => break,
            },
            c => name.push(c),
        }
    }
    Err(LtlError::UnterminatedString {
        src: source(text),
        span: Span::new(start, text.len()).into(),
    })
}

fn unknown(text: &str, start: usize, end: usize) -> LtlError {
    let found = text[start..end].to_string();
    let help = match found.as_str() {
        "{" | "}" | ";" | "*" | "[*" => {
            "SERE (regular expression) operators are not supported; use X, G, F, U, W, R, M and bounded operators".to_string()
        }
        "=" => "for equivalence write `<->`".to_string(),
        "-" | "<" | ">" => "implication is `->`, equivalence `<->`".to_string(),
        _ if found.starts_with(|c: char| c.is_ascii_digit()) => {
            "a proposition must not start with a digit; quote it: \"2fast\"".to_string()
        }
        _ => "operators: ! & | xor -> <-> X G F U W R M Y O H S; quote unusual proposition names: \"speed>30\"".to_string(),
    };
    LtlError::UnknownToken {
        src: source(text),
        span: Span::new(start, end).into(),
        found,
        help,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(s: &str) -> Vec<Tok> {
        lex(s).unwrap().into_iter().map(|(t, _)| t).collect()
    }

    #[test]
    fn spot_prefix_rules() {
        use Tok::*;
        assert_eq!(kinds("GFa"), vec![Globally, Finally, Ap("a".into()), Eof]);
        assert_eq!(kinds("Go"), vec![Globally, Ap("o".into()), Eof]);
        assert_eq!(kinds("G1"), vec![Ap("G1".into()), Eof]);
        assert_eq!(kinds("FG1"), vec![Finally, Ap("G1".into()), Eof]);
        assert_eq!(kinds("XF"), vec![Next, Finally, Eof]);
        assert_eq!(kinds("Gtrue"), vec![Globally, True, Eof]);
        assert_eq!(kinds("Ua"), vec![Ap("Ua".into()), Eof]);
        assert_eq!(kinds("\"x\\\"y\""), vec![Ap("x\"y".into()), Eof]);
    }

    #[test]
    fn operator_spellings() {
        use Tok::*;
        assert_eq!(
            kinds("a && b /\\ c || d \\/ e => f <=> g ^ h ~i [] <> j"),
            vec![
                Ap("a".into()),
                And,
                Ap("b".into()),
                And,
                Ap("c".into()),
                Or,
                Ap("d".into()),
                Or,
                Ap("e".into()),
                Implies,
                Ap("f".into()),
                Equiv,
                Ap("g".into()),
                Xor,
                Ap("h".into()),
                Not,
                Ap("i".into()),
                Globally,
                Finally,
                Ap("j".into()),
                Eof
            ]
        );
    }

    #[test]
    fn unknown_characters_are_reported() {
        assert!(matches!(lex("a # b"), Err(LtlError::UnknownToken { .. })));
        assert!(matches!(
            lex("\"abc"),
            Err(LtlError::UnterminatedString { .. })
        ));
        assert!(matches!(lex("{a}"), Err(LtlError::UnknownToken { .. })));
    }
}
