//! Interconnections: series, parallel, Padé approximants, minimal realisation and the
//! closed loop `Y/R = C P / (1 - sign C P H)` (docs/CONVENTIONS.md §3).
//!
//! * All-discrete loops: with `D~_X = D_X z^{N_X}` (every delay folded),
//!   `num = N_C N_P D~_H`, `den = D~_C D~_P D~_H - sign N_C N_P N_H`, delay 0; then the §1
//!   normalisation (monic, common z^k removed). No other cancellation (as MATLAB's `feedback`).
//! * Continuous loops: the same algebra in s. A delay inside the loop has no rational closed
//!   loop and is rejected, unless a Padé order is given (each delay is then replaced by its
//!   `[n/n]` Padé approximant).
//! * Hybrid loops (discrete controller D(z), continuous plant P(s) behind a hold): P is
//!   replaced by its exact hold equivalent `HG(z)` (zoh, or foh) at the controller's T,
//!   fractional delay included. A continuous sensor H(s) (sampler after the sensor) gives
//!   `Y/R = D HG / (1 - sign D HGH)` with `HGH` the hold equivalent of `P H`; the poles of P
//!   that HG and HGH share are kept once (their common denominator factor is divided out).

use crate::core::discretize::hold::{HoldKind, hold_equivalent};
use crate::core::discretize::split_delay;
use crate::core::poly::Poly;
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

fn check_same_timebase(a: &Tf, b: &Tf, what: &str) -> Result<(), CoreError> {
    if !a.timebase().same_as(b.timebase()) {
        let name = |t: Timebase| match t.ts() {
            None => "continuous".to_string(),
            Some(ts) => format!("discrete with ts = {ts} s"),
        };
        return Err(CoreError::invalid(format!(
            "{what}: the systems must share a timebase, but one is {} and the other {}",
            name(a.timebase()),
            name(b.timebase())
        )));
    }
    Ok(())
}

fn union_roots(a: Result<Vec<C64>, CoreError>, b: Result<Vec<C64>, CoreError>) -> Option<Vec<C64>> {
    match (a, b) {
        (Ok(mut x), Ok(y)) => {
            x.extend(y);
            Some(x)
        }
        _ => None,
    }
}

/// `a b`: delays add; poles and zeros are the unions of both (kept exactly).
pub fn series(a: &Tf, b: &Tf) -> Result<Tf, CoreError> {
    check_same_timebase(a, b, "series")?;
    let num = a.num().mul(b.num());
    let den = a.den().mul(b.den());
    let zeros = if num.is_zero() {
        Some(Vec::new())
    } else {
        union_roots(a.zeros(), b.zeros())
    };
    Tf::with_roots(
        num,
        den,
        a.timebase(),
        a.delay() + b.delay(),
        union_roots(a.poles(), b.poles()),
        zeros,
    )
}

/// `D~ = den z^N` and the numerator: the discrete delay folded into the denominator.
fn folded(x: &Tf) -> (Poly, Poly) {
    let n = x.delay_samples();
    (x.num().clone(), x.den().shift(n))
}

/// `a + b`. Discrete delays are folded when they differ; continuous ones must be equal.
pub fn parallel(a: &Tf, b: &Tf) -> Result<Tf, CoreError> {
    check_same_timebase(a, b, "parallel")?;
    if a.delay() == b.delay() {
        let num = a.num().mul(b.den()).add(&b.num().mul(a.den()));
        return Tf::new(num, a.den().mul(b.den()), a.timebase(), a.delay());
    }
    if !a.timebase().is_discrete() {
        return Err(CoreError::invalid(
            "parallel: continuous systems with different delays have no rational sum; approximate the delays with pade first",
        ));
    }
    let (na, da) = folded(a);
    let (nb, db) = folded(b);
    Tf::new(
        na.mul(&db).add(&nb.mul(&da)),
        da.mul(&db),
        a.timebase(),
        0.0,
    )
}

/// The `[n/n]` Padé approximant of `e^{-tau s}`: `sum_k c_k (-tau s)^k / sum_k c_k (tau s)^k`,
/// `c_k = (2n-k)! n! / ((2n)! k! (n-k)!)` (numerator, denominator; highest power first).
pub fn pade(tau: f64, order: usize) -> (Poly, Poly) {
    let n = order;
    let mut c = vec![1.0; n + 1];
    for k in 1..=n {
        // c_k / c_{k-1} = (n - k + 1) / (k (2n - k + 1))
        c[k] = c[k - 1] * (n - k + 1) as f64 / (k as f64 * (2 * n - k + 1) as f64);
    }
    let mut num = vec![0.0; n + 1];
    let mut den = vec![0.0; n + 1];
    for k in 0..=n {
        let tk = tau.powi(k as i32) * c[k];
        num[n - k] = if k % 2 == 1 { -tk } else { tk };
        den[n - k] = tk;
    }
    (Poly::new(num), Poly::new(den))
}

/// Replaces a continuous delay by its Padé approximant of the given order.
pub fn pade_system(x: &Tf, order: usize) -> Result<Tf, CoreError> {
    if x.timebase().is_discrete() || x.delay() == 0.0 || order == 0 {
        return Ok(x.clone());
    }
    let (pn, pd) = pade(x.delay(), order);
    Tf::new(x.num().mul(&pn), x.den().mul(&pd), x.timebase(), 0.0)
}

/// Minimal realisation: cancels every zero that lies within `tol max(1, |p|)` of a pole
/// (nearest first; conjugates cancel as pairs because both lists are conjugate-closed).
/// The zpk gain is kept.
pub fn minreal(x: &Tf, tol: f64) -> Result<Tf, CoreError> {
    let mut poles = x.poles()?;
    let mut zeros = x.zeros()?;
    let mut kept_zeros = Vec::new();
    zeros.sort_by(|a, b| a.im.total_cmp(&b.im));
    for z in zeros {
        let best = poles
            .iter()
            .enumerate()
            .map(|(i, p)| (i, (p - z).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d)) if d <= tol * poles[i].norm().max(1.0) => {
                poles.swap_remove(i);
            }
            _ => kept_zeros.push(z),
        }
    }
    // keep exact conjugate symmetry of the survivors
    let poles = crate::core::system::zpk::conjugate_closed(&poles).unwrap_or(poles);
    let kept_zeros = crate::core::system::zpk::conjugate_closed(&kept_zeros).unwrap_or(kept_zeros);
    let num = Poly::from_roots(&kept_zeros).scale(x.gain());
    let den = Poly::from_roots(&poles);
    Tf::with_roots(
        num,
        den,
        x.timebase(),
        x.delay(),
        Some(poles),
        Some(kept_zeros),
    )
}

/// The parts of a loop: `Y/R = C P / (1 - sign C P H)`.
#[derive(Clone, Debug)]
pub struct LoopSpec {
    /// Plant P (continuous or discrete).
    pub plant: Tf,
    /// Controller C in series before the plant (absent = 1).
    pub controller: Option<Tf>,
    /// Sensor H in the feedback path (absent = 1).
    pub sensor: Option<Tf>,
    /// -1 for negative feedback (the default), +1 for positive.
    pub sign: f64,
    /// The hold between a discrete controller and a continuous plant (zoh or foh).
    pub hold: HoldKind,
    /// Padé order for continuous delays inside a continuous loop (None = reject them).
    pub pade_order: Option<usize>,
}

/// Where a loop transfer is entered (docs/CONVENTIONS.md §3 "Loop transfers").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LoopInput {
    /// The reference r at the comparator.
    #[default]
    R,
    /// A disturbance w added at the plant input.
    W,
}

/// Which signal a loop transfer ends at (docs/CONVENTIONS.md §3 "Loop transfers").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LoopOutput {
    /// The plant output y.
    #[default]
    Y,
    /// The comparator output e = r + sign H y.
    E,
    /// The controller output u = C e.
    U,
}

/// A closed loop and what was computed along the way.
#[derive(Clone, Debug)]
pub struct LoopResult {
    /// The closed loop Y/R (or the loop transfer asked for).
    pub closed: Tf,
    /// The open loop C P H (for hybrid loops: D HGH, discrete).
    pub open_loop: Tf,
    /// Closed-loop poles.
    pub poles: Vec<C64>,
    /// Every closed-loop pole strictly stable.
    pub stable: bool,
    /// Whether the loop was hybrid (continuous plant behind a hold).
    pub hybrid: bool,
}

/// A loop with its parts on one timebase, as the closed-loop algebra uses them.
#[derive(Clone, Debug)]
pub enum LoopParts {
    /// Every part continuous (delays still attached; absent parts are 1).
    Continuous {
        /// Controller C.
        c: Tf,
        /// Plant P.
        p: Tf,
        /// Sensor H.
        h: Tf,
    },
    /// Every part discrete: either a discrete plant, or (`hybrid`) a continuous plant
    /// replaced by its hold equivalent HG with a discrete or absent sensor.
    Discrete {
        /// Controller C (D).
        c: Tf,
        /// Plant P (or HG).
        p: Tf,
        /// Sensor H.
        h: Tf,
        /// The plant is a hold equivalent.
        hybrid: bool,
    },
    /// Hybrid loop with a continuous sensor (sampler after the sensor).
    HybridSensor {
        /// Controller D.
        d: Tf,
        /// Hold equivalent of P.
        hg: Tf,
        /// Hold equivalent of P H.
        hgh: Tf,
    },
}

impl LoopParts {
    /// True when the plant is a hold equivalent (a hybrid loop).
    pub fn is_hybrid(&self) -> bool {
        match self {
            LoopParts::Continuous { .. } => false,
            LoopParts::Discrete { hybrid, .. } => *hybrid,
            LoopParts::HybridSensor { .. } => true,
        }
    }
}

/// Closes a loop: `Y/R` (see the module documentation).
pub fn feedback(spec: &LoopSpec) -> Result<LoopResult, CoreError> {
    loop_transfer(spec, LoopInput::R, LoopOutput::Y)
}

/// One of the six loop transfers of docs/CONVENTIONS.md §3: with `S = 1/(1 - sign C P H)`,
/// Y/R = C P S, E/R = S, U/R = C S, Y/W = P S, E/W = sign H P S, U/W = sign C H P S, each
/// one fraction over Y/R's denominator `den = D~_C D~_P D~_H - sign N_C N_P N_H` (delays
/// folded, no cancellation), numerators `N_C N_P D~_H`, `D~_C D~_P D~_H`, `N_C D~_P D~_H`,
/// `D~_C N_P D~_H`, `sign D~_C N_P N_H`, `sign N_C N_P N_H`. In a hybrid loop P is HG (a
/// continuous sensor: HGH in den) and `input` W is rejected: w enters the continuous plant
/// unsampled, so the W transfers are not pulse transfer functions.
pub fn loop_transfer(
    spec: &LoopSpec,
    input: LoopInput,
    output: LoopOutput,
) -> Result<LoopResult, CoreError> {
    let parts = loop_parts(spec)?;
    if input == LoopInput::W && parts.is_hybrid() {
        return Err(CoreError::invalid(
            "input 'w' is not available in a hybrid loop: the disturbance enters the continuous plant unsampled, so Y/W, E/W and U/W are not pulse transfer functions; use input 'r', or steady_state for the effect of a step disturbance",
        )
        .at("input"));
    }
    close_parts(&parts, spec.sign, spec.pade_order, input, output)
}

/// The loop's parts on one timebase (see [`LoopParts`]): checks the timebases (discrete
/// parts share T; no continuous controller before a discrete plant; no continuous sensor
/// around a discrete plant) and computes the hold equivalents of a hybrid loop.
pub fn loop_parts(spec: &LoopSpec) -> Result<LoopParts, CoreError> {
    let p = &spec.plant;
    let c = spec.controller.as_ref();
    let h = spec.sensor.as_ref();
    let any_discrete = c.is_some_and(|x| x.timebase().is_discrete())
        || h.is_some_and(|x| x.timebase().is_discrete())
        || p.timebase().is_discrete();
    if !any_discrete {
        let one = Tf::gain_only(1.0, Timebase::Continuous)?;
        return Ok(LoopParts::Continuous {
            c: c.cloned().unwrap_or_else(|| one.clone()),
            p: p.clone(),
            h: h.cloned().unwrap_or(one),
        });
    }
    // the loop's sample time: every discrete part must share it
    let mut tb: Option<Timebase> = None;
    for (name, part) in [("controller", c), ("plant", Some(p)), ("sensor", h)] {
        if let Some(x) = part.filter(|x| x.timebase().is_discrete()) {
            match tb {
                None => tb = Some(x.timebase()),
                Some(t) if t.same_as(x.timebase()) => {}
                Some(t) => {
                    return Err(CoreError::invalid(format!(
                        "the discrete parts must share one sample time, but the {name} has ts = {} s and another part ts = {} s",
                        x.ts().unwrap_or(0.0),
                        t.ts().unwrap_or(0.0)
                    ))
                    .at(name)
                    .member("ts"));
                }
            }
        }
    }
    let tb = tb.unwrap_or(Timebase::Continuous);
    let Timebase::Discrete(ts) = tb else {
        return Err(CoreError::invalid("internal: no discrete part"));
    };
    if c.is_some_and(|x| !x.timebase().is_discrete()) {
        return Err(CoreError::invalid(
            "a continuous controller cannot drive a loop with discrete parts; discretize the controller (c2d) or give a continuous plant and sensor",
        )
        .at("controller"));
    }
    let one = Tf::gain_only(1.0, tb)?;
    let d = c.cloned().unwrap_or_else(|| one.clone());
    if p.timebase().is_discrete() {
        if h.is_some_and(|x| !x.timebase().is_discrete()) {
            return Err(CoreError::invalid(
                "a continuous sensor cannot close a loop around a discrete plant; discretize the sensor (c2d)",
            )
            .at("sensor"));
        }
        return Ok(LoopParts::Discrete {
            c: d,
            p: p.clone(),
            h: h.cloned().unwrap_or(one),
            hybrid: false,
        });
    }
    // hybrid: continuous plant behind a hold
    if c.is_none() {
        return Err(CoreError::invalid(
            "a continuous plant in a loop with a discrete sensor needs a discrete controller (the hold sits after the controller)",
        )
        .at("controller"));
    }
    let t = ts.get();
    let hg =
        hold_equivalent(p, ts, spec.hold, split_delay(p.delay(), t)).map_err(|e| e.at("plant"))?;
    match h {
        Some(hx) if !hx.timebase().is_discrete() => {
            let ph = series(p, hx)?;
            let hgh = hold_equivalent(&ph, ts, spec.hold, split_delay(ph.delay(), t))
                .map_err(|e| e.at("sensor"))?;
            Ok(LoopParts::HybridSensor { d, hg, hgh })
        }
        _ => Ok(LoopParts::Discrete {
            c: d,
            p: hg,
            h: h.cloned().unwrap_or(one),
            hybrid: true,
        }),
    }
}

/// Closes a loop given by its parts (the algebra of [`loop_transfer`]; the W transfers of
/// a hybrid loop are the caller's to reject).
pub fn close_parts(
    parts: &LoopParts,
    sign: f64,
    pade_order: Option<usize>,
    input: LoopInput,
    output: LoopOutput,
) -> Result<LoopResult, CoreError> {
    match parts {
        LoopParts::Continuous { c, p, h } => {
            continuous_loop(c, p, h, sign, pade_order, input, output)
        }
        LoopParts::Discrete { c, p, h, hybrid } => {
            let (nc, dc) = folded(c);
            let (np, dp) = folded(p);
            let (nh, dh) = folded(h);
            let (num, den) = loop_algebra([&nc, &dc, &np, &dp, &nh, &dh], sign, input, output);
            let open_loop = series(&series(c, p)?, h)?;
            finish(num, den, p.timebase(), open_loop, *hybrid)
        }
        LoopParts::HybridSensor { d, hg, hgh } => hybrid_sensor_loop(d, hg, hgh, sign, output),
    }
}

/// The numerator and the common denominator of one loop transfer (docs/CONVENTIONS.md §3) from
/// `[N_C, D~_C, N_P, D~_P, N_H, D~_H]`.
fn loop_algebra(
    [nc, dc, np, dp, nh, dh]: [&Poly; 6],
    sign: f64,
    input: LoopInput,
    output: LoopOutput,
) -> (Poly, Poly) {
    let ncp = nc.mul(np);
    let den = dc.mul(dp).mul(dh).sub(&ncp.mul(nh).scale(sign));
    let num = match (input, output) {
        (LoopInput::R, LoopOutput::Y) => ncp.mul(dh),
        (LoopInput::R, LoopOutput::E) => dc.mul(dp).mul(dh),
        (LoopInput::R, LoopOutput::U) => nc.mul(dp).mul(dh),
        (LoopInput::W, LoopOutput::Y) => dc.mul(np).mul(dh),
        (LoopInput::W, LoopOutput::E) => dc.mul(np).mul(nh).scale(sign),
        (LoopInput::W, LoopOutput::U) => ncp.mul(nh).scale(sign),
    };
    (num, den)
}

fn finish(
    num: Poly,
    den: Poly,
    tb: Timebase,
    open_loop: Tf,
    hybrid: bool,
) -> Result<LoopResult, CoreError> {
    let closed = Tf::new(num, den, tb, 0.0)?;
    if !closed.is_finite() {
        return Err(CoreError::not_computable(
            "the closed-loop coefficients overflow",
        ));
    }
    let mut poles = closed.poles()?;
    crate::core::roots::sort_roots(&mut poles);
    let stable = poles.iter().all(|&p| tb.is_stable(p));
    Ok(LoopResult {
        closed,
        open_loop,
        poles,
        stable,
        hybrid,
    })
}

/// `Y/R = D HG / (1 - sign D HGH)`, with the factor HG and HGH share divided out; E/R and
/// U/R over the same denominator (`u1 D~_D d2` and `u1 N_D d2`).
fn hybrid_sensor_loop(
    d: &Tf,
    hg: &Tf,
    hgh: &Tf,
    sign: f64,
    output: LoopOutput,
) -> Result<LoopResult, CoreError> {
    let (nd, dd) = folded(d);
    let (n1, d1) = folded(hg);
    let (n2, d2) = folded(hgh);
    let (u1, u2) = split_common(&d1, &d2);
    let num = match output {
        LoopOutput::Y => nd.mul(&n1).mul(&u2),
        LoopOutput::E => u1.mul(&dd).mul(&d2),
        LoopOutput::U => u1.mul(&nd).mul(&d2),
    };
    let den = u1.mul(&dd.mul(&d2).sub(&nd.mul(&n2).scale(sign)));
    let open_loop = series(d, hgh)?;
    finish(num, den, hg.timebase(), open_loop, true)
}

/// For `d1 = G U1`, `d2 = G U2` with the largest common factor G found by z-power counting
/// and exact division: returns `(U1, U2)`.
fn split_common(d1: &Poly, d2: &Poly) -> (Poly, Poly) {
    let z1 = d1.trailing_zeros();
    let z2 = d2.trailing_zeros();
    let mut r1 = d1.clone();
    r1.drop_trailing(z1);
    let mut r2 = d2.clone();
    r2.drop_trailing(z2);
    let zc = z1.min(z2);
    let (q, r) = r2.div_rem(&r1);
    let scale = r2.max_abs().max(1.0);
    if r.max_abs() <= 1e-9 * scale {
        (Poly::monomial(z1 - zc), q.shift(z2 - zc))
    } else {
        let mut a = d1.clone();
        a.drop_trailing(zc);
        let mut b = d2.clone();
        b.drop_trailing(zc);
        (a, b)
    }
}

#[allow(clippy::too_many_arguments)]
fn continuous_loop(
    c: &Tf,
    p: &Tf,
    h: &Tf,
    sign: f64,
    pade_order: Option<usize>,
    input: LoopInput,
    output: LoopOutput,
) -> Result<LoopResult, CoreError> {
    for (name, x) in [("plant", p), ("controller", c), ("sensor", h)] {
        if x.delay() > 0.0 && pade_order.is_none() {
            return Err(CoreError::invalid(format!(
                "the {name} has a delay of {} s inside a continuous loop, which has no rational closed loop; discretize the loop first (a discrete controller, or c2d), or pass pade_order to approximate the delay",
                x.delay()
            ))
            .at(name)
            .member("delay"));
        }
    }
    let order = pade_order.unwrap_or(0);
    let p = pade_system(p, order)?;
    let c = pade_system(c, order)?;
    let h = pade_system(h, order)?;
    let (num, den) = loop_algebra(
        [c.num(), c.den(), p.num(), p.den(), h.num(), h.den()],
        sign,
        input,
        output,
    );
    let open_loop = series(&series(&c, &p)?, &h)?;
    finish(num, den, Timebase::Continuous, open_loop, false)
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

    #[test]
    fn unity_feedback_poles_are_roots_of_den_plus_num() {
        let g = ctf(&[2.0, 1.0], &[1.0, 3.0, 2.0, 0.0]);
        let spec = LoopSpec {
            plant: g,
            controller: None,
            sensor: None,
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let r = feedback(&spec).unwrap();
        assert_eq!(r.closed.den().coeffs(), &[1.0, 3.0, 4.0, 1.0]);
        assert_eq!(r.closed.num().coeffs(), &[2.0, 1.0]);
        assert!(r.stable);
    }

    #[test]
    fn pade_first_order() {
        let (n, d) = pade(2.0, 1);
        assert_eq!(n.coeffs(), &[-1.0, 1.0]);
        assert_eq!(d.coeffs(), &[1.0, 1.0]);
        let (n2, d2) = pade(1.0, 2);
        // (1 - s/2 + s^2/12)/(1 + s/2 + s^2/12)
        assert!(
            (n2.coeffs()[0] - 1.0 / 12.0).abs() < 1e-16 && (d2.coeffs()[1] - 0.5).abs() < 1e-16
        );
    }

    #[test]
    fn continuous_delay_in_loop_is_rejected_without_pade() {
        let g = ctf(&[1.0], &[1.0, 1.0]).with_delay(0.5).unwrap();
        let mut spec = LoopSpec {
            plant: g,
            controller: None,
            sensor: None,
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let e = feedback(&spec).unwrap_err();
        assert!(e.message.contains("pade_order"));
        spec.pade_order = Some(2);
        let r = feedback(&spec).unwrap();
        assert_eq!(r.closed.order(), 3);
    }

    #[test]
    fn mismatched_sample_times_name_both() {
        let d1 = Timebase::Discrete(SampleTime::new(0.1).unwrap());
        let d2 = Timebase::Discrete(SampleTime::new(0.2).unwrap());
        let p = Tf::new(Poly::constant(1.0), Poly::new(vec![1.0, -0.5]), d1, 0.0).unwrap();
        let c = Tf::new(Poly::constant(1.0), Poly::new(vec![1.0, -0.5]), d2, 0.0).unwrap();
        let spec = LoopSpec {
            plant: p,
            controller: Some(c),
            sensor: None,
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let e = feedback(&spec).unwrap_err();
        assert!(
            e.message.contains("0.1") && e.message.contains("0.2"),
            "{}",
            e.message
        );
    }

    fn close_coeffs(a: &[f64], b: &[f64], rel: f64) {
        let s = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= rel * s, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn six_loop_transfers_of_a_continuous_loop() {
        // C = 2/(s+3), P = 1/(s+1), H = 4/(s+5), negative feedback:
        // den = (s+3)(s+1)(s+5) + 8 = s^3 + 9s^2 + 23s + 23
        let spec = LoopSpec {
            plant: ctf(&[1.0], &[1.0, 1.0]),
            controller: Some(ctf(&[2.0], &[1.0, 3.0])),
            sensor: Some(ctf(&[4.0], &[1.0, 5.0])),
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let den = [1.0, 9.0, 23.0, 23.0];
        let cases: [(LoopInput, LoopOutput, Vec<f64>); 6] = [
            (LoopInput::R, LoopOutput::Y, vec![2.0, 10.0]), // N_C N_P D_H
            (LoopInput::R, LoopOutput::E, vec![1.0, 9.0, 23.0, 15.0]), // D_C D_P D_H
            (LoopInput::R, LoopOutput::U, vec![2.0, 12.0, 10.0]), // N_C D_P D_H
            (LoopInput::W, LoopOutput::Y, vec![1.0, 8.0, 15.0]), // D_C N_P D_H
            (LoopInput::W, LoopOutput::E, vec![-4.0, -12.0]), // sign D_C N_P N_H
            (LoopInput::W, LoopOutput::U, vec![-8.0]),      // sign N_C N_P N_H
        ];
        for (i, o, num) in cases {
            let r = loop_transfer(&spec, i, o).unwrap();
            close_coeffs(r.closed.num().coeffs(), &num, 1e-15);
            close_coeffs(r.closed.den().coeffs(), &den, 1e-15);
            assert!(r.stable);
            // the open loop stays C P H
            close_coeffs(r.open_loop.num().coeffs(), &[8.0], 1e-15);
        }
        // the sensitivity at s = 0: S(0) = 1/(1 + L(0)) = 15/23
        let s0 = loop_transfer(&spec, LoopInput::R, LoopOutput::E)
            .unwrap()
            .closed
            .dc_gain()
            .unwrap();
        assert!((s0 - 15.0 / 23.0).abs() < 1e-15);
    }

    #[test]
    fn discrete_loop_transfers_fold_delays() {
        // P = z^-1 0.5/(z-0.5), C = 2 (T = 1): D~_P = z(z-0.5), den = z^2 - 0.5z + 1
        let d = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let p = Tf::new(Poly::constant(0.5), Poly::new(vec![1.0, -0.5]), d, 1.0).unwrap();
        let c = Tf::new(Poly::constant(2.0), Poly::constant(1.0), d, 0.0).unwrap();
        let spec = LoopSpec {
            plant: p,
            controller: Some(c),
            sensor: None,
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let yw = loop_transfer(&spec, LoopInput::W, LoopOutput::Y).unwrap();
        close_coeffs(yw.closed.num().coeffs(), &[0.5], 1e-15);
        close_coeffs(yw.closed.den().coeffs(), &[1.0, -0.5, 1.0], 1e-15);
        assert_eq!(yw.closed.delay(), 0.0);
        assert!(!yw.stable); // |z|^2 = 1: on the unit circle
        let er = loop_transfer(&spec, LoopInput::R, LoopOutput::E).unwrap();
        close_coeffs(er.closed.num().coeffs(), &[1.0, -0.5, 0.0], 1e-15);
    }

    #[test]
    fn hybrid_loop_rejects_the_disturbance_input() {
        let d = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let spec = LoopSpec {
            plant: ctf(&[2.0], &[1.0, 4.0, 0.0]),
            controller: Some(
                Tf::new(
                    Poly::new(vec![1.5, -1.2]),
                    Poly::new(vec![1.0, -1.0]),
                    d,
                    0.0,
                )
                .unwrap(),
            ),
            sensor: None,
            sign: -1.0,
            hold: HoldKind::Zoh,
            pade_order: None,
        };
        let e = loop_transfer(&spec, LoopInput::W, LoopOutput::Y).unwrap_err();
        assert_eq!(e.arg, Some("input"));
        assert!(e.message.contains("unsampled"), "{}", e.message);
        // E/R = (z-1)^2 (z - e^-4) / (z^3 - 1.45238z^2 + 0.754213z - 0.154579) (§7)
        let er = loop_transfer(&spec, LoopInput::R, LoopOutput::E).unwrap();
        let a = (-4.0f64).exp();
        close_coeffs(
            er.closed.num().coeffs(),
            &[1.0, -(2.0 + a), 1.0 + 2.0 * a, -a],
            1e-14,
        );
        close_coeffs(
            er.closed.den().coeffs(),
            &[
                1.0,
                -1.4523814565970965,
                0.7542130204859699,
                -0.15457890972218355,
            ],
            1e-12,
        );
    }

    #[test]
    fn minreal_cancels_common_factor() {
        let g = ctf(&[1.0, 3.0], &[1.0, 4.0, 3.0]); // (s+3)/((s+1)(s+3))
        let m = minreal(&g, 1e-9).unwrap();
        assert_eq!(m.den().coeffs().len(), 2);
        assert!((m.den().coeffs()[1] - 1.0).abs() < 1e-12);
    }
}
