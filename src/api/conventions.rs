//! The `conventions` member of every response: the choices applied where MATLAB,
//! python-control and textbooks differ (docs/CONVENTIONS.md), so no client has to guess.
//!
//! Most sets depend only on which variant of an operation ran (the c2d method, a discrete or
//! continuous system), so each such set is built and rendered to JSON once per process and
//! every response shares it: building the sorted map and escaping its ~250 bytes of text
//! were 7 % of a c2d item in `pulso batch` (`perf`). The bytes written are those of the map
//! serialised afresh (tested below).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::value::RawValue;

use crate::core::discretize::Method;
use crate::core::interconnect::{LoopInput, LoopOutput};

/// Convention name -> the choice applied (static text: no allocation per response).
pub type ConventionMap = BTreeMap<Cow<'static, str>, Cow<'static, str>>;

/// The conventions of a response: a JSON object of convention name -> choice, in name
/// order. Reads as its map ([`std::ops::Deref`]).
#[derive(Clone, Debug)]
pub struct Conventions {
    /// A set fixed by the variant of the operation, built and rendered once; when set,
    /// `own` is empty and unused.
    shared: Option<&'static Rendered>,
    /// A set with request-dependent text (the hybrid hold), or one edited after building.
    own: ConventionMap,
}

/// A set and its JSON text (serde_json's encoding of the map).
#[derive(Debug)]
struct Rendered {
    map: ConventionMap,
    json: Option<Box<RawValue>>,
}

impl Conventions {
    /// The set built by `build`, built and rendered once in `cell` (one cell per variant).
    fn shared(cell: &'static OnceLock<Rendered>, build: impl FnOnce() -> ConventionMap) -> Self {
        let rendered = cell.get_or_init(|| {
            let map = build();
            let json = serde_json::to_string(&map)
                .ok()
                .and_then(|t| RawValue::from_string(t).ok());
            Rendered { map, json }
        });
        Conventions {
            shared: Some(rendered),
            own: ConventionMap::new(),
        }
    }

    /// A set built for this response.
    fn owned(map: ConventionMap) -> Self {
        Conventions {
            shared: None,
            own: map,
        }
    }

    /// Empties the set (a shared set is let go, not copied).
    pub fn clear(&mut self) {
        self.shared = None;
        self.own.clear();
    }

    /// The map, to edit (a shared set is copied first).
    pub fn to_mut(&mut self) -> &mut ConventionMap {
        if let Some(r) = self.shared.take() {
            self.own = r.map.clone();
        }
        &mut self.own
    }
}

impl std::ops::Deref for Conventions {
    type Target = ConventionMap;

    fn deref(&self) -> &ConventionMap {
        self.shared.map_or(&self.own, |r| &r.map)
    }
}

impl PartialEq for Conventions {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl Serialize for Conventions {
    /// A shared set writes its remembered text (serde_json, and `serde_json::to_value`,
    /// take it as it is: the same bytes as the map; other formats are not used for
    /// responses), any other set its map.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.shared.and_then(|r| r.json.as_ref()) {
            Some(text) => text.serialize(s),
            None => (**self).serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Conventions {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        ConventionMap::deserialize(d).map(Conventions::owned)
    }
}

/// One cell per variant of a set: `cells!(N)` is `[OnceLock<Rendered>; N]`, empty.
macro_rules! cells {
    ($n:expr) => {{
        static CELLS: [OnceLock<Rendered>; $n] = [const { OnceLock::new() }; $n];
        &CELLS
    }};
}

fn map(pairs: &[(&'static str, &'static str)]) -> ConventionMap {
    pairs
        .iter()
        .map(|&(k, v)| (Cow::Borrowed(k), Cow::Borrowed(v)))
        .collect()
}

const COEFFS: (&str, &str) = ("coefficient_order", "highest_power_first");

/// c2d conventions for one method.
fn c2d_map(method: Method) -> ConventionMap {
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
fn feedback_map(hybrid: bool, hold: &str) -> ConventionMap {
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
fn analyze_map(discrete: bool) -> ConventionMap {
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
fn margins_map() -> ConventionMap {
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
fn step_map(discrete: bool) -> ConventionMap {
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
fn simulate_map(discrete: bool) -> ConventionMap {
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
fn frequency_map() -> ConventionMap {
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
fn compare_map() -> ConventionMap {
    let mut c = map(&COMPARE);
    c.insert(
        "candidate_ts".into(),
        "an expression in z without ts takes the reference's ts".into(),
    );
    c
}

/// grade conventions.
fn grade_map() -> ConventionMap {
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
fn steady_state_map(hybrid: bool, hold: &str) -> ConventionMap {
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

/// c2d conventions for one method (shared per method; tustin with and without prewarp).
pub fn c2d(method: Method) -> Conventions {
    let key = match method {
        Method::Zoh => 0,
        Method::Foh => 1,
        Method::Impulse => 2,
        Method::Pulse => 3,
        Method::Tustin { prewarp: None } => 4,
        Method::Tustin { prewarp: Some(_) } => 5,
        Method::Matched => 6,
        Method::ForwardEuler => 7,
        Method::BackwardEuler => 8,
        Method::Simpson => 9,
    };
    Conventions::shared(&cells!(10)[key], || c2d_map(method))
}

/// The transfer from `input` to `output` (`Y/R`, `E/W`, ...: `loop_transfer`) and its place
/// among the six.
fn loop_transfer(input: LoopInput, output: LoopOutput) -> (usize, &'static str) {
    match (input, output) {
        (LoopInput::R, LoopOutput::Y) => (0, "Y/R"),
        (LoopInput::R, LoopOutput::E) => (1, "E/R"),
        (LoopInput::R, LoopOutput::U) => (2, "U/R"),
        (LoopInput::W, LoopOutput::Y) => (3, "Y/W"),
        (LoopInput::W, LoopOutput::E) => (4, "E/W"),
        (LoopInput::W, LoopOutput::U) => (5, "U/W"),
    }
}

/// feedback conventions for the loop transfer from `input` to `output`; shared per transfer
/// when not hybrid (the hybrid set names the hold).
pub fn feedback(hybrid: bool, hold: &str, input: LoopInput, output: LoopOutput) -> Conventions {
    let (key, transfer) = loop_transfer(input, output);
    let with_transfer = |mut c: ConventionMap| {
        c.insert("loop_transfer".into(), transfer.into());
        c
    };
    if hybrid {
        Conventions::owned(with_transfer(feedback_map(true, hold)))
    } else {
        Conventions::shared(&cells!(6)[key], || with_transfer(feedback_map(false, "")))
    }
}

/// analyze conventions.
pub fn analyze(discrete: bool) -> Conventions {
    Conventions::shared(&cells!(2)[usize::from(discrete)], || analyze_map(discrete))
}

/// margins conventions.
pub fn margins() -> Conventions {
    Conventions::shared(&cells!(1)[0], margins_map)
}

/// step conventions.
pub fn step(discrete: bool) -> Conventions {
    Conventions::shared(&cells!(2)[usize::from(discrete)], || step_map(discrete))
}

/// simulate conventions (CONVENTIONS §5b).
pub fn simulate(discrete: bool) -> Conventions {
    Conventions::shared(&cells!(2)[usize::from(discrete)], || simulate_map(discrete))
}

/// frequency conventions.
pub fn frequency() -> Conventions {
    Conventions::shared(&cells!(1)[0], frequency_map)
}

/// compare conventions.
pub fn compare() -> Conventions {
    Conventions::shared(&cells!(1)[0], compare_map)
}

/// grade conventions.
pub fn grade() -> Conventions {
    Conventions::shared(&cells!(1)[0], grade_map)
}

/// steady_state conventions (shared when not hybrid: the hybrid set names the hold).
pub fn steady_state(hybrid: bool, hold: &str) -> Conventions {
    if hybrid {
        Conventions::owned(steady_state_map(true, hold))
    } else {
        Conventions::shared(&cells!(1)[0], || steady_state_map(false, ""))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every set, shared or not, as the door would write it and as its map would be.
    fn every_set() -> Vec<Conventions> {
        // every method the API accepts (each alias names one), and a prewarped tustin
        let methods = crate::api::c2d::METHOD_ALIASES
            .iter()
            .map(|&(_, m)| m)
            .chain([Method::Tustin { prewarp: Some(2.0) }]);
        let mut all: Vec<Conventions> = methods.map(c2d).collect();
        for b in [false, true] {
            all.extend([
                feedback(b, "foh", LoopInput::R, LoopOutput::Y),
                feedback(b, "zoh", LoopInput::W, LoopOutput::U),
                analyze(b),
                step(b),
                simulate(b),
                steady_state(b, "zoh"),
            ]);
        }
        all.extend([margins(), frequency(), compare(), grade()]);
        all
    }

    #[test]
    fn shared_sets_write_the_bytes_of_their_map() {
        for c in every_set() {
            let map: &ConventionMap = &c;
            let want = serde_json::to_string(map).unwrap();
            assert_eq!(serde_json::to_string(&c).unwrap(), want);
            let mut out = b"[".to_vec();
            crate::api::json_out::write_json(&mut out, &c).unwrap();
            assert_eq!(&out[1..], want.as_bytes());
            assert_eq!(
                serde_json::to_value(&c).unwrap(),
                serde_json::to_value(map).unwrap()
            );
            let back: Conventions = serde_json::from_str(&want).unwrap();
            assert_eq!(back, c);
        }
    }

    #[test]
    fn each_variant_has_its_own_set() {
        let tustin = c2d(Method::Tustin { prewarp: None });
        let prewarped = c2d(Method::Tustin { prewarp: Some(2.0) });
        assert_eq!(tustin["tustin"], "s=(2/T)(z-1)/(z+1)");
        assert_eq!(prewarped["tustin"], "s=(w/tan(wT/2))(z-1)/(z+1)");
        assert_eq!(c2d(Method::Zoh)["fractional_delay"], "exact_modified_z");
        assert!(!c2d(Method::Zoh).contains_key("tustin"));
        assert!(step(true).contains_key("discrete_settling"));
        assert!(step(false).contains_key("event_times"));
        assert_eq!(
            feedback(true, "foh", LoopInput::R, LoopOutput::Y)["hybrid_hold"],
            "foh"
        );
        let transfers = [
            (LoopInput::R, LoopOutput::Y, "Y/R"),
            (LoopInput::R, LoopOutput::E, "E/R"),
            (LoopInput::R, LoopOutput::U, "U/R"),
            (LoopInput::W, LoopOutput::Y, "Y/W"),
            (LoopInput::W, LoopOutput::E, "E/W"),
            (LoopInput::W, LoopOutput::U, "U/W"),
        ];
        for (i, o, name) in transfers {
            assert_eq!(feedback(false, "", i, o)["loop_transfer"], name);
            assert_eq!(feedback(true, "zoh", i, o)["loop_transfer"], name);
        }
        assert_eq!(steady_state(true, "zoh")["hybrid_hold"], "zoh");
        assert!(!feedback(false, "", LoopInput::R, LoopOutput::Y).contains_key("hybrid_hold"));
    }

    #[test]
    fn editing_a_shared_set_leaves_the_shared_one_alone() {
        let mut c = margins();
        c.clear();
        assert!(c.is_empty());
        assert_eq!(serde_json::to_string(&c).unwrap(), "{}");
        let mut d = step(true);
        d.to_mut().insert("extra".into(), "x".into());
        assert_eq!(d["extra"], "x");
        assert!(
            serde_json::to_string(&d)
                .unwrap()
                .contains(r#""extra":"x""#)
        );
        assert!(!margins().is_empty());
        assert!(!step(true).contains_key("extra"));
    }
}
