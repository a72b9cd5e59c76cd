//! `c2d`: a continuous system to a discrete one.

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{
    ContinuousOnly, SystemOut, SystemSpec, build_continuous, sample_time, system_out,
};
use super::{Limits, WarningOut, core_err};
use crate::core::discretize::{Method, c2d, split_delay};
use crate::error::ApiError;

/// `POST /v1/c2d` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct C2dRequest {
    /// The continuous system.
    pub system: SystemSpec,
    /// Sample time T > 0 in seconds.
    pub ts: f64,
    /// Method (default `zoh`); aliases accepted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Tustin prewarp frequency in rad/s, 0 < w < pi/T.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prewarp_frequency: Option<f64>,
}

/// `c2d` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct C2dResponse {
    /// The discrete system.
    pub system: SystemOut,
    /// The canonical name of the method applied.
    pub method: String,
    /// Warnings (e.g. a delay rounded to whole samples).
    pub warnings: Vec<WarningOut>,
    /// The conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// The method names accepted (canonical first, then aliases).
pub const METHOD_NAMES: &str = "zoh, foh, impulse, pulse, tustin (bilinear), matched, forward_euler (forward, left_rectangle), backward_euler (backward, right_rectangle), simpson";

/// Every method name and alias with the method it names (`prewarp` is set by
/// [`parse_method`]); the OpenAPI enum of `method` lists these names.
pub const METHOD_ALIASES: &[(&str, Method)] = &[
    ("zoh", Method::Zoh),
    ("zero_order_hold", Method::Zoh),
    ("foh", Method::Foh),
    ("first_order_hold", Method::Foh),
    ("triangle", Method::Foh),
    ("impulse", Method::Impulse),
    ("impulse_invariant", Method::Impulse),
    ("pulse", Method::Pulse),
    ("sampler", Method::Pulse),
    ("tustin", Method::Tustin { prewarp: None }),
    ("bilinear", Method::Tustin { prewarp: None }),
    ("trapezoid", Method::Tustin { prewarp: None }),
    ("matched", Method::Matched),
    ("forward_euler", Method::ForwardEuler),
    ("forward", Method::ForwardEuler),
    ("left_rectangle", Method::ForwardEuler),
    ("euler", Method::ForwardEuler),
    ("backward_euler", Method::BackwardEuler),
    ("backward", Method::BackwardEuler),
    ("right_rectangle", Method::BackwardEuler),
    ("simpson", Method::Simpson),
];

/// Parses a method name or alias (case-insensitive, '-' or ' ' as '_').
pub fn parse_method(name: &str, prewarp: Option<f64>, ptr: &str) -> Result<Method, ApiError> {
    // the canonical spelling needs no normalised copy
    let found = METHOD_ALIASES.iter().find(|(n, _)| *n == name).or_else(|| {
        let key = name.trim().to_ascii_lowercase().replace(['-', ' '], "_");
        METHOD_ALIASES.iter().find(|(n, _)| *n == key)
    });
    match found {
        Some((_, Method::Tustin { .. })) => Ok(Method::Tustin { prewarp }),
        Some((_, m)) => Ok(*m),
        None => Err(ApiError::invalid(
            ptr,
            format!("unknown method '{name}'; accepted: {METHOD_NAMES}"),
        )),
    }
}

/// The method when the request names none.
pub const DEFAULT_METHOD: &str = "zoh";

/// Orders up to this discretise in a few microseconds (a small matrix exponential).
const LIGHT_MAX_ORDER: usize = 10;

/// The `c2d` operation.
pub struct C2d;

impl Operation for C2d {
    const NAME: &'static str = "c2d";
    const SUMMARY: &'static str =
        "Continuous to discrete (every classic method, exact fractional delays)";
    type Request = C2dRequest;
    type Response = C2dResponse;

    fn run(req: &C2dRequest, limits: &Limits) -> Result<C2dResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &C2dRequest) -> bool {
        order::at_most(&req.system, LIGHT_MAX_ORDER)
    }

    fn summary(req: &C2dRequest) -> RequestSummary {
        RequestSummary {
            method: Some(req.method.clone().unwrap_or_else(|| DEFAULT_METHOD.into())),
            order: order::reported(&req.system),
        }
    }
}

/// Runs a c2d request.
pub fn run(req: &C2dRequest, limits: &Limits) -> Result<C2dResponse, ApiError> {
    let g = build_continuous(
        &req.system,
        "/system",
        limits,
        ContinuousOnly {
            op: "c2d",
            ts_home: "/ts",
        },
    )?;
    let ts = sample_time(req.ts, "/ts")?;
    if let Some(w) = req.prewarp_frequency
        && !w.is_finite()
    {
        return Err(ApiError::invalid(
            "/prewarp_frequency",
            "the prewarp frequency must be a finite number in rad/s",
        ));
    }
    let method = parse_method(
        req.method.as_deref().unwrap_or(DEFAULT_METHOD),
        req.prewarp_frequency,
        "/method",
    )?;
    if req.prewarp_frequency.is_some() && !matches!(method, Method::Tustin { .. }) {
        return Err(ApiError::invalid(
            "/prewarp_frequency",
            format!(
                "prewarp_frequency applies to tustin only, not to {}",
                method.name()
            ),
        ));
    }
    let split = split_delay(g.delay(), ts.get());
    if split.whole > limits.max_delay_samples {
        return Err(ApiError::invalid(
            "/system/delay",
            format!(
                "the delay is {} samples of T = {} s, above the limit of {} (configurable: max_delay_samples)",
                split.whole,
                ts.get(),
                limits.max_delay_samples
            ),
        ));
    }
    let out = c2d(&g, ts, method).map_err(|e| core_err(e, "/system"))?;
    Ok(C2dResponse {
        system: system_out(&out.system).map_err(|e| core_err(e, "/system"))?,
        method: method.name().to_string(),
        warnings: out.warnings.into_iter().map(WarningOut::from).collect(),
        conventions: conventions::c2d(method),
    })
}
