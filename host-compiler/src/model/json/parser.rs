//! The reader's own JSON parser: values with their byte spans, so that
//! every diagnostic points at the offending value; duplicate object keys
//! and nesting past [`MAX_DEPTH`] are refused.

use super::*;

/// Deepest nesting of JSON arrays/objects accepted.
pub(super) const MAX_DEPTH: usize = 64;

/// A JSON value with its byte span.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct J {
    pub(super) v: V,
    pub(super) start: usize,
    pub(super) end: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) enum V {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
    /// The root object's `transitions`, read by [`compact::parse`].
    Compact(Box<compact::Compact>),
    /// The root object's `valuations`, read by [`compact::parse_int_rows`].
    Rows(Box<compact::IntRows>),
}

/// A reader of [`compact`]: the flat value at a position and the position
/// after it, or `None` for a value of another shape.
type FlatReader<T> = fn(&[u8], usize) -> Option<(T, usize)>;

pub(super) struct Parser<'a> {
    pub(super) b: &'a [u8],
    pub(super) text: &'a str,
    pub(super) pos: usize,
    pub(super) src: &'a LazySource<'a>,
}

impl Parser<'_> {
    pub(super) fn err(&self, message: impl Into<String>, start: usize, end: usize) -> ModelError {
        let start = start.min(self.b.len());
        ModelError::Syntax {
            message: message.into(),
            src: self.src.get(),
            span: (start, end.max(start).min(self.b.len()) - start).into(),
        }
    }

    pub(super) fn ws(&mut self) {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// A value of the root object read by one of [`compact`]'s flat
    /// readers (`read` gives the value and where it ends, or `None` when
    /// the value has another shape), else as a tree.
    fn flat<T>(
        &mut self,
        depth: usize,
        read: FlatReader<T>,
        wrap: fn(Box<T>) -> V,
    ) -> Result<J, ModelError> {
        self.ws();
        let start = self.pos;
        match read(self.b, start) {
            Some((flat, end)) => {
                self.pos = end;
                Ok(J {
                    v: wrap(Box::new(flat)),
                    start,
                    end,
                })
            }
            None => self.value(depth),
        }
    }

    pub(super) fn value(&mut self, depth: usize) -> Result<J, ModelError> {
        self.ws();
        let start = self.pos;
        if depth > MAX_DEPTH {
            return Err(self.err(
                format!("nested deeper than {MAX_DEPTH} levels"),
                start,
                start + 1,
            ));
        }
        let Some(&c) = self.b.get(self.pos) else {
            return Err(self.err("unexpected end of input", start, start));
        };
        let v = match c {
            b'{' => {
                self.pos += 1;
                let mut fields: Vec<(String, J)> = Vec::new();
                // Keys seen so far, hashed once an object is large enough
                // for a linear scan to matter (an adversarial object of
                // 10^5 keys must not take 10^10 comparisons).
                let mut seen = std::collections::HashSet::new();
                self.ws();
                if self.b.get(self.pos) == Some(&b'}') {
                    self.pos += 1;
                } else {
                    loop {
                        self.ws();
                        let ks = self.pos;
                        let V::Str(k) = self.value(depth + 1)?.v else {
                            return Err(self.err("expected a string key", ks, self.pos));
                        };
                        // Duplicate keys are refused: JSON leaves their
                        // meaning open and readers disagree (jq and Python
                        // keep the last value), so a reviewer could read
                        // another model than the one compiled.
                        let duplicate = if fields.len() < 16 {
                            fields.iter().any(|(x, _)| *x == k)
                        } else {
                            if seen.is_empty() {
                                seen.extend(fields.iter().map(|(x, _)| x.clone()));
                            }
                            !seen.insert(k.clone())
                        };
                        if duplicate {
                            return Err(self.err(
                                format!("duplicate key \"{k}\" in this object"),
                                ks,
                                self.pos,
                            ));
                        }
                        self.ws();
                        if self.b.get(self.pos) != Some(&b':') {
                            return Err(self.err("expected `:`", self.pos, self.pos + 1));
                        }
                        self.pos += 1;
                        let v = match (depth, k.as_str()) {
                            (0, "transitions") => {
                                self.flat(depth + 1, compact::parse, V::Compact)?
                            }
                            (0, "valuations") => {
                                self.flat(depth + 1, compact::parse_int_rows, V::Rows)?
                            }
                            _ => self.value(depth + 1)?,
                        };
                        fields.push((k, v));
                        self.ws();
                        match self.b.get(self.pos) {
                            Some(b',') => self.pos += 1,
                            Some(b'}') => {
                                self.pos += 1;
                                break;
                            }
                            _ => {
                                return Err(self.err("expected `,` or `}`", self.pos, self.pos + 1))
                            }
                        }
                    }
                }
                V::Obj(fields)
            }
            b'[' => {
                self.pos += 1;
                let mut items = Vec::new();
                self.ws();
                if self.b.get(self.pos) == Some(&b']') {
                    self.pos += 1;
                } else {
                    loop {
                        items.push(self.value(depth + 1)?);
                        self.ws();
                        match self.b.get(self.pos) {
                            Some(b',') => self.pos += 1,
                            Some(b']') => {
                                self.pos += 1;
                                break;
                            }
                            _ => {
                                return Err(self.err("expected `,` or `]`", self.pos, self.pos + 1))
                            }
                        }
                    }
                }
                V::Arr(items)
            }
            b'"' => {
                self.pos += 1;
                let mut s = String::new();
                loop {
                    let Some(&c) = self.b.get(self.pos) else {
                        return Err(self.err("unterminated string", start, self.pos));
                    };
                    match c {
                        b'"' => {
                            self.pos += 1;
                            break;
                        }
                        b'\\' => {
                            let e = self.b.get(self.pos + 1).copied();
                            self.pos += 2;
                            match e {
                                Some(b'"') => s.push('"'),
                                Some(b'\\') => s.push('\\'),
                                Some(b'/') => s.push('/'),
                                Some(b'n') => s.push('\n'),
                                Some(b't') => s.push('\t'),
                                Some(b'r') => s.push('\r'),
                                Some(b'b') => s.push('\u{8}'),
                                Some(b'f') => s.push('\u{c}'),
                                Some(b'u') => {
                                    let hex = self.text.get(self.pos..self.pos + 4).unwrap_or("");
                                    let cp =
                                        u32::from_str_radix(hex, 16).ok().and_then(char::from_u32);
                                    match cp {
                                        Some(ch) => s.push(ch),
                                        None => {
                                            return Err(self.err(
                                                "invalid \\u escape",
                                                self.pos - 2,
                                                self.pos + 4,
                                            ))
                                        }
                                    }
                                    self.pos += 4;
                                }
                                _ => {
                                    return Err(self.err("invalid escape", self.pos - 2, self.pos))
                                }
                            }
                        }
                        _ => {
                            // Copy one UTF-8 character (the input is a &str).
                            let ch = self.text[self.pos..].chars().next().unwrap_or('\u{fffd}');
                            s.push(ch);
                            self.pos += ch.len_utf8();
                        }
                    }
                }
                V::Str(s)
            }
            b't' if self.b[self.pos..].starts_with(b"true") => {
                self.pos += 4;
                V::Bool(true)
            }
            b'f' if self.b[self.pos..].starts_with(b"false") => {
                self.pos += 5;
                V::Bool(false)
            }
            b'n' if self.b[self.pos..].starts_with(b"null") => {
                self.pos += 4;
                V::Null
            }
            b'-' | b'0'..=b'9' => {
                while self.pos < self.b.len()
                    && matches!(
                        self.b[self.pos],
                        b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9'
                    )
                {
                    self.pos += 1;
                }
                let t = &self.text[start..self.pos];
                V::Num(
                    t.parse()
                        .map_err(|_| self.err(format!("invalid number `{t}`"), start, self.pos))?,
                )
            }
            _ => return Err(self.err("expected a JSON value", start, start + 1)),
        };
        Ok(J {
            v,
            start,
            end: self.pos,
        })
    }
}
