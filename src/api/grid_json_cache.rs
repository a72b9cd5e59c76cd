//! The JSON text of independent-variable grids (a step response's `t`, a frequency
//! response's `frequencies`), remembered for the grids seen last.
//!
//! Why: a grid depends only on the request's horizon and point count (or frequency range),
//! and the requests that share one are the common case (every student answer to one
//! problem, a sweep over gains with one horizon), while writing shortest round-trip
//! decimals costs about 16 ns per number on this machine: for a 1 000-point step response,
//! the `t` array alone is ~17 µs, a fifth of the whole request (`perf`, `bench/load.sh`).
//!
//! A grid's text is remembered on its second sighting, not its first: remembering costs
//! more than writing (serde_json checks a raw text by parsing it), so a grid seen once —
//! a sweep over horizons — is written directly and costs nothing extra (`perf` of a
//! result-heavy job: the check was 5 % of the server's time when every grid was new).
//!
//! Exactness: an entry is reused only when the grid is equal to it bit for bit, and its text
//! is serde_json's own encoding of those numbers, so the bytes written are identical to
//! serialising the array afresh (tested below). Bounded: at most [`ENTRIES`] grids of
//! [`MIN_LEN`]..=[`MAX_LEN`] numbers and [`BUDGET_BYTES`] of text and values; the least
//! recently used go first.

use std::sync::{Arc, Mutex};

use serde::{Serialize, Serializer};
use serde_json::value::RawValue;

/// Grids shorter than this are written directly (cheap).
pub const MIN_LEN: usize = 64;
/// Grids longer than this are written directly (an entry stays below ~2 MB of text).
pub const MAX_LEN: usize = 100_000;
/// Grids remembered at most.
pub const ENTRIES: usize = 256;
/// Bytes of text and values remembered at most (about 600 grids of 1 000 points would be
/// 16 MiB; the entry limit comes first for those).
pub const BUDGET_BYTES: usize = 16 << 20;
/// Fingerprints of grids seen once, kept to recognise a second sighting.
const SEEN: usize = 1024;

struct Entry {
    fingerprint: u64,
    values: Arc<[f64]>,
    text: Arc<RawValue>,
    last_used: u64,
}

impl Entry {
    fn bytes(&self) -> usize {
        self.text.get().len() + 8 * self.values.len()
    }
}

struct Cache {
    entries: Vec<Entry>,
    bytes: usize,
    clock: u64,
    /// Ring of the fingerprints of grids seen once and not remembered.
    seen: Vec<u64>,
    seen_next: usize,
}

/// A bounded set of remembered grid texts (least recently used replaced).
pub struct GridTexts {
    inner: Mutex<Cache>,
}

/// The process-wide set every response uses.
static GRID_TEXTS: GridTexts = GridTexts::new();

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A cheap fingerprint of a grid (its length and three of its numbers): equal grids have
/// equal fingerprints; unequal ones that collide are told apart by [`same_bits`].
fn fingerprint(grid: &[f64]) -> u64 {
    let n = grid.len();
    let pick = |i: usize| grid.get(i).map_or(0, |x| x.to_bits());
    [pick(1), pick(n / 2), pick(n.wrapping_sub(1))]
        .iter()
        .fold(n as u64 ^ 0x9e37_79b9_7f4a_7c15, |h, &b| {
            (h.rotate_left(23) ^ b).wrapping_mul(0x517c_c1b7_2722_0a95)
        })
}

impl GridTexts {
    /// An empty set.
    pub const fn new() -> GridTexts {
        GridTexts {
            inner: Mutex::new(Cache {
                entries: Vec::new(),
                bytes: 0,
                clock: 0,
                seen: Vec::new(),
                seen_next: 0,
            }),
        }
    }

    fn cache(&self) -> std::sync::MutexGuard<'_, Cache> {
        // the cache holds no invariant a panicking holder could break
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The remembered text of `grid` (a hit refreshes the entry), or whether it was seen
    /// before (`Err(true)`: remember it now) or not (`Err(false)`, and it is noted).
    fn lookup(&self, grid: &[f64], fp: u64) -> Result<Arc<RawValue>, bool> {
        let mut cache = self.cache();
        cache.clock += 1;
        let now = cache.clock;
        if let Some(e) = cache
            .entries
            .iter_mut()
            .find(|e| e.fingerprint == fp && same_bits(&e.values, grid))
        {
            e.last_used = now;
            return Ok(e.text.clone());
        }
        if cache.seen.contains(&fp) {
            return Err(true);
        }
        if cache.seen.len() < SEEN {
            cache.seen.push(fp);
        } else {
            let at = cache.seen_next;
            cache.seen[at] = fp;
        }
        cache.seen_next = (cache.seen_next + 1) % SEEN;
        Err(false)
    }

    fn remember(&self, grid: &[f64], fp: u64, text: Arc<RawValue>) {
        let mut cache = self.cache();
        if cache
            .entries
            .iter()
            .any(|e| e.fingerprint == fp && same_bits(&e.values, grid))
        {
            return;
        }
        cache.clock += 1;
        let entry = Entry {
            fingerprint: fp,
            values: grid.into(),
            text,
            last_used: cache.clock,
        };
        let need = entry.bytes();
        while !cache.entries.is_empty()
            && (cache.entries.len() >= ENTRIES || cache.bytes + need > BUDGET_BYTES)
        {
            let Some((oldest, _)) = cache
                .entries
                .iter()
                .enumerate()
                .min_by_key(|(_, e)| e.last_used)
            else {
                break;
            };
            let gone = cache.entries.swap_remove(oldest);
            cache.bytes -= gone.bytes();
        }
        cache.bytes += need;
        cache.entries.push(entry);
    }

    /// The text of `grid`: remembered, or encoded and remembered on its second sighting;
    /// `None` (write it directly) for a first sighting, for grids outside
    /// [`MIN_LEN`]..=[`MAX_LEN`], or that cannot be encoded.
    fn text(&self, grid: &[f64]) -> Option<Arc<RawValue>> {
        if !(MIN_LEN..=MAX_LEN).contains(&grid.len()) {
            return None;
        }
        let fp = fingerprint(grid);
        match self.lookup(grid, fp) {
            Ok(text) => {
                metrics::counter!("pulso_grid_text_cache_total", "outcome" => "hit").increment(1);
                Some(text)
            }
            Err(false) => {
                metrics::counter!("pulso_grid_text_cache_total", "outcome" => "first").increment(1);
                None
            }
            Err(true) => {
                metrics::counter!("pulso_grid_text_cache_total", "outcome" => "miss").increment(1);
                let text = encode(grid)?;
                self.remember(grid, fp, text.clone());
                Some(text)
            }
        }
    }
}

impl Default for GridTexts {
    fn default() -> Self {
        GridTexts::new()
    }
}

/// The JSON text of `grid` as serde_json writes it; `None` when it cannot be encoded.
fn encode(grid: &[f64]) -> Option<Arc<RawValue>> {
    let text = serde_json::to_string(grid).ok()?;
    RawValue::from_string(text).ok().map(Arc::from)
}

/// `serialize_with` for a grid field: the same output as serialising the `Vec<f64>`, with
/// the text of a recently seen equal grid reused. Meant for serde_json (every door's JSON
/// and `serde_json::to_value` understand the raw text); other formats are not used here.
pub fn serialize<S: Serializer>(grid: &[f64], s: S) -> Result<S::Ok, S::Error> {
    match GRID_TEXTS.text(grid) {
        Some(text) => text.serialize(s),
        None => grid.serialize(s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Serialize)]
    struct WithCache<'a> {
        #[serde(serialize_with = "serialize")]
        t: &'a [f64],
        y: f64,
    }

    #[derive(Serialize)]
    struct Plain<'a> {
        t: &'a [f64],
        y: f64,
    }

    fn both(t: &[f64]) -> (Vec<u8>, Vec<u8>) {
        (
            serde_json::to_vec(&WithCache { t, y: 1.5 }).unwrap(),
            serde_json::to_vec(&Plain { t, y: 1.5 }).unwrap(),
        )
    }

    #[test]
    fn cold_and_warm_text_equal_serde_json() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * (8.0 / 999.0)).collect();
        let (cold, plain) = both(&t);
        assert_eq!(cold, plain);
        let (warm, _) = both(&t);
        assert_eq!(warm, plain);
        let texts = GridTexts::new();
        assert!(
            texts.text(&t).is_none(),
            "a first sighting is written directly"
        );
        let first = texts.text(&t).unwrap();
        let again = texts.text(&t).unwrap();
        assert!(Arc::ptr_eq(&first, &again), "the grid is remembered");
        assert_eq!(first.get().as_bytes(), serde_json::to_vec(&t).unwrap());
    }

    #[test]
    fn a_grid_differing_in_one_bit_is_not_confused() {
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.01).collect();
        let mut u = t.clone();
        u[250] = f64::from_bits(u[250].to_bits() + 1);
        let _ = both(&t);
        let (got, want) = both(&u);
        assert_eq!(got, want);
        let mut z = t.clone();
        z[0] = -0.0; // equal as numbers, printed differently
        let (got, want) = both(&z);
        assert_eq!(got, want);
    }

    #[test]
    fn short_long_and_non_finite_grids_are_written_directly() {
        for t in [
            vec![0.0, 0.5, 1.0],
            vec![f64::NAN; 100],
            vec![0.25; MAX_LEN + 1],
        ] {
            let (got, want) = both(&t);
            assert_eq!(got, want);
        }
    }

    #[test]
    fn to_value_reads_the_raw_text() {
        let t: Vec<f64> = (0..200).map(|k| k as f64 / 3.0).collect();
        let _ = both(&t);
        let v = serde_json::to_value(WithCache { t: &t, y: 1.5 }).unwrap();
        assert_eq!(v, serde_json::to_value(Plain { t: &t, y: 1.5 }).unwrap());
    }

    #[test]
    fn the_cache_stays_bounded_and_keeps_the_recently_used() {
        let texts = GridTexts::new();
        let grid = |n: usize| -> Vec<f64> { (0..100).map(|k| (k + n) as f64).collect() };
        let _ = texts.text(&grid(0));
        let kept = texts.text(&grid(0)).unwrap();
        for n in 1..(3 * ENTRIES) {
            for _ in 0..2 {
                let got = texts.text(&grid(n)).map(|t| t.get().to_string());
                assert!(got.is_none_or(|t| t == serde_json::to_string(&grid(n)).unwrap()));
            }
            // grid 0 is used between every insertion: never the least recently used
            assert!(Arc::ptr_eq(&texts.text(&grid(0)).unwrap(), &kept));
        }
        assert_eq!(texts.cache().entries.len(), ENTRIES);
        assert!(texts.text(&[1.0; MIN_LEN - 1]).is_none());
    }

    #[test]
    fn the_byte_budget_evicts_long_grids() {
        let texts = GridTexts::new();
        // ~1.6 MB of text and 0.8 MB of values each: a handful fit in the budget
        let grid =
            |n: usize| -> Vec<f64> { (0..MAX_LEN).map(|k| (k * 7 + n) as f64 / 3.0).collect() };
        for n in 0..12 {
            let _ = texts.text(&grid(n));
            assert!(texts.text(&grid(n)).is_some());
            let c = texts.cache();
            assert!(c.bytes <= BUDGET_BYTES, "{} bytes", c.bytes);
            assert_eq!(c.bytes, c.entries.iter().map(Entry::bytes).sum::<usize>());
        }
        assert!(texts.cache().entries.len() < 12);
    }

    proptest! {
        #[test]
        fn any_grid_encodes_as_serde_json(
            start in -1e6f64..1e6, step in 1e-9f64..1e3, n in 0usize..400, repeat in 1usize..3,
        ) {
            let t: Vec<f64> = (0..n).map(|k| start + k as f64 * step).collect();
            for _ in 0..repeat {
                let (got, want) = both(&t);
                prop_assert_eq!(got, want);
            }
        }
    }
}
