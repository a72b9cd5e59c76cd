//! Batch lines (HTTP NDJSON, `pulso batch`, jobs): `{"id", "op", "params"}` in, and
//! `{"id", "ok": true, "result"}` or `{"id", "ok": false, "error": {"code", "message", "field"}}`
//! out. A line that is not valid JSON yields an error result with `id` null and `field` null;
//! where the input has line numbers (`pulso batch`, the NDJSON stream) such an id-less error
//! names its line, in the message (`line 17: ...`) and as `error.line`.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use serde_json::value::RawValue;

use super::{Limits, Op, Request, Response, execute};
use crate::error::{ApiError, ErrorBody, ErrorKind};

/// One result line.
#[derive(Clone, Debug, Serialize, PartialEq, utoipa::ToSchema)]
pub struct BatchResult {
    /// The request's id, echoed (null when absent or unreadable).
    pub id: Value,
    /// Whether `result` (true) or `error` (false) is present.
    pub ok: bool,
    /// The operation's response.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub result: Option<Response>,
    /// The error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorBody>,
}

impl BatchResult {
    /// A failed item.
    pub fn failed(id: Value, e: &ApiError) -> Self {
        BatchResult {
            id,
            ok: false,
            result: None,
            error: Some(e.body()),
        }
    }

    /// Marks an error result that has no `id` with the 1-based input line it came from
    /// (`number`; None leaves it as it is): `error.line` and a `line N: ` message prefix.
    pub fn at_line(mut self, number: Option<u64>) -> Self {
        if let (Some(n), Some(e)) = (number, self.error.as_mut())
            && self.id.is_null()
            && e.line.is_none()
        {
            e.line = Some(n);
            if !e.message.starts_with(&format!("line {n} ")) {
                e.message = format!("line {n}: {}", e.message);
            }
        }
        self
    }
}

/// `POST /v1/batch` JSON body.
#[derive(Clone, Debug, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BatchRequest {
    /// The request lines.
    pub requests: Vec<Value>,
}

/// `POST /v1/batch` JSON response.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct BatchResponse {
    /// One result per request, in order.
    pub results: Vec<BatchResult>,
}

/// Reads a batch item (a JSON value) into its id and request; the error already carries
/// the item's pointer (`/op`, `/params/...`).
pub fn parse_item(item: Value) -> (Value, Result<Request, ApiError>) {
    let Value::Object(mut obj) = item else {
        return (
            Value::Null,
            Err(ApiError::new(
                ErrorKind::InvalidArgument,
                "a batch item must be a JSON object {\"id\", \"op\", \"params\"}",
            )
            .with_field("")),
        );
    };
    let id = obj.remove("id").unwrap_or(Value::Null);
    for key in obj.keys() {
        if key != "op" && key != "params" {
            let e = ApiError::invalid(
                format!("/{key}"),
                format!("unknown member '{key}'; a batch item has id, op and params"),
            );
            return (id, Err(e));
        }
    }
    let op = match obj.remove("op") {
        Some(Value::String(s)) => s,
        Some(_) => {
            return (
                id,
                Err(ApiError::invalid(
                    "/op",
                    "op must be a string naming the operation",
                )),
            );
        }
        None => {
            return (
                id,
                Err(ApiError::invalid("/op", "op is missing (e.g. \"c2d\")")),
            );
        }
    };
    let Some(op) = Op::from_name(&op) else {
        let names: Vec<&str> = Op::ALL.iter().map(|o| o.name()).collect();
        let e = ApiError::new(
            ErrorKind::Unimplemented,
            format!("unknown op '{op}'; accepted: {}", names.join(", ")),
        )
        .with_field("/op");
        return (id, Err(e));
    };
    let params = obj
        .remove("params")
        .unwrap_or(Value::Object(Default::default()));
    (
        id,
        Request::from_value(op, params).map_err(|e| e.under("/params")),
    )
}

/// A well-formed batch line as it is read by [`parse_line_fast`]: its params stay text.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FastItem<'a> {
    #[serde(default)]
    id: Value,
    #[serde(borrow)]
    op: &'a str,
    #[serde(borrow)]
    params: Option<&'a RawValue>,
}

/// The id and request of a well-formed line, read straight from its bytes (no
/// [`Value`] tree of the params), or `None` for anything else — invalid JSON, an unknown
/// member or op, a duplicate key, params the operation rejects — which
/// [`parse_line`] + [`parse_item`] then read as before, with their exact errors. For a
/// line both accept they give the same id and request: serde reads the same numbers and
/// strings from the text as from the value tree.
pub fn parse_line_fast(line: &[u8]) -> Option<(Value, Request)> {
    let item: FastItem<'_> = serde_json::from_slice(line).ok()?;
    let op = Op::from_name(item.op)?;
    let params = item.params.map_or("{}", |p| p.get());
    let req = Request::from_slice_fast(op, params.as_bytes())?;
    Some((item.id, req))
}

/// Runs one item.
pub fn run_item(item: Value, limits: &Limits) -> BatchResult {
    let (id, req) = parse_item(item);
    run_request(id, req, limits)
}

/// Runs one decoded item.
fn run_request(id: Value, req: Result<Request, ApiError>, limits: &Limits) -> BatchResult {
    match req.and_then(|r| execute(&r, limits).map_err(|e| e.under("/params"))) {
        Ok(result) => BatchResult {
            id,
            ok: true,
            result: Some(result),
            error: None,
        },
        Err(e) => BatchResult::failed(id, &e),
    }
}

/// Parses one NDJSON line; a line that is not valid JSON gives the error of its result
/// line (whose id and field are null). The position is the column within the line (serde
/// counts lines of the line alone, always 1).
pub fn parse_line(line: &[u8]) -> Result<Value, ErrorBody> {
    serde_json::from_slice::<Value>(line).map_err(|e| {
        let text = e.to_string();
        let what = text
            .rfind(" at line ")
            .map_or(text.as_str(), |i| &text[..i]);
        ErrorBody {
            code: ErrorKind::InvalidArgument.code().into(),
            message: format!(
                "the line is not valid JSON: {what} at column {}",
                e.column()
            ),
            field: None,
            line: None,
        }
    })
}

/// Runs one NDJSON line, the `number`-th of its input (1-based) when known: an error
/// result without an id names it (see [`BatchResult::at_line`]).
pub fn run_line(line: &[u8], number: Option<u64>, limits: &Limits) -> BatchResult {
    if let Some((id, req)) = parse_line_fast(line) {
        return run_request(id, Ok(req), limits);
    }
    match parse_line(line) {
        Ok(v) => run_item(v, limits),
        Err(error) => BatchResult {
            id: Value::Null,
            ok: false,
            result: None,
            error: Some(error),
        },
    }
    .at_line(number)
}

/// True for a line that holds only whitespace (skipped, not an item).
pub fn is_blank(line: &[u8]) -> bool {
    line.iter().all(|b| b.is_ascii_whitespace())
}
