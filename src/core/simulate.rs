//! The response to a chosen input from initial conditions (docs/CONVENTIONS.md §5b).
//!
//! The output is the sum of a forced part (the input through `G`, behind its delay) and a
//! free part (the initial conditions), `Y = G U e^{-tau s} + T(s)/A(s)` (continuous) or
//! `Y = z^-N G U + P(z)/A(z)` (discrete), each computed exactly at the grid instants:
//!
//! * Continuous analytic inputs. Every input of the table is the output of a small linear
//!   generator `w' = S w`, `u = c_w w`, `w(0) = w_0` (a chain of integrators for `t^i/i!`,
//!   `S = [a]` for `e^{at}`, a rotation for `sin(wt + phi)`), so the forced response is
//!   `y(t) = [c, d c_w] e^{M (t - tau)} [0; w_0]` with `M = [[A, b c_w], [0, S]]` and
//!   `(A, b, c, d)` a balanced realisation of `G`: the inverse Laplace transform of the
//!   rational `G U` (the same function its partial fractions give, without their loss of
//!   accuracy at repeated poles, e.g. a ramp into an integrator), evaluated by one matrix
//!   exponential per grid step, `z_{k+1} = e^{M dt} z_k` (as the step response of
//!   `core::timeresp`). The impulse starts from `x(0+) = A b`; its Dirac part `A D delta(t - tau)`
//!   is reported apart (`output_impulse`). A delay shifts exactly, the first instant after
//!   it starting from `e^{M s_0}`.
//! * Continuous `samples`: the exact response to the held input through that hold's exact
//!   equivalent (`core::discretize`, fractional delay included) and the difference equation.
//!   `zoh`: `(1 - z^-1) Z_theta{G/s}` on the values. `foh` (linear interpolation between the
//!   instants, `u = 0` before 0): the triangle-hold equivalent on `v_k = u_k - u_0` (for which
//!   the triangle hold is causal, `v_0 = 0`) plus `u_0` times the exact step response.
//! * Continuous free part: the initial-conditions polynomial
//!   `T(s) = sum_{k=1}^{n} a_k sum_{j=0}^{k-1} s^{k-1-j} y^(j)(0-)` (`A(s) = sum a_k s^k`),
//!   and `y_free` the impulse response of the strictly proper `T/A`; from a state,
//!   `y_free = c e^{A t} x_0` of the given realisation.
//! * Discrete: the difference equation of §4b run from the past outputs
//!   ([`crate::core::timeresp::discrete_response_from`]); from a state, `y_free[k] = c A^k x_0`.
//! * `final_value`: the final value theorem on the rational `Y` (its parts summed over a
//!   common denominator when there is no continuous delay): after cancelling numerator
//!   and denominator roots within the boundary tolerance of §4b, every pole strictly stable
//!   but at most a simple one at `s = 0` / `z = 1`; then `lim (x - x0) Y(x)` from the Taylor
//!   coefficient of the numerator at `x0` and the known denominator roots. Otherwise `None`.

use crate::core::discretize::{Method, c2d};
use crate::core::linalg::{self, Mat};
use crate::core::poly::Poly;
use crate::core::roots::roots;
use crate::core::system::BOUNDARY_TOL;
use crate::core::system::convert::{realize, ss_to_tf};
use crate::core::system::{SampleTime, Ss, Tf, Timebase};
use crate::core::timeresp::{discrete_response, discrete_response_from, strictly_stable};
use crate::core::{C64, CoreError};

/// How a continuous system's input moves between given samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// Linear interpolation between the instants (first-order hold).
    Foh,
    /// Constant from one instant to the next (zero-order hold).
    Zoh,
}

/// The input signal (docs/CONVENTIONS.md §5b table), before its amplitude.
#[derive(Clone, Copy, Debug)]
pub enum Signal<'a> {
    /// Continuous: the Dirac `delta(t)`. Discrete: the unit sample `delta[k]`, or
    /// `delta[k]/T` with `unit_area`.
    Impulse {
        /// Discrete only: a pulse of unit area (`1/T` at k = 0), as MATLAB.
        unit_area: bool,
    },
    /// `t^i/i!` (0 = step, 1 = ramp, 2 = parabola).
    Monomial(u32),
    /// `e^{a t}` with the given rate `a`.
    Exponential(f64),
    /// `sin(w t + phi)`.
    Sine {
        /// `w` in rad/s, > 0.
        frequency: f64,
        /// `phi` in radians.
        phase: f64,
    },
    /// One value per grid instant (continuous: held between the instants).
    Samples {
        /// `u(t_k)`.
        values: &'a [f64],
        /// Continuous only.
        hold: Hold,
    },
}

/// An input: a signal times an amplitude (the samples are taken as given).
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// The signal.
    pub signal: Signal<'a>,
    /// The amplitude `A` (not applied to `Samples`).
    pub amplitude: f64,
}

/// Initial conditions (docs/CONVENTIONS.md §5b).
#[derive(Clone, Copy, Debug)]
pub enum Initial<'a> {
    /// All zero.
    Rest,
    /// Continuous `[y(0-), y'(0-), ...]`, discrete `[y[-1], y[-2], ...]` (missing ones 0;
    /// at most the order of the system).
    Output(&'a [f64]),
    /// The state `x(0)` of the realisation the system was given in.
    State {
        /// That realisation.
        ss: &'a Ss,
        /// `x(0)`, one value per state.
        x0: &'a [f64],
    },
}

/// A simulated response.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// The instants `t_k`.
    pub t: Vec<f64>,
    /// `y(t_k)` (the Dirac part of an impulse response left out).
    pub y: Vec<f64>,
    /// `u(t_k)`, the input before the delay (0 for a continuous impulse).
    pub u: Vec<f64>,
    /// `A D` for a continuous impulse (the weight of `delta(t - tau)` in y), else 0.
    pub output_impulse: f64,
    /// `lim y(t)` when it exists (never for `Samples`).
    pub final_value: Option<f64>,
    /// Every pole of G strictly stable.
    pub stable: bool,
}

/// The response of `g` to `input` from `initial` at `t_k = k dt` (discrete: `k T`, `dt`
/// ignored), `k < count` (module documentation).
///
/// Errors: an improper system, a `Samples` input whose length is not `count`, initial
/// outputs beyond the order, a state of the wrong size, a response that overflows.
pub fn simulate(
    g: &Tf,
    input: &Input,
    initial: &Initial,
    dt: f64,
    count: usize,
) -> Result<Simulation, CoreError> {
    if !g.is_proper() {
        return Err(CoreError::invalid(format!(
            "the system is improper (numerator degree {} > denominator degree {}); its response contains impulses and derivatives of the input",
            g.num().degree(),
            g.den().degree()
        )));
    }
    check_initial(g, initial)?;
    if let Signal::Samples { values, .. } = input.signal
        && values.len() != count
    {
        return Err(CoreError::invalid(format!(
            "{} input values for a grid of {count} instants",
            values.len()
        ))
        .at("input")
        .member("values"));
    }
    let tb = g.timebase();
    let step = match tb {
        Timebase::Discrete(ts) => ts.get(),
        Timebase::Continuous => dt,
    };
    let t: Vec<f64> = (0..count).map(|k| k as f64 * step).collect();
    let u = input_samples(input, &t, tb);
    if u.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::not_computable(
            "the input overflows over this horizon; shorten t_final",
        )
        .at("input"));
    }
    crate::core::budget::charge(
        (count * (g.num().coeffs().len() + g.den().coeffs().len())) as u64,
    )?;
    let mut output_impulse = 0.0;
    let y = match tb {
        Timebase::Discrete(_) => {
            let past = match initial {
                Initial::Output(p) => *p,
                _ => &[],
            };
            let mut y = discrete_response_from(g, &u, past);
            if let Initial::State { ss, x0 } = initial {
                add(&mut y, &state_powers(ss, x0, count));
            }
            y
        }
        Timebase::Continuous => {
            if let Signal::Impulse { .. } = input.signal {
                output_impulse = input.amplitude * g.direct_term();
            }
            let mut y = continuous_forced(g, input, dt, count)?;
            match initial {
                Initial::Rest => {}
                Initial::Output(y0) => {
                    let t_poly = initial_polynomial(g.den(), y0);
                    if !t_poly.is_zero() {
                        let f = Tf::new(t_poly, g.den().clone(), Timebase::Continuous, 0.0)?;
                        let r = realize(&f)?;
                        let b: Vec<f64> = r.b.iter().copied().collect();
                        let c: Vec<f64> = r.c.iter().copied().collect();
                        add(&mut y, &exp_march(&r.a, &b, &c, 0.0, dt, count)?);
                    }
                }
                Initial::State { ss, x0 } => {
                    let c: Vec<f64> = ss.c.iter().copied().collect();
                    add(&mut y, &exp_march(&ss.a, x0, &c, 0.0, dt, count)?);
                }
            }
            y
        }
    };
    if y.iter().any(|v| !v.is_finite()) {
        return Err(CoreError::not_computable(
            "the response overflows over this horizon; shorten t_final",
        ));
    }
    let final_value = match input.signal {
        Signal::Samples { .. } => None,
        _ => final_value(g, input, initial)?,
    };
    Ok(Simulation {
        t,
        y,
        u,
        output_impulse,
        final_value,
        stable: strictly_stable(g)?,
    })
}

fn check_initial(g: &Tf, initial: &Initial) -> Result<(), CoreError> {
    match initial {
        Initial::Rest => Ok(()),
        Initial::Output(v) if v.len() > g.order() => Err(CoreError::invalid(format!(
            "{} initial output values for a system of order {}; give at most {}",
            v.len(),
            g.order(),
            g.order()
        ))
        .at("initial")
        .member("output")),
        Initial::Output(_) => Ok(()),
        Initial::State { ss, x0 } if x0.len() != ss.order() => Err(CoreError::invalid(format!(
            "{} state values for a realisation with {} states",
            x0.len(),
            ss.order()
        ))
        .at("initial")
        .member("state")),
        Initial::State { .. } => Ok(()),
    }
}

fn add(y: &mut [f64], v: &[f64]) {
    for (a, b) in y.iter_mut().zip(v) {
        *a += b;
    }
}

/// `t^i / i!`.
fn monomial(t: f64, i: u32) -> f64 {
    (1..=i).fold(1.0, |acc, j| acc * t / j as f64)
}

/// `u(t_k)` of the table of docs/CONVENTIONS.md §5b (before the delay).
fn input_samples(input: &Input, t: &[f64], tb: Timebase) -> Vec<f64> {
    let a = input.amplitude;
    match input.signal {
        Signal::Impulse { unit_area } => {
            let mut u = vec![0.0; t.len()];
            if let (Timebase::Discrete(ts), Some(first)) = (tb, u.first_mut()) {
                *first = if unit_area { a / ts.get() } else { a };
            }
            u
        }
        Signal::Monomial(i) => t.iter().map(|&t| a * monomial(t, i)).collect(),
        Signal::Exponential(r) => t.iter().map(|&t| a * (r * t).exp()).collect(),
        Signal::Sine { frequency, phase } => sine_samples(a, frequency, phase, t),
        Signal::Samples { values, .. } => values.to_vec(),
    }
}

/// `A sin(w t_k + phi)` on the uniform grid `t`: exact `sin`/`cos` every 16th instant and
/// the rotation by `w dt` in between (the angle-addition formulas; at most 15 rotations,
/// an error below 1e-14 |A|), a third of the cost of a `sin` per instant.
fn sine_samples(a: f64, w: f64, phase: f64, t: &[f64]) -> Vec<f64> {
    let dt = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
    let (sd, cd) = (w * dt).sin_cos();
    let mut u = Vec::with_capacity(t.len());
    let (mut s, mut c) = (0.0, 0.0);
    for (k, &tk) in t.iter().enumerate() {
        if k % 16 == 0 {
            (s, c) = (w * tk + phase).sin_cos();
        } else {
            (s, c) = (s * cd + c * sd, c * cd - s * sd);
        }
        u.push(a * s);
    }
    u
}

/// The generator of an analytic input: `(S, w_0, c_w)` with `u(t) = c_w e^{S t} w_0`,
/// amplitude included (`S` row-major, m×m). None for the impulse and for samples.
fn generator(input: &Input) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let a = input.amplitude;
    match input.signal {
        Signal::Monomial(i) => {
            // w = A [t^i/i!, t^(i-1)/(i-1)!, ..., 1]: w_j' = w_{j+1}
            let m = i as usize + 1;
            let mut s = vec![0.0; m * m];
            for j in 0..m - 1 {
                s[j * m + j + 1] = 1.0;
            }
            let mut w0 = vec![0.0; m];
            w0[m - 1] = a;
            let mut cw = vec![0.0; m];
            cw[0] = 1.0;
            Some((s, w0, cw))
        }
        Signal::Exponential(r) => Some((vec![r], vec![a], vec![1.0])),
        Signal::Sine {
            frequency: w,
            phase,
        } => {
            // w = A [sin(wt + phi), cos(wt + phi)]
            Some((
                vec![0.0, w, -w, 0.0],
                vec![a * phase.sin(), a * phase.cos()],
                vec![1.0, 0.0],
            ))
        }
        Signal::Impulse { .. } | Signal::Samples { .. } => None,
    }
}

/// The forced continuous response (delay included, the Dirac part of an impulse left out).
fn continuous_forced(g: &Tf, input: &Input, dt: f64, count: usize) -> Result<Vec<f64>, CoreError> {
    if let Signal::Samples { values, hold } = input.signal {
        return held_response(g, values, hold, dt);
    }
    let ss = realize(g)?;
    let n = ss.order();
    let b: Vec<f64> = ss.b.iter().copied().collect();
    let c: Vec<f64> = ss.c.iter().copied().collect();
    let Some((s, w0, cw)) = generator(input) else {
        // the impulse: x(0+) = A b
        let z0: Vec<f64> = b.iter().map(|v| v * input.amplitude).collect();
        return exp_march(&ss.a, &z0, &c, g.delay(), dt, count);
    };
    let m = w0.len();
    let dim = n + m;
    let mut big = Mat::zeros(dim, dim);
    for r in 0..n {
        for k in 0..n {
            big[(r, k)] = ss.a[(r, k)];
        }
        for j in 0..m {
            big[(r, n + j)] = b[r] * cw[j];
        }
    }
    for i in 0..m {
        for j in 0..m {
            big[(n + i, n + j)] = s[i * m + j];
        }
    }
    let mut z0 = vec![0.0; dim];
    z0[n..].copy_from_slice(&w0);
    let mut out = c;
    out.extend(cw.iter().map(|v| ss.d * v));
    exp_march(&big, &z0, &out, g.delay(), dt, count)
}

/// `y_k = c e^{M (t_k - tau)} z_0` at `t_k = k dt >= tau` (an instant within `1e-9 dt` of
/// `tau` counts as at it), 0 before: one exponential for the first instant after the delay,
/// then `z_{k+1} = e^{M dt} z_k`.
fn exp_march(
    m: &Mat,
    z0: &[f64],
    c: &[f64],
    tau: f64,
    dt: f64,
    count: usize,
) -> Result<Vec<f64>, CoreError> {
    let dim = z0.len();
    let mut y = vec![0.0; count];
    let k0 = (0..count)
        .find(|&k| k as f64 * dt >= tau - 1e-9 * dt)
        .unwrap_or(count);
    if k0 == count || dim == 0 {
        return Ok(y);
    }
    crate::core::budget::charge(((count - k0) * (dim * dim + dim)) as u64)?;
    let expm_at = |h: f64| {
        linalg::expm(&(m * h))
            .map_err(|_| CoreError::not_computable("e^{A dt} overflows; use a smaller dt"))
    };
    let mut z = z0.to_vec();
    let s0 = (k0 as f64 * dt - tau).max(0.0);
    if s0 > 0.0 {
        let e0 = expm_at(s0)?;
        z = (0..dim)
            .map(|i| (0..dim).map(|j| e0[(i, j)] * z0[j]).sum())
            .collect();
    }
    let e = expm_at(dt)?;
    let mut flat = vec![0.0; dim * dim];
    for i in 0..dim {
        for j in 0..dim {
            flat[i * dim + j] = e[(i, j)];
        }
    }
    let out = &mut y[k0..];
    match dim {
        1 => march::<1>(&flat, c, &z, out),
        2 => march::<2>(&flat, c, &z, out),
        3 => march::<3>(&flat, c, &z, out),
        4 => march::<4>(&flat, c, &z, out),
        5 => march::<5>(&flat, c, &z, out),
        6 => march::<6>(&flat, c, &z, out),
        7 => march::<7>(&flat, c, &z, out),
        8 => march::<8>(&flat, c, &z, out),
        9 => march::<9>(&flat, c, &z, out),
        10 => march::<10>(&flat, c, &z, out),
        _ => march_any(dim, &flat, c, z, out),
    }
    Ok(y)
}

/// `y_k = c z_k`, `z_{k+1} = E z_k` (E row-major) from `z_0` for a dimension known at
/// compile time (the state stays in registers; the same operations as [`march_any`]).
fn march<const D: usize>(e: &[f64], c: &[f64], z0: &[f64], y: &mut [f64]) {
    let mut p = [[0.0; D]; D];
    for (i, row) in p.iter_mut().enumerate() {
        row.copy_from_slice(&e[i * D..(i + 1) * D]);
    }
    let cc: [f64; D] = std::array::from_fn(|i| c[i]);
    let mut z: [f64; D] = std::array::from_fn(|i| z0[i]);
    let count = y.len();
    for (k, yk) in y.iter_mut().enumerate() {
        // sums start from their first term (as core::timeresp's march)
        let mut acc = cc[0] * z[0];
        for j in 1..D {
            acc += cc[j] * z[j];
        }
        *yk = acc;
        if k + 1 < count {
            let mut next = [0.0; D];
            for i in 0..D {
                let mut acc = p[i][0] * z[0];
                for j in 1..D {
                    acc += p[i][j] * z[j];
                }
                next[i] = acc;
            }
            z = next;
        }
    }
}

/// [`march`] for any dimension.
fn march_any(dim: usize, e: &[f64], c: &[f64], z0: Vec<f64>, y: &mut [f64]) {
    let mut z = z0;
    let mut next = vec![0.0; dim];
    let count = y.len();
    for (k, yk) in y.iter_mut().enumerate() {
        let mut acc = c[0] * z[0];
        for j in 1..dim {
            acc += c[j] * z[j];
        }
        *yk = acc;
        if k + 1 < count {
            for (i, out) in next.iter_mut().enumerate() {
                let row = &e[i * dim..(i + 1) * dim];
                let mut acc = row[0] * z[0];
                for j in 1..dim {
                    acc += row[j] * z[j];
                }
                *out = acc;
            }
            std::mem::swap(&mut z, &mut next);
        }
    }
}

/// The exact response to samples held (`Zoh`) or linearly interpolated (`Foh`) between the
/// instants `k dt`, delay included (module documentation).
fn held_response(g: &Tf, values: &[f64], hold: Hold, dt: f64) -> Result<Vec<f64>, CoreError> {
    let ts = SampleTime::new(dt)
        .ok_or_else(|| CoreError::invalid("dt must be a number > 0").at("dt"))?;
    match hold {
        Hold::Zoh => {
            let gd = c2d(g, ts, Method::Zoh)?.system;
            Ok(discrete_response(&gd, values))
        }
        Hold::Foh => {
            let gd = c2d(g, ts, Method::Foh)?.system;
            let u0 = values.first().copied().unwrap_or(0.0);
            let v: Vec<f64> = values.iter().map(|x| x - u0).collect();
            let mut y = discrete_response(&gd, &v);
            if u0 != 0.0 {
                let step = Input {
                    signal: Signal::Monomial(0),
                    amplitude: u0,
                };
                add(&mut y, &continuous_forced(g, &step, dt, values.len())?);
            }
            Ok(y)
        }
    }
}

/// `T(s) = sum_{k=1}^{n} a_k sum_{j=0}^{k-1} s^{k-1-j} y^(j)(0-)` for `A(s) = sum a_k s^k`
/// (docs/CONVENTIONS.md §5b, the lecture notes' initial-conditions polynomial), highest power first.
pub fn initial_polynomial(den: &Poly, y0: &[f64]) -> Poly {
    let d = den.coeffs();
    let n = d.len() - 1;
    // ascending: t[p] multiplies s^p
    let mut t = vec![0.0; n.max(1)];
    for k in 1..=n {
        let ak = d[n - k];
        for (j, &yj) in y0.iter().enumerate().take(k) {
            t[k - 1 - j] += ak * yj;
        }
    }
    t.reverse();
    Poly::new(t)
}

/// `P(z) = -sum_{i=1}^{n} a_i sum_{j=1}^{i} y[-j] z^{n-i+j}` for `A(z) = z^n + a_1 z^{n-1} + ...`:
/// the free response of the difference equation from the past outputs is `P(z)/A(z)`.
pub fn past_output_polynomial(den: &Poly, past: &[f64]) -> Poly {
    let a = den.coeffs();
    let n = a.len() - 1;
    // ascending: p[q] multiplies z^q, q <= n
    let mut p = vec![0.0; n + 1];
    for i in 1..=n {
        for j in 1..=i.min(past.len()) {
            p[n - i + j] -= a[i] * past[j - 1];
        }
    }
    p.reverse();
    Poly::new(p)
}

/// `c A^k x_0` for k < count.
fn state_powers(ss: &Ss, x0: &[f64], count: usize) -> Vec<f64> {
    let n = ss.order();
    let mut y = vec![0.0; count];
    if n == 0 {
        return y;
    }
    let mut x = x0.to_vec();
    let mut next = vec![0.0; n];
    for (k, yk) in y.iter_mut().enumerate() {
        *yk = (0..n).map(|i| ss.c[i] * x[i]).sum();
        if k + 1 < count {
            for (i, out) in next.iter_mut().enumerate() {
                *out = (0..n).map(|j| ss.a[(i, j)] * x[j]).sum();
            }
            std::mem::swap(&mut x, &mut next);
        }
    }
    y
}

// ------------------------------------------------------------------------------------
// final value
// ------------------------------------------------------------------------------------

/// A denominator factor with its roots.
type Factor = (Poly, Vec<C64>);

/// A rational function `num / prod(factors)`, each factor with its roots.
#[derive(Clone, Debug)]
struct Part {
    num: Poly,
    den: Vec<Factor>,
}

impl Part {
    fn den_poly(factors: &[&Factor]) -> Poly {
        factors
            .iter()
            .fold(Poly::constant(1.0), |acc, (p, _)| acc.mul(p))
    }

    /// `self + other` over the least common product of their factors (equal factors once).
    fn sum(&self, other: &Part) -> Part {
        let mut common = Vec::new();
        let mut only_b: Vec<&Factor> = other.den.iter().collect();
        let mut only_a = Vec::new();
        for f in &self.den {
            match only_b.iter().position(|g| g.0 == f.0) {
                Some(i) => {
                    common.push(f);
                    only_b.remove(i);
                }
                None => only_a.push(f),
            }
        }
        let na = self.num.mul(&Part::den_poly(&only_b));
        let nb = other.num.mul(&Part::den_poly(&only_a));
        let scale = na.max_abs().max(nb.max_abs());
        // what is left of an exact cancellation (seed: a zero of G excited by e^{ct}) is noise
        let raw = na.add(&nb).into_coeffs();
        let num = Poly::new(
            raw.into_iter()
                .map(|c| if c.abs() <= 1e-13 * scale { 0.0 } else { c })
                .collect::<Vec<_>>(),
        );
        let den = common
            .into_iter()
            .chain(only_a)
            .chain(only_b)
            .cloned()
            .collect();
        Part { num, den }
    }

    /// `lim (x - x0) Y(x)` at `x0 = 0` (continuous) / `1` (discrete) when `y` converges
    /// (module documentation), else None.
    fn limit(&self, tb: Timebase) -> Result<Option<f64>, CoreError> {
        if self.num.is_zero() {
            return Ok(Some(0.0));
        }
        let x0 = C64::new(tb.dc_point(), 0.0);
        let near = |a: C64, b: C64| (a - b).norm() <= BOUNDARY_TOL * b.norm().max(1.0);
        let zeros = roots(&self.num).map_err(|e| {
            CoreError::not_computable(format!("the roots of the response's numerator: {e}"))
        })?;
        let poles: Vec<C64> = self
            .den
            .iter()
            .flat_map(|(_, r)| r.iter().copied())
            .collect();
        let mut used = vec![false; zeros.len()];
        let mut at_dc = 0usize;
        for &p in &poles {
            if let Some(i) = (0..zeros.len()).find(|&i| !used[i] && near(zeros[i], p)) {
                used[i] = true;
                continue;
            }
            if near(p, x0) {
                at_dc += 1;
            } else if !tb.is_stable(p) {
                return Ok(None);
            }
        }
        match at_dc {
            0 => Ok(Some(0.0)),
            1 => {
                // (x - x0) Y = P~(x0) / (lead prod_{r not at x0} (x0 - r)), P = (x - x0)^p P~
                let p = zeros.iter().filter(|&&z| near(z, x0)).count();
                let taylor = self.num.taylor_at(x0);
                let lead: f64 = self.den.iter().map(|(f, _)| f.leading()).product();
                let rest = poles
                    .iter()
                    .filter(|&&r| !near(r, x0))
                    .fold(C64::new(lead, 0.0), |acc, &r| acc * (x0 - r));
                let v = taylor.get(p).copied().unwrap_or_default() / rest;
                Ok(v.re.is_finite().then_some(v.re))
            }
            _ => Ok(None),
        }
    }
}

/// The input's transform `U = num / factor` (amplitude included; impulse: no factor).
fn input_transform(input: &Input, tb: Timebase) -> Option<(Poly, Option<Factor>)> {
    let a = input.amplitude;
    let pole_at = |x: f64, k: usize| -> Factor {
        (Poly::new(vec![1.0, -x]).pow(k), vec![C64::new(x, 0.0); k])
    };
    Some(match (input.signal, tb) {
        (Signal::Samples { .. }, _) => return None,
        (Signal::Impulse { unit_area }, Timebase::Discrete(ts)) => (
            Poly::constant(if unit_area { a / ts.get() } else { a }),
            None,
        ),
        (Signal::Impulse { .. }, Timebase::Continuous) => (Poly::constant(a), None),
        (Signal::Monomial(i), Timebase::Continuous) => {
            (Poly::constant(a), Some(pole_at(0.0, i as usize + 1)))
        }
        (Signal::Monomial(i), Timebase::Discrete(ts)) => {
            // Z{k^i} = E_i(z)/(z-1)^{i+1}: E_0 = z, E_{i+1} = z ((i+1) E_i - (z-1) E_i')
            let mut e = Poly::x();
            for j in 0..i {
                let d = e.derivative().mul(&Poly::new(vec![1.0, -1.0]));
                e = e.scale((j + 1) as f64).sub(&d).shift(1);
            }
            let k = a * monomial(ts.get(), i);
            (e.scale(k), Some(pole_at(1.0, i as usize + 1)))
        }
        (Signal::Exponential(r), Timebase::Continuous) => (Poly::constant(a), Some(pole_at(r, 1))),
        (Signal::Exponential(r), Timebase::Discrete(ts)) => (
            Poly::new(vec![a, 0.0]),
            Some(pole_at((r * ts.get()).exp(), 1)),
        ),
        (
            Signal::Sine {
                frequency: w,
                phase,
            },
            Timebase::Continuous,
        ) => (
            Poly::new(vec![a * phase.sin(), a * w * phase.cos()]),
            Some((
                Poly::new(vec![1.0, 0.0, w * w]),
                vec![C64::new(0.0, w), C64::new(0.0, -w)],
            )),
        ),
        (
            Signal::Sine {
                frequency: w,
                phase,
            },
            Timebase::Discrete(ts),
        ) => {
            let wt = w * ts.get();
            let p = C64::from_polar(1.0, wt);
            (
                Poly::new(vec![a * phase.sin(), a * (wt - phase).sin(), 0.0]),
                Some((
                    Poly::new(vec![1.0, -2.0 * wt.cos(), 1.0]),
                    vec![p, p.conj()],
                )),
            )
        }
    })
}

/// docs/CONVENTIONS.md §5b `final_value` (module documentation).
fn final_value(g: &Tf, input: &Input, initial: &Initial) -> Result<Option<f64>, CoreError> {
    let tb = g.timebase();
    let discrete = tb.is_discrete();
    let Some((un, uf)) = input_transform(input, tb) else {
        return Ok(None);
    };
    let mut den = vec![(g.den().clone(), g.poles()?)];
    den.extend(uf);
    let n_delay = g.delay_samples();
    if n_delay > 0 {
        den.push((Poly::monomial(n_delay), vec![C64::new(0.0, 0.0); n_delay]));
    }
    let forced = Part {
        num: g.num().mul(&un),
        den,
    };
    let free = match initial {
        Initial::Rest => None,
        Initial::Output(v) => Some(Part {
            num: if discrete {
                past_output_polynomial(g.den(), v)
            } else {
                initial_polynomial(g.den(), v)
            },
            den: vec![(g.den().clone(), g.poles()?)],
        }),
        Initial::State { ss, x0 } => {
            // c (xI - A)^-1 x0 (discrete: times z)
            let f = ss_to_tf(
                &Ss {
                    a: ss.a.clone(),
                    b: nalgebra::DVector::from_column_slice(x0),
                    c: ss.c.clone(),
                    d: 0.0,
                },
                tb,
                0.0,
            )?;
            Some(Part {
                num: if discrete {
                    f.num().shift(1)
                } else {
                    f.num().clone()
                },
                den: vec![(f.den().clone(), f.poles()?)],
            })
        }
    };
    let Some(free) = free else {
        return forced.limit(tb);
    };
    if !discrete && g.delay() > 0.0 {
        // e^{-tau s} G U + T/A is not rational: the limits of the parts add
        return Ok(match (forced.limit(tb)?, free.limit(tb)?) {
            (Some(a), Some(b)) => Some(a + b),
            _ => None,
        });
    }
    forced.sum(&free).limit(tb)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctf(num: &[f64], den: &[f64], delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Continuous,
            delay,
        )
        .unwrap()
    }

    fn dtf(num: &[f64], den: &[f64], ts: f64, delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Discrete(SampleTime::new(ts).unwrap()),
            delay,
        )
        .unwrap()
    }

    fn inp(signal: Signal, amplitude: f64) -> Input {
        Input { signal, amplitude }
    }

    fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
        (a - b).abs() <= abs + rel * b.abs()
    }

    fn assert_samples(got: &[f64], want: impl Fn(usize) -> f64, rel: f64, abs: f64) {
        for (k, &g) in got.iter().enumerate() {
            let w = want(k);
            assert!(close(g, w, rel, abs), "k = {k}: {g} vs {w}");
        }
    }

    const STEP: Signal<'static> = Signal::Monomial(0);

    #[test]
    fn first_order_continuous_every_input_with_initial_output() {
        // y' + a y = b u, y(0-) = y0: y = y0 e^{-at} + b (e^{-a .} * u)(t)
        let (a, b, y0, amp) = (2.0, 3.0, -1.0, 1.5);
        let g = ctf(&[b], &[1.0, a], 0.0);
        let (dt, n) = (0.01, 301);
        let free = |t: f64| y0 * (-a * t).exp();
        type Case = (Signal<'static>, Box<dyn Fn(f64) -> f64>, Option<f64>);
        let cases: Vec<Case> = vec![
            (
                Signal::Impulse { unit_area: false },
                Box::new(move |t| amp * b * (-a * t).exp()),
                Some(0.0),
            ),
            (
                STEP,
                Box::new(move |t| amp * b / a * (1.0 - (-a * t).exp())),
                Some(amp * b / a),
            ),
            (
                Signal::Monomial(1),
                Box::new(move |t| amp * b / a * (t - (1.0 - (-a * t).exp()) / a)),
                None,
            ),
            (
                Signal::Monomial(2),
                Box::new(move |t| {
                    amp * b / a * (t * t / 2.0 - t / a + (1.0 - (-a * t).exp()) / (a * a))
                }),
                None,
            ),
            (
                Signal::Exponential(-0.5),
                // b (e^{-0.5 t} - e^{-a t}) / (a - 0.5)
                Box::new(move |t| amp * b * ((-0.5 * t).exp() - (-a * t).exp()) / (a - 0.5)),
                Some(0.0),
            ),
        ];
        for (sig, want, fv) in cases {
            let r = simulate(&g, &inp(sig, amp), &Initial::Output(&[y0]), dt, n).unwrap();
            assert_samples(
                &r.y,
                |k| want(k as f64 * dt) + free(k as f64 * dt),
                1e-12,
                1e-13,
            );
            match (r.final_value, fv) {
                (Some(x), Some(w)) => {
                    assert!(close(x, w + 0.0, 1e-12, 1e-14), "{sig:?}: {x} vs {w}")
                }
                (x, w) => assert_eq!(x, w, "{sig:?}"),
            }
            assert!(r.stable);
        }
    }

    #[test]
    fn sine_reaches_the_sinusoidal_steady_state() {
        // |G(jw)| A sin(w t + phi + arg G(jw)) once the transient e^{-t}, e^{-2t} has died
        let g = ctf(&[2.0, 1.0], &[1.0, 3.0, 2.0], 0.0);
        let (w, phi, amp) = (3.0, 0.4, 2.0);
        let r = simulate(
            &g,
            &inp(
                Signal::Sine {
                    frequency: w,
                    phase: phi,
                },
                amp,
            ),
            &Initial::Rest,
            0.01,
            4001,
        )
        .unwrap();
        let gj = g.freq_response(w);
        for k in 3000..4001 {
            let t = k as f64 * 0.01;
            let want = amp * gj.norm() * (w * t + phi + gj.arg()).sin();
            assert!((r.y[k] - want).abs() < 1e-11, "{t}: {} vs {want}", r.y[k]);
        }
        assert_eq!(r.final_value, None);
        assert!((r.u[7] - amp * (w * 0.07 + phi).sin()).abs() < 1e-15);
    }

    #[test]
    fn monomial_is_the_step_of_repeated_integrals() {
        // G t^k/k! = (G / s^k) 1(t): the step response of G with k integrators more
        let g = ctf(&[1.0, 2.0], &[1.0, 2.0, 5.0], 0.35);
        for k in 1..5u32 {
            let mut den = g.den().clone();
            for _ in 0..k {
                den = den.shift(1);
            }
            let gk = Tf::new(g.num().clone(), den, Timebase::Continuous, 0.35).unwrap();
            let a = simulate(
                &g,
                &inp(Signal::Monomial(k), 1.0),
                &Initial::Rest,
                0.02,
                300,
            )
            .unwrap();
            let b = simulate(&gk, &inp(STEP, 1.0), &Initial::Rest, 0.02, 300).unwrap();
            let scale = b.y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            assert_samples(&a.y, |i| b.y[i], 0.0, 1e-11 * scale);
        }
    }

    #[test]
    fn impulse_is_the_derivative_of_the_step() {
        // strictly proper: d/dt step = impulse; compare central differences at O(h^2)
        let g = ctf(&[4.0, 1.0], &[1.0, 2.0, 6.0, 3.0], 0.0);
        let h = 1e-4;
        let n = 40001;
        let st = simulate(&g, &inp(STEP, 1.0), &Initial::Rest, h, n).unwrap();
        let im = simulate(
            &g,
            &inp(Signal::Impulse { unit_area: false }, 1.0),
            &Initial::Rest,
            h,
            n,
        )
        .unwrap();
        for k in (1..n - 1).step_by(97) {
            let d = (st.y[k + 1] - st.y[k - 1]) / (2.0 * h);
            assert!((d - im.y[k]).abs() < 1e-6, "{k}: {d} vs {}", im.y[k]);
        }
        assert_eq!(im.output_impulse, 0.0);
    }

    #[test]
    fn biproper_impulse_reports_its_dirac_part() {
        // (s + 3)/(s + 1) = 1 + 2/(s + 1): A delta(t - tau) + 2 A e^{-(t - tau)}
        let g = ctf(&[1.0, 3.0], &[1.0, 1.0], 0.25);
        let r = simulate(
            &g,
            &inp(Signal::Impulse { unit_area: false }, 2.0),
            &Initial::Rest,
            0.05,
            60,
        )
        .unwrap();
        assert_eq!(r.output_impulse, 2.0);
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 * 0.05 - 0.25;
                if t < -1e-12 {
                    0.0
                } else {
                    4.0 * (-t.max(0.0)).exp()
                }
            },
            1e-12,
            1e-14,
        );
        assert!(r.u.iter().all(|&v| v == 0.0));
        assert_eq!(r.final_value, Some(0.0));
    }

    #[test]
    fn superposition_of_inputs_and_initial_conditions() {
        // samples of 2 - 0.5 t (linear: foh is exact) = 2 step - 0.5 ramp; with y0 on top
        let g = ctf(&[1.0, -1.0, 4.0], &[1.0, 2.5, 3.0, 1.2], 0.13);
        let (dt, n) = (0.05, 200);
        let values: Vec<f64> = (0..n).map(|k| 2.0 - 0.5 * k as f64 * dt).collect();
        let y0 = [0.5, -1.0, 2.0];
        let lin = simulate(
            &g,
            &inp(
                Signal::Samples {
                    values: &values,
                    hold: Hold::Foh,
                },
                1.0,
            ),
            &Initial::Output(&y0),
            dt,
            n,
        )
        .unwrap();
        let s = simulate(&g, &inp(STEP, 2.0), &Initial::Rest, dt, n).unwrap();
        let r = simulate(&g, &inp(Signal::Monomial(1), -0.5), &Initial::Rest, dt, n).unwrap();
        let free = simulate(&g, &inp(STEP, 0.0), &Initial::Output(&y0), dt, n).unwrap();
        // the difference equation of the foh equivalent against three exponential marches
        assert_samples(&lin.y, |k| s.y[k] + r.y[k] + free.y[k], 1e-9, 1e-10);
        assert_eq!(lin.final_value, None);
        // the free response starts at y(0-), y'(0-) = -1
        assert!((free.y[0] - 0.5).abs() < 1e-14);
        assert!(((free.y[1] - free.y[0]) / dt + 1.0).abs() < 0.1);
        // a held constant is a delayed step (zoh and foh)
        for hold in [Hold::Zoh, Hold::Foh] {
            let ones = vec![1.5; n];
            let c = simulate(
                &g,
                &inp(
                    Signal::Samples {
                        values: &ones,
                        hold,
                    },
                    1.0,
                ),
                &Initial::Rest,
                dt,
                n,
            )
            .unwrap();
            let st = simulate(&g, &inp(STEP, 1.5), &Initial::Rest, dt, n).unwrap();
            assert_samples(&c.y, |k| st.y[k], 1e-9, 1e-12);
        }
    }

    #[test]
    fn zoh_samples_match_the_piecewise_constant_closed_form() {
        // 1/(s+1), u = 1 on [0, 1), -1 on [1, 2), 0 after, delay 0.25
        let g = ctf(&[1.0], &[1.0, 1.0], 0.25);
        let dt = 1.0;
        let values = [1.0, -1.0, 0.0, 0.0, 0.0];
        let r = simulate(
            &g,
            &inp(
                Signal::Samples {
                    values: &values,
                    hold: Hold::Zoh,
                },
                1.0,
            ),
            &Initial::Rest,
            dt,
            5,
        )
        .unwrap();
        let s = |t: f64| if t > 0.0 { 1.0 - (-t).exp() } else { 0.0 };
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 - 0.25;
                s(t) - 2.0 * s(t - 1.0) + s(t - 2.0)
            },
            1e-12,
            1e-14,
        );
    }

    #[test]
    fn initial_state_of_a_state_space_system() {
        // x' = [[0, 1], [-2, -3]] x + [0; 1] u, y = [1, 0] x: with x0 = [1, 0], u = 0:
        // y = 2 e^{-t} - e^{-2t}
        let ss = Ss {
            a: Mat::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]),
            b: nalgebra::DVector::from_vec(vec![0.0, 1.0]),
            c: nalgebra::DVector::from_vec(vec![1.0, 0.0]),
            d: 0.0,
        };
        let g = ss_to_tf(&ss, Timebase::Continuous, 0.0).unwrap();
        let x0 = [1.0, 0.0];
        let r = simulate(
            &g,
            &inp(STEP, 0.0),
            &Initial::State { ss: &ss, x0: &x0 },
            0.01,
            500,
        )
        .unwrap();
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 * 0.01;
                2.0 * (-t).exp() - (-2.0 * t).exp()
            },
            1e-12,
            1e-14,
        );
        assert_eq!(r.final_value, Some(0.0));
        // the same as initial outputs y(0) = 1, y'(0) = 0
        let o = simulate(
            &g,
            &inp(STEP, 0.0),
            &Initial::Output(&[1.0, 0.0]),
            0.01,
            500,
        )
        .unwrap();
        assert_samples(&o.y, |k| r.y[k], 1e-12, 1e-14);
        // discrete: x[k+1] = A x[k], y = c A^k x0
        let ad = Ss {
            a: Mat::from_row_slice(2, 2, &[0.5, 1.0, 0.0, 0.25]),
            ..ss.clone()
        };
        let gd = ss_to_tf(&ad, Timebase::Discrete(SampleTime::new(0.1).unwrap()), 0.0).unwrap();
        let x0 = [2.0, 4.0];
        let r = simulate(
            &gd,
            &inp(STEP, 1.0),
            &Initial::State { ss: &ad, x0: &x0 },
            0.1,
            12,
        )
        .unwrap();
        // free: y[k] = 2 (0.5)^k + 4 * (0.5^k - 0.25^k)/(0.5 - 0.25); forced step from rest
        let rest = simulate(&gd, &inp(STEP, 1.0), &Initial::Rest, 0.1, 12).unwrap();
        assert_samples(
            &r.y,
            |k| {
                let k = k as i32;
                rest.y[k as usize]
                    + 2.0 * 0.5f64.powi(k)
                    + 16.0 * (0.5f64.powi(k) - 0.25f64.powi(k))
            },
            1e-13,
            1e-14,
        );
        // final value: G(1) = c (I - A)^-1 b = 1/((0.5)(0.75)) = 8/3, the free part vanishes
        assert!(close(r.final_value.unwrap(), 8.0 / 3.0, 1e-12, 0.0));
    }

    #[test]
    fn discrete_first_order_with_past_outputs() {
        // y(k+1) + a y(k) = b u(k), step: y(k) = b/(a+1) (1 - (-a)^k) + y(0) (-a)^k
        for (a, b, y0) in [(0.5, 1.0, 2.0), (-0.8, 0.3, -1.0), (0.2, 2.0, 0.0)] {
            let g = dtf(&[b], &[1.0, a], 0.5, 0.0);
            // y(0) = -a y[-1]
            let past = [-y0 / a];
            let r = simulate(&g, &inp(STEP, 1.0), &Initial::Output(&past), 0.0, 15).unwrap();
            assert_samples(
                &r.y,
                |k| b / (a + 1.0) * (1.0 - (-a).powi(k as i32)) + y0 * (-a).powi(k as i32),
                1e-13,
                1e-14,
            );
            assert!(close(r.final_value.unwrap(), b / (a + 1.0), 1e-13, 1e-15));
            assert_eq!(r.t[3], 1.5);
        }
    }

    #[test]
    fn discrete_inputs_and_their_transforms() {
        // every input through 0.5/(z - 0.6) with a delay of 2: the time samples by the
        // difference equation and the final value from the transform must agree with a
        // long run
        let g = dtf(&[0.5], &[1.0, -0.6], 0.2, 2.0);
        let past = [1.0];
        let n = 400;
        for (sig, amp) in [
            (Signal::Impulse { unit_area: false }, 1.0),
            (Signal::Impulse { unit_area: true }, 1.0),
            (STEP, -2.0),
            (Signal::Exponential(-1.0), 3.0),
            (Signal::Exponential(0.0), 3.0),
        ] {
            let r = simulate(&g, &inp(sig, amp), &Initial::Output(&past), 0.0, n).unwrap();
            let fv = r.final_value.unwrap();
            assert!(
                close(r.y[n - 1], fv, 1e-12, 1e-14),
                "{sig:?}: {} vs {fv}",
                r.y[n - 1]
            );
        }
        let unit = simulate(
            &g,
            &inp(Signal::Impulse { unit_area: true }, 1.0),
            &Initial::Rest,
            0.0,
            5,
        )
        .unwrap();
        assert_eq!(unit.u[0], 5.0);
        // input_delay = N + n - m = 3: y[3] = 0.5 * 5, then the pole 0.6
        assert_eq!(unit.y[..3], [0.0; 3]);
        assert!(close(unit.y[3], 2.5, 1e-15, 0.0));
        assert!(close(unit.y[4], 2.5 * 0.6, 1e-15, 0.0));
        // ramp, parabola and the sine grow or oscillate: no limit
        for sig in [
            Signal::Monomial(1),
            Signal::Monomial(3),
            Signal::Sine {
                frequency: 2.0,
                phase: 0.3,
            },
        ] {
            let r = simulate(&g, &inp(sig, 1.0), &Initial::Rest, 0.0, 50).unwrap();
            assert_eq!(r.final_value, None, "{sig:?}");
        }
        // monomial samples (kT)^i/i!
        let r = simulate(&g, &inp(Signal::Monomial(3), 2.0), &Initial::Rest, 0.0, 6).unwrap();
        assert!(close(r.u[5], 2.0 * 1.0f64.powi(3) / 6.0, 1e-15, 0.0));
    }

    #[test]
    fn discrete_monomial_transform_is_exact() {
        // G = (z - 1)^2 / z^2 on t^2/2 sampled: (1 - z^-1)^2 of the parabola is T^2 (after
        // two samples), a constant: final value T^2
        let t = 0.3;
        let g = dtf(&[1.0, -2.0, 1.0], &[1.0, 0.0, 0.0], t, 0.0);
        let r = simulate(&g, &inp(Signal::Monomial(2), 1.0), &Initial::Rest, 0.0, 10).unwrap();
        assert!(
            close(r.final_value.unwrap(), t * t, 1e-12, 0.0),
            "{:?}",
            r.final_value
        );
        assert!(close(r.y[9], t * t, 1e-12, 0.0));
    }

    #[test]
    fn final_value_cancels_an_excited_zero_and_an_unexcited_pole() {
        // the lecture notes' zero theorem: (s - 1)/(s + 2) on e^{t} with y(0-) = -1: y = 0
        let g = ctf(&[1.0, -1.0], &[1.0, 2.0], 0.0);
        let r = simulate(
            &g,
            &inp(Signal::Exponential(1.0), 1.0),
            &Initial::Output(&[-1.0]),
            0.01,
            401,
        )
        .unwrap();
        assert_eq!(r.final_value, Some(0.0));
        assert!(r.y.iter().all(|v| v.abs() < 1e-9));
        // an unstable plant held at rest by its initial condition: y' - y = u, u = 1, y(0) = -1
        let g = ctf(&[1.0], &[1.0, -1.0], 0.0);
        let r = simulate(&g, &inp(STEP, 1.0), &Initial::Output(&[-1.0]), 0.01, 101).unwrap();
        assert!(close(r.final_value.unwrap(), -1.0, 1e-12, 0.0));
        assert!(!r.stable);
        // unstable and excited: no limit
        let r = simulate(&g, &inp(STEP, 1.0), &Initial::Rest, 0.01, 101).unwrap();
        assert_eq!(r.final_value, None);
        // a marginal integrator on a step: no limit; on an impulse: the limit of the integral
        let g = ctf(&[2.0], &[1.0, 3.0, 0.0], 0.0);
        let r = simulate(&g, &inp(STEP, 1.0), &Initial::Rest, 0.01, 101).unwrap();
        assert_eq!(r.final_value, None);
        let r = simulate(
            &g,
            &inp(Signal::Impulse { unit_area: false }, 1.0),
            &Initial::Rest,
            0.01,
            101,
        )
        .unwrap();
        assert!(close(r.final_value.unwrap(), 2.0 / 3.0, 1e-12, 0.0));
    }

    #[test]
    fn step_input_is_the_step_response() {
        use crate::core::timeresp::{StepOptions, step};
        for g in [
            ctf(&[8.0, 18.0, 32.0], &[1.0, 6.0, 14.0, 24.0], 0.0),
            ctf(&[1.0, -2.0], &[1.0, 3.0, 20.0], 0.37),
            ctf(&[2.0, 1.0, 3.0], &[1.0, 1.0, 4.0], 0.0),
        ] {
            let o = StepOptions {
                t_final: Some(6.0),
                dt: Some(0.01),
                amplitude: 1.7,
                ..StepOptions::default()
            };
            let st = step(&g, &o).unwrap();
            let r = simulate(&g, &inp(STEP, 1.7), &Initial::Rest, 0.01, st.y.len()).unwrap();
            assert_eq!(r.t, st.t);
            for (a, b) in r.y.iter().zip(&st.y) {
                // the same realisation, exponential and march: bit for bit
                assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
            }
            assert!(close(
                r.final_value.unwrap(),
                1.7 * g.dc_gain().unwrap(),
                1e-14,
                0.0
            ));
        }
    }

    #[test]
    fn sine_samples_are_the_sine() {
        let t: Vec<f64> = (0..100_000).map(|k| k as f64 * 0.013).collect();
        let u = sine_samples(2.5, 7.3, 0.4, &t);
        // both sides round the angle w t (an ulp of it is 2e-16 w t)
        for (tk, uk) in t.iter().zip(&u) {
            let err = (uk - 2.5 * (7.3 * tk + 0.4).sin()).abs();
            assert!(err < 2.5 * 1e-14 * (1.0 + 7.3 * tk), "{tk}: {err}");
        }
    }

    #[test]
    fn resonances_are_exact() {
        // 1/(s + 1) on e^{-t}: y = t e^{-t} (a double pole of Y)
        let g = ctf(&[1.0], &[1.0, 1.0], 0.0);
        let r = simulate(
            &g,
            &inp(Signal::Exponential(-1.0), 1.0),
            &Initial::Rest,
            0.01,
            1001,
        )
        .unwrap();
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 * 0.01;
                t * (-t).exp()
            },
            1e-12,
            1e-15,
        );
        assert_eq!(r.final_value, Some(0.0));
        // 1/(s^2 + w^2) on sin(w t): y = (sin wt - w t cos wt) / (2 w^2), growing: no limit
        let w = 2.0;
        let g = ctf(&[1.0], &[1.0, 0.0, w * w], 0.0);
        let r = simulate(
            &g,
            &inp(
                Signal::Sine {
                    frequency: w,
                    phase: 0.0,
                },
                1.0,
            ),
            &Initial::Rest,
            0.01,
            2001,
        )
        .unwrap();
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 * 0.01;
                ((w * t).sin() - w * t * (w * t).cos()) / (2.0 * w * w)
            },
            1e-10,
            1e-13,
        );
        assert_eq!(r.final_value, None);
        assert!(!r.stable);
    }

    #[test]
    fn delayed_response_with_initial_output() {
        // y' + 2 y = 3 u(t - 0.5), y(0-) = -1, u = 1: y = -e^{-2t} + 1.5 (1 - e^{-2(t-0.5)}) after 0.5
        let g = ctf(&[3.0], &[1.0, 2.0], 0.5);
        let r = simulate(&g, &inp(STEP, 1.0), &Initial::Output(&[-1.0]), 0.01, 301).unwrap();
        assert_samples(
            &r.y,
            |k| {
                let t = k as f64 * 0.01;
                let forced = if t >= 0.5 - 1e-12 {
                    1.5 * (1.0 - (-2.0 * (t - 0.5)).exp())
                } else {
                    0.0
                };
                forced - (-2.0 * t).exp()
            },
            1e-12,
            1e-14,
        );
        assert!(close(r.final_value.unwrap(), 1.5, 1e-13, 0.0));
        // a delay longer than the horizon: the free response alone
        let g = ctf(&[3.0], &[1.0, 2.0], 50.0);
        let r = simulate(&g, &inp(STEP, 1.0), &Initial::Output(&[-1.0]), 0.01, 301).unwrap();
        assert_samples(&r.y, |k| -(-2.0 * k as f64 * 0.01).exp(), 1e-12, 1e-14);
    }

    #[test]
    fn discrete_sine_reaches_its_steady_state() {
        // |G(e^{jwT})| A sin(w kT + phi + arg G(e^{jwT}))
        let g = dtf(&[0.3, 0.1], &[1.0, -0.5, 0.06], 0.1, 1.0);
        let (w, phi) = (4.0, -0.7);
        let r = simulate(
            &g,
            &inp(
                Signal::Sine {
                    frequency: w,
                    phase: phi,
                },
                1.0,
            ),
            &Initial::Rest,
            0.0,
            300,
        )
        .unwrap();
        let gz = g.freq_response(w);
        for k in 200..300 {
            let want = gz.norm() * (w * k as f64 * 0.1 + phi + gz.arg()).sin();
            assert!((r.y[k] - want).abs() < 1e-13, "{k}: {} vs {want}", r.y[k]);
        }
    }

    #[test]
    fn initial_polynomials() {
        // A = s^2 + 3 s + 2: T = a2 (s y0 + y1) + a1 y0 = s y0 + y1 + 3 y0
        let t = initial_polynomial(&Poly::new(vec![1.0, 3.0, 2.0]), &[2.0, -1.0]);
        assert_eq!(t.coeffs(), &[2.0, 5.0]);
        let t = initial_polynomial(&Poly::new(vec![1.0, 3.0, 2.0]), &[2.0]);
        assert_eq!(t.coeffs(), &[2.0, 6.0]);
        // A = z^2 + a1 z + a2: P = -(a1 y[-1] z^2 + a2 (y[-1] z + y[-2] z^2))
        let p = past_output_polynomial(&Poly::new(vec![1.0, 0.4, -0.5]), &[1.0, 2.0]);
        assert_eq!(p.coeffs(), &[-(0.4 - 1.0), 0.5, 0.0]);
    }

    #[test]
    fn bad_initial_conditions_are_errors() {
        let g = ctf(&[1.0], &[1.0, 1.0], 0.0);
        let e = simulate(&g, &inp(STEP, 1.0), &Initial::Output(&[1.0, 2.0]), 0.1, 10).unwrap_err();
        assert_eq!((e.arg, e.member), (Some("initial"), Some("output")));
        let improper = ctf(&[1.0, 0.0, 0.0], &[1.0, 1.0], 0.0);
        assert!(simulate(&improper, &inp(STEP, 1.0), &Initial::Rest, 0.1, 10).is_err());
    }
}
