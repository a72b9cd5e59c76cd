//! `frequency`: Bode and Nyquist data (docs/CONVENTIONS.md §4b).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{SystemSpec, build_system};
use super::{Limits, core_err};
use crate::core::freqresp::{auto_grid, bandwidth, freqresp, log_grid};
use crate::error::ApiError;

/// Default number of points of the automatic grid.
pub const DEFAULT_POINTS: usize = 400;

/// `POST /v1/frequency` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrequencyRequest {
    /// The system.
    pub system: SystemSpec,
    /// Frequencies in rad/s, used as they are (>= 0; 0 is the DC point G(0), discrete G(1)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequencies: Option<Vec<f64>>,
    /// Lowest frequency of a log grid (rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_min: Option<f64>,
    /// Highest frequency of a log grid (rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_max: Option<f64>,
    /// Points of the log grid (default 400).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_points: Option<u64>,
}

/// `frequency` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FrequencyResponse {
    /// rad/s.
    #[serde(serialize_with = "super::grid_json_cache::serialize")]
    pub frequencies: Vec<f64>,
    /// |G| (null where |G| is infinite: a pole on the axis, an integrator at w = 0).
    pub magnitude: Vec<Option<f64>>,
    /// dB (null where |G| is infinite or 0).
    pub magnitude_db: Vec<Option<f64>>,
    /// Degrees, unwrapped from the lowest frequency (null where |G| is infinite).
    pub phase: Vec<Option<f64>>,
    /// Re G (delay included; null where |G| is infinite).
    pub real: Vec<Option<f64>>,
    /// Im G (delay included; null where |G| is infinite).
    pub imag: Vec<Option<f64>>,
    /// Bandwidth in rad/s (null when undefined).
    pub bandwidth: Option<f64>,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// The frequency grid of a request.
pub fn grid(
    req: &FrequencyRequest,
    g: &crate::core::system::Tf,
    limits: &Limits,
) -> Result<Vec<f64>, ApiError> {
    if let Some(w) = &req.frequencies {
        if req.w_min.is_some() || req.w_max.is_some() || req.n_points.is_some() {
            return Err(ApiError::invalid(
                "/frequencies",
                "give frequencies, or w_min/w_max/n_points, not both",
            ));
        }
        if w.is_empty() {
            return Err(ApiError::invalid(
                "/frequencies",
                "frequencies is empty; give at least one frequency in rad/s",
            ));
        }
        if w.len() > limits.max_frequencies {
            return Err(ApiError::invalid(
                "/frequencies",
                format!(
                    "{} frequencies are above the limit of {} (configurable: max_frequencies)",
                    w.len(),
                    limits.max_frequencies
                ),
            ));
        }
        if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(ApiError::invalid(
                format!("/frequencies/{i}"),
                "frequencies must be finite numbers >= 0 (rad/s; 0 is the DC point)",
            ));
        }
        return Ok(w.clone());
    }
    let n = match req.n_points {
        None => DEFAULT_POINTS,
        Some(n) if n >= 1 && n <= limits.max_points as u64 => n as usize,
        Some(n) => {
            return Err(ApiError::invalid(
                "/n_points",
                format!(
                    "n_points must lie in [1, {}] (configurable: max_points), got {n}",
                    limits.max_points
                ),
            ));
        }
    };
    for (v, p) in [(req.w_min, "/w_min"), (req.w_max, "/w_max")] {
        if let Some(x) = v
            && !(x.is_finite() && x > 0.0)
        {
            return Err(ApiError::invalid(
                p,
                format!("must be a finite frequency > 0 in rad/s (got {x})"),
            ));
        }
    }
    match (req.w_min, req.w_max) {
        (None, None) => auto_grid(g, n).map_err(|e| core_err(e, "/system")),
        (lo, hi) => {
            let auto = auto_grid(g, 2).map_err(|e| core_err(e, "/system"))?;
            let lo = lo.unwrap_or(auto[0]);
            let hi = hi.unwrap_or(auto[1]);
            if lo >= hi {
                return Err(ApiError::invalid(
                    "/w_max",
                    format!("w_max ({hi}) must be greater than w_min ({lo})"),
                ));
            }
            Ok(log_grid(lo, hi, n))
        }
    }
}

/// Orders up to this evaluated at up to [`LIGHT_MAX_POINTS`] frequencies take a few tens of
/// microseconds.
const LIGHT_MAX_ORDER: usize = 10;
/// See [`LIGHT_MAX_ORDER`].
const LIGHT_MAX_POINTS: u64 = 1000;

/// The `frequency` operation.
pub struct Frequency;

impl Operation for Frequency {
    const NAME: &'static str = "frequency";
    const SUMMARY: &'static str = "Bode and Nyquist data, bandwidth";
    type Request = FrequencyRequest;
    type Response = FrequencyResponse;

    fn run(req: &FrequencyRequest, limits: &Limits) -> Result<FrequencyResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &FrequencyRequest) -> bool {
        let points = req
            .frequencies
            .as_ref()
            .map(|f| f.len() as u64)
            .or(req.n_points)
            .unwrap_or(DEFAULT_POINTS as u64);
        order::at_most(&req.system, LIGHT_MAX_ORDER) && points <= LIGHT_MAX_POINTS
    }

    fn summary(req: &FrequencyRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.system),
        }
    }

    fn response_numbers(resp: &FrequencyResponse) -> usize {
        // frequency, magnitude, magnitude_db, phase, real, imag per point
        6 * resp.frequencies.len()
    }
}

/// Runs a frequency request.
pub fn run(req: &FrequencyRequest, limits: &Limits) -> Result<FrequencyResponse, ApiError> {
    let g = build_system(&req.system, "/system", limits)?;
    let w = grid(req, &g, limits)?;
    let f = freqresp(&g, &w).map_err(|e| core_err(e, "/system"))?;
    let bw = bandwidth(&g).map_err(|e| core_err(e, "/system"))?;
    Ok(FrequencyResponse {
        frequencies: f.w,
        magnitude: f.magnitude,
        magnitude_db: f.magnitude_db,
        phase: f.phase,
        real: f.real,
        imag: f.imag,
        bandwidth: bw,
        conventions: conventions::frequency(),
    })
}
