//! `grade`: a problem (`op` and `params` of an analysis operation) and a student's `answer`
//! in that operation's response shape (any subset of its fields). pulso computes the
//! reference answer and grades every answered field:
//!
//! * a system (`system`, `open_loop`) through `compare` (any input form; a bare string is
//!   read as an expression, and an expression in z without `ts` takes the reference's);
//! * a number: `|a - e| <= abs + rel |e|`; `null` (infinite or undefined) must be `null`;
//!   booleans and strings must be equal;
//! * a list: same length; lists of roots (`{re, im}`) and of per-pole objects (`modes`,
//!   partial-fraction `terms`, matched on pole and power) are matched by an optimal
//!   assignment, other lists element by element; the `real` and `imag` parts of a
//!   frequency response are compared relative to the magnitude at that frequency; the
//!   `direct` polynomial ignores leading zeros;
//! * an object (`info`, `all`, `partial_fractions`): each of its answered members is a
//!   field of its own (`/info/rise_time`);
//! * step `samples`: `[[t, y], ...]`, each `t` looked up on the reference's time grid
//!   (within `1e-9 max(1, t_final)`).
//!
//! Tolerances: `tolerance.rel` (default 1e-3) and `tolerance.abs` (default 0), overridden
//! per field by `tolerance.fields`, keyed by a field's JSON pointer (`/info/peak_time`) or
//! by a member name (`peak_time`, `samples`; the innermost name that has an entry wins,
//! and `poles`/`pole`, `zeros`/`zero` name each other). The score is the fraction of the
//! answered fields that are correct. A field whose answer cannot be read (an expression
//! that does not parse) is `invalid`, with the error and its pointer, and counts as wrong.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::compare::{
    CompareResponse, Tolerance, ToleranceOut, build_candidate, cancel_of, compare_systems,
    tolerance_of,
};
use super::conventions::{self, Conventions};
use super::operation::{Operation, order};
use super::system::{SystemSpec, build_system};
use super::{Limits, Op, Request, decode_value};
use crate::core::C64;
use crate::core::compare::{assignment, match_roots};
use crate::core::difference::parse_recursion;
use crate::core::system::display::format_sig;
use crate::error::{ApiError, ErrorBody, ErrorKind, pointer_token};

/// The operations `grade` can take as its problem.
pub const GRADABLE: [Op; 8] = [
    Op::C2d,
    Op::Feedback,
    Op::Margins,
    Op::Step,
    Op::Simulate,
    Op::Analyze,
    Op::Frequency,
    Op::SteadyState,
];

/// Integer fields, compared exactly whatever the tolerance (docs/CONVENTIONS.md §6).
const INTEGER_FIELDS: [&str; 4] = ["type", "order", "relative_order", "input_delay"];

/// What a `null` of the reference stands for at one field.
#[derive(Clone, Copy, Debug, PartialEq)]
enum NullMeans {
    /// An infinite value (an error constant, a margin without crossover): `"inf"` answers it.
    Infinite,
    /// A limit of an unstable closed loop, which does not exist.
    Unstable,
    /// `lim y(t)` of a simulated response, which does not exist.
    NoLimit,
    /// Anything else (an undefined rise time, ...).
    Undefined,
}

/// A string answer meaning infinity: `inf`, `infinity`, `∞` (any case, an optional sign).
fn is_infinite_text(v: &Value) -> bool {
    v.as_str().is_some_and(|s| {
        let s = s.trim().to_ascii_lowercase();
        let s = s.trim_start_matches(['+', '-']);
        matches!(s, "inf" | "infinity" | "∞" | "infinite")
    })
}

/// Grading tolerances: defaults and per-field overrides.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GradeTolerance {
    /// Relative tolerance (>= 0; default 1e-3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rel: Option<f64>,
    /// Absolute tolerance (>= 0; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abs: Option<f64>,
    /// Per-field tolerances keyed by JSON pointer (`/info/overshoot`) or member name
    /// (`overshoot`); absent members take `rel` / `abs` above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fields: Option<BTreeMap<String, Tolerance>>,
}

/// `POST /v1/grade` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GradeRequest {
    /// The problem's operation: c2d, feedback, margins, step, simulate, analyze, frequency or
    /// steady_state.
    pub op: String,
    /// The problem: that operation's request body.
    #[schema(value_type = Object)]
    pub params: Value,
    /// The student's answer: any subset of the fields of that operation's response (step and
    /// simulate answers may also give `samples: [[t, y], ...]`, simulate `u_samples: [[t, u],
    /// ...]`; a null reference meaning infinity also accepts `"inf"`).
    #[schema(value_type = Object)]
    pub answer: Value,
    /// Tolerances (default rel 1e-3, abs 0), with per-field overrides.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<GradeTolerance>,
    /// For system fields: cancel pole-zero pairs before comparing (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel: Option<bool>,
    /// For system fields: the cancellation tolerance (default 1e-6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel_tolerance: Option<f64>,
    /// For system fields: compare up to a constant gain (default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up_to_gain: Option<bool>,
}

/// The verdict on one answered field.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FieldGrade {
    /// The field's JSON pointer within the answer (`/system`, `/info/rise_time`).
    pub field: String,
    /// Whether the answer is right within the tolerance.
    pub correct: bool,
    /// `correct`, `incorrect`, or `invalid` (the answer could not be read; see `error`).
    pub verdict: String,
    /// A sentence: what is wrong, or how close it is.
    pub message: String,
    /// The reference value (for a system, the full system object).
    #[schema(value_type = Object)]
    pub reference: Value,
    /// The tolerance applied.
    pub tolerance: ToleranceOut,
    /// Numbers and lists: the largest |a - e|/|e| (over non-zero e); systems: the
    /// comparison's max_relative_difference; null when not defined.
    pub relative_error: Option<f64>,
    /// Systems: the full comparison (its `conventions` empty: the grade's own include them).
    pub comparison: Option<Box<CompareResponse>>,
    /// `invalid` fields: why the answer could not be read (pointer within the grade body,
    /// e.g. `/answer/system/expr`).
    pub error: Option<ErrorBody>,
}

/// `grade` response.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct GradeResponse {
    /// The problem's operation.
    pub op: String,
    /// correct / total (1.0 = every answered field right).
    pub score: f64,
    /// Fields right.
    pub correct: u32,
    /// Fields graded.
    pub total: u32,
    /// One verdict per answered field, in answer order (objects' members in name order).
    pub fields: Vec<FieldGrade>,
    /// The conventions applied.
    #[schema(value_type = std::collections::BTreeMap<String, String>)]
    pub conventions: Conventions,
}

/// A system object as the service returns it.
fn is_system(v: &Value) -> bool {
    v.get("num").is_some() && v.get("den").is_some() && v.get("display").is_some()
}

fn as_complex(v: &Value) -> Option<C64> {
    let o = v.as_object()?;
    if o.keys().any(|k| k != "re" && k != "im") {
        return None;
    }
    let num = |x: &Value| if x.is_boolean() { None } else { x.as_f64() };
    let re = num(o.get("re")?)?;
    let im = match o.get("im") {
        None => 0.0,
        Some(x) => num(x)?,
    };
    Some(C64::new(re, im))
}

fn is_complex(v: &Value) -> bool {
    v.is_object() && v.get("re").is_some() && as_complex(v).is_some()
}

fn num_of(v: &Value) -> Option<f64> {
    if v.is_boolean() { None } else { v.as_f64() }
}

fn sig(x: f64) -> String {
    format_sig(x, 6)
}

fn cz(z: C64) -> String {
    crate::core::compare::format_complex(z)
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!("{}...", &s[..s.floor_char_boundary(57)])
    } else {
        s
    }
}

/// The grader of one request.
struct Grader<'a> {
    op: Op,
    base: ToleranceOut,
    fields: BTreeMap<String, ToleranceOut>,
    cancel: Option<f64>,
    up_to_gain: bool,
    limits: &'a Limits,
    reference: &'a Value,
    /// The problem's `params` (alternative references for the diagnoses are run from them).
    params: &'a Value,
}

/// The tolerance checks of one leaf.
struct Check {
    worst: Option<f64>,
}

impl Check {
    fn number(&mut self, a: &Value, e: f64, scale: f64, t: ToleranceOut) -> Result<(), String> {
        let Some(x) = num_of(a) else {
            return Err(if a.is_null() {
                format!("null (infinite or undefined) instead of {}", sig(e))
            } else {
                format!("expected a number like {}, got {}", sig(e), short(a))
            });
        };
        let err = (x - e).abs();
        if scale != 0.0 {
            let r = err / scale;
            self.worst = Some(self.worst.map_or(r, |w: f64| w.max(r)));
        }
        let lim = t.abs + t.rel * scale;
        if err <= lim {
            Ok(())
        } else {
            Err(format!(
                "{} instead of {} (|difference| {} > tolerance {})",
                sig(x),
                sig(e),
                format_sig(err, 3),
                format_sig(lim, 3)
            ))
        }
    }

    fn root(&mut self, a: C64, e: C64, t: ToleranceOut) -> Result<(), String> {
        let d = (a - e).norm();
        let s = e.norm();
        if s != 0.0 {
            let r = d / s;
            self.worst = Some(self.worst.map_or(r, |w: f64| w.max(r)));
        }
        let lim = t.abs + t.rel * s;
        if d <= lim {
            Ok(())
        } else {
            Err(format!(
                "{} instead of {} (distance {} > tolerance {})",
                cz(a),
                cz(e),
                format_sig(d, 3),
                format_sig(lim, 3)
            ))
        }
    }
}

impl Grader<'_> {
    /// The tolerance of the value at `ptr` whose member names (outermost first) are `names`.
    fn tol(&self, ptr: &str, names: &[&str]) -> ToleranceOut {
        if names.last().is_some_and(|n| INTEGER_FIELDS.contains(n)) {
            return ToleranceOut { rel: 0.0, abs: 0.0 };
        }
        if let Some(t) = self.fields.get(ptr) {
            return *t;
        }
        for n in names.iter().rev() {
            if let Some(t) = self.fields.get(*n) {
                return *t;
            }
            let alias = match n.strip_suffix('s') {
                Some(s) => s.to_string(),
                None => format!("{n}s"),
            };
            if matches!(alias.as_str(), "pole" | "poles" | "zero" | "zeros")
                && let Some(t) = self.fields.get(&alias)
            {
                return *t;
            }
        }
        self.base
    }

    /// Grades every member of an answered object found at `ptr` (reference `reference`).
    fn members(
        &self,
        answer: &Map<String, Value>,
        reference: &Value,
        ptr: &str,
        names: &mut Vec<String>,
        out: &mut Vec<FieldGrade>,
    ) -> Result<(), ApiError> {
        for (k, a) in answer {
            let p = format!("{ptr}/{}", pointer_token(k));
            if ptr.is_empty()
                && matches!(
                    (self.op, k.as_str()),
                    (Op::Step | Op::Simulate, "samples") | (Op::Simulate, "u_samples")
                )
            {
                out.push(self.samples(k, a));
                continue;
            }
            if self.op == Op::Analyze
                && p == "/difference_equation/text"
                && let Some(Value::String(text)) = reference.get(k)
            {
                out.push(self.recursion_text(&p, a, text));
                continue;
            }
            let Some(e) = reference.get(k) else {
                let known: Vec<&str> = reference
                    .as_object()
                    .map(|o| o.keys().map(String::as_str).collect())
                    .unwrap_or_default();
                return Err(ApiError::invalid(
                    format!("/answer{p}"),
                    format!(
                        "'{k}' is not a field of the {} response{}; its fields: {}",
                        self.op.name(),
                        if ptr.is_empty() {
                            String::new()
                        } else {
                            format!(" at {ptr}")
                        },
                        known.join(", ")
                    ),
                ));
            };
            names.push(k.clone());
            if is_system(e) {
                out.push(self.system(&p, a, e, names)?);
            } else if let (Value::Object(ao), true) = (a, e.is_object() && !is_complex(e)) {
                self.members(ao, e, &p, names, out)?;
            } else {
                out.push(self.plain(&p, a, e, names));
            }
            names.pop();
        }
        Ok(())
    }

    fn plain(&self, ptr: &str, a: &Value, e: &Value, names: &[String]) -> FieldGrade {
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let tol = self.tol(ptr, &refs);
        let mut check = Check { worst: None };
        let r = self.value(a, e, ptr, &mut refs.clone(), &mut check);
        let (correct, message) = match r {
            Ok(()) => (
                true,
                match check.worst {
                    Some(w) if w > 0.0 => {
                        format!("correct (relative error {})", format_sig(w, 2))
                    }
                    _ => "correct".to_string(),
                },
            ),
            Err(m) => (
                false,
                self.diagnose(ptr, a, e, tol)
                    .map_or(m.clone(), |h| format!("{m}; {h}")),
            ),
        };
        FieldGrade {
            field: ptr.to_string(),
            correct,
            verdict: if correct { "correct" } else { "incorrect" }.into(),
            message,
            reference: e.clone(),
            tolerance: tol,
            relative_error: check.worst,
            comparison: None,
            error: None,
        }
    }

    /// Compares an answered value with the reference value (both found at `ptr`).
    fn value<'n>(
        &self,
        a: &Value,
        e: &'n Value,
        ptr: &str,
        names: &mut Vec<&'n str>,
        check: &mut Check,
    ) -> Result<(), String> {
        match e {
            Value::Null => {
                let means = self.null_means(ptr, names);
                if a.is_null() || (means == NullMeans::Infinite && is_infinite_text(a)) {
                    return Ok(());
                }
                Err(self.null_message(means, ptr, a))
            }
            Value::Bool(b) => match a.as_bool() {
                Some(x) if x == *b => Ok(()),
                _ => Err(format!("{} instead of {b}", short(a))),
            },
            Value::String(s) => match a.as_str() {
                Some(x) if x == s => Ok(()),
                _ => Err(format!("{} instead of \"{s}\"", short(a))),
            },
            Value::Number(n) => {
                let e = n.as_f64().unwrap_or(f64::NAN);
                if is_infinite_text(a) {
                    return Err(format!("infinite ({}) instead of {}", short(a), sig(e)));
                }
                check.number(a, e, e.abs(), self.tol(ptr, names))
            }
            Value::Array(ev) => self.list(a, ev, ptr, names, check),
            Value::Object(eo) => {
                if let Some(ez) = as_complex(e) {
                    let Some(az) = as_complex(a) else {
                        return Err(format!(
                            "expected a complex number {{\"re\", \"im\"}}, got {}",
                            short(a)
                        ));
                    };
                    return check.root(az, ez, self.tol(ptr, names));
                }
                let Some(ao) = a.as_object() else {
                    return Err(format!("expected an object, got {}", short(a)));
                };
                for (k, av) in ao {
                    let Some((ek, ev)) = eo.get_key_value(k) else {
                        return Err(format!("'{k}' is not a member here"));
                    };
                    names.push(ek.as_str());
                    let r =
                        self.value(av, ev, &format!("{ptr}/{}", pointer_token(k)), names, check);
                    names.pop();
                    r.map_err(|m| format!("{k}: {m}"))?;
                }
                Ok(())
            }
        }
    }

    fn list<'n>(
        &self,
        a: &Value,
        ev: &'n [Value],
        ptr: &str,
        names: &mut Vec<&'n str>,
        check: &mut Check,
    ) -> Result<(), String> {
        let Some(av) = a.as_array() else {
            return Err(format!(
                "expected a list of {} values, got {}",
                ev.len(),
                short(a)
            ));
        };
        let last = names.last().copied().unwrap_or("");
        let (av, ev): (&[Value], &[Value]) = if last == "direct" {
            let strip = |v: &'n [Value]| -> usize {
                v.iter()
                    .position(|x| num_of(x) != Some(0.0))
                    .unwrap_or(v.len())
            };
            let ia = av
                .iter()
                .position(|x| num_of(x) != Some(0.0))
                .unwrap_or(av.len());
            (&av[ia..], &ev[strip(ev)..])
        } else {
            (av, ev)
        };
        if av.len() != ev.len() {
            return Err(format!("{} values instead of {}", av.len(), ev.len()));
        }
        if ev.is_empty() {
            return Ok(());
        }
        if ev.iter().all(is_complex) {
            let mut az = Vec::with_capacity(av.len());
            for (i, x) in av.iter().enumerate() {
                az.push(as_complex(x).ok_or_else(|| {
                    format!(
                        "[{i}]: expected a complex number {{\"re\", \"im\"}}, got {}",
                        short(x)
                    )
                })?);
            }
            let ez: Vec<C64> = ev.iter().filter_map(as_complex).collect();
            let t = self.tol(ptr, names);
            for (i, j) in match_roots(&ez, &az).into_iter().enumerate() {
                let j = j.ok_or("a root has no partner")?;
                check.root(az[j], ez[i], t)?;
            }
            return Ok(());
        }
        let pole_of = |x: &Value| x.get("pole").and_then(as_complex);
        if ev.iter().all(|x| pole_of(x).is_some()) {
            return self.pole_objects(av, ev, ptr, names, check);
        }
        // the real and imaginary parts of a frequency response: relative to |G|
        let parts = if names.len() == 1 && (last == "real" || last == "imag") {
            match (self.reference.get("real"), self.reference.get("imag")) {
                (Some(Value::Array(re)), Some(Value::Array(im))) if re.len() == ev.len() => Some(
                    re.iter()
                        .zip(im)
                        .map(|(x, y)| {
                            num_of(x)
                                .unwrap_or(f64::NAN)
                                .hypot(num_of(y).unwrap_or(f64::NAN))
                        })
                        .collect::<Vec<f64>>(),
                ),
                _ => None,
            }
        } else {
            None
        };
        for (i, (x, y)) in av.iter().zip(ev).enumerate() {
            let p = format!("{ptr}/{i}");
            let r = match (&parts, num_of(y)) {
                (Some(mag), Some(e)) => check.number(x, e, mag[i], self.tol(&p, names)),
                _ => self.value(x, y, &p, names, check),
            };
            r.map_err(|m| format!("[{i}]: {m}"))?;
        }
        Ok(())
    }

    /// Lists of objects with a `pole` (modes, partial-fraction terms): matched by pole (and
    /// `power`, when present) before their members are compared.
    fn pole_objects<'n>(
        &self,
        av: &[Value],
        ev: &'n [Value],
        ptr: &str,
        names: &mut Vec<&'n str>,
        check: &mut Check,
    ) -> Result<(), String> {
        let mut ap = Vec::with_capacity(av.len());
        for (i, x) in av.iter().enumerate() {
            let p = x.get("pole").and_then(as_complex).ok_or_else(|| {
                format!(
                    "[{i}]: expected an object with a pole {{\"re\", \"im\"}}, got {}",
                    short(x)
                )
            })?;
            ap.push((p, x.get("power").and_then(num_of)));
        }
        let ep: Vec<(C64, Option<f64>)> = ev
            .iter()
            .map(|x| {
                (
                    x.get("pole").and_then(as_complex).unwrap_or_default(),
                    x.get("power").and_then(num_of),
                )
            })
            .collect();
        let far = ep
            .iter()
            .chain(&ap)
            .map(|(z, _)| z.norm())
            .fold(1.0, f64::max)
            * 1e6;
        let cost: Vec<Vec<f64>> = ep
            .iter()
            .map(|(e, ek)| {
                ap.iter()
                    .map(|(a, ak)| {
                        let d = (a - e).norm();
                        if ek.is_some() && ak.is_some() && ek != ak {
                            d + far
                        } else {
                            d
                        }
                    })
                    .collect()
            })
            .collect();
        for (i, j) in assignment(&cost).into_iter().enumerate() {
            let j = j.ok_or("an entry has no partner")?;
            let p = format!("{ptr}/{i}");
            self.value(&av[j], &ev[i], &p, names, check)
                .map_err(|m| format!("the entry for pole {}: {m}", cz(ep[i].0)))?;
        }
        Ok(())
    }

    /// A system field: through `compare`.
    fn system(
        &self,
        ptr: &str,
        a: &Value,
        e: &Value,
        names: &[String],
    ) -> Result<FieldGrade, ApiError> {
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let tol = self.tol(ptr, &refs);
        let at = format!("/answer{ptr}");
        let invalid = |err: ApiError| FieldGrade {
            field: ptr.to_string(),
            correct: false,
            verdict: "invalid".into(),
            message: format!("the answer cannot be read: {}", err.message),
            reference: e.clone(),
            tolerance: tol,
            relative_error: None,
            comparison: None,
            error: Some(err.body()),
        };
        // a bare string is an expression, as wherever a system is taken
        let spec = decode_value::<SystemSpec>(a.clone()).map_err(|err| err.under(&at));
        let spec = match spec {
            Ok(s) => s,
            Err(err) => return Ok(invalid(err)),
        };
        let internal = |err: ApiError| {
            ApiError::new(
                ErrorKind::Internal,
                format!("the reference system at {ptr} could not be read back: {err}"),
            )
        };
        let rspec: SystemSpec = decode_value(e.clone()).map_err(internal)?;
        let reference = build_system(&rspec, ptr, self.limits).map_err(internal)?;
        let candidate = match build_candidate(&spec, &at, reference.timebase(), self.limits) {
            Ok(c) => c,
            Err(err) => return Ok(invalid(err)),
        };
        let mut cmp = match compare_systems(
            &reference,
            &candidate,
            tol,
            self.cancel,
            self.up_to_gain,
            &at,
        ) {
            Ok(c) => c,
            Err(err) => return Ok(invalid(err)),
        };
        // the grade's own conventions include the comparison's
        cmp.conventions.clear();
        let message = if cmp.equivalent {
            match cmp.max_relative_difference {
                Some(d) => format!(
                    "equivalent (largest relative difference of the frequency responses {})",
                    format_sig(d, 2)
                ),
                None => "equivalent".into(),
            }
        } else {
            let findings = cmp
                .findings
                .iter()
                .map(|f| f.message.as_str())
                .collect::<Vec<_>>()
                .join("; ");
            match self.other_loop_transfer(ptr, &candidate, tol, &at) {
                Some(h) => format!("{h}; {findings}"),
                None => findings,
            }
        };
        Ok(FieldGrade {
            field: ptr.to_string(),
            correct: cmp.equivalent,
            verdict: if cmp.equivalent {
                "correct"
            } else {
                "incorrect"
            }
            .into(),
            message,
            reference: e.clone(),
            tolerance: tol,
            relative_error: cmp.max_relative_difference,
            comparison: Some(Box::new(cmp)),
            error: None,
        })
    }

    /// `samples` (`[[t, y], ...]`, step and simulate) or `u_samples` (`[[t, u], ...]`,
    /// simulate): each `t` looked up on the reference's grid.
    fn samples(&self, key: &str, a: &Value) -> FieldGrade {
        let ptr = format!("/{key}");
        let (column, what) = if key == "u_samples" {
            ("u", "u")
        } else {
            ("y", "y")
        };
        let tol = self.tol(&ptr, &[key]);
        let floats = |k: &str| -> Vec<f64> {
            self.reference
                .get(k)
                .and_then(Value::as_array)
                .map(|v| v.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
                .unwrap_or_default()
        };
        let (t, y) = (floats("t"), floats(column));
        let span = t.last().copied().unwrap_or(1.0).max(1.0);
        let mut check = Check { worst: None };
        let mut reference = Vec::new();
        let mut problem: Option<String> = None;
        let mut off_grid = false;
        let mut invalid: Option<ApiError> = None;
        // (grid index, the answered number) of every sample on the grid
        let mut on_grid: Vec<(usize, Option<f64>)> = Vec::new();
        match a.as_array() {
            None => {
                invalid = Some(ApiError::invalid(
                    format!("/answer{ptr}"),
                    format!("{key} is a list of [t, {what}] pairs"),
                ))
            }
            Some(list) => {
                for (i, s) in list.iter().enumerate() {
                    let pair = s
                        .as_array()
                        .filter(|p| p.len() == 2)
                        .and_then(|p| Some((num_of(&p[0])?, &p[1])));
                    let Some((ts, ya)) = pair else {
                        invalid = Some(ApiError::invalid(
                            format!("/answer{ptr}/{i}"),
                            format!("each sample is a pair [t, {what}] of numbers"),
                        ));
                        break;
                    };
                    let k = t.partition_point(|&x| x < ts);
                    let near = [k.checked_sub(1), Some(k)]
                        .into_iter()
                        .flatten()
                        .filter(|&j| j < t.len())
                        .min_by(|&p, &q| (t[p] - ts).abs().total_cmp(&(t[q] - ts).abs()));
                    match near {
                        Some(j) if (t[j] - ts).abs() <= 1e-9 * span => {
                            reference.push(Value::from(vec![t[j], y[j]]));
                            on_grid.push((j, num_of(ya)));
                            if problem.is_none()
                                && let Err(m) = check.number(ya, y[j], y[j].abs(), tol)
                            {
                                problem = Some(format!("{what}(t = {}): {m}", sig(ts)));
                            }
                        }
                        other => {
                            reference.push(Value::Null);
                            off_grid = true;
                            if problem.is_none() {
                                problem = Some(format!(
                                    "t = {} is not on the reference's time grid{}; give t_final and dt (or n_points) in params so that it is",
                                    sig(ts),
                                    other.map_or(String::new(), |j| format!(
                                        " (nearest {})",
                                        sig(t[j])
                                    ))
                                ));
                            }
                        }
                    }
                }
            }
        }
        if let Some(err) = invalid {
            return FieldGrade {
                field: ptr,
                correct: false,
                verdict: "invalid".into(),
                message: format!("the answer cannot be read: {}", err.message),
                reference: Value::Array(reference),
                tolerance: tol,
                relative_error: None,
                comparison: None,
                error: Some(err.body()),
            };
        }
        if let Some(m) = &mut problem
            && !off_grid
            && key == "samples"
            && let Some(answered) = on_grid
                .iter()
                .map(|&(j, x)| x.map(|x| (j, x)))
                .collect::<Option<Vec<_>>>()
            && let Some(h) = self.samples_diagnosis(&answered, &y, tol)
        {
            *m = format!("{m}; {h}");
        }
        let correct = problem.is_none();
        FieldGrade {
            field: ptr,
            correct,
            verdict: if correct { "correct" } else { "incorrect" }.into(),
            message: problem.unwrap_or_else(|| match check.worst {
                Some(w) if w > 0.0 => format!("correct (relative error {})", format_sig(w, 2)),
                _ => "correct".into(),
            }),
            reference: Value::Array(reference),
            tolerance: tol,
            relative_error: check.worst,
            comparison: None,
            error: None,
        }
    }

    /// The problem run again with `edit` applied to its params (for the diagnoses); `None`
    /// when that problem fails.
    fn rerun(&self, op: Op, edit: impl FnOnce(&mut Map<String, Value>)) -> Option<Value> {
        let mut params = self.params.as_object()?.clone();
        edit(&mut params);
        let req = Request::from_value(op, Value::Object(params)).ok()?;
        serde_json::to_value(req.dispatch(self.limits).ok()?).ok()
    }

    /// The problem's `system` (step, simulate).
    fn problem_system(&self) -> Option<crate::core::system::Tf> {
        let spec: SystemSpec = decode_value(self.params.get("system")?.clone()).ok()?;
        build_system(&spec, "/system", self.limits).ok()
    }

    /// Why wrong response samples are wrong, when one of the classic mistakes explains every
    /// answered sample: a discrete response one sample late or early, the other discrete
    /// impulse scaling (unit sample vs unit area, docs/CONVENTIONS.md §5b), the initial
    /// conditions left out, or the input's part left out.
    fn samples_diagnosis(
        &self,
        answered: &[(usize, f64)],
        y: &[f64],
        tol: ToleranceOut,
    ) -> Option<String> {
        let explains = |alt: &dyn Fn(usize) -> Option<f64>| {
            answered
                .iter()
                .all(|&(j, x)| alt(j).is_some_and(|e| (x - e).abs() <= tol.abs + tol.rel * e.abs()))
        };
        let g = self.problem_system()?;
        if let Some(ts) = g.ts() {
            let input = self.params.get("input");
            let kind = input.and_then(|i| i.get("kind")).and_then(Value::as_str);
            if kind == Some("impulse") {
                let unit_area = input
                    .and_then(|i| i.get("impulse_scaling"))
                    .and_then(Value::as_str)
                    == Some("unit_area");
                if !unit_area && explains(&|j| Some(y[j] / ts)) {
                    return Some(format!(
                        "every sample is the reference divided by T = {}: the response to the unit-area impulse delta[k]/T (MATLAB, python-control >= 0.9); this problem's impulse is the unit sample (Z{{delta}} = 1)",
                        sig(ts)
                    ));
                }
                if unit_area && explains(&|j| Some(y[j] * ts)) {
                    return Some(format!(
                        "every sample is the reference times T = {}: the response to the unit sample (Z{{delta}} = 1); this problem asks for the unit-area impulse delta[k]/T",
                        sig(ts)
                    ));
                }
            }
            if explains(&|j| Some(if j == 0 { 0.0 } else { y[j - 1] })) {
                return Some("every sample is the reference one sample late (y[k-1] in place of y[k]): check the delay and that the response starts at k = 0".into());
            }
            if explains(&|j| y.get(j + 1).copied()) {
                return Some("every sample is the reference one sample early (y[k+1] in place of y[k]): a z^-1 is missing, or the response should start at k = 0".into());
            }
        }
        if self.op == Op::Simulate && self.params.get("initial").is_some_and(|v| !v.is_null()) {
            let column = |v: &Value| -> Option<Vec<f64>> {
                v.get("y")?.as_array()?.iter().map(Value::as_f64).collect()
            };
            if let Some(rest) = self.rerun(Op::Simulate, |p| {
                p.remove("initial");
            }) && let Some(rest) = column(&rest)
                && explains(&|j| rest.get(j).copied())
            {
                return Some(
                    "the answer is the response from rest: the initial conditions are left out"
                        .into(),
                );
            }
            let analytic = self
                .params
                .get("input")
                .and_then(|i| i.get("kind"))
                .and_then(Value::as_str)
                .is_some_and(|k| k != "samples");
            if analytic
                && let Some(free) = self.rerun(Op::Simulate, |p| {
                    if let Some(Value::Object(i)) = p.get_mut("input") {
                        i.insert("amplitude".into(), Value::from(0.0));
                    }
                })
                && let Some(free) = column(&free)
                && explains(&|j| free.get(j).copied())
            {
                return Some("the answer is the free response to the initial conditions alone: the input's part is missing".into());
            }
        }
        None
    }

    /// What a null reference stands for at `ptr` (docs/CONVENTIONS.md §4, §4b, §5b, §5c).
    fn null_means(&self, ptr: &str, names: &[&str]) -> NullMeans {
        let last = names.last().copied().unwrap_or("");
        let stable = self.reference.get("stable").and_then(Value::as_bool);
        match self.op {
            Op::SteadyState if matches!(ptr, "/kp" | "/kv" | "/ka") => NullMeans::Infinite,
            Op::SteadyState if ptr.starts_with("/errors/") || ptr.starts_with("/disturbance/") => {
                if stable == Some(false) {
                    NullMeans::Unstable
                } else {
                    NullMeans::Infinite
                }
            }
            Op::Margins
                if matches!(
                    last,
                    "gain_margin"
                        | "gain_margin_db"
                        | "phase_margin"
                        | "delay_margin"
                        | "delay_margin_samples"
                ) =>
            {
                NullMeans::Infinite
            }
            Op::Analyze if ptr == "/dc_gain" => NullMeans::Infinite,
            Op::Frequency if matches!(last, "magnitude" | "magnitude_db") => NullMeans::Infinite,
            Op::Simulate if ptr == "/final_value" => NullMeans::NoLimit,
            _ => NullMeans::Undefined,
        }
    }

    /// The message for an answer `a` (not null) where the reference is null.
    fn null_message(&self, means: NullMeans, ptr: &str, a: &Value) -> String {
        let stable = self.reference.get("stable").and_then(Value::as_bool);
        match means {
            NullMeans::Infinite => {
                let why = if self.op == Op::SteadyState {
                    let q = self
                        .reference
                        .get("type")
                        .and_then(Value::as_u64)
                        .unwrap_or(0);
                    let s = if q == 1 { "" } else { "s" };
                    match ptr {
                        "/kp" | "/kv" | "/ka" => format!(
                            " (the open loop has {q} integrator{s} at the DC point: kp is infinite from type 1, kv from type 2, ka from type 3)"
                        ),
                        "/disturbance/step" => " (the loop cannot reject this disturbance: the output grows without bound)".into(),
                        _ => format!(
                            " (a loop of type {q} cannot follow this reference: the error grows without bound)"
                        ),
                    }
                } else {
                    String::new()
                };
                format!(
                    "the reference is infinite (null, or \"inf\"), the answer {}{why}",
                    short(a)
                )
            }
            NullMeans::Unstable => format!(
                "the closed loop is unstable, so this steady-state value does not exist (null; the final value theorem does not apply), the answer {}",
                short(a)
            ),
            NullMeans::NoLimit => {
                let why = if stable == Some(false) {
                    "the system is not stable"
                } else {
                    "the response keeps moving (the input does not settle, or a marginal pole is excited)"
                };
                format!("y(t) has no limit (null): {why}; the answer {}", short(a))
            }
            NullMeans::Undefined => format!(
                "the reference is null (infinite or undefined), the answer {}",
                short(a)
            ),
        }
    }

    /// A specific reason for a wrong number `a` where the reference is the number `e`: the
    /// wrong sign; for steady_state the classic slips (1/Kp for the step error, the unity
    /// loop formulas on a loop that is not one, a discrete kv or ka without its 1/T, an
    /// error constant inverted); for the difference equation's `a`, the signs of the
    /// recursion's right-hand side.
    fn diagnose(&self, ptr: &str, a: &Value, e: &Value, tol: ToleranceOut) -> Option<String> {
        let near = |x: f64, v: f64| v.is_finite() && (x - v).abs() <= tol.abs + tol.rel * v.abs();
        if self.op == Op::Analyze
            && ptr == "/difference_equation/a"
            && let (Some(av), Some(ev)) = (a.as_array(), e.as_array())
            && av.len() == ev.len()
            && ev.len() > 1
            && av
                .iter()
                .zip(ev)
                .skip(1)
                .all(|(x, y)| matches!((num_of(x), num_of(y)), (Some(x), Some(y)) if near(-x, y)))
        {
            return Some("a_1, a_2, ... have the signs of the recursion's right-hand side: a holds A(z)'s coefficients, y[k] + a_1 y[k-1] + ... = b_0 u[k-d] + ...".into());
        }
        let (x, e) = (num_of(a)?, num_of(e)?);
        if self.op == Op::SteadyState {
            let constant = |k: &str| self.reference.get(k).and_then(num_of);
            let unity = self.params.get("sensor").is_none_or(Value::is_null)
                && self
                    .params
                    .get("sign")
                    .and_then(num_of)
                    .is_none_or(|s| s == -1.0);
            let loop_note = "the unity-loop formulas (1/(1 + Kp), 1/Kv, 1/Ka) hold for a unity negative-feedback loop only; this loop's error is the final value of e = r - y with its own sensor and sign";
            match ptr {
                "/errors/step" => {
                    if let Some(kp) = constant("kp") {
                        if kp != 0.0 && near(x, 1.0 / kp) && !near(x, e) {
                            return Some("this is 1/Kp; the step error of a unity negative-feedback loop is 1/(1 + Kp)".into());
                        }
                        if !unity && near(x, 1.0 / (1.0 + kp)) {
                            return Some(loop_note.into());
                        }
                    }
                }
                "/errors/ramp" | "/errors/parabola" => {
                    let k = if ptr == "/errors/ramp" { "kv" } else { "ka" };
                    if !unity
                        && let Some(c) = constant(k)
                        && c != 0.0
                        && near(x, 1.0 / c)
                    {
                        return Some(loop_note.into());
                    }
                }
                "/kp" | "/kv" | "/ka" => {
                    let name = &ptr[1..];
                    let power = match name {
                        "kv" => 1,
                        "ka" => 2,
                        _ => 0,
                    };
                    let ts = self
                        .reference
                        .get("open_loop")
                        .and_then(|l| l.get("ts"))
                        .and_then(num_of);
                    if let Some(ts) = ts
                        && power > 0
                        && near(x, e * ts.powi(power))
                    {
                        let t = if power == 1 { "T" } else { "T^2" };
                        return Some(format!(
                            "this is {name} times T = {}: the discrete {name} is lim ((z - 1)/T)^{power} L(z), with the 1/{t}",
                            sig(ts)
                        ));
                    }
                    if e != 0.0 && near(x, 1.0 / e) {
                        return Some(format!(
                            "this is 1/{name} (a steady-state error of a unity loop), not the constant {name}"
                        ));
                    }
                }
                _ => {}
            }
        }
        if e != 0.0 && near(-x, e) {
            return Some("the sign is wrong".into());
        }
        None
    }

    /// A feedback `system` answer that is another transfer of the same loop (§3): which one.
    fn other_loop_transfer(
        &self,
        ptr: &str,
        candidate: &crate::core::system::Tf,
        tol: ToleranceOut,
        at: &str,
    ) -> Option<String> {
        if self.op != Op::Feedback || ptr != "/system" {
            return None;
        }
        let text = |k: &str| {
            self.params
                .get(k)
                .and_then(Value::as_str)
                .map(|s| s.trim().to_ascii_lowercase())
        };
        let asked = (
            text("input").unwrap_or_else(|| "r".into()),
            text("output").unwrap_or_else(|| "y".into()),
        );
        let same = |v: &Value| -> bool {
            let Ok(spec) = decode_value::<SystemSpec>(v.clone()) else {
                return false;
            };
            let Ok(sys) = build_system(&spec, ptr, self.limits) else {
                return false;
            };
            compare_systems(&sys, candidate, tol, self.cancel, self.up_to_gain, at)
                .is_ok_and(|c| c.equivalent)
        };
        let name = |i: &str, o: &str| match (i, o) {
            ("r", "y") => "Y/R = C P S (the closed loop T)",
            ("r", "e") => "E/R = S (the sensitivity)",
            ("r", "u") => "U/R = C S",
            ("w", "y") => "Y/W = P S",
            ("w", "e") => "E/W = sign H P S",
            ("w", "u") => "U/W = sign C H P S",
            _ => "another transfer",
        };
        let asked_name = name(&asked.0, &asked.1);
        if let Some(l) = self.reference.get("open_loop")
            && same(l)
        {
            return Some(format!(
                "the answer is the open loop L = C P H, not the loop transfer {asked_name}"
            ));
        }
        for i in ["r", "w"] {
            for o in ["y", "e", "u"] {
                if (i, o) == (asked.0.as_str(), asked.1.as_str()) {
                    continue;
                }
                let alt = self.rerun(Op::Feedback, |p| {
                    p.insert("input".into(), i.into());
                    p.insert("output".into(), o.into());
                });
                if let Some(alt) = alt
                    && let Some(sys) = alt.get("system")
                    && same(sys)
                {
                    return Some(format!(
                        "the answer is {} (input {i}, output {o}), not {asked_name}",
                        name(i, o)
                    ));
                }
            }
        }
        let sign = self.params.get("sign").and_then(num_of).unwrap_or(-1.0);
        let flipped = self.rerun(Op::Feedback, |p| {
            p.insert("sign".into(), Value::from(-sign));
        });
        if let Some(alt) = flipped
            && let Some(sys) = alt.get("system")
            && same(sys)
        {
            let (was, now) = if sign < 0.0 {
                ("negative", "positive")
            } else {
                ("positive", "negative")
            };
            return Some(format!(
                "the answer is the loop closed with {now} feedback; this loop's feedback is {was} (sign {})",
                sig(sign)
            ));
        }
        None
    }

    /// The difference equation's `text`: read back (`y[k] = ...`, either side) and its
    /// coefficients compared with the reference's `a`, `b`, `input_delay`.
    fn recursion_text(&self, ptr: &str, a: &Value, text: &str) -> FieldGrade {
        let tol = self.tol(ptr, &["difference_equation", "text"]);
        let de = self.reference.get("difference_equation");
        let floats = |k: &str| -> Vec<f64> {
            de.and_then(|d| d.get(k))
                .and_then(Value::as_array)
                .map(|v| v.iter().filter_map(num_of).collect())
                .unwrap_or_default()
        };
        let (ea, eb) = (floats("a"), floats("b"));
        let d = de
            .and_then(|d| d.get("input_delay"))
            .and_then(Value::as_u64)
            .unwrap_or(0) as usize;
        let grade = |correct: bool, verdict: &str, message: String, worst, error| FieldGrade {
            field: ptr.to_string(),
            correct,
            verdict: verdict.into(),
            message,
            reference: Value::from(text),
            tolerance: tol,
            relative_error: worst,
            comparison: None,
            error,
        };
        let Some(answer) = a.as_str() else {
            let err = ApiError::invalid(
                format!("/answer{ptr}"),
                "the difference equation is text such as \"y[k] = 0.5*y[k-1] + 2*u[k-1]\"",
            );
            return grade(
                false,
                "invalid",
                format!("the answer cannot be read: {}", err.message),
                None,
                Some(err.body()),
            );
        };
        let r = match parse_recursion(answer) {
            Ok(r) => r,
            Err(m) => {
                let err = ApiError::invalid(format!("/answer{ptr}"), m);
                return grade(
                    false,
                    "invalid",
                    format!("the answer cannot be read: {}", err.message),
                    None,
                    Some(err.body()),
                );
            }
        };
        // the reference's coefficient of y[k-i] (left side) and of u[k-l] (right side)
        let mut eu = vec![0.0; d + eb.len()];
        eu[d..].copy_from_slice(&eb);
        let mut check = Check { worst: None };
        let mut problem = None;
        let terms = |i: usize, var: &str| {
            if i == 0 {
                format!("{var}[k]")
            } else {
                format!("{var}[k-{i}]")
            }
        };
        for i in 1..ea.len().max(r.a.len()) {
            let (x, e) = (
                r.a.get(i).copied().unwrap_or(0.0),
                ea.get(i).copied().unwrap_or(0.0),
            );
            // the recursion's coefficient -a_i, as written on the right-hand side
            if let Err(m) = check.number(&Value::from(-x), -e, e.abs(), tol) {
                problem = Some(format!(
                    "the coefficient of {} (solved for y[k]): {m}",
                    terms(i, "y")
                ));
                break;
            }
        }
        if problem.is_none() {
            for l in 0..eu.len().max(r.u_lags.len()) {
                let (x, e) = (
                    r.u_lags.get(l).copied().unwrap_or(0.0),
                    eu.get(l).copied().unwrap_or(0.0),
                );
                if let Err(m) = check.number(&Value::from(x), e, e.abs(), tol) {
                    let first = r.u_lags.iter().position(|&c| c != 0.0);
                    let hint = match first {
                        Some(f) if f != d => format!(
                            " (the input enters {f} samples late in the answer, {d} in the reference)"
                        ),
                        _ => String::new(),
                    };
                    problem = Some(format!("the coefficient of {}: {m}{hint}", terms(l, "u")));
                    break;
                }
            }
        }
        match problem {
            None => grade(
                true,
                "correct",
                match check.worst {
                    Some(w) if w > 0.0 => format!("correct (relative error {})", format_sig(w, 2)),
                    _ => "correct".into(),
                },
                check.worst,
                None,
            ),
            Some(m) => grade(false, "incorrect", m, check.worst, None),
        }
    }
}

/// The problem's operation, or the error naming `/op`.
pub fn problem_op(name: &str) -> Result<Op, ApiError> {
    let names: Vec<&str> = GRADABLE.iter().map(|o| o.name()).collect();
    Op::from_name(name)
        .filter(|o| GRADABLE.contains(o))
        .ok_or_else(|| {
            ApiError::invalid(
                "/op",
                format!(
                    "grade takes an analysis problem; op '{name}' is not one of: {}",
                    names.join(", ")
                ),
            )
        })
}

/// Answers with at most this many fields, each light, grade in a few tens of microseconds.
const LIGHT_MAX_FIELDS: usize = 16;
/// Systems of the answer up to this order keep a grade light.
const LIGHT_MAX_ORDER: usize = 10;
/// Expressions of the answer up to this length (bytes) keep a grade light.
const LIGHT_MAX_EXPR: usize = 80;
/// Lists of the answer up to this length keep a grade light.
const LIGHT_MAX_LIST: usize = 64;

/// The `grade` operation.
pub struct Grade;

impl Operation for Grade {
    const NAME: &'static str = "grade";
    const SUMMARY: &'static str = "A student's answer to an analysis problem, graded field by field against pulso's reference, with a score";
    type Request = GradeRequest;
    type Response = GradeResponse;

    fn run(req: &GradeRequest, limits: &Limits) -> Result<GradeResponse, ApiError> {
        run(req, limits)
    }

    fn is_light(req: &GradeRequest) -> bool {
        // the problem is light, and so is every system of the answer
        let problem = problem_op(&req.op)
            .ok()
            .filter(|op| {
                matches!(
                    op,
                    Op::C2d | Op::Feedback | Op::Margins | Op::Analyze | Op::SteadyState
                )
            })
            .and_then(|op| Request::from_value(op, req.params.clone()).ok());
        let answer_small = req.answer.as_object().is_some_and(|o| {
            o.len() <= LIGHT_MAX_FIELDS
                && o.values().all(|v| match v {
                    Value::Object(_) => serde_json::from_value::<SystemSpec>(v.clone())
                        .map_or(true, |s| order::at_most(&s, LIGHT_MAX_ORDER)),
                    Value::String(e) => e.len() <= LIGHT_MAX_EXPR,
                    Value::Array(a) => a.len() <= LIGHT_MAX_LIST,
                    _ => true,
                })
        });
        answer_small && problem.is_some_and(|p| p.is_light())
    }

    fn response_numbers(resp: &GradeResponse) -> usize {
        64 * resp.fields.len()
    }
}

/// Runs a grade request.
pub fn run(req: &GradeRequest, limits: &Limits) -> Result<GradeResponse, ApiError> {
    let op = problem_op(&req.op)?;
    let Value::Object(answer) = &req.answer else {
        return Err(ApiError::invalid(
            "/answer",
            format!(
                "the answer is an object with fields of the {} response",
                op.name()
            ),
        ));
    };
    if answer.is_empty() {
        return Err(ApiError::invalid(
            "/answer",
            "the answer has no field to grade",
        ));
    }
    let t = req.tolerance.as_ref();
    let base = tolerance_of(
        t.map(|t| Tolerance {
            rel: t.rel,
            abs: t.abs,
        })
        .as_ref(),
        ToleranceOut::default(),
        "/tolerance",
    )?;
    let mut fields = BTreeMap::new();
    if let Some(map) = t.and_then(|t| t.fields.as_ref()) {
        for (k, v) in map {
            let ptr = format!("/tolerance/fields/{}", pointer_token(k));
            fields.insert(k.clone(), tolerance_of(Some(v), base, &ptr)?);
        }
    }
    let cancel = cancel_of(req.cancel, req.cancel_tolerance)?;
    let problem = Request::from_value(op, req.params.clone()).map_err(|e| e.under("/params"))?;
    let reference = problem.dispatch(limits).map_err(|e| e.under("/params"))?;
    let reference = serde_json::to_value(&reference).map_err(|e| {
        ApiError::new(
            ErrorKind::Internal,
            format!("the reference answer could not be serialised: {e}"),
        )
    })?;
    let g = Grader {
        op,
        base,
        fields,
        cancel,
        up_to_gain: req.up_to_gain.unwrap_or(false),
        limits,
        reference: &reference,
        params: &req.params,
    };
    let mut out = Vec::new();
    g.members(answer, &reference, "", &mut Vec::new(), &mut out)?;
    if out.is_empty() {
        return Err(ApiError::invalid(
            "/answer",
            "the answer has no field to grade",
        ));
    }
    let correct = out.iter().filter(|f| f.correct).count() as u32;
    let total = out.len() as u32;
    Ok(GradeResponse {
        op: op.name().to_string(),
        score: correct as f64 / total as f64,
        correct,
        total,
        fields: out,
        conventions: conventions::grade(),
    })
}
