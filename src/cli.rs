//! `pulso batch`: NDJSON requests in, NDJSON results out, in input order, offline, on every
//! core: lines are read in blocks of [`BLOCK_LINES`], each block is computed in parallel
//! (rayon keeps the order of a collected parallel iterator), written, and dropped, so memory
//! stays bounded whatever the input length. A progress bar goes to stderr when it is a
//! terminal; a one-line summary (items, failures, items/s) always does.

use std::io::{self, BufRead, IsTerminal, Write};
use std::time::Instant;

use rayon::prelude::*;

use crate::api::Limits;
use crate::api::batch::{BatchResult, is_blank, run_line};
use crate::api::ndjson::line_too_long;

/// Longest accepted input line in bytes; a longer line is answered with an error result
/// (its bytes are skipped, memory stays bounded).
pub const MAX_LINE_BYTES: usize = 16 * 1024 * 1024;

/// Lines computed together (bounds memory: one block of requests and results at a time).
pub const BLOCK_LINES: usize = 1024;

/// Counts of a batch run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Items read (non-blank lines).
    pub items: u64,
    /// Items that failed.
    pub failed: u64,
    /// Wall time in seconds.
    pub seconds: f64,
}

impl Summary {
    /// Items per second.
    pub fn rate(&self) -> f64 {
        if self.seconds > 0.0 {
            self.items as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// A line as read: its bytes, or the marker of an over-long one.
enum Line {
    Text(Vec<u8>),
    TooLong,
}

/// Reads one line (without the newline), at most `MAX_LINE_BYTES`; `Ok(None)` at the end.
fn read_line(input: &mut impl BufRead) -> io::Result<Option<Line>> {
    let mut buf = Vec::new();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            let line = if too_long {
                Line::TooLong
            } else {
                Line::Text(buf)
            };
            return Ok(any.then_some(line));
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
                buf = Vec::new();
            } else {
                buf.extend_from_slice(body);
            }
        }
        input.consume(take);
        if done {
            return Ok(Some(if too_long {
                Line::TooLong
            } else {
                Line::Text(buf)
            }));
        }
    }
}

/// Runs every line of `input` through `api::execute`, writing one result line per item in
/// input order. Fails only when the input cannot be read or the output cannot be written.
pub fn run_batch(input: impl BufRead, output: impl Write, limits: &Limits) -> io::Result<Summary> {
    run_batch_with(input, output, limits, io::stderr().is_terminal())
}

/// As [`run_batch`], with or without the progress bar.
pub fn run_batch_with(
    mut input: impl BufRead,
    mut output: impl Write,
    limits: &Limits,
    progress: bool,
) -> io::Result<Summary> {
    let start = Instant::now();
    let bar = progress.then(|| {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {pos} items ({per_sec}) {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        b
    });
    let mut summary = Summary::default();
    // (1-based input line number, line): an error result without an id names its line
    let mut block: Vec<(u64, Line)> = Vec::with_capacity(BLOCK_LINES);
    let mut number: u64 = 0;
    loop {
        block.clear();
        let mut eof = false;
        while block.len() < BLOCK_LINES {
            let line = read_line(&mut input)?;
            number += 1;
            match line {
                None => {
                    eof = true;
                    break;
                }
                Some(Line::Text(t)) if is_blank(&t) => continue,
                Some(l) => block.push((number, l)),
            }
        }
        // compute and encode in parallel (encoding a long response costs as much as
        // computing it); write in input order
        let results: Vec<(bool, Vec<u8>)> = block
            .par_iter()
            .map(|(n, l)| {
                let r: BatchResult = match l {
                    Line::Text(t) => run_line(t, Some(*n), limits),
                    Line::TooLong => line_too_long(*n, MAX_LINE_BYTES, None),
                };
                let mut line = Vec::with_capacity(256);
                if serde_json::to_writer(&mut line, &r).is_err() {
                    line.clear();
                    line.extend_from_slice(
                        br#"{"id":null,"ok":false,"error":{"code":"internal","message":"the result could not be encoded"}}"#,
                    );
                }
                line.push(b'\n');
                (r.ok, line)
            })
            .collect();
        for (ok, line) in &results {
            summary.items += 1;
            if !ok {
                summary.failed += 1;
            }
            output.write_all(line)?;
        }
        if let Some(b) = &bar {
            b.set_position(summary.items);
        }
        if eof {
            break;
        }
    }
    output.flush()?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}
