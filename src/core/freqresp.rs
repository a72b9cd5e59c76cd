//! Frequency response (docs/CONVENTIONS.md §4b): `G(jw) e^{-jw tau}` for continuous systems,
//! `G(e^{jwT}) z^-N` for discrete ones; magnitude (abs, dB), phase in degrees unwrapped
//! continuously from the lowest frequency, real and imaginary parts, and the exact
//! bandwidth.
//!
//! Phase: at the first frequency the branch `-90 q + wrap(arg G + 90 q)` (q = poles minus zeros
//! at s = 0 / z = 1, so 1/s^3 starts at -270 as MATLAB shows), then each step adds the
//! increment of arg G wrapped into (-180, 180]; a delay adds `-w tau` (discrete `-w T N`).
//!
//! Exact crossings (bandwidth here, gain and phase crossovers in `margins`) use the
//! polynomials of `G` on the imaginary axis: `P(jw) = Re_P(w) + j Im_P(w)` with real
//! polynomials `Re_P`, `Im_P` ([`split_jw`]); discrete systems go to the w-plane by
//! `z = (1+p)/(1-p)`, `p = j tan(wT/2)` ([`bilinear_pair`]), which maps the unit circle
//! `0 < w < pi/T` onto the imaginary axis `0 < v < inf`. Candidate roots of those
//! polynomials are polished by Brent's method on the directly evaluated response.

use crate::core::brent::brent;
use crate::core::poly::Poly;
use crate::core::roots::positive_real_roots;
use crate::core::system::BOUNDARY_TOL;
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

/// Frequency-response data on a grid; `None` where the value does not exist: every part
/// at a point where |G| is infinite (a pole on the axis, an integrator at w = 0), and the
/// dB value where |G| = 0 (a zero at the point).
#[derive(Clone, Debug, PartialEq)]
pub struct FreqData {
    /// Frequencies in rad/s.
    pub w: Vec<f64>,
    /// |G|.
    pub magnitude: Vec<Option<f64>>,
    /// 20 log10 |G|.
    pub magnitude_db: Vec<Option<f64>>,
    /// Unwrapped phase in degrees.
    pub phase: Vec<Option<f64>>,
    /// Re G.
    pub real: Vec<Option<f64>>,
    /// Im G.
    pub imag: Vec<Option<f64>>,
}

/// `P(jw) = re(w) + j im(w)`: the two real polynomials in `w`.
pub fn split_jw(p: &Poly) -> (Poly, Poly) {
    let c = p.coeffs();
    let n = p.degree();
    let mut re = vec![0.0; n + 1];
    let mut im = vec![0.0; n + 1];
    for (i, &a) in c.iter().enumerate() {
        let k = n - i; // power of s
        // (j w)^k = j^k w^k; j^k cycles 1, j, -1, -j
        match k % 4 {
            0 => re[i] = a,
            1 => im[i] = a,
            2 => re[i] = -a,
            _ => im[i] = -a,
        }
    }
    (Poly::new(re), Poly::new(im))
}

/// The w-plane pair of a discrete rational `num/den`: with `n = max(deg num, deg den)`,
/// `N~(p) = sum_k a_k (1+p)^k (1-p)^(n-k)` and likewise `D~`, so that
/// `num(z)/den(z) = N~(p)/D~(p)` at `z = (1+p)/(1-p)`.
pub fn bilinear_pair(num: &Poly, den: &Poly) -> (Poly, Poly) {
    let n = num.degree().max(den.degree());
    let plus = Poly::new(vec![1.0, 1.0]);
    let minus = Poly::new(vec![-1.0, 1.0]);
    (
        num.compose_rational(&plus, &minus, n),
        den.compose_rational(&plus, &minus, n),
    )
}

/// `P(sigma u)` as a polynomial in u.
pub fn scale_arg(p: &Poly, sigma: f64) -> Poly {
    let n = p.degree();
    let c: Vec<f64> = p
        .coeffs()
        .iter()
        .enumerate()
        .map(|(i, &a)| a * sigma.powi((n - i) as i32))
        .collect();
    Poly::new(c)
}

/// A polynomial in `x = w^2` from one that is even in `w` (odd-power coefficients ignored).
pub fn even_to_x(p: &Poly) -> Poly {
    let c = p.coeffs();
    let n = p.degree();
    let mut out = Vec::new();
    for (i, &a) in c.iter().enumerate() {
        if (n - i).is_multiple_of(2) {
            out.push(a);
        }
    }
    Poly::new(out)
}

/// A power of two near the geometric mean of the non-zero root magnitudes of `a` and `b`
/// (1 when there are none): the frequency scale that keeps the crossing polynomials
/// well conditioned.
pub fn characteristic_scale(roots: &[C64]) -> f64 {
    characteristic_scale_of(roots)
}

/// [`characteristic_scale`] of the roots in iteration order (e.g. the poles, then the
/// zeros, without gathering them). The logarithms are summed left to right from -0.0, as
/// `Iterator::sum` does, so the scale is bit for bit that of the gathered slice.
pub fn characteristic_scale_of<'a>(roots: impl IntoIterator<Item = &'a C64>) -> f64 {
    let (sum, count) = roots
        .into_iter()
        .map(|z| z.norm())
        .filter(|&m| m > 1e-300 && m.is_finite())
        .map(f64::ln)
        .fold((-0.0_f64, 0usize), |(s, n), l| (s + l, n + 1));
    if count == 0 {
        return 1.0;
    }
    let g = (sum / count as f64).exp();
    2f64.powi(g.log2().round() as i32)
}

/// The rational part on the imaginary axis of its own variable: for continuous systems
/// `(num, den)` in s; for discrete ones the w-plane pair, with the discrete delay folded
/// into the denominator when `fold_delay` is set.
pub(crate) fn axis_pair(g: &Tf, fold_delay: bool) -> (Poly, Poly) {
    match g.timebase() {
        Timebase::Continuous => (g.num().clone(), g.den().clone()),
        Timebase::Discrete(_) => {
            let den = if fold_delay {
                g.den().shift(g.delay_samples())
            } else {
                g.den().clone()
            };
            bilinear_pair(g.num(), &den)
        }
    }
}

/// Axis variable (w for continuous, v = tan(wT/2) for discrete) to frequency, and back.
pub(crate) fn axis_to_w(tb: Timebase, u: f64) -> f64 {
    match tb {
        Timebase::Continuous => u,
        Timebase::Discrete(t) => 2.0 * u.atan() / t.get(),
    }
}

/// q: poles minus zeros at the DC point (s = 0 / z = 1).
pub fn integrator_count(g: &Tf) -> Result<i64, CoreError> {
    let tb = g.timebase();
    let p = g
        .pole_slice()?
        .iter()
        .filter(|&&z| tb.at_dc_point(z))
        .count() as i64;
    let z = g
        .zero_slice()?
        .iter()
        .filter(|&&z| tb.at_dc_point(z))
        .count() as i64;
    Ok(p - z)
}

fn wrap180(deg: f64) -> f64 {
    // into (-180, 180]
    let mut x = deg % 360.0;
    if x <= -180.0 {
        x += 360.0;
    } else if x > 180.0 {
        x -= 360.0;
    }
    x
}

/// The frequency response on the given frequencies (used as they are; `w = 0` is the DC
/// point G(0), discrete G(1)). docs/CONVENTIONS.md §4b:
///
/// * a point where |G| is infinite has every part `None`: w = 0 with integrators (q > 0),
///   or a pole on the boundary (by the tolerance of `stable`, [`crate::core::analysis`])
///   within that tolerance of `jw` / `e^{jwT}` and not cancelled by as many zeros there, or
///   a value that is not finite;
/// * `magnitude_db` is `None` where |G| = 0;
/// * phase: at the first point where G is finite, `-90 q` plus the principal value of the
///   phase of G without its q integrators (at w = 0 evaluated exactly: the numerator
///   deflated by its q zeros at the DC point when q < 0); then each point adds the
///   increment of arg G wrapped into (-180, 180] from the last finite point. A delay adds
///   `-w tau` (discrete `-w T N`), and nothing at w = 0.
pub fn freqresp(g: &Tf, w: &[f64]) -> Result<FreqData, CoreError> {
    let q = integrator_count(g)?;
    let tb = g.timebase();
    crate::core::budget::charge(
        (w.len() * 8 * (g.num().coeffs().len() + g.den().coeffs().len())) as u64,
    )?;
    let mut out = FreqData {
        w: w.to_vec(),
        magnitude: Vec::with_capacity(w.len()),
        magnitude_db: Vec::with_capacity(w.len()),
        phase: Vec::with_capacity(w.len()),
        real: Vec::with_capacity(w.len()),
        imag: Vec::with_capacity(w.len()),
    };
    let delay_rad = |wk: f64| match tb {
        Timebase::Continuous => wk * g.delay(),
        Timebase::Discrete(t) => wk * t.get() * g.delay_samples() as f64,
    };
    // the roots on the boundary: the only ones that can make |G| infinite on the axis
    let boundary =
        |r: &[C64]| -> Vec<C64> { r.iter().copied().filter(|&p| tb.on_boundary(p)).collect() };
    let (bpoles, bzeros) = (boundary(g.pole_slice()?), boundary(g.zero_slice()?));
    let near = |r: &[C64], x: C64| {
        r.iter()
            .filter(|&&p| (p - x).norm() <= BOUNDARY_TOL * p.norm().max(1.0))
            .count()
    };
    let mut prev_arg: Option<f64> = None;
    let mut rational_phase = 0.0;
    for &wk in w {
        let x = tb.axis_point(wk);
        let gr = g.eval_rational(x);
        let infinite = if wk == 0.0 {
            q > 0
        } else {
            near(&bpoles, x) > near(&bzeros, x)
        };
        if infinite || !(gr.re.is_finite() && gr.im.is_finite()) {
            for v in [
                &mut out.magnitude,
                &mut out.magnitude_db,
                &mut out.phase,
                &mut out.real,
                &mut out.imag,
            ] {
                v.push(None);
            }
            continue;
        }
        let arg = gr.arg().to_degrees();
        match prev_arg {
            None => {
                // the branch of arg G that starts at -90 q (G without its q integrators has
                // its principal value); for s^-q exactly arg(G s^q) - 90 q
                let reduced = if wk == 0.0 && q < 0 {
                    dc_without_zeros(g, (-q) as usize).arg().to_degrees()
                } else {
                    arg + 90.0 * q as f64
                };
                rational_phase = -90.0 * q as f64 + wrap180(reduced);
                // the increments continue from the phase itself (G(0) = 0 has no arg)
                prev_arg = Some(if wk == 0.0 { rational_phase } else { arg });
            }
            Some(prev) => {
                rational_phase += wrap180(arg - prev);
                prev_arg = Some(arg);
            }
        }
        let full = gr * C64::from_polar(1.0, -delay_rad(wk));
        let mag = gr.norm();
        let db = 20.0 * mag.log10();
        out.magnitude.push(Some(mag));
        out.magnitude_db.push(db.is_finite().then_some(db));
        out.phase
            .push(Some(rational_phase - delay_rad(wk).to_degrees()));
        out.real.push(Some(full.re));
        out.imag.push(Some(full.im));
    }
    Ok(out)
}

/// `lim G(x) / (x - x0)^m` at the DC point x0 (s = 0 / z = 1) for a G with m zeros there:
/// the numerator deflated m times by `x - x0` (synthetic division, remainder dropped) over
/// the denominator at x0.
fn dc_without_zeros(g: &Tf, m: usize) -> C64 {
    let x0 = g.timebase().dc_point();
    let mut num = g.num().clone();
    let f = Poly::new(vec![1.0, -x0]);
    for _ in 0..m.min(num.degree()) {
        num = num.div_rem(&f).0;
    }
    C64::new(num.eval(x0) / g.den().eval(x0), 0.0)
}

/// An automatic log grid: decades chosen from the poles and zeros (one below the slowest,
/// one above the fastest); discrete grids end at the Nyquist frequency pi/T.
pub fn auto_grid(g: &Tf, n: usize) -> Result<Vec<f64>, CoreError> {
    let tb = g.timebase();
    let mut mags: Vec<f64> = Vec::new();
    for &z in g.pole_slice()?.iter().chain(g.zero_slice()?) {
        let m = match tb {
            Timebase::Continuous => z.norm(),
            Timebase::Discrete(t) => {
                if z.norm() == 0.0 {
                    continue;
                }
                (C64::new(z.re, if z.im == 0.0 { 0.0 } else { z.im }).ln() / t.get()).norm()
            }
        };
        if m > 1e-12 && m.is_finite() {
            mags.push(m);
        }
    }
    let (lo, hi) = if mags.is_empty() {
        (0.1, 10.0)
    } else {
        let mn = mags.iter().cloned().fold(f64::INFINITY, f64::min);
        let mx = mags.iter().cloned().fold(0.0, f64::max);
        (
            10f64.powf(mn.log10().floor() - 1.0),
            10f64.powf(mx.log10().ceil() + 1.0),
        )
    };
    let (lo, hi) = match tb {
        Timebase::Continuous => (lo, hi),
        Timebase::Discrete(t) => {
            let nyq = std::f64::consts::PI / t.get();
            (lo.min(nyq / 1000.0), nyq)
        }
    };
    Ok(log_grid(lo, hi, n))
}

/// `n` log-spaced points from `lo` to `hi` inclusive.
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n == 0 {
        return Vec::new();
    }
    if n == 1 {
        return vec![lo];
    }
    let (a, b) = (lo.log10(), hi.log10());
    let mut v: Vec<f64> = (0..n)
        .map(|i| 10f64.powf(a + (b - a) * i as f64 / (n - 1) as f64))
        .collect();
    v[0] = lo;
    v[n - 1] = hi;
    v
}

/// Frequencies in `(0, w_limit)` where `|G_rational|` equals `level`, exact: positive roots
/// of `|N(ju)|^2 - level^2 |D(ju)|^2` in the axis variable, polished by Brent on `log|G|`.
pub(crate) fn magnitude_crossings(
    g: &Tf,
    level: f64,
    fold_delay: bool,
) -> Result<Vec<f64>, CoreError> {
    let tb = g.timebase();
    let (n, d) = axis_pair(g, fold_delay);
    let sigma = match tb {
        Timebase::Continuous => {
            characteristic_scale_of(g.pole_slice()?.iter().chain(g.zero_slice()?))
        }
        Timebase::Discrete(_) => {
            let mut r = crate::core::roots::roots(&d)?;
            r.extend(crate::core::roots::roots(&n)?);
            characteristic_scale(&r)
        }
    };
    let (nr, ni) = split_jw(&scale_arg(&n, sigma));
    let (dr, di) = split_jw(&scale_arg(&d, sigma));
    let poly = nr
        .mul(&nr)
        .add(&ni.mul(&ni))
        .sub(&dr.mul(&dr).add(&di.mul(&di)).scale(level * level));
    if poly.is_zero() {
        return Ok(Vec::new());
    }
    let x = even_to_x(&poly);
    let cands = positive_real_roots(&x)?;
    let logmag = |w: f64| -> f64 {
        let x = tb.axis_point(w);
        g.eval_rational(x).norm().ln() - level.ln()
    };
    let mut out = Vec::new();
    for xr in cands {
        let u = xr.sqrt() * sigma;
        let w = axis_to_w(tb, u);
        if w.is_nan() || w <= 0.0 || !w.is_finite() {
            continue;
        }
        if let Timebase::Discrete(t) = tb
            && w >= std::f64::consts::PI / t.get()
        {
            continue;
        }
        out.push(polish(logmag, w));
    }
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| {
        (*a - *b).abs() <= crate::core::margins::SAME_CROSSING_REL * a.abs().max(b.abs())
    });
    Ok(out)
}

/// Refines a root estimate `w0` of `f` with Brent in a bracket that grows from 1e-8
/// relative; returns `w0` unchanged when no sign change is found (a tangency).
pub(crate) fn polish(mut f: impl FnMut(f64) -> f64, w0: f64) -> f64 {
    let f0 = f(w0);
    if f0 == 0.0 {
        return w0;
    }
    let mut r = 1e-8;
    for _ in 0..12 {
        let a = w0 * (1.0 - r);
        let b = w0 * (1.0 + r);
        let fa = f(a);
        let fb = f(b);
        if fa.signum() != f0.signum() {
            return brent(&mut f, a, w0, 0.0).unwrap_or(w0);
        }
        if fb.signum() != f0.signum() {
            return brent(&mut f, w0, b, 0.0).unwrap_or(w0);
        }
        r *= 8.0;
        if r > 0.1 {
            break;
        }
    }
    w0
}

/// The bandwidth: the first frequency where `|G|` falls to `10^(-3/20) |G(0)|`, exact;
/// `None` when the DC gain is 0 or infinite or `|G|` never falls that far (discrete: within
/// (0, pi/T)). A delay does not change it.
pub fn bandwidth(g: &Tf) -> Result<Option<f64>, CoreError> {
    let Some(dc) = g.dc_gain() else {
        return Ok(None);
    };
    // an integrator by the boundary tolerance: the DC gain is infinite
    if integrator_count(g)? > 0 {
        return Ok(None);
    }
    if dc == 0.0 {
        return Ok(None);
    }
    let level = 10f64.powf(-3.0 / 20.0) * dc.abs();
    let crossings = magnitude_crossings(g, level, false)?;
    let tb = g.timebase();
    let mag = |w: f64| {
        let x = tb.axis_point(w);
        g.eval_rational(x).norm()
    };
    // the first genuine downward crossing (skip tangencies)
    for w in crossings {
        let below = mag(w * (1.0 + 1e-6)) < level;
        let above = mag(w * (1.0 - 1e-6)) > level;
        if below && above {
            return Ok(Some(w));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::system::SampleTime;

    fn ctf(num: &[f64], den: &[f64]) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Continuous,
            0.0,
        )
        .unwrap()
    }

    /// The scale of the poles then the zeros, taken without gathering them, is bit for bit
    /// the scale of the gathered roots (the sum runs in the same order), and a power of two
    /// within a factor sqrt(2) of the geometric mean of the magnitudes that count.
    #[test]
    fn scale_of_chained_roots_is_that_of_the_gathered_ones() {
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..2000 {
            let mut draw = |n: usize| -> Vec<C64> {
                (0..n)
                    .map(|_| {
                        let m = 10f64.powf(next() * 24.0 - 12.0);
                        let a = next() * std::f64::consts::TAU;
                        match (next() * 20.0) as u32 {
                            0 => C64::new(0.0, 0.0),
                            1 => C64::new(f64::INFINITY, 0.0),
                            2 => C64::new(f64::NAN, 1.0),
                            _ => C64::from_polar(m, a),
                        }
                    })
                    .collect()
            };
            let poles = draw(case % 7);
            let zeros = draw(case % 5);
            let gathered: Vec<C64> = poles.iter().chain(&zeros).copied().collect();
            let chained = characteristic_scale_of(poles.iter().chain(&zeros));
            let reference = {
                let logs: Vec<f64> = gathered
                    .iter()
                    .map(|z| z.norm())
                    .filter(|&m| m > 1e-300 && m.is_finite())
                    .map(f64::ln)
                    .collect();
                if logs.is_empty() {
                    1.0
                } else {
                    let g = (logs.iter().sum::<f64>() / logs.len() as f64).exp();
                    2f64.powi(g.log2().round() as i32)
                }
            };
            assert_eq!(chained.to_bits(), reference.to_bits(), "case {case}");
            let mags: Vec<f64> = gathered
                .iter()
                .map(|z| z.norm())
                .filter(|&m| m > 1e-300 && m.is_finite())
                .collect();
            if !mags.is_empty() {
                let geo = (mags.iter().map(|m| m.ln()).sum::<f64>() / mags.len() as f64).exp();
                let r = chained / geo;
                assert_eq!(chained.log2().fract(), 0.0, "case {case}: a power of two");
                assert!(
                    (r - 1.0).abs() <= std::f64::consts::SQRT_2 - 1.0 + 1e-12
                        || (1.0 / r - 1.0).abs() <= std::f64::consts::SQRT_2 - 1.0 + 1e-12,
                    "case {case}: {chained} vs the geometric mean {geo}"
                );
            }
            assert_eq!(
                characteristic_scale(&gathered).to_bits(),
                reference.to_bits()
            );
        }
        let s = characteristic_scale(&[C64::new(-3.0, 4.0), C64::new(0.0, 0.0)]);
        assert_eq!(s, 4.0, "|-3+4j| = 5: the power of two nearest is 4");
    }

    #[test]
    fn first_order_bandwidth_is_the_pole() {
        // 1/(s+2): |G| = 1/sqrt(w^2+4) = 10^(-3/20)/2 at w = 2 sqrt(10^(3/10) - 1)
        let g = ctf(&[1.0], &[1.0, 2.0]);
        let bw = bandwidth(&g).unwrap().unwrap();
        let want = 2.0 * (10f64.powf(0.3) - 1.0).sqrt();
        assert!((bw - want).abs() < 1e-14 * want, "{bw} vs {want}");
    }

    #[test]
    fn triple_integrator_phase_starts_at_minus_270() {
        let g = ctf(&[1.0], &[1.0, 0.0, 0.0, 0.0]);
        let f = freqresp(&g, &[0.1, 1.0, 10.0]).unwrap();
        for p in f.phase {
            let p = p.unwrap();
            assert!((p + 270.0).abs() < 1e-12, "{p}");
        }
    }

    #[test]
    fn delay_adds_linear_phase() {
        let g = ctf(&[1.0], &[1.0, 1.0]).with_delay(0.5).unwrap();
        let f = freqresp(&g, &[1.0, 20.0]).unwrap();
        let want = -(20f64.atan()).to_degrees() - (10.0f64).to_degrees();
        assert!((f.phase[1].unwrap() - want).abs() < 1e-9);
    }

    #[test]
    fn dc_point_and_poles_on_the_axis() {
        // 2/(s+1) at 0: G(0) = 2, phase 0; -3/(s+2): phase 180 (principal branch)
        let f = freqresp(&ctf(&[2.0], &[1.0, 1.0]), &[0.0, 1.0]).unwrap();
        assert_eq!(f.magnitude[0], Some(2.0));
        assert_eq!(
            (f.phase[0], f.real[0], f.imag[0]),
            (Some(0.0), Some(2.0), Some(0.0))
        );
        let f = freqresp(&ctf(&[-3.0], &[1.0, 2.0]), &[0.0, 2.0]).unwrap();
        assert_eq!(f.phase[0], Some(180.0));
        assert!((f.phase[1].unwrap() - 135.0).abs() < 1e-12);
        // integrators: nothing at 0; the branch starts at the first finite point
        let f = freqresp(&ctf(&[1.0], &[1.0, 1.0, 0.0, 0.0]), &[0.0, 0.1]).unwrap();
        assert!(
            [&f.magnitude, &f.magnitude_db, &f.phase, &f.real, &f.imag]
                .iter()
                .all(|v| v[0].is_none())
        );
        let want = -180.0 - 0.1f64.atan().to_degrees();
        assert!((f.phase[1].unwrap() - want).abs() < 1e-12);
        // a double zero at 0: |G| = 0, dB undefined, phase +180 (the limit from the right)
        let f = freqresp(&ctf(&[1.0, 0.0, 0.0], &[1.0, 2.0, 1.0]), &[0.0, 1.0]).unwrap();
        assert_eq!(
            (f.magnitude[0], f.magnitude_db[0], f.phase[0]),
            (Some(0.0), None, Some(180.0))
        );
        // G(j) = j^2/(1+j)^2 = -1/(2j): phase 90 after 180 (continuous, decreasing)
        assert!((f.phase[1].unwrap() - 90.0).abs() < 1e-12, "{:?}", f.phase);
        // a pole pair a residual off the axis at w = 3 (1e-12 s): infinite there by the
        // boundary tolerance, as analyze calls it marginal
        let f = freqresp(&ctf(&[1.0], &[1.0, 1e-12, 9.0]), &[2.0, 3.0, 4.0]).unwrap();
        assert_eq!(f.magnitude[1], None);
        assert!((f.magnitude[0].unwrap() - 0.2).abs() < 1e-12);
        assert!(
            (f.phase[2].unwrap() - 180.0).abs() < 1e-9
                || (f.phase[2].unwrap() + 180.0).abs() < 1e-9
        );
        // discrete: G(1), and a pole at z = 1 from coefficients that do not sum to 0
        let tb = Timebase::Discrete(SampleTime::new(0.1).unwrap());
        let h = Tf::new(
            Poly::new(vec![0.7]),
            Poly::new(vec![1.0, -1.3, 0.3]),
            tb,
            0.0,
        )
        .unwrap();
        assert!(h.den().eval(1.0) != 0.0);
        let f = freqresp(&h, &[0.0, 1.0]).unwrap();
        assert_eq!(f.magnitude[0], None);
        assert!(f.magnitude[1].unwrap().is_finite());
        let h = Tf::new(Poly::new(vec![0.25]), Poly::new(vec![1.0, -0.75]), tb, 3.0).unwrap();
        let f = freqresp(&h, &[0.0]).unwrap();
        assert_eq!(
            (f.magnitude[0], f.phase[0], f.imag[0]),
            (Some(1.0), Some(0.0), Some(0.0))
        );
    }

    #[test]
    fn discrete_bandwidth_within_nyquist() {
        // first-order lag sampled: 0.5/(z-0.5) has DC gain 1
        let tb = Timebase::Discrete(SampleTime::new(0.1).unwrap());
        let g = Tf::new(Poly::new(vec![0.5]), Poly::new(vec![1.0, -0.5]), tb, 0.0).unwrap();
        let bw = bandwidth(&g).unwrap().unwrap();
        let m = g.freq_response(bw).norm();
        assert!((m - 10f64.powf(-0.15)).abs() < 1e-13);
        assert!(bw < std::f64::consts::PI / 0.1);
    }
}
