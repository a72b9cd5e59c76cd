//! The comparison rules of the case checker (docs/CONVENTIONS.md §6), ported so the
//! Rust fixture tests judge answers exactly as the shared checker does.

use serde_json::Value;

const TRIM_REL: f64 = 1e-14;

#[derive(Clone, Copy, Debug)]
pub struct Tol {
    pub rel: f64,
    pub abs: f64,
}

pub fn field_tol(tol: &Value, name: &str) -> Tol {
    let mut t = Tol {
        rel: tol.get("rel").and_then(Value::as_f64).unwrap_or(1e-8),
        abs: tol.get("abs").and_then(Value::as_f64).unwrap_or(0.0),
    };
    if let Some(f) = tol.get("fields").and_then(|f| f.get(name)) {
        if let Some(r) = f.get("rel").and_then(Value::as_f64) {
            t.rel = r;
        }
        if let Some(a) = f.get("abs").and_then(Value::as_f64) {
            t.abs = a;
        }
    }
    t
}

fn num(v: &Value) -> Option<f64> {
    if v.is_boolean() { None } else { v.as_f64() }
}

pub fn cmp_number(
    name: &str,
    actual: Option<&Value>,
    expected: &Value,
    t: Tol,
    errors: &mut Vec<String>,
) {
    let a = actual.unwrap_or(&Value::Null);
    if expected.is_null() {
        if !a.is_null() {
            errors.push(format!("{name}: expected null, got {a}"));
        }
        return;
    }
    if let Some(e) = expected.as_bool() {
        if a.as_bool() != Some(e) {
            errors.push(format!("{name}: expected {e}, got {a}"));
        }
        return;
    }
    let e = num(expected).expect("expected number");
    match num(a) {
        Some(x) if x.is_finite() => {
            let lim = t.abs + t.rel * e.abs();
            if (x - e).abs() > lim {
                errors.push(format!(
                    "{name}: expected {e:e}, got {x:e} (|diff| {:e} > {lim:e})",
                    (x - e).abs()
                ));
            }
        }
        _ => errors.push(format!("{name}: expected {e}, got {a}")),
    }
}

fn vec_of(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect(),
        other => vec![other.as_f64().unwrap_or(f64::NAN)],
    }
}

fn normalise(num: &[f64], den: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let first = den.iter().position(|&d| d != 0.0)?;
    let den = &den[first..];
    let lead = den[0];
    let mut n: Vec<f64> = num.iter().map(|x| x / lead).collect();
    let d: Vec<f64> = den.iter().map(|x| x / lead).collect();
    let sc = n.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    while n.len() > 1 && n[0].abs() <= TRIM_REL * sc {
        n.remove(0);
    }
    Some((n, d))
}

pub fn cmp_system(actual: Option<&Value>, expected: &Value, tol: &Value, errors: &mut Vec<String>) {
    let Some(a) = actual.filter(|a| a.get("num").is_some() && a.get("den").is_some()) else {
        errors.push(format!("response has no system num/den: {actual:?}"));
        return;
    };
    let Some((an, ad)) = normalise(&vec_of(&a["num"]), &vec_of(&a["den"])) else {
        errors.push("bad system in response".into());
        return;
    };
    let (en, ed) =
        normalise(&vec_of(&expected["num"]), &vec_of(&expected["den"])).expect("expected system");
    let t = field_tol(tol, "system");
    if an.len() != en.len() || ad.len() != ed.len() {
        errors.push(format!("coefficient vector lengths differ: got num={an:?} den={ad:?}, expected num={en:?} den={ed:?}"));
    } else {
        for (label, av, ev) in [("num", &an, &en), ("den", &ad, &ed)] {
            let sc = ev.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let lim = t.abs + t.rel * sc;
            for (i, (x, y)) in av.iter().zip(ev.iter()).enumerate() {
                if (x - y).abs().is_nan() || (x - y).abs() > lim {
                    errors.push(format!(
                        "{label}[{i}]: expected {y:e}, got {x:e} (lim {lim:e}); got {av:?}"
                    ));
                    break;
                }
            }
        }
    }
    let ets = expected.get("ts").and_then(Value::as_f64);
    let ats = a.get("ts").and_then(Value::as_f64);
    match ets {
        None => {
            if ats.is_some_and(|x| x != 0.0) {
                errors.push(format!("ts: expected continuous, got {ats:?}"));
            }
        }
        Some(e) => {
            if !ats.is_some_and(|x| (x - e).abs() <= 1e-12 * e.abs()) {
                errors.push(format!("ts: expected {e}, got {ats:?}"));
            }
        }
    }
    let edl = expected.get("delay").and_then(Value::as_f64).unwrap_or(0.0);
    let adl = a.get("delay").and_then(Value::as_f64).unwrap_or(0.0);
    if ets.is_some() {
        if adl != edl {
            errors.push(format!("delay: expected {edl} samples, got {adl}"));
        }
    } else if (adl - edl).abs() > 1e-12 * edl.abs().max(1.0) {
        errors.push(format!("delay: expected {edl} s, got {adl}"));
    }
}

#[derive(Clone, Copy)]
struct C {
    re: f64,
    im: f64,
}

impl C {
    fn dist(self, o: C) -> f64 {
        (self.re - o.re).hypot(self.im - o.im)
    }
    fn norm(self) -> f64 {
        self.re.hypot(self.im)
    }
}

fn as_c(v: &Value) -> Option<C> {
    let re = num(v.get("re")?)?;
    let im = match v.get("im") {
        None => 0.0,
        Some(x) => num(x)?,
    };
    (re.is_finite() && im.is_finite()).then_some(C { re, im })
}

fn match_roots(
    name: &str,
    actual: Option<&Value>,
    expected: &[Value],
    t: Tol,
    errors: &mut Vec<String>,
) -> Option<Vec<(usize, usize)>> {
    let Some(Value::Array(act)) = actual else {
        errors.push(format!("{name}: expected a list, got {actual:?}"));
        return None;
    };
    let act: Option<Vec<C>> = act.iter().map(as_c).collect();
    let Some(act) = act else {
        errors.push(format!("{name}: malformed roots"));
        return None;
    };
    let exp: Vec<C> = expected
        .iter()
        .map(|v| as_c(v).expect("expected root"))
        .collect();
    if act.len() != exp.len() {
        errors.push(format!(
            "{name}: expected {} roots, got {}",
            exp.len(),
            act.len()
        ));
        return None;
    }
    let mut used = vec![false; act.len()];
    let mut pairs = Vec::new();
    for (i, e) in exp.iter().enumerate() {
        let j = (0..act.len())
            .filter(|&j| !used[j])
            .min_by(|&a, &b| act[a].dist(*e).total_cmp(&act[b].dist(*e)))
            .unwrap();
        used[j] = true;
        pairs.push((i, j));
        let lim = t.abs + t.rel * e.norm();
        if act[j].dist(*e) > lim {
            errors.push(format!(
                "{name}: expected root {}{:+}j, nearest {}{:+}j",
                e.re, e.im, act[j].re, act[j].im
            ));
        }
    }
    Some(pairs)
}

fn cmp_array(
    name: &str,
    actual: Option<&Value>,
    expected: &[Value],
    t: Tol,
    errors: &mut Vec<String>,
    scale: Option<&[f64]>,
) {
    let Some(Value::Array(act)) = actual else {
        errors.push(format!("{name}: expected a list, got {actual:?}"));
        return;
    };
    if act.len() != expected.len() {
        errors.push(format!(
            "{name}: expected {} values, got {}",
            expected.len(),
            act.len()
        ));
        return;
    }
    for (i, (a, e)) in act.iter().zip(expected).enumerate() {
        if e.is_null() {
            if !a.is_null() {
                errors.push(format!("{name}[{i}]: expected null"));
                return;
            }
            continue;
        }
        let e = num(e).unwrap();
        let Some(a) = num(a).filter(|x| x.is_finite()) else {
            errors.push(format!("{name}[{i}]: expected {e}, got {a}"));
            return;
        };
        let s = scale.map(|s| s[i]).unwrap_or(e.abs());
        let lim = t.abs + t.rel * s;
        if (a - e).abs() > lim {
            errors.push(format!(
                "{name}[{i}]: expected {e:e}, got {a:e} (|diff| {:e} > {lim:e})",
                (a - e).abs()
            ));
            return;
        }
    }
}

fn strip_leading_zeros(v: &[Value]) -> Vec<Value> {
    let i = v
        .iter()
        .position(|x| x.as_f64() != Some(0.0))
        .unwrap_or(v.len());
    v[i..].to_vec()
}

fn check_analyze(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    if let Some(s) = exp.get("system") {
        cmp_system(resp.get("system"), s, tol, errors);
    }
    for k in ["poles", "zeros"] {
        if let Some(Value::Array(e)) = exp.get(k) {
            match_roots(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
    for k in [
        "gain",
        "dc_gain",
        "order",
        "relative_order",
        "type",
        "stable",
        "marginal",
    ] {
        if let Some(e) = exp.get(k) {
            cmp_number(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
    if let Some(Value::Array(em)) = exp.get("modes") {
        let Some(Value::Array(am)) = resp.get("modes") else {
            errors.push("modes missing".into());
            return;
        };
        let tm = field_tol(tol, "modes");
        let ap: Vec<Value> = am
            .iter()
            .map(|m| m.get("pole").cloned().unwrap_or(Value::Null))
            .collect();
        let epl: Vec<Value> = em.iter().map(|m| m["pole"].clone()).collect();
        if let Some(pairs) = match_roots(
            "modes.pole",
            Some(&Value::Array(ap)),
            &epl,
            field_tol(tol, "poles"),
            errors,
        ) {
            for (i, j) in pairs {
                for k in ["natural_frequency", "damping", "time_constant"] {
                    if let Some(e) = em[i].get(k) {
                        cmp_number(&format!("modes[{i}].{k}"), am[j].get(k), e, tm, errors);
                    }
                }
            }
        }
    }
    if let Some(epf) = exp.get("partial_fractions") {
        let Some(apf) = resp.get("partial_fractions") else {
            errors.push("partial_fractions missing".into());
            return;
        };
        let tp = field_tol(tol, "poles");
        let tr = field_tol(tol, "residue");
        let act: Vec<(C, i64, C)> = apf["terms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| {
                (
                    as_c(&x["pole"]).unwrap(),
                    x["power"].as_i64().unwrap(),
                    as_c(&x["residue"]).unwrap(),
                )
            })
            .collect();
        let exp_t: Vec<(C, i64, C)> = epf["terms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| {
                (
                    as_c(&x["pole"]).unwrap(),
                    x["power"].as_i64().unwrap(),
                    as_c(&x["residue"]).unwrap(),
                )
            })
            .collect();
        if act.len() != exp_t.len() {
            errors.push(format!(
                "partial_fractions: expected {} terms, got {}",
                exp_t.len(),
                act.len()
            ));
        }
        let mut used = vec![false; act.len()];
        for (p, k, r) in exp_t {
            let cand: Vec<usize> = (0..act.len())
                .filter(|&j| !used[j] && act[j].1 == k)
                .collect();
            let Some(&j) = cand
                .iter()
                .min_by(|&&a, &&b| act[a].0.dist(p).total_cmp(&act[b].0.dist(p)))
            else {
                errors.push(format!("partial_fractions: no term with power {k}"));
                continue;
            };
            used[j] = true;
            if act[j].0.dist(p) > tp.abs + tp.rel * p.norm() {
                errors.push("partial_fractions: pole mismatch".into());
                continue;
            }
            let lim = tr.abs + tr.rel * r.norm();
            if act[j].2.dist(r) > lim {
                errors.push(format!(
                    "partial_fractions: residue at power {k}: expected {}{:+}j got {}{:+}j",
                    r.re, r.im, act[j].2.re, act[j].2.im
                ));
            }
        }
        if let Some(Value::Array(ed)) = epf.get("direct") {
            let ad = apf
                .get("direct")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default();
            cmp_array(
                "partial_fractions.direct",
                Some(&Value::Array(strip_leading_zeros(&ad))),
                &strip_leading_zeros(ed),
                field_tol(tol, "direct"),
                errors,
                None,
            );
        }
    }
    if let Some(Value::Array(e)) = exp.get("impulse_samples") {
        cmp_array(
            "impulse_samples",
            resp.get("impulse_samples"),
            e,
            field_tol(tol, "impulse_samples"),
            errors,
            None,
        );
    }
}

/// An exact integer (not a boolean, not 2.0).
fn cmp_int(name: &str, actual: Option<&Value>, expected: &Value, errors: &mut Vec<String>) {
    let ok = matches!((actual, expected.as_i64()), (Some(Value::Number(a)), Some(e)) if a.as_i64() == Some(e));
    if !ok {
        errors.push(format!(
            "{name}: expected the integer {expected}, got {actual:?}"
        ));
    }
}

/// A coefficient vector: same length, `|a_i - e_i| <= abs + rel max_j |e_j|`.
fn cmp_coeffs(
    name: &str,
    actual: Option<&Value>,
    expected: &Value,
    t: Tol,
    errors: &mut Vec<String>,
) {
    let Some(Value::Array(a)) = actual else {
        errors.push(format!("{name}: expected a list, got {actual:?}"));
        return;
    };
    let e = vec_of(expected);
    if a.len() != e.len() {
        errors.push(format!(
            "{name}: expected {} coefficients, got {}",
            e.len(),
            a.len()
        ));
        return;
    }
    let sc = e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let lim = t.abs + t.rel * sc;
    for (i, (x, y)) in a.iter().zip(&e).enumerate() {
        match num(x) {
            Some(x) if x.is_finite() && (x - y).abs() <= lim => {}
            _ => {
                errors.push(format!("{name}[{i}]: expected {y:e}, got {x}"));
                return;
            }
        }
    }
}

fn check_difference_equation(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    let Some(de) = exp.get("difference_equation") else {
        return;
    };
    let Some(got) = resp.get("difference_equation").filter(|g| g.is_object()) else {
        errors.push(format!(
            "difference_equation: expected an object, got {:?}",
            resp.get("difference_equation")
        ));
        return;
    };
    let t = field_tol(tol, "difference_equation");
    cmp_coeffs("difference_equation.a", got.get("a"), &de["a"], t, errors);
    cmp_coeffs("difference_equation.b", got.get("b"), &de["b"], t, errors);
    cmp_int(
        "difference_equation.input_delay",
        got.get("input_delay"),
        &de["input_delay"],
        errors,
    );
}

/// steady_state: open_loop as a system, type exactly, constants, errors, disturbance.
fn check_steady_state(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    if let Some(ol) = exp.get("open_loop") {
        let t = field_tol(tol, "open_loop");
        let sys_tol = serde_json::json!({"fields": {"system": {"rel": t.rel, "abs": t.abs}}});
        cmp_system(resp.get("open_loop"), ol, &sys_tol, errors);
    }
    if let Some(e) = exp.get("type") {
        cmp_int("type", resp.get("type"), e, errors);
    }
    for k in ["kp", "kv", "ka", "stable"] {
        if let Some(e) = exp.get(k) {
            cmp_number(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
    for group in ["errors", "disturbance"] {
        let Some(Value::Object(eg)) = exp.get(group) else {
            continue;
        };
        let Some(got) = resp.get(group).filter(|g| g.is_object()) else {
            errors.push(format!(
                "{group}: expected an object, got {:?}",
                resp.get(group)
            ));
            continue;
        };
        for (k, v) in eg {
            let name = format!("{group}.{k}");
            let has_own = tol.get("fields").and_then(|f| f.get(&name)).is_some();
            let t = field_tol(tol, if has_own { &name } else { group });
            cmp_number(&name, got.get(k), v, t, errors);
        }
    }
}

/// A refused request: the code and the field pointer (suffix) must be the expected ones.
pub fn check_error(case: &Value, code: &str, field: Option<&str>) -> Vec<String> {
    let want = &case["expect_error"];
    let mut errors = Vec::new();
    if let Some(c) = want.get("code").and_then(Value::as_str)
        && c != code
    {
        errors.push(format!("expected error code {c}, got {code}"));
    }
    if let Some(f) = want.get("field").and_then(Value::as_str)
        && !field.is_some_and(|g| g.ends_with(f))
    {
        errors.push(format!("expected the error to name {f}, got {field:?}"));
    }
    errors
}

fn check_frequency(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    for k in ["frequencies", "magnitude", "magnitude_db", "phase"] {
        if let Some(Value::Array(e)) = exp.get(k) {
            cmp_array(k, resp.get(k), e, field_tol(tol, k), errors, None);
        }
    }
    if let (Some(Value::Array(re)), Some(Value::Array(im))) = (exp.get("real"), exp.get("imag")) {
        let mag: Vec<f64> = re
            .iter()
            .zip(im)
            .map(|(a, b)| a.as_f64().unwrap().hypot(b.as_f64().unwrap()))
            .collect();
        cmp_array(
            "real",
            resp.get("real"),
            re,
            field_tol(tol, "real"),
            errors,
            Some(&mag),
        );
        cmp_array(
            "imag",
            resp.get("imag"),
            im,
            field_tol(tol, "imag"),
            errors,
            Some(&mag),
        );
    }
    if let Some(e) = exp.get("bandwidth") {
        cmp_number(
            "bandwidth",
            resp.get("bandwidth"),
            e,
            field_tol(tol, "bandwidth"),
            errors,
        );
    }
}

/// compare: `equivalent`, the findings in order (code, and every number given), the other
/// numbers given at the top level.
fn check_compare(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    for (k, e) in exp.as_object().unwrap() {
        if k == "findings" {
            let want = e.as_array().unwrap();
            let got = resp["findings"].as_array().cloned().unwrap_or_default();
            if got.len() != want.len() {
                errors.push(format!("findings: expected {want:?}, got {got:?}"));
                continue;
            }
            for (i, (w, g)) in want.iter().zip(&got).enumerate() {
                for (m, v) in w.as_object().unwrap() {
                    if v.is_string() {
                        if g.get(m) != Some(v) {
                            errors.push(format!(
                                "findings[{i}].{m}: expected {v}, got {:?}",
                                g.get(m)
                            ));
                        }
                    } else {
                        cmp_number(
                            &format!("findings[{i}].{m}"),
                            g.get(m),
                            v,
                            field_tol(tol, m),
                            errors,
                        );
                    }
                }
            }
        } else {
            cmp_number(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
}

/// grade: score, counts, and per listed field its `correct`.
fn check_grade(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    for (k, e) in exp.as_object().unwrap() {
        if k == "fields" {
            let got = resp["fields"].as_array().cloned().unwrap_or_default();
            for w in e.as_array().unwrap() {
                match got.iter().find(|g| g["field"] == w["field"]) {
                    Some(g) if g["correct"] == w["correct"] => {}
                    other => {
                        errors.push(format!("field {}: expected {w}, got {other:?}", w["field"]))
                    }
                }
            }
        } else {
            cmp_number(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
}

/// grade_student: the numbers and `submitted` given at the top level; per listed problem
/// (matched by id) its score and, per listed field, its verdict and points.
fn check_grade_student(exp: &Value, resp: &Value, tol: &Value, errors: &mut Vec<String>) {
    for (k, e) in exp.as_object().unwrap() {
        if k == "problems" {
            let got = resp["problems"].as_array().cloned().unwrap_or_default();
            for w in e.as_array().unwrap() {
                let Some(g) = got.iter().find(|g| g["id"] == w["id"]) else {
                    errors.push(format!("problem {}: absent", w["id"]));
                    continue;
                };
                cmp_number(
                    &format!("{}.score", w["id"]),
                    g.get("score"),
                    &w["score"],
                    field_tol(tol, "score"),
                    errors,
                );
                for wf in w["fields"].as_array().cloned().unwrap_or_default() {
                    let gf = g["fields"]
                        .as_array()
                        .and_then(|fs| fs.iter().find(|f| f["field"] == wf["field"]));
                    match gf {
                        Some(gf)
                            if gf["verdict"] == wf["verdict"]
                                && gf["points"].as_f64() == wf["points"].as_f64() => {}
                        other => errors.push(format!(
                            "{} field {}: expected {wf}, got {other:?}",
                            w["id"], wf["field"]
                        )),
                    }
                }
            }
        } else if e.is_boolean() {
            if resp.get(k) != Some(e) {
                errors.push(format!("{k}: expected {e}, got {:?}", resp.get(k)));
            }
        } else {
            cmp_number(k, resp.get(k), e, field_tol(tol, k), errors);
        }
    }
}

/// Compares one response with a case's `expect`; returns every mismatch.
/// `[[t, v]]` looked up in the response's `t` / `key` arrays (the same t within
/// 1e-9 max(1, t_final)), as `cmp_samples` of the shared checker.
fn cmp_samples(
    case: &Value,
    resp: &Value,
    key: &str,
    samples: &[Value],
    st: Tol,
    errors: &mut Vec<String>,
) {
    let t = vec_of(resp.get("t").unwrap_or(&Value::Null));
    let y = vec_of(resp.get(key).unwrap_or(&Value::Null));
    if t.len() != y.len() || t.is_empty() {
        errors.push(format!("response has no t/{key} arrays of equal length"));
        return;
    }
    let span = case["request"]
        .get("t_final")
        .and_then(Value::as_f64)
        .unwrap_or(*t.last().unwrap())
        .max(1.0);
    for s in samples {
        let (ts, ys) = (s[0].as_f64().unwrap(), &s[1]);
        let i = (0..t.len())
            .min_by(|&a, &b| (t[a] - ts).abs().total_cmp(&(t[b] - ts).abs()))
            .unwrap();
        if (t[i] - ts).abs() > 1e-9 * span {
            errors.push(format!("sample t={ts}: not on the grid (nearest {})", t[i]));
            continue;
        }
        cmp_number(
            &format!("{key}(t={ts})"),
            Some(&Value::from(y[i])),
            ys,
            st,
            errors,
        );
    }
}

pub fn check_case(case: &Value, resp: &Value) -> Vec<String> {
    let mut errors = Vec::new();
    let op = case["op"].as_str().unwrap();
    let exp = &case["expect"];
    let empty = Value::Object(Default::default());
    let tol = case.get("tol").unwrap_or(&empty);
    if let Some(want) = case.get("expect_error") {
        errors.push(format!("expected an error {want}, got a result"));
        return errors;
    }
    match op {
        "c2d" | "feedback" => {
            cmp_system(resp.get("system"), &exp["system"], tol, &mut errors);
            if let Some(s) = exp.get("stable") {
                cmp_number(
                    "stable",
                    resp.get("stable"),
                    s,
                    Tol { rel: 0.0, abs: 0.0 },
                    &mut errors,
                );
            }
        }
        "margins" => {
            for (k, v) in exp.as_object().unwrap() {
                cmp_number(k, resp.get(k), v, field_tol(tol, k), &mut errors);
            }
        }
        "step" => {
            match resp.get("info") {
                Some(info) if info.is_object() => {
                    if let Some(Value::Object(ei)) = exp.get("info") {
                        for (k, v) in ei {
                            cmp_number(
                                &format!("info.{k}"),
                                info.get(k),
                                v,
                                field_tol(tol, k),
                                &mut errors,
                            );
                        }
                    }
                }
                _ => errors.push("response has no info object".into()),
            }
            if let Some(s) = exp.get("stable") {
                cmp_number(
                    "stable",
                    resp.get("stable"),
                    s,
                    Tol { rel: 0.0, abs: 0.0 },
                    &mut errors,
                );
            }
            if let Some(Value::Array(samples)) = exp.get("samples") {
                cmp_samples(
                    case,
                    resp,
                    "y",
                    samples,
                    field_tol(tol, "samples"),
                    &mut errors,
                );
            }
        }
        "simulate" => {
            if let Some(Value::Array(samples)) = exp.get("samples") {
                cmp_samples(
                    case,
                    resp,
                    "y",
                    samples,
                    field_tol(tol, "samples"),
                    &mut errors,
                );
            }
            if let Some(Value::Array(samples)) = exp.get("u_samples") {
                cmp_samples(
                    case,
                    resp,
                    "u",
                    samples,
                    field_tol(tol, "u_samples"),
                    &mut errors,
                );
            }
            for k in ["final_value", "output_impulse", "stable"] {
                if let Some(v) = exp.get(k) {
                    cmp_number(k, resp.get(k), v, field_tol(tol, k), &mut errors);
                }
            }
        }
        "analyze" => {
            check_analyze(exp, resp, tol, &mut errors);
            check_difference_equation(exp, resp, tol, &mut errors);
        }
        "steady_state" => check_steady_state(exp, resp, tol, &mut errors),
        "compare" => check_compare(exp, resp, tol, &mut errors),
        "grade" => check_grade(exp, resp, tol, &mut errors),
        "grade_student" => check_grade_student(exp, resp, tol, &mut errors),
        "frequency" => check_frequency(exp, resp, tol, &mut errors),
        other => errors.push(format!("unknown op {other}")),
    }
    errors
}
