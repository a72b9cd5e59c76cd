//! Matched pole-zero mapping (MATLAB's rule, docs/CONVENTIONS.md §2).
//!
//! Every finite pole and zero of G maps to `e^{pT}`; `max(n - m - 1, 0)` zeros are added at
//! z = -1 (n poles, m zeros, counting those at s = 0). The gain K of
//! `K prod(z - zeta)/prod(z - pi)` matches the low-frequency behaviour: with
//! `q = (#poles at 0) - (#zeros at 0)` and `K_c = lim_{s->0} s^q G(s)` (the ratio of the lowest
//! non-zero coefficients of num and den), `lim_{z->1} ((z-1)/T)^q G_d(z) = K_c`, i.e.
//! `K = K_c T^q prod_{pi != 1}(1 - pi) / prod_{zeta != 1}(1 - zeta)`; q = 0 keeps the DC gain.
//! Example: `11/(s(s+1))`, T = 0.1 -> `0.052339 (z+1)/((z-1)(z-0.904837))`.

use super::hold::map_poles;
use crate::core::poly::Poly;
use crate::core::system::{SampleTime, Tf, Timebase};
use crate::core::{C64, CoreError};

/// The matched equivalent of `g` at `ts`, with the (already rounded) delay `n` samples.
pub fn matched(g: &Tf, ts: SampleTime, n: usize) -> Result<Tf, CoreError> {
    let t = ts.get();
    let poles = g.poles()?;
    let zeros = g.zeros()?;
    if g.num().is_zero() {
        return Tf::new(
            Poly::zero(),
            Poly::constant(1.0),
            Timebase::Discrete(ts),
            n as f64,
        );
    }
    let np = poles.len();
    let nz = zeros.len();
    let q = g.den().trailing_zeros() as i32 - g.num().trailing_zeros() as i32;
    let lowest = |p: &Poly| {
        let c = p.coeffs();
        c[c.len() - 1 - p.trailing_zeros()]
    };
    let kc = lowest(g.num()) / lowest(g.den());
    let pd = map_poles(&poles, t);
    let mut zd = map_poles(&zeros, t);
    zd.extend(std::iter::repeat_n(
        C64::new(-1.0, 0.0),
        np.saturating_sub(nz + 1),
    ));
    let prod_one_minus = |v: &[C64]| {
        v.iter()
            .filter(|x| !(x.re == 1.0 && x.im == 0.0))
            .fold(C64::new(1.0, 0.0), |acc, x| acc * (1.0 - x))
    };
    let k = kc * t.powi(q) * (prod_one_minus(&pd) / prod_one_minus(&zd)).re;
    if !k.is_finite() {
        return Err(CoreError::not_computable("the matched gain overflows"));
    }
    let num = Poly::from_roots(&zd).scale(k);
    let den = Poly::from_roots(&pd);
    Tf::with_roots(
        num,
        den,
        Timebase::Discrete(ts),
        n as f64,
        Some(pd),
        Some(zd),
    )
}
