//! Conversions between the generated [`pb`] messages and the transport-neutral `api`
//! types, the only place where they meet (never in `core` or `api`).
//!
//! Requests: `TryFrom<pb::XRequest> for api::..::XRequest`; a missing message that the
//! JSON contract requires (e.g. `system`) is an [`ApiError`] naming its JSON pointer
//! (`/system`, `/plant`), and every value is otherwise passed through unchanged so the
//! `api` layer validates it exactly as it does a JSON body. Proto3 cannot tell an empty
//! repeated field from an absent one: an empty `num`, `zeros`, `rise_time_limits`,
//! `frequencies`, ... reads as absent (JSON: the member left out), not as `[]`. A system
//! that carries `num`, `den` and `gain` plus `display` or roots is a system returned by
//! the service and is read, as over HTTP, through `num`/`den` with its roots (then empty
//! `zeros`/`poles` mean `[]`).
//!
//! Responses: `From<api::..::XResponse> for pb::XResponse`. An optional number that is not
//! finite becomes absent, as serde_json writes it `null` over HTTP.
//!
//! Batch: `google.protobuf.Struct` / `Value` <-> `serde_json::Value` by a small recursive
//! converter ([`struct_to_json`], [`json_to_struct`], ...); integral numbers become JSON
//! integers (so `n_points: 100` reads as the integer the contract wants), and a number
//! that is NaN or infinite is an error naming its pointer.

use serde_json::{Map, Number, Value};

use super::pb;
use crate::api::analyze::{AnalyzeRequest, AnalyzeResponse, ModeOut, TermOut};
use crate::api::batch::BatchResult;
use crate::api::c2d::{C2dRequest, C2dResponse};
use crate::api::compare::{
    CompareRequest, CompareResponse, FindingOut, FrequencyGridOut, RootMatchOut, Tolerance,
    ToleranceOut,
};
use crate::api::feedback::{FeedbackRequest, FeedbackResponse};
use crate::api::frequency::{FrequencyRequest, FrequencyResponse};
use crate::api::grade::{FieldGrade, GradeRequest, GradeResponse, GradeTolerance};
use crate::api::grade_student::GradeStudentRequest;
use crate::api::margins::{GainMarginOut, MarginOut, MarginsRequest, MarginsResponse};
use crate::api::simulate::{InitialSpec, InputSpec, SimulateRequest, SimulateResponse};
use crate::api::steady_state::{
    DisturbanceOut, ErrorsOut, SteadyStateRequest, SteadyStateResponse,
};
use crate::api::step::{StepInfoOut, StepRequest, StepResponse};
use crate::api::system::{Complex, ScalarOrRows, SystemOut, SystemSpec, VecOrRows};
use crate::api::{Request, Response, WarningOut};
use crate::assignment::{FieldResult, ProblemResult, StudentResult, Unmatched};
use crate::error::{ApiError, ErrorBody, ErrorKind, pointer_token};
use crate::plot::{C2dOverlay, PlotKind, PlotOptions, PlotRequest, kind_names};

/// Largest integer magnitude that an f64 holds exactly (2^53).
const EXACT_INT: f64 = 9_007_199_254_740_992.0;

/// `Some(v)` unless `v` is empty (proto3: empty repeated = absent).
fn present<T>(v: Vec<T>) -> Option<Vec<T>> {
    (!v.is_empty()).then_some(v)
}

/// A non-finite optional number is absent (HTTP writes it null).
fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

fn missing(ptr: &str, name: &str) -> ApiError {
    crate::api::missing_field(ptr, name)
}

/// A required system message, or the error naming it.
fn required_system(s: Option<pb::System>, ptr: &str, name: &str) -> Result<SystemSpec, ApiError> {
    s.map(SystemSpec::from).ok_or_else(|| missing(ptr, name))
}

fn rows(v: Vec<pb::Row>) -> Vec<Vec<f64>> {
    v.into_iter().map(|r| r.values).collect()
}

impl From<pb::Complex> for Complex {
    fn from(z: pb::Complex) -> Self {
        Complex { re: z.re, im: z.im }
    }
}

impl From<Complex> for pb::Complex {
    fn from(z: Complex) -> Self {
        pb::Complex { re: z.re, im: z.im }
    }
}

impl From<pb::System> for SystemSpec {
    fn from(s: pb::System) -> Self {
        let returned = !s.num.is_empty()
            && !s.den.is_empty()
            && s.gain.is_some()
            && (s.display.is_some() || !s.zeros.is_empty() || !s.poles.is_empty());
        let roots = |v: Vec<pb::Complex>| -> Option<Vec<Complex>> {
            let v: Vec<Complex> = v.into_iter().map(Complex::from).collect();
            if returned { Some(v) } else { present(v) }
        };
        SystemSpec {
            num: present(s.num),
            den: present(s.den),
            zeros: roots(s.zeros),
            poles: roots(s.poles),
            gain: s.gain,
            a: present(rows(s.a)),
            b: present(rows(s.b)).map(VecOrRows::Rows),
            c: present(rows(s.c)).map(VecOrRows::Rows),
            d: present(rows(s.d)).map(|r| ScalarOrRows::Rows(VecOrRows::Rows(r))),
            expr: s.expr,
            ts: s.ts,
            delay: s.delay,
            display: s.display,
        }
    }
}

impl From<SystemOut> for pb::System {
    fn from(s: SystemOut) -> Self {
        pb::System {
            num: s.num,
            den: s.den,
            zeros: s.zeros.into_iter().map(pb::Complex::from).collect(),
            poles: s.poles.into_iter().map(pb::Complex::from).collect(),
            gain: Some(s.gain),
            ts: finite(s.ts),
            delay: Some(s.delay.value()),
            display: Some(s.display),
            ..Default::default()
        }
    }
}

impl From<WarningOut> for pb::Warning {
    fn from(w: WarningOut) -> Self {
        pb::Warning {
            code: w.code,
            message: w.message,
        }
    }
}

fn warnings(w: Vec<WarningOut>) -> Vec<pb::Warning> {
    w.into_iter().map(pb::Warning::from).collect()
}

fn complexes(v: Vec<Complex>) -> Vec<pb::Complex> {
    v.into_iter().map(pb::Complex::from).collect()
}

impl TryFrom<pb::C2dRequest> for C2dRequest {
    type Error = ApiError;
    fn try_from(r: pb::C2dRequest) -> Result<Self, ApiError> {
        Ok(C2dRequest {
            system: required_system(r.system, "/system", "system")?,
            ts: r.ts,
            method: r.method,
            prewarp_frequency: r.prewarp_frequency,
        })
    }
}

impl From<C2dResponse> for pb::C2dResponse {
    fn from(r: C2dResponse) -> Self {
        pb::C2dResponse {
            system: Some(r.system.into()),
            method: r.method,
            warnings: warnings(r.warnings),
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::FeedbackRequest> for FeedbackRequest {
    type Error = ApiError;
    fn try_from(r: pb::FeedbackRequest) -> Result<Self, ApiError> {
        Ok(FeedbackRequest {
            plant: required_system(r.plant, "/plant", "plant")?,
            controller: r.controller.map(SystemSpec::from),
            sensor: r.sensor.map(SystemSpec::from),
            sign: r.sign,
            hold: r.hold,
            pade_order: r.pade_order,
            minreal: r.minreal,
            minreal_tolerance: r.minreal_tolerance,
            input: r.input,
            output: r.output,
        })
    }
}

impl From<FeedbackResponse> for pb::FeedbackResponse {
    fn from(r: FeedbackResponse) -> Self {
        pb::FeedbackResponse {
            system: Some(r.system.into()),
            open_loop: Some(r.open_loop.into()),
            poles: complexes(r.poles),
            stable: r.stable,
            warnings: warnings(r.warnings),
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::SteadyStateRequest> for SteadyStateRequest {
    type Error = ApiError;
    fn try_from(r: pb::SteadyStateRequest) -> Result<Self, ApiError> {
        Ok(SteadyStateRequest {
            plant: required_system(r.plant, "/plant", "plant")?,
            controller: r.controller.map(SystemSpec::from),
            sensor: r.sensor.map(SystemSpec::from),
            sign: r.sign,
            hold: r.hold,
            pade_order: r.pade_order,
        })
    }
}

impl From<SteadyStateResponse> for pb::SteadyStateResponse {
    fn from(r: SteadyStateResponse) -> Self {
        let ErrorsOut {
            step,
            ramp,
            parabola,
        } = r.errors;
        let DisturbanceOut { step: d_step } = r.disturbance;
        pb::SteadyStateResponse {
            open_loop: Some(r.open_loop.into()),
            r#type: r.system_type,
            kp: finite(r.kp),
            kv: finite(r.kv),
            ka: finite(r.ka),
            errors: Some(pb::SteadyStateErrors {
                step: finite(step),
                ramp: finite(ramp),
                parabola: finite(parabola),
            }),
            disturbance: Some(pb::SteadyStateDisturbance {
                step: finite(d_step),
            }),
            stable: r.stable,
            warnings: warnings(r.warnings),
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::MarginsRequest> for MarginsRequest {
    type Error = ApiError;
    fn try_from(r: pb::MarginsRequest) -> Result<Self, ApiError> {
        Ok(MarginsRequest {
            system: required_system(r.system, "/system", "system")?,
        })
    }
}

impl From<GainMarginOut> for pb::GainMargin {
    fn from(g: GainMarginOut) -> Self {
        pb::GainMargin {
            value: g.value,
            db: g.db,
            frequency: g.frequency,
        }
    }
}

impl From<MarginOut> for pb::Margin {
    fn from(m: MarginOut) -> Self {
        pb::Margin {
            value: m.value,
            frequency: m.frequency,
        }
    }
}

impl From<MarginsResponse> for pb::MarginsResponse {
    fn from(r: MarginsResponse) -> Self {
        pb::MarginsResponse {
            gain_margin: finite(r.gain_margin),
            gain_margin_db: finite(r.gain_margin_db),
            phase_crossover_frequency: finite(r.phase_crossover_frequency),
            phase_margin: finite(r.phase_margin),
            gain_crossover_frequency: finite(r.gain_crossover_frequency),
            delay_margin: finite(r.delay_margin),
            delay_margin_frequency: finite(r.delay_margin_frequency),
            delay_margin_samples: finite(r.delay_margin_samples),
            stable: r.stable,
            all: Some(pb::AllMargins {
                gain_margins: r.all.gain_margins.into_iter().map(Into::into).collect(),
                phase_margins: r.all.phase_margins.into_iter().map(Into::into).collect(),
                delay_margins: r.all.delay_margins.into_iter().map(Into::into).collect(),
            }),
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::StepRequest> for StepRequest {
    type Error = ApiError;
    fn try_from(r: pb::StepRequest) -> Result<Self, ApiError> {
        Ok(StepRequest {
            system: required_system(r.system, "/system", "system")?,
            t_final: r.t_final,
            dt: r.dt,
            n_points: r.n_points,
            settling_tolerance: r.settling_tolerance,
            rise_time_limits: present(r.rise_time_limits),
            amplitude: r.amplitude,
        })
    }
}

impl From<StepInfoOut> for pb::StepInfo {
    fn from(i: StepInfoOut) -> Self {
        pb::StepInfo {
            rise_time: finite(i.rise_time),
            settling_time: finite(i.settling_time),
            settling_min: finite(i.settling_min),
            settling_max: finite(i.settling_max),
            overshoot: finite(i.overshoot),
            undershoot: finite(i.undershoot),
            peak: finite(i.peak),
            peak_time: finite(i.peak_time),
            steady_state: finite(i.steady_state),
        }
    }
}

impl From<StepResponse> for pb::StepResponse {
    fn from(r: StepResponse) -> Self {
        pb::StepResponse {
            t: r.t,
            y: r.y,
            info: Some(r.info.into()),
            stable: r.stable,
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::SimulateRequest> for SimulateRequest {
    type Error = ApiError;
    fn try_from(r: pb::SimulateRequest) -> Result<Self, ApiError> {
        let input = r.input.ok_or_else(|| {
            ApiError::invalid(
                "/input",
                "input is missing; give {\"kind\": \"step\"} or another input kind",
            )
        })?;
        Ok(SimulateRequest {
            system: required_system(r.system, "/system", "system")?,
            input: InputSpec {
                kind: input.kind,
                amplitude: input.amplitude,
                order: input.order,
                rate: input.rate,
                frequency: input.frequency,
                phase: input.phase,
                values: present(input.values),
                hold: input.hold,
                impulse_scaling: input.impulse_scaling,
            },
            initial: r.initial.map(|i| InitialSpec {
                output: present(i.output),
                state: present(i.state),
            }),
            t_final: r.t_final,
            dt: r.dt,
            n_points: r.n_points,
        })
    }
}

impl From<SimulateResponse> for pb::SimulateResponse {
    fn from(r: SimulateResponse) -> Self {
        pb::SimulateResponse {
            t: r.t,
            y: r.y,
            u: r.u,
            output_impulse: r.output_impulse,
            final_value: finite(r.final_value),
            stable: r.stable,
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::AnalyzeRequest> for AnalyzeRequest {
    type Error = ApiError;
    fn try_from(r: pb::AnalyzeRequest) -> Result<Self, ApiError> {
        Ok(AnalyzeRequest {
            system: required_system(r.system, "/system", "system")?,
            n_samples: r.n_samples,
        })
    }
}

impl From<ModeOut> for pb::Mode {
    fn from(m: ModeOut) -> Self {
        pb::Mode {
            pole: Some(m.pole.into()),
            natural_frequency: finite(m.natural_frequency),
            damping: finite(m.damping),
            time_constant: finite(m.time_constant),
        }
    }
}

impl From<TermOut> for pb::Term {
    fn from(t: TermOut) -> Self {
        pb::Term {
            pole: Some(t.pole.into()),
            power: t.power,
            residue: Some(t.residue.into()),
        }
    }
}

impl From<AnalyzeResponse> for pb::AnalyzeResponse {
    fn from(r: AnalyzeResponse) -> Self {
        pb::AnalyzeResponse {
            system: Some(r.system.into()),
            poles: complexes(r.poles),
            zeros: complexes(r.zeros),
            gain: r.gain,
            dc_gain: finite(r.dc_gain),
            order: r.order,
            relative_order: r.relative_order,
            r#type: r.system_type,
            stable: r.stable,
            marginal: r.marginal,
            modes: r.modes.into_iter().map(pb::Mode::from).collect(),
            partial_fractions: Some(pb::PartialFractions {
                terms: r
                    .partial_fractions
                    .terms
                    .into_iter()
                    .map(pb::Term::from)
                    .collect(),
                direct: r.partial_fractions.direct,
            }),
            impulse_samples: r.impulse_samples.unwrap_or_default(),
            conventions: conventions_pb(r.conventions),
            difference_equation: r.difference_equation.map(|d| pb::DifferenceEquation {
                a: d.a,
                b: d.b,
                input_delay: d.input_delay,
                text: d.text,
            }),
        }
    }
}

impl TryFrom<pb::FrequencyRequest> for FrequencyRequest {
    type Error = ApiError;
    fn try_from(r: pb::FrequencyRequest) -> Result<Self, ApiError> {
        Ok(FrequencyRequest {
            system: required_system(r.system, "/system", "system")?,
            frequencies: present(r.frequencies),
            w_min: r.w_min,
            w_max: r.w_max,
            n_points: r.n_points,
        })
    }
}

/// A list whose elements may be JSON null, as `google.protobuf.Value`s (number or null):
/// the canonical JSON mapping of the message is then the HTTP body, nulls included.
fn nullable(v: Vec<Option<f64>>) -> Vec<prost_types::Value> {
    use prost_types::value::Kind;
    v.into_iter()
        .map(|x| prost_types::Value {
            kind: Some(match x {
                Some(x) => Kind::NumberValue(x),
                None => Kind::NullValue(prost_types::NullValue::NullValue as i32),
            }),
        })
        .collect()
}

impl From<FrequencyResponse> for pb::FrequencyResponse {
    fn from(r: FrequencyResponse) -> Self {
        pb::FrequencyResponse {
            frequencies: r.frequencies,
            magnitude: nullable(r.magnitude),
            magnitude_db: nullable(r.magnitude_db),
            phase: nullable(r.phase),
            real: nullable(r.real),
            imag: nullable(r.imag),
            bandwidth: finite(r.bandwidth),
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl From<pb::PlotOptions> for PlotOptions {
    fn from(p: pb::PlotOptions) -> Self {
        PlotOptions {
            width: p.width,
            height: p.height,
            title: p.title,
            c2d: p.c2d.map(|c| C2dOverlay {
                ts: c.ts,
                method: c.method,
                prewarp_frequency: c.prewarp_frequency,
            }),
            overlay: present(p.overlay.into_iter().map(SystemSpec::from).collect()),
            labels: present(p.labels),
            x_range: present(p.x_range),
            y_range: present(p.y_range),
            margins: p.margins,
        }
    }
}

impl TryFrom<pb::PlotRequest> for PlotRequest {
    type Error = ApiError;
    /// Error pointers are the HTTP body's (`/system/expr`, `/plot/width`): the body of
    /// `POST /v1/plot/{kind}` is the analysis request with `plot` added.
    fn try_from(r: pb::PlotRequest) -> Result<Self, ApiError> {
        use pb::plot_request::Request as R;
        let kind = PlotKind::from_name(&r.kind).ok_or_else(|| {
            ApiError::invalid(
                "/kind",
                format!("unknown plot kind '{}'; kinds: {}", r.kind, kind_names()),
            )
        })?;
        let request = match r.request {
            Some(R::Step(s)) => Request::Step(Box::new(s.try_into()?)),
            Some(R::Frequency(f)) => Request::Frequency(Box::new(f.try_into()?)),
            Some(R::Analyze(a)) => Request::Analyze(Box::new(a.try_into()?)),
            Some(R::Simulate(m)) => Request::Simulate(Box::new(m.try_into()?)),
            None => {
                let name = kind.op().name();
                return Err(missing(&format!("/{name}"), name));
            }
        };
        let options = r.plot.map(PlotOptions::from).unwrap_or_default();
        PlotRequest::new(kind, request, options)
    }
}

impl From<pb::Tolerance> for Tolerance {
    fn from(t: pb::Tolerance) -> Self {
        Tolerance {
            rel: t.rel,
            abs: t.abs,
        }
    }
}

impl From<ToleranceOut> for pb::ToleranceApplied {
    fn from(t: ToleranceOut) -> Self {
        pb::ToleranceApplied {
            rel: t.rel,
            abs: t.abs,
        }
    }
}

impl TryFrom<pb::CompareRequest> for CompareRequest {
    type Error = ApiError;
    fn try_from(r: pb::CompareRequest) -> Result<Self, ApiError> {
        Ok(CompareRequest {
            reference: required_system(r.reference, "/reference", "reference")?,
            candidate: required_system(r.candidate, "/candidate", "candidate")?,
            tolerance: r.tolerance.map(Tolerance::from),
            cancel: r.cancel,
            cancel_tolerance: r.cancel_tolerance,
            up_to_gain: r.up_to_gain,
        })
    }
}

impl From<RootMatchOut> for pb::RootMatch {
    fn from(m: RootMatchOut) -> Self {
        pb::RootMatch {
            reference: m.reference.map(pb::Complex::from),
            candidate: m.candidate.map(pb::Complex::from),
            distance: finite(m.distance),
            backward_error: finite(m.backward_error),
        }
    }
}

impl From<FindingOut> for pb::Finding {
    fn from(f: FindingOut) -> Self {
        pb::Finding {
            code: f.code,
            message: f.message,
            reference: finite(f.reference),
            candidate: finite(f.candidate),
            difference: finite(f.difference),
            ratio: finite(f.ratio),
            roots: f.roots.into_iter().map(pb::RootMatch::from).collect(),
        }
    }
}

impl From<FrequencyGridOut> for pb::FrequencyGrid {
    fn from(g: FrequencyGridOut) -> Self {
        pb::FrequencyGrid {
            w_min: g.w_min,
            w_max: g.w_max,
            n_points: g.n_points,
        }
    }
}

impl From<CompareResponse> for pb::CompareResponse {
    fn from(r: CompareResponse) -> Self {
        pb::CompareResponse {
            equivalent: r.equivalent,
            findings: r.findings.into_iter().map(pb::Finding::from).collect(),
            gain_ratio: finite(r.gain_ratio),
            max_relative_difference: finite(r.max_relative_difference),
            worst_frequency: finite(r.worst_frequency),
            frequency_grid: r.frequency_grid.map(pb::FrequencyGrid::from),
            reference: Some(r.reference.into()),
            candidate: Some(r.candidate.into()),
            tolerance: Some(r.tolerance.into()),
            cancel_tolerance: finite(r.cancel_tolerance),
            up_to_gain: r.up_to_gain,
            conventions: conventions_pb(r.conventions),
        }
    }
}

impl TryFrom<pb::GradeRequest> for GradeRequest {
    type Error = ApiError;
    fn try_from(r: pb::GradeRequest) -> Result<Self, ApiError> {
        let params = match r.params {
            Some(p) => struct_to_json(p, "/params")?,
            None => Value::Object(Map::new()),
        };
        let answer = match r.answer {
            Some(a) => struct_to_json(a, "/answer")?,
            None => return Err(missing("/answer", "answer")),
        };
        Ok(GradeRequest {
            op: r.op,
            params,
            answer,
            tolerance: r.tolerance.map(|t| GradeTolerance {
                rel: t.rel,
                abs: t.abs,
                fields: present_map(t.fields),
            }),
            cancel: r.cancel,
            cancel_tolerance: r.cancel_tolerance,
            up_to_gain: r.up_to_gain,
        })
    }
}

/// `Some(map)` unless empty (proto3: an empty map = absent), with each tolerance converted.
fn present_map(
    m: std::collections::BTreeMap<String, pb::Tolerance>,
) -> Option<std::collections::BTreeMap<String, Tolerance>> {
    (!m.is_empty()).then(|| m.into_iter().map(|(k, v)| (k, v.into())).collect())
}

impl From<FieldGrade> for pb::FieldGrade {
    fn from(f: FieldGrade) -> Self {
        pb::FieldGrade {
            field: f.field,
            correct: f.correct,
            verdict: f.verdict,
            message: f.message,
            reference: Some(json_to_value(f.reference)),
            tolerance: Some(f.tolerance.into()),
            relative_error: finite(f.relative_error),
            comparison: f.comparison.map(|c| pb::CompareResponse::from(*c)),
            error: f.error.map(pb::ErrorBody::from),
        }
    }
}

impl From<GradeResponse> for pb::GradeResponse {
    fn from(r: GradeResponse) -> Self {
        pb::GradeResponse {
            op: r.op,
            score: r.score,
            correct: r.correct,
            total: r.total,
            fields: r.fields.into_iter().map(pb::FieldGrade::from).collect(),
            conventions: conventions_pb(r.conventions),
        }
    }
}

/// The members of an optional Struct at `ptr` (absent: none).
fn struct_members(
    s: Option<prost_types::Struct>,
    ptr: &str,
) -> Result<Map<String, Value>, ApiError> {
    match s {
        None => Ok(Map::new()),
        Some(s) => match struct_to_json(s, ptr)? {
            Value::Object(m) => Ok(m),
            _ => Ok(Map::new()),
        },
    }
}

impl TryFrom<pb::GradeStudentRequest> for GradeStudentRequest {
    type Error = ApiError;
    fn try_from(r: pb::GradeStudentRequest) -> Result<Self, ApiError> {
        let assignment = match r.assignment {
            Some(a) => struct_to_json(a, "/assignment")?,
            None => return Err(missing("/assignment", "assignment")),
        };
        let variables = struct_members(r.variables, "/variables")?;
        Ok(GradeStudentRequest {
            assignment,
            student: r.student,
            answers: struct_members(r.answers, "/answers")?.into_iter().collect(),
            submitted: r.submitted.unwrap_or(true),
            // proto3: an empty Struct is as absent
            variables: (!variables.is_empty()).then_some(variables),
        })
    }
}

impl From<FieldResult> for pb::AssignmentFieldResult {
    fn from(f: FieldResult) -> Self {
        let g = pb::FieldGrade::from(f.grade);
        pb::AssignmentFieldResult {
            field: g.field,
            correct: g.correct,
            verdict: g.verdict,
            message: g.message,
            reference: g.reference,
            tolerance: g.tolerance,
            relative_error: g.relative_error,
            comparison: g.comparison,
            error: g.error,
            points: f.points,
            max_points: f.max_points,
        }
    }
}

impl From<ProblemResult> for pb::AssignmentProblemResult {
    fn from(p: ProblemResult) -> Self {
        pb::AssignmentProblemResult {
            id: p.id,
            score: p.score,
            max_score: p.max_score,
            fields: p.fields.into_iter().map(Into::into).collect(),
            variables: Some(json_object_to_struct(p.variables)),
            error: p.error.map(pb::ErrorBody::from),
        }
    }
}

impl From<Unmatched> for pb::UnmatchedAnswer {
    fn from(u: Unmatched) -> Self {
        pb::UnmatchedAnswer {
            problem: u.problem,
            field: u.field,
            message: u.message,
        }
    }
}

impl From<StudentResult> for pb::GradeStudentResponse {
    fn from(r: StudentResult) -> Self {
        pb::GradeStudentResponse {
            student: r.student,
            assignment: r.assignment,
            score: r.score,
            max_score: r.max_score,
            problems: r.problems.into_iter().map(Into::into).collect(),
            submitted: r.submitted,
            unmatched: r.unmatched.into_iter().map(Into::into).collect(),
        }
    }
}

// ---- google.protobuf.Struct / Value <-> serde_json::Value ----

/// A JSON number from a protobuf number (integral values within 2^53 as integers).
fn number_to_json(x: f64, ptr: &str) -> Result<Value, ApiError> {
    if x.fract() == 0.0 && x.abs() <= EXACT_INT {
        // exact: |x| <= 2^53
        return Ok(Value::Number(Number::from(x as i64)));
    }
    Number::from_f64(x).map(Value::Number).ok_or_else(|| {
        ApiError::invalid(
            ptr,
            format!("numbers must be finite (got {x}); NaN and infinity are not accepted"),
        )
    })
}

/// A protobuf `Value` (found at JSON pointer `ptr`) as a JSON value; an unset kind is
/// null.
pub fn value_to_json(v: prost_types::Value, ptr: &str) -> Result<Value, ApiError> {
    use prost_types::value::Kind;
    Ok(match v.kind {
        None | Some(Kind::NullValue(_)) => Value::Null,
        Some(Kind::BoolValue(b)) => Value::Bool(b),
        Some(Kind::NumberValue(x)) => number_to_json(x, ptr)?,
        Some(Kind::StringValue(s)) => Value::String(s),
        Some(Kind::StructValue(s)) => struct_to_json(s, ptr)?,
        Some(Kind::ListValue(l)) => Value::Array(
            l.values
                .into_iter()
                .enumerate()
                .map(|(i, x)| value_to_json(x, &format!("{ptr}/{i}")))
                .collect::<Result<_, _>>()?,
        ),
    })
}

/// A protobuf `Struct` (found at `ptr`) as a JSON object.
pub fn struct_to_json(s: prost_types::Struct, ptr: &str) -> Result<Value, ApiError> {
    let mut map = Map::new();
    for (k, v) in s.fields {
        let child = format!("{ptr}/{}", pointer_token(&k));
        map.insert(k, value_to_json(v, &child)?);
    }
    Ok(Value::Object(map))
}

/// A JSON value as a protobuf `Value` (every number as a double).
pub fn json_to_value(v: Value) -> prost_types::Value {
    use prost_types::value::Kind;
    let kind = match v {
        Value::Null => Kind::NullValue(prost_types::NullValue::NullValue as i32),
        Value::Bool(b) => Kind::BoolValue(b),
        Value::Number(n) => Kind::NumberValue(n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => Kind::StringValue(s),
        Value::Array(a) => Kind::ListValue(prost_types::ListValue {
            values: a.into_iter().map(json_to_value).collect(),
        }),
        Value::Object(o) => Kind::StructValue(json_object_to_struct(o)),
    };
    prost_types::Value { kind: Some(kind) }
}

fn json_object_to_struct(o: Map<String, Value>) -> prost_types::Struct {
    prost_types::Struct {
        fields: o.into_iter().map(|(k, v)| (k, json_to_value(v))).collect(),
    }
}

/// A JSON value as a protobuf `Struct`: an object's members; anything else is an error
/// (a `Struct` holds only objects).
pub fn json_to_struct(v: Value) -> Result<prost_types::Struct, ApiError> {
    match v {
        Value::Object(o) => Ok(json_object_to_struct(o)),
        other => Err(ApiError::new(
            ErrorKind::Internal,
            format!("expected a JSON object, got {other}"),
        )),
    }
}

/// A batch item as its JSON line `{"id", "op", "params"}` (an empty `op` is left out, as
/// proto3 cannot tell it from an absent one). On error: the item's id as far as it could
/// be read (else null) and the error, whose pointer is within the item.
pub fn batch_item_to_json(item: pb::BatchItem) -> Result<Value, (Value, ApiError)> {
    let mut obj = Map::new();
    let id = match item.id {
        Some(id) => value_to_json(id, "/id").map_err(|e| (Value::Null, e))?,
        None => Value::Null,
    };
    obj.insert("id".into(), id.clone());
    if !item.op.is_empty() {
        obj.insert("op".into(), Value::String(item.op));
    }
    if let Some(p) = item.params {
        obj.insert(
            "params".into(),
            struct_to_json(p, "/params").map_err(|e| (id, e))?,
        );
    }
    Ok(Value::Object(obj))
}

impl From<ErrorBody> for pb::ErrorBody {
    fn from(e: ErrorBody) -> Self {
        pb::ErrorBody {
            code: e.code,
            message: e.message,
            field: e.field,
            line: e.line,
        }
    }
}

/// A batch result line as its message: `result` is the operation's JSON response as a
/// `Struct`.
pub fn batch_result_to_pb(r: BatchResult) -> pb::BatchResult {
    let id = Some(json_to_value(r.id));
    let result = match r.result.map(response_to_struct).transpose() {
        Ok(s) => s,
        Err(e) => {
            return pb::BatchResult {
                id,
                ok: false,
                result: None,
                error: Some(e.body().into()),
            };
        }
    };
    pb::BatchResult {
        id,
        ok: r.ok,
        result,
        error: r.error.map(pb::ErrorBody::from),
    }
}

/// A failed item (one that could not be converted) as its result message.
pub fn failed_item(id: Value, e: &ApiError) -> pb::BatchResult {
    batch_result_to_pb(BatchResult::failed(id, e))
}

/// An operation's response as the `Struct` of its JSON object.
fn response_to_struct(r: Response) -> Result<prost_types::Struct, ApiError> {
    let v = serde_json::to_value(&r).map_err(|e| {
        ApiError::new(
            ErrorKind::Internal,
            format!("the response could not be serialised: {e}"),
        )
    })?;
    json_to_struct(v)
}

/// The conventions map as owned strings (the proto `map<string, string>`).
fn conventions_pb(
    c: crate::api::conventions::Conventions,
) -> std::collections::BTreeMap<String, String> {
    c.iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn tf(num: &[f64], den: &[f64]) -> pb::System {
        pb::System {
            num: num.to_vec(),
            den: den.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn c2d_request_matches_the_json_body() {
        let pb_req = pb::C2dRequest {
            system: Some(tf(&[6.0], &[1.0, 5.0, 4.0])),
            ts: 0.5,
            method: Some("pulse".into()),
            prewarp_frequency: None,
        };
        let from_pb = C2dRequest::try_from(pb_req).unwrap();
        let from_json: C2dRequest = serde_json::from_value(json!({
            "system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": 0.5, "method": "pulse"
        }))
        .unwrap();
        assert_eq!(from_pb, from_json);
    }

    #[test]
    fn zpk_expr_and_delay_forms_match_the_json_body() {
        let pb_req = pb::FeedbackRequest {
            plant: Some(pb::System {
                zeros: vec![],
                poles: vec![
                    pb::Complex { re: -1.0, im: 2.0 },
                    pb::Complex { re: -1.0, im: -2.0 },
                ],
                gain: Some(3.0),
                delay: Some(0.25),
                ..Default::default()
            }),
            controller: Some(pb::System {
                expr: Some("(1.5*z-1.2)/(z-1)".into()),
                ts: Some(0.1),
                ..Default::default()
            }),
            sensor: None,
            sign: Some(-1.0),
            hold: Some("foh".into()),
            pade_order: Some(3),
            minreal: Some(true),
            minreal_tolerance: Some(1e-6),
            input: Some("w".into()),
            output: Some("u".into()),
        };
        let from_pb = FeedbackRequest::try_from(pb_req).unwrap();
        let from_json: FeedbackRequest = serde_json::from_value(json!({
            "plant": {"poles": [{"re": -1.0, "im": 2.0}, {"re": -1.0, "im": -2.0}], "gain": 3.0, "delay": 0.25},
            "controller": {"expr": "(1.5*z-1.2)/(z-1)", "ts": 0.1},
            "sign": -1.0, "hold": "foh", "pade_order": 3, "minreal": true, "minreal_tolerance": 1e-6,
            "input": "w", "output": "u"
        }))
        .unwrap();
        assert_eq!(from_pb, from_json);
    }

    #[test]
    fn step_frequency_analyze_requests_match_the_json_body() {
        let s = || Some(tf(&[1.0], &[1.0, 1.0]));
        let step = StepRequest::try_from(pb::StepRequest {
            system: s(),
            t_final: Some(5.0),
            n_points: Some(11),
            rise_time_limits: vec![0.05, 0.95],
            ..Default::default()
        })
        .unwrap();
        let step_json: StepRequest = serde_json::from_value(json!({
            "system": {"num": [1.0], "den": [1.0, 1.0]}, "t_final": 5.0, "n_points": 11,
            "rise_time_limits": [0.05, 0.95]
        }))
        .unwrap();
        assert_eq!(step, step_json);
        let freq = FrequencyRequest::try_from(pb::FrequencyRequest {
            system: s(),
            frequencies: vec![0.1, 1.0],
            ..Default::default()
        })
        .unwrap();
        let freq_json: FrequencyRequest = serde_json::from_value(json!({
            "system": {"num": [1.0], "den": [1.0, 1.0]}, "frequencies": [0.1, 1.0]
        }))
        .unwrap();
        assert_eq!(freq, freq_json);
        let an = AnalyzeRequest::try_from(pb::AnalyzeRequest {
            system: s(),
            n_samples: Some(4),
        })
        .unwrap();
        let an_json: AnalyzeRequest = serde_json::from_value(json!({
            "system": {"num": [1.0], "den": [1.0, 1.0]}, "n_samples": 4
        }))
        .unwrap();
        assert_eq!(an, an_json);
        let m = MarginsRequest::try_from(pb::MarginsRequest { system: s() }).unwrap();
        let m_json: MarginsRequest =
            serde_json::from_value(json!({"system": {"num": [1.0], "den": [1.0, 1.0]}})).unwrap();
        assert_eq!(m, m_json);
    }

    #[test]
    fn state_space_rows() {
        let row = |v: &[f64]| pb::Row { values: v.to_vec() };
        let spec = SystemSpec::from(pb::System {
            a: vec![row(&[0.0, 1.0]), row(&[-2.0, -3.0])],
            b: vec![row(&[0.0]), row(&[1.0])],
            c: vec![row(&[1.0, 0.0])],
            d: vec![row(&[0.0])],
            ..Default::default()
        });
        let json: SystemSpec = serde_json::from_value(json!({
            "a": [[0.0, 1.0], [-2.0, -3.0]], "b": [[0.0], [1.0]], "c": [[1.0, 0.0]], "d": [[0.0]]
        }))
        .unwrap();
        assert_eq!(spec, json);
    }

    #[test]
    fn missing_system_names_its_pointer() {
        let e = C2dRequest::try_from(pb::C2dRequest::default()).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument);
        assert_eq!(e.field.as_deref(), Some("/system"));
        let e = FeedbackRequest::try_from(pb::FeedbackRequest::default()).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plant"));
    }

    #[test]
    fn a_returned_system_reads_back() {
        let limits = crate::api::Limits::default();
        let req: C2dRequest = serde_json::from_value(json!({
            "system": {"num": [1.0], "den": [1.0, 2.0]}, "ts": 0.1
        }))
        .unwrap();
        let out = crate::api::c2d::run(&req, &limits).unwrap();
        let back = SystemSpec::from(pb::System::from(out.system.clone()));
        let json_back: SystemSpec =
            serde_json::from_value(serde_json::to_value(&out.system).unwrap()).unwrap();
        assert_eq!(back, json_back);
        assert!(crate::api::system::build_system(&back, "/system", &limits).is_ok());
    }

    #[test]
    fn c2d_response_mirrors_the_json_answer() {
        let limits = crate::api::Limits::default();
        let req: C2dRequest = serde_json::from_value(json!({
            "system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": 0.5, "method": "pulse"
        }))
        .unwrap();
        let out = crate::api::c2d::run(&req, &limits).unwrap();
        let json = serde_json::to_value(&out).unwrap();
        let p = pb::C2dResponse::from(out);
        let s = p.system.as_ref().unwrap();
        assert_eq!(json["system"]["num"], json!(s.num));
        assert_eq!(json["system"]["den"], json!(s.den));
        assert_eq!(json["system"]["display"], json!(s.display));
        assert_eq!(json["system"]["delay"].as_f64(), s.delay);
        assert_eq!(json["system"]["ts"].as_f64(), s.ts);
        assert_eq!(json["method"], json!(p.method));
        assert_eq!(json["conventions"], json!(p.conventions));
    }

    #[test]
    fn struct_round_trip_and_integers() {
        let v = json!({"id": "a", "op": "step", "params": {"system": {"num": [1], "den": [1, 0.5]},
            "n_points": 100, "x": null, "flag": true, "nested": [{"k": "v"}, -2.5]}});
        let s = json_to_struct(v.clone()).unwrap();
        let back = struct_to_json(s, "").unwrap();
        assert_eq!(back, v);
        assert!(back["params"]["n_points"].is_u64());
    }

    #[test]
    fn non_finite_numbers_name_their_pointer() {
        let mut s = json_to_struct(json!({"system": {"num": [1.0, 2.0]}})).unwrap();
        let sys = s.fields.get_mut("system").unwrap();
        if let Some(prost_types::value::Kind::StructValue(inner)) = &mut sys.kind {
            inner.fields.insert(
                "ts".into(),
                prost_types::Value {
                    kind: Some(prost_types::value::Kind::NumberValue(f64::NAN)),
                },
            );
        }
        let e = struct_to_json(s, "/params").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/params/system/ts"));
    }

    #[test]
    fn batch_items_become_json_lines() {
        let item = pb::BatchItem {
            id: Some(json_to_value(json!("x1"))),
            op: "margins".into(),
            params: Some(json_to_struct(json!({"system": {"num": [1], "den": [1, 1]}})).unwrap()),
        };
        let line = batch_item_to_json(item).unwrap();
        assert_eq!(
            line,
            json!({"id": "x1", "op": "margins", "params": {"system": {"num": [1], "den": [1, 1]}}})
        );
        let empty = batch_item_to_json(pb::BatchItem::default()).unwrap();
        assert_eq!(empty, json!({"id": null}));
    }
}
