//! What the OpenAPI document adds to the schemas derived from the request types, so that it
//! says what the service accepts: the `system` as `oneOf` its forms, the bounds of the
//! configured default [`Limits`], the names of methods, holds, operations and plot kinds
//! (from the lists the handlers use), the job and paging bounds, and every status a route
//! can answer with its problem schema. Everything here is read from the same constants the
//! validation uses; `tests/it/openapi.rs` checks the committed document equals it.
//!
//! What JSON Schema cannot say is in the descriptions: rules across members (a proper
//! transfer function for `c2d`, the sizes of `b` and `c` matching `a`, `w_min < w_max`, a
//! discrete delay in whole samples, an expression's grammar, ...). Such a request is
//! schema-valid and still answered 400 (or 422 when its result cannot be computed).

use serde_json::{Map, Value, json};

use crate::api::Limits;
use crate::api::c2d::METHOD_ALIASES;
use crate::api::grade::GRADABLE;
use crate::plot::{HEIGHT_RANGE, PlotKind, WIDTH_RANGE};

/// The problem-details media type.
const PROBLEM: &str = "application/problem+json";

/// Longest idempotency key (the rule of [`crate::api::jobs::check_idempotency_key`]).
pub const IDEMPOTENCY_KEY_PATTERN: &str = "^[!-~]{1,255}$";

/// Largest continuous delay in seconds (see `api::system` `check_delay`).
const MAX_DELAY_SECONDS: f64 = 1e9;

fn schemas(doc: &mut Value) -> Option<&mut Map<String, Value>> {
    doc.pointer_mut("/components/schemas")?.as_object_mut()
}

/// `ts` and `delay` of every form.
fn timing() -> Map<String, Value> {
    let mut m = Map::new();
    m.insert(
        "ts".into(),
        json!({
            "type": ["number", "null"],
            "exclusiveMinimum": 0,
            "description": "Sample time in seconds (> 0); absent or null: a continuous system"
        }),
    );
    m.insert(
        "delay".into(),
        json!({
            "type": ["number", "null"],
            "minimum": 0,
            "maximum": MAX_DELAY_SECONDS,
            "description": "Delay >= 0: seconds (continuous), or whole samples (discrete; at most max_delay_samples)"
        }),
    );
    m.insert(
        "display".into(),
        json!({"type": ["string", "null"], "description": "Ignored on input (systems returned by the service carry it)"}),
    );
    m
}

fn coefficients(limits: &Limits, what: &str) -> Value {
    json!({
        "type": "array",
        "items": {"type": "number"},
        "minItems": 1,
        "maxItems": limits.max_order + 1,
        "description": format!("{what} coefficients, highest power first (degree at most max_order = {})", limits.max_order)
    })
}

fn roots(limits: &Limits, what: &str) -> Value {
    json!({
        "type": ["array", "null"],
        "items": {"$ref": "#/components/schemas/Complex"},
        "maxItems": limits.max_order,
        "description": what
    })
}

/// The members of every form of a system object.
const FORM_MEMBERS: [&str; 10] = [
    "num", "den", "zeros", "poles", "gain", "a", "b", "c", "d", "expr",
];

fn form(title: &str, description: &str, props: Value, required: &[&str]) -> Value {
    let mut p = timing();
    // a member given as null is absent, so another form's members may be null
    for m in FORM_MEMBERS {
        p.insert(m.into(), json!({"type": "null"}));
    }
    if let Value::Object(own) = props {
        p.extend(own);
    }
    json!({
        "title": title,
        "type": "object",
        "description": description,
        "properties": p,
        "required": required,
        "additionalProperties": false
    })
}

/// The `system` schema: a bare expression string or an object in exactly one form.
fn system_schema(limits: &Limits) -> Value {
    let n = limits.max_order;
    let vec_n = json!({
        "oneOf": [
            {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": n},
            {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": n}, "minItems": 1, "maxItems": n}
        ]
    });
    let expr = json!({
        "type": "string",
        "minLength": 1,
        "maxLength": limits.max_expr_len,
        "description": "An expression in s (continuous) or z (discrete, with ts), e.g. 5/(s+3)^2, exp(-0.2*s)/(s+1), 0.5/(z-0.5); its grammar: docs/API.md"
    });
    let tf = form(
        "SystemTf",
        "Transfer function num/den",
        json!({"num": coefficients(limits, "Numerator"), "den": coefficients(limits, "Denominator (not all zeros)")}),
        &["num", "den"],
    );
    let zpk = form(
        "SystemZpk",
        "Zeros, poles and gain (complex roots in conjugate pairs)",
        json!({
            "zeros": roots(limits, "Zeros (default none)"),
            "poles": roots(limits, "Poles (default none)"),
            "gain": {"type": "number"}
        }),
        &["gain"],
    );
    let ss = form(
        "SystemSs",
        "State space a (n×n), b (n×1), c (1×n), d (1×1, default 0); the sizes must agree",
        json!({
            "a": {
                "type": "array",
                "items": {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": n},
                "minItems": 1,
                "maxItems": n,
                "description": "State matrix, rows"
            },
            "b": vec_n.clone(),
            "c": vec_n,
            "d": {"oneOf": [
                {"type": ["number", "null"]},
                {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": 1},
                {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 1, "maxItems": 1}, "minItems": 1, "maxItems": 1}
            ]}
        }),
        &["a", "b", "c"],
    );
    let expr_form = form(
        "SystemExpr",
        "An expression (with ts: in z)",
        json!({"expr": expr.clone()}),
        &["expr"],
    );
    let returned = form(
        "SystemReturned",
        "A system object as the service returns it (read through num/den)",
        json!({
            "num": coefficients(limits, "Numerator"),
            "den": coefficients(limits, "Denominator"),
            "zeros": roots(limits, "Zeros"),
            "poles": roots(limits, "Poles"),
            "gain": {"type": "number"}
        }),
        &["num", "den", "zeros", "poles", "gain"],
    );
    json!({
        "description": "A system: an expression string (read as {\"expr\": string}), or an object in exactly one form, each with ts and delay",
        "oneOf": [expr, tf, zpk, ss, expr_form, returned],
        "examples": ["5/(s+3)^2", {"num": [1], "den": [1, 1]}]
    })
}

/// Sets `patch`'s members on the property `prop` of `schema` (when it has it).
fn patch_property(schema: &mut Value, prop: &str, patch: &Value) {
    let Some(target) = schema
        .get_mut("properties")
        .and_then(|p| p.get_mut(prop))
        .and_then(Value::as_object_mut)
    else {
        return;
    };
    if let Value::Object(p) = patch {
        for (k, v) in p {
            if k == "enum" {
                // an optional member may also be null
                let nullable = target
                    .get("type")
                    .and_then(Value::as_array)
                    .is_some_and(|t| t.iter().any(|x| x == "null"));
                let mut values = v.as_array().cloned().unwrap_or_default();
                if nullable {
                    values.push(Value::Null);
                }
                target.insert(k.clone(), Value::Array(values));
            } else {
                target.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The bounds and names of request members, `(component, member, patch)`; `*` is every
/// request component.
fn member_rules(limits: &Limits) -> Vec<(&'static str, &'static str, Value)> {
    let methods: Vec<&str> = METHOD_ALIASES.iter().map(|(name, _)| *name).collect();
    let gradable: Vec<&str> = GRADABLE.iter().map(|op| op.name()).collect();
    vec![
        ("*", "ts", json!({"exclusiveMinimum": 0})),
        ("*", "method", json!({"enum": methods})),
        ("FeedbackRequest", "hold", json!({"enum": ["zoh", "foh"]})),
        (
            "FeedbackRequest",
            "pade_order",
            json!({"minimum": 0, "maximum": limits.max_pade_order}),
        ),
        ("FeedbackRequest", "sign", json!({"enum": [-1, 1]})),
        (
            "StepRequest",
            "n_points",
            json!({"minimum": 2, "maximum": limits.max_points}),
        ),
        (
            "FrequencyRequest",
            "n_points",
            json!({"minimum": 1, "maximum": limits.max_points}),
        ),
        (
            "FrequencyRequest",
            "frequencies",
            json!({"minItems": 1, "maxItems": limits.max_frequencies, "items": {"type": "number", "minimum": 0}}),
        ),
        ("FrequencyRequest", "w_min", json!({"exclusiveMinimum": 0})),
        ("FrequencyRequest", "w_max", json!({"exclusiveMinimum": 0})),
        (
            "AnalyzeRequest",
            "n_samples",
            json!({"maximum": limits.max_impulse_samples}),
        ),
        ("GradeRequest", "op", json!({"enum": gradable})),
        ("*", "prewarp_frequency", json!({"exclusiveMinimum": 0})),
        (
            "PlotOptions",
            "width",
            json!({"minimum": WIDTH_RANGE.0, "maximum": WIDTH_RANGE.1}),
        ),
        (
            "PlotOptions",
            "height",
            json!({"minimum": HEIGHT_RANGE.0, "maximum": HEIGHT_RANGE.1}),
        ),
    ]
}

/// A job's body: a batch of at least one item, at most the default `--max-job-items`.
fn job_submission(batch: &Value, max_items: usize) -> Value {
    let mut s = batch.clone();
    if let Some(r) = s
        .pointer_mut("/properties/requests")
        .and_then(Value::as_object_mut)
    {
        r.insert("minItems".into(), json!(1));
        r.insert("maxItems".into(), json!(max_items));
    }
    if let Some(o) = s.as_object_mut() {
        o.insert(
            "description".into(),
            json!("A job: {\"requests\": [...]} with at least one batch item (or, with Content-Type: application/x-ndjson, one item per line)"),
        );
    }
    s
}

/// One batch item: any JSON value is taken (an item that is not a valid request gets an
/// error result of its own, in its place, and the others still run).
fn batch_item() -> Value {
    let ops: Vec<&str> = crate::api::Op::ALL.iter().map(|op| op.name()).collect();
    json!({
        "description": format!(
            "One request {{\"id\", \"op\", \"params\"}}: `op` is one of {}, `params` its request body, `id` (any JSON value) is echoed in its result. Any JSON value is accepted here: an item that is not a valid request gets an error result in its place",
            ops.join(", ")
        ),
        "examples": [{"id": 1, "op": "c2d", "params": {"system": "1/(s+1)", "ts": 0.1}}]
    })
}

/// serde_json writes a number that is not finite (an infinite gain margin, the dB of a
/// zero) as null: every number of a response may be null.
fn nullable_numbers(schema: &mut Value) {
    match schema {
        Value::Object(o) => {
            if o.get("type") == Some(&json!("number")) {
                o.insert("type".into(), json!(["number", "null"]));
            }
            for v in o.values_mut() {
                nullable_numbers(v);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(nullable_numbers),
        _ => {}
    }
}

/// Points every `$ref` to `from` in `schema` at `to`.
fn retarget(schema: &mut Value, from: &str, to: &str) {
    match schema {
        Value::Object(o) => {
            if o.get("$ref").and_then(Value::as_str) == Some(from) {
                o.insert("$ref".into(), json!(to));
            }
            o.values_mut().for_each(|v| retarget(v, from, to));
        }
        Value::Array(a) => a.iter_mut().for_each(|v| retarget(v, from, to)),
        _ => {}
    }
}

fn problem_response(description: &str) -> Value {
    json!({
        "description": description,
        "content": {PROBLEM: {"schema": {"$ref": "#/components/schemas/Problem"}}}
    })
}

/// Adds the response `status` to an operation unless it has it.
fn ensure_response(op: &mut Value, status: &str, description: &str) {
    if let Some(r) = op.get_mut("responses").and_then(Value::as_object_mut)
        && !r.contains_key(status)
    {
        r.insert(status.to_string(), problem_response(description));
    }
}

/// The statuses every `/v1/` route can answer besides its own.
fn common_statuses(path: &str, method: &str, op: &mut Value) {
    if path.starts_with("/v1/") {
        ensure_response(
            op,
            "401",
            "API keys are on and the request has no valid `Authorization: Bearer <key>` (WWW-Authenticate)",
        );
        ensure_response(
            op,
            "429",
            "The caller's request or item rate limit (Retry-After)",
        );
        if method == "post" {
            ensure_response(
                op,
                "400",
                "Invalid input; `field` is the JSON pointer of the offending member",
            );
            ensure_response(op, "408", "The body did not arrive within the body timeout");
            ensure_response(op, "413", "Body larger than the limit");
            ensure_response(op, "415", "Body is not JSON");
        }
        if path.starts_with("/v1/jobs") {
            ensure_response(
                op,
                "503",
                "Async jobs are not enabled, or the job store is unavailable (Retry-After)",
            );
        }
    }
    if path == "/metrics" {
        ensure_response(
            op,
            "401",
            "/metrics has its own key (--metrics-key) and the request does not carry it",
        );
    }
}

fn parameter_schema(op: &mut Value, name: &str, schema: Value) {
    if let Some(params) = op.get_mut("parameters").and_then(Value::as_array_mut) {
        for p in params {
            if p["name"] == name {
                p["schema"] = schema.clone();
            }
        }
    }
}

/// One real request per operation, the example of its body (the `c2d` one is the seed's
/// G(s) = 6/((s+1)(s+4)) of tests/fixtures/public.jsonl); each is run in the tests below.
pub const EXAMPLES: &[(&str, &str)] = &[
    (
        "c2d",
        r#"{"system": {"num": [6], "den": [1, 5, 4]}, "ts": 1, "method": "pulse"}"#,
    ),
    (
        "feedback",
        r#"{"plant": {"num": [2], "den": [1, 4, 0]}, "controller": {"num": [1.5, -1.2], "den": [1, -1], "ts": 1}, "sign": -1, "hold": "zoh"}"#,
    ),
    (
        "margins",
        r#"{"system": {"num": [25], "den": [1, 10, 10, 10]}}"#,
    ),
    (
        "step",
        r#"{"system": {"num": [1, 0], "den": [1, 3, 2], "ts": 1}, "t_final": 10}"#,
    ),
    (
        "simulate",
        r#"{"system": {"num": [1], "den": [1, 1]}, "input": {"kind": "ramp"}, "initial": {"output": [1]}, "t_final": 5, "n_points": 51}"#,
    ),
    (
        "plot/response",
        r#"{"system": {"num": [1], "den": [1, -0.5], "ts": 0.5}, "input": {"kind": "step"}, "initial": {"output": [1]}, "t_final": 5}"#,
    ),
    (
        "steady_state",
        r#"{"plant": {"num": [2], "den": [1, 4, 0]}, "controller": {"num": [1.5, -1.2], "den": [1, -1], "ts": 1}, "sign": -1, "hold": "zoh"}"#,
    ),
    (
        "analyze",
        r#"{"system": {"num": [1, 0], "den": [1, 3, 2], "ts": 1}, "n_samples": 5}"#,
    ),
    (
        "frequency",
        r#"{"system": "25/(s^3+10*s^2+10*s+10)", "frequencies": [0.1, 1, 10]}"#,
    ),
    (
        "compare",
        r#"{"reference": {"num": [1], "den": [1, 1]}, "candidate": "1/(s+1)"}"#,
    ),
    (
        "grade",
        r#"{"op": "c2d", "params": {"system": "1/(s+1)", "ts": 0.1}, "answer": {"system": {"num": [0.09516258196404048], "den": [1, -0.9048374180359595]}}}"#,
    ),
    (
        "grade_student",
        r#"{"assignment": {"id": "hw1", "seed": 7, "problem": [{"id": "q1", "statement": "Discretise {K}/(s+1) with a ZOH, T = {T} s.", "op": "c2d", "params": {"system": "{K}/(s+1)", "ts": "{T}"}, "ask": {"system": 2}, "variables": {"K": [1, 2], "T": [0.1, 0.5]}}]}, "student": "ana@uni.edu", "answers": {"q1": {"system": "0.1903/(z-0.9048)"}}}"#,
    ),
    (
        "assignments/grade",
        r#"{"assignment": {"id": "hw1", "seed": 7, "problem": [{"id": "q1", "statement": "Discretise {K}/(s+1) with a ZOH, T = {T} s.", "op": "c2d", "params": {"system": "{K}/(s+1)", "ts": "{T}"}, "ask": {"system": 2}, "variables": {"K": [1, 2], "T": [0.1, 0.5]}}]}, "submissions": [{"student": "ana@uni.edu", "answers": {"q1": {"system": "0.1903/(z-0.9048)"}}}], "roster": ["ana@uni.edu", "bo@uni.edu"]}"#,
    ),
    (
        "assignments/sheet",
        r#"{"assignment": {"id": "hw1", "seed": 7, "problem": [{"id": "q1", "statement": "Discretise {K}/(s+1) with a ZOH, T = {T} s.", "op": "c2d", "params": {"system": "{K}/(s+1)", "ts": "{T}"}, "ask": {"system": 2}, "variables": {"K": [1, 2], "T": [0.1, 0.5]}}]}, "student": "ana@uni.edu"}"#,
    ),
    (
        "assignments/key",
        r#"{"assignment": {"id": "hw1", "seed": 7, "problem": [{"id": "q1", "statement": "Discretise {K}/(s+1) with a ZOH, T = {T} s.", "op": "c2d", "params": {"system": "{K}/(s+1)", "ts": "{T}"}, "ask": {"system": 2}, "variables": {"K": [1, 2], "T": [0.1, 0.5]}}]}, "student": "ana@uni.edu", "variables": {"q1": {"K": 2, "T": 0.1}}}"#,
    ),
];

/// The security scheme of the API keys (optional: a server runs with or without them).
fn security(doc: &mut Value) {
    if let Some(c) = doc.get_mut("components").and_then(Value::as_object_mut) {
        c.insert(
            "securitySchemes".into(),
            json!({"bearer": {
                "type": "http",
                "scheme": "bearer",
                "description": "An API key (`pulso new-key LABEL`), required on /v1/ when the server runs with --api-keys-file"
            }}),
        );
    }
}

/// The assignment file's bounds (the limits its validation checks) and the forms serde
/// takes that the derived schemas do not state; a grade's `reference` is any JSON value.
fn assignment_schemas(s: &mut Map<String, Value>, limits: &Limits) {
    s.insert(
        "VariableFile".into(),
        json!({
            "description": "A variable's values: a list of numbers or strings (one is picked), or a grid {min, max, step} (one of min, min + step, ..., max)",
            "oneOf": [
                {"type": "array", "minItems": 1, "maxItems": limits.max_variable_values,
                 "items": {"type": ["number", "string"]}},
                {"$ref": "#/components/schemas/GridFile"}
            ]
        }),
    );
    if let Some(p) = s
        .get_mut("AssignmentFile")
        .and_then(|a| a.pointer_mut("/properties/seed"))
        .and_then(Value::as_object_mut)
    {
        p.insert(
            "maximum".into(),
            json!(crate::assignment::validate::MAX_SEED),
        );
    }
    if let Some(p) = s
        .get_mut("AssignmentFile")
        .and_then(|a| a.pointer_mut("/properties/problem"))
        .and_then(Value::as_object_mut)
    {
        p.insert("minItems".into(), json!(1));
        p.insert("maxItems".into(), json!(limits.max_problems));
    }
    if let Some(pf) = s.get_mut("ProblemFile") {
        let gradable: Vec<&str> = GRADABLE.iter().map(|op| op.name()).collect();
        patch_property(pf, "op", &json!({"enum": gradable}));
        if let Some(a) = pf
            .pointer_mut("/properties/ask")
            .and_then(Value::as_object_mut)
        {
            a.insert(
                "additionalProperties".into(),
                json!({"type": "number", "minimum": 0}),
            );
            a.insert("minProperties".into(), json!(1));
        }
        if let Some(v) = pf
            .pointer_mut("/properties/variables")
            .and_then(Value::as_object_mut)
        {
            v.insert("maxProperties".into(), json!(limits.max_variables));
        }
    }
    if let Some(r) = s
        .get_mut("FieldGrade")
        .and_then(|f| f.pointer_mut("/properties/reference"))
        .and_then(Value::as_object_mut)
    {
        r.remove("type");
    }
    for name in ["AssignmentGradeRequest", "AssignmentStudentRequest"] {
        if let Some(v) = s
            .get_mut(name)
            .and_then(|g| g.pointer_mut("/properties/variables/additionalProperties"))
            .and_then(Value::as_object_mut)
        {
            v.insert(
                "additionalProperties".into(),
                json!({"type": ["number", "string"]}),
            );
        }
    }
    if let Some(g) = s
        .get_mut("AssignmentGradeRequest")
        .and_then(|g| g.pointer_mut("/properties/submissions"))
        .and_then(Value::as_object_mut)
    {
        g.insert("maxItems".into(), json!(limits.max_students));
    }
}

/// Adds to the derived document what makes it exact (see the module doc).
pub fn refine(doc: &mut Value, limits: &Limits, max_job_items: usize) {
    if let Some(s) = schemas(doc) {
        s.insert("SystemSpec".into(), system_schema(limits));
        s.insert("BatchItem".into(), batch_item());
        // an output delay is a whole number of samples or seconds: one number >= 0 (a
        // oneOf of integer and number would match 0 twice)
        s.insert(
            "DelayOut".into(),
            json!({"type": "number", "minimum": 0, "description": "The delay: whole samples (discrete) or seconds (continuous)"}),
        );
        if let Some(r) = s
            .get_mut("BatchRequest")
            .and_then(|b| b.pointer_mut("/properties/requests"))
            .and_then(Value::as_object_mut)
        {
            r.insert(
                "items".into(),
                json!({"$ref": "#/components/schemas/BatchItem"}),
            );
            r.insert("maxItems".into(), json!(limits.max_batch));
        }
        let job = s
            .get("BatchRequest")
            .map(|b| job_submission(b, max_job_items));
        if let Some(job) = job {
            s.insert("JobSubmission".into(), job);
        }
        // an output's complex numbers may be null too: its own component
        if let Some(c) = s.get("Complex").cloned() {
            let mut out = c;
            nullable_numbers(&mut out);
            s.insert("ComplexOut".into(), out);
        }
        for (name, schema) in s.iter_mut() {
            let input = name.ends_with("Request")
                || matches!(
                    name.as_str(),
                    "SystemSpec"
                        | "C2dOverlay"
                        | "PlotOptions"
                        | "PlotBody"
                        | "Complex"
                        | "VecOrRows"
                        | "ScalarOrRows"
                        | "BatchItem"
                        | "JobSubmission"
                        | "Tolerance"
                        | "GradeTolerance"
                        | "AssignmentFile"
                        | "ProblemFile"
                        | "DefaultsFile"
                        | "GridFile"
                        | "VariableFile"
                        | "SubmissionFile"
                );
            if !input {
                nullable_numbers(schema);
                retarget(
                    schema,
                    "#/components/schemas/Complex",
                    "#/components/schemas/ComplexOut",
                );
            }
        }
        assignment_schemas(s, limits);
        let rules = member_rules(limits);
        for (name, schema) in s.iter_mut() {
            let request = name.ends_with("Request")
                || matches!(name.as_str(), "C2dOverlay" | "PlotOptions" | "PlotBody");
            if !request {
                continue;
            }
            for (component, prop, patch) in &rules {
                if *component == name || (*component == "*" && request) {
                    patch_property(schema, prop, patch);
                }
            }
        }
    }
    if let Some(s) = schemas(doc) {
        // the response plot's body: the simulate request's schema (refined above) with `plot`
        let plot = s
            .get("PlotBody")
            .and_then(|b| b.pointer("/properties/plot"))
            .cloned();
        if let (Some(mut body), Some(plot)) = (s.get("SimulateRequest").cloned(), plot) {
            if let Some(p) = body.get_mut("properties").and_then(Value::as_object_mut) {
                p.insert("plot".into(), plot);
            }
            body["description"] = json!(
                "The body of `POST /v1/plot/response`: a simulate request (every member validated as by /v1/simulate) plus `plot`."
            );
            s.insert("ResponsePlotBody".into(), body);
        }
    }
    security(doc);
    let Some(paths) = doc.get_mut("paths").and_then(Value::as_object_mut) else {
        return;
    };
    for (path, item) in paths.iter_mut() {
        let Some(item) = item.as_object_mut() else {
            continue;
        };
        for (method, op) in item.iter_mut() {
            common_statuses(path, method, op);
            if path.starts_with("/v1/") {
                op["security"] = json!([{}, {"bearer": []}]);
            }
            let name = path.strip_prefix("/v1/").unwrap_or("");
            if let Some((_, example)) = EXAMPLES.iter().find(|(n, _)| *n == name)
                && let Ok(v) = serde_json::from_str::<Value>(example)
                && let Some(c) = op.pointer_mut("/requestBody/content/application~1json")
            {
                c["example"] = v;
            }
            match (path.as_str(), method.as_str()) {
                ("/static/{file}", _) => {
                    let files: Vec<&str> = crate::http::playground::STATIC_FILES
                        .iter()
                        .map(|(name, _, _)| *name)
                        .collect();
                    parameter_schema(op, "file", json!({"type": "string", "enum": files}));
                }
                ("/v1/plot/{kind}", _) => {
                    // the response plot has its own path (its body is a simulate request)
                    let kinds: Vec<&str> = PlotKind::ALL
                        .iter()
                        .filter(|k| **k != PlotKind::Response)
                        .map(|k| k.name())
                        .collect();
                    parameter_schema(op, "kind", json!({"type": "string", "enum": kinds}));
                }
                ("/v1/jobs", "post") => {
                    parameter_schema(
                        op,
                        "Idempotency-Key",
                        json!({"type": "string", "pattern": IDEMPOTENCY_KEY_PATTERN, "minLength": 1, "maxLength": 255}),
                    );
                    if let Some(c) = op.pointer_mut("/requestBody/content/application~1json/schema")
                    {
                        *c = json!({"$ref": "#/components/schemas/JobSubmission"});
                    }
                }
                ("/v1/jobs/{id}/results", "get") => {
                    parameter_schema(
                        op,
                        "offset",
                        json!({"type": "integer", "minimum": 0, "maximum": u64::MAX >> 1}),
                    );
                    parameter_schema(
                        op,
                        "limit",
                        json!({"type": "integer", "minimum": 0, "maximum": crate::http::jobs::MAX_PAGE}),
                    );
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::{Op, Request, execute};

    #[test]
    fn the_assignment_examples_are_answered() {
        use crate::api::assignments::{self, AssignmentGradeRequest, AssignmentStudentRequest};
        use crate::api::decode_slice;
        let body = |n: &str| {
            EXAMPLES
                .iter()
                .find(|(k, _)| *k == n)
                .map(|(_, b)| *b)
                .unwrap()
        };
        let g: AssignmentGradeRequest = decode_slice(body("assignments/grade").as_bytes()).unwrap();
        let r = assignments::grade(&g, &Limits::default()).unwrap();
        assert_eq!(r.results.len(), 2);
        assert!(!r.results[1].submitted);
        let s: AssignmentStudentRequest =
            decode_slice(body("assignments/sheet").as_bytes()).unwrap();
        assert_eq!(
            assignments::sheet(&s, &Limits::default())
                .unwrap()
                .problems
                .len(),
            1
        );
        let k: AssignmentStudentRequest = decode_slice(body("assignments/key").as_bytes()).unwrap();
        let key = assignments::key(&k, &Limits::default()).unwrap();
        // K = 2, T = 0.1: 2 (1 - e^-0.1) / (z - e^-0.1)
        let den = key.answers["q1"]["system"]["den"]
            .as_array()
            .unwrap()
            .clone();
        assert!(
            (den[1].as_f64().unwrap() + (-0.1f64).exp()).abs() < 1e-12,
            "{den:?}"
        );
    }

    #[test]
    fn every_operation_has_an_example_that_the_service_answers() {
        for op in Op::ALL {
            let (_, body) = EXAMPLES
                .iter()
                .find(|(n, _)| *n == op.name())
                .unwrap_or_else(|| panic!("no example for {}", op.name()));
            let req = Request::from_slice(*op, body.as_bytes())
                .unwrap_or_else(|e| panic!("{}: {}", op.name(), e.message));
            execute(&req, &Limits::default())
                .unwrap_or_else(|e| panic!("{}: {}", op.name(), e.message));
        }
    }

    #[test]
    fn the_document_states_the_bounds_the_issue_names() {
        let doc: Value = serde_json::from_str(&crate::http::openapi::document_json()).unwrap();
        let at = |p: &str| doc.pointer(p).cloned().unwrap_or(Value::Null);
        let schemas = "/components/schemas";
        // the system: a string or exactly one of five object forms, each closed
        let forms = at(&format!("{schemas}/SystemSpec/oneOf"));
        assert_eq!(forms.as_array().unwrap().len(), 6);
        assert_eq!(forms[0]["type"], "string");
        for f in &forms.as_array().unwrap()[1..] {
            assert_eq!(f["additionalProperties"], false, "{f}");
            assert_eq!(f["properties"]["ts"]["exclusiveMinimum"], 0);
            assert_eq!(f["properties"]["delay"]["minimum"], 0);
        }
        assert_eq!(forms[1]["required"], json!(["num", "den"]));
        assert_eq!(forms[1]["properties"]["den"]["maxItems"], 65);
        assert_eq!(
            at(&format!(
                "{schemas}/C2dRequest/properties/ts/exclusiveMinimum"
            )),
            0
        );
        let methods = at(&format!("{schemas}/C2dRequest/properties/method/enum"));
        assert!(methods.as_array().unwrap().contains(&json!("bilinear")));
        assert_eq!(
            at(&format!("{schemas}/GradeRequest/properties/op/enum")),
            json!([
                "c2d",
                "feedback",
                "margins",
                "step",
                "simulate",
                "analyze",
                "frequency",
                "steady_state"
            ])
        );
        assert_eq!(
            at(&format!(
                "{schemas}/StepRequest/properties/n_points/maximum"
            )),
            100_000
        );
        assert_eq!(
            at(&format!(
                "{schemas}/JobSubmission/properties/requests/minItems"
            )),
            1
        );
        // paths: plot kinds, paging, the key, the statuses
        let paths = "/paths";
        let kind = at(&format!(
            "{paths}/~1v1~1plot~1{{kind}}/post/parameters/0/schema/enum"
        ));
        assert_eq!(kind, json!(["step", "bode", "nyquist", "pzmap"]));
        // the response plot: its own path, the simulate request with `plot`
        let body = at(&format!("{schemas}/ResponsePlotBody"));
        let simulate = at(&format!("{schemas}/SimulateRequest"));
        assert_eq!(
            body["additionalProperties"],
            simulate["additionalProperties"]
        );
        assert_eq!(body["required"], simulate["required"]);
        for (k, p) in simulate["properties"].as_object().unwrap() {
            assert_eq!(&body["properties"][k], p, "{k}");
        }
        assert!(body["properties"]["plot"].is_object(), "{body}");
        assert_eq!(
            at(&format!(
                "{paths}/~1v1~1plot~1response/post/requestBody/content/application~1json/schema/$ref"
            )),
            "#/components/schemas/ResponsePlotBody"
        );
        let results = at(&format!("{paths}/~1v1~1jobs~1{{id}}~1results/get"));
        let limit = results["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == "limit")
            .unwrap();
        assert_eq!(limit["schema"]["maximum"], 10_000);
        for status in ["400", "401", "404", "429", "503"] {
            assert!(results["responses"][status].is_object(), "results {status}");
        }
        let submit = at(&format!("{paths}/~1v1~1jobs/post"));
        for status in ["400", "401", "409", "413", "415", "429", "503"] {
            assert!(submit["responses"][status].is_object(), "submit {status}");
        }
        assert_eq!(
            submit["parameters"][0]["schema"]["pattern"],
            IDEMPOTENCY_KEY_PATTERN
        );
        assert!(at(&format!("{paths}/~1v1~1jobs~1{{id}}/delete/responses/204")).is_object());
        assert!(
            at(&format!(
                "{paths}/~1v1~1jobs~1{{id}}~1cancel/post/responses/200"
            ))
            .is_object()
        );
        assert!(
            at(&format!(
                "{paths}/~1v1~1c2d/post/requestBody/content/application~1json/example"
            ))
            .is_object()
        );
    }

    /// The bounds stated for members are the validation's: the edge is accepted, one step
    /// beyond it rejected (a rule changed in an operation without its bound fails here).
    #[test]
    fn the_stated_member_bounds_are_the_validations() {
        let limits = Limits::default();
        let run = |op: Op, body: Value| {
            Request::from_value(op, body).and_then(|r| execute(&r, &limits).map(|_| ()))
        };
        let g = json!({"num": [1], "den": [1, 1]});
        let cases = [
            (
                Op::Frequency,
                json!({"system": g, "frequencies": [0.0]}),
                true,
            ),
            (
                Op::Frequency,
                json!({"system": g, "frequencies": [-1e-300]}),
                false,
            ),
            (Op::Frequency, json!({"system": g, "n_points": 1}), true),
            (Op::Frequency, json!({"system": g, "n_points": 0}), false),
            (
                Op::Frequency,
                json!({"system": g, "w_min": 1e-300, "w_max": 1}),
                true,
            ),
            (
                Op::Frequency,
                json!({"system": g, "w_min": 0, "w_max": 1}),
                false,
            ),
            (Op::Step, json!({"system": g, "n_points": 2}), true),
            (Op::Step, json!({"system": g, "n_points": 1}), false),
            (
                Op::Step,
                json!({"system": g, "n_points": limits.max_points + 1}),
                false,
            ),
            (
                Op::Analyze,
                json!({"system": g, "n_samples": limits.max_impulse_samples + 1}),
                false,
            ),
            (Op::C2d, json!({"system": g, "ts": 1e-300}), true),
            (Op::C2d, json!({"system": g, "ts": 0}), false),
            (Op::Feedback, json!({"plant": g, "hold": "foh"}), true),
            (Op::Feedback, json!({"plant": g, "sign": 1}), true),
            (Op::Feedback, json!({"plant": g, "sign": 0.5}), false),
        ];
        for (op, body, accepted) in cases {
            let r = run(op, body.clone());
            assert_eq!(
                r.is_ok(),
                accepted,
                "{} {body}: {:?}",
                op.name(),
                r.err().map(|e| e.message)
            );
        }
    }

    #[test]
    fn the_method_enum_is_what_parse_method_accepts() {
        for (name, _) in METHOD_ALIASES {
            assert!(crate::api::c2d::parse_method(name, None, "/method").is_ok());
        }
        assert!(crate::api::c2d::parse_method("nope", None, "/method").is_err());
    }

    #[test]
    fn the_idempotency_pattern_is_the_check() {
        // the pattern's class [!-~] is the visible ASCII of check_idempotency_key
        for key in ["a", "course-7-hw-3", &"k".repeat(255), "!~"] {
            assert!(
                crate::api::jobs::check_idempotency_key(key).is_ok(),
                "{key}"
            );
        }
        for key in ["", " a", "caf\u{e9}", &"k".repeat(256)] {
            assert!(
                crate::api::jobs::check_idempotency_key(key).is_err(),
                "{key}"
            );
        }
        assert_eq!(IDEMPOTENCY_KEY_PATTERN, "^[!-~]{1,255}$");
    }
}
