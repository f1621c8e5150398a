//! The BVH lexer: words with their line and column, and the parse errors placed at them.

use std::path::Path;

use crate::error::{Error, Result};

/// A whitespace-separated word with its 1-based line and (byte) column.
pub(super) struct Token<'a> {
    pub(super) text: &'a str,
    pub(super) line: usize,
    pub(super) column: usize,
}

impl<'a> Token<'a> {
    pub(super) fn new(text: &'a str, line: usize, column: usize) -> Self {
        Token { text, line, column }
    }

    pub(super) fn is(&self, keyword: &str) -> bool {
        self.text.eq_ignore_ascii_case(keyword)
    }

    /// An [`Error::Parse`] at this word.
    pub(super) fn error(&self, path: &Path, message: String) -> Error {
        parse_error(path, self.line, Some(self.column), message)
    }

    pub(super) fn unexpected(&self, path: &Path, expected: &str) -> Error {
        self.error(
            path,
            format!("expected {expected}, found `{}`", shown(self.text)),
        )
    }
}

/// The words of the text, across lines. The hierarchy is free-form (`JOINT A {` on one line is
/// as good as three lines), but MOTION is line-based, so after `MOTION` the rest goes on by lines.
pub(super) struct Tokens<'a> {
    pub(super) lines: std::iter::Enumerate<std::str::Lines<'a>>,
    pub(super) line_no: usize,
    pub(super) words: std::vec::IntoIter<(usize, &'a str)>,
}

impl<'a> Tokens<'a> {
    pub(super) fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines().enumerate(),
            line_no: 0,
            words: Vec::new().into_iter(),
        }
    }

    pub(super) fn next(&mut self) -> Option<Token<'a>> {
        loop {
            if let Some((column, text)) = self.words.next() {
                return Some(Token::new(text, self.line_no, column));
            }
            let (i, line) = self.lines.next()?;
            self.line_no = i + 1;
            self.words = words(line).collect::<Vec<_>>().into_iter();
        }
    }

    /// The next word, or an error saying the file ended where `expected` should be.
    pub(super) fn expect(&mut self, path: &Path, expected: &str) -> Result<Token<'a>> {
        self.next()
            .ok_or_else(|| self.eof(path, format!("expected {expected}")))
    }

    pub(super) fn eof(&self, path: &Path, message: String) -> Error {
        let message = format!("unexpected end of file: {message}");
        parse_error(path, self.line_no.max(1), None, message)
    }
}

/// The words of one line with their 1-based columns. BVH separators are ASCII (a stray `\r` of a
/// mixed-line-ending file included), each one byte, which keeps the column arithmetic simple.
pub(super) fn words(line: &str) -> impl Iterator<Item = (usize, &str)> {
    let mut column = 1;
    line.split(|c: char| c.is_ascii_whitespace())
        .filter_map(move |word| {
            let at = column;
            column += word.len() + 1;
            (!word.is_empty()).then_some((at, word))
        })
}

pub(super) fn parse_error(
    path: &Path,
    line: usize,
    column: Option<usize>,
    message: impl Into<String>,
) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        column,
        message: message.into(),
    }
}

/// A word of the input as quoted in an error: a binary file can have megabyte-long "words".
pub(super) fn shown(text: &str) -> String {
    match text.char_indices().nth(40) {
        Some((i, _)) => format!("{}...", text.get(..i).unwrap_or_default()),
        None => text.to_string(),
    }
}
