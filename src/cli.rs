//! `pulso batch`: NDJSON requests in, NDJSON results out, in input order, offline, on every
//! core: lines are read in blocks of at most [`BLOCK_LINES`] (sized so that a block's
//! results stay in the caches), each block is computed in parallel, written in input
//! order, and its buffers reused for the next, so memory stays bounded whatever the input
//! length. A progress bar goes to stderr when it is a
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

/// Most lines computed together (bounds memory: one block of requests and results at a
/// time).
pub const BLOCK_LINES: usize = 1024;

/// Bytes of results per compute thread a block aims at (see [`block_lines`]): small enough
/// for the results to stay in the caches between their encoding and their writing.
const BLOCK_TARGET_BYTES: u64 = 256 * 1024;

/// An output buffer larger than this is released after its line is written (the others
/// are reused by the next block).
const KEEP_BUFFER_BYTES: usize = 1 << 20;

/// Encodes `r` as one NDJSON line (with its `\n`) into `line`, replacing its contents.
fn encode_line(r: &BatchResult, line: &mut Vec<u8>) {
    line.clear();
    if crate::api::json_out::write_json(line, r).is_err() {
        line.clear();
        line.extend_from_slice(
            br#"{"id":null,"ok":false,"error":{"code":"internal","message":"the result could not be encoded"}}"#,
        );
    }
    line.push(b'\n');
}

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

/// How a line was read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Read {
    /// The line's bytes are in the buffer.
    Text,
    /// The line was longer than [`MAX_LINE_BYTES`] (its bytes were skipped).
    TooLong,
}

/// Reads one line (without the newline), at most `MAX_LINE_BYTES`, into `buf` (cleared
/// first); `Ok(None)` at the end.
fn read_line(input: &mut impl BufRead, buf: &mut Vec<u8>) -> io::Result<Option<Read>> {
    buf.clear();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            let line = if too_long { Read::TooLong } else { Read::Text };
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
                *buf = Vec::new();
            } else {
                buf.extend_from_slice(body);
            }
        }
        input.consume(take);
        if done {
            return Ok(Some(if too_long { Read::TooLong } else { Read::Text }));
        }
    }
}

/// One item of a block: its input line and its result line, both buffers reused from
/// block to block.
#[derive(Default)]
struct Slot {
    /// 1-based input line number (an error result without an id names it).
    number: u64,
    read: Option<Read>,
    input: Vec<u8>,
    output: Vec<u8>,
    ok: bool,
}

impl Slot {
    /// Computes the item and encodes its result line into `output`.
    fn run(&mut self, limits: &Limits) {
        let r: BatchResult = match self.read {
            Some(Read::Text) => run_line(&self.input, Some(self.number), limits),
            _ => line_too_long(self.number, MAX_LINE_BYTES, None),
        };
        encode_line(&r, &mut self.output);
        self.ok = r.ok;
    }
}

/// The lines of the next block: about [`BLOCK_TARGET_BYTES`] of results per compute thread
/// at the average result size so far, at least two lines per thread, at most
/// [`BLOCK_LINES`].
fn block_lines(threads: usize, items: u64, out_bytes: u64) -> usize {
    let min = (2 * threads).min(BLOCK_LINES);
    if items == 0 {
        return (16 * threads).clamp(min, BLOCK_LINES);
    }
    let avg = (out_bytes / items).max(1);
    let lines = (BLOCK_TARGET_BYTES * threads as u64 / avg) as usize;
    lines.clamp(min, BLOCK_LINES)
}

/// The pipe buffer asked for on `pulso batch`'s standard input and output.
pub const PIPE_BYTES: i32 = 1 << 20;

/// Widens the pipes of standard input and output (when they are pipes) to [`PIPE_BYTES`]
/// (Linux `F_SETPIPE_SZ`, within `/proc/sys/fs/pipe-max-size`; refused or not a pipe: left
/// as is). A 64 KiB pipe holds one or two step results: the writer and the reader at the
/// other end then woke each other for every result, and half of both cores sat idle
/// (`perf record -a` of `cat | pulso batch | cat`).
pub fn widen_pipes() {
    #[cfg(target_os = "linux")]
    for fd in [0, 1] {
        // SAFETY: fcntl on the process's own standard descriptors with an integer
        // argument; it reads and writes no memory of ours, and a failure changes nothing.
        unsafe {
            libc::fcntl(fd, libc::F_SETPIPE_SZ, PIPE_BYTES);
        }
    }
}

/// Writes all of `pieces`, in order (`Write::write_all_vectored` is not stable yet).
fn write_all_vectored(out: &mut impl Write, mut pieces: &mut [io::IoSlice<'_>]) -> io::Result<()> {
    io::IoSlice::advance_slices(&mut pieces, 0);
    while !pieces.is_empty() {
        match out.write_vectored(pieces) {
            Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
            Ok(n) => io::IoSlice::advance_slices(&mut pieces, n),
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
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
    let threads = rayon::current_num_threads().max(1);
    let mut slots: Vec<Slot> = Vec::new();
    let mut number: u64 = 0;
    let mut out_bytes: u64 = 0;
    loop {
        // the block is sized so that its results stay in the caches (a block of 1 024
        // step results, 40 MB, went through memory twice: written, then read by the pipe)
        let want = block_lines(threads, summary.items, out_bytes);
        if slots.len() < want {
            slots.resize_with(want, Slot::default);
        }
        let mut n = 0;
        let mut eof = false;
        while n < want {
            let slot = &mut slots[n];
            let read = read_line(&mut input, &mut slot.input)?;
            number += 1;
            match read {
                None => {
                    eof = true;
                    break;
                }
                Some(Read::Text) if is_blank(&slot.input) => continue,
                Some(r) => {
                    slot.read = Some(r);
                    slot.number = number;
                    n += 1;
                }
            }
        }
        // compute and encode in parallel (encoding a long response costs as much as
        // computing it), on this thread when there is one compute thread; write in input
        // order
        let block = &mut slots[..n];
        if threads == 1 {
            block.iter_mut().for_each(|s| s.run(limits));
        } else {
            block.par_iter_mut().for_each(|s| s.run(limits));
        }
        // the block's results go out in one vectored write (a write per result was a
        // pipe wake-up per result: for 37 KB step results, as much time as the work)
        let mut pieces: Vec<io::IoSlice<'_>> =
            block.iter().map(|s| io::IoSlice::new(&s.output)).collect();
        write_all_vectored(&mut output, &mut pieces)?;
        drop(pieces);
        for slot in block.iter_mut() {
            summary.items += 1;
            if !slot.ok {
                summary.failed += 1;
            }
            out_bytes += slot.output.len() as u64;
            if slot.output.capacity() > KEEP_BUFFER_BYTES {
                // one huge result does not pin its memory for the rest of the run
                slot.output = Vec::new();
            }
            if slot.input.capacity() > KEEP_BUFFER_BYTES {
                slot.input = Vec::new();
            }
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
