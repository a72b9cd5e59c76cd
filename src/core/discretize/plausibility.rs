//! Is a sample time plausible for a continuous system? Warnings, not errors: a sample time
//! far beyond every time constant (every pole maps to about z = 0: the discrete model is
//! little more than a static gain), far below them (every pole piles up at z = 1, where the
//! denominator's coefficients keep few significant digits of them), and discrete
//! coefficients that underflow. The sentences give the numbers and what was probably meant
//! (a sample time written in milliseconds, or a tenth of the fastest time constant).
//!
//! The time constants are those of the poles `p` of G(s) other than integrators: the decay
//! time `1/|Re p|` for the mapping `z = e^{pT}` (|z| = e^{Re p T}), the natural period
//! `1/|p|` for how finely T resolves a mode.

use super::Warning;
use crate::core::C64;
use crate::core::system::Tf;
use crate::core::system::display::format_sig;

/// "Far beyond": `T >= FAR_ABOVE / |Re p|` for every pole (all stable): every image
/// `|z| = e^{Re p T} <= e^-20 ~ 2e-9`, below the 1e-8 relative accuracy that any fitted
/// or measured model carries, so the discrete poles are indistinguishable from z = 0. Rules
/// of thumb sample 4 to 20 times per time constant; 20 time constants per sample is a
/// factor of 80 to 400 beyond the slowest of them, well past a deliberate choice.
pub const FAR_ABOVE: f64 = 20.0;

/// "Far below": `|p| T <= FAR_BELOW` for every pole: every image lies within 1e-4 of
/// z = 1 (`e^{pT} - 1 ~ pT`), 10 000 samples per fastest time constant, some 500 times
/// the densest rule of thumb; an order-n denominator then carries the poles in its
/// coefficients' last digits only (about 16 - 4n significant digits of `pT` survive in
/// double precision), so a sample time this small is a unit slip or calls for a
/// continuous (or delta-operator) model.
pub const FAR_BELOW: f64 = 1e-4;

/// A non-zero discrete coefficient below this fraction of the largest of its polynomial is
/// numerical dust: 1e-30 is 14 orders below the rounding (2.2e-16) of the larger
/// coefficients it is added to (for a c2d result it is `e^{pT}` of a pole with
/// `|Re p| T >= 69`).
pub const NEGLIGIBLE_COEFFICIENT: f64 = 1e-30;

/// The sample time suggested instead: this fraction of the fastest time constant `1/|p|`
/// (10 samples per time constant, inside the rules of thumb of 4 to 20).
pub const SUGGESTED_FRACTION: f64 = 0.1;

/// Seconds per millisecond: a sample time written in milliseconds is 1000 times too long.
const MS: f64 = 1e-3;

/// Poles `|p| <= INTEGRATOR * max|p|` (or exactly 0) are integrators: no time constant.
const INTEGRATOR: f64 = 1e-12;

/// Where a sample time falls against the time constants of a set of poles.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Verdict {
    /// Neither far beyond nor far below (or no time constant at all).
    Plausible,
    /// Far beyond every time constant.
    Long,
    /// Far below every time constant.
    Short,
}

/// The poles that have a time constant (integrators dropped).
fn dynamic(poles: &[C64]) -> Vec<C64> {
    let scale = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    poles
        .iter()
        .copied()
        .filter(|p| p.norm() > INTEGRATOR * scale && p.norm() > 0.0)
        .collect()
}

fn verdict(poles: &[C64], ts: f64) -> Verdict {
    if poles.is_empty() || !(ts > 0.0 && ts.is_finite()) {
        return Verdict::Plausible;
    }
    if poles.iter().all(|p| p.re * ts <= -FAR_ABOVE) {
        return Verdict::Long;
    }
    if poles.iter().all(|p| p.norm() * ts <= FAR_BELOW) {
        return Verdict::Short;
    }
    Verdict::Plausible
}

/// What was probably meant instead of `ts`: the same number in milliseconds when that
/// is plausible (`from_ms`), else a tenth of the fastest time constant.
fn suggestion(poles: &[C64], ts: f64, from_ms: bool) -> String {
    let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    let tau = 1.0 / fastest;
    let ms = ts * MS;
    if from_ms && verdict(poles, ms) == Verdict::Plausible {
        return format!(
            "did you mean ts: {} ({} ms)? ts is in seconds",
            format_sig(ms, 4),
            format_sig(ts, 4)
        );
    }
    format!(
        "a sample time near {} s (a tenth of the fastest time constant, {} s) resolves every mode",
        format_sig(SUGGESTED_FRACTION * tau, 2),
        format_sig(tau, 4)
    )
}

/// The warnings about sample time `ts` (seconds) for the continuous system `g` whose
/// discretisation is `discrete` (see the module documentation and the constants for the
/// criteria). Empty when T is plausible or `g` has no time constant.
pub fn sample_time_warnings(g: &Tf, ts: f64, discrete: &Tf) -> Vec<Warning> {
    let mut out = Vec::new();
    let poles = g.pole_slice().map(dynamic).unwrap_or_default();
    match verdict(&poles, ts) {
        Verdict::Plausible => {}
        Verdict::Long => {
            // the slowest decay sets the largest image |z| = e^{-T/tau}
            let slowest = poles.iter().map(|p| -p.re).fold(f64::INFINITY, f64::min);
            let tau = 1.0 / slowest;
            out.push(Warning {
                code: "sample_time_long",
                message: format!(
                    "T = {} s is {} times the slowest time constant of the system ({} s): every pole maps to about z = 0 (|z| <= {}), so the discrete model is little more than a static gain; {}",
                    format_sig(ts, 4),
                    format_sig(ts / tau, 3),
                    format_sig(tau, 4),
                    format_sig((-ts / tau).exp(), 2),
                    suggestion(&poles, ts, true)
                ),
            });
        }
        Verdict::Short => {
            let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
            let tau = 1.0 / fastest;
            out.push(Warning {
                code: "sample_time_short",
                message: format!(
                    "T = {} s is {} of the fastest time constant of the system ({} s): every pole maps to within {} of z = 1, where the denominator keeps few significant digits of them; {} (or is the system written in another time unit than seconds?)",
                    format_sig(ts, 4),
                    format_sig(ts / tau, 2),
                    format_sig(tau, 4),
                    format_sig((fastest * ts).exp_m1().abs().max(fastest * ts), 2),
                    suggestion(&poles, ts, false)
                ),
            });
        }
    }
    // (listed only when there is one: the common answer allocates nothing)
    let (num, den) = (discrete.num().coeffs(), discrete.den().coeffs());
    let tiny: Vec<f64> = if any_negligible(num) || any_negligible(den) {
        negligible(num).into_iter().chain(negligible(den)).collect()
    } else {
        Vec::new()
    };
    let lost = poles.iter().any(|p| p.re * ts < f64::MIN_POSITIVE.ln());
    if !tiny.is_empty() || lost {
        let shown: Vec<String> = tiny.iter().take(4).map(|&c| format_sig(c, 4)).collect();
        let what = if tiny.is_empty() {
            "some discrete coefficients underflow to 0".to_string()
        } else {
            format!(
                "the discrete coefficient{} {}{} {} below {} times the largest of {}",
                if tiny.len() == 1 { "" } else { "s" },
                shown.join(", "),
                if tiny.len() > shown.len() {
                    ", ..."
                } else {
                    ""
                },
                if tiny.len() == 1 { "is" } else { "are" },
                format_sig(NEGLIGIBLE_COEFFICIENT, 1),
                if tiny.len() == 1 {
                    "its polynomial"
                } else {
                    "their polynomial"
                }
            )
        };
        let fastest_decay = poles
            .iter()
            .map(|p| -p.re)
            .fold(f64::NEG_INFINITY, f64::max);
        out.push(Warning {
            code: "coefficients_underflow",
            message: format!(
                "{what}: they carry no information in double precision (e^(pT) of the fastest-decaying pole, p = {} at T = {} s, is {}); a shorter T keeps them",
                format_sig(-fastest_decay, 4),
                format_sig(ts, 4),
                format_sig((-fastest_decay * ts).exp(), 2)
            ),
        });
    }
    out
}

/// The non-zero coefficients below [`NEGLIGIBLE_COEFFICIENT`] times the largest (or
/// subnormal).
fn negligible(c: &[f64]) -> Vec<f64> {
    let max = max_abs(c);
    c.iter()
        .copied()
        .filter(|&x| is_negligible(x, max))
        .collect()
}

/// Whether [`negligible`] of `c` is not empty.
fn any_negligible(c: &[f64]) -> bool {
    let max = max_abs(c);
    c.iter().any(|&x| is_negligible(x, max))
}

fn max_abs(c: &[f64]) -> f64 {
    c.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

/// A nonzero coefficient below [`NEGLIGIBLE_COEFFICIENT`] times the largest `max` of its
/// polynomial, or below the smallest normal double.
fn is_negligible(x: f64, max: f64) -> bool {
    x != 0.0 && (x.abs() < NEGLIGIBLE_COEFFICIENT * max || x.abs() < f64::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::discretize::{Method, c2d};
    use crate::core::poly::Poly;
    use crate::core::system::{SampleTime, Timebase};

    /// 1/((s+1)(s+2)): time constants 1 s and 0.5 s.
    fn g() -> Tf {
        Tf::new(
            Poly::new(vec![1.0]),
            Poly::new(vec![1.0, 3.0, 2.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap()
    }

    fn warnings(g: &Tf, ts: f64) -> Vec<Warning> {
        let out = c2d(g, SampleTime::new(ts).unwrap(), Method::Zoh).unwrap();
        out.warnings
    }

    #[test]
    fn a_sample_time_in_milliseconds_is_named() {
        let w = warnings(&g(), 100.0);
        let long = w
            .iter()
            .find(|w| w.code == "sample_time_long")
            .expect("long");
        // slowest time constant 1 s, largest image e^-100 = 3.7e-44
        assert!(
            long.message.contains("T = 100 s is 100 times"),
            "{}",
            long.message
        );
        assert!(long.message.contains("(1 s)"), "{}", long.message);
        assert!(long.message.contains("|z| <= 3.7e-44"), "{}", long.message);
        assert!(
            long.message.contains("did you mean ts: 0.1 (100 ms)?"),
            "{}",
            long.message
        );
        // the zoh coefficients e^-100 ~ 1e-44 are dust next to the leading 1
        let under = w
            .iter()
            .find(|w| w.code == "coefficients_underflow")
            .expect("underflow");
        assert!(under.message.contains("below 1e-30"), "{}", under.message);
        // the fastest decay, p = -2, gives the smallest image: e^-200 = 1.4e-87
        assert!(
            under.message.contains("p = -2 at T = 100 s, is 1.4e-87"),
            "{}",
            under.message
        );
    }

    #[test]
    fn a_plausible_sample_time_warns_of_nothing() {
        for ts in [0.01, 0.1, 1.0, 5.0] {
            assert!(warnings(&g(), ts).is_empty(), "T = {ts}");
        }
        // an integrator alone has no time constant
        let i = Tf::new(
            Poly::new(vec![1.0]),
            Poly::new(vec![1.0, 0.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        assert!(warnings(&i, 1e6).is_empty());
        assert!(warnings(&i, 1e-9).is_empty());
    }

    #[test]
    fn the_thresholds_are_where_the_constants_say() {
        // slowest decay 1/s: long from T = 20 s on (e^-20 = 2.1e-9), not at 19 s
        let codes =
            |ts: f64| -> Vec<&'static str> { warnings(&g(), ts).iter().map(|w| w.code).collect() };
        assert!(codes(20.0).contains(&"sample_time_long"));
        assert!(!codes(19.0).contains(&"sample_time_long"));
        // fastest |p| = 2/s: short from T = 5e-5 s on (|p| T = 1e-4), not at 6e-5 s
        assert!(codes(5e-5).contains(&"sample_time_short"));
        assert!(!codes(6e-5).contains(&"sample_time_short"));
    }

    #[test]
    fn a_tiny_sample_time_suggests_a_tenth_of_the_fastest_time_constant() {
        let w = warnings(&g(), 1e-6);
        let short = w
            .iter()
            .find(|w| w.code == "sample_time_short")
            .expect("short");
        // fastest time constant 1/2 s; |e^{-2e-6} - 1| = 2e-6
        assert!(
            short.message.contains("T = 1e-6 s is 2e-6 of"),
            "{}",
            short.message
        );
        assert!(short.message.contains("(0.5 s)"), "{}", short.message);
        assert!(
            short.message.contains("within 2e-6 of z = 1"),
            "{}",
            short.message
        );
        assert!(short.message.contains("near 0.05 s"), "{}", short.message);
    }

    #[test]
    fn one_pole_far_beyond_the_sample_rate_underflows() {
        // (s+1000)(s+1), T = 1: e^-1000 underflows to 0 while e^-1 is fine
        let g = Tf::new(
            Poly::new(vec![1000.0]),
            Poly::new(vec![1.0, 1001.0, 1000.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        let w = warnings(&g, 1.0);
        assert_eq!(
            w.iter().map(|w| w.code).collect::<Vec<_>>(),
            vec!["coefficients_underflow"]
        );
        assert!(
            w[0].message.contains("p = -1000 at T = 1 s"),
            "{}",
            w[0].message
        );
    }
}
