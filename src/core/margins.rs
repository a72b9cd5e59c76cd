//! Stability margins of an open loop L under unity negative feedback (docs/CONVENTIONS.md §4),
//! MATLAB's `allmargin` with every crossing computed exactly.
//!
//! * Gain crossovers `|L| = 1`, w > 0 (discrete 0 < w < pi/T): positive roots of
//!   `|N(ju)|^2 - |D(ju)|^2` (u = w, or v = tan(wT/2) in the w-plane), each polished by
//!   Brent on `log|L|`. A delay does not change `|L|`.
//! * Phase crossovers (L real and negative): rational loops (continuous without delay,
//!   discrete with `z^-N` folded) from the roots of `Im(N(ju) D(-ju))`; w = 0 counts when
//!   `L(0)` (discrete `L(1)`) is finite and negative, and (discrete) w = pi/T when `L(-1)` is.
//!   Continuous loops with a delay: sign changes of `Im L / |L|` bracketed on a grid
//!   refined until the phase moves less than 20° per step (so near poles, zeros and the
//!   delay's rotation), then Brent to full precision; searched up to the frequency where
//!   `|L| < 1e-3` beyond all poles, zeros and 1/tau (GM > 60 dB).
//! * Per phase crossover `GM = 1/|L|`, `GM_dB = 20 log10 GM`; headline: smallest |log GM|,
//!   tie -> lower w. Per gain crossover `PM = (arg L mod 360) - 180` in [-180, 180); headline:
//!   smallest |PM|, tie -> lower w. Delay margin per gain crossover `PM' pi/180 / w` with
//!   `PM' = PM` (PM >= 0) or `PM + 360`; `delay_margin` = the minimum (discrete: also in
//!   samples, DM/T).
//! * `stable`: the closed loop L/(1+L): rational loops from the roots of `den + num`
//!   (discrete `den z^N + num`); continuous loops with a delay by the Nyquist criterion
//!   `Z = P - (winding of 1 + L(jw))`, the contour indented to the right around poles on the
//!   imaginary axis. Never from the signs of the margins.

use crate::core::brent::brent;
use crate::core::budget;
use crate::core::freqresp::{
    axis_pair, axis_to_w, characteristic_scale, characteristic_scale_of, even_to_x,
    magnitude_crossings, polish, scale_arg, split_jw,
};
use crate::core::roots::{positive_real_roots, roots};
use crate::core::system::BOUNDARY_TOL;
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

/// A gain margin at a phase crossover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GainMargin {
    /// 1/|L| (may be < 1).
    pub value: f64,
    /// 20 log10 of it.
    pub db: f64,
    /// Phase-crossover frequency (rad/s).
    pub frequency: f64,
}

/// A phase margin at a gain crossover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseMargin {
    /// Degrees in [-180, 180).
    pub value: f64,
    /// Gain-crossover frequency (rad/s).
    pub frequency: f64,
}

/// A delay margin at a gain crossover.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayMargin {
    /// Seconds.
    pub value: f64,
    /// Gain-crossover frequency (rad/s).
    pub frequency: f64,
}

/// All margins of a loop; `None` = infinite (no such crossing).
#[derive(Clone, Debug, PartialEq)]
pub struct Margins {
    /// Headline gain margin (ratio).
    pub gain_margin: Option<f64>,
    /// Headline gain margin in dB.
    pub gain_margin_db: Option<f64>,
    /// Its phase-crossover frequency.
    pub phase_crossover_frequency: Option<f64>,
    /// Headline phase margin (degrees).
    pub phase_margin: Option<f64>,
    /// Its gain-crossover frequency.
    pub gain_crossover_frequency: Option<f64>,
    /// Smallest delay margin (seconds).
    pub delay_margin: Option<f64>,
    /// The frequency of that delay margin.
    pub delay_margin_frequency: Option<f64>,
    /// Delay margin in samples (discrete loops).
    pub delay_margin_samples: Option<f64>,
    /// Closed loop L/(1+L) stable.
    pub stable: bool,
    /// Every phase crossover.
    pub gain_margins: Vec<GainMargin>,
    /// Every gain crossover.
    pub phase_margins: Vec<PhaseMargin>,
    /// Every gain crossover's delay margin.
    pub delay_margins: Vec<DelayMargin>,
}

/// Turns of the delay's rotation `e^{-jw tau}` searched for phase crossovers (and tracked
/// by the Nyquist count): the search stops at `min(w_hi, MAX_DELAY_TURNS 2 pi/tau)`.
pub const MAX_DELAY_TURNS: f64 = 2000.0;

/// Turns the Nyquist count of a delayed loop may track before giving up (422).
pub const MAX_NYQUIST_TURNS: f64 = 20_000.0;

/// Largest folded degree (order + discrete delay) handled exactly for discrete loops.
pub const MAX_FOLDED_DEGREE: usize = 400;

/// Computes the margins of the open loop `l` (see the module documentation): the loop is
/// checked, its crossings found, each crossing turned into a margin, and the headline
/// margins chosen.
pub fn margins(l: &Tf) -> Result<Margins, CoreError> {
    check_loop(l)?;
    let tb = l.timebase();
    let cont_delay = !tb.is_discrete() && l.delay() > 0.0;
    let wgc = magnitude_crossings(l, 1.0, false)?;
    let gms = gain_margins(l, &wgc, cont_delay)?;
    let (pms, dms) = phase_and_delay_margins(l, &wgc);
    let head_gm = gms
        .iter()
        .min_by(|a, b| {
            a.value
                .ln()
                .abs()
                .total_cmp(&b.value.ln().abs())
                .then(a.frequency.total_cmp(&b.frequency))
        })
        .copied();
    let head_pm = pms
        .iter()
        .min_by(|a, b| {
            a.value
                .abs()
                .total_cmp(&b.value.abs())
                .then(a.frequency.total_cmp(&b.frequency))
        })
        .copied();
    let head_dm = dms
        .iter()
        .min_by(|a, b| {
            a.value
                .total_cmp(&b.value)
                .then(a.frequency.total_cmp(&b.frequency))
        })
        .copied();
    let stable = if cont_delay {
        nyquist_stable(l)?
    } else {
        rational_closed_loop_stable(l)?
    };
    Ok(Margins {
        gain_margin: head_gm.map(|g| g.value),
        gain_margin_db: head_gm.map(|g| g.db),
        phase_crossover_frequency: head_gm.map(|g| g.frequency),
        phase_margin: head_pm.map(|p| p.value),
        gain_crossover_frequency: head_pm.map(|p| p.frequency),
        delay_margin: head_dm.map(|d| d.value),
        delay_margin_frequency: head_dm.map(|d| d.frequency),
        delay_margin_samples: match tb {
            Timebase::Discrete(t) => head_dm.map(|d| d.value / t.get()),
            Timebase::Continuous => None,
        },
        stable,
        gain_margins: gms,
        phase_margins: pms,
        delay_margins: dms,
    })
}

/// The loops whose margins are defined and computed: proper, not zero, strictly proper
/// when continuous with a delay, and not too long a discrete delay.
fn check_loop(l: &Tf) -> Result<(), CoreError> {
    if !l.is_proper() {
        return Err(CoreError::invalid(format!(
            "the loop is improper (numerator degree {} > denominator degree {}); margins need a proper open loop",
            l.num().degree(),
            l.den().degree()
        )));
    }
    if l.num().is_zero() {
        return Err(CoreError::invalid(
            "the open loop is zero; margins are undefined",
        ));
    }
    let tb = l.timebase();
    if !tb.is_discrete() && l.delay() > 0.0 && !l.is_strictly_proper() {
        return Err(CoreError::invalid(
            "a continuous loop with a delay must be strictly proper (its Nyquist curve must end at 0)",
        ));
    }
    if tb.is_discrete() && l.order() + l.delay_samples() > MAX_FOLDED_DEGREE {
        return Err(CoreError::not_computable(format!(
            "order plus delay ({} samples) exceed {MAX_FOLDED_DEGREE}; margins of such a long discrete delay are not computed",
            l.delay_samples()
        )));
    }
    Ok(())
}

/// A value `v` of L counts as on the negative real axis (a phase crossover) when
/// `|Im v| <= REAL_AXIS_REL |v|`: Brent's method converges to ~1e-12 relative, so a root of
/// Im L polished to that accuracy passes, while a failed polish (a spurious bracket) does not.
pub(crate) const REAL_AXIS_REL: f64 = 1e-6;

/// Crossings closer than this (relative) are one crossing found twice (from two brackets
/// or two candidate roots polished to the same point).
pub(crate) const SAME_CROSSING_REL: f64 = 1e-10;

/// Relative distance below which a phase crossover found by the search is the Nyquist
/// frequency π/T itself (kept once, from its exact value).
const SAME_FREQUENCY_REL: f64 = 1e-9;

/// The gain margins 1/|L| at every phase crossover (L real and negative), by frequency:
/// w = 0 when L(0) < 0, discrete w = π/T when L(−1) < 0 (exact, from the coefficients), and
/// the crossings of the rational or delayed phase.
fn gain_margins(l: &Tf, wgc: &[f64], cont_delay: bool) -> Result<Vec<GainMargin>, CoreError> {
    let mut wpc = if cont_delay {
        delayed_phase_crossings(l, wgc)?
    } else {
        rational_phase_crossings(l)?
    };
    let mut gms: Vec<GainMargin> = Vec::new();
    if let Some(l0) = l.dc_gain()
        && l0 < 0.0
    {
        gms.push(gm_at(0.0, l0.abs()));
    }
    if let Timebase::Discrete(t) = l.timebase() {
        let m1 = C64::new(-1.0, 0.0);
        let d = l.den().eval_c(m1);
        if d.norm() != 0.0 {
            // z^-N at z = -1 is (-1)^N
            let sign = if l.delay_samples().is_multiple_of(2) {
                1.0
            } else {
                -1.0
            };
            let v = l.num().eval(-1.0) / l.den().eval(-1.0) * sign;
            if v < 0.0 && v.is_finite() {
                let nyq = std::f64::consts::PI / t.get();
                wpc.retain(|&w| (w - nyq).abs() > SAME_FREQUENCY_REL * nyq);
                gms.push(gm_at(nyq, v.abs()));
            }
        }
    }
    for &w in &wpc {
        gms.push(gm_at(w, l.freq_response(w).norm()));
    }
    gms.sort_by(|a, b| a.frequency.total_cmp(&b.frequency));
    Ok(gms)
}

/// The phase margin (180° + arg L, wrapped to (−180°, 180°]) and the delay margin
/// (the positive phase margin in radians over w) at every gain crossover.
fn phase_and_delay_margins(l: &Tf, wgc: &[f64]) -> (Vec<PhaseMargin>, Vec<DelayMargin>) {
    wgc.iter()
        .map(|&w| {
            let deg = l.freq_response(w).arg().to_degrees().rem_euclid(360.0);
            let mut pm = deg - 180.0;
            if pm >= 180.0 {
                pm -= 360.0;
            }
            let pmp = if pm >= 0.0 { pm } else { pm + 360.0 };
            (
                PhaseMargin {
                    value: pm,
                    frequency: w,
                },
                DelayMargin {
                    value: pmp.to_radians() / w,
                    frequency: w,
                },
            )
        })
        .unzip()
}

fn gm_at(w: f64, mag: f64) -> GainMargin {
    let value = 1.0 / mag;
    GainMargin {
        value,
        db: 20.0 * value.log10(),
        frequency: w,
    }
}

/// Phase crossovers of a rational loop (discrete delay folded), w > 0 (and < pi/T).
fn rational_phase_crossings(l: &Tf) -> Result<Vec<f64>, CoreError> {
    let tb = l.timebase();
    let (n, d) = axis_pair(l, true);
    // the scale comes from the roots of n and d, in that order; for a continuous loop those
    // are its own zeros and poles, which `magnitude_crossings` has already computed (when
    // they were given exactly instead, they may differ from the roots in the last bits:
    // computed afresh, as before)
    let sigma = match tb {
        Timebase::Continuous if l.roots_given() == (false, false) => {
            characteristic_scale_of(l.zero_slice()?.iter().chain(l.pole_slice()?))
        }
        _ => {
            let mut r = roots(&n)?;
            r.extend(roots(&d)?);
            characteristic_scale(&r)
        }
    };
    let (nr, ni) = split_jw(&scale_arg(&n, sigma));
    let (dr, di) = split_jw(&scale_arg(&d, sigma));
    // Im(N(ju) D(-ju)) = Ni Dr - Nr Di: odd in u
    let im = ni.mul(&dr).sub(&nr.mul(&di));
    if im.is_zero() {
        return Ok(Vec::new());
    }
    let mut im = im;
    let tz = im.trailing_zeros();
    im.drop_trailing(tz);
    // after removing u^k the polynomial is even in u when k is odd
    let x = if tz % 2 == 1 {
        even_to_x(&im)
    } else {
        even_to_x(&im.shift(1))
    };
    let cands = positive_real_roots(&x)?;
    let mut out = Vec::new();
    for xr in cands {
        let w = axis_to_w(tb, xr.sqrt() * sigma);
        if !(w > 0.0 && w.is_finite()) {
            continue;
        }
        if let Timebase::Discrete(t) = tb
            && w >= std::f64::consts::PI / t.get() * (1.0 - 1e-12)
        {
            continue;
        }
        let w = polish(
            |w| {
                let v = l.freq_response(w);
                v.im / v.norm()
            },
            w,
        );
        let v = l.freq_response(w);
        if v.re < 0.0 && v.norm().is_finite() && v.im.abs() <= REAL_AXIS_REL * v.norm() {
            out.push(w);
        }
    }
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| (*a - *b).abs() <= SAME_CROSSING_REL * a.abs().max(b.abs()));
    Ok(out)
}

/// Upper end of the search for a continuous loop with delay: beyond every pole, zero,
/// gain crossover and 1/tau, and where |L| < 1e-3.
fn search_limit(l: &Tf, wgc: &[f64]) -> Result<f64, CoreError> {
    let mut m: f64 = 1.0 / l.delay();
    for &z in l.pole_slice()?.iter().chain(l.zero_slice()?) {
        m = m.max(z.norm());
    }
    for &w in wgc {
        m = m.max(w);
    }
    let mut hi = 10.0 * m;
    for _ in 0..60 {
        if l.freq_response(hi).norm() < 1e-3 {
            break;
        }
        hi *= 2.0;
    }
    // at most MAX_DELAY_TURNS turns of the delay's rotation e^{-jw tau}: beyond, the
    // crossings repeat every 2 pi/tau with |L| ever smaller (GM ever larger)
    let hi = hi.min(MAX_DELAY_TURNS * std::f64::consts::TAU / l.delay());
    if !hi.is_finite() {
        return Err(CoreError::not_computable(
            "the phase-crossover search range overflows for this delay",
        ));
    }
    Ok(hi)
}

/// Work units of one step of [`adaptive_walk`]: one evaluation of L(jw), charged as
/// [`crate::core::freqresp::freqresp`] charges a point (8 per coefficient).
fn walk_step_cost(l: &Tf) -> u64 {
    8 * (l.num().coeffs().len() + l.den().coeffs().len()) as u64
}

/// A value whose argument means something: finite, and normal in magnitude (a subnormal
/// has a few bits of precision left, its argument is noise).
fn informative(v: C64) -> bool {
    v.re.is_finite() && v.im.is_finite() && v.norm() >= f64::MIN_POSITIVE
}

/// Samples `f` (complex) on `[lo, hi]` with steps refined until the argument moves less
/// than `max_deg` per step; calls `visit(w0, v0, w1, v1)` for every accepted step.
fn adaptive_walk(
    f: &impl Fn(f64) -> C64,
    grid: &[f64],
    max_deg: f64,
    cost: u64,
    mut visit: impl FnMut(f64, C64, f64, C64),
) -> Result<(), CoreError> {
    let lim = max_deg.to_radians();
    let mut stack: Vec<(f64, C64, f64, C64, u32)> = Vec::new();
    for win in grid.windows(2) {
        let (a, b) = (win[0], win[1]);
        stack.push((a, f(a), b, f(b), 0));
        while let Some((a, fa, b, fb, depth)) = stack.pop() {
            budget::charge(cost)?;
            if !informative(fa) && !informative(fb) {
                // halving cannot resolve an interval whose ends carry no phase: where the
                // response under- or overflows everywhere, refining would take 2^24 steps
                // per interval (seconds) before the budget stops it
                return Err(CoreError::not_computable(format!(
                    "the frequency response is zero or not finite between {a:.6e} and {b:.6e} rad/s (it under- or overflows in double precision); scale the coefficients"
                )));
            }
            // fb / fa divides by |fa|^2, which underflows for |fa| ~ 1e-160 and below: then
            // the angle between them is taken from their own arguments
            let step = match (fb / fa).arg() {
                q if q.is_finite() => q.abs(),
                _ => ((fb.arg() - fa.arg() + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI)
                    .abs(),
            };
            let ratio = (fb.norm() / fa.norm()).ln().abs();
            if depth < 24 && (step > lim || ratio > 1.0 || !step.is_finite()) {
                let m = 0.5 * (a + b);
                let fm = f(m);
                // process the left half first
                stack.push((m, fm, b, fb, depth + 1));
                stack.push((a, fa, m, fm, depth + 1));
            } else {
                visit(a, fa, b, fb);
            }
        }
    }
    Ok(())
}

/// The initial grid for a delayed loop: log-spaced below 1/tau, linear at pi/(8 tau)
/// steps above, plus a point at every pole/zero frequency.
fn delay_grid(l: &Tf, hi: f64) -> Result<Vec<f64>, CoreError> {
    let tau = l.delay();
    let step = std::f64::consts::PI / (8.0 * tau);
    let mut lo = step / 100.0;
    for &z in l.pole_slice()?.iter().chain(l.zero_slice()?) {
        if z.norm() > 0.0 {
            lo = lo.min(z.norm() / 100.0);
        }
    }
    let mut g = crate::core::freqresp::log_grid(lo, step.min(hi), 200);
    let mut w = step;
    while w < hi {
        w += step;
        g.push(w.min(hi));
    }
    for &z in l.pole_slice()?.iter().chain(l.zero_slice()?) {
        if z.im.abs() > 0.0 && z.im.abs() < hi {
            g.push(z.im.abs());
        }
    }
    g.sort_by(|a, b| a.total_cmp(b));
    g.dedup();
    Ok(g)
}

/// Phase crossovers of a continuous loop with delay (module documentation).
fn delayed_phase_crossings(l: &Tf, wgc: &[f64]) -> Result<Vec<f64>, CoreError> {
    let hi = search_limit(l, wgc)?;
    let grid = delay_grid(l, hi)?;
    let f = |w: f64| l.freq_response(w);
    let mut brackets = Vec::new();
    let cost = walk_step_cost(l);
    adaptive_walk(&f, &grid, 20.0, cost, |a, fa: C64, b, fb: C64| {
        if fa.im == 0.0 && fa.re < 0.0 {
            brackets.push((a, a));
        } else if fa.im.signum() != fb.im.signum() && fb.im != 0.0 && (fa.re < 0.0 || fb.re < 0.0) {
            brackets.push((a, b));
        }
    })?;
    let mut out = Vec::new();
    for (a, b) in brackets {
        let w = if a == b {
            a
        } else {
            match brent(
                |w| {
                    let v = l.freq_response(w);
                    v.im / v.norm()
                },
                a,
                b,
                0.0,
            ) {
                Some(w) => w,
                None => continue,
            }
        };
        let v = l.freq_response(w);
        if w > 0.0 && v.re < 0.0 && v.im.abs() <= REAL_AXIS_REL * v.norm() && v.norm().is_finite() {
            out.push(w);
        }
    }
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| (*a - *b).abs() <= SAME_CROSSING_REL * a.abs().max(b.abs()));
    Ok(out)
}

/// Closed-loop stability of a rational loop: roots of `den + num` (discrete `den z^N + num`).
fn rational_closed_loop_stable(l: &Tf) -> Result<bool, CoreError> {
    let den = l.den().shift(l.delay_samples());
    let char_poly = den.add(l.num());
    if char_poly.is_zero() {
        return Ok(false);
    }
    let tb = l.timebase();
    Ok(roots(&char_poly)?.into_iter().all(|p| tb.is_stable(p)))
}

/// Follows `1 + L` along a path `t -> s(t)` on `[t0, t1]` from `n0` initial steps.
type Tracker<'a> = dyn FnMut(&dyn Fn(f64) -> C64, f64, f64, usize) + 'a;

/// Nyquist criterion for a continuous strictly proper loop with delay.
pub(crate) fn nyquist_stable(l: &Tf) -> Result<bool, CoreError> {
    let poles = l.pole_slice()?;
    let on_axis: Vec<C64> = poles
        .iter()
        .copied()
        .filter(|p| p.re.abs() <= BOUNDARY_TOL * p.norm().max(1.0))
        .collect();
    let p_rhp = poles
        .iter()
        .filter(|p| p.re > BOUNDARY_TOL * p.norm().max(1.0))
        .count() as i64;
    let lf = |s: C64| l.eval_rational(s) * (-s * l.delay()).exp();
    let f = |s: C64| C64::new(1.0, 0.0) + lf(s);
    // upper end: |L| < 0.5 beyond every pole and zero
    let mut top: f64 = 1.0 / l.delay();
    for z in poles.iter().chain(l.zero_slice()?) {
        top = top.max(z.norm());
    }
    let mut hi = 10.0 * top;
    for _ in 0..60 {
        if l.eval_rational(C64::new(0.0, hi)).norm() < 0.25 {
            break;
        }
        hi *= 2.0;
    }
    if hi * l.delay() / std::f64::consts::TAU > MAX_NYQUIST_TURNS {
        // small gain: |L| < 1 on the whole axis and no open-loop pole on or right of it
        let below_one = magnitude_crossings(l, 1.0, false)?.is_empty()
            && l.eval_rational(C64::new(0.0, top)).norm() < 1.0;
        if below_one && p_rhp == 0 && on_axis.is_empty() {
            return Ok(true);
        }
        return Err(CoreError::not_computable(format!(
            "the delay {} s turns the Nyquist curve more than {MAX_NYQUIST_TURNS} times before |L| falls below 1/4; stability of such a loop is not computed",
            l.delay()
        )));
    }
    // axis poles with w >= 0 (the half contour), sorted
    let mut axis_w: Vec<f64> = on_axis
        .iter()
        .filter(|p| p.im >= 0.0)
        .map(|p| p.im)
        .collect();
    axis_w.sort_by(|a, b| a.total_cmp(b));
    axis_w.dedup_by(|a, b| (*a - *b).abs() <= BOUNDARY_TOL * a.abs().max(1.0));
    let eps_of = |w0: f64| 1e-7 * w0.abs().max(1.0).min(hi);
    let mut total = 0.0;
    let mut min_f = f64::INFINITY;
    let mut failed = None;
    let cost = walk_step_cost(l);
    let mut track = |path: &dyn Fn(f64) -> C64, t0: f64, t1: f64, n0: usize| {
        let g = |t: f64| f(path(t));
        let grid: Vec<f64> = (0..=n0)
            .map(|i| t0 + (t1 - t0) * i as f64 / n0 as f64)
            .collect();
        let r = adaptive_walk(&g, &grid, 20.0, cost, |_, fa: C64, _, fb: C64| {
            total += (fb / fa).arg();
            min_f = min_f.min(fa.norm()).min(fb.norm());
        });
        if let Err(e) = r {
            failed = Some(e);
        }
    };
    // segments along the axis between indentations
    let mut start = 0.0;
    if axis_w
        .first()
        .is_some_and(|&w| w == 0.0 || w.abs() <= BOUNDARY_TOL)
    {
        // quarter circle s = eps e^{j phi}, phi from 0 to pi/2
        let e = eps_of(0.0);
        track(
            &|phi| C64::from_polar(e, phi),
            0.0,
            std::f64::consts::FRAC_PI_2,
            64,
        );
        start = e;
        axis_w.remove(0);
    }
    let tau = l.delay();
    let step = std::f64::consts::PI / (8.0 * tau);
    let seg = |a: f64, b: f64, track: &mut Tracker| {
        if b > a {
            let n = (((b - a) / step).ceil() as usize).clamp(16, 400_000);
            track(&|w| C64::new(0.0, w), a, b, n);
        }
    };
    for w0 in axis_w {
        let e = eps_of(w0);
        seg(start, w0 - e, &mut track);
        // half circle s = j w0 + e e^{j phi}, phi from -pi/2 to pi/2 (to the right)
        track(
            &|phi| C64::new(0.0, w0) + C64::from_polar(e, phi),
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
            64,
        );
        start = w0 + e;
    }
    seg(start, hi, &mut track);
    if let Some(e) = failed {
        return Err(e);
    }
    if min_f < 1e-9 {
        return Ok(false); // a closed-loop pole on the contour: not strictly stable
    }
    // the rest of the axis (|L| < 1/4 there) and the big arc add no winding; double for
    // the mirrored half
    let winding = (2.0 * total / (2.0 * std::f64::consts::PI)).round() as i64;
    let z = p_rhp - winding;
    Ok(z == 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::poly::Poly;

    fn ctf(num: &[f64], den: &[f64], delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Continuous,
            delay,
        )
        .unwrap()
    }

    #[test]
    fn matlab_allmargin_example() {
        let m = margins(&ctf(&[25.0], &[1.0, 10.0, 10.0, 10.0], 0.0)).unwrap();
        assert!((m.gain_margin.unwrap() - 3.6).abs() < 1e-12);
        assert!((m.phase_crossover_frequency.unwrap() - 10f64.sqrt()).abs() < 1e-12);
        assert!((m.phase_margin.unwrap() - 29.110369130415723).abs() < 1e-9);
        assert!((m.gain_crossover_frequency.unwrap() - 1.7844356208299714).abs() < 1e-12);
        assert!((m.delay_margin.unwrap() - 0.28472407850744436).abs() < 1e-12);
        assert!(m.stable);
    }

    #[test]
    fn nyquist_flips_at_the_delay_margin() {
        let l = ctf(&[25.0], &[1.0, 10.0, 10.0, 10.0], 0.0);
        let dm = margins(&l).unwrap().delay_margin.unwrap();
        assert!(margins(&l.with_delay(0.99 * dm).unwrap()).unwrap().stable);
        assert!(!margins(&l.with_delay(1.01 * dm).unwrap()).unwrap().stable);
    }

    #[test]
    fn integrator_with_delay() {
        // L = e^{-s tau}/s: PM = 90 - w tau deg at w = 1; stable iff tau < pi/2
        let l = ctf(&[1.0], &[1.0, 0.0], 0.5);
        let m = margins(&l).unwrap();
        assert!((m.gain_crossover_frequency.unwrap() - 1.0).abs() < 1e-12);
        assert!((m.phase_margin.unwrap() - (90.0 - 0.5f64.to_degrees())).abs() < 1e-9);
        assert!(m.stable);
        // phase crossover where w tau = pi/2: w = pi, GM = pi
        assert!((m.phase_crossover_frequency.unwrap() - std::f64::consts::PI).abs() < 1e-9);
        assert!(!margins(&l.with_delay(1.6).unwrap()).unwrap().stable);
    }

    #[test]
    fn a_response_that_underflows_everywhere_is_refused_at_once() {
        // den ~1e308: |L(jw)| is subnormal or exactly 0 (the denominator overflows) on the
        // whole search grid; halving such intervals once took seconds of release time
        let l = ctf(&[3.765625, 16.7099609375], &[1e308, -1e308, 1e308], 0.0661);
        let t = std::time::Instant::now();
        let e = crate::core::budget::scoped(300_000_000, || margins(&l)).unwrap_err();
        assert_eq!(e.kind, crate::core::error::CoreErrorKind::NotComputable);
        assert!(e.message.contains("under- or overflows"), "{}", e.message);
        assert!(t.elapsed().as_secs_f64() < 2.0, "{:?}", t.elapsed());
        // the same loop scaled to sane coefficients has its margins
        let sane = ctf(&[3.765625, 16.7099609375], &[1.0, -1.0, 1.0], 0.0661);
        assert!(margins(&sane).is_ok());
    }
}
