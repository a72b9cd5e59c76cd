//! The one place that touches the linear-algebra crate (nalgebra): dense real matrices,
//! eigenvalues through the real Schur form, diagonal balancing and the matrix exponential.
//!
//! Everything returns `Result` instead of panicking: a decomposition that does not converge
//! or an exponential that overflows is reported as [`LinalgError`].

use super::C64;
use nalgebra::{DMatrix, DVector, Schur};

/// Dense real matrix.
pub type Mat = DMatrix<f64>;
/// Dense real column vector.
pub type Vector = DVector<f64>;

/// Failures of the numerical kernels.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// The QR iteration of the Schur decomposition did not converge.
    #[error("the eigenvalue iteration did not converge")]
    NoConvergence,
    /// A result overflowed or became NaN.
    #[error("the computation overflowed (non-finite intermediate result)")]
    NonFinite,
}

/// Eigenvalues of a real square matrix: balanced (Parlett–Reinsch, powers of two, so the
/// similarity is exact), then the real Schur form `A = Q T Q^T` whose 1x1 and 2x2 diagonal
/// blocks give the eigenvalues (complex ones as exact conjugate pairs).
pub fn eigenvalues(a: &Mat) -> Result<Vec<C64>, LinalgError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if !a.iter().all(|v| v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    if n == 1 {
        return Ok(vec![C64::new(a[(0, 0)], 0.0)]);
    }
    crate::core::budget::charge(10 * (n as u64).pow(3)).map_err(|_| LinalgError::NonFinite)?;
    let (m, _) = balance(a);
    let schur =
        Schur::try_new(m, f64::EPSILON, 200 * n.max(10)).ok_or(LinalgError::NoConvergence)?;
    let ev: Vec<C64> = schur.complex_eigenvalues().iter().copied().collect();
    if ev.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    Ok(ev)
}

/// The matrix exponential `e^A` (nalgebra: Higham's scaling-and-squaring with Padé
/// approximants of degree 3..13, "The scaling and squaring method for the matrix
/// exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005).
///
/// Rejects non-finite input and reports overflow of the result.
pub fn expm(a: &Mat) -> Result<Mat, LinalgError> {
    if !a.iter().all(|v| v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    // e^A overflows long before the 1-norm reaches this; refusing early also keeps the
    // number of squarings (log2 of the norm) bounded.
    if a.iter().map(|v| v.abs()).sum::<f64>() > 1e6 {
        return Err(LinalgError::NonFinite);
    }
    if a.iter().all(|&v| v == 0.0) {
        return Ok(Mat::identity(a.nrows(), a.ncols()));
    }
    let e = a.exp();
    if e.iter().all(|v| v.is_finite()) {
        Ok(e)
    } else {
        Err(LinalgError::NonFinite)
    }
}

/// Diagonal balancing `A' = D^-1 A D` with `D` a diagonal of powers of two (exact in floating
/// point): the LAPACK `dgebal` scheme (off-diagonal row and column 1-norms brought within a
/// factor of 2 of each other, sweep after sweep), with every loop bounded so that extreme
/// or subnormal entries cannot make it spin. Returns `(A', d)` with `d` the diagonal of `D`.
pub fn balance(a: &Mat) -> (Mat, Vec<f64>) {
    let n = a.nrows();
    let mut m = a.clone();
    let mut d = vec![1.0; n];
    if n < 2 || !m.iter().all(|v| v.is_finite()) {
        return (m, d);
    }
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0f64;
            // each step moves the ratio r/c by 4; 1100 steps span the exponent range
            for _ in 0..1100 {
                if c >= r / 2.0 {
                    break;
                }
                c *= 2.0;
                r /= 2.0;
                f *= 2.0;
            }
            for _ in 0..1100 {
                if c < r * 2.0 {
                    break;
                }
                c /= 2.0;
                r *= 2.0;
                f /= 2.0;
            }
            if c + r < 0.95 * s && f.is_finite() && f > 0.0 && (d[i] * f).is_normal() {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    m[(j, i)] *= f;
                    m[(i, j)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_companion() {
        // x^3 - 6x^2 + 11x - 6 = (x-1)(x-2)(x-3)
        let a = Mat::from_row_slice(3, 3, &[6.0, -11.0, 6.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let mut ev: Vec<f64> = eigenvalues(&a).unwrap().iter().map(|z| z.re).collect();
        ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for (got, want) in ev.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn expm_of_rotation_generator() {
        let t = 0.7f64;
        let a = Mat::from_row_slice(2, 2, &[0.0, -t, t, 0.0]);
        let e = expm(&a).unwrap();
        assert!((e[(0, 0)] - t.cos()).abs() < 1e-15);
        assert!((e[(1, 0)] - t.sin()).abs() < 1e-15);
    }

    #[test]
    fn expm_rejects_overflow() {
        let a = Mat::from_row_slice(1, 1, &[1e7]);
        assert_eq!(expm(&a), Err(LinalgError::NonFinite));
    }
}
