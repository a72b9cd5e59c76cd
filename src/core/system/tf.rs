//! The transfer function `G(x) = num(x)/den(x)` times a delay, on a [`Timebase`].
//!
//! Invariants (established by [`Tf::new`], docs/CONVENTIONS.md §1): every coefficient finite; `den`
//! monic and not zero; leading `num` coefficients with `|c| <= 1e-14 max|c|` dropped; a
//! common factor `x^k` (common exact trailing zeros) removed; delay `>= 0` seconds
//! (continuous) or a whole number of samples (discrete). No other cancellation happens.

use std::sync::OnceLock;

use super::{SampleTime, Timebase};
use crate::core::poly::Poly;
use crate::core::roots;
use crate::core::{C64, CoreError};

/// Relative threshold below which leading numerator coefficients are dropped.
pub const NUM_TRIM_REL: f64 = 1e-14;

/// A SISO transfer function with delay. See the module documentation for its invariants.
#[derive(Clone, Debug)]
pub struct Tf {
    num: Poly,
    den: Poly,
    timebase: Timebase,
    delay: f64,
    poles: OnceLock<Result<Vec<C64>, CoreError>>,
    zeros: OnceLock<Result<Vec<C64>, CoreError>>,
    /// poles / zeros were given exactly at construction (not computed from coefficients)
    exact_roots: (bool, bool),
}

impl PartialEq for Tf {
    fn eq(&self, other: &Self) -> bool {
        self.num == other.num
            && self.den == other.den
            && self.timebase == other.timebase
            && self.delay == other.delay
    }
}

impl Tf {
    /// Builds and normalises a transfer function (see the module invariants).
    ///
    /// Errors: non-finite coefficients or delay, a zero denominator, a negative delay, a
    /// fractional discrete delay.
    pub fn new(num: Poly, den: Poly, timebase: Timebase, delay: f64) -> Result<Tf, CoreError> {
        Tf::with_roots(num, den, timebase, delay, None, None)
    }

    /// As [`Tf::new`], with poles and/or zeros already known exactly (e.g. from a zpk form
    /// or from `e^{pT}`); they must be the roots of `den` / `num` (with multiplicity).
    pub fn with_roots(
        num: Poly,
        den: Poly,
        timebase: Timebase,
        delay: f64,
        poles: Option<Vec<C64>>,
        zeros: Option<Vec<C64>>,
    ) -> Result<Tf, CoreError> {
        if !num.is_finite() {
            return Err(
                CoreError::invalid("numerator coefficients must be finite numbers").member("num"),
            );
        }
        if !den.is_finite() {
            return Err(
                CoreError::invalid("denominator coefficients must be finite numbers").member("den"),
            );
        }
        if den.is_zero() {
            return Err(CoreError::invalid(
                "the denominator is zero; give at least one non-zero coefficient",
            )
            .member("den"));
        }
        check_delay(timebase, delay)?;
        let mut num = num;
        num.trim_relative(NUM_TRIM_REL);
        let lead = den.leading();
        let (mut num, mut den) = if lead == 1.0 {
            (num, den)
        } else {
            (num.scale(1.0 / lead), den.scale(1.0 / lead))
        };
        if !num.is_finite() || !den.is_finite() {
            return Err(CoreError::not_computable(
                "the coefficients overflow when the denominator is made monic",
            ));
        }
        let mut poles = poles;
        let mut zeros = zeros;
        let k = if num.is_zero() {
            0
        } else {
            num.trailing_zeros().min(den.trailing_zeros())
        };
        if k > 0 {
            num.drop_trailing(k);
            den.drop_trailing(k);
            for list in [&mut poles, &mut zeros].into_iter().flatten() {
                remove_origin_roots(list, k);
            }
        }
        if num.is_zero() {
            zeros = Some(Vec::new());
        }
        let mut tf = Tf {
            num,
            den,
            timebase,
            delay,
            poles: OnceLock::new(),
            zeros: OnceLock::new(),
            exact_roots: (false, false),
        };
        if let Some(p) = poles.filter(|p| p.len() == tf.den.degree()) {
            let _ = tf.poles.set(Ok(p));
            tf.exact_roots.0 = true;
        }
        if let Some(z) = zeros.filter(|z| z.len() == tf.num.degree() || tf.num.is_zero()) {
            let _ = tf.zeros.set(Ok(z));
            tf.exact_roots.1 = true;
        }
        Ok(tf)
    }

    /// A static gain `k` on the given timebase.
    pub fn gain_only(k: f64, timebase: Timebase) -> Result<Tf, CoreError> {
        Tf::new(Poly::constant(k), Poly::constant(1.0), timebase, 0.0)
    }

    /// Numerator, highest power first.
    pub fn num(&self) -> &Poly {
        &self.num
    }

    /// Denominator (monic), highest power first.
    pub fn den(&self) -> &Poly {
        &self.den
    }

    /// The timebase.
    pub fn timebase(&self) -> Timebase {
        self.timebase
    }

    /// Sample time, `None` when continuous.
    pub fn ts(&self) -> Option<f64> {
        self.timebase.ts()
    }

    /// The sample time, for a discrete system.
    pub fn sample_time(&self) -> Option<SampleTime> {
        match self.timebase {
            Timebase::Discrete(t) => Some(t),
            Timebase::Continuous => None,
        }
    }

    /// Delay: seconds (continuous) or samples (discrete).
    pub fn delay(&self) -> f64 {
        self.delay
    }

    /// Discrete delay in samples (0 for continuous systems).
    pub fn delay_samples(&self) -> usize {
        if self.timebase.is_discrete() {
            self.delay as usize
        } else {
            0
        }
    }

    /// The same rational part with another delay.
    pub fn with_delay(&self, delay: f64) -> Result<Tf, CoreError> {
        check_delay(self.timebase, delay)?;
        let mut t = self.clone();
        t.delay = delay;
        Ok(t)
    }

    /// The rational part alone (delay 0).
    pub fn without_delay(&self) -> Tf {
        let mut t = self.clone();
        t.delay = 0.0;
        t
    }

    /// The same coefficients on another timebase (delay reset to 0).
    pub fn retimed(&self, timebase: Timebase) -> Tf {
        Tf {
            num: self.num.clone(),
            den: self.den.clone(),
            timebase,
            delay: 0.0,
            poles: self.poles.clone(),
            zeros: self.zeros.clone(),
            exact_roots: self.exact_roots,
        }
    }

    /// Order: the degree of the denominator (a delay adds none).
    pub fn order(&self) -> usize {
        self.den.degree()
    }

    /// `deg den - deg num` (negative when improper; the zero system counts as `deg den`).
    pub fn relative_degree(&self) -> i64 {
        if self.num.is_zero() {
            return self.den.degree() as i64;
        }
        self.den.degree() as i64 - self.num.degree() as i64
    }

    /// `deg num <= deg den`.
    pub fn is_proper(&self) -> bool {
        self.relative_degree() >= 0
    }

    /// `deg num < deg den` (or the zero system).
    pub fn is_strictly_proper(&self) -> bool {
        self.num.is_zero() || self.relative_degree() > 0
    }

    /// `G(inf)`: the direct feedthrough of a proper system (0 when strictly proper).
    pub fn direct_term(&self) -> f64 {
        if self.num.degree() == self.den.degree() && !self.num.is_zero() {
            self.num.leading()
        } else {
            0.0
        }
    }

    /// The gain of the zpk view: `num[0]` of the monic form (docs/CONVENTIONS.md §1).
    pub fn gain(&self) -> f64 {
        self.num.leading()
    }

    /// Whether the poles (`.0`) and the zeros (`.1`) were given exactly (a zpk system, a
    /// discretisation's `e^{pT}`) rather than computed as the roots of `den` and `num`.
    /// Computed ones are bit for bit `roots::roots(den)` / `roots::roots(num)`.
    pub fn roots_given(&self) -> (bool, bool) {
        self.exact_roots
    }

    /// Poles (roots of `den`, with multiplicity), known exactly or computed once.
    pub fn poles(&self) -> Result<Vec<C64>, CoreError> {
        self.pole_slice().map(<[C64]>::to_vec)
    }

    /// Zeros (roots of `num`, with multiplicity; none for the zero system).
    pub fn zeros(&self) -> Result<Vec<C64>, CoreError> {
        self.zero_slice().map(<[C64]>::to_vec)
    }

    /// [`Tf::poles`], borrowed from the system (no copy).
    pub fn pole_slice(&self) -> Result<&[C64], CoreError> {
        cached_roots(&self.poles, &self.den)
    }

    /// [`Tf::zeros`], borrowed from the system (no copy).
    pub fn zero_slice(&self) -> Result<&[C64], CoreError> {
        cached_roots(&self.zeros, &self.num)
    }

    /// The rational part `num(x)/den(x)` at a complex point (no delay).
    pub fn eval_rational(&self, x: C64) -> C64 {
        self.num.eval_c(x) / self.den.eval_c(x)
    }

    /// The frequency response at `w` rad/s, delay included: `G(jw) e^{-jw tau}` or
    /// `G(e^{jwT}) e^{-jwTN}`.
    pub fn freq_response(&self, w: f64) -> C64 {
        match self.timebase {
            Timebase::Continuous => {
                let g = self.eval_rational(self.timebase.axis_point(w));
                g * C64::from_polar(1.0, -w * self.delay)
            }
            Timebase::Discrete(t) => {
                let wt = w * t.get();
                self.eval_rational(self.timebase.axis_point(w))
                    * C64::from_polar(1.0, -wt * self.delay)
            }
        }
    }

    /// The DC gain `G(0)` (continuous) or `G(1)` (discrete); `None` when infinite (a pole at
    /// the point with a non-zero numerator there). A delay does not change it.
    ///
    /// Where the poles (zeros) are known exactly, `den(x)` (`num(x)`) is evaluated as the
    /// product `prod(x - p)`: summing expanded coefficients at z = 1 cancels badly when
    /// poles cluster near 1 (small sample times).
    pub fn dc_gain(&self) -> Option<f64> {
        let x = self.timebase.dc_point();
        let product =
            |r: &[C64], k: f64| r.iter().fold(C64::new(k, 0.0), |acc, p| acc * (x - p)).re;
        let exact = |cell: &OnceLock<Result<Vec<C64>, CoreError>>, flag: bool| {
            if flag {
                cell.get().and_then(|r| r.as_ref().ok()).cloned()
            } else {
                None
            }
        };
        // at z = 1 the value is the sum of the coefficients: compensated, so that a
        // denominator summing to 1e-7 (poles clustered near 1) keeps its digits
        let eval = |p: &Poly| {
            if x == 1.0 {
                compensated_sum(p.coeffs())
            } else {
                p.eval(x)
            }
        };
        let n = match exact(&self.zeros, self.exact_roots.1) {
            Some(z) if !self.num.is_zero() => product(&z, self.num.leading()),
            _ => eval(&self.num),
        };
        let d = match exact(&self.poles, self.exact_roots.0) {
            Some(p) => product(&p, 1.0),
            None => eval(&self.den),
        };
        if d == 0.0 {
            if n == 0.0 {
                // 0/0: cancel the common factor and try again
                let f = Poly::new(vec![1.0, -x]);
                let (qn, rn) = self.num.div_rem(&f);
                let (qd, rd) = self.den.div_rem(&f);
                if rn.is_zero()
                    && rd.is_zero()
                    && let Ok(t) = Tf::new(qn, qd, self.timebase, 0.0)
                {
                    return t.dc_gain();
                }
            }
            return None;
        }
        let g = n / d;
        g.is_finite().then_some(g)
    }

    /// True when every coefficient is finite (always, by construction; kept for callers
    /// that build results from computed coefficients).
    pub fn is_finite(&self) -> bool {
        self.num.is_finite() && self.den.is_finite() && self.delay.is_finite()
    }
}

/// `sum c_i` with Neumaier's compensated summation (the rounding error of every addition
/// carried along and added once at the end): the correctly rounded sum up to a tiny
/// relative error even under heavy cancellation, unlike left-to-right addition.
fn compensated_sum(c: &[f64]) -> f64 {
    let (mut s, mut comp) = (0.0f64, 0.0f64);
    for &v in c {
        let t = s + v;
        comp += if s.abs() >= v.abs() {
            (s - t) + v
        } else {
            (v - t) + s
        };
        s = t;
    }
    let r = s + comp;
    if r.is_finite() { r } else { s }
}

/// The smallest positive delay accepted: far below any physical time constant, and large
/// enough that `1/tau` (and a decade beyond it) is a finite frequency.
pub const MIN_DELAY: f64 = 1e-200;

fn check_delay(timebase: Timebase, delay: f64) -> Result<(), CoreError> {
    if !delay.is_finite() {
        return Err(CoreError::invalid("the delay must be a finite number").member("delay"));
    }
    if delay < 0.0 {
        return Err(CoreError::invalid(format!(
            "the delay must be >= 0 (got {delay}); a negative delay is a prediction, not a delay"
        ))
        .member("delay"));
    }
    if delay > 0.0 && delay < MIN_DELAY {
        // 1/tau must stay a finite frequency for the margin and Nyquist searches
        return Err(CoreError::invalid(format!(
            "a positive delay must be at least {MIN_DELAY:e} (got {delay:e}); give 0 for no delay"
        ))
        .member("delay"));
    }
    if timebase.is_discrete() && delay.fract() != 0.0 {
        return Err(CoreError::invalid(format!(
            "a discrete delay is a whole number of samples (got {delay}); give an integer N for z^-N"
        ))
        .member("delay"));
    }
    Ok(())
}

fn remove_origin_roots(list: &mut Vec<C64>, k: usize) {
    for _ in 0..k {
        if let Some(i) = list.iter().position(|z| z.re == 0.0 && z.im == 0.0) {
            list.swap_remove(i);
        } else if let Some(i) = list
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))
            .map(|(i, _)| i)
        {
            list.swap_remove(i);
        }
    }
}

/// The roots of `p` kept in `cell`: computed on first use, then borrowed.
fn cached_roots<'a>(
    cell: &'a OnceLock<Result<Vec<C64>, CoreError>>,
    p: &Poly,
) -> Result<&'a [C64], CoreError> {
    match cell.get_or_init(|| roots::roots(p).map_err(CoreError::from)) {
        Ok(r) => Ok(r),
        Err(e) => Err(e.clone()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_monic_trim_and_common_power() {
        let tf = Tf::new(
            Poly::new(vec![1e-20, 2.0, 4.0, 0.0]),
            Poly::new(vec![2.0, 6.0, 0.0, 0.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        assert_eq!(tf.num().coeffs(), &[1.0, 2.0]);
        assert_eq!(tf.den().coeffs(), &[1.0, 3.0, 0.0]);
        assert_eq!(tf.gain(), 1.0);
    }

    /// The borrowed roots are the owned ones, computed once: (s+1)(s+2) over s(s^2+1).
    #[test]
    fn borrowed_roots_are_the_cached_roots() {
        let tf = Tf::new(
            Poly::new(vec![1.0, 3.0, 2.0]),
            Poly::new(vec![1.0, 0.0, 1.0, 0.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        assert_eq!(tf.pole_slice().unwrap(), tf.poles().unwrap().as_slice());
        assert_eq!(tf.zero_slice().unwrap(), tf.zeros().unwrap().as_slice());
        let mut zeros: Vec<f64> = tf.zero_slice().unwrap().iter().map(|z| z.re).collect();
        zeros.sort_by(f64::total_cmp);
        assert!((zeros[0] + 2.0).abs() < 1e-14 && (zeros[1] + 1.0).abs() < 1e-14);
        let poles = tf.pole_slice().unwrap();
        assert_eq!(poles.len(), 3);
        assert!(poles.iter().all(|p| p.re.abs() < 1e-14));
        let mut ims: Vec<f64> = poles.iter().map(|p| p.im).collect();
        ims.sort_by(f64::total_cmp);
        assert!(
            (ims[0] + 1.0).abs() < 1e-14 && ims[1].abs() < 1e-14 && (ims[2] - 1.0).abs() < 1e-14
        );
        assert!(
            std::ptr::eq(poles, tf.pole_slice().unwrap()),
            "computed once"
        );
    }

    #[test]
    fn rejects_bad_input() {
        let c = Timebase::Continuous;
        assert!(Tf::new(Poly::constant(1.0), Poly::zero(), c, 0.0).is_err());
        assert!(Tf::new(Poly::constant(f64::NAN), Poly::constant(1.0), c, 0.0).is_err());
        assert!(Tf::new(Poly::constant(1.0), Poly::constant(1.0), c, -1.0).is_err());
        let d = Timebase::Discrete(SampleTime::new(0.1).unwrap());
        assert!(Tf::new(Poly::constant(1.0), Poly::constant(1.0), d, 1.5).is_err());
        assert!(Tf::new(Poly::constant(1.0), Poly::constant(1.0), d, 2.0).is_ok());
    }

    #[test]
    fn discrete_dc_gain_sums_coefficients_exactly() {
        // num(1) = 1 + 1e-16 - 1 = 1e-16 exactly (left-to-right addition gives 0)
        let d = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let g = Tf::new(
            Poly::new(vec![1.0, 1e-16, -1.0]),
            Poly::new(vec![1.0, 0.5, 0.25]),
            d,
            0.0,
        )
        .unwrap();
        assert_eq!(g.dc_gain(), Some(1e-16 / 1.75));
        assert_eq!(compensated_sum(&[1.0, 1e-16, -1.0]), 1e-16);
        // the doubles 0.1 + 0.2 - 0.3 sum to 2^-55 (plain: 2^-54)
        assert_eq!(compensated_sum(&[0.1, 0.2, -0.3]), 2f64.powi(-55));
    }

    #[test]
    fn dc_gain_handles_integrators_and_cancellation() {
        let c = Timebase::Continuous;
        let g = Tf::new(Poly::new(vec![6.0]), Poly::new(vec![1.0, 5.0, 4.0]), c, 0.0).unwrap();
        assert_eq!(g.dc_gain(), Some(1.5));
        let i = Tf::new(Poly::new(vec![1.0]), Poly::new(vec![1.0, 1.0, 0.0]), c, 0.0).unwrap();
        assert_eq!(i.dc_gain(), None);
        let d = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let h = Tf::new(
            Poly::new(vec![1.0, -1.0]),
            Poly::new(vec![1.0, -1.5, 0.5]),
            d,
            0.0,
        )
        .unwrap();
        assert_eq!(h.dc_gain(), Some(2.0));
    }
}
