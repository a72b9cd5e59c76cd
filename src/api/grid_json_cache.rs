//! The JSON text of independent-variable grids (a step response's `t`, a frequency
//! response's `frequencies`), remembered for the grids seen last.
//!
//! Why: a grid depends only on the request's horizon and point count (or frequency range),
//! and the requests that share one are the common case (every student answer to one
//! problem, a sweep over gains with one horizon), while writing shortest round-trip
//! decimals costs about 16 ns per number on this machine: for a 1 000-point step response,
//! the `t` array alone is ~17 µs, a fifth of the whole request (`perf`, `bench/load.sh`).
//!
//! Exactness: an entry is reused only when the grid is equal to it bit for bit, and its text
//! is serde_json's own encoding of those numbers, so the bytes written are identical to
//! serialising the array afresh (tested below). Bounded: at most [`ENTRIES`] grids of
//! [`MIN_LEN`]..=[`MAX_LEN`] numbers; the least recently used is replaced.

use std::sync::{Arc, Mutex};

use serde::{Serialize, Serializer};
use serde_json::value::RawValue;

/// Grids shorter than this are written directly (cheap).
pub const MIN_LEN: usize = 64;
/// Grids longer than this are written directly (an entry stays below ~2 MB of text).
pub const MAX_LEN: usize = 100_000;
/// Grids remembered.
pub const ENTRIES: usize = 16;

struct Entry {
    values: Arc<[f64]>,
    text: Arc<RawValue>,
    last_used: u64,
}

struct Cache {
    entries: Vec<Entry>,
    clock: u64,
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

impl GridTexts {
    /// An empty set.
    pub const fn new() -> GridTexts {
        GridTexts {
            inner: Mutex::new(Cache {
                entries: Vec::new(),
                clock: 0,
            }),
        }
    }

    fn cache(&self) -> std::sync::MutexGuard<'_, Cache> {
        // the cache holds no invariant a panicking holder could break
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The remembered text of `grid`, if any (a hit refreshes the entry).
    fn lookup(&self, grid: &[f64]) -> Option<Arc<RawValue>> {
        let mut cache = self.cache();
        cache.clock += 1;
        let now = cache.clock;
        let e = cache
            .entries
            .iter_mut()
            .find(|e| same_bits(&e.values, grid))?;
        e.last_used = now;
        Some(e.text.clone())
    }

    fn remember(&self, grid: &[f64], text: Arc<RawValue>) {
        let mut cache = self.cache();
        if cache.entries.iter().any(|e| same_bits(&e.values, grid)) {
            return;
        }
        cache.clock += 1;
        let entry = Entry {
            values: grid.into(),
            text,
            last_used: cache.clock,
        };
        if cache.entries.len() < ENTRIES {
            cache.entries.push(entry);
        } else if let Some(oldest) = cache.entries.iter_mut().min_by_key(|e| e.last_used) {
            *oldest = entry;
        }
    }

    /// The text of `grid`: remembered, or encoded and remembered; `None` for grids outside
    /// [`MIN_LEN`]..=[`MAX_LEN`] or that cannot be encoded.
    fn text(&self, grid: &[f64]) -> Option<Arc<RawValue>> {
        if !(MIN_LEN..=MAX_LEN).contains(&grid.len()) {
            return None;
        }
        if let Some(text) = self.lookup(grid) {
            metrics::counter!("pulso_grid_text_cache_total", "outcome" => "hit").increment(1);
            return Some(text);
        }
        metrics::counter!("pulso_grid_text_cache_total", "outcome" => "miss").increment(1);
        let text = encode(grid)?;
        self.remember(grid, text.clone());
        Some(text)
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
        let kept = texts.text(&grid(0)).unwrap();
        for n in 1..(3 * ENTRIES) {
            assert_eq!(
                texts.text(&grid(n)).unwrap().get(),
                serde_json::to_string(&grid(n)).unwrap()
            );
            // grid 0 is used between every insertion: never the least recently used
            assert!(Arc::ptr_eq(&texts.text(&grid(0)).unwrap(), &kept));
        }
        assert_eq!(texts.cache().entries.len(), ENTRIES);
        assert!(texts.text(&[1.0; MIN_LEN - 1]).is_none());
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
