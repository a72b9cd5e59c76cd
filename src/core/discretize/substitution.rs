//! The substitution methods: `G_d(z) = G(s)` at `s = P(z)/Q(z)` (docs/CONVENTIONS.md §2).
//!
//! | method | s = |
//! |---|---|
//! | tustin | `(2/T)(z-1)/(z+1)`, prewarped: `(w/tan(wT/2))(z-1)/(z+1)` |
//! | forward_euler | `(z-1)/T` |
//! | backward_euler | `(z-1)/(T z)` |
//! | simpson | `(3/T)(z^2-1)/(z^2+4z+1)` (from `1/s ~ (T/3)(1+4z^-1+z^-2)/(1-z^-2)`; order doubles) |
//!
//! With `G = sum a_k s^k / sum b_k s^k`, `n = deg den`: `num_d = sum a_k P^k Q^(n-k)`,
//! `den_d = sum b_k P^k Q^(n-k)`, then normalised (monic, common z^k removed), so a relative
//! degree puts zeros at z = -1 (tustin), z = 0 (backward Euler) or the roots of z^2+4z+1
//! (simpson). Reference: Franklin, Powell & Workman §6.1; MATLAB `c2d` ('tustin', prewarp).

use super::Method;
use crate::core::poly::Poly;
use crate::core::system::{SampleTime, Tf, Timebase};
use crate::core::{C64, CoreError};

/// `s = P(z)/Q(z)` for a substitution method.
pub fn substitution(method: Method, t: f64) -> Result<(Poly, Poly), CoreError> {
    Ok(match method {
        Method::Tustin { prewarp: None } => (
            Poly::new(vec![2.0 / t, -2.0 / t]),
            Poly::new(vec![1.0, 1.0]),
        ),
        Method::Tustin { prewarp: Some(w) } => {
            let half = w * t / 2.0;
            if !(w > 0.0 && half < std::f64::consts::FRAC_PI_2) {
                return Err(CoreError::invalid(format!(
                    "the prewarp frequency must lie in (0, pi/T) = (0, {}) rad/s (got {w})",
                    crate::core::system::display::format_sig(std::f64::consts::PI / t, 6)
                ))
                .at("prewarp_frequency"));
            }
            let k = w / half.tan();
            (Poly::new(vec![k, -k]), Poly::new(vec![1.0, 1.0]))
        }
        Method::ForwardEuler => (Poly::new(vec![1.0 / t, -1.0 / t]), Poly::constant(1.0)),
        Method::BackwardEuler => (
            Poly::new(vec![1.0 / t, -1.0 / t]),
            Poly::new(vec![1.0, 0.0]),
        ),
        Method::Simpson => (
            Poly::new(vec![3.0 / t, 0.0, -3.0 / t]),
            Poly::new(vec![1.0, 4.0, 1.0]),
        ),
        _ => {
            return Err(CoreError::invalid(format!(
                "{} is not a substitution method",
                method.name()
            )));
        }
    })
}

/// Applies the substitution of `method` to the rational part of `g`; the result carries the
/// (already rounded) delay `n` samples.
pub fn substitute(g: &Tf, ts: SampleTime, method: Method, n: usize) -> Result<Tf, CoreError> {
    let (p, q) = substitution(method, ts.get())?;
    let deg = g.den().degree();
    let num = g.num().compose_rational(&p, &q, deg);
    let den = g.den().compose_rational(&p, &q, deg);
    if den.is_zero() {
        return Err(CoreError::not_computable(
            "the substituted denominator vanishes",
        ));
    }
    let t = ts.get();
    let extra = deg - g.num().degree().min(deg);
    let mapped = |roots: Result<Vec<C64>, CoreError>, excess: usize| -> Option<Vec<C64>> {
        let mut out = Vec::new();
        for r in roots.ok()? {
            out.extend(map_root(method, t, r)?);
        }
        for _ in 0..excess {
            out.extend(q_roots(method));
        }
        Some(out)
    };
    let poles = mapped(g.poles(), 0);
    let zeros = if g.num().is_zero() {
        None
    } else {
        mapped(g.zeros(), extra)
    };
    Tf::with_roots(num, den, Timebase::Discrete(ts), n as f64, poles, zeros)
}

/// The image(s) in z of a root `s0` of `G`: the roots of `P(z) - s0 Q(z)`. Mapping the
/// roots, instead of finding the roots of the substituted coefficients, keeps a multiple or
/// clustered root as accurate as it was in s (a 7-fold pole spreads as eps^(1/7) when it is
/// re-found from coefficients). `None` when the image is at infinity (s0 = the pole of the
/// map), where the degree drops.
fn map_root(method: Method, t: f64, s0: C64) -> Option<Vec<C64>> {
    let one = C64::new(1.0, 0.0);
    let conj = s0.im < 0.0;
    let s = if conj { s0.conj() } else { s0 };
    let images: Vec<C64> = match method {
        Method::Tustin { prewarp } => {
            let k = match prewarp {
                None => 2.0 / t,
                Some(w) => w / (w * t / 2.0).tan(),
            };
            vec![(s + k) / (-s + k)]
        }
        Method::ForwardEuler => vec![one + s * t],
        Method::BackwardEuler => vec![one / (one - s * t)],
        Method::Simpson => {
            // (k - s) z^2 - 4 s z - (k + s) = 0, k = 3/T
            let k = 3.0 / t;
            let a = -s + k;
            let b = s * -4.0;
            let c = -(s + k);
            let sq = (b * b - a * c * 4.0).sqrt();
            // the cancellation-free pair: q = -(b + sign sqrt)/2, roots q/a and c/q
            let q = if (b.conj() * sq).re >= 0.0 {
                -(b + sq) / 2.0
            } else {
                -(b - sq) / 2.0
            };
            let pair = [q / a, c / q];
            if s.im == 0.0 {
                pair.map(|z| C64::new(z.re, 0.0)).to_vec()
            } else {
                pair.to_vec()
            }
        }
        _ => return None,
    };
    if images
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return None;
    }
    let images = images.into_iter().map(|z| {
        let z = if s.im == 0.0 { C64::new(z.re, 0.0) } else { z };
        if conj { z.conj() } else { z }
    });
    Some(images.collect())
}

/// The roots of `Q(z)`: the zeros a relative degree puts in z (see the module doc).
fn q_roots(method: Method) -> Vec<C64> {
    match method {
        Method::Tustin { .. } => vec![C64::new(-1.0, 0.0)],
        Method::BackwardEuler => vec![C64::new(0.0, 0.0)],
        Method::Simpson => {
            let r = 3f64.sqrt();
            vec![C64::new(-2.0 + r, 0.0), C64::new(-2.0 - r, 0.0)]
        }
        _ => Vec::new(),
    }
}
