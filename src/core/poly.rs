//! Real polynomials, coefficients stored highest power first (MATLAB / python-control order):
//! `p(x) = c[0] x^n + c[1] x^(n-1) + ... + c[n]`.
//!
//! The zero polynomial is `[0.0]`; every other polynomial has a non-zero leading coefficient
//! after [`Poly::trim`]. Arithmetic never trims implicitly except where stated, so exact
//! structural zeros (e.g. a trailing zero that means a root at the origin) are kept.

use super::C64;

/// A real polynomial, highest power first.
#[derive(Clone, Debug, PartialEq)]
pub struct Poly {
    c: Vec<f64>,
}

impl Poly {
    /// Builds a polynomial from coefficients (highest power first); exact leading zeros are
    /// dropped, an empty slice is the zero polynomial.
    pub fn new(coeffs: impl Into<Vec<f64>>) -> Self {
        let mut p = Poly { c: coeffs.into() };
        p.trim_exact();
        p
    }

    /// The constant polynomial `k`.
    pub fn constant(k: f64) -> Self {
        Poly { c: vec![k] }
    }

    /// The zero polynomial.
    pub fn zero() -> Self {
        Poly::constant(0.0)
    }

    /// The monomial `x`.
    pub fn x() -> Self {
        Poly { c: vec![1.0, 0.0] }
    }

    /// `x^k`.
    pub fn monomial(k: usize) -> Self {
        let mut c = vec![0.0; k + 1];
        c[0] = 1.0;
        Poly { c }
    }

    /// Coefficients, highest power first.
    pub fn coeffs(&self) -> &[f64] {
        &self.c
    }

    /// Consumes the polynomial into its coefficient vector.
    pub fn into_coeffs(self) -> Vec<f64> {
        self.c
    }

    /// Degree (the zero polynomial has degree 0).
    pub fn degree(&self) -> usize {
        self.c.len() - 1
    }

    /// True when every coefficient is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.c.iter().all(|&v| v == 0.0)
    }

    /// Leading coefficient.
    pub fn leading(&self) -> f64 {
        self.c[0]
    }

    /// Largest coefficient magnitude.
    pub fn max_abs(&self) -> f64 {
        self.c.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|v| v.is_finite())
    }

    fn trim_exact(&mut self) {
        let first = self.c.iter().position(|&v| v != 0.0);
        match first {
            Some(i) => {
                self.c.drain(..i);
            }
            None => self.c = vec![0.0],
        }
    }

    /// Drops leading coefficients with `|c| <= rel * max|c|` (docs/CONVENTIONS.md §1 uses 1e-14).
    pub fn trim_relative(&mut self, rel: f64) {
        let scale = self.max_abs();
        let first = self.c.iter().position(|&v| v.abs() > rel * scale);
        match first {
            Some(i) => {
                self.c.drain(..i);
            }
            None => self.c = vec![0.0],
        }
    }

    /// Number of exactly-zero trailing coefficients (the multiplicity of the root x = 0);
    /// 0 for the zero polynomial.
    pub fn trailing_zeros(&self) -> usize {
        if self.is_zero() {
            return 0;
        }
        self.c.iter().rev().take_while(|&&v| v == 0.0).count()
    }

    /// Divides by `x^k` (drops k trailing coefficients, which the caller knows are zero).
    pub fn drop_trailing(&mut self, k: usize) {
        let k = k.min(self.c.len() - 1);
        self.c.truncate(self.c.len() - k);
    }

    /// `self * x^k`.
    pub fn shift(&self, k: usize) -> Poly {
        if self.is_zero() {
            return Poly::zero();
        }
        let mut c = self.c.clone();
        c.extend(std::iter::repeat_n(0.0, k));
        Poly { c }
    }

    /// `k * self`.
    pub fn scale(&self, k: f64) -> Poly {
        Poly::new(self.c.iter().map(|v| v * k).collect::<Vec<_>>())
    }

    /// `self + other`.
    pub fn add(&self, other: &Poly) -> Poly {
        let n = self.c.len().max(other.c.len());
        let mut c = vec![0.0; n];
        for (i, v) in self.c.iter().enumerate() {
            c[n - self.c.len() + i] += v;
        }
        for (i, v) in other.c.iter().enumerate() {
            c[n - other.c.len() + i] += v;
        }
        Poly::new(c)
    }

    /// `self - other`.
    pub fn sub(&self, other: &Poly) -> Poly {
        self.add(&other.scale(-1.0))
    }

    /// `self * other` (coefficient convolution).
    pub fn mul(&self, other: &Poly) -> Poly {
        if self.is_zero() || other.is_zero() {
            return Poly::zero();
        }
        let mut c = vec![0.0; self.c.len() + other.c.len() - 1];
        for (i, a) in self.c.iter().enumerate() {
            for (j, b) in other.c.iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        Poly::new(c)
    }

    /// `self^k` by repeated squaring.
    pub fn pow(&self, k: usize) -> Poly {
        let mut result = Poly::constant(1.0);
        let mut base = self.clone();
        let mut e = k;
        while e > 0 {
            if e & 1 == 1 {
                result = result.mul(&base);
            }
            e >>= 1;
            if e > 0 {
                base = base.mul(&base);
            }
        }
        result
    }

    /// Horner evaluation at a real point.
    pub fn eval(&self, x: f64) -> f64 {
        self.c.iter().fold(0.0, |acc, &v| acc * x + v)
    }

    /// Horner evaluation at a complex point.
    pub fn eval_c(&self, x: C64) -> C64 {
        self.c
            .iter()
            .fold(C64::new(0.0, 0.0), |acc, &v| acc * x + v)
    }

    /// The derivative `p'(x)`.
    pub fn derivative(&self) -> Poly {
        let n = self.degree();
        if n == 0 {
            return Poly::zero();
        }
        Poly::new(
            self.c[..n]
                .iter()
                .enumerate()
                .map(|(i, v)| v * (n - i) as f64)
                .collect::<Vec<_>>(),
        )
    }

    /// Euclidean division: `self = q * divisor + r` with `deg r < deg divisor`.
    /// The divisor must not be the zero polynomial.
    pub fn div_rem(&self, divisor: &Poly) -> (Poly, Poly) {
        let d = divisor.c.as_slice();
        let nd = d.len();
        if self.c.len() < nd {
            return (Poly::zero(), self.clone());
        }
        let mut rem = self.c.clone();
        let nq = rem.len() - nd + 1;
        let mut q = vec![0.0; nq];
        for i in 0..nq {
            let f = rem[i] / d[0];
            q[i] = f;
            for j in 0..nd {
                rem[i + j] -= f * d[j];
            }
            rem[i] = 0.0;
        }
        let r = rem[nq..].to_vec();
        (Poly::new(q), Poly::new(r))
    }

    /// `sum_k a_k P^k Q^(n-k)` for `self = sum_k a_k x^k` and `n >= deg self`: the numerator
    /// of `self(P/Q) * Q^n`, i.e. the substitution `x = P(z)/Q(z)` cleared of denominators.
    pub fn compose_rational(&self, p: &Poly, q: &Poly, n: usize) -> Poly {
        let deg = self.degree();
        debug_assert!(n >= deg);
        // powers of P and Q up to n
        let mut p_pow = Vec::with_capacity(n + 1);
        let mut q_pow = Vec::with_capacity(n + 1);
        p_pow.push(Poly::constant(1.0));
        q_pow.push(Poly::constant(1.0));
        for k in 1..=n {
            p_pow.push(p_pow[k - 1].mul(p));
            q_pow.push(q_pow[k - 1].mul(q));
        }
        let mut acc = Poly::zero();
        for (i, &a) in self.c.iter().enumerate() {
            if a == 0.0 {
                continue;
            }
            let k = deg - i;
            acc = acc.add(&p_pow[k].mul(&q_pow[n - k]).scale(a));
        }
        acc
    }

    /// The monic polynomial `prod (x - r_i)`. Roots must be closed under conjugation (a
    /// root with `im > 0` is paired with its conjugate, which is skipped); the result is
    /// built from real linear and quadratic factors, so its coefficients are exactly real.
    pub fn from_roots(roots: &[C64]) -> Poly {
        let mut p = Poly::constant(1.0);
        for r in roots {
            if r.im == 0.0 {
                p = p.mul(&Poly {
                    c: vec![1.0, -r.re],
                });
            } else if r.im > 0.0 {
                p = p.mul(&Poly {
                    c: vec![1.0, -2.0 * r.re, r.re * r.re + r.im * r.im],
                });
            }
        }
        p
    }

    /// The Taylor coefficients of `p` at `x0`: `p(x0 + h) = sum_j t_j h^j` (lowest power
    /// first), by repeated synthetic division.
    pub fn taylor_at(&self, x0: C64) -> Vec<C64> {
        let mut c: Vec<C64> = self.c.iter().map(|&v| C64::new(v, 0.0)).collect();
        let n = c.len();
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            // synthetic division of c[0..n-k] by (x - x0); the remainder is the next Taylor coefficient
            let m = n - k;
            for i in 1..m {
                let prev = c[i - 1];
                c[i] += prev * x0;
            }
            out.push(c[m - 1]);
        }
        out
    }
}

/// The monic complex polynomial `prod_i (x - z_i)`, coefficients highest power first, in
/// complex arithmetic (no pairing of conjugates, unlike [`Poly::from_roots`]: it serves to
/// compare root sets coefficient by coefficient).
pub fn monic_from_roots(roots: &[C64]) -> Vec<C64> {
    let mut acc = vec![C64::new(1.0, 0.0)];
    for &r in roots {
        acc.push(C64::new(0.0, 0.0));
        for k in (1..acc.len()).rev() {
            let prev = acc[k - 1];
            acc[k] -= r * prev;
        }
    }
    acc
}

impl Poly {
    /// `sum_i |c_i| r^(n-i)` by Horner's rule: `|p|` evaluated with absolute coefficients at
    /// modulus `r`. Times eps, the typical rounding error of evaluating `p` at a point of
    /// modulus `r` (Higham, *Accuracy and Stability of Numerical Algorithms*, §5.1; the worst
    /// case is `2n` times that).
    pub fn abs_horner_bound(&self, r: f64) -> f64 {
        self.c.iter().fold(0.0, |acc, &c| acc * r + c.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monic_product_and_horner_bound_match_hand_values() {
        // (x - 1)(x - 2i) = x^2 - (1 + 2i) x + 2i
        let c = monic_from_roots(&[C64::new(1.0, 0.0), C64::new(0.0, 2.0)]);
        assert_eq!(
            c,
            vec![C64::new(1.0, 0.0), C64::new(-1.0, -2.0), C64::new(0.0, 2.0)]
        );
        // |1| 2^2 + |-3| 2 + |2| = 12
        assert_eq!(Poly::new(vec![1.0, -3.0, 2.0]).abs_horner_bound(2.0), 12.0);
    }

    #[test]
    fn arithmetic_matches_hand_values() {
        let a = Poly::new(vec![1.0, 2.0]); // x + 2
        let b = Poly::new(vec![1.0, -3.0, 1.0]);
        assert_eq!(a.mul(&b).coeffs(), &[1.0, -1.0, -5.0, 2.0]);
        assert_eq!(a.add(&b).coeffs(), &[1.0, -2.0, 3.0]);
        assert_eq!(b.sub(&b).coeffs(), &[0.0]);
        assert_eq!(a.pow(3).coeffs(), &[1.0, 6.0, 12.0, 8.0]);
        assert_eq!(b.derivative().coeffs(), &[2.0, -3.0]);
        assert_eq!(b.eval(2.0), -1.0);
        let v = b.eval_c(C64::new(0.0, 1.0));
        assert_eq!(v, C64::new(0.0, -3.0));
    }

    #[test]
    fn division_reconstructs_dividend() {
        let n = Poly::new(vec![2.0, 3.0, -1.0, 5.0]);
        let d = Poly::new(vec![1.0, 1.0]);
        let (q, r) = n.div_rem(&d);
        assert_eq!(q.mul(&d).add(&r).coeffs(), n.coeffs());
        assert_eq!(r.degree(), 0);
        assert_eq!(r.coeffs(), &[n.eval(-1.0)]);
    }

    #[test]
    fn from_roots_pairs_conjugates() {
        let p = Poly::from_roots(&[
            C64::new(-1.0, 2.0),
            C64::new(-1.0, -2.0),
            C64::new(3.0, 0.0),
        ]);
        // (x^2 + 2x + 5)(x - 3) = x^3 - x^2 - x - 15
        assert_eq!(p.coeffs(), &[1.0, -1.0, -1.0, -15.0]);
    }

    #[test]
    fn compose_rational_is_substitution() {
        // p(x) = x^2 + 1 with x = (z-1)/(z+1), n = 2: (z-1)^2 + (z+1)^2 = 2z^2 + 2
        let p = Poly::new(vec![1.0, 0.0, 1.0]);
        let r = p.compose_rational(&Poly::new(vec![1.0, -1.0]), &Poly::new(vec![1.0, 1.0]), 2);
        assert_eq!(r.coeffs(), &[2.0, 0.0, 2.0]);
    }

    #[test]
    fn taylor_coefficients() {
        // p(x) = x^3 at x0 = 2: (2+h)^3 = 8 + 12h + 6h^2 + h^3
        let p = Poly::new(vec![1.0, 0.0, 0.0, 0.0]);
        let t = p.taylor_at(C64::new(2.0, 0.0));
        let re: Vec<f64> = t.iter().map(|c| c.re).collect();
        assert_eq!(re, vec![8.0, 12.0, 6.0, 1.0]);
    }

    #[test]
    fn trims() {
        let mut p = Poly::new(vec![0.0, 1e-20, 1.0, 0.0]);
        assert_eq!(p.coeffs(), &[1e-20, 1.0, 0.0]);
        assert_eq!(p.trailing_zeros(), 1);
        p.trim_relative(1e-14);
        assert_eq!(p.coeffs(), &[1.0, 0.0]);
    }
}
