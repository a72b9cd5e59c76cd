//! The substitution methods: `G_d(z) = G(s)` at `s = P(z)/Q(z)` (CONVENTIONS §2).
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
use crate::core::CoreError;
use crate::core::poly::Poly;
use crate::core::system::{SampleTime, Tf, Timebase};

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
                    std::f64::consts::PI / t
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
    Tf::new(num, den, Timebase::Discrete(ts), n as f64)
}
