//! A `Vec<u8>` writer for serde_json output that copies long pieces (the remembered text of
//! a grid, see [`super::grid_json_cache`], ~17 KB for 1 000 points) in blocks of [`BLOCK`]
//! bytes: below the size at which glibc's `memcpy` switches to `rep movsb`, which `perf`
//! showed slow on this machine's CPUs for these buffers (a 17 KB grid text took as long to
//! copy as a third of its numbers take to format). The bytes written are exactly the bytes
//! given, in order: only the copying differs.

use std::io;

/// Long pieces are copied in blocks of this many bytes.
const BLOCK: usize = 2048;

/// The writer: appends to a `Vec<u8>`.
pub struct JsonOut<'a>(pub &'a mut Vec<u8>);

impl JsonOut<'_> {
    fn append(&mut self, buf: &[u8]) {
        let out = &mut *self.0;
        if buf.len() <= BLOCK {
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
}
