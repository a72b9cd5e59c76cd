//! `pulso batch`: NDJSON requests in, NDJSON results out, in input order, offline.

use std::io::{self, BufRead, Write};

use crate::api::Limits;
use crate::api::batch::{BatchResult, is_blank, run_line};
use crate::error::{ErrorBody, ErrorKind};

/// Longest accepted input line in bytes; a longer line is answered with an error result
/// (its bytes are skipped, memory stays bounded).
pub const MAX_LINE_BYTES: usize = 16 * 1024 * 1024;

/// Counts of a batch run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Summary {
    /// Items read (non-blank lines).
    pub items: u64,
    /// Items that failed.
    pub failed: u64,
}

/// Reads one line into `buf` (without the newline), at most `MAX_LINE_BYTES`; returns
/// `Ok(None)` at the end of input and `Ok(Some(false))` for an over-long line.
fn read_line(input: &mut impl BufRead, buf: &mut Vec<u8>) -> io::Result<Option<bool>> {
    buf.clear();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            return Ok(if any { Some(!too_long) } else { None });
        }
        any = true;
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        if !too_long {
            let body = if done {
                &chunk[..take - 1]
            } else {
                &chunk[..take]
            };
            if buf.len() + body.len() > MAX_LINE_BYTES {
                too_long = true;
                buf.clear();
            } else {
                buf.extend_from_slice(body);
            }
        }
        input.consume(take);
        if done {
            return Ok(Some(!too_long));
        }
    }
}

/// Runs every line of `input` through `api::execute`, writing one result line per item.
/// Fails only when the input cannot be read or the output cannot be written.
pub fn run_batch(
    mut input: impl BufRead,
    mut output: impl Write,
    limits: &Limits,
) -> io::Result<Summary> {
    let mut summary = Summary::default();
    let mut buf = Vec::new();
    while let Some(ok) = read_line(&mut input, &mut buf)? {
        if ok && is_blank(&buf) {
            continue;
        }
        let result = if ok {
            run_line(&buf, limits)
        } else {
            BatchResult {
                id: serde_json::Value::Null,
                ok: false,
                result: None,
                error: Some(ErrorBody {
                    code: ErrorKind::PayloadTooLarge.code().into(),
                    message: format!("the line is longer than {MAX_LINE_BYTES} bytes"),
                    field: None,
                }),
            }
        };
        summary.items += 1;
        if !result.ok {
            summary.failed += 1;
        }
        serde_json::to_writer(&mut output, &result)?;
        output.write_all(b"\n")?;
    }
    output.flush()?;
    Ok(summary)
}
