//! Time responses and step information (docs/CONVENTIONS.md §5).
//!
//! Continuous systems are simulated exactly at the output instants: with a balanced
//! realisation `(A, b, c, d)` the state under a held input obeys
//! `x(t + h) = e^{Ah} x(t) + F1(h) u`, `F1(h) = int_0^h e^{As} ds b`, from one exponential of
//! `[[A, b], [0, 0]] h` (exact for piecewise-constant inputs). Discrete systems run their
//! difference equation at multiples of T ([`discrete_response_from`], also from past
//! outputs). Other inputs and initial conditions: [`crate::core::simulate`]. A delay shifts the response
//! exactly: `y(t) = 0` for `t < tau` and `y(t) = y_0(t - tau)` after, right-continuous at
//! `tau` (`y(tau) = amplitude D`); continuous fractional delays are exact.
//!
//! Step info (MATLAB's definitions, §5): for continuous systems every event time (the
//! rise levels, the settling band, the extrema) is a root of the *exact* response, not a
//! grid instant: the grid brackets it, then Brent's method runs on the Taylor polynomial
//! of `y` around the bracket's left end (`y^(j) = c A^(j-1)(A x + b u)`; the interval is
//! split so that `|A| h <= 1`, where 30 terms reach double precision), so the answer does
//! not depend on the grid. The bracketing grid is the output grid when that is fine
//! enough, else an internal one of the automatic step over the same horizon
//! ([`event_grid`]): a coarse `n_points` changes the samples returned, never the peak,
//! rise or settling figures. The jump of a biproper system at `tau` (`y(tau) = amplitude
//! D`) is a value of y like any other: it can be the peak, `t_hi` (when it lands beyond
//! `y_hi`) and the settling extremes. Discrete events are sample instants. Systems that
//! are not strictly stable get `stable = false` and every info field `None`.

use crate::core::brent::brent;
use crate::core::linalg::{self, Mat};
use crate::core::roots::cluster_roots;
use crate::core::system::convert::realize;
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

/// Step-response options (validated by the caller).
#[derive(Clone, Debug)]
pub struct StepOptions {
    /// Horizon (automatic when None).
    pub t_final: Option<f64>,
    /// Continuous time step (automatic when None).
    pub dt: Option<f64>,
    /// Number of points (alternative to dt).
    pub n_points: Option<usize>,
    /// Settling band as a fraction of |y_final| (0.02).
    pub settling_tolerance: f64,
    /// Rise-time limits as fractions of y_final ([0.1, 0.9]).
    pub rise_limits: (f64, f64),
    /// Step amplitude (1).
    pub amplitude: f64,
    /// Upper bound on the number of points.
    pub max_points: usize,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions {
            t_final: None,
            dt: None,
            n_points: None,
            settling_tolerance: 0.02,
            rise_limits: (0.1, 0.9),
            amplitude: 1.0,
            max_points: 100_000,
        }
    }
}

/// Step information; `None` where a quantity does not exist (or the system is unstable).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Rise time (limits of `rise_limits`).
    pub rise_time: Option<f64>,
    /// Settling time.
    pub settling_time: Option<f64>,
    /// Minimum of y over [t_hi, t_final].
    pub settling_min: Option<f64>,
    /// Maximum of y over [t_hi, t_final].
    pub settling_max: Option<f64>,
    /// Overshoot in percent.
    pub overshoot: Option<f64>,
    /// Undershoot in percent.
    pub undershoot: Option<f64>,
    /// max |y|.
    pub peak: Option<f64>,
    /// Its first time.
    pub peak_time: Option<f64>,
    /// amplitude * G(0).
    pub steady_state: Option<f64>,
}

/// A step response with its information.
#[derive(Clone, Debug)]
pub struct StepResponse {
    /// Time instants.
    pub t: Vec<f64>,
    /// Output samples.
    pub y: Vec<f64>,
    /// Step information.
    pub info: StepInfo,
    /// All poles strictly stable.
    pub stable: bool,
}

/// Every pole strictly stable (marginal poles count as not stable).
pub fn strictly_stable(g: &Tf) -> Result<bool, CoreError> {
    let tb = g.timebase();
    Ok(g.poles()?.into_iter().all(|p| tb.is_stable(p)))
}

/// Equivalent continuous poles: `p` or `ln(z)/T` (z = 0 is skipped).
fn s_poles(g: &Tf) -> Result<Vec<C64>, CoreError> {
    let ps = g.poles()?;
    Ok(match g.timebase() {
        Timebase::Continuous => ps,
        Timebase::Discrete(t) => ps
            .into_iter()
            .filter(|z| z.norm() > 0.0)
            .map(|z| C64::new(z.re, if z.im == 0.0 { 0.0 } else { z.im }).ln() / t.get())
            .collect(),
    })
}

/// The automatic horizon: long enough for the slowest mode to settle inside `tol` (with
/// a margin that grows with its multiplicity), or a few growth / oscillation periods for
/// unstable and marginal systems; plus the delay.
pub fn auto_t_final(g: &Tf, tol: f64) -> Result<f64, CoreError> {
    if let Some(t) = envelope_t_final(g, tol)
        && t > 0.0
    {
        let floor = if let Timebase::Discrete(ts) = g.timebase() {
            10.0 * ts.get()
        } else {
            0.0
        };
        return Ok(t.max(floor).clamp(1e-9, 1e12));
    }
    let sp = s_poles(g)?;
    let delay = match g.timebase() {
        Timebase::Continuous => g.delay(),
        Timebase::Discrete(t) => g.delay_samples() as f64 * t.get(),
    };
    let tiny = 1e-9;
    let unstable: Vec<&C64> = sp
        .iter()
        .filter(|p| p.re > tiny * p.norm().max(1.0))
        .collect();
    let stable_part: Vec<C64> = sp
        .iter()
        .copied()
        .filter(|p| p.re < -tiny * p.norm().max(1.0))
        .collect();
    let axis: Vec<&C64> = sp
        .iter()
        .filter(|p| p.re.abs() <= tiny * p.norm().max(1.0))
        .collect();
    let settle = if stable_part.is_empty() {
        0.0
    } else {
        let clusters = cluster_roots(&stable_part, crate::core::roots::ESTIMATE_CLUSTER_REL);
        let (sigma, m) =
            clusters
                .iter()
                .map(|(p, m)| (-p.re, *m))
                .fold(
                    (f64::INFINITY, 1),
                    |acc, x| if x.0 < acc.0 { x } else { acc },
                );
        1.5 * ((1.0 / tol).ln() + 2.0 + 2.0 * (m as f64 - 1.0)) / sigma
    };
    let mut t = settle;
    if let Some(s) = unstable.iter().map(|p| p.re).reduce(f64::max) {
        t = t.min(5.0 / s).max(5.0 / s);
    }
    if !axis.is_empty() {
        let w = axis
            .iter()
            .map(|p| p.im.abs())
            .filter(|w| *w > 0.0)
            .fold(f64::INFINITY, f64::min);
        let osc = if w.is_finite() {
            4.0 * std::f64::consts::TAU / w
        } else {
            0.0
        };
        t = t.max(osc).max(if settle > 0.0 { settle } else { 10.0 });
    }
    if t == 0.0 || !t.is_finite() {
        t = 10.0;
    }
    if let Timebase::Discrete(ts) = g.timebase() {
        t = t.max(10.0 * ts.get());
    }
    Ok((t + delay).clamp(1e-9, 1e12))
}

/// The horizon from the residues of the step response: `y(t) - y_f = sum r t^(k-1)/(k-1)! e^{pt}`
/// (discrete: `sum r C(k, m-1) p^(k-m+1)`), the smallest t after which the envelope
/// `sum |r| t^(k-1)/(k-1)! e^{Re p t}` stays below a quarter of the settling band, times 1.2
/// (plus the delay). `None` when not applicable (unstable, y_f = 0) or not computable.
fn envelope_t_final(g: &Tf, tol: f64) -> Option<f64> {
    let yf = g.dc_gain()?;
    if yf == 0.0 || !strictly_stable(g).ok()? {
        return None;
    }
    let target = 0.25 * tol * yf.abs();
    let tb = g.timebase();
    // Y = G / s  (continuous) or Y(z)/z = G(z)/(z - 1) (discrete): one more pole at the DC point
    let x0 = tb.dc_point();
    let y = Tf::new(
        g.num().clone(),
        g.den().mul(&crate::core::poly::Poly::new(vec![1.0, -x0])),
        tb,
        0.0,
    )
    .ok()?;
    let pf = if tb.is_discrete() {
        // G(z)/(z-1) expanded directly: build the tf whose G(z)/z expansion that is
        let yz = Tf::new(y.num().shift(1), y.den().clone(), tb, 0.0).ok()?;
        crate::core::analysis::partial_fractions_of(&yz).ok()?
    } else {
        crate::core::analysis::partial_fractions_of(&y).ok()?
    };
    let terms: Vec<_> = pf
        .terms
        .iter()
        .filter(|t| (t.pole - x0).norm() > 1e-9 && t.residue.norm() > 0.0)
        .collect();
    if terms.is_empty() {
        return Some(0.0);
    }
    let env = |t: f64| -> f64 {
        terms
            .iter()
            .map(|term| {
                let m = term.power as i32 - 1;
                let fact: f64 = (1..=m).map(|i| i as f64).product();
                match tb {
                    Timebase::Continuous => {
                        term.residue.norm() * t.powi(m) / fact * (term.pole.re * t).exp()
                    }
                    Timebase::Discrete(ts) => {
                        let k = t / ts.get();
                        let p = term.pole.norm();
                        if p == 0.0 {
                            return 0.0;
                        }
                        // C(k, m) ~ k^m / m!
                        term.residue.norm() * k.powi(m) / fact * p.powf(k - m as f64)
                    }
                }
            })
            .sum()
    };
    let unit = match tb {
        Timebase::Continuous => {
            let sigma = terms
                .iter()
                .map(|t| -t.pole.re)
                .fold(f64::INFINITY, f64::min);
            1.0 / sigma
        }
        Timebase::Discrete(ts) => ts.get(),
    };
    let mut hi = unit;
    let mut ok = false;
    for _ in 0..80 {
        if env(hi) <= target && env(2.0 * hi) <= target {
            ok = true;
            break;
        }
        hi *= 2.0;
    }
    if !ok || !hi.is_finite() {
        return None;
    }
    let mut lo = 0.0;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if env(mid) <= target {
            hi = mid
        } else {
            lo = mid
        }
    }
    let delay = match tb {
        Timebase::Continuous => g.delay(),
        Timebase::Discrete(ts) => g.delay_samples() as f64 * ts.get(),
    };
    Some(1.2 * hi + delay)
}

/// The continuous time step: about 1000 points over the horizon, fine enough for ~25 points
/// per period of the fastest oscillation, within `max_points`.
pub fn auto_dt(g: &Tf, t_final: f64, max_points: usize) -> Result<f64, CoreError> {
    let sp = s_poles(g)?;
    let mut dt = t_final / 1000.0;
    for p in sp {
        if p.im.abs() > 0.0 && p.re.abs() < 5.0 * p.im.abs() {
            dt = dt.min(std::f64::consts::TAU / (25.0 * p.im.abs()));
        }
    }
    let min_dt = t_final / (max_points.max(2) - 1) as f64;
    Ok(dt.max(min_dt))
}

/// The grid of a step request: `(t_final, dt, count)` with `count` points (continuous:
/// `t_k = k dt`, k = 0..round(t_final/dt); discrete: `t_k = k T`, k = 0..floor(t_final/T + 1e-9)).
pub fn step_grid(g: &Tf, o: &StepOptions) -> Result<(f64, f64, usize), CoreError> {
    match g.timebase() {
        Timebase::Discrete(t) => {
            let ts = t.get();
            let tf = match (o.t_final, o.n_points) {
                (Some(tf), _) => tf,
                (None, Some(n)) => (n.max(1) - 1) as f64 * ts,
                (None, None) => auto_t_final(g, o.settling_tolerance)?,
            };
            let k = (tf / ts + 1e-9).floor();
            if k + 1.0 > o.max_points as f64 {
                return Err(too_many(k + 1.0, o.max_points));
            }
            Ok((tf, ts, k as usize + 1))
        }
        Timebase::Continuous => {
            let tf = match o.t_final {
                Some(tf) => tf,
                None => match (o.dt, o.n_points) {
                    (Some(dt), Some(n)) => dt * (n.max(2) - 1) as f64,
                    _ => auto_t_final(g, o.settling_tolerance)?,
                },
            };
            let dt = match (o.dt, o.n_points) {
                (Some(dt), _) => dt,
                (None, Some(n)) => tf / (n.max(2) - 1) as f64,
                (None, None) => auto_dt(g, tf, o.max_points)?,
            };
            let k = (tf / dt).round();
            if k + 1.0 > o.max_points as f64 {
                return Err(too_many(k + 1.0, o.max_points));
            }
            Ok((tf, dt, k as usize + 1))
        }
    }
}

/// The grid on which the events of a continuous step (extrema, level and band crossings)
/// are bracketed, when the output grid is too coarse for the response: coarser than 200
/// intervals over the horizon or than 10 points per period of the fastest lightly damped
/// oscillation ([`resolves_events`]). The events are then bracketed on the automatic grid
/// of [`auto_dt`] over the same horizon `[0, t_last]` (about 1000 intervals, 25 per
/// period), so the step information is that of the exact response whatever `n_points` or
/// `dt` the caller chose (docs/CONVENTIONS.md §5: exact event times, not grid points).
/// `None` when the output grid itself is fine enough (the default grid always is).
fn event_grid(
    g: &Tf,
    run: &Run,
    dt: f64,
    o: &StepOptions,
) -> Result<Option<(Vec<f64>, f64)>, CoreError> {
    let t_last = run.t[run.t.len() - 1];
    if t_last <= 0.0 || resolves_events(g, t_last, dt)? {
        return Ok(None);
    }
    let target = auto_dt(g, t_last, o.max_points)?;
    if dt <= target {
        return Ok(None);
    }
    let m = ((t_last / target).ceil() as usize).clamp(1, o.max_points.max(2) - 1);
    let h = t_last / m as f64;
    let te = (0..=m)
        .map(|k| if k == m { t_last } else { k as f64 * h })
        .collect();
    Ok(Some((te, h)))
}

/// A grid step `dt` fine enough to bracket every extremum of the step response over
/// `[0, t_last]`: at most `t_last / 200`, and at most a tenth of the period `2 pi / |Im p|`
/// of every oscillating pole with `|Re p| < 5 |Im p|` (y' then changes sign at most once
/// between grid points).
fn resolves_events(g: &Tf, t_last: f64, dt: f64) -> Result<bool, CoreError> {
    let mut need = t_last / 200.0;
    for p in s_poles(g)? {
        if p.im.abs() > 0.0 && p.re.abs() < 5.0 * p.im.abs() {
            need = need.min(std::f64::consts::TAU / (10.0 * p.im.abs()));
        }
    }
    Ok(dt <= need * (1.0 + 1e-9))
}

fn too_many(n: f64, max: usize) -> CoreError {
    CoreError::invalid(format!(
        "the time grid would have {n} points, above the limit of {max}; use a larger dt, fewer n_points or a shorter t_final"
    ))
    .at("n_points")
}

/// The step response and its information (module documentation).
pub fn step(g: &Tf, o: &StepOptions) -> Result<StepResponse, CoreError> {
    if !g.is_proper() {
        return Err(CoreError::invalid(format!(
            "the system is improper (numerator degree {} > denominator degree {}); its step response contains impulses",
            g.num().degree(),
            g.den().degree()
        )));
    }
    let (_, dt, count) = step_grid(g, o)?;
    let stable = strictly_stable(g)?;
    let y_final = g.dc_gain().map(|k| k * o.amplitude);
    let (t, y, info) = match g.timebase() {
        Timebase::Discrete(ts) => {
            crate::core::budget::charge(
                (count * (g.num().coeffs().len() + g.den().coeffs().len())) as u64,
            )?;
            let t: Vec<f64> = (0..count).map(|k| k as f64 * ts.get()).collect();
            let y = discrete_response(g, &vec![o.amplitude; count]);
            let info = if stable {
                discrete_info(&y, ts.get(), y_final.unwrap_or(0.0), o)
            } else {
                StepInfo::default()
            };
            (t, y, info)
        }
        Timebase::Continuous => {
            let sim = StepSim::new(g, o.amplitude)?;
            let t: Vec<f64> = (0..count).map(|k| k as f64 * dt).collect();
            let run = sim.run(t, dt)?;
            let info = if stable {
                let yf = y_final.unwrap_or(0.0);
                match event_grid(g, &run, dt, o)? {
                    // the output grid is as fine as the events need
                    None => continuous_info(&sim, &run, yf, o)?,
                    Some((te, h)) => continuous_info(&sim, &sim.run(te, h)?, yf, o)?,
                }
            } else {
                StepInfo::default()
            };
            (run.t, run.y, info)
        }
    };
    if y.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::not_computable(
            "the response overflows over this horizon; shorten t_final",
        ));
    }
    Ok(StepResponse { t, y, info, stable })
}

// ------------------------------------------------------------------------------------
// discrete
// ------------------------------------------------------------------------------------

/// The response of a discrete system to the input sequence `u` (u_k at k T), by its
/// difference equation `y_k = sum b_i u_{k-i-lag} - sum a_i y_{k-i}` (den monic), delay
/// included, on the system's own coefficients.
///
/// The recursion runs in double-double arithmetic: each `y_k` is kept as an unevaluated sum
/// `hi + lo`, every product `c x` is split exactly (`fma`) and the sum is compensated
/// (Knuth's TwoSum), so the samples are those of the exact recursion rounded once, to
/// within ~1e-30 relative times the recursion's growth. On clustered poles near z = 1
/// (a servo sampled fast, where `sum a_i` is 1e-7) the plain double recursion loses
/// digits that this keeps: the result is never less accurate than the direct form.
pub fn discrete_response(g: &Tf, u: &[f64]) -> Vec<f64> {
    discrete_response_from(g, u, &[])
}

/// As [`discrete_response`], run from the past outputs `past = [y_-1, y_-2, ...]` (missing
/// ones 0, past inputs 0): the difference equation of docs/CONVENTIONS.md §4b,
/// `y[k] = -sum_{i>=1} a_i y[k-i] + sum_j b_j u[k - input_delay - j]` with
/// `input_delay = N + n - m`, in the same double-double arithmetic. With no past outputs
/// the operations are those of a start from rest, bit for bit.
pub fn discrete_response_from(g: &Tf, u: &[f64], past: &[f64]) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the FMA instructions (detected just above).
        return unsafe { recursion_with_fma(g, u, past) };
    }
    recursion(g, u, past)
}

/// [`recursion`] compiled with the FMA instructions: `f64::mul_add` is then one instruction
/// instead of the software routine, with the same correctly rounded result (IEEE 754
/// fusedMultiplyAdd), so the samples are bit for bit those of the portable build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn recursion_with_fma(g: &Tf, u: &[f64], past: &[f64]) -> Vec<f64> {
    recursion(g, u, past)
}

/// The double-double recursion of [`discrete_response_from`].
#[inline(always)]
fn recursion(g: &Tf, u: &[f64], past: &[f64]) -> Vec<f64> {
    let den = g.den().coeffs();
    let num = g.num().coeffs();
    let n = den.len() - 1;
    let lag = g.delay_samples() + (n + 1 - num.len().min(n + 1));
    let past = &past[..past.len().min(n)];
    let mut hi = vec![0.0; u.len()];
    let mut lo = vec![0.0; u.len()];
    for k in 0..u.len() {
        let mut acc = Dd::ZERO;
        for (i, &b) in num.iter().enumerate() {
            let j = k as i64 - (lag + i) as i64;
            if j >= 0 {
                acc.add_product(b, u[j as usize], 0.0);
            }
        }
        for i in 1..=n.min(k) {
            acc.add_product(-den[i], hi[k - i], lo[k - i]);
        }
        // y[k - i] for i > k is the past output y[-(i - k)] = past[i - k - 1]
        for i in k + 1..=(k + past.len()).min(n) {
            acc.add_product(-den[i], past[i - k - 1], 0.0);
        }
        (hi[k], lo[k]) = acc.normalized();
    }
    hi
}

/// A compensated accumulator: the running sum `s + c` of products `a (x + x_lo)`, each
/// `a x` split exactly into `p + e` by a fused multiply-add and `s + p` by TwoSum
/// (Ogita, Rump & Oishi, "Accurate sum and dot product", SIAM J. Sci. Comput. 26(6), 2005).
#[derive(Clone, Copy, Debug)]
struct Dd {
    s: f64,
    c: f64,
}

impl Dd {
    const ZERO: Dd = Dd { s: 0.0, c: 0.0 };

    /// Adds `a (x + x_lo)`: `a x` exactly, `a x_lo` to first order.
    #[inline(always)]
    fn add_product(&mut self, a: f64, x: f64, x_lo: f64) {
        let p = a * x;
        let e = a.mul_add(x, -p);
        // TwoSum: s + p = t + r exactly
        let t = self.s + p;
        let z = t - self.s;
        let r = (self.s - (t - z)) + (p - z);
        self.s = t;
        // near overflow the error terms are not finite: keep the plain sum then
        let extra = r + e + a * x_lo;
        if extra.is_finite() {
            self.c += extra;
        }
    }

    /// `(hi, lo)` with `hi = fl(s + c)` and `lo` the rest (FastTwoSum).
    #[inline(always)]
    fn normalized(self) -> (f64, f64) {
        let hi = self.s + self.c;
        if !hi.is_finite() {
            return (hi, 0.0);
        }
        let lo = self.c - (hi - self.s);
        (hi, if lo.is_finite() { lo } else { 0.0 })
    }
}

fn discrete_info(y: &[f64], ts: f64, yf: f64, o: &StepOptions) -> StepInfo {
    let k_last = y.len() - 1;
    let mut info = StepInfo {
        steady_state: Some(yf),
        ..StepInfo::default()
    };
    let (pk, pt) = y
        .iter()
        .enumerate()
        .fold((f64::NEG_INFINITY, 0), |acc, (k, v)| {
            if v.abs() > acc.0 { (v.abs(), k) } else { acc }
        });
    info.peak = Some(pk);
    info.peak_time = Some(pt as f64 * ts);
    if yf == 0.0 {
        return info;
    }
    let sgn = yf.signum();
    let (yl, yh) = (o.rise_limits.0 * yf, o.rise_limits.1 * yf);
    let beta = o.settling_tolerance * yf.abs();
    let maxs = y.iter().map(|v| sgn * v).fold(f64::NEG_INFINITY, f64::max);
    let mins = y.iter().map(|v| sgn * v).fold(f64::INFINITY, f64::min);
    // (+ 0.0: no -0.0 when y never goes below 0)
    info.overshoot = Some((100.0 * (maxs - yf.abs()) / yf.abs()).max(0.0) + 0.0);
    info.undershoot = Some((-100.0 * mins / yf.abs()).max(0.0) + 0.0);
    if let Some(ihi) = y.iter().position(|v| sgn * (v - yh) >= 0.0) {
        let ilo = y[..ihi].iter().rposition(|v| sgn * (v - yl) < 0.0);
        let start = ilo.map(|i| (i + 1) as f64 * ts).unwrap_or(0.0);
        info.rise_time = Some(ihi as f64 * ts - start);
        let tail = &y[ihi..];
        info.settling_min = Some(tail.iter().cloned().fold(f64::INFINITY, f64::min));
        info.settling_max = Some(tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
    }
    match y.iter().rposition(|v| (v - yf).abs() > beta) {
        None => info.settling_time = Some(0.0),
        Some(i) if i == k_last => {
            info.settling_time = None;
            info.settling_min = None;
            info.settling_max = None;
        }
        Some(i) => info.settling_time = Some((i + 1) as f64 * ts),
    }
    info
}

// ------------------------------------------------------------------------------------
// continuous
// ------------------------------------------------------------------------------------

/// Exact step simulation of a continuous system.
struct StepSim {
    n: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: f64,
    amp: f64,
    tau: f64,
    anorm: f64,
    /// `c A`, and `c b u`: y' = (c A) x + c b u
    ca: Vec<f64>,
    cbu: f64,
}

/// The simulated grid: samples and the state at every grid instant after the delay.
struct Run {
    y: Vec<f64>,
    /// first grid index at or after tau
    k0: usize,
    /// undelayed state at each grid index >= k0 (row k - k0)
    x: Vec<f64>,
    /// y' at each grid index >= k0 (entry k - k0)
    dy: Vec<f64>,
    /// the grid
    t: Vec<f64>,
}

fn matvec(n: usize, m: &[f64], x: &[f64], out: &mut [f64]) {
    for i in 0..n {
        let row = &m[i * n..(i + 1) * n];
        out[i] = row.iter().zip(x).map(|(a, b)| a * b).sum();
    }
}

/// The recursion `x_{k+1} = Phi x_k + gam`, `y_k = c x_k + dd`, `y'_k = (c A) x_k + c b u`
/// over the rows of `xs` (row 0 holds `x_0`), for a state of order `N` known at compile
/// time (the state stays in registers; same operations and rounding as the general loop).
fn march<const N: usize>(
    sim: &StepSim,
    phi: &[f64],
    gam: &[f64],
    y: &mut [f64],
    dy: &mut [f64],
    xs: &mut [f64],
) {
    let mut p = [[0.0; N]; N];
    for (i, row) in p.iter_mut().enumerate() {
        row.copy_from_slice(&phi[i * N..(i + 1) * N]);
    }
    let g: [f64; N] = std::array::from_fn(|i| gam[i]);
    let c: [f64; N] = std::array::from_fn(|i| sim.c[i]);
    let ca: [f64; N] = std::array::from_fn(|i| sim.ca[i]);
    let (dd, cbu) = (sim.d * sim.amp, sim.cbu);
    let mut x: [f64; N] = std::array::from_fn(|i| xs[i]);
    let count = y.len();
    for (k, ((yk, dyk), row)) in y
        .iter_mut()
        .zip(dy.iter_mut())
        .zip(xs.chunks_exact_mut(N))
        .enumerate()
    {
        row.copy_from_slice(&x);
        // sums start from their first term: std's `Sum` starts from -0.0, and -0.0 + v is
        // v bit for bit, so the rounding is the same with one dependent add fewer
        let (mut out, mut slope) = (c[0] * x[0], x[0] * ca[0]);
        for j in 1..N {
            out += c[j] * x[j];
            slope += x[j] * ca[j];
        }
        *yk = out + dd;
        *dyk = slope + cbu;
        if k + 1 < count {
            let mut next = [0.0; N];
            for i in 0..N {
                let mut acc = p[i][0] * x[0];
                for j in 1..N {
                    acc += p[i][j] * x[j];
                }
                next[i] = acc + g[i];
            }
            x = next;
        }
    }
}

impl StepSim {
    fn new(g: &Tf, amp: f64) -> Result<StepSim, CoreError> {
        let ss = realize(g)?;
        let n = ss.order();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = ss.a[(i, j)];
            }
        }
        let anorm = (0..n)
            .map(|i| (0..n).map(|j| a[i * n + j].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let b: Vec<f64> = ss.b.iter().copied().collect();
        let c: Vec<f64> = ss.c.iter().copied().collect();
        let ca = (0..n)
            .map(|j| (0..n).map(|i| c[i] * a[i * n + j]).sum())
            .collect();
        let cbu = (0..n).map(|i| c[i] * b[i]).sum::<f64>() * amp;
        Ok(StepSim {
            n,
            a,
            b,
            c,
            d: ss.d,
            amp,
            tau: g.delay(),
            anorm,
            ca,
            cbu,
        })
    }

    /// `y'` at state `x`: `(c A) x + c b u`.
    fn slope(&self, x: &[f64]) -> f64 {
        let mut s = -0.0;
        for (x, a) in x.iter().zip(&self.ca) {
            s += x * a;
        }
        s + self.cbu
    }

    /// `(e^{Ah}, F1(h) amp)` ([`linalg::hold_integrals`]) as row-major matrix and vector.
    fn exp_pair(&self, h: f64) -> Result<(Vec<f64>, Vec<f64>), CoreError> {
        let n = self.n;
        let a = Mat::from_row_slice(n, n, &self.a);
        let b = linalg::Vector::from_column_slice(&self.b);
        let (e, f1, _) = linalg::hold_integrals(&a, &b, h, false)
            .map_err(|_| CoreError::not_computable("e^{A dt} overflows; use a smaller dt"))?;
        let mut phi = vec![0.0; n * n];
        let mut gam = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                phi[i * n + j] = e[(i, j)];
            }
            gam[i] = f1[i] * self.amp;
        }
        Ok((phi, gam))
    }

    fn output(&self, x: &[f64]) -> f64 {
        self.c.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + self.d * self.amp
    }

    fn advance(&self, phi: &[f64], gam: &[f64], x: &[f64], out: &mut [f64]) {
        matvec(self.n, phi, x, out);
        for i in 0..self.n {
            out[i] += gam[i];
        }
    }

    fn run(&self, t: Vec<f64>, dt: f64) -> Result<Run, CoreError> {
        let n = self.n;
        let tol = 1e-9 * dt;
        let k0 = t
            .iter()
            .position(|&tk| tk >= self.tau - tol)
            .unwrap_or(t.len());
        let mut y = vec![0.0; t.len()];
        let mut xs = vec![0.0; (t.len() - k0) * n];
        let mut dy = vec![0.0; t.len() - k0];
        if k0 < t.len() {
            let s0 = (t[k0] - self.tau).max(0.0);
            if s0 > 0.0 {
                let (_, g0) = self.exp_pair(s0)?;
                xs[..n].copy_from_slice(&g0);
            }
            let (phi, gam) = self.exp_pair(dt)?;
            crate::core::budget::charge(((t.len() - k0) * (n * n + n + 1)) as u64)?;
            let y = &mut y[k0..];
            let xs = &mut xs;
            match n {
                1 => march::<1>(self, &phi, &gam, y, &mut dy, xs),
                2 => march::<2>(self, &phi, &gam, y, &mut dy, xs),
                3 => march::<3>(self, &phi, &gam, y, &mut dy, xs),
                4 => march::<4>(self, &phi, &gam, y, &mut dy, xs),
                5 => march::<5>(self, &phi, &gam, y, &mut dy, xs),
                6 => march::<6>(self, &phi, &gam, y, &mut dy, xs),
                _ => {
                    for i in 0..y.len() {
                        y[i] = self.output(&xs[i * n..(i + 1) * n]);
                        dy[i] = self.slope(&xs[i * n..(i + 1) * n]);
                        if i + 1 < y.len() {
                            let (done, rest) = xs.split_at_mut((i + 1) * n);
                            self.advance(&phi, &gam, &done[i * n..], &mut rest[..n]);
                        }
                    }
                }
            }
        }
        Ok(Run {
            y,
            k0,
            x: xs,
            dy,
            t,
        })
    }

    /// Taylor coefficients (ascending) of y(s + h) for h in [0, len] from state x, with
    /// `anorm len <= 1` assumed.
    fn taylor(&self, x: &[f64], len: f64) -> Vec<f64> {
        let n = self.n;
        let mut coeffs = vec![self.output(x)];
        if n == 0 {
            return coeffs;
        }
        // v_1 = A x + b u; v_{j+1} = A v_j; y^(j) = c v_j
        let mut v = vec![0.0; n];
        matvec(n, &self.a, x, &mut v);
        for i in 0..n {
            v[i] += self.b[i] * self.amp;
        }
        let mut fact = 1.0;
        let mut w = vec![0.0; n];
        let scale = coeffs[0].abs().max(
            self.c.iter().map(|c| c.abs()).sum::<f64>()
                * x.iter().map(|v| v.abs()).fold(0.0, f64::max),
        );
        for j in 1..=40 {
            fact *= j as f64;
            let cj: f64 = self.c.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>() / fact;
            coeffs.push(cj);
            let vnorm = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
            if j >= 3 && vnorm * len.powi(j) / fact <= 1e-18 * scale.max(1e-300) {
                break;
            }
            matvec(n, &self.a, &v, &mut w);
            std::mem::swap(&mut v, &mut w);
        }
        coeffs
    }
}

/// The exact response on one grid interval `[t0, t0 + len]` starting from state `x0`,
/// split into sub-intervals with `|A| h <= 1`, each with its Taylor polynomial.
struct Piece {
    t0: f64,
    h: f64,
    polys: Vec<Vec<f64>>,
}

impl Piece {
    fn new(sim: &StepSim, t0: f64, len: f64, x0: &[f64]) -> Result<Piece, CoreError> {
        let m = if sim.anorm * len <= 1.0 {
            1
        } else {
            ((sim.anorm * len).ceil() as usize).min(1 << 16)
        };
        crate::core::budget::charge((m * 40 * (sim.n * sim.n + 1)) as u64)?;
        let h = len / m as f64;
        let mut polys = Vec::with_capacity(m);
        let mut x = x0.to_vec();
        if m == 1 {
            polys.push(sim.taylor(&x, h));
        } else {
            let (phi, gam) = sim.exp_pair(h)?;
            let mut next = vec![0.0; sim.n];
            for _ in 0..m {
                polys.push(sim.taylor(&x, h));
                sim.advance(&phi, &gam, &x, &mut next);
                std::mem::swap(&mut x, &mut next);
            }
        }
        Ok(Piece { t0, h, polys })
    }

    fn locate(&self, t: f64) -> (usize, f64) {
        let r = ((t - self.t0) / self.h).floor().max(0.0) as usize;
        let i = r.min(self.polys.len() - 1);
        (i, t - self.t0 - i as f64 * self.h)
    }

    fn y(&self, t: f64) -> f64 {
        let (i, h) = self.locate(t);
        self.polys[i].iter().rev().fold(0.0, |acc, &c| acc * h + c)
    }

    fn dy(&self, t: f64) -> f64 {
        let (i, h) = self.locate(t);
        let p = &self.polys[i];
        let mut acc = 0.0;
        for j in (1..p.len()).rev() {
            acc = acc * h + j as f64 * p[j];
        }
        acc
    }
}

/// A stretch of the exact response on which it is monotone: a grid interval, or part of one
/// split at its interior extremum. `piece` indexes the knot whose Taylor piece covers it.
#[derive(Clone, Copy, Debug)]
struct Seg {
    a: f64,
    b: f64,
    ya: f64,
    yb: f64,
    piece: usize,
}

/// The response after the delay as monotone segments, with the Taylor pieces on demand.
struct Segments<'a> {
    sim: &'a StepSim,
    run: &'a Run,
    /// a knot at tau precedes the grid instants (the delay falls between them)
    partial: bool,
    zero: Vec<f64>,
    segs: Vec<Seg>,
    /// the few Taylor pieces built so far (by knot index)
    pieces: Vec<(usize, Piece)>,
}

impl<'a> Segments<'a> {
    fn knots(&self) -> usize {
        self.run.y.len() - self.run.k0 + usize::from(self.partial)
    }

    /// Grid index of knot i (None for the knot at tau).
    fn grid(&self, i: usize) -> Option<usize> {
        if self.partial {
            (i > 0).then(|| self.run.k0 + i - 1)
        } else {
            Some(self.run.k0 + i)
        }
    }

    fn kt(&self, i: usize) -> f64 {
        self.grid(i).map_or(self.sim.tau, |k| self.run.t[k])
    }

    fn ky(&self, i: usize) -> f64 {
        self.grid(i)
            .map_or(self.sim.d * self.sim.amp, |k| self.run.y[k])
    }

    fn kx(&self, i: usize) -> &[f64] {
        let n = self.sim.n;
        match self.grid(i) {
            None => &self.zero,
            Some(k) => &self.run.x[(k - self.run.k0) * n..(k - self.run.k0 + 1) * n],
        }
    }

    fn new(sim: &'a StepSim, run: &'a Run) -> Result<Segments<'a>, CoreError> {
        let n = sim.n;
        let partial = run.t[run.k0] > sim.tau;
        let mut me = Segments {
            sim,
            run,
            partial,
            zero: vec![0.0; n],
            segs: Vec::new(),
            pieces: Vec::new(),
        };
        let count = me.knots();
        me.segs.reserve(count + 8);
        // intervals where y' changes sign hold an interior extremum (a tight first pass;
        // the few refinements run apart from it)
        let first_row = 1 - usize::from(partial);
        let mut turns = Vec::new();
        let mut da = sim.slope(me.kx(0));
        for (i, &db) in run.dy[first_row..].iter().enumerate() {
            if da * db < 0.0 {
                turns.push(i);
            }
            da = db;
        }
        let mut next = 0;
        for i in turns {
            me.push_plain(next, i);
            me.push_interval(i)?;
            next = i + 1;
        }
        me.push_plain(next, count.saturating_sub(1));
        if me.segs.is_empty() {
            // a single knot: a degenerate segment at it
            let (t0, y0) = (me.kt(0), me.ky(0));
            me.segs.push(Seg {
                a: t0,
                b: t0,
                ya: y0,
                yb: y0,
                piece: 0,
            });
        }
        Ok(me)
    }

    /// The segments of the knot intervals `[i, i + 1]` for `i` in `from..to`, none of
    /// which holds a turn of y'.
    fn push_plain(&mut self, from: usize, to: usize) {
        let mut from = from;
        if self.partial && from == 0 && to > 0 {
            self.push_interval_whole(0);
            from = 1;
        }
        if from >= to {
            return;
        }
        // knot i is grid index k0 + i - partial (from >= 1 when partial)
        let (t, y) = (&self.run.t, &self.run.y);
        let k = self.run.k0 + from - usize::from(self.partial);
        let (ts, ys) = (&t[k..=k + to - from], &y[k..=k + to - from]);
        self.segs.extend((0..to - from).map(|m| Seg {
            a: ts[m],
            b: ts[m + 1],
            ya: ys[m],
            yb: ys[m + 1],
            piece: from + m,
        }));
    }

    fn push_interval_whole(&mut self, i: usize) {
        self.segs.push(Seg {
            a: self.kt(i),
            b: self.kt(i + 1),
            ya: self.ky(i),
            yb: self.ky(i + 1),
            piece: i,
        });
    }

    /// The segments of knot interval `i`, split at its interior extremum (y' changes sign
    /// across it).
    #[inline(never)]
    fn push_interval(&mut self, i: usize) -> Result<(), CoreError> {
        let (a, b) = (self.kt(i), self.kt(i + 1));
        let (ya, yb) = (self.ky(i), self.ky(i + 1));
        let p = self.piece(i)?;
        let stationary = brent(|t| p.dy(t), a, b, 0.0)
            .filter(|&t| t > a && t < b)
            .map(|t| (t, p.y(t)));
        match stationary {
            Some((t, ym)) => {
                self.segs.push(Seg {
                    a,
                    b: t,
                    ya,
                    yb: ym,
                    piece: i,
                });
                self.segs.push(Seg {
                    a: t,
                    b,
                    ya: ym,
                    yb,
                    piece: i,
                });
            }
            None => self.push_interval_whole(i),
        }
        Ok(())
    }

    fn piece(&mut self, i: usize) -> Result<&Piece, CoreError> {
        let at = match self.pieces.iter().position(|(k, _)| *k == i) {
            Some(at) => at,
            None => {
                let len = self.kt(i + 1) - self.kt(i);
                let p = Piece::new(self.sim, self.kt(i), len, self.kx(i))?;
                self.pieces.push((i, p));
                self.pieces.len() - 1
            }
        };
        Ok(&self.pieces[at].1)
    }

    /// The root of `f(y(t))` on a monotone segment whose ends bracket it.
    fn root(&mut self, seg: Seg, f: impl Fn(f64) -> f64) -> Result<f64, CoreError> {
        if f(seg.ya) == 0.0 || seg.a == seg.b {
            return Ok(seg.a);
        }
        let p = self.piece(seg.piece)?;
        Ok(brent(|t| f(p.y(t)), seg.a, seg.b, 0.0).unwrap_or(seg.b))
    }
}

/// Continuous step info with exact event times (module documentation).
fn continuous_info(
    sim: &StepSim,
    run: &Run,
    yf: f64,
    o: &StepOptions,
) -> Result<StepInfo, CoreError> {
    let last = run.y.len() - 1;
    let mut info = StepInfo {
        steady_state: Some(yf),
        ..StepInfo::default()
    };
    if run.k0 > last {
        // the delay is longer than the horizon: y = 0 throughout
        info.peak = Some(0.0);
        info.peak_time = Some(0.0);
        return Ok(info);
    }
    let mut sg = Segments::new(sim, run)?;
    let segs = std::mem::take(&mut sg.segs);
    // every candidate extremum: segment ends (grid instants and refined interior extrema)
    let points =
        || std::iter::once((segs[0].a, segs[0].ya)).chain(segs.iter().map(|s| (s.b, s.yb)));
    // one pass: peak = max |y| over [0, t_final] (y = 0 before tau) at its first time, and
    // the extremes of sgn y (0 included: y = 0 before the step)
    let sgn = if yf == 0.0 { 1.0 } else { yf.signum() };
    let (mut pt, mut pk) = (0.0, 0.0);
    let (mut maxs, mut mins) = (0.0f64, 0.0f64);
    let mut visit = |t: f64, y: f64| {
        if y.abs() > pk {
            (pt, pk) = (t, y.abs());
        }
        let v = sgn * y;
        if v > maxs {
            maxs = v;
        }
        if v < mins {
            mins = v;
        }
    };
    visit(segs[0].a, segs[0].ya);
    for s in &segs {
        visit(s.b, s.yb);
    }
    info.peak = Some(pk);
    info.peak_time = Some(pt);
    if yf == 0.0 {
        return Ok(info);
    }
    // (+ 0.0: no -0.0 when y never goes below 0)
    info.overshoot = Some((100.0 * (maxs - yf.abs()) / yf.abs()).max(0.0) + 0.0);
    info.undershoot = Some((-100.0 * mins / yf.abs()).max(0.0) + 0.0);
    let yl = o.rise_limits.0 * yf;
    let yh = o.rise_limits.1 * yf;
    let beta = o.settling_tolerance * yf.abs();
    let g_hi = move |v: f64| sgn * (v - yh);
    let g_lo = move |v: f64| sgn * (v - yl);
    // t_hi: first t with sgn (y - yh) >= 0, and y there: the jump y(tau) = amplitude D
    // when it lands beyond yh, else yh itself (a continuous crossing)
    let hi = if g_hi(segs[0].ya) >= 0.0 {
        Some((segs[0].a, 0, segs[0].ya))
    } else {
        match segs.iter().position(|s| g_hi(s.yb) >= 0.0) {
            Some(i) => Some((sg.root(segs[i], g_hi)?, i, yh)),
            None => None,
        }
    };
    if let Some((thi, ihi, y_thi)) = hi {
        // t_lo: the last rise through yl before t_hi (tau when above it from tau on)
        let mut t_lo = sim.tau;
        for i in (0..=ihi).rev() {
            let mut s = segs[i];
            if i == ihi {
                s.b = thi;
                s.yb = yh;
            }
            if g_lo(s.ya) < 0.0 && g_lo(s.yb) >= 0.0 {
                t_lo = sg.root(s, g_lo)?;
                break;
            }
        }
        info.rise_time = Some(thi - t_lo);
        // min / max of y over [t_hi, t_final], y(t_hi) included (segments are monotone:
        // their ends are the candidates)
        let (mut lo, mut hi) = (y_thi, y_thi);
        for (t, y) in points() {
            if t >= thi {
                if y < lo {
                    lo = y;
                }
                if y > hi {
                    hi = y;
                }
            }
        }
        info.settling_min = Some(lo);
        info.settling_max = Some(hi);
    }
    // settling: the last time |y - yf| = beta
    let outside = |v: f64| (v - yf).abs() > beta;
    if outside(run.y[last]) {
        info.settling_time = None;
        info.settling_min = None;
        info.settling_max = None;
        return Ok(info);
    }
    let settle = match segs.iter().rposition(|s| outside(s.ya)) {
        Some(i) => {
            let upper = segs[i].ya > yf;
            let edge = if upper { yf + beta } else { yf - beta };
            let f = move |v: f64| if upper { v - edge } else { edge - v };
            sg.root(segs[i], f)?
        }
        // inside from tau on: entered with the jump at tau (y = 0 before is outside)
        None => sim.tau,
    };
    info.settling_time = Some(settle.min(run.t[last]));
    Ok(info)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::poly::Poly;
    use crate::core::system::SampleTime;

    fn ctf(num: &[f64], den: &[f64], delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Continuous,
            delay,
        )
        .unwrap()
    }

    fn opts(tf: f64, dt: f64) -> StepOptions {
        StepOptions {
            t_final: Some(tf),
            dt: Some(dt),
            ..StepOptions::default()
        }
    }

    /// The FMA build of the recursion gives the portable build's samples bit for bit (both
    /// round `a x - p` once, IEEE fusedMultiplyAdd), on a clustered-pole servo near z = 1
    /// with past outputs, where the compensated terms matter.
    #[test]
    fn fma_recursion_is_bit_identical_to_the_portable_one() {
        let g = Tf::new(
            Poly::new(vec![1e-7, 3.1e-7, -2.2e-7]),
            Poly::new(vec![1.0, -3.9996, 5.9988, -3.9988, 0.9996]),
            Timebase::Discrete(SampleTime::new(0.001).unwrap()),
            2.0,
        )
        .unwrap();
        let u: Vec<f64> = (0..5000).map(|k| ((k * 7919) % 13) as f64 - 6.0).collect();
        let past = [0.3, -0.2, 0.1];
        let portable = recursion(&g, &u, &past);
        assert!(portable.iter().all(|y| y.is_finite()));
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the FMA instructions (detected just above).
            let fused = unsafe { recursion_with_fma(&g, &u, &past) };
            assert!(
                portable
                    .iter()
                    .zip(&fused)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        assert_eq!(
            discrete_response_from(&g, &u, &past)
                .iter()
                .map(|y| y.to_bits())
                .collect::<Vec<_>>(),
            portable.iter().map(|y| y.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn first_order_closed_forms() {
        // K/(tau s + 1): rise tau ln 9, settling tau ln 50
        let tau = 0.7;
        let g = ctf(&[3.0], &[tau, 1.0], 0.0);
        let r = step(&g, &opts(10.0, 0.013)).unwrap();
        let i = r.info;
        assert!(
            (i.rise_time.unwrap() - tau * 9f64.ln()).abs() < 1e-12,
            "{:?}",
            i.rise_time
        );
        assert!(
            (i.settling_time.unwrap() - tau * 50f64.ln()).abs() < 1e-12,
            "{:?}",
            i.settling_time
        );
        assert_eq!(i.steady_state, Some(3.0));
        assert_eq!(i.overshoot, Some(0.0));
        // y(t) = 3 (1 - e^{-t/tau}) on the grid
        for (t, y) in r.t.iter().zip(&r.y) {
            assert!((y - 3.0 * (1.0 - (-t / tau).exp())).abs() < 1e-13);
        }
    }

    #[test]
    fn second_order_closed_forms() {
        let (wn, zeta) = (5.875f64, 0.4);
        let g = ctf(&[wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn], 0.0);
        let r = step(&g, &opts(4.0, 0.01)).unwrap();
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let os = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((r.info.peak_time.unwrap() - std::f64::consts::PI / wd).abs() < 1e-12);
        assert!((r.info.overshoot.unwrap() - os).abs() < 1e-10);
    }

    #[test]
    fn info_does_not_depend_on_the_grid() {
        let g = ctf(&[8.0, 18.0, 32.0], &[1.0, 6.0, 14.0, 24.0], 0.3);
        let a = step(&g, &opts(8.0, 0.002)).unwrap().info;
        let b = step(&g, &opts(8.0, 0.001)).unwrap().info;
        for (x, y) in [
            (a.rise_time, b.rise_time),
            (a.settling_time, b.settling_time),
            (a.peak, b.peak),
            (a.peak_time, b.peak_time),
            (a.overshoot, b.overshoot),
            (a.settling_min, b.settling_min),
        ] {
            let (x, y) = (x.unwrap(), y.unwrap());
            assert!((x - y).abs() <= 1e-9 * y.abs(), "{x} vs {y}");
        }
    }

    #[test]
    fn biproper_jump_is_a_value_of_y() {
        // (6.25 s + 7.54)/(s + 2): y = 3.77 + 2.48 e^{-2t}, jumping to 6.25 at t = 0 (beyond
        // y_hi): t_hi = 0, settling extremes over [0, t_final] are y(t_final) and 6.25
        let g = ctf(&[6.25, 7.54], &[1.0, 2.0], 0.0);
        let r = step(&g, &opts(5.0, 0.1)).unwrap();
        let y = |t: f64| 3.77 + 2.48 * (-2.0 * t).exp();
        let i = &r.info;
        assert_eq!(i.rise_time, Some(0.0));
        assert_eq!(i.settling_max, Some(6.25));
        assert!((i.settling_min.unwrap() - y(5.0)).abs() < 1e-13, "{i:?}");
        assert_eq!((i.peak, i.peak_time), (Some(6.25), Some(0.0)));
        let ts = (2.48f64 / (0.02 * 3.77)).ln() / 2.0;
        assert!((i.settling_time.unwrap() - ts).abs() < 1e-12, "{i:?}");
        // a pure gain, delayed: every value of y after tau is k
        let k = ctf(&[2.0], &[1.0], 0.35);
        let i = step(&k, &opts(2.0, 0.1)).unwrap().info;
        assert_eq!((i.settling_min, i.settling_max), (Some(2.0), Some(2.0)));
        assert_eq!((i.rise_time, i.settling_time), (Some(0.0), Some(0.35)));
        assert_eq!((i.peak, i.peak_time), (Some(2.0), Some(0.35)));
    }

    #[test]
    fn info_does_not_depend_on_n_points() {
        // 1/(s^2 + 0.8 s + 1): the peak at pi/wd with overshoot e^{-zeta pi/sqrt(1-zeta^2)},
        // on grids of 3 to 9 points as on the default one
        let g = ctf(&[1.0], &[1.0, 0.8, 1.0], 0.0);
        let wd = (1.0f64 - 0.16).sqrt();
        let os = 100.0 * (-0.4 * std::f64::consts::PI / wd).exp();
        let fine = step(&g, &StepOptions::default()).unwrap().info;
        for n in 3..10 {
            let o = StepOptions {
                n_points: Some(n),
                ..StepOptions::default()
            };
            let r = step(&g, &o).unwrap();
            assert_eq!(r.t.len(), n);
            let i = r.info;
            assert!(
                (i.peak_time.unwrap() - std::f64::consts::PI / wd).abs() < 1e-9,
                "{n}: {i:?}"
            );
            assert!((i.overshoot.unwrap() - os).abs() < 1e-9, "{n}: {i:?}");
            for (a, b) in [
                (i.rise_time, fine.rise_time),
                (i.settling_time, fine.settling_time),
                (i.settling_min, fine.settling_min),
                (i.settling_max, fine.settling_max),
                (i.peak, fine.peak),
            ] {
                let (a, b) = (a.unwrap(), b.unwrap());
                assert!((a - b).abs() <= 1e-9 * b.abs(), "{n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn discrete_recursion_on_a_pole_near_one() {
        // (1-p)/(z-p) with p = 1 - 2^-20 (exact coefficients): y_k = 1 - p^k, evaluated in
        // closed form as -expm1(k ln p) (a few ulps). The plain double recursion
        // y_k = (1-p) + p y_(k-1) drifts by several ulps; the compensated one rounds once.
        let e = 2f64.powi(-20);
        let p = 1.0 - e;
        let tb = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let g = Tf::new(Poly::new(vec![e]), Poly::new(vec![1.0, -p]), tb, 0.0).unwrap();
        let n = 4000;
        let y = discrete_response(&g, &vec![1.0; n]);
        let lnp = (-e).ln_1p();
        let (mut plain, mut worst_plain) = (0.0f64, 0.0f64);
        for (k, &yk) in y.iter().enumerate() {
            let want = -(k as f64 * lnp).exp_m1();
            assert!(
                (yk - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
                "{k}: {yk} vs {want}"
            );
            if k > 0 {
                plain = e + p * plain;
            }
            worst_plain = worst_plain.max((plain - want).abs() / want.abs().max(1e-300));
        }
        // (the plain recursion misses the compensated bound: ~8 eps here)
        assert!(worst_plain > 4.0 * f64::EPSILON, "{worst_plain:e}");
    }

    #[test]
    fn compensated_products_are_exact() {
        // 0.1 * 3 - 0.3 (the doubles): exactly 2^-55, which a plain evaluation returns as 2^-54
        let mut acc = Dd::ZERO;
        acc.add_product(0.1, 3.0, 0.0);
        acc.add_product(-1.0, 0.3, 0.0);
        let (hi, lo) = acc.normalized();
        assert_eq!(hi, 2f64.powi(-55));
        assert_eq!(lo, 0.0);
        assert_eq!(0.1 * 3.0 - 0.3, 2f64.powi(-54));
    }

    #[test]
    fn unstable_has_no_info() {
        let tb = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let g = Tf::new(
            Poly::new(vec![1.0, 0.0]),
            Poly::new(vec![1.0, 3.0, 2.0]),
            tb,
            0.0,
        )
        .unwrap();
        let r = step(
            &g,
            &StepOptions {
                t_final: Some(10.0),
                ..StepOptions::default()
            },
        )
        .unwrap();
        assert!(!r.stable);
        assert_eq!(r.info, StepInfo::default());
        assert_eq!(r.y[..6], [0.0, 1.0, -2.0, 5.0, -10.0, 21.0]);
    }
}
