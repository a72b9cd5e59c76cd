//! `compare`: a candidate system (often a student's expression) against a reference, with
//! a verdict, a list of findings and a frequency-response closeness figure
//! (`core::compare` holds the rules).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{Complex, SystemOut, SystemSpec, build_system, system_out};
use super::{Limits, core_err};
use crate::core::compare::{
    CompareOptions, Comparison, DEFAULT_CANCEL_TOLERANCE, DEFAULT_REL, Finding, RootMatch, compare,
};
use crate::core::system::{Tf, Timebase};
use crate::error::ApiError;

/// A tolerance `{"rel", "abs"}` (absent members take the defaults).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// Relative tolerance (>= 0; default 1e-3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rel: Option<f64>,
    /// Absolute tolerance (>= 0; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abs: Option<f64>,
}

/// The tolerance applied.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct ToleranceOut {
    /// Relative tolerance.
    pub rel: f64,
    /// Absolute tolerance.
    pub abs: f64,
}

impl Default for ToleranceOut {
    fn default() -> Self {
        ToleranceOut {
            rel: DEFAULT_REL,
            abs: 0.0,
        }
    }
}

/// `POST /v1/compare` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CompareRequest {
    /// The reference system (any form).
    pub reference: SystemSpec,
    /// The candidate system (any form; an expression in z without ts takes the
    /// reference's ts).
    pub candidate: SystemSpec,
    /// Tolerance: `rel` (default 1e-3) for the gain, the roots and the sample time; `abs`
    /// (default 0) for the gain and the root distances.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Tolerance>,
    /// Cancel pole-zero pairs (minimal realisations) before comparing (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel: Option<bool>,
    /// The cancellation tolerance: a zero within `cancel_tolerance * max(1, |p|)` of a
    /// pole cancels it (default 1e-6; 0 <= t < 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel_tolerance: Option<f64>,
    /// Compare up to a constant gain (default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up_to_gain: Option<bool>,
}

/// A root pair that does not match, or a root without a partner.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct RootMatchOut {
    /// The reference's root (null: an extra root of the candidate).
    pub reference: Option<Complex>,
    /// The candidate's root (null: a root of the reference the candidate lacks).
    pub candidate: Option<Complex>,
    /// |candidate - reference| (null without a partner).
    pub distance: Option<f64>,
    /// Componentwise relative backward error of the candidate's root as a root of the
    /// reference polynomial (null without a partner).
    pub backward_error: Option<f64>,
}

/// One difference found.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FindingOut {
    /// `timebase_differs`, `sample_time_differs`, `delay_differs`, `order_differs`,
    /// `gain_differs`, `poles_differ`, `zeros_differ` or `not_proper`.
    pub code: String,
    /// A sentence.
    pub message: String,
    /// The reference's value (sample time s, delay samples/s, order, gain), if a number.
    pub reference: Option<f64>,
    /// The candidate's value, if a number.
    pub candidate: Option<f64>,
    /// candidate - reference (delay in samples or seconds, order, sample time).
    pub difference: Option<f64>,
    /// candidate / reference (gain, sample time).
    pub ratio: Option<f64>,
    /// The root pairs that differ (poles_differ / zeros_differ; conjugate pairs once, by
    /// their upper member).
    pub roots: Vec<RootMatchOut>,
}

/// The frequency grid of the closeness figure.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FrequencyGridOut {
    /// Lowest frequency (rad/s).
    pub w_min: f64,
    /// Highest frequency (rad/s; discrete: the reference's Nyquist frequency).
    pub w_max: f64,
    /// Log-spaced points.
    pub n_points: u32,
}

/// `compare` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct CompareResponse {
    /// No finding: the same system within the tolerance.
    pub equivalent: bool,
    /// Every difference, in the order timebase, sample time, delay, order, properness,
    /// gain, poles, zeros.
    pub findings: Vec<FindingOut>,
    /// candidate gain / reference gain (zpk gains; null when the reference's is 0).
    pub gain_ratio: Option<f64>,
    /// The closeness figure: max over the grid of |G_c - G_r| / max(|G_r|, 1e-3 median|G_r|)
    /// (null when the timebases differ).
    pub max_relative_difference: Option<f64>,
    /// The frequency (rad/s) of that maximum.
    pub worst_frequency: Option<f64>,
    /// The grid.
    pub frequency_grid: Option<FrequencyGridOut>,
    /// The reference after cancellation.
    pub reference: SystemOut,
    /// The candidate after cancellation.
    pub candidate: SystemOut,
    /// The tolerance applied.
    pub tolerance: ToleranceOut,
    /// The cancellation tolerance applied (null: no cancellation).
    pub cancel_tolerance: Option<f64>,
    /// Whether the gain was ignored.
    pub up_to_gain: bool,
    /// The conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

fn nonnegative(v: Option<f64>, default: f64, ptr: &str, what: &str) -> Result<f64, ApiError> {
    match v {
        None => Ok(default),
        Some(x) if x.is_finite() && x >= 0.0 => Ok(x),
        Some(x) => Err(ApiError::invalid(
            ptr,
            format!("{what} must be a finite number >= 0 (got {x})"),
        )),
    }
}

/// Validates a tolerance found at `ptr`, filling absent members from `base`.
pub fn tolerance_of(
    t: Option<&Tolerance>,
    base: ToleranceOut,
    ptr: &str,
) -> Result<ToleranceOut, ApiError> {
    let Some(t) = t else { return Ok(base) };
    Ok(ToleranceOut {
        rel: nonnegative(
            t.rel,
            base.rel,
            &format!("{ptr}/rel"),
            "the relative tolerance",
        )?,
        abs: nonnegative(
            t.abs,
            base.abs,
            &format!("{ptr}/abs"),
            "the absolute tolerance",
        )?,
    })
}

/// The cancellation setting of a request: `Some(tol)` or `None` (no cancellation).
pub fn cancel_of(cancel: Option<bool>, tol: Option<f64>) -> Result<Option<f64>, ApiError> {
    if let Some(t) = tol
        && !(t.is_finite() && (0.0..1.0).contains(&t))
    {
        return Err(ApiError::invalid(
            "/cancel_tolerance",
            format!("the cancellation tolerance must be a number with 0 <= t < 1 (got {t})"),
        ));
    }
    if cancel == Some(false) {
        if tol.is_some() {
            return Err(ApiError::invalid(
                "/cancel_tolerance",
                "cancel_tolerance applies only when cancel is true (the default)",
            ));
        }
        return Ok(None);
    }
    Ok(Some(tol.unwrap_or(DEFAULT_CANCEL_TOLERANCE)))
}

/// Builds a candidate system found at `ptr`: as [`build_system`], except that an expression
/// in `z` without `ts` takes the reference's sample time (a student types `0.5/(z-0.3)`,
/// not the sample time).
pub fn build_candidate(
    spec: &SystemSpec,
    ptr: &str,
    reference: Timebase,
    limits: &Limits,
) -> Result<Tf, ApiError> {
    if spec.ts.is_none()
        && let (Some(e), Some(ts)) = (&spec.expr, reference.ts())
        && e.contains('z')
    {
        let mut s = spec.clone();
        s.ts = Some(ts);
        return build_system(&s, ptr, limits);
    }
    build_system(spec, ptr, limits)
}

fn root_out(m: &RootMatch) -> RootMatchOut {
    RootMatchOut {
        reference: m.reference.map(Complex::from),
        candidate: m.candidate.map(Complex::from),
        distance: m.distance,
        backward_error: m.backward_error,
    }
}

fn finding_out(f: &Finding) -> FindingOut {
    FindingOut {
        code: f.code.code().to_string(),
        message: f.message.clone(),
        reference: f.reference,
        candidate: f.candidate,
        difference: f.difference,
        ratio: f.ratio,
        roots: f.roots.iter().map(root_out).collect(),
    }
}

/// The response object of a comparison.
pub fn comparison_out(
    c: &Comparison,
    tol: ToleranceOut,
    o: &CompareOptions,
) -> Result<CompareResponse, ApiError> {
    let r = c.response;
    Ok(CompareResponse {
        equivalent: c.equivalent,
        findings: c.findings.iter().map(finding_out).collect(),
        gain_ratio: c.gain_ratio,
        max_relative_difference: r.map(|x| x.max_relative),
        worst_frequency: r.map(|x| x.frequency),
        frequency_grid: r.map(|x| FrequencyGridOut {
            w_min: x.w_min,
            w_max: x.w_max,
            n_points: x.points as u32,
        }),
        reference: system_out(&c.reference).map_err(|e| core_err(e, "/reference"))?,
        candidate: system_out(&c.candidate).map_err(|e| core_err(e, "/candidate"))?,
        tolerance: tol,
        cancel_tolerance: o.cancel_tolerance,
        up_to_gain: o.up_to_gain,
        conventions: conventions::compare(),
    })
}

/// Compares two built systems with a validated tolerance and options.
pub fn compare_systems(
    reference: &Tf,
    candidate: &Tf,
    tol: ToleranceOut,
    cancel_tolerance: Option<f64>,
    up_to_gain: bool,
    ptr: &str,
) -> Result<CompareResponse, ApiError> {
    let o = CompareOptions {
        rel: tol.rel,
        abs: tol.abs,
        cancel_tolerance,
        up_to_gain,
    };
    let c = compare(reference, candidate, &o).map_err(|e| core_err(e, ptr))?;
    comparison_out(&c, tol, &o)
}

/// Pairs of systems up to this order compare in a few tens of microseconds.
const LIGHT_MAX_ORDER: usize = 10;

/// The `compare` operation.
pub struct Compare;

impl Operation for Compare {
    const NAME: &'static str = "compare";
    const SUMMARY: &'static str = "A candidate system against a reference: equivalent or not, with findings (timebase, sample time, delay, order, gain, poles, zeros, properness) and a frequency-response closeness figure";
    type Request = CompareRequest;
    type Response = CompareResponse;

    fn run(req: &CompareRequest, limits: &Limits) -> Result<CompareResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &CompareRequest) -> bool {
        order::at_most(&req.reference, LIGHT_MAX_ORDER)
            && order::at_most(&req.candidate, LIGHT_MAX_ORDER)
    }

    fn summary(req: &CompareRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.reference),
        }
    }

    fn response_numbers(_resp: &CompareResponse) -> usize {
        64
    }
}

/// Runs a compare request.
pub fn run(req: &CompareRequest, limits: &Limits) -> Result<CompareResponse, ApiError> {
    let reference = build_system(&req.reference, "/reference", limits)?;
    let candidate = build_candidate(&req.candidate, "/candidate", reference.timebase(), limits)?;
    let tol = tolerance_of(
        req.tolerance.as_ref(),
        ToleranceOut::default(),
        "/tolerance",
    )?;
    let cancel = cancel_of(req.cancel, req.cancel_tolerance)?;
    compare_systems(
        &reference,
        &candidate,
        tol,
        cancel,
        req.up_to_gain.unwrap_or(false),
        "/candidate",
    )
}
