//! Tokens of the PRISM language.
//!
//! Keywords are lexed as identifiers and recognised by the parser, so that
//! the lexer stays a plain function from bytes to tokens with byte spans;
//! [`is_keyword`] lists the words that cannot be names, PRISM-games' `csg`,
//! `player` and `endplayer` included (one keyword set for every PRISM
//! reader, so a model means the same to the MDP and the game front end).

use super::ast::Span;

/// One token kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Tok {
    /// An identifier or keyword.
    Ident(String),
    /// An integer literal.
    Int(i64),
    /// A floating-point literal.
    Double(f64),
    /// A double-quoted string (label names).
    Str(String),
    /// `'` after an identifier in an assignment.
    Prime,
    /// Punctuation and operators.
    Punct(&'static str),
    /// End of input.
    Eof,
}

/// A token with its byte span.
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    /// What the token is.
    pub tok: Tok,
    /// Where it is.
    pub span: Span,
}

/// A lexical error: a message and the offending span.
#[derive(Debug, Clone, PartialEq)]
pub struct LexError {
    /// What is wrong.
    pub message: String,
    /// Where.
    pub span: Span,
}

/// Words that cannot be used as identifiers.
const KEYWORDS: &[&str] = &[
    "module",
    "endmodule",
    "const",
    "global",
    "formula",
    "label",
    "init",
    "endinit",
    "rewards",
    "endrewards",
    "system",
    "endsystem",
    "mdp",
    "dtmc",
    "ctmc",
    "pta",
    "smg",
    "csg",
    "player",
    "endplayer",
    "pomdp",
    "popta",
    "nondeterministic",
    "probabilistic",
    "stochastic",
    "int",
    "double",
    "bool",
    "true",
    "false",
    "rate",
    "func",
];

/// Whether `word` is a keyword of the PRISM language (PRISM-games' `csg`,
/// `player` and `endplayer` included), which cannot name anything.
pub fn is_keyword(word: &str) -> bool {
    KEYWORDS.contains(&word)
}

/// Operators, longest first so that greedy matching is correct.
const PUNCTS: &[&str] = &[
    "<=>", "..", "->", "=>", "<=", ">=", "!=", "(", ")", "[", "]", "{", "}", ";", ":", ",", "=",
    "<", ">", "+", "-", "*", "/", "!", "&", "|", "?",
];

/// Splits `src` into tokens; the last token is [`Tok::Eof`].
pub fn lex(src: &str) -> Result<Vec<Token>, LexError> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0usize;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && bytes.get(i + 1) == Some(&b'*') {
            let start = i;
            i += 2;
            loop {
                if i + 1 >= bytes.len() {
                    return Err(LexError {
                        message: "unterminated block comment".into(),
                        span: Span::new(start, start + 2),
                    });
                }
                if bytes[i] == b'*' && bytes[i + 1] == b'/' {
                    i += 2;
                    break;
                }
                i += 1;
            }
            continue;
        }
        let start = i;
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Ident(src[start..i].to_string()),
                span: Span::new(start, i),
            });
            continue;
        }
        if c.is_ascii_digit() || (c == b'.' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            out.push(lex_number(src, &mut i)?);
            continue;
        }
        if c == b'"' {
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                i += 1;
            }
            if i >= bytes.len() || bytes[i] != b'"' {
                return Err(LexError {
                    message: "unterminated string".into(),
                    span: Span::new(start, i),
                });
            }
            i += 1;
            out.push(Token {
                tok: Tok::Str(src[start + 1..i - 1].to_string()),
                span: Span::new(start, i),
            });
            continue;
        }
        if c == b'\'' {
            i += 1;
            out.push(Token {
                tok: Tok::Prime,
                span: Span::new(start, i),
            });
            continue;
        }
        if let Some(p) = PUNCTS.iter().find(|p| bytes[i..].starts_with(p.as_bytes())) {
            i += p.len();
            out.push(Token {
                tok: Tok::Punct(p),
                span: Span::new(start, i),
            });
            continue;
        }
        let ch = src[i..].chars().next().unwrap_or('?');
        return Err(LexError {
            message: format!("unexpected character {ch:?}"),
            span: Span::new(i, i + ch.len_utf8()),
        });
    }
    out.push(Token {
        tok: Tok::Eof,
        span: Span::new(bytes.len(), bytes.len()),
    });
    Ok(out)
}

/// Lexes an integer or double literal starting at `*i`.
fn lex_number(src: &str, i: &mut usize) -> Result<Token, LexError> {
    let bytes = src.as_bytes();
    let start = *i;
    let mut is_double = false;
    while *i < bytes.len() && bytes[*i].is_ascii_digit() {
        *i += 1;
    }
    // A '.' belongs to the number only when a digit follows: `0..N` is a range.
    if *i + 1 < bytes.len() && bytes[*i] == b'.' && bytes[*i + 1].is_ascii_digit() {
        is_double = true;
        *i += 1;
        while *i < bytes.len() && bytes[*i].is_ascii_digit() {
            *i += 1;
        }
    }
    if *i < bytes.len() && (bytes[*i] == b'e' || bytes[*i] == b'E') {
        let mut j = *i + 1;
        if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
            j += 1;
        }
        if j < bytes.len() && bytes[j].is_ascii_digit() {
            is_double = true;
            while j < bytes.len() && bytes[j].is_ascii_digit() {
                j += 1;
            }
            *i = j;
        }
    }
    let text = &src[start..*i];
    let span = Span::new(start, *i);
    let tok = if is_double {
        Tok::Double(text.parse().map_err(|_| LexError {
            message: format!("invalid number {text}"),
            span,
        })?)
    } else {
        Tok::Int(text.parse().map_err(|_| LexError {
            message: format!("integer {text} is too large"),
            span,
        })?)
    };
    Ok(Token { tok, span })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(src: &str) -> Vec<Tok> {
        lex(src).unwrap().into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn ranges_are_not_doubles() {
        assert_eq!(
            kinds("[0..N-1]"),
            vec![
                Tok::Punct("["),
                Tok::Int(0),
                Tok::Punct(".."),
                Tok::Ident("N".into()),
                Tok::Punct("-"),
                Tok::Int(1),
                Tok::Punct("]"),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn numbers_primes_and_comments() {
        assert_eq!(
            kinds("x'=1.5e-1 // c\n<=> /* b */ \"l\""),
            vec![
                Tok::Ident("x".into()),
                Tok::Prime,
                Tok::Punct("="),
                Tok::Double(0.15),
                Tok::Punct("<=>"),
                Tok::Str("l".into()),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn bad_character_has_span() {
        let e = lex("x @").unwrap_err();
        assert_eq!(e.span, Span::new(2, 3));
    }
}
