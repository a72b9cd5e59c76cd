//! The one place that touches the linear-algebra crate (nalgebra): dense real matrices,
//! eigenvalues through the real Schur form, diagonal balancing and the matrix exponential.
//!
//! Everything returns `Result` instead of panicking: a decomposition that does not converge
//! or an exponential that overflows is reported as [`LinalgError`].

use super::C64;
use nalgebra::{DMatrix, DVector, SMatrix, Schur};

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

/// The eigenvalues of the `$n x $n` matrix `m` by the same real Schur iteration as the
/// dynamic case, on a matrix whose size is known at compile time: the same operations in
/// the same order (bit for bit the same eigenvalues, tested below) without the heap and the
/// run-time index arithmetic (the Schur iteration of a 3x3 companion matrix was a quarter
/// of a `margins` item in `pulso batch`, `perf`). A macro: nalgebra's Schur needs a
/// concrete `Const<N>`.
macro_rules! schur_fixed {
    ($n:literal, $m:expr, $max_iter:expr) => {{
        let fixed = SMatrix::<f64, $n, $n>::from_iterator($m.iter().copied());
        let schur =
            Schur::try_new(fixed, f64::EPSILON, $max_iter).ok_or(LinalgError::NoConvergence)?;
        schur.complex_eigenvalues().iter().copied().collect()
    }};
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
    let max_iter = 200 * n.max(10);
    let ev: Vec<C64> = match n {
        2 => schur_fixed!(2, m, max_iter),
        3 => schur_fixed!(3, m, max_iter),
        4 => schur_fixed!(4, m, max_iter),
        5 => schur_fixed!(5, m, max_iter),
        6 => schur_fixed!(6, m, max_iter),
        _ => {
            let schur =
                Schur::try_new(m, f64::EPSILON, max_iter).ok_or(LinalgError::NoConvergence)?;
            schur.complex_eigenvalues().iter().copied().collect()
        }
    };
    if ev.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    Ok(ev)
}

/// The hold integrals of `x' = A x + b u` over a step `h`, from one exponential of the
/// augmented matrix (Van Loan, "Computing integrals involving the matrix exponential", IEEE
/// TAC 23(3), 1978):
/// `exp([[A h, b h, 0], [0, 0, h], [0, 0, 0]]) = [[e^{Ah}, F1, F2], [0, 1, h], [0, 0, 1]]`
/// with `F1 = int_0^h e^{As} ds b` (the response to a held unit input) and
/// `F2 = int_0^h e^{As} (h - s) ds b` (to a unit ramp over the step). Returns
/// `(e^{Ah}, F1, F2)`; F2 is computed only when `ramp` is set (zeros otherwise).
pub fn hold_integrals(
    a: &Mat,
    b: &Vector,
    h: f64,
    ramp: bool,
) -> Result<(Mat, Vector, Vector), LinalgError> {
    let n = a.nrows();
    let k = if ramp { 2 } else { 1 };
    let mut m = Mat::zeros(n + k, n + k);
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] = a[(i, j)] * h;
        }
        m[(i, n)] = b[i] * h;
    }
    if ramp {
        m[(n, n + 1)] = h;
    }
    let e = expm(&m)?;
    let phi = e.view((0, 0), (n, n)).into_owned();
    let f1 = e.view((0, n), (n, 1)).column(0).into_owned();
    let f2 = if ramp {
        e.view((0, n + 1), (n, 1)).column(0).into_owned()
    } else {
        Vector::zeros(n)
    };
    Ok((phi, f1, f2))
}

/// The matrix exponential `e^A` (nalgebra: Higham's scaling-and-squaring with Padé
/// approximants of degree 3..13, "The scaling and squaring method for the matrix
/// exponential revisited", SIAM J. Matrix Anal. Appl. 26(4), 2005).
///
/// A matrix of large norm (a stable system sampled slowly: `A T` with `|A T|` of 1e6 and
/// more) is scaled here first by an exact power of two, `e^A = (e^{A/2^k})^{2^k}` with
/// `|A/2^k|_1 <= 2^10`, so that nalgebra's own scaling stays small; the `k` squarings then
/// let a decaying exponential underflow to its true tiny value (e^{-1e6} = 0) instead of
/// being refused. Only a result that exceeds the double range (an unstable mode with
/// `Re(p) T > 709`) is reported, as [`LinalgError::NonFinite`].
///
/// Rejects non-finite input and reports overflow of the result.
pub fn expm(a: &Mat) -> Result<Mat, LinalgError> {
    if !a.iter().all(|v| v.is_finite()) {
        return Err(LinalgError::NonFinite);
    }
    if a.iter().all(|&v| v == 0.0) {
        return Ok(Mat::identity(a.nrows(), a.ncols()));
    }
    // 1-norm (max column sum); at most 2^1024, so k <= 1014 squarings
    let norm = (0..a.ncols())
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !norm.is_finite() {
        return Err(LinalgError::NonFinite);
    }
    let k = if norm > 1024.0 {
        (norm / 1024.0).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    if k > 0 {
        let n = a.nrows() as u64;
        crate::core::budget::charge(k as u64 * n * n * n).map_err(|_| LinalgError::NonFinite)?;
    }
    let scaled = if k > 0 { a * 2f64.powi(-k) } else { a.clone() };
    let mut e = pade_exp(&scaled);
    for _ in 0..k {
        if !e.iter().all(|v| v.is_finite()) {
            return Err(LinalgError::NonFinite);
        }
        e = &e * &e;
    }
    if e.iter().all(|v| v.is_finite()) {
        Ok(e)
    } else {
        Err(LinalgError::NonFinite)
    }
}

/// nalgebra's `exp` (see [`expm`]) of a square matrix; sizes 2 to 5 (the augmented
/// matrices of the hold integrals of systems up to order 4) go through the same algorithm on
/// fixed-size, stack-allocated matrices. Those perform the same floating-point operations in
/// the same order as the heap-allocated ones (nalgebra multiplies matrices of at most 5 rows
/// or columns column by column with `gemv` for both), so the result is identical bit for
/// bit (`tests::small_exp_is_nalgebras_bit_for_bit`); they only save the ~40 heap
/// allocations of the intermediate powers and Padé terms.
fn pade_exp(a: &Mat) -> Mat {
    macro_rules! fixed {
        ($n:literal) => {{
            let e = nalgebra::SMatrix::<f64, $n, $n>::from_fn(|i, j| a[(i, j)]).exp();
            Mat::from_fn($n, $n, |i, j| e[(i, j)])
        }};
    }
    if a.nrows() != a.ncols() {
        return a.exp();
    }
    match a.nrows() {
        2 => fixed!(2),
        3 => fixed!(3),
        4 => fixed!(4),
        5 => fixed!(5),
        _ => a.exp(),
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

    /// The general (dynamic-size) Schur path for any size.
    fn eigenvalues_dynamic(a: &Mat) -> Vec<C64> {
        let n = a.nrows();
        let (m, _) = balance(a);
        Schur::try_new(m, f64::EPSILON, 200 * n.max(10))
            .unwrap()
            .complex_eigenvalues()
            .iter()
            .copied()
            .collect()
    }

    #[test]
    fn fixed_size_schur_equals_the_dynamic_one_bit_for_bit() {
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut checked = 0;
        for n in 2..=6 {
            for case in 0..400 {
                let a = match case % 4 {
                    // dense, entries spread over decades
                    0 => Mat::from_fn(n, n, |_, _| next() * 10f64.powi((next() * 6.0) as i32)),
                    // a companion matrix (how roots() calls it)
                    1 => {
                        let c: Vec<f64> = (0..n).map(|_| next() * 50.0).collect();
                        Mat::from_fn(n, n, |i, j| {
                            if i == 0 {
                                -c[j]
                            } else if i == j + 1 {
                                1.0
                            } else {
                                0.0
                            }
                        })
                    }
                    // repeated roots: the companion of (x - r)^n
                    2 => {
                        let r = next() * 3.0;
                        let mut p = vec![1.0];
                        for _ in 0..n {
                            let mut q = vec![0.0; p.len() + 1];
                            for (k, &v) in p.iter().enumerate() {
                                q[k] += v;
                                q[k + 1] -= r * v;
                            }
                            p = q;
                        }
                        Mat::from_fn(n, n, |i, j| {
                            if i == 0 {
                                -p[j + 1]
                            } else if i == j + 1 {
                                1.0
                            } else {
                                0.0
                            }
                        })
                    }
                    // sparse, with exact zeros
                    _ => Mat::from_fn(n, n, |_, _| if next() > 0.3 { next() } else { 0.0 }),
                };
                let fixed = eigenvalues(&a).unwrap();
                let dynamic = eigenvalues_dynamic(&a);
                assert_eq!(fixed.len(), dynamic.len());
                for (f, d) in fixed.iter().zip(&dynamic) {
                    assert_eq!(
                        (f.re.to_bits(), f.im.to_bits()),
                        (d.re.to_bits(), d.im.to_bits()),
                        "n = {n}, case {case}: {f} vs {d}"
                    );
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 5 * 400);
    }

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
    fn small_exp_is_nalgebras_bit_for_bit() {
        // matrices of every size 2..=5 over norms from 1e-8 to 1e3 (every Padé degree, and
        // scaling and squaring) give exactly nalgebra's heap-allocated result
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for n in 2..=5 {
            for scale in [1e-8, 1e-3, 0.05, 0.3, 1.0, 2.5, 10.0, 100.0, 1e3] {
                for _ in 0..20 {
                    let a = Mat::from_fn(n, n, |_, _| next() * scale);
                    let want = a.exp();
                    let got = pade_exp(&a);
                    assert_eq!(got.shape(), want.shape());
                    for (g, w) in got.iter().zip(want.iter()) {
                        assert_eq!(g.to_bits(), w.to_bits(), "n {n}, scale {scale}: {a}");
                    }
                }
            }
        }
        // the hold-integral shape: [[A h, b h], [0, 0]] of a 2nd-order companion form
        let h = 0.1;
        let a = Mat::from_row_slice(3, 3, &[-3.0 * h, -20.0 * h, h, h, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let (want, got) = (a.exp(), pade_exp(&a));
        assert!(
            got.iter()
                .zip(want.iter())
                .all(|(g, w)| g.to_bits() == w.to_bits())
        );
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
        // e^{710} exceeds the double range, e^{700} does not
        assert_eq!(
            expm(&Mat::from_row_slice(1, 1, &[710.0])),
            Err(LinalgError::NonFinite)
        );
        let e = expm(&Mat::from_row_slice(1, 1, &[700.0])).unwrap();
        assert!((e[(0, 0)] - 700f64.exp()).abs() <= 1e-12 * 700f64.exp());
    }

    #[test]
    fn expm_of_large_stable_matrices_closed_forms() {
        // [[a, b], [0, 0]] t: e = [[e^{at}, b (e^{at} - 1)/a], [0, 1]] (the zoh pair)
        for (a, b, t) in [
            (-1.0, 1.0, 1e6),
            (-1.0, 1.0, 3e3),
            (-1e3, 1e3, 1.0),
            (-2.0, 5.0, 1e300),
            (-1.0, 1.0, 20.0),
            (-0.5, 2.0, 1500.0),
        ] {
            let m = Mat::from_row_slice(2, 2, &[a * t, b * t, 0.0, 0.0]);
            let e = expm(&m).unwrap();
            let ea = (a * t).exp();
            let want = [ea, b * (ea - 1.0) / a, 0.0, 1.0];
            let got = [e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]];
            for (g, w) in got.iter().zip(want) {
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs().max(1e-300),
                    "{a} {b} {t}: {got:?} vs {want:?}"
                );
            }
        }
        // a rotation-decay block of huge norm: e^{-1e5 t}(cos, sin) underflows to 0
        let m = Mat::from_row_slice(2, 2, &[-1e5, 3e5, -3e5, -1e5]);
        let e = expm(&m).unwrap();
        assert!(e.iter().all(|v| *v == 0.0), "{e}");
    }
}
