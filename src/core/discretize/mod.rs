//! Continuous-to-discrete conversion (c2d), docs/CONVENTIONS.md §2.
//!
//! One entry, [`c2d`], with one canonical [`Method`] per method (aliases are parsed at the
//! edge). The continuous delay `tau` is split as `tau = N T + theta` ([`split_delay`]);
//! the hold methods (`zoh`, `foh`, `impulse`, `pulse`, in [`hold`]) are exact for the
//! fractional part through the modified z-transform; the substitution methods
//! ([`substitution`]) and [`matched`] round it to whole samples and say so in a warning.
//! The whole-sample part is returned as the discrete `delay` N.

pub mod hold;
pub mod matched;
pub mod plausibility;
pub mod substitution;

use super::CoreError;
use super::system::display::{count_of, format_sig};
use super::system::{SampleTime, Tf, Timebase};

/// A c2d method (canonical names; aliases are resolved by the API layer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Zero-order hold (step invariance).
    Zoh,
    /// First-order hold (triangle hold, MATLAB's `foh`).
    Foh,
    /// Impulse invariance scaled by T (MATLAB's `impulse`).
    Impulse,
    /// Ideal sampler, no hold: the pulse transfer function Z{G(s)}.
    Pulse,
    /// Bilinear (Tustin) substitution, optionally prewarped at a frequency (rad/s).
    Tustin {
        /// Prewarp frequency in rad/s, `0 < w < pi/T`.
        prewarp: Option<f64>,
    },
    /// Matched pole-zero mapping (MATLAB's rule, docs/CONVENTIONS.md §2).
    Matched,
    /// Forward Euler (left rectangle): `s = (z-1)/T`.
    ForwardEuler,
    /// Backward Euler (right rectangle): `s = (z-1)/(T z)`.
    BackwardEuler,
    /// Simpson's rule: `s = (3/T)(z^2-1)/(z^2+4z+1)`.
    Simpson,
}

impl Method {
    /// The canonical name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Zoh => "zoh",
            Method::Foh => "foh",
            Method::Impulse => "impulse",
            Method::Pulse => "pulse",
            Method::Tustin { .. } => "tustin",
            Method::Matched => "matched",
            Method::ForwardEuler => "forward_euler",
            Method::BackwardEuler => "backward_euler",
            Method::Simpson => "simpson",
        }
    }

    /// True for the methods that represent a fractional delay exactly.
    pub fn exact_delay(self) -> bool {
        matches!(
            self,
            Method::Zoh | Method::Foh | Method::Impulse | Method::Pulse
        )
    }
}

/// A structured warning: a machine code and a sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct Warning {
    /// Machine-readable code, e.g. `delay_rounded`.
    pub code: &'static str,
    /// What happened, in a sentence.
    pub message: String,
}

/// The result of c2d: the discrete model and what the user should know about it.
#[derive(Clone, Debug)]
pub struct C2dOutput {
    /// The discrete system (delay = whole samples).
    pub system: Tf,
    /// Warnings (e.g. a rounded delay).
    pub warnings: Vec<Warning>,
}

/// `tau = N T + theta` with `0 <= theta < T` (docs/CONVENTIONS.md §1): `r = tau/T`; when
/// `|r - round(r)| <= 1e-9 max(1, r)` then `N = round(r)`, `theta = 0`, else `N = floor(r)`,
/// `theta = tau - N T`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelaySplit {
    /// Whole samples N.
    pub whole: usize,
    /// Fractional part theta in seconds (0 <= theta < T).
    pub theta: f64,
}

/// Splits a continuous delay for sample time `ts` (see [`DelaySplit`]).
pub fn split_delay(tau: f64, ts: f64) -> DelaySplit {
    let r = tau / ts;
    let rr = r.round();
    if (r - rr).abs() <= 1e-9 * r.max(1.0) {
        return DelaySplit {
            whole: rr as usize,
            theta: 0.0,
        };
    }
    let n = r.floor();
    let theta = tau - n * ts;
    DelaySplit {
        whole: n as usize,
        theta: theta.clamp(0.0, ts),
    }
}

/// Rounds a continuous delay to whole samples (half away from zero) for the methods that
/// cannot represent a fraction, with the warning docs/CONVENTIONS.md §1 asks for.
pub fn rounded_delay(tau: f64, ts: f64) -> (usize, Option<Warning>) {
    let split = split_delay(tau, ts);
    if split.theta == 0.0 {
        return (split.whole, None);
    }
    // half away from zero, with the same 1e-9 tolerance as the split (so 0.025/0.01 -> 3)
    let r = tau / ts;
    let half = r.floor() + 0.5;
    let n = if (r - half).abs() <= 1e-9 * r.max(1.0) {
        half.ceil()
    } else {
        r.round()
    } as usize;
    let off = n as f64 * ts - tau;
    let warning = Warning {
        code: "delay_rounded",
        message: format!(
            "the delay {} s is not a whole number of samples of T = {} s ({}); this method cannot represent the fraction, so it was rounded to {} ({} s, {} s {}); zoh, foh, impulse and pulse are exact",
            format_sig(tau, 6),
            format_sig(ts, 6),
            count_of(tau / ts, "sample", "samples"),
            count_of(n as f64, "sample", "samples"),
            format_sig(n as f64 * ts, 6),
            format_sig(off.abs(), 4),
            if off < 0.0 { "shorter" } else { "longer" }
        ),
    };
    (n, Some(warning))
}

/// Discretizes a continuous system with sample time `ts` (docs/CONVENTIONS.md §2).
///
/// Errors: a discrete input, an improper system, `impulse` on a system with a direct term,
/// `pulse` with a direct term and a fractional delay, a prewarp frequency outside (0, pi/T),
/// overflow (e.g. an unstable pole with `p T` too large).
pub fn c2d(g: &Tf, ts: SampleTime, method: Method) -> Result<C2dOutput, CoreError> {
    if g.timebase() != Timebase::Continuous {
        return Err(CoreError::invalid(
            "c2d needs a continuous system (no ts); this one is already discrete",
        ));
    }
    if !g.is_proper() {
        return Err(CoreError::invalid(format!(
            "the system is improper (numerator degree {} > denominator degree {}); c2d needs a proper system",
            g.num().degree(),
            g.den().degree()
        )));
    }
    let t = ts.get();
    let mut out = match method {
        Method::Zoh | Method::Foh | Method::Impulse | Method::Pulse => {
            let split = split_delay(g.delay(), t);
            let kind = match method {
                Method::Zoh => hold::HoldKind::Zoh,
                Method::Foh => hold::HoldKind::Foh,
                Method::Impulse => hold::HoldKind::Impulse,
                _ => hold::HoldKind::Pulse,
            };
            C2dOutput {
                system: hold::hold_equivalent(g, ts, kind, split)?,
                warnings: Vec::new(),
            }
        }
        Method::Tustin { .. } | Method::ForwardEuler | Method::BackwardEuler | Method::Simpson => {
            let (n, w) = rounded_delay(g.delay(), t);
            let system = substitution::substitute(g, ts, method, n)?;
            C2dOutput {
                system,
                warnings: w.into_iter().collect(),
            }
        }
        Method::Matched => {
            let (n, w) = rounded_delay(g.delay(), t);
            let system = matched::matched(g, ts, n)?;
            C2dOutput {
                system,
                warnings: w.into_iter().collect(),
            }
        }
    };
    if !out.system.is_finite() {
        return Err(CoreError::not_computable(
            "the discrete coefficients overflow",
        ));
    }
    out.warnings
        .extend(plausibility::sample_time_warnings(g, t, &out.system));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_split_follows_conventions() {
        assert_eq!(
            split_delay(1.0, 0.1),
            DelaySplit {
                whole: 10,
                theta: 0.0
            }
        );
        let s = split_delay(1.3, 1.0);
        assert_eq!(s.whole, 1);
        assert!((s.theta - 0.3).abs() < 1e-15);
        let s = split_delay(3.2, 2.0);
        assert_eq!(s.whole, 1);
        assert!((s.theta - 1.2).abs() < 1e-15);
        assert_eq!(
            split_delay(0.0, 0.5),
            DelaySplit {
                whole: 0,
                theta: 0.0
            }
        );
        assert_eq!(rounded_delay(0.021, 0.01).0, 2);
        assert_eq!(rounded_delay(0.025, 0.01).0, 3);
        assert!(rounded_delay(0.02, 0.01).1.is_none());
    }

    #[test]
    fn delay_warning_reads_for_people() {
        // 1.3 s at T = 1 s: 1.3 samples, rounded to 1 sample (1 s, 0.3 s shorter); the raw
        // difference 1 - 1.3 is -0.30000000000000004 in binary
        let (n, w) = rounded_delay(1.3, 1.0);
        assert_eq!(n, 1);
        let m = w.expect("a warning").message;
        assert!(m.contains("(1.3 samples)"), "{m}");
        assert!(
            m.contains("rounded to 1 sample (1 s, 0.3 s shorter)"),
            "{m}"
        );
        assert!(!m.contains("000000"), "{m}");
        // 0.025 s at T = 0.01 s: 2.5 samples, rounded half away to 3 samples (0.03 s, 0.005 s longer)
        let m = rounded_delay(0.025, 0.01).1.expect("a warning").message;
        assert!(
            m.contains("rounded to 3 samples (0.03 s, 0.005 s longer)"),
            "{m}"
        );
    }
}
