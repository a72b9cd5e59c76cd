//! `margins`: gain, phase and delay margins of an open loop (docs/CONVENTIONS.md §4).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{SystemSpec, build_system};
use super::{Limits, core_err};
use crate::core::margins::margins;
use crate::error::ApiError;

/// `POST /v1/margins` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MarginsRequest {
    /// The open loop L (unity negative feedback).
    pub system: SystemSpec,
}

/// A gain margin.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct GainMarginOut {
    /// 1/|L|.
    pub value: f64,
    /// In dB.
    pub db: f64,
    /// Phase-crossover frequency (rad/s).
    pub frequency: f64,
}

/// A phase or delay margin.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct MarginOut {
    /// Degrees (phase) or seconds (delay).
    pub value: f64,
    /// Gain-crossover frequency (rad/s).
    pub frequency: f64,
}

/// Every crossing.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct AllMargins {
    /// At every phase crossover.
    pub gain_margins: Vec<GainMarginOut>,
    /// At every gain crossover.
    pub phase_margins: Vec<MarginOut>,
    /// At every gain crossover.
    pub delay_margins: Vec<MarginOut>,
}

/// `margins` response; null = infinite (no crossing).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct MarginsResponse {
    /// Headline gain margin (ratio).
    pub gain_margin: Option<f64>,
    /// In dB.
    pub gain_margin_db: Option<f64>,
    /// Its frequency (rad/s).
    pub phase_crossover_frequency: Option<f64>,
    /// Headline phase margin (degrees).
    pub phase_margin: Option<f64>,
    /// Its frequency (rad/s).
    pub gain_crossover_frequency: Option<f64>,
    /// Smallest delay margin (seconds).
    pub delay_margin: Option<f64>,
    /// Its frequency (rad/s).
    pub delay_margin_frequency: Option<f64>,
    /// Delay margin in samples (discrete loops; null for continuous ones).
    pub delay_margin_samples: Option<f64>,
    /// Closed loop L/(1+L) stable.
    pub stable: bool,
    /// Every crossing.
    pub all: AllMargins,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// Loops up to this order without a continuous delay have their crossings in closed form
/// (polynomial roots) within a few tens of microseconds.
const LIGHT_MAX_ORDER: usize = 8;

/// The `margins` operation.
pub struct Margins;

impl Operation for Margins {
    const NAME: &'static str = "margins";
    const SUMMARY: &'static str = "Gain, phase and delay margins of an open loop, exact";
    type Request = MarginsRequest;
    type Response = MarginsResponse;

    fn run(req: &MarginsRequest, limits: &Limits) -> Result<MarginsResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &MarginsRequest) -> bool {
        order::at_most(&req.system, LIGHT_MAX_ORDER) && !order::continuous_delayed(&req.system)
    }

    fn summary(req: &MarginsRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.system),
        }
    }
}

/// Runs a margins request.
pub fn run(req: &MarginsRequest, limits: &Limits) -> Result<MarginsResponse, ApiError> {
    let l = build_system(&req.system, "/system", limits)?;
    let m = margins(&l).map_err(|e| core_err(e, "/system"))?;
    Ok(MarginsResponse {
        gain_margin: m.gain_margin,
        gain_margin_db: m.gain_margin_db,
        phase_crossover_frequency: m.phase_crossover_frequency,
        phase_margin: m.phase_margin,
        gain_crossover_frequency: m.gain_crossover_frequency,
        delay_margin: m.delay_margin,
        delay_margin_frequency: m.delay_margin_frequency,
        delay_margin_samples: m.delay_margin_samples,
        stable: m.stable,
        all: AllMargins {
            gain_margins: m
                .gain_margins
                .iter()
                .map(|g| GainMarginOut {
                    value: g.value,
                    db: g.db,
                    frequency: g.frequency,
                })
                .collect(),
            phase_margins: m
                .phase_margins
                .iter()
                .map(|p| MarginOut {
                    value: p.value,
                    frequency: p.frequency,
                })
                .collect(),
            delay_margins: m
                .delay_margins
                .iter()
                .map(|d| MarginOut {
                    value: d.value,
                    frequency: d.frequency,
                })
                .collect(),
        },
        conventions: conventions::margins(),
    })
}
