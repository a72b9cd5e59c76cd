//! Steady-state behaviour of a loop (docs/CONVENTIONS.md §5c): type, error constants, the
//! steady-state errors to the monomial references and the final value of the output under a
//! unit step disturbance at the plant input.
//!
//! The loop is the one of `feedback` (§3); L = C P H is its open loop exactly as
//! [`crate::core::interconnect::feedback`] returns it (hybrid: D HG H, or D HGH with a
//! continuous sensor). Every limit is taken at the DC point x0 (s = 0, discrete z = 1) in the
//! local variable `eps = s` (continuous) or `eps = (z - 1)/T` (discrete and hybrid), on
//! Laurent series in eps built from the parts:
//!
//! * a rational part `N/D`: Taylor coefficients of N and D at x0 (continuous: the
//!   coefficients read from the lowest power; discrete: repeated synthetic division by
//!   `(z - 1)`, the k-th coefficient times `T^k`), discrete delays folded (`N/(D z^N)`), a
//!   continuous delay as its Taylor series `e^{-tau s} = sum (-tau s)^k / k!` — so a delay
//!   counts exactly, with no Padé approximant;
//! * `q` = -(valuation of L) = poles minus zeros at x0, `type = max(q, 0)`;
//!   `kp = lim L`, `kv = lim eps L`, `ka = lim eps^2 L` (null when infinite, 0 when zero);
//! * `errors[i] = lim eps^{-i} (1 - T_yr)` for r_i (i = 0 step, 1 ramp, 2 parabola), the
//!   final value theorem on `E = (1 - T_yr) R_i` (continuous `R_i = 1/s^{i+1}`, discrete
//!   `Z{(kT)^i/i!}`, whose leading behaviour at z = 1 is `(z/(z-1)) (T/(z-1))^i`);
//! * `disturbance` = lim y for a unit step w at the plant input: continuous and discrete
//!   `lim Y/W` (§3's Y/W = P/(1 - sign C P H)); hybrid (w continuous, unsampled):
//!   `lim (z-1)/z Y(z)` with `Y = Z{P/s}/(1 - sign D HG H)` (H discrete or absent) or
//!   `Y = Z{P/s} + sign D HG Z{HP/s}/(1 - sign D HGH)` (H continuous). Since
//!   `(1 - z^{-1}) Z{X/s}` is the zoh equivalent of X (§2, delay included), `(z-1)/z Z{P/s}`
//!   is computed as the zoh equivalent of P (and of P H), whatever the loop's hold.
//!
//! Zero tests: each series coefficient carries the magnitude of the terms summed into it;
//! a coefficient within `ZERO_REL` of that magnitude is zero (the exact cancellations of the
//! loop algebra, e.g. `1 - H` for a sensor of unit DC gain, leave rounding residues only).
//!
//! Stability (`stable`): the closed-loop poles of `feedback` (strictly inside / left); a
//! continuous loop with a delay by the argument principle on `1 - sign L(s)` (the margins'
//! Nyquist count). When the loop is not stable no limit exists: every error and the
//! disturbance are null (the constants are still given).

use crate::core::CoreError;
use crate::core::discretize::hold::{HoldKind, hold_equivalent};
use crate::core::discretize::split_delay;
use crate::core::interconnect::{
    LoopInput, LoopOutput, LoopParts, LoopSpec, close_parts, loop_parts, series,
};
use crate::core::margins::nyquist_stable;
use crate::core::system::{Tf, Timebase};

/// A series coefficient `|c| <= ZERO_REL * magnitude` counts as zero.
pub const ZERO_REL: f64 = 1e-9;

/// Series terms kept first; a limit the first pass cannot decide is computed again with
/// `LONG_TERMS`.
const TERMS: usize = 16;
const LONG_TERMS: usize = 48;

/// The "precision" of an exactly zero series (far beyond any order used).
const EXACT_ZERO_ORDER: i64 = 1 << 40;

/// What `steady_state` reports.
#[derive(Clone, Debug)]
pub struct SteadyState {
    /// The open loop L = C P H (hybrid: D HG H or D HGH).
    pub open_loop: Tf,
    /// max(q, 0), q = poles minus zeros of L at s = 0 / z = 1.
    pub system_type: usize,
    /// Position constant (None = infinite).
    pub kp: Option<f64>,
    /// Velocity constant (None = infinite).
    pub kv: Option<f64>,
    /// Acceleration constant (None = infinite).
    pub ka: Option<f64>,
    /// Steady-state errors to the step, ramp and parabola (None = infinite or unstable).
    pub errors: [Option<f64>; 3],
    /// Final value of y under a unit step disturbance at the plant input (None = infinite
    /// or unstable).
    pub disturbance_step: Option<f64>,
    /// The closed loop is stable.
    pub stable: bool,
    /// The loop was hybrid.
    pub hybrid: bool,
}

/// A truncated Laurent series `sum_k c_k eps^{v+k}`, known up to `O(eps^{v + c.len()})`;
/// `m_k >= |c_k|` is the magnitude of the terms summed into `c_k`. Normalised: `c_0` is
/// not zero (or `c` is empty: zero to the known precision).
#[derive(Clone, Debug)]
struct Laurent {
    v: i64,
    c: Vec<f64>,
    m: Vec<f64>,
}

/// A limit: finite, infinite, or not decided by the terms kept.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Limit {
    Finite(f64),
    Infinite,
    Unknown,
}

impl Laurent {
    fn one(len: usize) -> Laurent {
        Laurent::from_low(&[1.0], &[1.0], len)
    }

    /// From coefficients lowest power first (beyond them exact zeros), `len` terms kept
    /// after the leading zeros.
    fn from_low(c: &[f64], m: &[f64], len: usize) -> Laurent {
        let k = c
            .iter()
            .zip(m)
            .position(|(c, m)| c.abs() > ZERO_REL * m)
            .unwrap_or(c.len());
        if k == c.len() {
            // exactly zero: zero to every order
            return Laurent {
                v: EXACT_ZERO_ORDER,
                c: Vec::new(),
                m: Vec::new(),
            };
        }
        let mut cc = vec![0.0; len];
        let mut mm = vec![0.0; len];
        let n = len.min(c.len() - k);
        cc[..n].copy_from_slice(&c[k..k + n]);
        mm[..n].copy_from_slice(&m[k..k + n]);
        Laurent {
            v: k as i64,
            c: cc,
            m: mm,
        }
    }

    fn precision(&self) -> i64 {
        self.v + self.c.len() as i64
    }

    fn normalised(mut self) -> Laurent {
        let k = self
            .c
            .iter()
            .zip(&self.m)
            .position(|(c, m)| c.abs() > ZERO_REL * m)
            .unwrap_or(self.c.len());
        self.c.drain(..k);
        self.m.drain(..k);
        self.v += k as i64;
        self
    }

    fn mul(&self, o: &Laurent) -> Laurent {
        let n = self.c.len().min(o.c.len());
        let mut c = vec![0.0; n];
        let mut m = vec![0.0; n];
        for k in 0..n {
            for i in 0..=k {
                c[k] += self.c[i] * o.c[k - i];
                m[k] += self.m[i] * o.m[k - i];
            }
        }
        Laurent {
            v: self.v + o.v,
            c,
            m,
        }
        .normalised()
    }

    /// `1/self`; None when self is zero to its precision.
    fn inv(&self) -> Option<Laurent> {
        let n = self.c.len();
        let b0 = *self.c.first()?;
        let mut q = vec![0.0; n];
        let mut m = vec![0.0; n];
        q[0] = 1.0 / b0;
        m[0] = self.m[0] / (b0 * b0);
        for k in 1..n {
            let mut s = 0.0;
            let mut sm = 0.0;
            for j in 1..=k {
                s += self.c[j] * q[k - j];
                sm += self.m[j] * m[k - j];
            }
            q[k] = -s / b0;
            m[k] = sm / b0.abs();
        }
        Some(Laurent {
            v: -self.v,
            c: q,
            m,
        })
    }

    fn div(&self, o: &Laurent) -> Option<Laurent> {
        Some(self.mul(&o.inv()?))
    }

    fn add(&self, o: &Laurent) -> Laurent {
        let v = self.v.min(o.v);
        let p = self.precision().min(o.precision());
        let n = (p - v).max(0) as usize;
        let mut c = vec![0.0; n];
        let mut m = vec![0.0; n];
        for x in [self, o] {
            for (j, (cj, mj)) in x.c.iter().zip(&x.m).enumerate() {
                let k = (x.v - v) as usize + j;
                if k < n {
                    c[k] += cj;
                    m[k] += mj;
                }
            }
        }
        Laurent { v, c, m }.normalised()
    }

    fn scale(&self, k: f64) -> Laurent {
        Laurent {
            v: self.v,
            c: self.c.iter().map(|c| c * k).collect(),
            m: self.m.iter().map(|m| m * k.abs()).collect(),
        }
        .normalised()
    }

    /// `lim_{eps -> 0} eps^{-i} self`.
    fn limit(&self, i: i64) -> Limit {
        match self.c.first() {
            None if self.precision() > i => Limit::Finite(0.0),
            None => Limit::Unknown,
            Some(&c0) => match self.v.cmp(&i) {
                std::cmp::Ordering::Greater => Limit::Finite(0.0),
                std::cmp::Ordering::Equal => Limit::Finite(c0),
                std::cmp::Ordering::Less => Limit::Infinite,
            },
        }
    }
}

/// Taylor coefficients of a real polynomial (highest power first) at x = 1, lowest power
/// first, with the magnitudes `sum_j binom(j, k) |a_j|` (repeated synthetic division by
/// `x - 1`), each times `t^k` (the variable `eps = (z - 1)/T`).
fn taylor_at_one(coeffs: &[f64], t: f64) -> (Vec<f64>, Vec<f64>) {
    let mut c = coeffs.to_vec();
    let mut a: Vec<f64> = coeffs.iter().map(|x| x.abs()).collect();
    let n = c.len();
    let mut out = Vec::with_capacity(n);
    let mut mag = Vec::with_capacity(n);
    let mut tk = 1.0;
    for k in 0..n {
        let len = n - k;
        for i in 1..len {
            c[i] += c[i - 1];
            a[i] += a[i - 1];
        }
        out.push(c[len - 1] * tk);
        mag.push(a[len - 1] * tk);
        tk *= t;
    }
    (out, mag)
}

/// The Laurent series of a part at the DC point, `len` terms (see the module docs).
fn part_series(x: &Tf, len: usize) -> Option<Laurent> {
    match x.timebase() {
        Timebase::Continuous => {
            let low = |p: &[f64]| -> (Vec<f64>, Vec<f64>) {
                let c: Vec<f64> = p.iter().rev().copied().collect();
                let m = c.iter().map(|v| v.abs()).collect();
                (c, m)
            };
            let (nc, nm) = low(x.num().coeffs());
            let (dc, dm) = low(x.den().coeffs());
            let mut s = Laurent::from_low(&nc, &nm, len).div(&Laurent::from_low(&dc, &dm, len))?;
            let tau = x.delay();
            if tau > 0.0 {
                // e^{-tau s} = sum (-tau)^k s^k / k!
                let mut e = Vec::with_capacity(len);
                let mut term = 1.0;
                for k in 0..len {
                    e.push(term);
                    term *= -tau / (k + 1) as f64;
                }
                let em: Vec<f64> = e.iter().map(|v| v.abs()).collect();
                s = s.mul(&Laurent::from_low(&e, &em, len));
            }
            Some(s)
        }
        Timebase::Discrete(ts) => {
            let t = ts.get();
            let (nc, nm) = taylor_at_one(x.num().coeffs(), t);
            let den = x.den().shift(x.delay_samples());
            let (dc, dm) = taylor_at_one(den.coeffs(), t);
            Laurent::from_low(&nc, &nm, len).div(&Laurent::from_low(&dc, &dm, len))
        }
    }
}

/// The limits of one loop at one series length.
struct Limits {
    q: Option<i64>,
    constants: [Limit; 3],
    errors: [Limit; 3],
    disturbance: Limit,
}

/// The parts the limits need, on the loop's timebase.
enum SeriesParts<'a> {
    /// Continuous or discrete: C, P, H.
    Plain { c: &'a Tf, p: &'a Tf, h: &'a Tf },
    /// Hybrid, H discrete or absent: D, HG (loop hold), H, HG_zoh.
    Hybrid {
        d: &'a Tf,
        hg: &'a Tf,
        h: &'a Tf,
        hg_zoh: &'a Tf,
    },
    /// Hybrid, H continuous: D, HG, HGH (loop hold), HG_zoh, HGH_zoh.
    HybridSensor {
        d: &'a Tf,
        hg: &'a Tf,
        hgh: &'a Tf,
        hg_zoh: &'a Tf,
        hgh_zoh: &'a Tf,
    },
}

fn limits_at(parts: &SeriesParts, sign: f64, len: usize) -> Option<Limits> {
    let one = Laurent::one(len);
    let s = |x: &Tf| part_series(x, len);
    // the series of a zoh equivalent that is the loop's own part (a zoh loop) is that part's
    let same_or = |x: &Tf, part: &Tf, series: &Laurent| {
        if std::ptr::eq(x, part) {
            Some(series.clone())
        } else {
            s(x)
        }
    };
    // T_yr = forward / (1 - sign L); disturbance numerator / (1 - sign L) (+ extra)
    let (l, ci, forward, dist) = match parts {
        SeriesParts::Plain { c, p, h } => {
            let (c, p, h) = (s(c)?, s(p)?, s(h)?);
            let cp = c.mul(&p);
            let l = cp.mul(&h);
            // 1/(1 - sign L), once for every quotient
            let ci = one.add(&l.scale(-sign)).inv()?;
            let dist = p.mul(&ci);
            (l, ci, cp, dist)
        }
        SeriesParts::Hybrid { d, hg, h, hg_zoh } => {
            let (ds, hgs, hs) = (s(d)?, s(hg)?, s(h)?);
            let z = same_or(hg_zoh, hg, &hgs)?;
            let dhg = ds.mul(&hgs);
            let l = dhg.mul(&hs);
            // 1/(1 - sign L), once for every quotient
            let ci = one.add(&l.scale(-sign)).inv()?;
            let dist = z.mul(&ci);
            (l, ci, dhg, dist)
        }
        SeriesParts::HybridSensor {
            d,
            hg,
            hgh,
            hg_zoh,
            hgh_zoh,
        } => {
            let (ds, hgs, hghs) = (s(d)?, s(hg)?, s(hgh)?);
            let z1 = same_or(hg_zoh, hg, &hgs)?;
            let z2 = same_or(hgh_zoh, hgh, &hghs)?;
            let dhg = ds.mul(&hgs);
            let l = ds.mul(&hghs);
            // 1/(1 - sign L), once for every quotient
            let ci = one.add(&l.scale(-sign)).inv()?;
            let dist = z1.add(&dhg.mul(&z2).scale(sign).mul(&ci));
            (l, ci, dhg, dist)
        }
    };
    let t_yr = forward.mul(&ci);
    let e = one.add(&t_yr.scale(-1.0));
    let q = (!l.c.is_empty()).then_some(-l.v);
    Some(Limits {
        q,
        constants: [l.limit(0), l.limit(-1), l.limit(-2)],
        errors: [e.limit(0), e.limit(1), e.limit(2)],
        disturbance: dist.limit(0),
    })
}

fn undecided(l: &Limits) -> bool {
    l.q.is_none()
        || l.constants
            .iter()
            .chain(&l.errors)
            .chain([&l.disturbance])
            .any(|x| *x == Limit::Unknown)
}

fn as_option(l: Limit) -> Option<f64> {
    match l {
        Limit::Finite(x) => Some(x),
        Limit::Infinite => None,
        // zero to every order kept (LONG_TERMS beyond the leading term)
        Limit::Unknown => Some(0.0),
    }
}

/// Computes the steady-state quantities of a loop (see the module documentation).
/// `spec.pade_order` is not used: the limits and the stability are exact.
pub fn steady_state(spec: &LoopSpec) -> Result<SteadyState, CoreError> {
    let parts = loop_parts(spec)?;
    let sign = spec.sign;
    let hybrid = parts.is_hybrid();
    // stability and the open loop
    let (open_loop, stable) = match &parts {
        LoopParts::Continuous { c, p, h }
            if c.delay() > 0.0 || p.delay() > 0.0 || h.delay() > 0.0 =>
        {
            let l = series(&series(c, p)?, h)?;
            if !l.is_strictly_proper() {
                return Err(CoreError::invalid(
                    "a continuous loop with a delay must be strictly proper (C P H with more poles than zeros) for its stability to be decided by the argument principle",
                )
                .at("plant"));
            }
            // zeros of 1 - sign L = 1 + L' with L' = -sign L
            let lp = Tf::new(
                l.num().scale(-sign),
                l.den().clone(),
                l.timebase(),
                l.delay(),
            )?;
            let stable = nyquist_stable(&lp)?;
            (l, stable)
        }
        _ => {
            let r = close_parts(&parts, sign, None, LoopInput::R, LoopOutput::Y)?;
            (r.open_loop, r.stable)
        }
    };
    // the zoh equivalents (1 - z^-1) Z{X/s} of the disturbance path
    let zoh_of = |x: &Tf, ts| -> Result<Tf, CoreError> {
        let t = match ts {
            Timebase::Discrete(t) => t,
            Timebase::Continuous => return Err(CoreError::invalid("internal: no sample time")),
        };
        hold_equivalent(x, t, HoldKind::Zoh, split_delay(x.delay(), t.get()))
    };
    let extra: Option<(Tf, Option<Tf>)> = match &parts {
        LoopParts::Discrete {
            p, hybrid: true, ..
        } if spec.hold != HoldKind::Zoh => Some((zoh_of(&spec.plant, p.timebase())?, None)),
        LoopParts::HybridSensor { hg, .. } if spec.hold != HoldKind::Zoh => {
            let ph = match &spec.sensor {
                Some(h) => series(&spec.plant, h)?,
                None => spec.plant.clone(),
            };
            Some((
                zoh_of(&spec.plant, hg.timebase())?,
                Some(zoh_of(&ph, hg.timebase())?),
            ))
        }
        _ => None,
    };
    let series_parts = match &parts {
        LoopParts::Continuous { c, p, h } => SeriesParts::Plain { c, p, h },
        LoopParts::Discrete {
            c,
            p,
            h,
            hybrid: false,
        } => SeriesParts::Plain { c, p, h },
        LoopParts::Discrete {
            c,
            p,
            h,
            hybrid: true,
        } => SeriesParts::Hybrid {
            d: c,
            hg: p,
            h,
            hg_zoh: extra.as_ref().map_or(p, |x| &x.0),
        },
        LoopParts::HybridSensor { d, hg, hgh } => SeriesParts::HybridSensor {
            d,
            hg,
            hgh,
            hg_zoh: extra.as_ref().map_or(hg, |x| &x.0),
            hgh_zoh: extra.as_ref().and_then(|x| x.1.as_ref()).unwrap_or(hgh),
        },
    };
    let not_computable = || {
        CoreError::not_computable(
            "the loop's series at the DC point could not be formed (a part is zero there to every order kept)",
        )
    };
    let mut lim = limits_at(&series_parts, sign, TERMS).ok_or_else(not_computable)?;
    if undecided(&lim) {
        lim = limits_at(&series_parts, sign, LONG_TERMS).ok_or_else(not_computable)?;
    }
    let q = lim.q.unwrap_or(0);
    let [kp, kv, ka] = lim.constants.map(as_option);
    let (errors, disturbance_step) = if stable {
        (lim.errors.map(as_option), as_option(lim.disturbance))
    } else {
        ([None; 3], None)
    };
    Ok(SteadyState {
        open_loop,
        system_type: q.max(0) as usize,
        kp,
        kv,
        ka,
        errors,
        disturbance_step,
        stable,
        hybrid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::interconnect::loop_transfer;
    use crate::core::poly::Poly;
    use crate::core::simulate::{Initial, Input, Signal, simulate};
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

    fn dtf(num: &[f64], den: &[f64], t: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Discrete(SampleTime::new(t).unwrap()),
            0.0,
        )
        .unwrap()
    }

    fn spec(p: Tf, c: Option<Tf>, h: Option<Tf>, hold: HoldKind) -> LoopSpec {
        LoopSpec {
            plant: p,
            controller: c,
            sensor: h,
            sign: -1.0,
            hold,
            pade_order: None,
        }
    }

    fn close(name: &str, got: Option<f64>, want: Option<f64>, rel: f64) {
        match (got, want) {
            (Some(g), Some(w)) => assert!(
                (g - w).abs() <= 1e-12 + rel * w.abs(),
                "{name}: got {g}, want {w}"
            ),
            (None, None) => {}
            _ => panic!("{name}: got {got:?}, want {want:?}"),
        }
    }

    #[test]
    fn type_0_unity_loop_has_step_error_one_over_one_plus_kp() {
        // L = 4/((s+1)(s+2)): kp = 2, e_step = 1/(1+kp) = 1/3; Y/W(0) = 2/3
        let r = steady_state(&spec(
            ctf(&[4.0], &[1.0, 3.0, 2.0], 0.0),
            None,
            None,
            HoldKind::Zoh,
        ))
        .unwrap();
        assert!(r.stable);
        assert_eq!(r.system_type, 0);
        close("kp", r.kp, Some(2.0), 1e-14);
        close("kv", r.kv, Some(0.0), 0.0);
        close("ka", r.ka, Some(0.0), 0.0);
        close("e_step", r.errors[0], Some(1.0 / 3.0), 1e-14);
        close("e_ramp", r.errors[1], None, 0.0);
        close("e_parabola", r.errors[2], None, 0.0);
        close("disturbance", r.disturbance_step, Some(2.0 / 3.0), 1e-14);
    }

    #[test]
    fn type_1_loop_has_ramp_error_one_over_kv() {
        // C = 5, P = 2/(s(s+2)): kv = 5, e_ramp = 1/kv; Y/W(0) = 1/C
        let r = steady_state(&spec(
            ctf(&[2.0], &[1.0, 2.0, 0.0], 0.0),
            Some(ctf(&[5.0], &[1.0], 0.0)),
            None,
            HoldKind::Zoh,
        ))
        .unwrap();
        assert_eq!(r.system_type, 1);
        close("kp", r.kp, None, 0.0);
        close("kv", r.kv, Some(5.0), 1e-14);
        close("e_step", r.errors[0], Some(0.0), 0.0);
        close("e_ramp", r.errors[1], Some(0.2), 1e-14);
        close("e_parabola", r.errors[2], None, 0.0);
        close("disturbance", r.disturbance_step, Some(0.2), 1e-14);
    }

    #[test]
    fn first_order_discrete_loops_of_the_lecture_notes() {
        // P = 0.5/(z-0.5), T = 1, unity: kp = P(1) = 1, e_step = 1/2; closed loop 0.5/z
        let p = dtf(&[0.5], &[1.0, -0.5], 1.0);
        let r = steady_state(&spec(p.clone(), None, None, HoldKind::Zoh)).unwrap();
        assert!(r.stable);
        close("kp", r.kp, Some(1.0), 1e-14);
        close("e_step", r.errors[0], Some(0.5), 1e-14);
        close("e_ramp", r.errors[1], None, 0.0);
        close("disturbance", r.disturbance_step, Some(0.5), 1e-14);
        // with an integrator K z/(z-1), K = 0.4, T = 0.5: kv = lim ((z-1)/T) C P = K P(1)/T
        let t = 0.5;
        let p = dtf(&[0.5], &[1.0, -0.5], t);
        let c = dtf(&[0.4, 0.0], &[1.0, -1.0], t);
        let r = steady_state(&spec(p, Some(c), None, HoldKind::Zoh)).unwrap();
        assert!(r.stable);
        assert_eq!(r.system_type, 1);
        close("kv", r.kv, Some(0.4 * 1.0 / t), 1e-13);
        close("e_step", r.errors[0], Some(0.0), 0.0);
        close("e_ramp", r.errors[1], Some(t / 0.4), 1e-13);
        close("disturbance", r.disturbance_step, Some(0.0), 0.0);
    }

    #[test]
    fn errors_are_final_values_of_the_error_transfer() {
        // unity loops: E/R = 1 - T_yr; e_i = the final value of E/R's response to r_i
        let loops = [
            spec(
                ctf(&[4.0], &[1.0, 3.0, 2.0], 0.0),
                None,
                None,
                HoldKind::Zoh,
            ),
            spec(
                ctf(&[2.0], &[1.0, 2.0, 0.0], 0.0),
                Some(ctf(&[5.0, 1.0], &[1.0, 0.0], 0.0)),
                None,
                HoldKind::Zoh,
            ),
            spec(
                ctf(&[2.0], &[1.0, 4.0, 0.0], 0.35),
                Some(dtf(&[1.5, -1.2], &[1.0, -1.0], 1.0)),
                None,
                HoldKind::Zoh,
            ),
            spec(
                ctf(&[2.0], &[1.0, 4.0, 0.0], 0.0),
                Some(dtf(&[0.4, -0.3], &[1.0, 0.2], 1.0)),
                None,
                HoldKind::Foh,
            ),
        ];
        for (n, s) in loops.iter().enumerate() {
            let r = steady_state(s).unwrap();
            assert!(r.stable, "loop {n}");
            let e = loop_transfer(s, LoopInput::R, LoopOutput::E)
                .unwrap()
                .closed;
            let (dt, count) = if e.timebase().is_discrete() {
                (1.0, 400)
            } else {
                (0.05, 2000)
            };
            for i in 0..3u32 {
                let input = Input {
                    signal: Signal::Monomial(i),
                    amplitude: 1.0,
                };
                let sim = simulate(&e, &input, &Initial::Rest, dt, count).unwrap();
                let y = sim.y;
                let last = y[count - 1];
                match r.errors[i as usize] {
                    Some(v) => {
                        assert!(
                            (last - v).abs() <= 1e-6 * v.abs().max(1.0),
                            "loop {n} e_{i}: limit {v}, response ends at {last}"
                        );
                        // simulate's own final value theorem agrees
                        let fv = sim.final_value.unwrap_or(f64::NAN);
                        assert!(
                            (fv - v).abs() <= 1e-9 * v.abs().max(1.0),
                            "loop {n} e_{i}: limit {v}, simulate's final value {fv}"
                        );
                    }
                    // infinite: still growing
                    None => assert!(
                        (last - y[count / 2]).abs() > 1.0,
                        "loop {n} e_{i}: null but the response settles at {last}"
                    ),
                }
            }
        }
    }

    #[test]
    fn conventions_worked_example_hybrid_loop() {
        // docs/CONVENTIONS.md §7: zoh 2/(s(s+4)), T = 1, D = (1.5z-1.2)/(z-1): type 2,
        // ka = 0.3/T * 2/4 = 0.15, e_parabola = 1/ka, disturbance rejected
        let s = spec(
            ctf(&[2.0], &[1.0, 4.0, 0.0], 0.0),
            Some(dtf(&[1.5, -1.2], &[1.0, -1.0], 1.0)),
            None,
            HoldKind::Zoh,
        );
        let r = steady_state(&s).unwrap();
        assert!(r.stable && r.hybrid);
        assert_eq!(r.system_type, 2);
        close("kp", r.kp, None, 0.0);
        close("kv", r.kv, None, 0.0);
        close("ka", r.ka, Some(0.15), 1e-12);
        close("e_step", r.errors[0], Some(0.0), 0.0);
        close("e_ramp", r.errors[1], Some(0.0), 0.0);
        close("e_parabola", r.errors[2], Some(1.0 / 0.15), 1e-12);
        close("disturbance", r.disturbance_step, Some(0.0), 0.0);
        // the same loop with the notes' 3.2 s delay at T = 2 is unstable: errors null
        let mut s2 = s.clone();
        s2.plant = ctf(&[2.0], &[1.0, 4.0, 0.0], 3.2);
        s2.controller = Some(dtf(&[1.5, -1.2], &[1.0, -1.0], 2.0));
        let r2 = steady_state(&s2).unwrap();
        assert!(!r2.stable);
        close("ka", r2.ka, Some(0.075), 1e-12);
        assert_eq!(r2.errors, [None; 3]);
        assert_eq!(r2.disturbance_step, None);
    }

    #[test]
    fn public_cases_continuous_delay_and_continuous_sensor() {
        // pub-steady-continuous-delay-0001 (reference: exact limits with exp(-tau s))
        let s = spec(
            ctf(&[3.25, 8.9375], &[1.0, 4.6875, 0.0], 0.181),
            Some(ctf(&[2.288, 3.2672639999999995], &[1.0, 13.51], 0.0)),
            None,
            HoldKind::Zoh,
        );
        let r = steady_state(&s).unwrap();
        assert!(r.stable);
        assert_eq!(r.system_type, 1);
        close("kv", r.kv, Some(0.4611090569948186), 1e-12);
        close("e_ramp", r.errors[1], Some(2.168684359655154), 1e-12);
        close(
            "disturbance",
            r.disturbance_step,
            Some(4.134958179075826),
            1e-12,
        );
        // pub-steady-hybrid-0002: continuous sensor 10.77/(s+10.77) of unit DC gain
        let p = Tf::new(
            Poly::constant(0.75),
            Poly::new(vec![1.0, 0.0]),
            Timebase::Continuous,
            0.05,
        )
        .unwrap();
        let s = spec(
            p,
            Some(dtf(&[1.26152, -1.09], &[1.0, -1.0], 0.2)),
            Some(ctf(&[10.77], &[1.0, 10.77], 0.0)),
            HoldKind::Zoh,
        );
        let r = steady_state(&s).unwrap();
        assert!(r.stable);
        assert_eq!(r.system_type, 2);
        close("ka", r.ka, Some(0.6431999999999995), 1e-11);
        close("e_step", r.errors[0], Some(0.0), 0.0);
        close("e_ramp", r.errors[1], Some(-0.09285051067780874), 1e-10);
        close("e_parabola", r.errors[2], None, 0.0);
        close("disturbance", r.disturbance_step, Some(0.0), 0.0);
    }

    #[test]
    fn positive_feedback_and_a_continuous_delay_sign() {
        // L = 0.5/(s+1) with positive feedback: 1 - L has its root at s = -0.5 (stable);
        // e_step = 1 - T(0), T = L/(1-L) -> T(0) = 1: e_step = 0; with a delay the same
        // limits (the delay is 1 at s = 0)
        for tau in [0.0, 0.3] {
            let mut s = spec(ctf(&[0.5], &[1.0, 1.0], tau), None, None, HoldKind::Zoh);
            s.sign = 1.0;
            let r = steady_state(&s).unwrap();
            assert!(r.stable, "tau {tau}");
            close("kp", r.kp, Some(0.5), 1e-14);
            close("e_step", r.errors[0], Some(0.0), 0.0);
            close("disturbance", r.disturbance_step, Some(1.0), 1e-14);
        }
        // a gain of 2 with positive feedback is unstable
        let mut s = spec(ctf(&[2.0], &[1.0, 1.0], 0.3), None, None, HoldKind::Zoh);
        s.sign = 1.0;
        let r = steady_state(&s).unwrap();
        assert!(!r.stable);
        assert_eq!(r.errors, [None; 3]);
    }

    #[test]
    fn hybrid_disturbance_of_a_type_0_loop_balances_the_static_gains() {
        // constant w = 1: every signal settles, y = P(0) (u + 1), u = -K H(0) y, so
        // y = P(0)/(1 + K P(0) H(0)) whatever the hold, the delay and the sensor's dynamics
        let p = ctf(&[2.0], &[1.0, 1.0], 0.3);
        let d = dtf(&[0.2], &[1.0], 0.5);
        let h = ctf(&[1.0], &[0.1, 1.0], 0.0);
        let hd = dtf(&[0.5], &[1.0, -0.5], 0.5); // discrete sensor with H(1) = 1
        let want = 2.0 / (1.0 + 0.2 * 2.0);
        for hold in [HoldKind::Zoh, HoldKind::Foh] {
            for sensor in [None, Some(h.clone()), Some(hd.clone())] {
                let r = steady_state(&spec(p.clone(), Some(d.clone()), sensor, hold)).unwrap();
                assert!(r.stable && r.hybrid);
                close("disturbance", r.disturbance_step, Some(want), 1e-12);
                close("kp", r.kp, Some(0.4), 1e-12);
                close("e_step", r.errors[0], Some(1.0 / 1.4), 1e-12);
            }
        }
    }

    #[test]
    fn laurent_series_cancellation_is_decided_by_magnitude() {
        // (z - 1)(z - e^{-1}) at z = 1: the constant term is a rounding residue
        let a = (-1.0f64).exp();
        let (c, m) = taylor_at_one(&[1.0, -(1.0 + a), a], 0.5);
        let s = Laurent::from_low(&c, &m, 4);
        assert_eq!(s.v, 1);
        assert!((s.c[0] - (1.0 - a) * 0.5).abs() < 1e-15);
    }
}
