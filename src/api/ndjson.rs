//! NDJSON input, cut into item lines as the bytes arrive: the one splitter of the streaming
//! batch, the job uploads and the batch CLI.
//!
//! A line ends at `\n`; a trailing `\r` is dropped; blank lines are skipped (they are not
//! items) but still counted, so every item knows its 1-based line number in the input. A line
//! longer than the limit becomes [`Line::TooLong`]: its bytes are dropped as they come, so a
//! huge line never sits in memory, and it still gets its own error result in its place.

use super::batch::{BatchResult, is_blank};
use crate::error::{ApiError, ErrorKind};

/// One non-blank line of the input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    /// A line to run, with its 1-based line number.
    Item {
        /// Line number in the input (1-based, blank lines counted).
        number: u64,
        /// The line without its `\n` / `\r\n`.
        bytes: Vec<u8>,
    },
    /// A line longer than the limit (its bytes were dropped).
    TooLong {
        /// Line number in the input.
        number: u64,
    },
}

impl Line {
    /// The line's 1-based number in the input.
    pub fn number(&self) -> u64 {
        match self {
            Line::Item { number, .. } | Line::TooLong { number } => *number,
        }
    }
}

/// The incremental splitter.
#[derive(Debug)]
pub struct LineSplitter {
    pending: Vec<u8>,
    max_line: usize,
    skipping: bool,
    lines_seen: u64,
}

impl LineSplitter {
    /// A splitter whose lines may hold at most `max_line` bytes.
    pub fn new(max_line: usize) -> Self {
        LineSplitter {
            pending: Vec::new(),
            max_line,
            skipping: false,
            lines_seen: 0,
        }
    }

    /// Feeds `data`; every line it completes is appended to `out`.
    pub fn push(&mut self, data: &[u8], out: &mut Vec<Line>) {
        let mut rest = data;
        while let Some(i) = memchr::memchr(b'\n', rest) {
            let (head, tail) = rest.split_at(i);
            if !self.skipping {
                self.pending.extend_from_slice(head);
            }
            self.end_line(out);
            rest = &tail[1..];
        }
        if !self.skipping {
            self.pending.extend_from_slice(rest);
            if self.pending.len() > self.max_line {
                // already too long: drop its bytes up to the next newline
                self.pending = Vec::new();
                self.skipping = true;
            }
        }
    }

    /// Ends the input: a last line without `\n` is appended to `out`.
    pub fn finish(mut self, out: &mut Vec<Line>) {
        if self.skipping || !self.pending.is_empty() {
            self.end_line(out);
        }
    }

    /// True when nothing of an unfinished line is held.
    pub fn is_idle(&self) -> bool {
        self.pending.is_empty() && !self.skipping
    }

    fn end_line(&mut self, out: &mut Vec<Line>) {
        self.lines_seen += 1;
        let number = self.lines_seen;
        if std::mem::take(&mut self.skipping) {
            out.push(Line::TooLong { number });
            return;
        }
        let mut bytes = std::mem::take(&mut self.pending);
        if bytes.last() == Some(&b'\r') {
            bytes.pop();
        }
        if bytes.len() > self.max_line {
            out.push(Line::TooLong { number });
        } else if !is_blank(&bytes) {
            out.push(Line::Item { number, bytes });
        }
    }
}

/// The result of input line `number`, longer than `max_line` bytes (its bytes were
/// skipped): a payload_too_large error at that line. `setting` names how the limit is
/// configured (the CLI's is fixed: None).
pub fn line_too_long(number: u64, max_line: usize, setting: Option<&str>) -> BatchResult {
    let how = setting.map_or(String::new(), |s| format!(" (configurable: {s})"));
    let e = ApiError::new(
        ErrorKind::PayloadTooLarge,
        format!("line {number} is longer than the limit of {max_line} bytes per line{how}"),
    );
    BatchResult::failed(serde_json::Value::Null, &e).at_line(Some(number))
}

/// Every line of a whole body (lines of any length).
pub fn split_all(body: &[u8]) -> Vec<Line> {
    let mut s = LineSplitter::new(usize::MAX);
    let mut out = Vec::new();
    s.push(body, &mut out);
    s.finish(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(number: u64, s: &str) -> Line {
        Line::Item {
            number,
            bytes: s.as_bytes().to_vec(),
        }
    }

    #[test]
    fn blank_lines_are_skipped_but_counted() {
        let lines = split_all(b"{\"a\":1}\n\n  \nnot json\r\n{\"b\":2}");
        assert_eq!(
            lines,
            vec![
                item(1, "{\"a\":1}"),
                item(4, "not json"),
                item(5, "{\"b\":2}")
            ]
        );
        assert!(split_all(b"\n\n \r\n").is_empty());
        assert!(split_all(b"").is_empty());
    }

    #[test]
    fn chunk_boundaries_do_not_matter() {
        let body = b"abc\r\ndef\n\nghij\nk";
        let whole = split_all(body);
        for cut in 0..body.len() {
            let mut s = LineSplitter::new(usize::MAX);
            let mut out = Vec::new();
            s.push(&body[..cut], &mut out);
            s.push(&body[cut..], &mut out);
            s.finish(&mut out);
            assert_eq!(out, whole, "cut at {cut}");
        }
    }

    #[test]
    fn long_lines_become_too_long_in_their_place() {
        let mut s = LineSplitter::new(4);
        let mut out = Vec::new();
        s.push(b"ok\n0123", &mut out);
        s.push(b"456789", &mut out);
        assert!(!s.is_idle());
        s.push(b"99\nfine\n12345", &mut out);
        s.finish(&mut out);
        assert_eq!(
            out,
            vec![
                item(1, "ok"),
                Line::TooLong { number: 2 },
                item(3, "fine"),
                Line::TooLong { number: 4 },
            ]
        );
        assert_eq!(out[1].number(), 2);
        let r = line_too_long(2, 4, None);
        let e = r.error.unwrap();
        assert_eq!((e.code.as_str(), e.line), ("payload_too_large", Some(2)));
        assert_eq!(
            e.message,
            "line 2 is longer than the limit of 4 bytes per line"
        );
    }
}
