//! Conversions between the transfer-function, zpk and state-space forms.
//!
//! * zpk -> tf: `num = k prod(x - z_i)`, `den = prod(x - p_i)` from real linear and
//!   quadratic factors; the roots are kept as the tf's known poles/zeros.
//! * tf -> zpk: roots of `num` and `den` ([`crate::core::roots`]), gain `num[0]`.
//! * tf -> ss: controllable canonical form (first-row companion), then a diagonal
//!   power-of-two similarity (Parlett–Reinsch balancing), which leaves the transfer
//!   function exactly unchanged and makes the exponentials well conditioned.
//! * ss -> tf: `den = det(xI - A)` from the eigenvalues of A; `num = den(x) G(x)` (exactly
//!   `det(xI - A + bc) - det(xI - A) + d det(xI - A)`) interpolated on a circle around the
//!   spectrum by the inverse DFT.

use super::{Ss, Tf, Timebase, Zpk};
use crate::core::linalg::{self, Mat, Vector};
use crate::core::poly::Poly;
use crate::core::{C64, CoreError};

/// zpk -> tf (roots kept as known poles and zeros).
pub fn zpk_to_tf(zpk: &Zpk, timebase: Timebase, delay: f64) -> Result<Tf, CoreError> {
    let num = Poly::from_roots(&zpk.zeros).scale(zpk.gain);
    let den = Poly::from_roots(&zpk.poles);
    let zeros = if zpk.gain == 0.0 {
        Vec::new()
    } else {
        zpk.zeros.clone()
    };
    Tf::with_roots(
        num,
        den,
        timebase,
        delay,
        Some(zpk.poles.clone()),
        Some(zeros),
    )
}

/// tf -> zpk.
pub fn tf_to_zpk(tf: &Tf) -> Result<Zpk, CoreError> {
    Ok(Zpk {
        zeros: tf.zeros()?,
        poles: tf.poles()?,
        gain: tf.gain(),
    })
}

/// A balanced controllable-canonical realisation of a proper transfer function (of its
/// rational part: a delay of `tf` is not part of the state space, and is left to the
/// caller).
pub fn realize(tf: &Tf) -> Result<Ss, CoreError> {
    if !tf.is_proper() {
        return Err(CoreError::invalid(format!(
            "the system is improper (numerator degree {} > denominator degree {}) and has no state-space realisation",
            tf.num().degree(),
            tf.den().degree()
        )));
    }
    let n = tf.order();
    let den = tf.den().coeffs();
    let mut num = vec![0.0; n + 1];
    let nc = tf.num().coeffs();
    num[n + 1 - nc.len()..].copy_from_slice(nc);
    let d = num[0];
    let mut a = Mat::zeros(n, n);
    let mut b = Vector::zeros(n);
    let mut c = Vector::zeros(n);
    for j in 0..n {
        a[(0, j)] = -den[j + 1];
        c[j] = num[j + 1] - d * den[j + 1];
    }
    for i in 1..n {
        a[(i, i - 1)] = 1.0;
    }
    if n > 0 {
        b[0] = 1.0;
    }
    let (ab, scale) = linalg::balance(&a);
    for i in 0..n {
        b[i] /= scale[i];
        c[i] *= scale[i];
    }
    Ok(Ss { a: ab, b, c, d })
}

/// ss -> tf (see the module documentation for the method).
pub fn ss_to_tf(ss: &Ss, timebase: Timebase, delay: f64) -> Result<Tf, CoreError> {
    let n = ss.order();
    if !ss
        .a
        .iter()
        .chain(ss.b.iter())
        .chain(ss.c.iter())
        .all(|v| v.is_finite())
        || !ss.d.is_finite()
    {
        return Err(CoreError::invalid(
            "state-space matrices must hold finite numbers",
        ));
    }
    if n == 0 {
        return Tf::new(Poly::constant(ss.d), Poly::constant(1.0), timebase, delay);
    }
    let poles = linalg::eigenvalues(&ss.a)?;
    let den = Poly::from_roots(&poles);
    let num = numerator_by_interpolation(ss, &poles)?;
    Tf::with_roots(num, den, timebase, delay, Some(poles), None)
}

/// `num(x) = det(xI - A) (c (xI - A)^-1 b + d)`, degree <= n, interpolated at the n+1 points
/// `x_k = rho e^{2 pi i k/(n+1)}` on a circle of radius `rho = 1.5 max|lambda|` (every
/// eigenvalue well inside) and recovered by the inverse DFT. The error of the coefficient of
/// `x^p` is about `eps |num(x_k)| / rho^p`, without the cancellation a Markov-parameter
/// convolution suffers when the poles are large or clustered.
fn numerator_by_interpolation(ss: &Ss, poles: &[C64]) -> Result<Poly, CoreError> {
    let n = ss.order();
    let m = n + 1;
    let rmax = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    let rho = if rmax > 0.0 { 1.5 * rmax } else { 1.0 };
    let ac = ss.a.map(|v| C64::new(v, 0.0));
    let bc = nalgebra::DVector::from_iterator(n, ss.b.iter().map(|&v| C64::new(v, 0.0)));
    let mut values = Vec::with_capacity(m);
    for k in 0..m {
        let x = C64::from_polar(rho, std::f64::consts::TAU * k as f64 / m as f64);
        let mut shifted = -ac.clone();
        for i in 0..n {
            shifted[(i, i)] += x;
        }
        let sol = shifted.lu().solve(&bc).ok_or_else(|| {
            CoreError::not_computable("(xI - A) is singular on the interpolation circle")
        })?;
        let cx: C64 = (0..n).map(|i| sol[i] * ss.c[i]).sum();
        let det = poles
            .iter()
            .fold(C64::new(1.0, 0.0), |acc, p| acc * (x - p));
        values.push(det * (cx + ss.d));
    }
    // the inverse DFT of the samples, scaled coefficients `c_p rho^p`
    let scaled: Vec<f64> = (0..m)
        .map(|p| {
            let acc: C64 = (0..m)
                .map(|k| {
                    values[k]
                        * C64::from_polar(1.0, -std::f64::consts::TAU * (k * p) as f64 / m as f64)
                })
                .sum();
            acc.re / m as f64
        })
        .collect();
    // The samples carry the error of the solves, eps cond(xI - A) |num(x)|, and cond is
    // typically 1e2..1e3 for a balanced realisation: a scaled coefficient below
    // 1e3 (n+1) eps max|num(x_k)| cannot be told from zero and is a structural zero (a
    // spurious -1e-15 x^7 would otherwise add a zero near 1e14 and change the relative
    // degree).
    let vmax = values.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let noise = 1e3 * m as f64 * f64::EPSILON * vmax;
    let mut coeffs = vec![0.0; m];
    for (p, c) in scaled.iter().enumerate() {
        // coefficient of x^p, stored highest power first
        coeffs[n - p] = if c.abs() <= noise {
            0.0
        } else {
            c / rho.powi(p as i32)
        };
    }
    // the leading coefficient of num over the monic den is exactly d
    coeffs[0] = ss.d;
    if coeffs.iter().any(|c| !c.is_finite()) {
        return Err(CoreError::not_computable("the numerator overflows"));
    }
    Ok(Poly::new(coeffs))
}

/// The numerator `num(z)` of degree `deg den` such that `num/den` has the Markov parameters
/// `h_0, h_1, ...` (`num/den = sum_k h_k x^-k`): `num_j = sum_{i<=j} den_i h_(j-i)`.
/// `h` must hold at least `deg den + 1` values.
pub fn numerator_from_markov(den: &Poly, h: &[f64]) -> Poly {
    let d = den.coeffs();
    let n = d.len() - 1;
    let mut num = vec![0.0; n + 1];
    for j in 0..=n {
        let mut acc = 0.0;
        for i in 0..=j {
            acc += d[i] * h[j - i];
        }
        num[j] = acc;
    }
    Poly::new(num)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], rel: f64) -> bool {
        let s = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= rel * s)
    }

    #[test]
    fn tf_ss_tf_round_trip() {
        let tf = Tf::new(
            Poly::new(vec![2.0, 3.0, -1.0, 5.0]),
            Poly::new(vec![1.0, 6.0, 11.0, 6.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        let ss = realize(&tf).unwrap();
        let back = ss_to_tf(&ss, Timebase::Continuous, 0.0).unwrap();
        assert!(
            close(back.num().coeffs(), tf.num().coeffs(), 1e-13),
            "{:?}",
            back.num()
        );
        assert!(
            close(back.den().coeffs(), tf.den().coeffs(), 1e-13),
            "{:?}",
            back.den()
        );
    }

    #[test]
    fn zpk_round_trip() {
        let zpk = Zpk::new(
            vec![C64::new(-1.0, 0.0)],
            vec![
                C64::new(-2.0, 3.0),
                C64::new(-2.0, -3.0),
                C64::new(-0.5, 0.0),
            ],
            4.0,
        )
        .unwrap();
        let tf = zpk_to_tf(&zpk, Timebase::Continuous, 0.0).unwrap();
        assert_eq!(tf.num().coeffs(), &[4.0, 4.0]);
        // (s^2 + 4s + 13)(s + 0.5) = s^3 + 4.5 s^2 + 15 s + 6.5
        assert_eq!(tf.den().coeffs(), &[1.0, 4.5, 15.0, 6.5]);
        let back = tf_to_zpk(&tf).unwrap();
        assert_eq!(back.poles.len(), 3);
        assert_eq!(back.gain, 4.0);
    }

    #[test]
    fn markov_numerator() {
        // 1/(z - 0.5) = z^-1 + 0.5 z^-2 + ...
        let den = Poly::new(vec![1.0, -0.5]);
        let num = numerator_from_markov(&den, &[0.0, 1.0]);
        assert_eq!(num.coeffs(), &[1.0]);
    }
}
