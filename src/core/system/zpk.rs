//! Zeros-poles-gain form: `G(x) = k prod(x - z_i) / prod(x - p_i)` (docs/CONVENTIONS.md §1).

use crate::core::{C64, CoreError};

/// Zeros, poles and gain. Zeros and poles must each be closed under conjugation.
#[derive(Clone, Debug, PartialEq)]
pub struct Zpk {
    /// Zeros (with multiplicity).
    pub zeros: Vec<C64>,
    /// Poles (with multiplicity).
    pub poles: Vec<C64>,
    /// Gain `k`.
    pub gain: f64,
}

/// Relative tolerance within which two roots count as a conjugate pair (they are then
/// replaced by an exact pair through their mean).
pub const CONJUGATE_TOL: f64 = 1e-9;

/// Checks that `roots` is closed under conjugation (within [`CONJUGATE_TOL`]) and returns it
/// with every pair made exact. The error names the index of a root without a partner.
pub fn conjugate_closed(roots: &[C64]) -> Result<Vec<C64>, usize> {
    let mut out = Vec::with_capacity(roots.len());
    let mut used = vec![false; roots.len()];
    for i in 0..roots.len() {
        if used[i] {
            continue;
        }
        let r = roots[i];
        if !r.re.is_finite() || !r.im.is_finite() {
            return Err(i);
        }
        let scale = r.norm().max(1.0);
        if r.im.abs() <= CONJUGATE_TOL * scale {
            // real root, unless its own tiny imaginary part is paired below; treat as real
            used[i] = true;
            out.push(C64::new(r.re, 0.0));
            continue;
        }
        let partner = (0..roots.len())
            .filter(|&j| j != i && !used[j])
            .filter(|&j| (roots[j].conj() - r).norm() <= CONJUGATE_TOL * scale)
            .min_by(|&a, &b| {
                (roots[a].conj() - r)
                    .norm()
                    .total_cmp(&(roots[b].conj() - r).norm())
            });
        match partner {
            Some(j) => {
                used[i] = true;
                used[j] = true;
                let m = (r + roots[j].conj()) * 0.5;
                let m = C64::new(m.re, m.im.abs());
                out.push(m.conj());
                out.push(m);
            }
            None => return Err(i),
        }
    }
    Ok(out)
}

impl Zpk {
    /// Validates finiteness and conjugate pairing; pairs are made exact.
    pub fn new(zeros: Vec<C64>, poles: Vec<C64>, gain: f64) -> Result<Zpk, CoreError> {
        if !gain.is_finite() {
            return Err(CoreError::invalid("the gain must be a finite number").member("gain"));
        }
        let zeros = conjugate_closed(&zeros).map_err(|i| {
            CoreError::invalid(format!(
                "zero {i} ({}) has no conjugate partner; complex zeros of a real system come in pairs re ± im",
                zeros[i]
            ))
            .member("zeros")
        })?;
        let poles = conjugate_closed(&poles).map_err(|i| {
            CoreError::invalid(format!(
                "pole {i} ({}) has no conjugate partner; complex poles of a real system come in pairs re ± im",
                poles[i]
            ))
            .member("poles")
        })?;
        Ok(Zpk { zeros, poles, gain })
    }
}
