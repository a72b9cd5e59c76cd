//! `step`: the step response and its information (docs/CONVENTIONS.md §5).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{SystemSpec, build_system};
use super::{Limits, core_err};
use crate::core::timeresp::{StepOptions, step};
use crate::error::ApiError;

/// `POST /v1/step` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StepRequest {
    /// The system.
    pub system: SystemSpec,
    /// Horizon in seconds (automatic when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_final: Option<f64>,
    /// Time step in seconds (continuous only; automatic when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Number of points (instead of dt).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_points: Option<u64>,
    /// Settling band as a fraction of |y_final|, in (0, 1); default 0.02.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_tolerance: Option<f64>,
    /// Rise-time limits [lo, hi], 0 < lo < hi < 1; default [0.1, 0.9].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rise_time_limits: Option<Vec<f64>>,
    /// Step amplitude; default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
}

/// Step information; null where it does not exist.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct StepInfoOut {
    /// Rise time (s).
    pub rise_time: Option<f64>,
    /// Settling time (s).
    pub settling_time: Option<f64>,
    /// Min of y over [t_hi, t_final].
    pub settling_min: Option<f64>,
    /// Max of y over [t_hi, t_final].
    pub settling_max: Option<f64>,
    /// Percent.
    pub overshoot: Option<f64>,
    /// Percent.
    pub undershoot: Option<f64>,
    /// max |y|.
    pub peak: Option<f64>,
    /// Its first time (s).
    pub peak_time: Option<f64>,
    /// amplitude * DC gain.
    pub steady_state: Option<f64>,
}

/// `step` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct StepResponse {
    /// Time instants (s).
    #[serde(serialize_with = "super::grid_json_cache::serialize")]
    pub t: Vec<f64>,
    /// Output.
    pub y: Vec<f64>,
    /// Step information.
    pub info: StepInfoOut,
    /// All poles strictly stable.
    pub stable: bool,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

fn positive(v: Option<f64>, ptr: &str, what: &str) -> Result<Option<f64>, ApiError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(ApiError::invalid(
            ptr,
            format!("{what} must be a finite number > 0 (got {x})"),
        )),
        _ => Ok(v),
    }
}

/// A validated `(t_final, dt, n_points)`.
pub type Grid = (Option<f64>, Option<f64>, Option<usize>);

/// The validated time grid of a request (`t_final`, `dt`, `n_points`, CONVENTIONS §5)
/// against the system's timebase, shared by `step` and `simulate`.
pub fn grid_options(
    t_final: Option<f64>,
    dt: Option<f64>,
    n_points: Option<u64>,
    discrete: bool,
    ts: Option<f64>,
    limits: &Limits,
) -> Result<Grid, ApiError> {
    let t_final = positive(t_final, "/t_final", "t_final")?;
    let dt = positive(dt, "/dt", "dt")?;
    if let Some(tf) = t_final
        && tf > 1e12
    {
        return Err(ApiError::invalid(
            "/t_final",
            "t_final is absurdly large (limit 1e12 s)",
        ));
    }
    if discrete
        && let (Some(d), Some(t)) = (dt, ts)
        && (d - t).abs() > 1e-12 * t
    {
        return Err(ApiError::invalid(
            "/dt",
            format!("a discrete system is sampled at its ts = {t} s; omit dt"),
        ));
    }
    let n_points = match n_points {
        Some(n) if n < 2 => {
            return Err(ApiError::invalid(
                "/n_points",
                "n_points must be at least 2",
            ));
        }
        Some(n) if n > limits.max_points as u64 => {
            return Err(ApiError::invalid(
                "/n_points",
                format!(
                    "n_points {n} is above the limit of {} (configurable: max_points)",
                    limits.max_points
                ),
            ));
        }
        Some(n) => Some(n as usize),
        None => None,
    };
    if dt.is_some() && n_points.is_some() && t_final.is_some() && !discrete {
        return Err(ApiError::invalid(
            "/n_points",
            "give dt or n_points, not both (with t_final)",
        ));
    }
    if let (Some(tf), Some(d)) = (t_final, dt)
        && !discrete
        && (tf / d).round() + 1.0 > limits.max_points as f64
    {
        return Err(ApiError::invalid(
            "/dt",
            format!(
                "t_final/dt gives {} points, above the limit of {} (configurable: max_points)",
                (tf / d).round() + 1.0,
                limits.max_points
            ),
        ));
    }
    Ok((t_final, dt, n_points))
}

/// Validates the step options of a request against the system's timebase.
pub fn options(
    req: &StepRequest,
    discrete: bool,
    ts: Option<f64>,
    limits: &Limits,
) -> Result<StepOptions, ApiError> {
    let (t_final, dt, n_points) =
        grid_options(req.t_final, req.dt, req.n_points, discrete, ts, limits)?;
    let tol = req.settling_tolerance.unwrap_or(0.02);
    if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
        return Err(ApiError::invalid(
            "/settling_tolerance",
            format!("settling_tolerance must lie in (0, 1), got {tol}"),
        ));
    }
    let limits_r = match &req.rise_time_limits {
        None => (0.1, 0.9),
        Some(v)
            if v.len() == 2
                && v[0].is_finite()
                && v[1].is_finite()
                && 0.0 < v[0]
                && v[0] < v[1]
                && v[1] < 1.0 =>
        {
            (v[0], v[1])
        }
        Some(v) => {
            return Err(ApiError::invalid(
                "/rise_time_limits",
                format!("rise_time_limits must be [lo, hi] with 0 < lo < hi < 1, got {v:?}"),
            ));
        }
    };
    let amplitude = req.amplitude.unwrap_or(1.0);
    if !amplitude.is_finite() || amplitude.abs() > 1e100 {
        return Err(ApiError::invalid(
            "/amplitude",
            "amplitude must be a finite number",
        ));
    }
    Ok(StepOptions {
        t_final,
        dt,
        n_points,
        settling_tolerance: tol,
        rise_limits: limits_r,
        amplitude,
        max_points: limits.max_points,
    })
}

/// Orders up to this with a known grid of at most [`LIGHT_MAX_POINTS`] points respond in a
/// few tens of microseconds.
const LIGHT_MAX_ORDER: usize = 6;
/// See [`LIGHT_MAX_ORDER`].
const LIGHT_MAX_POINTS: f64 = 2000.0;

/// The `step` operation.
pub struct Step;

impl Operation for Step {
    const NAME: &'static str = "step";
    const SUMMARY: &'static str = "Step response with grid-free step information";
    type Request = StepRequest;
    type Response = StepResponse;

    fn run(req: &StepRequest, limits: &Limits) -> Result<StepResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &StepRequest) -> bool {
        // an automatic grid's size is unknown until the system is built
        let points = match (req.n_points, req.t_final, req.dt) {
            (Some(n), _, _) => Some(n as f64),
            (None, Some(tf), Some(dt)) if dt > 0.0 => Some(tf / dt),
            _ => None,
        };
        order::at_most(&req.system, LIGHT_MAX_ORDER)
            && points.is_some_and(|p| p <= LIGHT_MAX_POINTS)
    }

    fn summary(req: &StepRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.system),
        }
    }

    fn response_numbers(resp: &StepResponse) -> usize {
        resp.t.len() + resp.y.len()
    }
}

/// Runs a step request.
pub fn run(req: &StepRequest, limits: &Limits) -> Result<StepResponse, ApiError> {
    let g = build_system(&req.system, "/system", limits)?;
    let o = options(req, g.timebase().is_discrete(), g.ts(), limits)?;
    let r = step(&g, &o).map_err(|e| core_err(e, "/system"))?;
    let i = r.info;
    Ok(StepResponse {
        t: r.t,
        y: r.y,
        info: StepInfoOut {
            rise_time: i.rise_time,
            settling_time: i.settling_time,
            settling_min: i.settling_min,
            settling_max: i.settling_max,
            overshoot: i.overshoot,
            undershoot: i.undershoot,
            peak: i.peak,
            peak_time: i.peak_time,
            steady_state: i.steady_state,
        },
        stable: r.stable,
        conventions: conventions::step(g.timebase().is_discrete()),
    })
}
