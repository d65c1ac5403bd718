//! Tokenizer for the pbrt-v4 scene format.
//!
//! Tokens are quoted strings (with `\b \f \n \r \t \\ \' \"` escapes), the
//! brackets `[` and `]`, and bare words (directive names, numbers, `true`,
//! `false`): runs of characters up to whitespace, a quote or a bracket. `#`
//! at the start of a token begins a comment that runs to the end of the line.
//! Like pbrt, only space, tab, CR and LF are whitespace.

use std::rc::Rc;

use super::{Loc, Result};

/// What a token is.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Tok {
    /// A bare word: directive name, number, `true`/`false`.
    Word(String),
    /// A quoted string, escapes decoded, quotes removed.
    Str(String),
    /// `[`.
    Open,
    /// `]`.
    Close,
}

/// A token and where it starts.
#[derive(Clone, Debug)]
pub(crate) struct Token {
    /// The token.
    pub tok: Tok,
    /// 1-based line.
    pub line: u32,
    /// 1-based column (characters).
    pub col: u32,
}

impl Token {
    /// A short description of the token for "found ..." messages.
    pub fn describe(&self) -> String {
        match &self.tok {
            Tok::Word(w) => format!("{:?}", short(w)),
            Tok::Str(s) => format!("string {:?}", short(s)),
            Tok::Open => "\"[\"".to_string(),
            Tok::Close => "\"]\"".to_string(),
        }
    }
}

/// `s`, cut to a length that fits in a message.
pub(crate) fn short(s: &str) -> std::borrow::Cow<'_, str> {
    const MAX: usize = 40;
    match s.char_indices().nth(MAX) {
        None => s.into(),
        Some((i, _)) => format!("{}...", s.get(..i).unwrap_or_default()).into(),
    }
}

/// Streams tokens out of one file's bytes, with one token of look-ahead.
pub(crate) struct Lexer<'a> {
    src: &'a [u8],
    pos: usize,
    line: u32,
    col: u32,
    file: Rc<str>,
    peeked: Option<Token>,
}

impl<'a> Lexer<'a> {
    /// A lexer over `src`; `file` names it in locations.
    pub fn new(src: &'a [u8], file: Rc<str>) -> Result<Lexer<'a>> {
        let mut lex = Lexer { src, pos: 0, line: 1, col: 1, file, peeked: None };
        if src.starts_with(&[0xfe, 0xff]) || src.starts_with(&[0xff, 0xfe]) {
            return Err(lex.here().error("file is encoded as UTF-16, which is not supported (use UTF-8)"));
        }
        if src.starts_with(&[0xef, 0xbb, 0xbf]) {
            lex.pos = 3; // UTF-8 byte order mark
        }
        Ok(lex)
    }

    /// The file name used in locations.
    pub fn file(&self) -> &Rc<str> {
        &self.file
    }

    /// The location of a token of this file.
    pub fn loc(&self, t: &Token) -> Loc {
        Loc { file: self.file.clone(), line: t.line, col: t.col }
    }

    /// The current position: after the last token scanned, which is the end
    /// of the file once [`Lexer::next`] has returned `None`.
    pub fn here(&self) -> Loc {
        Loc { file: self.file.clone(), line: self.line, col: self.col }
    }

    /// The next token without consuming it.
    pub fn peek(&mut self) -> Result<Option<&Token>> {
        if self.peeked.is_none() {
            self.peeked = self.scan()?;
        }
        Ok(self.peeked.as_ref())
    }

    /// The next token, or `None` at end of file.
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> Result<Option<Token>> {
        match self.peeked.take() {
            Some(t) => Ok(Some(t)),
            None => self.scan(),
        }
    }

    fn bump(&mut self) -> Option<u8> {
        let b = *self.src.get(self.pos)?;
        self.pos += 1;
        if b == b'\n' {
            self.line = self.line.saturating_add(1);
            self.col = 1;
        } else if b & 0xc0 != 0x80 {
            // Count characters, not UTF-8 continuation bytes.
            self.col = self.col.saturating_add(1);
        }
        Some(b)
    }

    fn peek_byte(&self) -> Option<u8> {
        self.src.get(self.pos).copied()
    }

    fn scan(&mut self) -> Result<Option<Token>> {
        loop {
            let (line, col) = (self.line, self.col);
            let Some(b) = self.peek_byte() else { return Ok(None) };
            let tok = |tok| Ok(Some(Token { tok, line, col }));
            match b {
                b' ' | b'\n' | b'\t' | b'\r' => {
                    self.bump();
                }
                b'#' => {
                    while let Some(c) = self.peek_byte() {
                        if c == b'\n' || c == b'\r' {
                            break;
                        }
                        self.bump();
                    }
                }
                b'[' => {
                    self.bump();
                    return tok(Tok::Open);
                }
                b']' => {
                    self.bump();
                    return tok(Tok::Close);
                }
                b'"' => {
                    self.bump();
                    let s = self.string(line, col)?;
                    return tok(Tok::Str(s));
                }
                _ => {
                    let start = self.pos;
                    while let Some(c) = self.peek_byte() {
                        if matches!(c, b' ' | b'\n' | b'\t' | b'\r' | b'"' | b'[' | b']') {
                            break;
                        }
                        self.bump();
                    }
                    let word = self.src.get(start..self.pos).unwrap_or_default();
                    return tok(Tok::Word(String::from_utf8_lossy(word).into_owned()));
                }
            }
        }
    }

    /// Reads the rest of a string whose opening quote was at `line:col`.
    fn string(&mut self, line: u32, col: u32) -> Result<String> {
        let start = Loc { file: self.file.clone(), line, col };
        let mut bytes = Vec::new();
        loop {
            let (eline, ecol) = (self.line, self.col);
            match self.bump() {
                None | Some(b'\n') => return Err(start.error("unterminated string")),
                Some(b'"') => break,
                Some(b'\\') => {
                    let decoded = match self.bump() {
                        None => return Err(start.error("unterminated string")),
                        Some(b'b') => 0x08,
                        Some(b'f') => 0x0c,
                        Some(b'n') => b'\n',
                        Some(b'r') => b'\r',
                        Some(b't') => b'\t',
                        Some(b'\\') => b'\\',
                        Some(b'\'') => b'\'',
                        Some(b'"') => b'"',
                        Some(other) => {
                            let at = Loc { file: self.file.clone(), line: eline, col: ecol };
                            let shown = String::from_utf8_lossy(&[other]).into_owned();
                            return Err(
                                at.error(format!("unknown escape sequence \"\\{}\" in string", shown.escape_debug()))
                            );
                        }
                    };
                    bytes.push(decoded);
                }
                Some(c) => bytes.push(c),
            }
        }
        Ok(String::from_utf8_lossy(&bytes).into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<(Tok, u32, u32)> {
        let mut lex = Lexer::new(s.as_bytes(), "t".into()).unwrap();
        let mut out = Vec::new();
        while let Some(t) = lex.next().unwrap() {
            out.push((t.tok, t.line, t.col));
        }
        out
    }

    fn err(s: &str) -> String {
        let mut lex = Lexer::new(s.as_bytes(), "t".into()).unwrap();
        loop {
            match lex.next() {
                Ok(Some(_)) => {}
                Ok(None) => panic!("no error for {s:?}"),
                Err(e) => return e.to_string(),
            }
        }
    }

    #[test]
    fn tokens_and_positions() {
        let t = toks("Shape \"trianglemesh\"\n  [1 -2.5e3 .5]# comment\n\"a\\\"b\"x");
        assert_eq!(
            t,
            vec![
                (Tok::Word("Shape".into()), 1, 1),
                (Tok::Str("trianglemesh".into()), 1, 7),
                (Tok::Open, 2, 3),
                (Tok::Word("1".into()), 2, 4),
                (Tok::Word("-2.5e3".into()), 2, 6),
                (Tok::Word(".5".into()), 2, 13),
                (Tok::Close, 2, 15),
                (Tok::Str("a\"b".into()), 3, 1),
                (Tok::Word("x".into()), 3, 7),
            ]
        );
    }

    #[test]
    fn columns_count_characters() {
        let t = toks("\"é\" x");
        assert_eq!(t[1], (Tok::Word("x".into()), 1, 5));
    }

    #[test]
    fn string_errors() {
        assert_eq!(err("  \"abc"), "t:1:3: unterminated string");
        assert_eq!(err("\"ab\ncd\""), "t:1:1: unterminated string");
        assert_eq!(err("x \"a\\qb\""), "t:1:5: unknown escape sequence \"\\q\" in string");
        assert_eq!(err("\"a\\"), "t:1:1: unterminated string");
    }

    #[test]
    fn long_tokens_are_shortened_in_messages() {
        let t = Token { tok: Tok::Word("x".repeat(100)), line: 1, col: 1 };
        assert_eq!(t.describe(), format!("\"{}...\"", "x".repeat(40)));
    }

    #[test]
    fn escapes_decode() {
        let t = toks(r#""\t\n\\\'""#);
        assert_eq!(t[0].0, Tok::Str("\t\n\\'".into()));
    }

    #[test]
    fn utf16_is_rejected() {
        assert!(Lexer::new(&[0xff, 0xfe, b'a', 0], "t".into()).is_err());
        assert_eq!(toks("\u{feff}Shape")[0], (Tok::Word("Shape".into()), 1, 1));
    }
}
