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

/// The members of a batch line (any other member makes [`parse_line_fast`] give up).
#[derive(Deserialize)]
#[serde(field_identifier, rename_all = "lowercase")]
enum FastKey {
    Id,
    Op,
    Params,
}

/// Reads a whole batch line object for [`parse_line_fast`]: `params` is decoded in place
/// as the request of the `op` read before it (the usual order); only when `params` comes
/// first is its text kept and decoded once `op` is known.
struct FastLine;

/// A line's `params` decoded in place as a request of the operation: absent or `null`
/// params are `{}`.
struct FastParams(Op);

impl<'de> serde::de::DeserializeSeed<'de> for FastParams {
    type Value = Request;

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Request, D::Error> {
        d.deserialize_option(self)
    }
}

impl<'de> serde::de::Visitor<'de> for FastParams {
    type Value = Request;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("the params of the operation")
    }

    fn visit_none<E: serde::de::Error>(self) -> Result<Request, E> {
        Request::from_slice_fast(self.0, b"{}").ok_or_else(|| E::custom("params"))
    }

    fn visit_unit<E: serde::de::Error>(self) -> Result<Request, E> {
        self.visit_none()
    }

    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> Result<Request, D::Error> {
        Request::deserialize_op(self.0, d)
    }
}

impl<'de> serde::de::Visitor<'de> for FastLine {
    type Value = (Value, Request);

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a batch line object")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        use serde::de::Error;
        let mut id: Option<Value> = None;
        let mut op: Option<Op> = None;
        let mut req: Option<Request> = None;
        let mut early: Option<Option<&'de RawValue>> = None;
        while let Some(key) = map.next_key::<FastKey>()? {
            match key {
                FastKey::Id => {
                    if id.is_some() {
                        return Err(A::Error::duplicate_field("id"));
                    }
                    id = Some(map.next_value()?);
                }
                FastKey::Op => {
                    if op.is_some() {
                        return Err(A::Error::duplicate_field("op"));
                    }
                    let name: &'de str = map.next_value()?;
                    op = Some(Op::from_name(name).ok_or_else(|| A::Error::custom("op"))?);
                }
                FastKey::Params => {
                    if req.is_some() || early.is_some() {
                        return Err(A::Error::duplicate_field("params"));
                    }
                    match op {
                        Some(op) => req = Some(map.next_value_seed(FastParams(op))?),
                        None => early = Some(map.next_value()?),
                    }
                }
            }
        }
        let op = op.ok_or_else(|| A::Error::missing_field("op"))?;
        let req = match req {
            Some(r) => r,
            None => {
                let params = early.flatten().map_or("{}", |p| p.get());
                Request::from_slice_fast(op, params.as_bytes())
                    .ok_or_else(|| A::Error::custom("params"))?
            }
        };
        Ok((id.unwrap_or(Value::Null), req))
    }
}

/// The id and request of a well-formed line, read straight from its bytes in one pass (no
/// [`Value`] tree of the params, no second scan of their text), or `None` for anything
/// else — invalid JSON, an unknown member or op, a duplicate key, params the operation
/// rejects — which [`parse_line`] + [`parse_item`] then read as before, with their exact
/// errors. For a line both accept they give the same id and request: serde reads the same
/// numbers and strings from the text as from the value tree.
pub fn parse_line_fast(line: &[u8]) -> Option<(Value, Request)> {
    use serde::Deserializer as _;
    // UTF-8 checked once for the line, not once per string (see `decode_fast`)
    let text = std::str::from_utf8(line).ok()?;
    let mut de = serde_json::Deserializer::from_str(text);
    let r = (&mut de).deserialize_map(FastLine).ok()?;
    de.end().ok()?;
    Some(r)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// What the general path (value tree, then the item) makes of a line.
    fn slow(line: &str) -> Option<(Value, Request)> {
        let (id, req) = parse_item(parse_line(line.as_bytes()).ok()?);
        Some((id, req.ok()?))
    }

    #[test]
    fn the_fast_line_reader_agrees_with_the_general_one() {
        let c2d = r#"{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}"#;
        let accepted = [
            format!(r#"{{"id":1,"op":"c2d","params":{c2d}}}"#),
            format!(r#"{{"op":"c2d","id":"a","params":{c2d}}}"#),
            format!(r#"{{"params":{c2d},"op":"c2d","id":[1,{{"x":null}}]}}"#),
            format!(r#"{{"op":"c2d","params":{c2d}}}"#),
            format!(r#" {{ "id" : 2.5 , "op" : "c2d" , "params" : {c2d} }} "#),
            format!(r#"{{"id":1,"\u006fp":"c2d","params":{c2d}}}"#),
            r#"{"id":3,"op":"margins","params":{"system":{"num":[25],"den":[1,10,10,10]}}}"#
                .to_string(),
            r#"{"id":4,"op":"step","params":{"system":"1/(s+1)","n_points":5,"t_final":1}}"#
                .to_string(),
        ];
        for line in &accepted {
            let fast = parse_line_fast(line.as_bytes());
            assert!(fast.is_some(), "{line}");
            assert_eq!(fast, slow(line), "{line}");
        }
        // everything else is left to the general reader (with its exact errors)
        let refused = [
            format!(r#"{{"id":1,"id":2,"op":"c2d","params":{c2d}}}"#),
            format!(r#"{{"id":1,"op":"c2d","op":"c2d","params":{c2d}}}"#),
            format!(r#"{{"id":1,"op":"c2d","params":{c2d},"params":{c2d}}}"#),
            format!(r#"{{"params":{c2d},"op":"c2d","params":{c2d}}}"#),
            format!(r#"{{"id":1,"op":"nope","params":{c2d}}}"#),
            format!(r#"{{"id":1,"op":"c2d","params":{c2d},"extra":0}}"#),
            format!(r#"{{"id":1,"params":{c2d}}}"#),
            format!(r#"{{"id":1,"op":"c2d","params":{c2d}}} x"#),
            format!(r#"{{"id":1,"op":"c2d","params":[{c2d}]}}"#),
            r#"{"id":1,"op":"c2d","params":null}"#.to_string(),
            r#"{"id":1,"op":"c2d"}"#.to_string(),
            r#"{"id":1,"op":"c2d","params":{"system":{"num":[1],"den":[1,1]},"ts":0.1,"bad":1}}"#
                .to_string(),
            r#"[1,2]"#.to_string(),
            r#"{"id":1,"op":"c2d","params":{"#.to_string(),
        ];
        for line in &refused {
            assert_eq!(parse_line_fast(line.as_bytes()), None, "{line}");
        }
    }
}
