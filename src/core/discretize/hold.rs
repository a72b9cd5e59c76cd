//! The hold equivalents, exact for a fractional delay (modified z-transform), docs/CONVENTIONS.md §2.
//!
//! With `tau = N T + theta`, `L = T - theta`, `Z_theta{F} = sum_k f(kT - theta) z^-k`:
//!
//! | kind | G_d(z) (times z^-N) |
//! |---|---|
//! | zoh | `(1 - z^-1) Z_theta{G/s}`: step invariance |
//! | foh | `((z-1)^2/(T z)) Z_theta{G/s^2}`: triangle hold (MATLAB) |
//! | impulse | `T Z_theta{G}` (`h(0) = T g(0)`, needs D = 0) |
//! | pulse | `Z_theta{G}` (+ D when theta = 0): ideal sampler, the pulse transfer function |
//!
//! Method. The denominator is known in closed form: `prod (z - e^{p_i T})` over the poles of
//! G, times `z` for zoh/foh when `theta > 0` (the extra pole at the origin of the modified
//! z-transform). The numerator is then fixed by the first `deg den + 1` Markov parameters
//! `h_k` of `G_d = sum_k h_k z^-k`: `num_j = sum_{i<=j} den_i h_{j-i}`. The `h_k` are samples
//! of the continuous response to the hold's input, computed exactly from a balanced
//! realisation `(A, b, c, d)` through the exponentials of the augmented matrices
//! `[[A, b], [0, 0]]` and `[[A, b, 0], [0, 0, 1], [0, 0, 0]]`, which give
//! `e^{At}`, `F1(t) = int_0^t e^{As} ds b` and `F2(t) = int_0^t (t-s) e^{As} ds b`:
//!
//! * zoh: `h_0 = d` (theta = 0) or 0; `h_1 = c F1(L) + d [theta > 0]`;
//!   `h_k = c Phi^{k-2} e^{AL} F1(T)` for k >= 2 (Phi = e^{AT}); for theta = 0 this is
//!   `c Phi^{k-1} Gamma` with `Gamma = F1(T)`, i.e. `H(z) = z^-(N+1) c (zI - Phi)^-1 (Gamma0 z + Gamma1)`.
//! * impulse / pulse (scale `s = T` or 1): theta = 0: `h_k = s c Phi^k b` (+ d at k = 0 for
//!   pulse); theta > 0: `h_0 = 0`, `h_k = s c Phi^{k-1} e^{AL} b`.
//! * foh: `h_j = int g(jT - theta - sigma) tri(sigma) d sigma` with the unit triangle of
//!   half-width T; theta = 0: `h_0 = c F2(T)/T + d`, `h_j = c Phi^{j-1} K` with
//!   `K = (Phi F2(T) + T F1(T) - F2(T))/T`; theta > 0: `h_0 = c F2(L)/T + d L/T`,
//!   `h_1 = c (e^{AL} F2(T)/T + F1(L) - F2(L)/T) + d theta/T`, `h_j = c Phi^{j-2} e^{AL} K`.
//!
//! References: Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, §4.3 and §6.3
//! (zoh/foh and the modified z-transform); Ogata, *Discrete-Time Control Systems*, App. B;
//! MATLAB `c2d` documentation (foh = triangle hold, impulse = T-scaled impulse invariance).

use super::DelaySplit;
use crate::core::linalg::{self, Mat, Vector};
use crate::core::poly::Poly;
use crate::core::system::convert::realize;
use crate::core::system::{SampleTime, Tf, Timebase};
use crate::core::{C64, CoreError};

/// Which hold (or sampler) precedes the plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HoldKind {
    /// Zero-order hold.
    Zoh,
    /// Triangle (first-order, non-causal) hold.
    Foh,
    /// T-scaled impulse invariance.
    Impulse,
    /// Ideal sampler.
    Pulse,
}

/// The exact hold equivalent of a proper continuous `g` (delay included) at sample time `ts`.
pub fn hold_equivalent(
    g: &Tf,
    ts: SampleTime,
    kind: HoldKind,
    split: DelaySplit,
) -> Result<Tf, CoreError> {
    let t = ts.get();
    let theta = split.theta;
    let d = g.direct_term();
    match kind {
        HoldKind::Impulse if d != 0.0 => {
            return Err(CoreError::invalid(
                "impulse invariance needs a strictly proper system (no direct term D); use pulse, zoh or tustin for a biproper one",
            ));
        }
        HoldKind::Pulse if d != 0.0 && theta > 0.0 => {
            return Err(CoreError::invalid(
                "the pulse transfer function of a system with a direct term D is undefined for a fractional delay (the sampler hits the jump); use zoh, or make the delay a whole number of samples",
            ));
        }
        _ => {}
    }
    let extra_pole = theta > 0.0 && matches!(kind, HoldKind::Zoh | HoldKind::Foh);
    let poles_c = g.poles()?;
    let mut poles_d = map_poles(&poles_c, t);
    if extra_pole {
        poles_d.push(C64::new(0.0, 0.0));
    }
    let den = Poly::from_roots(&poles_d);
    if !den.is_finite() {
        return Err(CoreError::not_computable(
            "e^{pT} overflows for a pole of the system; use a smaller sample time",
        ));
    }
    let m = den.degree();
    let ss = realize(g)?;
    let h = markov(&ss.a, &ss.b, &ss.c, ss.d, t, theta, kind, m + 1)?;
    let dc = den.coeffs();
    let mut num = vec![0.0; m + 1];
    for j in 0..=m {
        num[j] = (0..=j).map(|i| dc[i] * h[j - i]).sum();
    }
    if theta == 0.0 {
        match kind {
            // z C adj(zI - Phi) b: the constant term is exactly zero (plus D den for pulse)
            HoldKind::Impulse => num[m] = 0.0,
            HoldKind::Pulse => num[m] = d * dc[m],
            _ => {}
        }
    }
    let tb = Timebase::Discrete(ts);
    Tf::with_roots(
        Poly::new(num),
        den,
        tb,
        split.whole as f64,
        Some(poles_d),
        None,
    )
}

/// `e^{p T}` for every pole, keeping conjugate pairs exact.
pub fn map_poles(poles: &[C64], t: f64) -> Vec<C64> {
    let mut out = Vec::with_capacity(poles.len());
    for p in poles {
        if p.im == 0.0 {
            out.push(C64::new((p.re * t).exp(), 0.0));
        } else if p.im > 0.0 {
            let w = (p * t).exp();
            out.push(w);
            out.push(w.conj());
        }
    }
    out
}

/// `(e^{At}, F1(t), F2(t))` ([`linalg::hold_integrals`]; F2 only when `second` is set).
fn integrals(
    a: &Mat,
    b: &Vector,
    t: f64,
    second: bool,
) -> Result<(Mat, Vector, Vector), CoreError> {
    linalg::hold_integrals(a, b, t, second).map_err(|_| {
        CoreError::not_computable(
            "the matrix exponential e^{AT} overflows; use a smaller sample time",
        )
    })
}

/// The first `count` Markov parameters of the hold equivalent (module documentation).
#[allow(clippy::too_many_arguments)]
fn markov(
    a: &Mat,
    b: &Vector,
    c: &Vector,
    d: f64,
    t: f64,
    theta: f64,
    kind: HoldKind,
    count: usize,
) -> Result<Vec<f64>, CoreError> {
    let n = a.nrows();
    let mut h = vec![0.0; count];
    let l = t - theta;
    let frac = theta > 0.0;
    if n == 0 {
        // static gain d
        match kind {
            HoldKind::Zoh => {
                if frac {
                    if count > 1 {
                        h[1] = d;
                    }
                } else {
                    h[0] = d;
                }
            }
            HoldKind::Foh => {
                if frac {
                    h[0] = d * l / t;
                    if count > 1 {
                        h[1] = d * theta / t;
                    }
                } else {
                    h[0] = d;
                }
            }
            HoldKind::Pulse => h[0] = d,
            HoldKind::Impulse => {}
        }
        return Ok(h);
    }
    // fills h[start..] with c Phi^(k-start) v
    let propagate = |h: &mut [f64], start: usize, v: Vector, phi: &Mat| {
        let mut v = v;
        for (k, hk) in h.iter_mut().enumerate().skip(start) {
            *hk = c.dot(&v);
            if k + 1 < count {
                v = phi * v;
            }
        }
    };
    match kind {
        HoldKind::Zoh => {
            let (phi, gamma, _) = integrals(a, b, t, false)?;
            if !frac {
                h[0] = d;
                propagate(&mut h, 1, gamma, &phi);
            } else {
                let (e1, gamma0, _) = integrals(a, b, l, false)?;
                h[0] = 0.0;
                if count > 1 {
                    h[1] = c.dot(&gamma0) + d;
                }
                propagate(&mut h, 2, &e1 * gamma, &phi);
            }
        }
        HoldKind::Impulse | HoldKind::Pulse => {
            let s = if kind == HoldKind::Impulse { t } else { 1.0 };
            let (phi, _, _) = integrals(a, b, t, false)?;
            let bs = b * s;
            if !frac {
                propagate(&mut h, 0, bs, &phi);
                if kind == HoldKind::Pulse {
                    h[0] += d;
                }
            } else {
                let (e1, _, _) = integrals(a, b, l, false)?;
                h[0] = 0.0;
                propagate(&mut h, 1, &e1 * bs, &phi);
            }
        }
        HoldKind::Foh => {
            let (phi, f1, f2) = integrals(a, b, t, true)?;
            let k_vec = (&phi * &f2 + &f1 * t - &f2) / t;
            if !frac {
                h[0] = c.dot(&f2) / t + d;
                propagate(&mut h, 1, k_vec, &phi);
            } else {
                let (e1, f1l, f2l) = integrals(a, b, l, true)?;
                h[0] = c.dot(&f2l) / t + d * l / t;
                if count > 1 {
                    let v = &e1 * &f2 / t + &f1l - &f2l / t;
                    h[1] = c.dot(&v) + d * theta / t;
                }
                propagate(&mut h, 2, &e1 * k_vec, &phi);
            }
        }
    }
    if h.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::not_computable(
            "the sampled response overflows; use a smaller sample time",
        ));
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::discretize::split_delay;

    fn tf(num: &[f64], den: &[f64], delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Continuous,
            delay,
        )
        .unwrap()
    }

    fn close(a: &[f64], b: &[f64], rel: f64) {
        let s = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= rel * s, "{a:?} vs {b:?}");
        }
    }

    fn run(g: &Tf, t: f64, kind: HoldKind) -> Tf {
        hold_equivalent(
            g,
            SampleTime::new(t).unwrap(),
            kind,
            split_delay(g.delay(), t),
        )
        .unwrap()
    }

    #[test]
    fn integrator_closed_forms() {
        let t = 0.3;
        let g = tf(&[1.0], &[1.0, 0.0], 0.0);
        // zoh 1/s = T/(z-1); foh = (T/2)(z+1)/(z-1); impulse = T z/(z-1); pulse = z/(z-1)
        close(run(&g, t, HoldKind::Zoh).num().coeffs(), &[t], 1e-15);
        close(
            run(&g, t, HoldKind::Foh).num().coeffs(),
            &[t / 2.0, t / 2.0],
            1e-15,
        );
        close(
            run(&g, t, HoldKind::Impulse).num().coeffs(),
            &[t, 0.0],
            1e-15,
        );
        close(
            run(&g, t, HoldKind::Pulse).num().coeffs(),
            &[1.0, 0.0],
            1e-15,
        );
        // zoh with a fractional delay theta: ((T - theta) z + theta) / (z (z - 1))
        let theta = 0.1;
        let gd = run(&tf(&[1.0], &[1.0, 0.0], theta), t, HoldKind::Zoh);
        close(gd.num().coeffs(), &[t - theta, theta], 1e-14);
        close(gd.den().coeffs(), &[1.0, -1.0, 0.0], 1e-15);
        assert_eq!(gd.delay(), 0.0);
    }

    #[test]
    fn seed_pulse_example() {
        // 6/((s+1)(s+4)) at T = 0.5: 0.94239 z / ((z - 0.60653)(z - 0.13533))
        let gd = run(&tf(&[6.0], &[1.0, 5.0, 4.0], 0.0), 0.5, HoldKind::Pulse);
        let k = 2.0 * ((-0.5f64).exp() - (-2.0f64).exp());
        close(gd.num().coeffs(), &[k, 0.0], 1e-14);
        close(
            gd.den().coeffs(),
            &[1.0, -((-0.5f64).exp() + (-2.0f64).exp()), (-2.5f64).exp()],
            1e-14,
        );
    }

    #[test]
    fn static_gain_with_fractional_delay() {
        let g = tf(&[2.0], &[1.0], 0.25);
        let zoh = run(&g, 1.0, HoldKind::Zoh);
        assert_eq!(zoh.num().coeffs(), &[2.0]);
        assert_eq!(zoh.den().coeffs(), &[1.0, 0.0]);
        let foh = run(&g, 1.0, HoldKind::Foh);
        close(foh.num().coeffs(), &[1.5, 0.5], 1e-15);
    }
}
