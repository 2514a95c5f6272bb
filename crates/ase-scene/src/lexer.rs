//! Decoding and tokenizing ASE text.
//!
//! An ASE file is a stream of `*KEYWORD`s, bare words (numbers, `A:`, `Omni`), `"strings"`
//! (no escapes: 3ds Max replaces `"` in names by `'`) and braces, separated by any whitespace
//! (spaces, tabs, CR, LF). Lines matter only for messages and for keywords whose value may be
//! absent (`*MESH_SMOOTHING` with nothing after it), which look at the line of the next token.

use std::borrow::Cow;

use crate::error::ErrorKind;

/// Decodes the bytes of an ASE file to text: UTF-16LE/BE when a byte-order mark says so, UTF-8
/// (with or without BOM), and anything else as Latin-1 (what 3ds Max writes for names).
pub fn decode(bytes: &[u8]) -> Result<Cow<'_, str>, ErrorKind> {
    if let Some(rest) = bytes.strip_prefix(&[0xFF, 0xFE]) {
        return decode_utf16(rest, u16::from_le_bytes);
    }
    if let Some(rest) = bytes.strip_prefix(&[0xFE, 0xFF]) {
        return decode_utf16(rest, u16::from_be_bytes);
    }
    let bytes = bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]).unwrap_or(bytes);
    match std::str::from_utf8(bytes) {
        Ok(s) => Ok(Cow::Borrowed(s)),
        Err(_) => Ok(Cow::Owned(bytes.iter().map(|&b| b as char).collect())),
    }
}

/// Refuses bytes that hold a NUL outside UTF-16 text (a byte-order mark first): a binary file,
/// `/dev/zero`, or UTF-16 without its mark, none of which is ASE. Returns the kind and the line
/// of the first NUL.
pub fn check_text(bytes: &[u8]) -> Result<(), (ErrorKind, u32)> {
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Ok(());
    }
    let Some(at) = bytes.iter().position(|&b| b == 0) else { return Ok(()) };
    let line = 1 + bytes[..at].iter().filter(|&&b| b == b'\n').count() as u32;
    let why = format!("byte {at} is NUL: binary data, or UTF-16 text without a byte-order mark");
    Err((ErrorKind::NotAse(why), line))
}

fn decode_utf16(bytes: &[u8], unit: fn([u8; 2]) -> u16) -> Result<Cow<'static, str>, ErrorKind> {
    if !bytes.len().is_multiple_of(2) {
        return Err(ErrorKind::Encoding("UTF-16 text has an odd number of bytes".into()));
    }
    let units: Vec<u16> = bytes.chunks_exact(2).map(|c| unit([c[0], c[1]])).collect();
    Ok(Cow::Owned(String::from_utf16_lossy(&units)))
}

/// What a token is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TokenKind {
    /// `*NAME`; the text excludes the `*`.
    Keyword,
    /// A bare word: a number, a label such as `A:`, an enum value.
    Word,
    /// A quoted string; the text excludes the quotes.
    Str,
    Open,
    Close,
    Eof,
}

/// One token with its position (1-based line and byte column in the decoded text).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Token<'a> {
    pub kind: TokenKind,
    pub text: &'a str,
    pub line: u32,
    pub column: u32,
}

/// A tokenizer with one token of lookahead.
#[derive(Debug)]
pub struct Lexer<'a> {
    src: &'a str,
    pos: usize,
    line: u32,
    line_start: usize,
    peeked: Option<Result<Token<'a>, (ErrorKind, u32, u32)>>,
}

impl<'a> Lexer<'a> {
    pub fn new(src: &'a str) -> Self {
        Lexer { src, pos: 0, line: 1, line_start: 0, peeked: None }
    }

    /// Bytes not yet tokenized (used to bound declared counts by what the file can still hold).
    pub fn remaining_len(&self) -> usize {
        self.src.len() - self.pos
    }

    pub fn peek(&mut self) -> Result<Token<'a>, (ErrorKind, u32, u32)> {
        if let Some(t) = &self.peeked {
            return t.clone();
        }
        let t = self.scan();
        self.peeked = Some(t.clone());
        t
    }

    pub fn next_token(&mut self) -> Result<Token<'a>, (ErrorKind, u32, u32)> {
        match self.peeked.take() {
            Some(t) => t,
            None => self.scan(),
        }
    }

    fn scan(&mut self) -> Result<Token<'a>, (ErrorKind, u32, u32)> {
        let bytes = self.src.as_bytes();
        while let Some(&b) = bytes.get(self.pos) {
            match b {
                b'\n' => {
                    self.pos += 1;
                    self.line += 1;
                    self.line_start = self.pos;
                }
                b' ' | b'\t' | b'\r' | 0x0B | 0x0C => self.pos += 1,
                _ => break,
            }
        }
        let start = self.pos;
        let line = self.line;
        let column = (start - self.line_start) as u32 + 1;
        let tok = |kind, text| Ok(Token { kind, text, line, column });
        let Some(&b) = bytes.get(start) else {
            return tok(TokenKind::Eof, "");
        };
        match b {
            b'{' => {
                self.pos += 1;
                tok(TokenKind::Open, "{")
            }
            b'}' => {
                self.pos += 1;
                tok(TokenKind::Close, "}")
            }
            b'"' => {
                let body = start + 1;
                let mut end = body;
                while let Some(&c) = bytes.get(end) {
                    if c == b'"' {
                        break;
                    }
                    if c == b'\n' {
                        self.line += 1;
                        self.line_start = end + 1;
                    }
                    end += 1;
                }
                if end >= bytes.len() {
                    self.pos = end;
                    return Err((ErrorKind::UnterminatedString, line, column));
                }
                self.pos = end + 1;
                tok(TokenKind::Str, &self.src[body..end])
            }
            _ => {
                let mut end = start + 1;
                while let Some(&c) = bytes.get(end) {
                    if c.is_ascii_whitespace() || c == b'{' || c == b'}' || c == b'"' || c == 0x0B {
                        break;
                    }
                    end += 1;
                }
                self.pos = end;
                if b == b'*' {
                    tok(TokenKind::Keyword, &self.src[start + 1..end])
                } else {
                    tok(TokenKind::Word, &self.src[start..end])
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(s: &str) -> Vec<(TokenKind, String, u32, u32)> {
        let mut lx = Lexer::new(s);
        let mut out = Vec::new();
        loop {
            let t = lx.next_token().expect("token");
            if t.kind == TokenKind::Eof {
                return out;
            }
            out.push((t.kind, t.text.to_string(), t.line, t.column));
        }
    }

    #[test]
    fn lexer_splits_keywords_words_strings_and_braces_with_positions() {
        let toks = kinds("*A 1.5\t\"two words\"\r\n  *B {x}");
        assert_eq!(
            toks,
            vec![
                (TokenKind::Keyword, "A".into(), 1, 1),
                (TokenKind::Word, "1.5".into(), 1, 4),
                (TokenKind::Str, "two words".into(), 1, 8),
                (TokenKind::Keyword, "B".into(), 2, 3),
                (TokenKind::Open, "{".into(), 2, 6),
                (TokenKind::Word, "x".into(), 2, 7),
                (TokenKind::Close, "}".into(), 2, 8),
            ]
        );
    }

    #[test]
    fn lexer_reports_unterminated_string_at_its_opening_quote() {
        let mut lx = Lexer::new("*A\n  \"open");
        lx.next_token().expect("keyword");
        assert_eq!(lx.next_token(), Err((ErrorKind::UnterminatedString, 2, 3)));
    }

    #[test]
    fn decode_handles_utf16le_bom_utf8_bom_and_latin1() {
        let utf16: Vec<u8> = [0xFF, 0xFE].into_iter().chain("*A 1".encode_utf16().flat_map(|u| u.to_le_bytes())).collect();
        assert_eq!(decode(&utf16).expect("utf16"), "*A 1");
        assert_eq!(decode(b"\xEF\xBB\xBF*A").expect("utf8"), "*A");
        assert_eq!(decode(b"\"K\xF6ln\"").expect("latin1"), "\"K\u{f6}ln\"");
        assert!(decode(&[0xFF, 0xFE, 0x41]).is_err());
    }
}
