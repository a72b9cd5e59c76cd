//! SISO LTI models: the transfer function [`Tf`] every routine works on, the
//! zeros-poles-gain [`Zpk`] and state-space [`Ss`] forms with conversions both ways, the
//! expression parser and the display string.

pub mod convert;
pub mod display;
pub mod expr;
pub mod ss;
pub mod tf;
pub mod zpk;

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

/// The point `s = 0` / `z = 1` at which the DC gain is evaluated.
pub fn dc_point(tb: Timebase) -> f64 {
    if tb.is_discrete() { 1.0 } else { 0.0 }
}
