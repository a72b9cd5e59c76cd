//! A `Vec<u8>` writer for serde_json output that copies long pieces (the remembered text of
//! a grid, see [`super::grid_json_cache`], ~17 KB for 1 000 points) in blocks of [`BLOCK`]
//! bytes: below the size at which glibc's `memcpy` switches to `rep movsb`, which `perf`
//! showed slow on this machine's CPUs for these buffers (a 17 KB grid text took as long to
//! copy as a third of its numbers take to format). The bytes written are exactly the bytes
//! given, in order: only the copying differs.
//!
//! Short pieces (a number's digits, a comma, a key) are by far the most frequent: serde_json
//! writes every number with its own `write_all`, and a 1 000-point step answer is 2 000 of
//! them. `extend_from_slice` of a length unknown at compile time is a call to glibc's
//! `memmove` (its dispatch is most of the cost for 1-20 bytes: `perf` put 9-12 % of a step
//! item in it), so pieces up to [`SHORT`] bytes are copied inline with two overlapping
//! fixed-size moves.

use std::io;

/// Long pieces are copied in blocks of this many bytes.
const BLOCK: usize = 2048;

/// Pieces up to this many bytes are copied inline (see the module doc).
const SHORT: usize = 32;

/// The writer: appends to a `Vec<u8>`.
pub struct JsonOut<'a>(pub &'a mut Vec<u8>);

/// Appends `buf` (at most [`SHORT`] bytes) to `out` with fixed-size copies: the first and
/// the last `w` bytes of `buf` for the largest `w` of 16, 8 and 4 with `w <= len` (then
/// `len <= 2 w`, so the two cover it, overlapping when `len < 2 w`); below 4 bytes, byte by
/// byte.
#[inline(always)]
fn append_short(out: &mut Vec<u8>, buf: &[u8]) {
    let n = buf.len();
    debug_assert!(n <= SHORT);
    out.reserve(n);
    let len = out.len();
    let src = buf.as_ptr();
    // SAFETY: `reserve(n)` leaves at least n writable bytes after `len`; every copy below
    // reads inside `buf` (offsets 0 and n - w with w <= n) and writes inside `len..len + n`,
    // the two regions do not overlap (`buf` is borrowed apart from `out`), and all n bytes
    // are written before `set_len` makes them part of the vector.
    unsafe {
        let dst = out.as_mut_ptr().add(len);
        if n >= 16 {
            std::ptr::copy_nonoverlapping(src, dst, 16);
            std::ptr::copy_nonoverlapping(src.add(n - 16), dst.add(n - 16), 16);
        } else if n >= 8 {
            std::ptr::copy_nonoverlapping(src, dst, 8);
            std::ptr::copy_nonoverlapping(src.add(n - 8), dst.add(n - 8), 8);
        } else if n >= 4 {
            std::ptr::copy_nonoverlapping(src, dst, 4);
            std::ptr::copy_nonoverlapping(src.add(n - 4), dst.add(n - 4), 4);
        } else {
            for i in 0..n {
                *dst.add(i) = *src.add(i);
            }
        }
        out.set_len(len + n);
    }
}

impl JsonOut<'_> {
    #[inline(always)]
    fn append(&mut self, buf: &[u8]) {
        let out = &mut *self.0;
        if buf.len() <= SHORT {
            append_short(out, buf);
        } else if buf.len() <= BLOCK {
            out.extend_from_slice(buf);
        } else {
            out.reserve(buf.len());
            for block in buf.chunks(BLOCK) {
                out.extend_from_slice(block);
            }
        }
    }
}

impl io::Write for JsonOut<'_> {
    #[inline]
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.append(buf);
        Ok(buf.len())
    }

    #[inline]
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.append(buf);
        Ok(())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Appends the JSON of `value` to `out` (as `serde_json::to_writer(out, value)`).
pub fn write_json<T: serde::Serialize + ?Sized>(
    out: &mut Vec<u8>,
    value: &T,
) -> serde_json::Result<()> {
    serde_json::to_writer(JsonOut(out), value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_equal_serde_json_for_short_and_long_pieces() {
        let t: Vec<f64> = (0..3000).map(|k| k as f64 * (8.0 / 2999.0) - 1.0).collect();
        let long = "x".repeat(5000);
        let v = serde_json::json!({"t": t, "s": long, "k": [1, -2, 0.5], "e": "", "n": null});
        let mut got = b"prefix".to_vec();
        write_json(&mut got, &v).unwrap();
        let mut want = b"prefix".to_vec();
        serde_json::to_writer(&mut want, &v).unwrap();
        assert_eq!(got, want);
    }

    #[test]
    fn every_short_length_is_copied_exactly_at_every_offset() {
        let src: Vec<u8> = (0..=255u8).collect();
        for start_len in [0usize, 1, 7, 31, 32, 33, 100] {
            for n in 0..=SHORT + 1 {
                for from in [0usize, 1, 3, 200] {
                    let piece = &src[from..from + n];
                    let mut got = vec![0xAB; start_len];
                    io::Write::write_all(&mut JsonOut(&mut got), piece).unwrap();
                    io::Write::write_all(&mut JsonOut(&mut got), piece).unwrap();
                    let mut want = vec![0xAB; start_len];
                    want.extend_from_slice(piece);
                    want.extend_from_slice(piece);
                    assert_eq!(got, want, "prefix {start_len}, length {n}, from {from}");
                }
            }
        }
    }
}
