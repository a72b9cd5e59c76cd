//! Everything checked before anything is graded. Errors carry the JSON pointer of the
//! offending member in the assignment's JSON form (the TOML reader maps it to a line):
//!
//! * the schema: unknown members, wrong types, a missing `id`/`op`/`params`/`ask`;
//! * ids: unique problem ids without `.` (CSV columns are `problem.field`);
//! * variables: identifiers; a list of numbers or strings, or a grid; at most
//!   `max_variables` per problem and `max_variable_values` values each;
//! * `op`: an operation `grade` takes;
//! * `{name}` used but not defined (params, statement, title);
//! * `params`: decoded with the op's own request decoding (an unknown member, a wrong
//!   type, with its pointer);
//! * variants that do not compute (e.g. a zero sample time): every variant when a problem
//!   has at most [`CHECK_ALL`]; otherwise `max n_i` variants in which every value of every
//!   variable occurs at least once (variant `j` gives variable `i` its value `j mod n_i`),
//!   so the cost stays linear in the values, not their product;
//! * `ask`: each key a field of the op's response (on the first variant's answer) that
//!   grade gives one verdict (not an object it grades member by member); points finite
//!   and >= 0; the key of the first variant grades as correct (this runs grade's own
//!   checks of the tolerances).

use std::collections::{BTreeMap, BTreeSet};

use rayon::prelude::*;
use serde_json::{Map, Value};

use super::file::{AssignmentFile, DefaultsFile, ProblemFile, VariableFile};
use super::variant::{self, Variable};
use super::{Ask, Assignment, Problem, substitute};
use crate::api::compare::{Tolerance, ToleranceOut, tolerance_of};
use crate::api::grade::{GradeTolerance, problem_op};
use crate::api::{Limits, Op, Request, decode_value, execute};
use crate::error::{ApiError, ErrorKind, pointer_token};

/// The largest seed (a signed 64-bit integer's range, what JSON tools read exactly).
pub const MAX_SEED: u64 = i64::MAX as u64;

/// Problems with at most this many variants have every one of them computed by the check.
pub const CHECK_ALL: u64 = 64;

fn is_ident(s: &str) -> bool {
    let mut c = s.chars();
    c.next()
        .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
}

/// A system object as the service returns it (grade compares it as one field).
fn is_system(v: &Value) -> bool {
    v.get("num").is_some() && v.get("den").is_some() && v.get("display").is_some()
}

fn is_complex(v: &Value) -> bool {
    v.as_object()
        .is_some_and(|o| o.contains_key("re") && o.keys().all(|k| k == "re" || k == "im"))
}

/// True for a value grade descends into member by member.
pub fn is_graded_by_member(v: &Value) -> bool {
    v.is_object() && !is_system(v) && !is_complex(v)
}

/// The reference answer of a problem's variant: its params through the op's decoding and
/// [`execute`], as JSON. Errors carry pointers under `/params`.
pub fn reference(
    p: &Problem,
    vars: &Map<String, Value>,
    limits: &Limits,
) -> Result<Value, ApiError> {
    compute(&request(p, vars)?, limits)
}

/// The op's request of a variant (its decoding errors, under `/params`).
pub fn request(p: &Problem, vars: &Map<String, Value>) -> Result<Request, ApiError> {
    let params = p.params_for(vars)?;
    Request::from_value(p.op, params).map_err(|e| at_unknown_member(e).under("/params"))
}

/// The answer of a request as JSON (errors under `/params`).
fn compute(req: &Request, limits: &Limits) -> Result<Value, ApiError> {
    let resp = execute(req, limits).map_err(|e| e.under("/params"))?;
    serde_json::to_value(&resp).map_err(|e| {
        ApiError::new(
            ErrorKind::Internal,
            format!("the reference answer could not be serialised: {e}"),
        )
    })
}

fn describe(vars: &Map<String, Value>) -> String {
    if vars.is_empty() {
        return "the problem".into();
    }
    let parts: Vec<String> = vars
        .iter()
        .map(|(k, v)| format!("{k} = {}", substitute::text_of(v)))
        .collect();
    format!("the variant {}", parts.join(", "))
}

fn merge_tolerance(
    d: Option<&GradeTolerance>,
    p: Option<&GradeTolerance>,
) -> Option<GradeTolerance> {
    match (d, p) {
        (None, None) => None,
        (Some(d), None) => Some(d.clone()),
        (None, Some(p)) => Some(p.clone()),
        (Some(d), Some(p)) => {
            let fields = match (&d.fields, &p.fields) {
                (None, None) => None,
                (a, b) => {
                    let mut m = a.clone().unwrap_or_default();
                    m.extend(b.clone().unwrap_or_default());
                    Some(m)
                }
            };
            Some(GradeTolerance {
                rel: p.rel.or(d.rel),
                abs: p.abs.or(d.abs),
                fields,
            })
        }
    }
}

/// grade's own check of a tolerance (`rel`, `abs` and every `fields` entry >= 0), at the
/// pointer where it is written (defaults or problem).
fn check_tolerance(t: Option<&GradeTolerance>, ptr: &str) -> Result<(), ApiError> {
    let Some(t) = t else { return Ok(()) };
    let base = tolerance_of(
        Some(&Tolerance {
            rel: t.rel,
            abs: t.abs,
        }),
        ToleranceOut::default(),
        ptr,
    )?;
    for (k, v) in t.fields.iter().flatten() {
        tolerance_of(Some(v), base, &format!("{ptr}/fields/{}", pointer_token(k)))?;
    }
    Ok(())
}

fn variables(
    vars: &BTreeMap<String, VariableFile>,
    ptr: &str,
    limits: &Limits,
) -> Result<Vec<Variable>, ApiError> {
    if vars.len() > limits.max_variables {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "{} variables; at most {} per problem are accepted (max_variables)",
                vars.len(),
                limits.max_variables
            ),
        ));
    }
    let mut out = Vec::with_capacity(vars.len());
    for (name, spec) in vars {
        let at = format!("{ptr}/{}", pointer_token(name));
        if !is_ident(name) {
            return Err(ApiError::invalid(
                at,
                format!(
                    "'{name}' is not a variable name; a name is a letter or _ followed by letters, digits or _"
                ),
            ));
        }
        let values = match spec {
            VariableFile::List(v) => {
                if v.is_empty() {
                    return Err(ApiError::invalid(
                        at,
                        "a variable's list has at least one value",
                    ));
                }
                if v.len() > limits.max_variable_values {
                    return Err(ApiError::invalid(
                        at,
                        format!(
                            "{} values; at most {} are accepted (max_variable_values)",
                            v.len(),
                            limits.max_variable_values
                        ),
                    ));
                }
                for (i, x) in v.iter().enumerate() {
                    if !(x.is_number() || x.is_string()) {
                        return Err(ApiError::invalid(
                            format!("{at}/{i}"),
                            "a variable's values are numbers or strings",
                        ));
                    }
                }
                v.clone()
            }
            VariableFile::Grid(g) => {
                variant::grid(g.min, g.max, g.step, limits.max_variable_values, &at)?
            }
        };
        out.push(Variable {
            name: name.clone(),
            values,
        });
    }
    Ok(out)
}

fn ask_pointer(key: &str) -> String {
    if key.starts_with('/') {
        key.to_string()
    } else {
        format!("/{}", pointer_token(key))
    }
}

/// Checks that `pointer` names one graded field of `reference` (the op's response).
fn check_ask(pointer: &str, reference: &Value, op: Op, at: &str) -> Result<(), ApiError> {
    let mut cur = reference;
    let mut walked = String::new();
    for raw in pointer.split('/').skip(1) {
        let tok = raw.replace("~1", "/").replace("~0", "~");
        if !is_graded_by_member(cur) {
            return Err(ApiError::invalid(
                at,
                format!(
                    "'{pointer}' goes inside {}, which grade compares as one field; ask for {} itself",
                    if walked.is_empty() {
                        "the response".to_string()
                    } else {
                        walked.clone()
                    },
                    if walked.is_empty() {
                        "a member".to_string()
                    } else {
                        walked.clone()
                    }
                ),
            ));
        }
        let Some(next) = cur.get(&tok) else {
            let known: Vec<&str> = cur
                .as_object()
                .map(|o| o.keys().map(String::as_str).collect())
                .unwrap_or_default();
            return Err(ApiError::invalid(
                at,
                format!(
                    "'{tok}' is not a field of the {} response{}; its fields: {}",
                    op.name(),
                    if walked.is_empty() {
                        String::new()
                    } else {
                        format!(" at {walked}")
                    },
                    known.join(", ")
                ),
            ));
        };
        walked.push('/');
        walked.push_str(raw);
        cur = next;
    }
    if walked.is_empty() {
        return Err(ApiError::invalid(
            at,
            "an asked field names a member of the response",
        ));
    }
    if is_graded_by_member(cur) {
        let members: Vec<String> = cur
            .as_object()
            .map(|o| {
                o.keys()
                    .map(|k| format!("{walked}/{}", pointer_token(k)))
                    .collect()
            })
            .unwrap_or_default();
        return Err(ApiError::invalid(
            at,
            format!(
                "{walked} is an object that grade grades member by member; ask for its members (each with its points): {}",
                members.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The nested answer object holding `value` at every `(pointer, value)`.
pub fn nest(leaves: &[(String, Value)]) -> Value {
    let mut root = Map::new();
    for (ptr, v) in leaves {
        let toks: Vec<String> = ptr
            .split('/')
            .skip(1)
            .map(|t| t.replace("~1", "/").replace("~0", "~"))
            .collect();
        let mut cur = &mut root;
        for (i, t) in toks.iter().enumerate() {
            if i + 1 == toks.len() {
                cur.insert(t.clone(), v.clone());
            } else {
                let e = cur
                    .entry(t.clone())
                    .or_insert_with(|| Value::Object(Map::new()));
                if !e.is_object() {
                    *e = Value::Object(Map::new());
                }
                let Value::Object(m) = e else { break };
                cur = m;
            }
        }
    }
    Value::Object(root)
}

fn problem(
    i: usize,
    pf: &ProblemFile,
    defaults: Option<&DefaultsFile>,
    limits: &Limits,
) -> Result<Problem, ApiError> {
    let base = format!("/problem/{i}");
    if pf.id.is_empty() || pf.id.contains(['.', '/']) || pf.id.trim() != pf.id {
        return Err(ApiError::invalid(
            format!("{base}/id"),
            format!(
                "'{}' is not a problem id; an id is non-empty, without '.', '/' or surrounding spaces (CSV columns are problem.field)",
                pf.id
            ),
        ));
    }
    let op = problem_op(&pf.op).map_err(|e| e.under(&base))?;
    check_tolerance(pf.tolerance.as_ref(), &format!("{base}/tolerance"))?;
    let variables = variables(&pf.variables, &format!("{base}/variables"), limits)?;
    let names: BTreeSet<&str> = variables.iter().map(|v| v.name.as_str()).collect();
    let mut used = Vec::new();
    substitute::uses(&pf.params, &format!("{base}/params"), &mut used);
    if let Some(s) = &pf.statement {
        substitute::uses(
            &Value::String(s.clone()),
            &format!("{base}/statement"),
            &mut used,
        );
    }
    if let Some(s) = &pf.title {
        substitute::uses(
            &Value::String(s.clone()),
            &format!("{base}/title"),
            &mut used,
        );
    }
    for (name, at) in &used {
        if !names.contains(name.as_str()) {
            let known: Vec<&str> = names.iter().copied().collect();
            return Err(ApiError::invalid(
                at,
                format!(
                    "{{{name}}} is used but not defined; {} (write {{{{ and }}}} for literal braces)",
                    if known.is_empty() {
                        "the problem defines no variables".to_string()
                    } else {
                        format!("its variables: {}", known.join(", "))
                    }
                ),
            ));
        }
    }
    if pf.ask.is_empty() {
        return Err(ApiError::invalid(
            format!("{base}/ask"),
            "ask names at least one field of the response, with its points",
        ));
    }
    let mut ask: Vec<Ask> = Vec::with_capacity(pf.ask.len());
    for (key, &points) in &pf.ask {
        let at = format!("{base}/ask/{}", pointer_token(key));
        if !(points.is_finite() && points >= 0.0) {
            return Err(ApiError::invalid(
                at,
                format!("points are a number >= 0, got {points}"),
            ));
        }
        let pointer = ask_pointer(key);
        if let Some(other) = ask.iter().find(|a| a.pointer == pointer) {
            return Err(ApiError::invalid(
                at,
                format!("'{key}' and '{}' name the same field {pointer}", other.key),
            ));
        }
        ask.push(Ask {
            key: key.clone(),
            pointer,
            points,
        });
    }
    ask.sort_by(|a, b| a.pointer.cmp(&b.pointer));
    let d = defaults.cloned().unwrap_or_default();
    let p = Problem {
        id: pf.id.clone(),
        title: pf.title.clone(),
        statement: pf.statement.clone(),
        op,
        params: pf.params.clone(),
        ask,
        variables,
        tolerance: merge_tolerance(d.tolerance.as_ref(), pf.tolerance.as_ref()),
        cancel: pf.cancel.or(d.cancel),
        cancel_tolerance: pf.cancel_tolerance.or(d.cancel_tolerance),
        up_to_gain: pf.up_to_gain.or(d.up_to_gain),
    };
    // the first variant: decoding, the asked fields, the key grading as correct
    let first = variant::nth(&p.variables, 0);
    let at_variant = |e: ApiError, vars: &Map<String, Value>, what: &str| {
        let mut e = e.under(&base);
        e.message = format!("{} {what}: {}", describe(vars), e.message);
        e
    };
    let req = request(&p, &first).map_err(|e| e.under(&base))?;
    let reference = compute(&req, limits).map_err(|e| at_variant(e, &first, "does not compute"))?;
    for a in &p.ask {
        check_ask(
            &a.pointer,
            &reference,
            op,
            &format!("{base}/ask/{}", pointer_token(&a.key)),
        )?;
    }
    let key: Vec<(String, Value)> = p
        .ask
        .iter()
        .filter_map(|a| {
            reference
                .pointer(&a.pointer)
                .map(|v| (a.pointer.clone(), v.clone()))
        })
        .collect();
    let req = p
        .grade_request(&first, nest(&key))
        .map_err(|e| e.under(&base))?;
    let graded = crate::api::execute_op::<crate::api::grade::Grade>(&req, limits).map_err(|e| {
        // grade's pointers are within its body: /tolerance/..., /params/...
        let mut e = e.under(&base);
        e.message = format!("grading the key of {}: {}", describe(&first), e.message);
        e
    })?;
    if let Some(f) = graded.fields.iter().find(|f| !f.correct) {
        return Err(ApiError::invalid(
            format!("{base}/ask"),
            format!(
                "the key of {} does not grade as correct at {}: {} (check the tolerances)",
                describe(&first),
                f.field,
                f.message
            ),
        ));
    }
    // the other variants
    // the other variants, in parallel; the first failing one (in sweep order) is reported
    let rest: Vec<Map<String, Value>> = sweep(&p.variables).into_iter().skip(1).collect();
    let checked: Vec<Result<(), ApiError>> = rest
        .par_iter()
        .map(|vars| {
            let req =
                request(&p, vars).map_err(|e| at_variant(e, vars, "is not a valid request"))?;
            compute(&req, limits).map_err(|e| at_variant(e, vars, "does not compute"))?;
            Ok(())
        })
        .collect();
    checked.into_iter().collect::<Result<(), ApiError>>()?;
    Ok(p)
}

/// The variants the check computes (see the module documentation); the first is variant 0.
pub fn sweep(vars: &[Variable]) -> Vec<Map<String, Value>> {
    let total = variant::count(vars);
    if total <= CHECK_ALL {
        return (0..total).map(|k| variant::nth(vars, k)).collect();
    }
    let longest = vars.iter().map(|v| v.values.len()).max().unwrap_or(1);
    (0..longest)
        .map(|j| {
            vars.iter()
                .map(|v| (v.name.clone(), variant::pick(v, j % v.values.len().max(1))))
                .collect()
        })
        .collect()
}

/// serde names an unknown member in its message (`unknown field `x``) at the pointer of
/// the object; point at the member itself (so that a TOML file names its line).
pub fn at_unknown_member(mut e: ApiError) -> ApiError {
    if let Some(rest) = e.message.strip_prefix("unknown field `")
        && let Some(end) = rest.find('`')
    {
        let name = pointer_token(&rest[..end]);
        let base = e.field.take().unwrap_or_default();
        e.field = Some(if base.ends_with(&format!("/{name}")) {
            base
        } else {
            format!("{base}/{name}")
        });
    }
    e
}

/// Validates the JSON form of an assignment (see the module documentation).
pub fn assignment(v: &Value, limits: &Limits) -> Result<Assignment, ApiError> {
    if !v.is_object() {
        return Err(ApiError::invalid(
            "",
            "an assignment is an object {id, title, seed, defaults, problem: [...]}",
        ));
    }
    let f: AssignmentFile = decode_value(v.clone()).map_err(at_unknown_member)?;
    if f.seed > MAX_SEED {
        return Err(ApiError::invalid(
            "/seed",
            format!(
                "the seed is an integer from 0 to {MAX_SEED}, got {}",
                f.seed
            ),
        ));
    }
    if f.id.trim().is_empty() {
        return Err(ApiError::invalid("/id", "the assignment's id is non-empty"));
    }
    if f.problem.is_empty() {
        return Err(ApiError::invalid(
            "/problem",
            "an assignment has at least one problem",
        ));
    }
    if f.problem.len() > limits.max_problems {
        return Err(ApiError::invalid(
            "/problem",
            format!(
                "{} problems; at most {} are accepted (max_problems)",
                f.problem.len(),
                limits.max_problems
            ),
        ));
    }
    check_tolerance(
        f.defaults.as_ref().and_then(|d| d.tolerance.as_ref()),
        "/defaults/tolerance",
    )?;
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, p) in f.problem.iter().enumerate() {
        if let Some(j) = seen.insert(p.id.as_str(), i) {
            return Err(ApiError::invalid(
                format!("/problem/{i}/id"),
                format!(
                    "problem id '{}' is also the id of /problem/{j}; ids are unique",
                    p.id
                ),
            ));
        }
    }
    // problems in parallel; the first invalid one (in file order) is reported
    let checked: Vec<Result<Problem, ApiError>> = f
        .problem
        .par_iter()
        .enumerate()
        .map(|(i, p)| problem(i, p, f.defaults.as_ref(), limits))
        .collect();
    let problems = checked.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(Assignment {
        id: f.id,
        title: f.title,
        seed: f.seed,
        problems,
    })
}

/// What `pulso assignment check` reports of one problem.
#[derive(Clone, Debug, serde::Serialize, PartialEq)]
pub struct ProblemCheck {
    /// The problem's id.
    pub id: String,
    /// Its operation.
    pub op: String,
    /// Its number of variants.
    pub variants: u64,
    /// How many of them the check computed.
    pub checked: u64,
    /// The variables and their value counts.
    pub variables: BTreeMap<String, usize>,
    /// Its points.
    pub points: f64,
}

/// The summary of a valid assignment, per problem.
pub fn summary(a: &Assignment) -> Vec<ProblemCheck> {
    a.problems
        .iter()
        .map(|p| ProblemCheck {
            id: p.id.clone(),
            op: p.op.name().to_string(),
            variants: variant::count(&p.variables),
            checked: sweep(&p.variables).len() as u64,
            variables: p
                .variables
                .iter()
                .map(|v| (v.name.clone(), v.values.len()))
                .collect(),
            points: p.max_score(),
        })
        .collect()
}
