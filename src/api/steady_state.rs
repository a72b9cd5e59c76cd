//! `steady_state`: type, error constants, steady-state errors and the effect of a step
//! disturbance of a loop (docs/CONVENTIONS.md §5c). The body is the loop of `feedback`.

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::feedback::{ValidLoop, build_loop, loop_is_light};
use super::operation::{Operation, RequestSummary, order};
use super::system::{SystemOut, SystemSpec, system_out};
use super::{Limits, WarningOut, core_err};
use crate::core::steady_state::steady_state;
use crate::error::ApiError;

/// `POST /v1/steady_state` body: the loop, as for `feedback`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SteadyStateRequest {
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
    /// Accepted so that a `feedback` body can be sent as it is; not used: the limits and
    /// the stability of a continuous loop with a delay are exact (a warning says so).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pade_order: Option<u32>,
}

/// Steady-state errors of e = r - y (null = infinite, or the loop is unstable).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct ErrorsOut {
    /// To the unit step r_0 = 1.
    pub step: Option<f64>,
    /// To the unit ramp r_1 = t.
    pub ramp: Option<f64>,
    /// To the parabola r_2 = t^2/2.
    pub parabola: Option<f64>,
}

/// The output's final value under a disturbance at the plant input (r = 0).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct DisturbanceOut {
    /// Unit step disturbance (null = infinite, or the loop is unstable).
    pub step: Option<f64>,
}

/// `steady_state` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct SteadyStateResponse {
    /// The open loop L = C P H (hybrid: D HG H, or D HGH with a continuous sensor).
    pub open_loop: SystemOut,
    /// max(q, 0), q = poles minus zeros of L at s = 0 (z = 1).
    #[serde(rename = "type")]
    pub system_type: u32,
    /// Position constant lim L (null = infinite).
    pub kp: Option<f64>,
    /// Velocity constant lim s L, discrete lim ((z-1)/T) L (null = infinite).
    pub kv: Option<f64>,
    /// Acceleration constant lim s^2 L, discrete lim ((z-1)/T)^2 L (null = infinite).
    pub ka: Option<f64>,
    /// Steady-state errors to the step, ramp and parabola.
    pub errors: ErrorsOut,
    /// The effect of a step disturbance at the plant input.
    pub disturbance: DisturbanceOut,
    /// The closed loop is stable.
    pub stable: bool,
    /// Warnings.
    pub warnings: Vec<WarningOut>,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// The `steady_state` operation.
pub struct SteadyState;

impl Operation for SteadyState {
    const NAME: &'static str = "steady_state";
    const SUMMARY: &'static str = "Type, error constants, steady-state errors to step/ramp/parabola and the step-disturbance effect of a loop, exact";
    type Request = SteadyStateRequest;
    type Response = SteadyStateResponse;

    fn run(req: &SteadyStateRequest, limits: &Limits) -> Result<SteadyStateResponse, ApiError> {
        run(req, limits)
    }

    /// Small loops, except a continuous loop with a delay (its stability needs the
    /// argument principle's search).
    fn is_light(req: &SteadyStateRequest) -> bool {
        let parts = [
            Some(&req.plant),
            req.controller.as_ref(),
            req.sensor.as_ref(),
        ];
        let continuous = parts.iter().flatten().all(|s| s.ts.is_none());
        let delayed = parts.iter().flatten().any(|s| order::continuous_delayed(s));
        loop_is_light(parts, None) && !(continuous && delayed)
    }

    fn summary(req: &SteadyStateRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.plant),
        }
    }
}

/// Runs a steady_state request.
pub fn run(req: &SteadyStateRequest, limits: &Limits) -> Result<SteadyStateResponse, ApiError> {
    let ValidLoop { spec, hold_name } = build_loop(
        &req.plant,
        req.controller.as_ref(),
        req.sensor.as_ref(),
        req.sign,
        req.hold.as_deref(),
        req.pade_order,
        limits,
    )?;
    let pointer = |arg: &'static str| format!("/{arg}");
    let r = steady_state(&spec).map_err(|e| ApiError::from_core(e, pointer, "/plant"))?;
    let mut warnings = Vec::new();
    if req.pade_order.is_some() {
        warnings.push(WarningOut {
            code: "pade_order_unused".into(),
            message: "pade_order is not used by steady_state: delays count exactly (Taylor series at the DC point; stability by the argument principle)".into(),
        });
    }
    let [step, ramp, parabola] = r.errors;
    Ok(SteadyStateResponse {
        open_loop: system_out(&r.open_loop).map_err(|e| core_err(e, "/plant"))?,
        system_type: r.system_type as u32,
        kp: r.kp,
        kv: r.kv,
        ka: r.ka,
        errors: ErrorsOut {
            step,
            ramp,
            parabola,
        },
        disturbance: DisturbanceOut {
            step: r.disturbance_step,
        },
        stable: r.stable,
        warnings,
        conventions: conventions::steady_state(r.hybrid, &hold_name),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// `|a - e| <= abs + rel |e|`, null must be null.
    fn check(name: &str, got: &Value, want: &Value, errs: &mut Vec<String>) {
        match (got.as_f64(), want.as_f64()) {
            (Some(g), Some(w)) if (g - w).abs() <= 1e-12 + 1e-9 * w.abs() => {}
            (None, None) if got.is_null() && want.is_null() => {}
            _ => errs.push(format!("{name}: got {got}, want {want}")),
        }
    }

    #[test]
    fn public_steady_state_cases() {
        let text = include_str!("../../tests/fixtures/public.jsonl");
        let mut n = 0;
        let mut errs = Vec::new();
        for line in text.lines().filter(|l| l.contains("\"steady_state\"")) {
            let case: Value = serde_json::from_str(line).unwrap();
            if case["op"] != "steady_state" {
                continue;
            }
            n += 1;
            let id = case["id"].as_str().unwrap();
            let req: SteadyStateRequest = serde_json::from_value(case["request"].clone()).unwrap();
            let got = serde_json::to_value(run(&req, &Limits::default()).unwrap()).unwrap();
            let exp = &case["expect"];
            assert_eq!(got["type"], exp["type"], "{id}: type");
            assert_eq!(got["stable"], exp["stable"], "{id}: stable");
            for k in ["kp", "kv", "ka"] {
                check(&format!("{id} {k}"), &got[k], &exp[k], &mut errs);
            }
            for k in ["step", "ramp", "parabola"] {
                check(
                    &format!("{id} errors.{k}"),
                    &got["errors"][k],
                    &exp["errors"][k],
                    &mut errs,
                );
            }
            check(
                &format!("{id} disturbance.step"),
                &got["disturbance"]["step"],
                &exp["disturbance"]["step"],
                &mut errs,
            );
        }
        assert!(n >= 8, "only {n} steady_state cases");
        assert!(errs.is_empty(), "{}", errs.join("\n"));
    }

    #[test]
    fn bad_fields_are_named() {
        let body = |v: Value| -> SteadyStateRequest { serde_json::from_value(v).unwrap() };
        let plant = serde_json::json!({"num": [1.0], "den": [1.0, 1.0]});
        let e = run(
            &body(serde_json::json!({"plant": plant, "sign": 2.0})),
            &Limits::default(),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/sign"));
        let e = run(
            &body(serde_json::json!({"plant": plant, "hold": "cubic"})),
            &Limits::default(),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/hold"));
        // a biproper continuous loop with a delay: no argument-principle stability
        let biproper = serde_json::json!({"num": [1.0, 1.0], "den": [1.0, 2.0], "delay": 0.1});
        let e = run(
            &body(serde_json::json!({"plant": biproper})),
            &Limits::default(),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plant"));
        assert!(e.message.contains("strictly proper"), "{}", e.message);
        // a continuous controller before a discrete plant
        let dplant = serde_json::json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.1});
        let e = run(
            &body(serde_json::json!({"plant": dplant, "controller": plant})),
            &Limits::default(),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/controller"));
        // pade_order is accepted and said to be unused
        let r = run(
            &body(serde_json::json!({"plant": {"num": [1.0], "den": [1.0, 1.0], "delay": 0.2}, "pade_order": 3})),
            &Limits::default(),
        )
        .unwrap();
        assert_eq!(r.warnings[0].code, "pade_order_unused");
        assert!(r.stable);
    }
}
