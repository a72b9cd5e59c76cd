//! The transport-neutral layer: requests and responses of the contract (serde), validation
//! that names every bad field by its JSON pointer, the `conventions` of every response, and
//! the one dispatch [`execute`] that the HTTP and gRPC doors, batch and jobs all call.

pub mod analyze;
pub mod batch;
pub mod c2d;
pub mod compare;
pub mod conventions;
pub mod feedback;
pub mod frequency;
pub mod grade;
pub mod grid_json_cache;
pub mod jobs;
pub mod limits;
pub mod margins;
pub mod steady_state;
pub mod step;
pub mod system;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

pub use limits::Limits;

use crate::core::CoreError;
use crate::core::discretize::Warning;
use crate::error::{ApiError, ErrorKind, pointer_token};

/// A structured warning `{"code", "message"}`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct WarningOut {
    /// Machine code, e.g. `delay_rounded`.
    pub code: String,
    /// Sentence.
    pub message: String,
}

impl From<Warning> for WarningOut {
    fn from(w: Warning) -> Self {
        WarningOut {
            code: w.code.to_string(),
            message: w.message,
        }
    }
}

/// A core error about the argument at JSON pointer `base`.
pub(crate) fn core_err(e: CoreError, base: &str) -> ApiError {
    let b = base.to_string();
    ApiError::from_core(
        e,
        move |a| {
            if a == "system" {
                b.clone()
            } else {
                format!("/{a}")
            }
        },
        base,
    )
}

/// The operations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// c2d
    C2d,
    /// feedback
    Feedback,
    /// analyze
    Analyze,
    /// margins
    Margins,
    /// step
    Step,
    /// frequency
    Frequency,
    /// compare: a candidate system against a reference
    Compare,
    /// grade: a student's answer to an analysis problem
    Grade,
}

impl Op {
    /// Every operation, in documentation order.
    pub const ALL: [Op; 8] = [
        Op::C2d,
        Op::Feedback,
        Op::Margins,
        Op::Step,
        Op::Analyze,
        Op::Frequency,
        Op::Compare,
        Op::Grade,
    ];

    /// The operation's name (batch `op`, URL segment).
    pub fn name(self) -> &'static str {
        match self {
            Op::C2d => "c2d",
            Op::Feedback => "feedback",
            Op::Analyze => "analyze",
            Op::Margins => "margins",
            Op::Step => "step",
            Op::Frequency => "frequency",
            Op::Compare => "compare",
            Op::Grade => "grade",
        }
    }

    /// Looks an operation up by name.
    pub fn from_name(name: &str) -> Option<Op> {
        Op::ALL.into_iter().find(|o| o.name() == name)
    }
}

/// A request of any operation. (Built once per call and consumed; boxing the variants
/// would buy nothing.)
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Request {
    /// c2d
    C2d(c2d::C2dRequest),
    /// feedback
    Feedback(feedback::FeedbackRequest),
    /// analyze
    Analyze(analyze::AnalyzeRequest),
    /// margins
    Margins(margins::MarginsRequest),
    /// step
    Step(step::StepRequest),
    /// frequency
    Frequency(frequency::FrequencyRequest),
    /// compare
    Compare(compare::CompareRequest),
    /// grade
    Grade(grade::GradeRequest),
}

/// A response of any operation (serialises as the operation's own object).
#[derive(Clone, Debug, Serialize, PartialEq, utoipa::ToSchema)]
#[serde(untagged)]
pub enum Response {
    /// c2d
    C2d(c2d::C2dResponse),
    /// feedback
    Feedback(feedback::FeedbackResponse),
    /// analyze
    Analyze(analyze::AnalyzeResponse),
    /// margins
    Margins(margins::MarginsResponse),
    /// step
    Step(step::StepResponse),
    /// frequency
    Frequency(frequency::FrequencyResponse),
    /// compare
    Compare(compare::CompareResponse),
    /// grade
    Grade(grade::GradeResponse),
}

impl Request {
    /// The operation.
    pub fn op(&self) -> Op {
        match self {
            Request::C2d(_) => Op::C2d,
            Request::Feedback(_) => Op::Feedback,
            Request::Analyze(_) => Op::Analyze,
            Request::Margins(_) => Op::Margins,
            Request::Step(_) => Op::Step,
            Request::Frequency(_) => Op::Frequency,
            Request::Compare(_) => Op::Compare,
            Request::Grade(_) => Op::Grade,
        }
    }

    /// Decodes an operation's body from JSON bytes (errors carry JSON pointers). Valid
    /// bodies take the plain serde path; only a failing one is decoded again with path
    /// tracking to name the offending field.
    pub fn from_slice(op: Op, body: &[u8]) -> Result<Request, ApiError> {
        let fast = match op {
            Op::C2d => serde_json::from_slice(body).map(Request::C2d),
            Op::Feedback => serde_json::from_slice(body).map(Request::Feedback),
            Op::Analyze => serde_json::from_slice(body).map(Request::Analyze),
            Op::Margins => serde_json::from_slice(body).map(Request::Margins),
            Op::Step => serde_json::from_slice(body).map(Request::Step),
            Op::Frequency => serde_json::from_slice(body).map(Request::Frequency),
            Op::Compare => serde_json::from_slice(body).map(Request::Compare),
            Op::Grade => serde_json::from_slice(body).map(Request::Grade),
        };
        if let Ok(r) = fast {
            return Ok(r);
        }
        let mut de = serde_json::Deserializer::from_slice(body);
        let r = match op {
            Op::C2d => Request::C2d(decode_from(&mut de)?),
            Op::Feedback => Request::Feedback(decode_from(&mut de)?),
            Op::Analyze => Request::Analyze(decode_from(&mut de)?),
            Op::Margins => Request::Margins(decode_from(&mut de)?),
            Op::Step => Request::Step(decode_from(&mut de)?),
            Op::Frequency => Request::Frequency(decode_from(&mut de)?),
            Op::Compare => Request::Compare(decode_from(&mut de)?),
            Op::Grade => Request::Grade(decode_from(&mut de)?),
        };
        de.end().map_err(json_error)?;
        Ok(r)
    }

    /// Decodes an operation's body from a JSON value.
    pub fn from_value(op: Op, v: serde_json::Value) -> Result<Request, ApiError> {
        Ok(match op {
            Op::C2d => Request::C2d(decode_value(v)?),
            Op::Feedback => Request::Feedback(decode_value(v)?),
            Op::Analyze => Request::Analyze(decode_value(v)?),
            Op::Margins => Request::Margins(decode_value(v)?),
            Op::Step => Request::Step(decode_value(v)?),
            Op::Frequency => Request::Frequency(decode_value(v)?),
            Op::Compare => Request::Compare(decode_value(v)?),
            Op::Grade => Request::Grade(decode_value(v)?),
        })
    }

    /// True when the request is certainly small: an a-priori bound of its work is a few tens
    /// of microseconds (low order, few points, no continuous delay in a margins loop, no
    /// automatic time grid). Such requests are computed inline by the service: handing them
    /// to another thread costs several times more than computing them.
    pub fn is_light(&self) -> bool {
        use system::SystemSpec;
        // an upper bound of the order, or None when unknown (an expression with large powers)
        fn order(s: &SystemSpec) -> Option<usize> {
            if let Some(e) = &s.expr {
                let small_powers = e.split('^').skip(1).all(|rest| {
                    let digits: String = rest
                        .trim_start_matches(['(', '-', '+', ' '])
                        .chars()
                        .take_while(|c| c.is_ascii_digit())
                        .collect();
                    digits.parse::<u32>().is_ok_and(|p| p <= 4)
                });
                return (e.len() <= 80 && small_powers).then_some(e.len() / 4 + 1);
            }
            let n = s
                .den
                .as_ref()
                .map(|d| d.len())
                .or(s.poles.as_ref().map(|p| p.len()))
                .or(s.a.as_ref().map(|a| a.len()))?;
            let m = s
                .num
                .as_ref()
                .map(|d| d.len())
                .or(s.zeros.as_ref().map(|z| z.len()))
                .unwrap_or(0);
            Some(n.max(m))
        }
        let delayed = |s: &SystemSpec| {
            s.ts.is_none()
                && (s.delay.is_some_and(|d| d > 0.0)
                    || s.expr.as_ref().is_some_and(|e| e.contains("exp")))
        };
        let small = |s: &SystemSpec, max: usize| order(s).is_some_and(|n| n <= max);
        match self {
            Request::C2d(r) => small(&r.system, 10),
            Request::Feedback(r) => {
                let parts = [Some(&r.plant), r.controller.as_ref(), r.sensor.as_ref()];
                let total: Option<usize> = parts.iter().flatten().map(|s| order(s)).sum();
                total.is_some_and(|n| n <= 10) && r.pade_order.is_none_or(|p| p <= 2)
            }
            Request::Analyze(r) => small(&r.system, 12) && r.n_samples.is_none_or(|n| n <= 2000),
            Request::Margins(r) => small(&r.system, 8) && !delayed(&r.system),
            Request::Step(r) => {
                let points = match (r.n_points, r.t_final, r.dt) {
                    (Some(n), _, _) => Some(n as f64),
                    (None, Some(tf), Some(dt)) if dt > 0.0 => Some(tf / dt),
                    _ => None,
                };
                small(&r.system, 6) && points.is_some_and(|p| p <= 2000.0)
            }
            Request::Frequency(r) => {
                let points = r
                    .frequencies
                    .as_ref()
                    .map(|f| f.len() as u64)
                    .or(r.n_points)
                    .unwrap_or(400);
                small(&r.system, 10) && points <= 1000
            }
            Request::Compare(r) => small(&r.reference, 10) && small(&r.candidate, 10),
            Request::Grade(r) => {
                // the problem is light, and so is every system of the answer
                let problem = grade::problem_op(&r.op)
                    .ok()
                    .filter(|op| matches!(op, Op::C2d | Op::Feedback | Op::Margins | Op::Analyze))
                    .and_then(|op| Request::from_value(op, r.params.clone()).ok());
                let answer_small = r.answer.as_object().is_some_and(|o| {
                    o.len() <= 16
                        && o.values().all(|v| match v {
                            serde_json::Value::Object(_) => {
                                serde_json::from_value::<SystemSpec>(v.clone())
                                    .map_or(true, |s| small(&s, 10))
                            }
                            serde_json::Value::String(e) => e.len() <= 80,
                            serde_json::Value::Array(a) => a.len() <= 64,
                            _ => true,
                        })
                });
                answer_small && problem.is_some_and(|p| p.is_light())
            }
        }
    }

    /// A short description for spans and metrics: (c2d method, system order).
    pub fn summary(&self) -> (Option<String>, Option<usize>) {
        let order = |s: &system::SystemSpec| {
            s.den
                .as_ref()
                .map(|d| d.len().saturating_sub(1))
                .or(s.poles.as_ref().map(|p| p.len()))
                .or(s.a.as_ref().map(|a| a.len()))
        };
        match self {
            Request::C2d(r) => (
                Some(r.method.clone().unwrap_or_else(|| "zoh".into())),
                order(&r.system),
            ),
            Request::Feedback(r) => (None, order(&r.plant)),
            Request::Analyze(r) => (None, order(&r.system)),
            Request::Margins(r) => (None, order(&r.system)),
            Request::Step(r) => (None, order(&r.system)),
            Request::Frequency(r) => (None, order(&r.system)),
            Request::Compare(r) => (None, order(&r.reference)),
            Request::Grade(_) => (None, None),
        }
    }
}

impl Response {
    /// About how many bytes its JSON takes (24 per number of the long arrays, plus 1 KiB).
    pub fn json_size_hint(&self) -> usize {
        let numbers = match self {
            Response::Step(r) => r.t.len() + r.y.len(),
            Response::Frequency(r) => 6 * r.frequencies.len(),
            Response::Analyze(r) => r.impulse_samples.as_ref().map_or(0, |v| v.len()),
            Response::Compare(_) => 64,
            Response::Grade(r) => 64 * r.fields.len(),
            _ => 0,
        };
        1024 + 24 * numbers
    }
}

/// Runs one request: validation, then the core routine. Pure CPU work; callers run it off
/// any async runtime.
pub fn execute(req: &Request, limits: &Limits) -> Result<Response, ApiError> {
    crate::core::budget::scoped(limits.max_work, || dispatch(req, limits))
}

fn dispatch(req: &Request, limits: &Limits) -> Result<Response, ApiError> {
    match req {
        Request::C2d(r) => c2d::run(r, limits).map(Response::C2d),
        Request::Feedback(r) => feedback::run(r, limits).map(Response::Feedback),
        Request::Analyze(r) => analyze::run(r, limits).map(Response::Analyze),
        Request::Margins(r) => margins::run(r, limits).map(Response::Margins),
        Request::Step(r) => step::run(r, limits).map(Response::Step),
        Request::Frequency(r) => frequency::run(r, limits).map(Response::Frequency),
        Request::Compare(r) => compare::run(r, limits).map(Response::Compare),
        Request::Grade(r) => grade::run(r, limits).map(Response::Grade),
    }
}

fn path_to_pointer(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => out.push_str(&format!("/{index}")),
            Segment::Map { key } => out.push_str(&format!("/{}", pointer_token(key))),
            Segment::Enum { variant } => out.push_str(&format!("/{}", pointer_token(variant))),
            Segment::Unknown => {}
        }
    }
    out
}

/// The name between the first pair of backticks of a serde message (`missing field `x``).
fn backticked(msg: &str) -> Option<&str> {
    let start = msg.find('`')? + 1;
    let end = msg[start..].find('`')? + start;
    Some(&msg[start..end])
}

fn json_error(e: serde_json::Error) -> ApiError {
    use serde_json::error::Category;
    match e.classify() {
        Category::Syntax | Category::Eof | Category::Io => ApiError::new(
            ErrorKind::InvalidArgument,
            format!("the body is not valid JSON: {e}"),
        ),
        Category::Data => ApiError::new(ErrorKind::InvalidArgument, e.to_string()),
    }
}

fn path_error(e: serde_path_to_error::Error<serde_json::Error>) -> ApiError {
    let mut pointer = path_to_pointer(e.path());
    let inner = e.into_inner();
    if !matches!(inner.classify(), serde_json::error::Category::Data) {
        return json_error(inner);
    }
    let msg = inner.to_string();
    // serde appends " at line L column C" for slices; drop it from data errors
    let msg = match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg,
    };
    if msg.starts_with("missing field")
        && let Some(name) = backticked(&msg)
    {
        pointer.push('/');
        pointer.push_str(&pointer_token(name));
    }
    let message = if msg.starts_with("invalid type") && msg.contains("expected f64") {
        format!("{msg} (numbers must be JSON numbers; NaN and infinity are not accepted)")
    } else {
        msg
    };
    ApiError {
        kind: ErrorKind::InvalidArgument,
        message,
        field: Some(pointer),
        retry_after: None,
    }
}

/// Decodes a value of `T` with JSON-pointer errors.
pub fn decode_value<T: DeserializeOwned>(v: serde_json::Value) -> Result<T, ApiError> {
    serde_path_to_error::deserialize(v).map_err(path_error)
}

fn decode_from<'de, T: DeserializeOwned>(
    de: &mut serde_json::Deserializer<serde_json::de::SliceRead<'de>>,
) -> Result<T, ApiError> {
    serde_path_to_error::deserialize(de).map_err(path_error)
}

/// Decodes JSON bytes into `T` with JSON-pointer errors.
pub fn decode_slice<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let v = decode_from(&mut de)?;
    de.end().map_err(json_error)?;
    Ok(v)
}
