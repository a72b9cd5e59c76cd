//! The transport-neutral layer: requests and responses of the contract (serde), validation
//! that names every bad field by its JSON pointer, the `conventions` of every response, and
//! the one dispatch [`execute`] that the HTTP and gRPC doors, batch and jobs all call, over
//! the operations of the [`registry`].

pub mod analyze;
pub mod assignments;
pub mod batch;
pub mod c2d;
pub mod compare;
pub mod conventions;
pub mod feedback;
pub mod frequency;
pub mod grade;
pub mod grade_student;
pub mod grid_json_cache;
pub mod jobs;
pub mod json_out;
pub mod limits;
pub mod maps_only;
pub mod margins;
pub mod ndjson;
pub mod operation;
pub mod raw_json;
pub mod registry;
pub mod simulate;
pub mod steady_state;
pub mod step;
pub mod system;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

pub use limits::Limits;
pub use operation::{Operation, RequestSummary};
pub(crate) use registry::for_each_operation;
pub use registry::{Op, Registered, Request, Response};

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

/// About how many bytes the JSON of an answer with `numbers` numbers in its long arrays
/// takes (24 per number, plus 1 KiB).
pub(crate) fn json_size_hint(numbers: usize) -> usize {
    1024 + 24 * numbers
}

/// Runs one request: validation, then the core routine, under the work budget of `limits`.
/// Pure CPU work; callers run it off any async runtime.
pub fn execute(req: &Request, limits: &Limits) -> Result<Response, ApiError> {
    crate::core::budget::scoped(limits.max_work, || req.dispatch(limits))
}

/// [`execute`] for a request of a known operation, with its own response type (no
/// untyped [`Response`] to unpack).
pub fn execute_op<O: Operation>(
    req: &O::Request,
    limits: &Limits,
) -> Result<O::Response, ApiError> {
    crate::core::budget::scoped(limits.max_work, || O::run(req, limits))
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

pub(crate) fn json_error(e: serde_json::Error) -> ApiError {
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
    let message = if msg.starts_with("missing field")
        && let Some(name) = backticked(&msg)
    {
        missing_field(&pointer, name).message
    } else if msg.starts_with("invalid type") && msg.contains("expected f64") {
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

/// The error of a required member `name` that is absent, at its pointer `ptr`: the same
/// from JSON (serde's `missing field`) and from gRPC (an unset message), saying what to give.
pub fn missing_field(ptr: &str, name: &str) -> ApiError {
    let message = match name {
        "ts" => system::sample_time_message(ptr, None),
        "system" | "plant" | "reference" | "candidate" => {
            format!("{name} is missing; give {}", system::SYSTEM_FORMS)
        }
        _ => format!("missing field `{name}`"),
    };
    ApiError::invalid(ptr, message)
}

/// Decodes a value of `T` with JSON-pointer errors (structs only from JSON objects: see
/// [`maps_only`]).
pub fn decode_value<T: DeserializeOwned>(v: serde_json::Value) -> Result<T, ApiError> {
    serde_path_to_error::deserialize(maps_only::MapsOnly(v)).map_err(path_error)
}

pub(crate) fn decode_from<'de, T: DeserializeOwned>(
    de: &mut serde_json::Deserializer<serde_json::de::SliceRead<'de>>,
) -> Result<T, ApiError> {
    serde_path_to_error::deserialize(maps_only::MapsOnly(de)).map_err(path_error)
}

/// The fast decoding of a body (no path tracking; see [`decode_from`] for the errors).
///
/// The body is checked to be UTF-8 once, up front, and read as a `str`: serde then skips
/// the UTF-8 check of every string and key it reads (2 % of a c2d item, one check per
/// key). A body that is not UTF-8 is not valid JSON: `None`, and the slow path names the
/// error.
pub(crate) fn decode_fast<T: DeserializeOwned>(body: &[u8]) -> Option<T> {
    let text = std::str::from_utf8(body).ok()?;
    let mut de = serde_json::Deserializer::from_str(text);
    let v = T::deserialize(maps_only::MapsOnly(&mut de)).ok()?;
    de.end().ok()?;
    Some(v)
}

/// Decodes JSON bytes into `T` with JSON-pointer errors.
pub fn decode_slice<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    let mut de = serde_json::Deserializer::from_slice(body);
    let v = decode_from(&mut de)?;
    de.end().map_err(json_error)?;
    Ok(v)
}
