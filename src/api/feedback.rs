//! `feedback`: the closed loop `Y/R = C P / (1 - sign C P H)`, continuous, discrete or hybrid,
//! or another of the six loop transfers (`input` r/w, `output` y/e/u; docs/CONVENTIONS.md §3).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::system::{Complex, SystemOut, SystemSpec, build_optional, build_system, system_out};
use super::{Limits, WarningOut, core_err};
use crate::core::discretize::hold::HoldKind;
use crate::core::discretize::plausibility::sample_time_warnings;
use crate::core::interconnect::{LoopInput, LoopOutput, LoopSpec, loop_transfer, minreal};
use crate::core::system::display::{count_of, format_sig};
use crate::error::ApiError;

/// Default relative tolerance of `minreal` (MATLAB's default, sqrt(eps)).
pub const MINREAL_TOL: f64 = 1.4901161193847656e-8;

/// `POST /v1/feedback` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FeedbackRequest {
    /// Plant P.
    pub plant: SystemSpec,
    /// Controller C (series, before the plant); absent = 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<SystemSpec>,
    /// Sensor H (feedback path); absent = 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SystemSpec>,
    /// -1 (default) for negative feedback, +1 for positive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sign: Option<f64>,
    /// Hold between a discrete controller and a continuous plant: `zoh` (default) or `foh`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold: Option<String>,
    /// Padé order for continuous delays inside a continuous loop (absent: rejected).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pade_order: Option<u32>,
    /// Cancel pole/zero pairs of the closed loop (default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minreal: Option<bool>,
    /// Relative tolerance of that cancellation (default sqrt(eps) = 1.49e-8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minreal_tolerance: Option<f64>,
    /// Where the loop transfer is entered: `r` (default, the reference) or `w` (a
    /// disturbance at the plant input; not in a hybrid loop). docs/CONVENTIONS.md §3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input: Option<String>,
    /// Which signal it ends at: `y` (default, the output), `e` (the comparator output) or
    /// `u` (the controller output). docs/CONVENTIONS.md §3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
}

/// `feedback` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FeedbackResponse {
    /// The loop transfer chosen by `input` and `output` (default the closed loop Y/R).
    pub system: SystemOut,
    /// The open loop C P H (hybrid: D HGH).
    pub open_loop: SystemOut,
    /// Closed-loop poles (before any minreal), sorted.
    pub poles: Vec<Complex>,
    /// Every closed-loop pole strictly stable.
    pub stable: bool,
    /// Warnings.
    pub warnings: Vec<WarningOut>,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// The hold of a hybrid loop when the request names none.
pub const DEFAULT_HOLD: &str = "zoh";

/// A loop whose parts' orders sum to at most this closes in a few microseconds.
const LIGHT_MAX_TOTAL_ORDER: usize = 10;
/// Padé approximants of a delay up to this order keep a loop light.
const LIGHT_MAX_PADE_ORDER: u32 = 2;

/// The `feedback` operation.
pub struct Feedback;

impl Operation for Feedback {
    const NAME: &'static str = "feedback";
    const SUMMARY: &'static str = "Closed loop Y/R = C P / (1 - sign C P H) or another loop transfer (input r/w, output y/e/u): continuous, discrete or hybrid";
    type Request = FeedbackRequest;
    type Response = FeedbackResponse;

    fn run(req: &FeedbackRequest, limits: &Limits) -> Result<FeedbackResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &FeedbackRequest) -> bool {
        loop_is_light(
            [
                Some(&req.plant),
                req.controller.as_ref(),
                req.sensor.as_ref(),
            ],
            req.pade_order,
        )
    }

    fn summary(req: &FeedbackRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.plant),
        }
    }
}

/// A loop whose parts' orders are small (and whose Padé order, if any, is low).
pub(crate) fn loop_is_light(parts: [Option<&SystemSpec>; 3], pade_order: Option<u32>) -> bool {
    let total: Option<usize> = parts.iter().flatten().map(|s| order::upper_bound(s)).sum();
    total.is_some_and(|n| n <= LIGHT_MAX_TOTAL_ORDER)
        && pade_order.is_none_or(|p| p <= LIGHT_MAX_PADE_ORDER)
}

/// A validated loop: the parts, the sign, the hold and its name (for `conventions`).
pub(crate) struct ValidLoop {
    /// The loop as the core takes it.
    pub spec: LoopSpec,
    /// The hold's canonical name (`zoh` or `foh`).
    pub hold_name: String,
}

/// Validates the loop fields shared by `feedback` and `steady_state` (JSON pointers
/// `/plant`, `/controller`, `/sensor`, `/sign`, `/hold`, `/pade_order`).
pub(crate) fn build_loop(
    plant: &SystemSpec,
    controller: Option<&SystemSpec>,
    sensor: Option<&SystemSpec>,
    sign: Option<f64>,
    hold: Option<&str>,
    pade_order: Option<u32>,
    limits: &Limits,
) -> Result<ValidLoop, ApiError> {
    let plant = build_system(plant, "/plant", limits)?;
    let controller = build_optional(controller, "/controller", limits)?;
    let sensor = build_optional(sensor, "/sensor", limits)?;
    let sign = sign.unwrap_or(-1.0);
    if sign != -1.0 && sign != 1.0 {
        return Err(ApiError::invalid(
            "/sign",
            format!("sign must be -1 (negative feedback) or 1 (positive), got {sign}"),
        ));
    }
    let hold_name = hold.unwrap_or(DEFAULT_HOLD).trim().to_ascii_lowercase();
    let hold = match hold_name.as_str() {
        "zoh" => HoldKind::Zoh,
        "foh" => HoldKind::Foh,
        other => {
            return Err(ApiError::invalid(
                "/hold",
                format!("unknown hold '{other}'; accepted: zoh, foh"),
            ));
        }
    };
    if let Some(n) = pade_order
        && n as usize > limits.max_pade_order
    {
        return Err(ApiError::invalid(
            "/pade_order",
            format!(
                "pade_order {n} is above the limit of {} (configurable: max_pade_order)",
                limits.max_pade_order
            ),
        ));
    }
    // in a hybrid loop a continuous part's delay becomes whole samples of the discrete
    // parts' T (the rest a modified-z fraction): as many as a discrete delay may have
    let loop_ts = [Some(&plant), controller.as_ref(), sensor.as_ref()]
        .into_iter()
        .flatten()
        .find_map(|x| x.timebase().ts());
    if let Some(ts) = loop_ts {
        for (x, ptr) in [
            (Some(&plant), "/plant/delay"),
            (sensor.as_ref(), "/sensor/delay"),
        ] {
            let Some(x) = x.filter(|x| !x.timebase().is_discrete()) else {
                continue;
            };
            let samples = (x.delay() / ts).floor();
            if samples > limits.max_delay_samples as f64 {
                return Err(ApiError::invalid(
                    ptr,
                    format!(
                        "the delay is {samples} samples of the loop's T = {ts} s, above the limit of {} (configurable: max_delay_samples)",
                        limits.max_delay_samples
                    ),
                ));
            }
        }
    }
    // delays must fit the limit once folded
    let total_order = [Some(&plant), controller.as_ref(), sensor.as_ref()]
        .into_iter()
        .flatten()
        .map(|x| x.order() + x.delay_samples())
        .sum::<usize>();
    if total_order > limits.max_order + limits.max_delay_samples {
        return Err(ApiError::invalid(
            "/plant",
            "the loop is too large (orders plus folded delays)",
        ));
    }
    Ok(ValidLoop {
        spec: LoopSpec {
            plant,
            controller,
            sensor,
            sign,
            hold,
            pade_order: pade_order.map(|n| n as usize),
        },
        hold_name,
    })
}

/// Parses `input` (`r`, `w`) and `output` (`y`, `e`, `u`), case-insensitive.
fn transfer_of(
    input: Option<&str>,
    output: Option<&str>,
) -> Result<(LoopInput, LoopOutput), ApiError> {
    let input = match input.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        None | Some("r") => LoopInput::R,
        Some("w") => LoopInput::W,
        Some(other) => {
            return Err(ApiError::invalid(
                "/input",
                format!(
                    "unknown input '{other}'; accepted: r (the reference), w (a disturbance at the plant input)"
                ),
            ));
        }
    };
    let output = match output.map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        None | Some("y") => LoopOutput::Y,
        Some("e") => LoopOutput::E,
        Some("u") => LoopOutput::U,
        Some(other) => {
            return Err(ApiError::invalid(
                "/output",
                format!(
                    "unknown output '{other}'; accepted: y (the plant output), e (the comparator output), u (the controller output)"
                ),
            ));
        }
    };
    Ok((input, output))
}

/// Runs a feedback request.
pub fn run(req: &FeedbackRequest, limits: &Limits) -> Result<FeedbackResponse, ApiError> {
    let ValidLoop { spec, hold_name } = build_loop(
        &req.plant,
        req.controller.as_ref(),
        req.sensor.as_ref(),
        req.sign,
        req.hold.as_deref(),
        req.pade_order,
        limits,
    )?;
    let (input, output) = transfer_of(req.input.as_deref(), req.output.as_deref())?;
    let tol = req.minreal_tolerance.unwrap_or(MINREAL_TOL);
    if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
        return Err(ApiError::invalid(
            "/minreal_tolerance",
            "minreal_tolerance must be a number in (0, 1)",
        ));
    }
    let pointer = |arg: &'static str| format!("/{arg}");
    let r = loop_transfer(&spec, input, output)
        .map_err(|e| ApiError::from_core(e, pointer, "/plant"))?;
    let mut warnings = Vec::new();
    if r.hybrid
        && let Some(ts) = r.open_loop.ts()
    {
        // the plant is discretised behind the hold: the same checks as c2d's
        warnings.extend(
            sample_time_warnings(&spec.plant, ts, &r.open_loop)
                .into_iter()
                .map(WarningOut::from),
        );
    }
    let closed = if req.minreal.unwrap_or(false) {
        let m = minreal(&r.closed, tol).map_err(|e| core_err(e, "/plant"))?;
        let removed = r.closed.order() - m.order();
        if removed > 0 {
            warnings.push(WarningOut {
                code: "minreal_cancelled".into(),
                message: format!(
                    "minreal cancelled {} within relative tolerance {}",
                    count_of(removed as f64, "pole/zero pair", "pole/zero pairs"),
                    format_sig(tol, 6)
                ),
            });
        }
        m
    } else {
        r.closed.clone()
    };
    Ok(FeedbackResponse {
        system: system_out(&closed).map_err(|e| core_err(e, "/plant"))?,
        open_loop: system_out(&r.open_loop).map_err(|e| core_err(e, "/plant"))?,
        poles: r.poles.iter().map(|&p| Complex::from(p)).collect(),
        stable: r.stable,
        warnings,
        conventions: conventions::feedback(r.hybrid, &hold_name, input, output),
    })
}
