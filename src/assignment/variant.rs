//! The variant of a problem a student gets: a stated, stable function of (seed, student id,
//! problem id), the same on every machine and in every version.
//!
//! Let the problem's variables, sorted by name (byte order), be `v_1 < v_2 < ... < v_k`,
//! with `n_1, ..., n_k` values each (a list's values in the order written; a grid's
//! `min, min + step, ..., max`). Let
//!
//! ```text
//! h = the first 8 bytes of SHA-256("{seed}/{student}/{problem}") read as a big-endian u64
//! ```
//!
//! (`seed` in decimal, the student id and the problem id as given, UTF-8). Then `h` is read
//! as a mixed-radix number whose least significant digit belongs to `v_1`:
//!
//! ```text
//! i_1 = h mod n_1,  h_1 = h div n_1
//! i_2 = h_1 mod n_2, h_2 = h_1 div n_2   ... and so on up to v_k
//! ```
//!
//! and `v_j` takes its `i_j`-th value (0-based). A problem without variables has one
//! variant. The uniformity bias of `h mod n` is below `n / 2^64`.

use sha2::{Digest, Sha256};

use serde_json::{Map, Number, Value};

use crate::error::ApiError;

/// The values of one variable, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its values (numbers or strings).
    pub values: Vec<Value>,
}

/// `h` of the module documentation: the first 8 bytes of SHA-256 of
/// `"{seed}/{student}/{problem}"`, big-endian.
pub fn draw_hash(seed: u64, student: &str, problem: &str) -> u64 {
    let digest = Sha256::digest(format!("{seed}/{student}/{problem}").as_bytes());
    let mut b = [0u8; 8];
    b.copy_from_slice(&digest[..8]);
    u64::from_be_bytes(b)
}

/// The value indices `i_1..i_k` of hash `h` for variables (sorted by name) with `counts`.
pub fn digits(mut h: u64, counts: &[usize]) -> Vec<usize> {
    counts
        .iter()
        .map(|&n| {
            let n = n.max(1) as u64;
            let i = h % n;
            h /= n;
            i as usize
        })
        .collect()
}

/// The variant (name -> value) of `variables` (sorted by name) for a student.
pub fn draw(variables: &[Variable], seed: u64, student: &str, problem: &str) -> Map<String, Value> {
    let counts: Vec<usize> = variables.iter().map(|v| v.values.len()).collect();
    let idx = digits(draw_hash(seed, student, problem), &counts);
    variables
        .iter()
        .zip(idx)
        .map(|(v, i)| (v.name.clone(), pick(v, i)))
        .collect()
}

/// The `i`-th value of `v` (null for a variable without values, which validation refuses).
pub fn pick(v: &Variable, i: usize) -> Value {
    v.values.get(i).cloned().unwrap_or(Value::Null)
}

/// The number of variants: the product of the value counts (saturating).
pub fn count(variables: &[Variable]) -> u64 {
    variables
        .iter()
        .fold(1u64, |p, v| p.saturating_mul(v.values.len() as u64))
}

/// The variant of index `k` (0 <= k < count) in the same mixed radix (`v_1` least significant).
pub fn nth(variables: &[Variable], k: u64) -> Map<String, Value> {
    let counts: Vec<usize> = variables.iter().map(|v| v.values.len()).collect();
    variables
        .iter()
        .zip(digits(k, &counts))
        .map(|(v, i)| (v.name.clone(), pick(v, i)))
        .collect()
}

/// A number as a JSON value: an integer when it is one (|x| < 2^53), else a float.
pub fn number(x: f64) -> Option<Value> {
    if x.fract() == 0.0 && x.abs() < 9_007_199_254_740_992.0 {
        Some(Value::Number(Number::from(x as i64)))
    } else {
        Number::from_f64(x).map(Value::Number)
    }
}

/// Digits after the decimal point of the shortest round-trip form of `x` (None when that
/// form has an exponent or more than 15 of them).
fn decimals(x: f64) -> Option<usize> {
    let s = format!("{x}");
    if s.contains(['e', 'E']) {
        return None;
    }
    let d = s.split_once('.').map_or(0, |(_, f)| f.len());
    (d <= 15).then_some(d)
}

/// The values of the grid `min, min + step, ..., max` (at most `max_values`), each
/// `min + i step` rounded to the decimals of min and step (so `0.1` steps give `0.3`, not
/// `0.30000000000000004`). `ptr` names the grid in errors.
pub fn grid(
    min: f64,
    max: f64,
    step: f64,
    max_values: usize,
    ptr: &str,
) -> Result<Vec<Value>, ApiError> {
    if !(min.is_finite() && max.is_finite() && step.is_finite()) {
        return Err(ApiError::invalid(
            ptr,
            "min, max and step are finite numbers",
        ));
    }
    if step <= 0.0 {
        return Err(ApiError::invalid(
            format!("{ptr}/step"),
            format!("step is > 0, got {step}"),
        ));
    }
    if max < min {
        return Err(ApiError::invalid(
            format!("{ptr}/max"),
            format!("max ({max}) is >= min ({min})"),
        ));
    }
    let steps = (max - min) / step;
    let n = steps.round();
    if (steps - n).abs() > 1e-9 * n.max(1.0) {
        return Err(ApiError::invalid(
            format!("{ptr}/max"),
            format!(
                "max ({max}) is min ({min}) plus a whole number of steps ({step}); {steps:.4} steps is not"
            ),
        ));
    }
    if n + 1.0 > max_values as f64 {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "the grid has {} values; at most {max_values} are accepted (max_variable_values)",
                n + 1.0
            ),
        ));
    }
    let d = decimals(min).zip(decimals(step)).map(|(a, b)| a.max(b));
    let mut out = Vec::with_capacity(n as usize + 1);
    for i in 0..=(n as u64) {
        let mut x = min + i as f64 * step;
        if let Some(d) = d {
            x = format!("{x:.d$}").parse().unwrap_or(x);
        }
        out.push(number(x).ok_or_else(|| ApiError::invalid(ptr, "the grid's values are finite"))?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_hash_is_sha256_big_endian() {
        // python3 -c 'import hashlib; print(int.from_bytes(hashlib.sha256(b"2026/ana.perez@uni.edu/q1").digest()[:8], "big"))'
        assert_eq!(
            draw_hash(2026, "ana.perez@uni.edu", "q1"),
            18_031_706_031_495_085_924
        );
    }

    #[test]
    fn digits_are_mixed_radix_least_significant_first() {
        // in radices (3, 4, 5): 23 = 2 + 3 * (3 + 4 * 1)
        assert_eq!(digits(23, &[3, 4, 5]), vec![2, 3, 1]);
        assert_eq!(digits(0, &[3, 4]), vec![0, 0]);
    }

    #[test]
    fn grids_round_to_their_decimals() {
        let g = grid(0.1, 0.5, 0.1, 100, "/g").unwrap();
        assert_eq!(
            g,
            vec![json!(0.1), json!(0.2), json!(0.3), json!(0.4), json!(0.5)]
        );
        let g = grid(1.0, 3.0, 0.5, 100, "/g").unwrap();
        assert_eq!(
            g,
            vec![json!(1), json!(1.5), json!(2), json!(2.5), json!(3)]
        );
        assert_eq!(
            grid(1.0, 3.2, 0.5, 100, "/g").unwrap_err().field.as_deref(),
            Some("/g/max")
        );
        assert_eq!(
            grid(1.0, 3.0, 0.0, 100, "/g").unwrap_err().field.as_deref(),
            Some("/g/step")
        );
        assert_eq!(
            grid(0.0, 100.0, 1.0, 10, "/g")
                .unwrap_err()
                .field
                .as_deref(),
            Some("/g")
        );
    }
}
