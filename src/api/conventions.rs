//! The `conventions` member of every response: the choices applied where MATLAB,
//! python-control and textbooks differ (docs/CONVENTIONS.md), so no client has to guess.

use std::borrow::Cow;
use std::collections::BTreeMap;

use crate::core::discretize::Method;

/// Convention name -> the choice applied (static text: no allocation per response).
pub type Conventions = BTreeMap<Cow<'static, str>, Cow<'static, str>>;

fn map(pairs: &[(&'static str, &'static str)]) -> Conventions {
    pairs
        .iter()
        .map(|&(k, v)| (Cow::Borrowed(k), Cow::Borrowed(v)))
        .collect()
}

const COEFFS: (&str, &str) = ("coefficient_order", "highest_power_first");

/// c2d conventions for one method.
pub fn c2d(method: Method) -> Conventions {
    let mut c = map(&[COEFFS, ("normalisation", "monic_den_common_power_removed")]);
    let delay = if method.exact_delay() {
        "exact_modified_z"
    } else {
        "rounded_to_whole_samples"
    };
    c.insert("fractional_delay".into(), delay.into());
    match method {
        Method::Impulse => {
            c.insert("impulse_scaling".into(), "T".into());
            c.insert("impulse_first_sample".into(), "T*g(0) (not halved)".into());
        }
        Method::Pulse => {
            c.insert("pulse_direct_term".into(), "Z{delta}=1".into());
            c.insert("pulse_definition".into(), "ideal_sampler_no_hold".into());
        }
        Method::Foh => {
            c.insert("foh".into(), "triangle_hold".into());
        }
        Method::Matched => {
            c.insert(
                "matched".into(),
                "matlab: zeros at z=-1 up to relative degree 1, low-frequency gain matched".into(),
            );
        }
        Method::Tustin { prewarp } => {
            c.insert(
                "tustin".into(),
                if prewarp.is_some() {
                    "s=(w/tan(wT/2))(z-1)/(z+1)".into()
                } else {
                    "s=(2/T)(z-1)/(z+1)".into()
                },
            );
        }
        Method::Simpson => {
            c.insert(
                "simpson".into(),
                "s=(3/T)(z^2-1)/(z^2+4z+1), order doubles".into(),
            );
        }
        _ => {}
    }
    if method.exact_delay() && matches!(method, Method::Zoh | Method::Foh) {
        c.insert(
            "fractional_delay_pole".into(),
            "extra pole at z=0 kept in den".into(),
        );
    }
    c
}

/// feedback conventions.
pub fn feedback(hybrid: bool, hold: &str) -> Conventions {
    let mut c = map(&[
        COEFFS,
        (
            "sign",
            "-1 = negative feedback: Y/R = C P / (1 - sign C P H)",
        ),
        (
            "cancellation",
            "none beyond common z^k / s^k (minreal is opt-in)",
        ),
        ("discrete_delays", "folded into den"),
        (
            "stable",
            "every closed-loop pole strictly inside (before any minreal)",
        ),
    ]);
    if hybrid {
        c.insert("hybrid_hold".into(), Cow::Owned(hold.to_string()));
        c.insert(
            "hybrid_sampling".into(),
            "plant replaced by its exact hold equivalent; output sampled at kT".into(),
        );
    }
    c
}

/// analyze conventions.
pub fn analyze(discrete: bool) -> Conventions {
    let mut c = map(&[
        COEFFS,
        ("boundary_tolerance", "1e-6*max(1,|p|)"),
        ("root_order", "by real part, then imaginary part"),
        ("type", "poles minus zeros at s=0 (z=1)"),
    ]);
    if discrete {
        c.insert(
            "partial_fractions".into(),
            "G(z)/z expanded (G = sum r z/(z-p)^k)".into(),
        );
        c.insert("modes".into(), "s = ln(z)/T, principal branch".into());
    } else {
        c.insert(
            "partial_fractions".into(),
            "G(s) = sum r/(s-p)^k + direct".into(),
        );
    }
    c
}

/// margins conventions.
pub fn margins() -> Conventions {
    map(&[
        ("margin_selection", "closest_to_0db"),
        ("phase_margin_range", "[-180, 180)"),
        ("delay_margin", "minimum over all gain crossovers"),
        ("phase_crossover_at_zero_and_nyquist", "counted"),
        (
            "crossings",
            "exact (polynomial roots or Brent), not read off a grid",
        ),
        (
            "stable",
            "closed-loop poles / Nyquist criterion, never from margin signs",
        ),
    ])
}

/// step conventions.
pub fn step(discrete: bool) -> Conventions {
    let mut c = map(&[
        (
            "rise_time",
            "first reach of the high level minus the last rise through the low level before it",
        ),
        (
            "settling_time",
            "last exit from the band |y - y_final| <= tol*|y_final|",
        ),
        ("overshoot_reference", "y_initial = 0"),
        ("unstable_info", "null"),
    ]);
    if discrete {
        c.insert(
            "discrete_settling".into(),
            "first sample from which every later sample stays in the band".into(),
        );
    } else {
        c.insert(
            "event_times".into(),
            "exact events of the analytic response (root-finding), not grid points".into(),
        );
    }
    c
}

/// simulate conventions (CONVENTIONS §5b).
pub fn simulate(discrete: bool) -> Conventions {
    let mut c = map(&[
        (
            "input",
            "causal (u = 0 for t < 0), entering behind the delay",
        ),
        ("output", "right-continuous at the delay"),
        (
            "final_value",
            "final value theorem after cancelling common roots; null when the limit does not exist",
        ),
    ]);
    if discrete {
        c.insert(
            "impulse_scaling".into(),
            "unit_sample (Z{delta}=1); impulse_scaling unit_area gives delta[k]/T".into(),
        );
        c.insert(
            "initial_conditions".into(),
            "past outputs y[-1..-n] of the difference equation, past inputs 0".into(),
        );
    } else {
        c.insert(
            "impulse_scaling".into(),
            "dirac; the direct term's A*D*delta(t - tau) reported as output_impulse, not in y"
                .into(),
        );
        c.insert(
            "initial_conditions".into(),
            "output derivatives y^(j)(0-): Y = G U e^{-tau s} + T(s)/A(s)".into(),
        );
        c.insert(
            "response".into(),
            "exact at the instants (no integration step); samples: foh = linear interpolation, zoh = held".into(),
        );
    }
    c
}

/// frequency conventions.
pub fn frequency() -> Conventions {
    map(&[
        (
            "phase",
            "degrees, unwrapped from the lowest frequency; integrators start at -90*type",
        ),
        (
            "bandwidth",
            "first frequency where |G| = |G(0)| - 3 dB, exact",
        ),
        ("units", "rad/s"),
    ])
}

const COMPARE: [(&str, &str); 6] = [
    (
        "equivalence",
        "same timebase, sample time, delay, order, gain (unless up_to_gain) and every pole and zero matched",
    ),
    (
        "discrete_delay",
        "z^-N and poles/zeros at z=0 (within 1e-9) counted together as one net delay in samples",
    ),
    (
        "cancellation",
        "minreal: a zero within cancel_tolerance*max(1,|p|) of a pole cancels (default 1e-6)",
    ),
    (
        "root_match",
        "coefficients (leading 1) within abs+rel|c_k|, or roots by optimal assignment (Hungarian) within abs+rel|p|; roots closer than 2 sqrt(rel)|p| compared as a group through the coefficients of their product",
    ),
    (
        "gain",
        "zpk gain k (leading num coefficient, monic den): |k_c-k_r| <= abs+rel|k_r|",
    ),
    (
        "max_relative_difference",
        "max over a 128-point log grid covering both systems' poles and zeros (discrete: to pi/T) of |G_c-G_r|/max(|G_r|, 1e-3 median|G_r|)",
    ),
];

/// compare conventions.
pub fn compare() -> Conventions {
    let mut c = map(&COMPARE);
    c.insert(
        "candidate_ts".into(),
        "an expression in z without ts takes the reference's ts".into(),
    );
    c
}

/// grade conventions.
pub fn grade() -> Conventions {
    let mut c = map(&COMPARE);
    c.insert(
        "answer_ts".into(),
        "a system answer in z without ts (an expression, or a bare string) takes the reference's ts".into(),
    );
    c.insert(
        "numbers".into(),
        "|a-e| <= abs + rel|e|; null (infinite/undefined) must be null; booleans and strings equal"
            .into(),
    );
    c.insert(
        "lists".into(),
        "same length; roots and per-pole objects matched by optimal assignment; real/imag relative to the magnitude".into(),
    );
    c.insert(
        "score".into(),
        "fraction of the answered fields that are correct".into(),
    );
    c
}

/// steady_state conventions.
pub fn steady_state(hybrid: bool, hold: &str) -> Conventions {
    let mut c = map(&[
        (
            "type",
            "max(q, 0), q = poles minus zeros of L = C P H at s=0 (z=1)",
        ),
        (
            "error_constants",
            "kp = lim L, kv = lim x L, ka = lim x^2 L with x = s (discrete (z-1)/T); null = infinite",
        ),
        (
            "errors",
            "e = r - y of the actual loop: lim (1 - Y/R) / x^i for r = t^i/i! (final value theorem)",
        ),
        (
            "disturbance",
            "lim y for a unit step at the plant input, r = 0",
        ),
        (
            "delays",
            "exact (Taylor series at the DC point); continuous loops with a delay: stable by the argument principle",
        ),
        (
            "unstable",
            "errors and disturbance null (no limit exists); constants still given",
        ),
    ]);
    if hybrid {
        c.insert("hybrid_hold".into(), Cow::Owned(hold.to_string()));
        c.insert(
            "hybrid_disturbance".into(),
            "w continuous and unsampled: the sampled output, Z{P/s} by the modified z-transform"
                .into(),
        );
    }
    c
}
