//! `simulate`: the response to a chosen input from initial conditions (docs/CONVENTIONS.md §5b).

use serde::{Deserialize, Serialize};

use super::conventions::{self, Conventions};
use super::operation::{Operation, RequestSummary, order};
use super::step::grid_options;
use super::system::{SystemSpec, build_state_space, build_system};
use super::{Limits, core_err};
use crate::core::simulate::{Hold, Initial, Input, Signal, simulate};
use crate::core::system::{Ss, Tf};
use crate::core::timeresp::{StepOptions, step_grid};
use crate::error::ApiError;

/// `POST /v1/simulate` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimulateRequest {
    /// The system.
    pub system: SystemSpec,
    /// The input signal.
    pub input: InputSpec,
    /// Initial conditions (absent = all zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSpec>,
    /// Horizon in seconds (automatic when absent; `samples`: (len - 1) dt).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_final: Option<f64>,
    /// Time step in seconds (continuous only; automatic when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Number of points (instead of dt).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_points: Option<u64>,
}

/// The `input` object: a kind and the parameters that kind takes.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// `impulse`, `step`, `ramp`, `monomial`, `exponential`, `sine` or `samples`.
    pub kind: String,
    /// Amplitude A (default 1; not for `samples`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// `monomial`: the order i of `t^i/i!`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub order: Option<i64>,
    /// `exponential`: the rate a of `e^{a t}` (1/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// `sine`: the frequency w > 0 of `sin(w t + phi)` (rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency: Option<f64>,
    /// `sine`: the phase phi in degrees (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<f64>,
    /// `samples`: one value per grid instant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
    /// `samples`, continuous systems: `foh` (linear between the instants, default) or `zoh`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold: Option<String>,
    /// `impulse`, discrete systems: `unit_sample` (default, Z{delta} = 1) or `unit_area`
    /// (delta[k]/T, as MATLAB).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impulse_scaling: Option<String>,
}

/// The `initial` object: past outputs or a state, not both.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Continuous `[y(0-), y'(0-), ...]`, discrete `[y[-1], y[-2], ...]` (at most the
    /// order; missing ones 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<Vec<f64>>,
    /// `x(0)` of a system given in state space (`a`, `b`, `c`, `d`), one value per state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<Vec<f64>>,
}

/// `simulate` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct SimulateResponse {
    /// Time instants (s).
    #[serde(serialize_with = "super::grid_json_cache::serialize")]
    pub t: Vec<f64>,
    /// Output at the instants (a continuous impulse's Dirac part left out).
    pub y: Vec<f64>,
    /// Input at the instants, before the delay (0 for a continuous impulse).
    pub u: Vec<f64>,
    /// `A D`: the weight of the Dirac `delta(t - tau)` in the output of a continuous
    /// impulse (0 when strictly proper, and for every other input).
    pub output_impulse: f64,
    /// `lim y(t)` when it exists, else null (always null for `samples`).
    pub final_value: Option<f64>,
    /// All poles strictly stable.
    pub stable: bool,
    /// Conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// The input kinds accepted.
pub const INPUT_KINDS: &str =
    "impulse, step, ramp, parabola (monomial of order 2), monomial, exponential, sine, samples";

fn finite(v: f64, ptr: &str, what: &str) -> Result<f64, ApiError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ApiError::invalid(
            ptr,
            format!("{what} must be a finite number (got {v})"),
        ))
    }
}

fn finite_list(v: &[f64], ptr: &str, what: &str) -> Result<(), ApiError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(ApiError::invalid(
            format!("{ptr}/{i}"),
            format!("{what} must be finite numbers (got {})", v[i]),
        )),
        None => Ok(()),
    }
}

fn key(s: &str) -> String {
    s.trim().to_ascii_lowercase().replace(['-', ' '], "_")
}

/// The input of a request, validated (every field the kind does not take is an error).
pub fn parse_input<'a>(
    spec: &'a InputSpec,
    discrete: bool,
    limits: &Limits,
) -> Result<Input<'a>, ApiError> {
    let kind = key(&spec.kind);
    let takes: &[&str] = match kind.as_str() {
        "impulse" => &["amplitude", "impulse_scaling"],
        "step" | "ramp" | "parabola" => &["amplitude"],
        "monomial" => &["amplitude", "order"],
        "exponential" => &["amplitude", "rate"],
        "sine" => &["amplitude", "frequency", "phase"],
        "samples" => &["values", "hold"],
        _ => {
            return Err(ApiError::invalid(
                "/input/kind",
                format!(
                    "unknown input kind '{}'; accepted: {INPUT_KINDS}",
                    spec.kind
                ),
            ));
        }
    };
    let given = [
        ("amplitude", spec.amplitude.is_some()),
        ("order", spec.order.is_some()),
        ("rate", spec.rate.is_some()),
        ("frequency", spec.frequency.is_some()),
        ("phase", spec.phase.is_some()),
        ("values", spec.values.is_some()),
        ("hold", spec.hold.is_some()),
        ("impulse_scaling", spec.impulse_scaling.is_some()),
    ];
    if let Some((name, _)) = given.iter().find(|(n, g)| *g && !takes.contains(n)) {
        let hint = if *name == "amplitude" {
            " (scale the values instead)"
        } else {
            ""
        };
        return Err(ApiError::invalid(
            format!("/input/{name}"),
            format!(
                "an input of kind {kind} takes no {name}{hint}; it takes: {}",
                takes.join(", ")
            ),
        ));
    }
    let amplitude = finite(
        spec.amplitude.unwrap_or(1.0),
        "/input/amplitude",
        "the amplitude",
    )?;
    if amplitude.abs() > 1e100 {
        return Err(ApiError::invalid(
            "/input/amplitude",
            "the amplitude must be a finite number of magnitude <= 1e100",
        ));
    }
    let required = |name: &str| {
        ApiError::invalid(
            format!("/input/{name}"),
            format!("an input of kind {kind} needs {name}"),
        )
    };
    let signal = match kind.as_str() {
        "impulse" => {
            let unit_area = match spec.impulse_scaling.as_deref().map(key).as_deref() {
                None | Some("unit_sample") => false,
                Some("unit_area") => true,
                Some(_) => {
                    return Err(ApiError::invalid(
                        "/input/impulse_scaling",
                        format!(
                            "unknown impulse_scaling '{}'; accepted: unit_sample (Z{{delta}} = 1, default), unit_area (delta[k]/T, as MATLAB)",
                            spec.impulse_scaling.as_deref().unwrap_or_default()
                        ),
                    ));
                }
            };
            // a Dirac has unit area: the scaling only changes discrete impulses
            Signal::Impulse {
                unit_area: unit_area && discrete,
            }
        }
        "step" => Signal::Monomial(0),
        "ramp" => Signal::Monomial(1),
        "parabola" => Signal::Monomial(2),
        "monomial" => {
            let order = spec.order.ok_or_else(|| required("order"))?;
            let max = limits.max_monomial_order;
            if order < 0 || order as u64 > max as u64 {
                return Err(ApiError::invalid(
                    "/input/order",
                    format!(
                        "the monomial order must be a whole number from 0 to {max} (configurable: max_monomial_order), got {order}"
                    ),
                ));
            }
            Signal::Monomial(order as u32)
        }
        "exponential" => {
            let rate = spec.rate.ok_or_else(|| required("rate"))?;
            Signal::Exponential(finite(rate, "/input/rate", "the rate (1/s)")?)
        }
        "sine" => {
            let w = spec.frequency.ok_or_else(|| required("frequency"))?;
            if !(w.is_finite() && w > 0.0) {
                return Err(ApiError::invalid(
                    "/input/frequency",
                    format!("the frequency must be a finite number > 0 in rad/s (got {w})"),
                ));
            }
            let phase = finite(
                spec.phase.unwrap_or(0.0),
                "/input/phase",
                "the phase (degrees)",
            )?;
            Signal::Sine {
                frequency: w,
                phase: phase.to_radians(),
            }
        }
        _ => {
            let values = spec.values.as_deref().ok_or_else(|| required("values"))?;
            finite_list(values, "/input/values", "the input values")?;
            let hold = match spec.hold.as_deref().map(key).as_deref() {
                None | Some("foh") => Hold::Foh,
                Some("zoh") => Hold::Zoh,
                Some(_) => {
                    return Err(ApiError::invalid(
                        "/input/hold",
                        format!(
                            "unknown hold '{}'; accepted: foh (linear between the samples, default), zoh (held)",
                            spec.hold.as_deref().unwrap_or_default()
                        ),
                    ));
                }
            };
            Signal::Samples { values, hold }
        }
    };
    Ok(Input { signal, amplitude })
}

/// The grid `(dt, count)` of a `samples` input: one instant per value, checked against
/// whatever of `t_final`, `dt`, `n_points` the request gives.
fn samples_grid(
    g: &Tf,
    len: usize,
    t_final: Option<f64>,
    dt: Option<f64>,
    n_points: Option<usize>,
    limits: &Limits,
) -> Result<(f64, usize), ApiError> {
    let ptr = "/input/values";
    let min = if g.timebase().is_discrete() { 1 } else { 2 };
    if len < min {
        return Err(ApiError::invalid(
            ptr,
            format!("give at least {min} input values, one per grid instant"),
        ));
    }
    if len > limits.max_points {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "{len} input values is above the limit of {} points (configurable: max_points)",
                limits.max_points
            ),
        ));
    }
    if let Some(n) = n_points
        && n != len
    {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "{len} input values for n_points = {n}; give one value per grid instant (or omit n_points)"
            ),
        ));
    }
    let step = match (g.ts(), dt, t_final) {
        (Some(ts), _, _) => ts,
        (None, Some(d), _) => d,
        (None, None, Some(tf)) => tf / (len - 1) as f64,
        (None, None, None) => {
            return Err(ApiError::invalid(
                "/dt",
                "a samples input needs dt (or t_final) to place its values at t_k = k dt",
            ));
        }
    };
    if let Some(tf) = t_final {
        let count = match g.ts() {
            Some(ts) => (tf / ts + 1e-9).floor() + 1.0,
            None => (tf / step).round() + 1.0,
        };
        if count != len as f64 {
            return Err(ApiError::invalid(
                ptr,
                format!(
                    "{len} input values, but t_final = {tf} s gives {count} instants of {step} s; give one value per instant (t_final = (len - 1) * {step} s) or omit t_final"
                ),
            ));
        }
    }
    Ok((step, len))
}

/// The initial conditions of a request, validated against the system (`ss` is where a
/// state-space realisation is kept for the borrow).
fn parse_initial<'a>(
    req: &'a SimulateRequest,
    g: &Tf,
    ss: &'a Option<Ss>,
) -> Result<Initial<'a>, ApiError> {
    let Some(init) = &req.initial else {
        return Ok(Initial::Rest);
    };
    match (&init.output, &init.state) {
        (Some(_), Some(_)) => Err(ApiError::invalid(
            "/initial",
            "give initial output values or a state, not both",
        )),
        (None, None) => Ok(Initial::Rest),
        (Some(v), None) => {
            finite_list(v, "/initial/output", "initial outputs")?;
            let n = g.order();
            if v.len() > n {
                let what = if g.timebase().is_discrete() {
                    "past outputs y[-1], y[-2], ..."
                } else {
                    "output derivatives y(0-), y'(0-), ..."
                };
                return Err(ApiError::invalid(
                    "/initial/output",
                    format!(
                        "{} initial values for a system of order {n}; give at most {n} {what}",
                        v.len()
                    ),
                ));
            }
            Ok(Initial::Output(v))
        }
        (None, Some(x0)) => {
            let Some(ss) = ss else {
                return Err(ApiError::invalid(
                    "/initial/state",
                    "a state refers to a realisation: give the system in state space (a, b, c, d), or give initial output values instead",
                ));
            };
            finite_list(x0, "/initial/state", "the state")?;
            if x0.len() != ss.order() {
                return Err(ApiError::invalid(
                    "/initial/state",
                    format!(
                        "{} state values for a system with {} states; give one per state",
                        x0.len(),
                        ss.order()
                    ),
                ));
            }
            Ok(Initial::State { ss, x0 })
        }
    }
}

/// Orders up to this with a known grid of at most [`LIGHT_MAX_POINTS`] points respond in a
/// few tens of microseconds (as a step does).
const LIGHT_MAX_ORDER: usize = 6;
/// See [`LIGHT_MAX_ORDER`].
const LIGHT_MAX_POINTS: f64 = 2000.0;

/// The `simulate` operation.
pub struct Simulate;

impl Operation for Simulate {
    const NAME: &'static str = "simulate";
    const SUMMARY: &'static str = "The exact response to an impulse, step, ramp, monomial, exponential, sine or sampled input, from initial conditions";
    type Request = SimulateRequest;
    type Response = SimulateResponse;

    fn run(req: &SimulateRequest, limits: &Limits) -> Result<SimulateResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &SimulateRequest) -> bool {
        let points = match (req.n_points, req.t_final, req.dt, &req.input.values) {
            (_, _, _, Some(v)) => Some(v.len() as f64),
            (Some(n), _, _, _) => Some(n as f64),
            (None, Some(tf), Some(dt), _) if dt > 0.0 => Some(tf / dt),
            _ => None,
        };
        order::at_most(&req.system, LIGHT_MAX_ORDER)
            && points.is_some_and(|p| p <= LIGHT_MAX_POINTS)
    }

    fn summary(req: &SimulateRequest) -> RequestSummary {
        RequestSummary {
            method: None,
            order: order::reported(&req.system),
        }
    }

    fn response_numbers(resp: &SimulateResponse) -> usize {
        resp.t.len() + resp.y.len() + resp.u.len()
    }
}

/// Runs a simulate request.
pub fn run(req: &SimulateRequest, limits: &Limits) -> Result<SimulateResponse, ApiError> {
    let g = build_system(&req.system, "/system", limits)?;
    let discrete = g.timebase().is_discrete();
    let (t_final, dt, n_points) =
        grid_options(req.t_final, req.dt, req.n_points, discrete, g.ts(), limits)?;
    let input = parse_input(&req.input, discrete, limits)?;
    let ss = match &req.initial {
        Some(InitialSpec { state: Some(_), .. }) => {
            build_state_space(&req.system, "/system", limits)?
        }
        _ => None,
    };
    let initial = parse_initial(req, &g, &ss)?;
    if !g.is_proper() {
        return Err(ApiError::invalid(
            "/system",
            format!(
                "the system is improper (numerator degree {} > denominator degree {}); simulate needs a proper system",
                g.num().degree(),
                g.den().degree()
            ),
        ));
    }
    let (step, count) = match input.signal {
        Signal::Samples { values, .. } => {
            samples_grid(&g, values.len(), t_final, dt, n_points, limits)?
        }
        _ => {
            let o = StepOptions {
                t_final,
                dt,
                n_points,
                max_points: limits.max_points,
                ..StepOptions::default()
            };
            let (_, step, count) = step_grid(&g, &o).map_err(|e| core_err(e, "/system"))?;
            (step, count)
        }
    };
    let r = simulate(&g, &input, &initial, step, count).map_err(|e| core_err(e, "/system"))?;
    Ok(SimulateResponse {
        t: r.t,
        y: r.y,
        u: r.u,
        output_impulse: r.output_impulse,
        final_value: r.final_value,
        stable: r.stable,
        conventions: conventions::simulate(discrete),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn req(v: serde_json::Value) -> SimulateRequest {
        serde_json::from_value(v).unwrap()
    }

    fn field(v: serde_json::Value) -> String {
        run(&req(v), &Limits::default())
            .unwrap_err()
            .field
            .unwrap_or_default()
    }

    const G: &str = r#"{"num": [1], "den": [1, 1]}"#;

    fn g() -> serde_json::Value {
        serde_json::from_str(G).unwrap()
    }

    #[test]
    fn bad_inputs_name_their_field() {
        let cases = [
            (
                json!({"system": g(), "input": {"kind": "chirp"}}),
                "/input/kind",
            ),
            (
                json!({"system": g(), "input": {"kind": "monomial", "order": 21}}),
                "/input/order",
            ),
            (
                json!({"system": g(), "input": {"kind": "monomial", "order": -1}}),
                "/input/order",
            ),
            (
                json!({"system": g(), "input": {"kind": "monomial"}}),
                "/input/order",
            ),
            (
                json!({"system": g(), "input": {"kind": "step", "rate": 1.0}}),
                "/input/rate",
            ),
            (
                json!({"system": g(), "input": {"kind": "sine", "frequency": 0.0}}),
                "/input/frequency",
            ),
            (
                json!({"system": g(), "input": {"kind": "samples", "values": [1, 2, 3]}, "dt": 0.1, "t_final": 1.0}),
                "/input/values",
            ),
            (
                json!({"system": g(), "input": {"kind": "samples", "values": [1, 2, 3]}, "dt": 0.1, "n_points": 4}),
                "/input/values",
            ),
            (
                json!({"system": g(), "input": {"kind": "samples", "values": [1, 2, 3]}}),
                "/dt",
            ),
            (
                json!({"system": g(), "input": {"kind": "samples", "values": [1, 2], "hold": "cubic"}, "dt": 0.1}),
                "/input/hold",
            ),
            (
                json!({"system": g(), "input": {"kind": "samples", "values": [1, 2], "amplitude": 2}, "dt": 0.1}),
                "/input/amplitude",
            ),
            (
                json!({"system": g(), "input": {"kind": "impulse", "impulse_scaling": "unit"}}),
                "/input/impulse_scaling",
            ),
            (
                json!({"system": g(), "input": {"kind": "step"}, "initial": {"output": [1, 2]}}),
                "/initial/output",
            ),
            (
                json!({"system": g(), "input": {"kind": "step"}, "initial": {"state": [1]}}),
                "/initial/state",
            ),
            (
                json!({"system": {"a": [[-1]], "b": [1], "c": [1]}, "input": {"kind": "step"}, "initial": {"state": [1, 2]}}),
                "/initial/state",
            ),
            (
                json!({"system": g(), "input": {"kind": "step"}, "initial": {"state": [1], "output": [1]}}),
                "/initial",
            ),
            (
                json!({"system": {"num": [1, 0, 0], "den": [1, 1]}, "input": {"kind": "step"}}),
                "/system",
            ),
            (
                json!({"system": {"num": [1], "den": [1, 1], "ts": 0.1}, "input": {"kind": "step"}, "dt": 0.2}),
                "/dt",
            ),
            (
                json!({"system": {"num": [1], "den": [1, 1], "ts": 0.1}, "input": {"kind": "samples", "values": [1, 2]}, "t_final": 0.5}),
                "/input/values",
            ),
        ];
        for (body, want) in cases {
            assert_eq!(field(body.clone()), want, "{body}");
        }
        // the message says what would be accepted
        let e = run(
            &req(json!({"system": g(), "input": {"kind": "chirp"}})),
            &Limits::default(),
        )
        .unwrap_err();
        assert!(
            e.message.contains("exponential, sine, samples"),
            "{}",
            e.message
        );
        // non-finite numbers (possible over gRPC)
        let mut r = req(json!({"system": g(), "input": {"kind": "exponential", "rate": 1.0}}));
        r.input.rate = Some(f64::NAN);
        assert_eq!(
            run(&r, &Limits::default()).unwrap_err().field.as_deref(),
            Some("/input/rate")
        );
        let mut r = req(json!({"system": g(), "input": {"kind": "sine", "frequency": 1.0}}));
        r.input.frequency = Some(f64::INFINITY);
        assert_eq!(
            run(&r, &Limits::default()).unwrap_err().field.as_deref(),
            Some("/input/frequency")
        );
    }

    #[test]
    fn a_state_space_system_takes_a_state() {
        // x' = -x + u, y = 2x, x(0) = 1.5, zero input: y = 3 e^{-t}
        let r = run(
            &req(json!({"system": {"a": [[-1]], "b": [[1]], "c": [[2]], "d": 0}, "input": {"kind": "step", "amplitude": 0}, "initial": {"state": [1.5]}, "t_final": 2, "dt": 0.5})),
            &Limits::default(),
        )
        .unwrap();
        for (t, y) in r.t.iter().zip(&r.y) {
            assert!((y - 3.0 * (-t).exp()).abs() < 1e-14, "{t}: {y}");
        }
        assert_eq!(r.final_value, Some(0.0));
        assert_eq!(r.t.len(), 5);
    }

    #[test]
    fn samples_define_the_grid() {
        let r = run(
            &req(json!({"system": g(), "input": {"kind": "samples", "values": [0, 1, 2, 3], "hold": "zoh"}, "t_final": 0.3})),
            &Limits::default(),
        )
        .unwrap();
        assert_eq!(r.t.len(), 4);
        assert!((r.t[3] - 0.3).abs() < 1e-15);
        assert_eq!(r.u, vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(r.final_value, None);
        // the response to zoh samples of 1/(s+1): y_{k+1} = e^{-dt} y_k + (1 - e^{-dt}) u_k
        let a = (-0.1f64).exp();
        let mut want = 0.0;
        for k in 0..4 {
            assert!((r.y[k] - want).abs() < 1e-14, "{k}");
            want = a * want + (1.0 - a) * k as f64;
        }
    }

    #[test]
    fn the_discrete_impulse_scales_and_the_continuous_one_does_not() {
        let d = json!({"num": [1], "den": [1, -0.5], "ts": 0.5});
        let unit = run(
            &req(json!({"system": d, "input": {"kind": "impulse", "impulse_scaling": "unit_area"}, "t_final": 2})),
            &Limits::default(),
        )
        .unwrap();
        assert_eq!(unit.u[0], 2.0);
        assert_eq!(unit.y[1], 2.0);
        let c = run(
            &req(json!({"system": {"num": [2, 1], "den": [1, 1]}, "input": {"kind": "impulse", "amplitude": 3, "impulse_scaling": "unit_area"}, "t_final": 1, "dt": 0.5})),
            &Limits::default(),
        )
        .unwrap();
        // (2s + 1)/(s + 1) = 2 - 1/(s + 1)
        assert_eq!(c.output_impulse, 6.0);
        assert!((c.y[0] + 3.0).abs() < 1e-15);
        assert!(c.u.iter().all(|&v| v == 0.0));
        assert_eq!(
            c.conventions.get("impulse_scaling").map(|s| &s[..4]),
            Some("dira")
        );
    }
}
