//! SISO LTI models: the transfer function [`Tf`] every routine works on, the
//! zeros-poles-gain [`Zpk`] and state-space [`Ss`] forms with conversions both ways, the
//! expression parser and the display string.

pub mod convert;
pub mod display;
pub mod expr;
pub mod ss;
pub mod tf;
pub mod zpk;

use crate::core::C64;

pub use ss::Ss;
pub use tf::Tf;
pub use zpk::Zpk;

/// A sample time in seconds; always finite and `> 0` (the only constructor checks).
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct SampleTime(f64);

impl SampleTime {
    /// `Some` when `ts` is finite and positive.
    pub fn new(ts: f64) -> Option<Self> {
        (ts.is_finite() && ts > 0.0).then_some(SampleTime(ts))
    }

    /// The sample time in seconds.
    pub fn get(self) -> f64 {
        self.0
    }
}

/// Continuous time (`s`) or discrete time (`z`) with its sample time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Timebase {
    /// Continuous time: functions of `s`, delays in seconds.
    Continuous,
    /// Discrete time with sample time `T`: functions of `z`, delays in whole samples.
    Discrete(SampleTime),
}

impl Timebase {
    /// The sample time, `None` for continuous time.
    pub fn ts(self) -> Option<f64> {
        match self {
            Timebase::Continuous => None,
            Timebase::Discrete(t) => Some(t.get()),
        }
    }

    /// True for discrete time.
    pub fn is_discrete(self) -> bool {
        matches!(self, Timebase::Discrete(_))
    }

    /// The variable name: `s` or `z`.
    pub fn var(self) -> char {
        match self {
            Timebase::Continuous => 's',
            Timebase::Discrete(_) => 'z',
        }
    }

    /// True when both are continuous or both discrete with sample times equal within
    /// 1e-12 relative (docs/CONVENTIONS.md §3).
    pub fn same_as(self, other: Timebase) -> bool {
        match (self, other) {
            (Timebase::Continuous, Timebase::Continuous) => true,
            (Timebase::Discrete(a), Timebase::Discrete(b)) => {
                (a.get() - b.get()).abs() <= 1e-12 * a.get().max(b.get())
            }
            _ => false,
        }
    }
}

/// Boundary tolerance of the stability tests (docs/CONVENTIONS.md §4b): a root within
/// `1e-6 max(1, |p|)` of the imaginary axis / unit circle (or of s = 0 / z = 1) counts as on
/// it. Roots of double polynomials carry errors far below this for the orders accepted, while
/// a designer's pole is rarely closer than this to the boundary on purpose.
pub const BOUNDARY_TOL: f64 = 1e-6;

impl Timebase {
    /// The boundary tolerance at root `p`: [`BOUNDARY_TOL`] `max(1, |p|)`.
    fn tolerance_at(p: C64) -> f64 {
        BOUNDARY_TOL * p.norm().max(1.0)
    }

    /// True when `p` is strictly stable: `Re p < 0` (continuous) or `|p| < 1` (discrete), by
    /// more than the boundary tolerance.
    pub fn is_stable(self, p: C64) -> bool {
        let tol = Self::tolerance_at(p);
        match self {
            Timebase::Continuous => p.re < -tol,
            Timebase::Discrete(_) => p.norm() < 1.0 - tol,
        }
    }

    /// True when `p` is on the stability boundary (imaginary axis / unit circle) by the
    /// boundary tolerance.
    pub fn on_boundary(self, p: C64) -> bool {
        let tol = Self::tolerance_at(p);
        match self {
            Timebase::Continuous => p.re.abs() <= tol,
            Timebase::Discrete(_) => (p.norm() - 1.0).abs() <= tol,
        }
    }

    /// True when `p` is at the DC point ([`Timebase::dc_point`]) by the boundary tolerance.
    pub fn at_dc_point(self, p: C64) -> bool {
        (p - C64::new(self.dc_point(), 0.0)).norm() <= Self::tolerance_at(p)
    }

    /// The point `s = 0` / `z = 1` at which the DC gain is evaluated.
    pub fn dc_point(self) -> f64 {
        if self.is_discrete() { 1.0 } else { 0.0 }
    }

    /// The point of the stability boundary at frequency `w` rad/s: `jw`, or `e^{jwT}`.
    pub fn axis_point(self, w: f64) -> C64 {
        match self {
            Timebase::Continuous => C64::new(0.0, w),
            Timebase::Discrete(t) => C64::from_polar(1.0, w * t.get()),
        }
    }
}
