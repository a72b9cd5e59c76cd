//! `pulso batch`: NDJSON requests in, NDJSON results out, in input order, offline, on every
//! core: lines are read in blocks of at most [`BLOCK_LINES`] (sized so that a block's
//! results stay in the caches), each block is computed in parallel, written in input
//! order, and its buffers reused for the next, so memory stays bounded whatever the input
//! length. A progress bar goes to stderr when it is a
//! terminal; a one-line summary (items, failures, items/s) always does.

use std::io::{self, BufRead, IsTerminal, Write};
use std::sync::mpsc;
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
        let (take, done) = match memchr::memchr(b'\n', chunk) {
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
pub fn run_batch(
    input: impl BufRead,
    output: impl Write + Send,
    limits: &Limits,
) -> io::Result<Summary> {
    run_batch_with(input, output, limits, io::stderr().is_terminal())
}

/// Blocks in circulation between the computing thread and the writer: one is computed
/// while the other is written.
const BLOCKS_IN_FLIGHT: usize = 2;

/// A block of items: its first `len` slots are the block's (the rest are buffers kept for
/// a later, longer block).
#[derive(Default)]
struct Block {
    slots: Vec<Slot>,
    len: usize,
}

/// The writer of [`run_batch_with`]: writes each block it receives, in the order received,
/// and hands it back for reuse. It does no computing: it takes the output's system calls
/// (a 37 KB step result costs ~10 µs of a pipe write) off the computing thread.
fn write_blocks(
    mut output: impl Write,
    blocks: mpsc::Receiver<Block>,
    free: mpsc::Sender<Block>,
) -> io::Result<()> {
    for mut block in blocks {
        let items = &mut block.slots[..block.len];
        // the block's results go out in one vectored write (a write per result was a
        // pipe wake-up per result: for 37 KB step results, as much time as the work)
        let mut pieces: Vec<io::IoSlice<'_>> =
            items.iter().map(|s| io::IoSlice::new(&s.output)).collect();
        write_all_vectored(&mut output, &mut pieces)?;
        drop(pieces);
        for slot in items {
            if slot.output.capacity() > KEEP_BUFFER_BYTES {
                // one huge result does not pin its memory for the rest of the run
                slot.output = Vec::new();
            }
        }
        // fails only when the computing half is gone: nothing is left to reuse the block
        if free.send(block).is_err() {
            break;
        }
    }
    output.flush()
}

/// As [`run_batch`], with or without the progress bar.
///
/// Lines are read and computed in blocks on this thread (their computing on the rayon
/// pool when it has more than one thread); a second thread writes each computed block
/// while the next is read and computed, and returns it for reuse ([`BLOCKS_IN_FLIGHT`]
/// blocks in all, so memory stays bounded). A failed write stops the run with its error;
/// so does a failed read, after what was computed before it is written.
pub fn run_batch_with(
    mut input: impl BufRead,
    output: impl Write + Send,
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
    let (to_writer, blocks) = mpsc::channel::<Block>();
    let (free_tx, free) = mpsc::channel::<Block>();
    for _ in 0..BLOCKS_IN_FLIGHT {
        // cannot fail: the receiver is alive
        let _ = free_tx.send(Block::default());
    }
    let read_result = std::thread::scope(|scope| {
        let writer = scope.spawn(move || write_blocks(output, blocks, free_tx));
        let computed = compute_blocks(
            &mut input,
            limits,
            threads,
            &to_writer,
            &free,
            &mut summary,
            bar.as_ref(),
        );
        drop(to_writer);
        let written = match writer.join() {
            Ok(r) => r,
            Err(_) => Err(io::Error::other("the batch writer thread panicked")),
        };
        // a write error first: a read that stopped because the writer did names nothing
        written.and(computed)
    });
    read_result?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// The reading and computing half of [`run_batch_with`]: fills each free block with the
/// next lines, computes it and sends it to the writer. Returns when the input ends, the
/// input fails (that error), or the writer has stopped (Ok: the writer's error is the
/// run's).
fn compute_blocks(
    input: &mut impl BufRead,
    limits: &Limits,
    threads: usize,
    to_writer: &mpsc::Sender<Block>,
    free: &mpsc::Receiver<Block>,
    summary: &mut Summary,
    bar: Option<&indicatif::ProgressBar>,
) -> io::Result<()> {
    let mut number: u64 = 0;
    let mut out_bytes: u64 = 0;
    loop {
        let Ok(mut block) = free.recv() else {
            return Ok(());
        };
        let slots = &mut block.slots;
        // the block is sized so that its results stay in the caches (a block of 1 024
        // step results, 40 MB, went through memory twice: written, then read by the pipe)
        let want = block_lines(threads, summary.items, out_bytes);
        if slots.len() < want {
            slots.resize_with(want, Slot::default);
        }
        let mut n = 0;
        let mut eof = false;
        let mut failed_read = None;
        while n < want {
            let slot = &mut slots[n];
            let read = match read_line(input, &mut slot.input) {
                Ok(r) => r,
                Err(e) => {
                    failed_read = Some(e);
                    break;
                }
            };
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
        // computing it), on this thread when there is one compute thread
        let items = &mut slots[..n];
        if threads == 1 {
            items.iter_mut().for_each(|s| s.run(limits));
        } else {
            items.par_iter_mut().for_each(|s| s.run(limits));
        }
        for slot in items.iter_mut() {
            summary.items += 1;
            if !slot.ok {
                summary.failed += 1;
            }
            out_bytes += slot.output.len() as u64;
            if slot.input.capacity() > KEEP_BUFFER_BYTES {
                slot.input = Vec::new();
            }
        }
        block.len = n;
        if let Some(b) = bar {
            b.set_position(summary.items);
        }
        if to_writer.send(block).is_err() {
            return Ok(());
        }
        if let Some(e) = failed_read {
            return Err(e);
        }
        if eof {
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c2d_line(id: usize, ts: f64) -> String {
        format!(
            r#"{{"id":{id},"op":"c2d","params":{{"system":{{"num":[1],"den":[1,1]}},"ts":{ts}}}}}"#
        )
    }

    /// A writer that accepts `room` bytes, then fails.
    struct Failing {
        room: usize,
        got: Vec<u8>,
    }

    impl Write for Failing {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.room == 0 {
                return Err(io::Error::new(io::ErrorKind::BrokenPipe, "reader gone"));
            }
            let n = buf.len().min(self.room);
            self.room -= n;
            self.got.extend_from_slice(&buf[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// A reader that yields `text`, then fails.
    struct FailingRead {
        text: io::Cursor<Vec<u8>>,
    }

    impl io::Read for FailingRead {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            match self.text.read(buf)? {
                0 => Err(io::Error::other("disk gone")),
                n => Ok(n),
            }
        }
    }

    #[test]
    fn many_blocks_come_out_whole_and_in_input_order() {
        // more lines than two blocks hold, with blank lines between, of varying results
        let n = 3 * BLOCK_LINES + 17;
        let mut input = String::new();
        for i in 0..n {
            input.push_str(&c2d_line(i, 0.01 * (1 + i % 7) as f64));
            input.push('\n');
            if i % 100 == 0 {
                input.push('\n');
            }
        }
        let mut out = Vec::new();
        let s = run_batch_with(input.as_bytes(), &mut out, &Limits::default(), false).unwrap();
        assert_eq!((s.items, s.failed), (n as u64, 0));
        let lines: Vec<&[u8]> = out.split(|&b| b == b'\n').collect();
        assert_eq!(lines.len(), n + 1, "one line per item and a final newline");
        assert!(lines[n].is_empty());
        for (i, line) in lines[..n].iter().enumerate() {
            let v: serde_json::Value = serde_json::from_slice(line).unwrap();
            assert_eq!(v["id"], i as u64);
            assert_eq!(v["ok"], true);
            let ts = 0.01 * (1 + i % 7) as f64;
            assert_eq!(v["result"]["system"]["ts"], ts);
            // 1/(s+1) under zoh: pole e^{-ts}
            let pole = v["result"]["system"]["poles"][0]["re"].as_f64().unwrap();
            assert!((pole - (-ts).exp()).abs() <= 1e-15, "line {i}: pole {pole}");
        }
    }

    #[test]
    fn a_failed_write_is_the_runs_error() {
        let input: String = (0..5000).map(|i| c2d_line(i, 0.1) + "\n").collect();
        let out = Failing {
            room: 10_000,
            got: Vec::new(),
        };
        let e = run_batch_with(input.as_bytes(), out, &Limits::default(), false).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::BrokenPipe);
    }

    #[test]
    fn a_failed_read_is_the_runs_error_after_what_was_read_is_written() {
        let text: String = (0..40).map(|i| c2d_line(i, 0.1) + "\n").collect();
        let input = io::BufReader::new(FailingRead {
            text: io::Cursor::new(text.into_bytes()),
        });
        let mut out = Vec::new();
        let e = run_batch_with(input, &mut out, &Limits::default(), false).unwrap_err();
        assert_eq!(e.to_string(), "disk gone");
        let ids: Vec<u64> = out
            .split(|&b| b == b'\n')
            .filter(|l| !l.is_empty())
            .map(|l| {
                serde_json::from_slice::<serde_json::Value>(l).unwrap()["id"]
                    .as_u64()
                    .unwrap()
            })
            .collect();
        assert_eq!(ids, (0..40).collect::<Vec<u64>>());
    }
}
