//! `analyze`: poles, zeros, gains, order, type, stability, modes, partial fractions and
//! impulse samples of one system.

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{Complex, SystemOut, SystemSpec, build_system, system_out};
use super::{Limits, core_err};
use crate::core::analysis::analyze;
use crate::core::difference::difference_equation;
use crate::error::ApiError;

/// `POST /v1/analyze` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AnalyzeRequest {
    /// The system.
    pub system: SystemSpec,
    /// Number of impulse samples (discrete only; default 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_samples: Option<u64>,
}

/// One mode.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct ModeOut {
    /// The pole.
    pub pole: Complex,
    /// |s| in rad/s (null for a discrete pole at z = 0).
    pub natural_frequency: Option<f64>,
    /// -Re s/|s| (null when s = 0).
    pub damping: Option<f64>,
    /// -1/Re s in seconds (null when Re s = 0).
    pub time_constant: Option<f64>,
}

/// One partial-fraction term r/(x-p)^k.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct TermOut {
    /// Pole p.
    pub pole: Complex,
    /// Power k.
    pub power: u32,
    /// Residue r.
    pub residue: Complex,
}

/// Partial fractions.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct PartialFractionsOut {
    /// Terms sorted by (re, im, power).
    pub terms: Vec<TermOut>,
    /// Direct polynomial part (continuous; highest power first).
    pub direct: Vec<f64>,
}

/// The difference equation of a discrete system (docs/CONVENTIONS.md §4b):
/// `y[k] = -sum_{i>=1} a_i y[k-i] + sum_j b_j u[k-input_delay-j]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct DifferenceEquationOut {
    /// The denominator's coefficients, `a[0] = 1`.
    pub a: Vec<f64>,
    /// The numerator's coefficients (trailing zeros kept).
    pub b: Vec<f64>,
    /// Samples between the input and the first `b` term: `N + n - m`.
    pub input_delay: u32,
    /// The recursion as text (4 significant digits).
    pub text: String,
}

/// `analyze` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct AnalyzeResponse {
    /// The system.
    pub system: SystemOut,
    /// Poles sorted by (re, im).
    pub poles: Vec<Complex>,
    /// Zeros sorted by (re, im).
    pub zeros: Vec<Complex>,
    /// zpk gain.
    pub gain: f64,
    /// DC gain (null = infinite).
    pub dc_gain: Option<f64>,
    /// Order.
    pub order: u32,
    /// Relative order.
    pub relative_order: i32,
    /// Type: integrators (poles minus zeros at s=0 / z=1).
    #[serde(rename = "type")]
    pub system_type: u32,
    /// Strictly stable.
    pub stable: bool,
    /// Marginally stable.
    pub marginal: bool,
    /// One mode per pole.
    pub modes: Vec<ModeOut>,
    /// Partial fractions.
    pub partial_fractions: PartialFractionsOut,
    /// First samples of the inverse z-transform (discrete; null for continuous).
    pub impulse_samples: Option<Vec<f64>>,
    /// The difference equation (discrete, proper systems; null otherwise).
    pub difference_equation: Option<DifferenceEquationOut>,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// Orders up to this analyse (roots, residues) in a few tens of microseconds.
const LIGHT_MAX_ORDER: usize = 12;
/// Impulse samples up to this keep an analysis light.
const LIGHT_MAX_SAMPLES: u64 = 2000;

/// The `analyze` operation.
pub struct Analyze;

impl Operation for Analyze {
    const NAME: &'static str = "analyze";
    const SUMMARY: &'static str = "Poles, zeros, gains, type, stability, modes, partial fractions";
    type Request = AnalyzeRequest;
    type Response = AnalyzeResponse;

    fn run(req: &AnalyzeRequest, limits: &Limits) -> Result<AnalyzeResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &AnalyzeRequest) -> bool {
        order::at_most(&req.system, LIGHT_MAX_ORDER)
            && req.n_samples.is_none_or(|n| n <= LIGHT_MAX_SAMPLES)
    }

    fn summary(req: &AnalyzeRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.system),
        }
    }

    fn response_numbers(resp: &AnalyzeResponse) -> usize {
        resp.impulse_samples.as_ref().map_or(0, |v| v.len())
    }
}

/// Runs an analyze request.
pub fn run(req: &AnalyzeRequest, limits: &Limits) -> Result<AnalyzeResponse, ApiError> {
    let g = build_system(&req.system, "/system", limits)?;
    let n = req.n_samples.unwrap_or(10);
    if n > limits.max_impulse_samples as u64 {
        return Err(ApiError::invalid(
            "/n_samples",
            format!(
                "n_samples {n} is above the limit of {} (configurable: max_impulse_samples)",
                limits.max_impulse_samples
            ),
        ));
    }
    let a = analyze(&g, n as usize).map_err(|e| core_err(e, "/system"))?;
    Ok(AnalyzeResponse {
        system: system_out(&g).map_err(|e| core_err(e, "/system"))?,
        poles: a.poles.iter().map(|&p| p.into()).collect(),
        zeros: a.zeros.iter().map(|&p| p.into()).collect(),
        gain: a.gain,
        dc_gain: a.dc_gain,
        order: a.order as u32,
        relative_order: a.relative_order as i32,
        system_type: a.system_type as u32,
        stable: a.stable,
        marginal: a.marginal,
        modes: a
            .modes
            .iter()
            .map(|m| ModeOut {
                pole: m.pole.into(),
                natural_frequency: m.natural_frequency,
                damping: m.damping,
                time_constant: m.time_constant,
            })
            .collect(),
        partial_fractions: PartialFractionsOut {
            terms: a
                .partial_fractions
                .terms
                .iter()
                .map(|t| TermOut {
                    pole: t.pole.into(),
                    power: t.power as u32,
                    residue: t.residue.into(),
                })
                .collect(),
            direct: a.partial_fractions.direct.clone(),
        },
        impulse_samples: a.impulse_samples,
        difference_equation: difference_equation(&g).map(|d| DifferenceEquationOut {
            a: d.a,
            b: d.b,
            input_delay: d.input_delay as u32,
            text: d.text,
        }),
        conventions: conventions::analyze(g.timebase().is_discrete()),
    })
}
