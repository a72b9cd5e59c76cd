//! `compare` and `grade`: equivalent forms, one crafted wrong answer per finding code, the
//! public fixtures graded against themselves (and perturbed), an invariant by proptest,
//! validation pointers, and both doors plus `pulso batch`.

use std::io::Write;
use std::process::{Command, Stdio};

use proptest::prelude::*;
use pulso::api::{Limits, Op, Request, Response, execute};
use pulso::core::C64;
use pulso::core::compare::{CompareOptions, compare};
use pulso::core::poly::Poly;
use pulso::core::system::convert::zpk_to_tf;
use pulso::core::system::{Timebase, Zpk};
use serde_json::{Value, json};

use crate::fixtures::load_cases;

fn run(op: Op, body: Value) -> Result<Value, pulso::error::ApiError> {
    let req = Request::from_value(op, body)?;
    let resp = execute(&req, &Limits::default())?;
    Ok(serde_json::to_value(resp).unwrap())
}

fn cmp(reference: Value, candidate: Value) -> Value {
    cmp_with(json!({"reference": reference, "candidate": candidate}))
}

fn cmp_with(body: Value) -> Value {
    run(Op::Compare, body.clone()).unwrap_or_else(|e| panic!("{body}: {e:?}"))
}

fn codes(v: &Value) -> Vec<String> {
    v["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["code"].as_str().unwrap().to_string())
        .collect()
}

fn assert_equivalent(reference: Value, candidate: Value) {
    let v = cmp(reference.clone(), candidate.clone());
    assert_eq!(
        v["equivalent"], true,
        "{reference} vs {candidate}: {:#}",
        v["findings"]
    );
    assert!(codes(&v).is_empty());
}

// The seed's pulse example: 6/((s+1)(s+4)) at T = 0.5 s is 0.94239 z/((z-0.60653)(z-0.13533)).
fn pulse_exact() -> Value {
    let v = run(
        Op::C2d,
        json!({"system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": 0.5, "method": "pulse"}),
    )
    .unwrap();
    v["system"].clone()
}

#[test]
fn equivalent_forms_are_equivalent() {
    let r = pulse_exact();
    let n = r["num"].clone();
    let d = r["den"].clone();
    let scale = |v: &Value, k: f64| -> Value {
        Value::from(
            v.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() * k)
                .collect::<Vec<_>>(),
        )
    };
    // the returned object itself, and the num/den scaled by 2 (both) or by -3
    assert_equivalent(r.clone(), r.clone());
    assert_equivalent(
        r.clone(),
        json!({"num": scale(&n, 2.0), "den": scale(&d, 2.0), "ts": 0.5}),
    );
    assert_equivalent(
        r.clone(),
        json!({"num": scale(&n, -3.0), "den": scale(&d, -3.0), "ts": 0.5}),
    );
    // zpk, expression (with and without ts), state space
    let (p1, p2) = ((-0.5f64).exp(), (-2.0f64).exp());
    let k = 2.0 * (p1 - p2);
    assert_equivalent(
        r.clone(),
        json!({"zeros": [{"re": 0.0}], "poles": [{"re": p1}, {"re": p2}], "gain": k, "ts": 0.5}),
    );
    assert_equivalent(
        r.clone(),
        json!({"expr": format!("{k}*z/((z-{p1})*(z-{p2}))"), "ts": 0.5}),
    );
    assert_equivalent(
        r.clone(),
        json!({"expr": format!("{k}*z/((z-{p1})*(z-{p2}))")}),
    );
    // controllable canonical form of k z / (z^2 + a1 z + a0)
    let (a1, a0) = (-(p1 + p2), p1 * p2);
    assert_equivalent(
        r.clone(),
        json!({"a": [[0.0, 1.0], [-a0, -a1]], "b": [[0.0], [1.0]], "c": [[0.0, k]], "d": 0.0, "ts": 0.5}),
    );
    // rounding at 5 and at 4 significant digits, as printed in the lecture notes
    assert_equivalent(
        r.clone(),
        json!({"expr": "0.94239 z / ((z - 0.60653)(z - 0.13533))"}),
    );
    assert_equivalent(
        r.clone(),
        json!({"expr": "0.9424 z / (z^2 - 0.7419 z + 0.08208)"}),
    );
    // a common factor that cancels
    assert_equivalent(
        r.clone(),
        json!({"expr": "0.94239 z (z - 0.3) / ((z - 0.60653)(z - 0.13533)(z - 0.3))"}),
    );
    // z^-1 form: 0.94239 z^-1 / (1 - 0.74186 z^-1 + 0.082082 z^-2)
    assert_equivalent(
        r.clone(),
        json!({"expr": "0.94239*z^-1/(1 - 0.74186*z^-1 + 0.082082*z^-2)"}),
    );
    // continuous systems: tf vs zpk vs expr vs ss, a cancelling factor, rounding
    let g = json!({"num": [6.0], "den": [1.0, 5.0, 4.0]});
    assert_equivalent(
        g.clone(),
        json!({"zeros": [], "poles": [{"re": -1.0}, {"re": -4.0}], "gain": 6.0}),
    );
    assert_equivalent(g.clone(), json!({"expr": "6/((s+1)*(s+4))"}));
    assert_equivalent(g.clone(), json!({"expr": "2/(s+1) - 2/(s+4)"}));
    assert_equivalent(
        g.clone(),
        json!({"expr": "6*(s+2.5)/((s+1)*(s+4)*(s+2.5))"}),
    );
    assert_equivalent(
        g.clone(),
        json!({"a": [[-1.0, 0.0], [0.0, -4.0]], "b": [[1.0], [1.0]], "c": [[2.0, -2.0]], "d": 0.0}),
    );
    assert_equivalent(
        g.clone(),
        json!({"expr": "6.0003/(s^2 + 5.0002 s + 3.9998)"}),
    );
    // the modified-z example with its delay, typed three ways
    let m = run(
        Op::C2d,
        json!({"system": {"expr": "5*exp(-1.3*s)/(s+3)^2"}, "ts": 1.0, "method": "pulse"}),
    )
    .unwrap()["system"]
        .clone();
    assert_equivalent(
        m.clone(),
        json!({"expr": "z^-1 * 0.42857 (z + 0.021337) / (z - 0.049787)^2"}),
    );
    assert_equivalent(
        m.clone(),
        json!({"expr": "0.42857 (z + 0.021337) / (z (z - 0.049787)^2)"}),
    );
    assert_equivalent(
        m.clone(),
        json!({"num": [0.4286, 0.009145], "den": [1.0, -0.09957, 0.002479], "ts": 1.0, "delay": 1}),
    );
}

#[test]
fn each_finding_code_from_a_crafted_wrong_answer() {
    let m = run(
        Op::C2d,
        json!({"system": {"expr": "5*exp(-1.3*s)/(s+3)^2"}, "ts": 1.0, "method": "pulse"}),
    )
    .unwrap()["system"]
        .clone();
    // the "simplified" line of the notes: the z^-1 dropped
    let v = cmp(
        m.clone(),
        json!({"expr": "0.42857 (z + 0.021337) / (z - 0.049787)^2"}),
    );
    assert_eq!(codes(&v), vec!["delay_differs"], "{v:#}");
    let f = &v["findings"][0];
    assert_eq!(f["difference"], -1.0);
    assert_eq!(
        (f["reference"].as_f64(), f["candidate"].as_f64()),
        (Some(1.0), Some(0.0))
    );
    assert!(f["message"].as_str().unwrap().contains("z^-1"));
    // one z^-1 too many
    let v = cmp(
        m.clone(),
        json!({"expr": "z^-2 * 0.42857 (z + 0.021337) / (z - 0.049787)^2"}),
    );
    assert_eq!(codes(&v), vec!["delay_differs"]);
    assert_eq!(v["findings"][0]["difference"], 1.0);
    // wrong gain: the ratio
    let r = pulse_exact();
    let v = cmp(
        r.clone(),
        json!({"expr": "0.47120 z / ((z - 0.60653)(z - 0.13533))"}),
    );
    assert_eq!(codes(&v), vec!["gain_differs"]);
    let ratio = v["findings"][0]["ratio"].as_f64().unwrap();
    assert!((ratio - 0.5).abs() < 1e-4, "{ratio}");
    assert!((v["gain_ratio"].as_f64().unwrap() - ratio).abs() < 1e-15);
    // ... which up_to_gain accepts
    let v = cmp_with(
        json!({"reference": r, "candidate": {"expr": "0.47120 z / ((z - 0.60653)(z - 0.13533))"}, "up_to_gain": true}),
    );
    assert_eq!(v["equivalent"], true, "{v:#}");
    // a wrong pole: matched to its reference pole, with the distance
    let v = cmp(
        r.clone(),
        json!({"expr": "0.94239 z / ((z - 0.5)(z - 0.13533))"}),
    );
    assert_eq!(codes(&v), vec!["poles_differ"], "{v:#}");
    let roots = v["findings"][0]["roots"].as_array().unwrap();
    assert_eq!(roots.len(), 1);
    assert!((roots[0]["reference"]["re"].as_f64().unwrap() - 0.60653).abs() < 1e-5);
    assert!((roots[0]["candidate"]["re"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    assert!((roots[0]["distance"].as_f64().unwrap() - 0.10653).abs() < 1e-5);
    assert!(v["max_relative_difference"].as_f64().unwrap() > 0.1);
    // a wrong zero
    let v = cmp(
        m.clone(),
        json!({"expr": "z^-1 * 0.42857 (z + 0.5) / (z - 0.049787)^2"}),
    );
    assert_eq!(codes(&v), vec!["zeros_differ"]);
    // continuous answer to a discrete problem
    let v = cmp(r.clone(), json!({"expr": "6/((s+1)*(s+4))"}));
    assert_eq!(codes(&v), vec!["timebase_differs"]);
    assert!(v["max_relative_difference"].is_null());
    // wrong sample time (same coefficients)
    let mut wrong_ts = r.clone();
    wrong_ts["ts"] = json!(1.0);
    let v = cmp(r.clone(), wrong_ts);
    assert_eq!(codes(&v), vec!["sample_time_differs"]);
    assert!((v["findings"][0]["ratio"].as_f64().unwrap() - 2.0).abs() < 1e-12);
    // the order: an extra pole (and a gain that happens to agree)
    let v = cmp(
        r.clone(),
        json!({"expr": "0.94239 z / ((z - 0.60653)(z - 0.13533)(z - 0.9))"}),
    );
    assert_eq!(codes(&v), vec!["order_differs", "poles_differ"], "{v:#}");
    assert_eq!(v["findings"][0]["difference"], 1.0);
    let extra = &v["findings"][1]["roots"][0];
    assert!(extra["reference"].is_null());
    assert!((extra["candidate"]["re"].as_f64().unwrap() - 0.9).abs() < 1e-12);
    // not proper: z^2 over a first-order denominator (and hence also other differences)
    let v = cmp(
        json!({"expr": "0.5/(z - 0.5)", "ts": 1.0}),
        json!({"expr": "0.5 z^2/(z - 0.5)"}),
    );
    assert!(codes(&v).contains(&"not_proper".to_string()), "{v:#}");
    // a continuous delay too short
    let v = cmp(
        json!({"expr": "exp(-1.3*s)/(s+1)"}),
        json!({"expr": "exp(-1.2*s)/(s+1)"}),
    );
    assert_eq!(codes(&v), vec!["delay_differs"]);
    assert!((v["findings"][0]["difference"].as_f64().unwrap() + 0.1).abs() < 1e-12);
}

#[test]
fn cancellation_on_and_off_and_the_tolerance_reported() {
    let g = json!({"expr": "6/((s+1)*(s+4))"});
    let h = json!({"expr": "6*(s+3)/((s+1)*(s+4)*(s+3))"});
    let on = cmp(g.clone(), h.clone());
    assert_eq!(on["equivalent"], true);
    assert_eq!(on["cancel_tolerance"], 1e-6);
    assert_eq!(on["candidate"]["den"].as_array().unwrap().len(), 3);
    let off = cmp_with(json!({"reference": g, "candidate": h, "cancel": false}));
    assert_eq!(off["equivalent"], false);
    assert!(off["cancel_tolerance"].is_null());
    assert_eq!(
        codes(&off),
        vec!["order_differs", "poles_differ", "zeros_differ"]
    );
    // a near cancellation: off by 1e-4, cancelled only with a wider tolerance
    let near = json!({"expr": "6*(s+3.0003)/((s+1)*(s+4)*(s+3))"});
    let narrow = cmp_with(json!({"reference": {"expr": "6/((s+1)*(s+4))"}, "candidate": near}));
    assert_eq!(narrow["equivalent"], false);
    let wide = cmp_with(
        json!({"reference": {"expr": "6/((s+1)*(s+4))"}, "candidate": near, "cancel_tolerance": 1e-3}),
    );
    assert_eq!(wide["equivalent"], true, "{wide:#}");
}

#[test]
fn compare_validation_names_pointers() {
    let bad = |body: Value, field: &str| {
        let e = run(Op::Compare, body.clone()).unwrap_err();
        assert_eq!(e.field.as_deref(), Some(field), "{body}: {e:?}");
        e
    };
    let r = json!({"num": [1.0], "den": [1.0, 1.0]});
    let e = bad(
        json!({"reference": r, "candidate": {"expr": "1/(s+"}}),
        "/candidate/expr",
    );
    assert!(e.message.contains("column"), "{}", e.message);
    bad(
        json!({"reference": r, "candidate": {"den": [1.0]}}),
        "/candidate/num",
    );
    bad(json!({"reference": {}, "candidate": r}), "/reference");
    bad(
        json!({"reference": r, "candidate": r, "tolerance": {"rel": -1}}),
        "/tolerance/rel",
    );
    bad(
        json!({"reference": r, "candidate": r, "tolerance": {"abs": "x"}}),
        "/tolerance/abs",
    );
    bad(
        json!({"reference": r, "candidate": r, "cancel": false, "cancel_tolerance": 1e-3}),
        "/cancel_tolerance",
    );
    bad(
        json!({"reference": r, "candidate": r, "cancel_tolerance": 2.0}),
        "/cancel_tolerance",
    );
    bad(json!({"reference": r}), "/candidate");
    bad(
        json!({"reference": r, "candidate": r, "extra": 1}),
        "/extra",
    );
}

// ---- grade ----

fn grade(body: Value) -> Value {
    run(Op::Grade, body.clone()).unwrap_or_else(|e| panic!("{body}: {e:?}"))
}

fn field<'a>(g: &'a Value, ptr: &str) -> &'a Value {
    g["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["field"] == ptr)
        .unwrap_or_else(|| panic!("no field {ptr} in {g:#}"))
}

#[test]
fn grade_c2d_margins_step_answers() {
    let problem =
        json!({"system": {"expr": "5*exp(-1.3*s)/(s+3)^2"}, "ts": 1.0, "method": "pulse"});
    let g = grade(json!({"op": "c2d", "params": problem, "answer": {
        "system": "z^-1 * 0.42857 (z + 0.021337) / (z - 0.049787)^2", "method": "pulse"}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    assert_eq!(
        (g["correct"].as_u64(), g["total"].as_u64()),
        (Some(2), Some(2))
    );
    let s = field(&g, "/system");
    assert_eq!(s["comparison"]["equivalent"], true);
    assert_eq!(s["reference"]["delay"], 1);
    // the simplified answer: wrong, with the diagnosis
    let g = grade(json!({"op": "c2d", "params": problem, "answer": {
        "system": {"expr": "0.42857 (z + 0.021337) / (z - 0.049787)^2"}}}));
    assert_eq!(g["score"], 0.0);
    let s = field(&g, "/system");
    assert_eq!(s["verdict"], "incorrect");
    assert_eq!(s["comparison"]["findings"][0]["code"], "delay_differs");
    // an answer that does not parse: invalid, with its pointer, and the rest still graded
    let g = grade(json!({"op": "c2d", "params": problem, "answer": {
        "system": {"expr": "0.42857 (z + 0.021337 / (z - 0.049787)^2"}, "method": "pulse"}}));
    assert_eq!(g["score"], 0.5);
    let s = field(&g, "/system");
    assert_eq!(s["verdict"], "invalid");
    assert_eq!(s["error"]["field"], "/answer/system/expr");
    assert!(s["error"]["message"].as_str().unwrap().contains("column"));
    // margins: numbers, null = infinite, booleans; per-field tolerance by name or pointer
    let l = json!({"system": {"num": [25.0], "den": [1.0, 10.0, 10.0, 10.0]}});
    let g = grade(json!({"op": "margins", "params": l, "answer": {
        "gain_margin": 3.6, "phase_margin": 29.0, "stable": true,
        "gain_crossover_frequency": 1.784, "delay_margin": null}}));
    assert_eq!(
        (g["correct"].as_u64(), g["total"].as_u64()),
        (Some(3), Some(5)),
        "{g:#}"
    );
    assert_eq!(field(&g, "/phase_margin")["correct"], false);
    assert_eq!(field(&g, "/delay_margin")["correct"], false);
    let g = grade(json!({"op": "margins", "params": l, "answer": {
        "phase_margin": 29.1, "gain_crossover_frequency": 1.784},
        "tolerance": {"fields": {"phase_margin": {"abs": 0.05}, "/gain_crossover_frequency": {"rel": 1e-2}}}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    assert_eq!(field(&g, "/phase_margin")["tolerance"]["abs"], 0.05);
    // no phase crossover: null must be null
    let pi = json!({"system": {"num": [1.0], "den": [1.0, 1.0]}});
    let g = grade(
        json!({"op": "margins", "params": pi, "answer": {"gain_margin": null, "phase_margin": null}}),
    );
    assert_eq!(field(&g, "/gain_margin")["correct"], true);
    assert_eq!(field(&g, "/phase_margin")["correct"], true);
    let g = grade(json!({"op": "margins", "params": pi, "answer": {"gain_margin": 1e9}}));
    assert_eq!(field(&g, "/gain_margin")["correct"], false);
    // step info fields are fields of their own
    let st = json!({"system": {"num": [1.0], "den": [1.0, 0.8, 1.0]}, "t_final": 20.0, "dt": 0.01});
    let want = run(Op::Step, st.clone()).unwrap();
    let info = &want["info"];
    let g = grade(json!({"op": "step", "params": st, "answer": {"info": {
        "overshoot": info["overshoot"], "settling_time": info["settling_time"].as_f64().unwrap() * 1.1,
        "rise_time": (info["rise_time"].as_f64().unwrap() * 1e4).round() / 1e4}}}));
    assert_eq!(
        (g["correct"].as_u64(), g["total"].as_u64()),
        (Some(2), Some(3)),
        "{g:#}"
    );
    assert_eq!(field(&g, "/info/settling_time")["correct"], false);
    // feedback: the closed loop through compare, poles as a list matched in any order
    let fb = json!({"plant": {"num": [2.0], "den": [1.0, 4.0, 0.0]}, "controller": {"num": [1.0], "den": [1.0]}});
    let want = run(Op::Feedback, fb.clone()).unwrap();
    let mut poles = want["poles"].as_array().unwrap().clone();
    poles.reverse();
    let g = grade(json!({"op": "feedback", "params": fb, "answer": {
        "system": "2/(s^2 + 4 s + 2)", "poles": poles, "stable": true}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
}

#[test]
fn grade_validation_names_pointers() {
    let p = json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": 0.1});
    let bad = |body: Value, field: &str| {
        let e = run(Op::Grade, body.clone()).unwrap_err();
        assert_eq!(e.field.as_deref(), Some(field), "{body}: {e:?}");
    };
    bad(
        json!({"op": "bogus", "params": p, "answer": {"method": "zoh"}}),
        "/op",
    );
    bad(
        json!({"op": "grade", "params": p, "answer": {"method": "zoh"}}),
        "/op",
    );
    bad(
        json!({"op": "c2d", "params": {"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": -1}, "answer": {"method": "zoh"}}),
        "/params/ts",
    );
    bad(
        json!({"op": "c2d", "params": p, "answer": {"sistem": {}}}),
        "/answer/sistem",
    );
    bad(json!({"op": "c2d", "params": p, "answer": {}}), "/answer");
    bad(json!({"op": "c2d", "params": p, "answer": 3}), "/answer");
    bad(
        json!({"op": "c2d", "params": p, "answer": {"method": "zoh"}, "tolerance": {"fields": {"system": {"rel": -1}}}}),
        "/tolerance/fields/system/rel",
    );
    bad(json!({"op": "c2d", "params": p}), "/answer");
}

/// A copy of a fixture's `expect` with the first number of member `key` scaled by 1.01 (if
/// it has a non-zero number).
fn perturbed(expect: &Value, key: &str) -> Option<Value> {
    fn first_number(v: &mut Value) -> bool {
        match v {
            Value::Number(n) => {
                let x = n.as_f64().unwrap();
                if x == 0.0 {
                    return false;
                }
                *v = json!(x * 1.01);
                true
            }
            Value::Array(a) => a.iter_mut().any(first_number),
            Value::Object(o) => {
                // a system: perturb its numerator (never ts or delay)
                if let Some(n) = o.get_mut("num") {
                    return first_number(n);
                }
                o.values_mut().any(first_number)
            }
            _ => false,
        }
    }
    let mut e = expect.clone();
    first_number(e.get_mut(key)?).then_some(e)
}

/// Whether the fixture's tolerance for `key` would accept a 1% change anyway.
fn lenient(tol: &Value, key: &str) -> bool {
    let t = tol["fields"].get(key).unwrap_or(tol);
    t["rel"].as_f64().unwrap_or(0.0) >= 0.01 || t["abs"].as_f64().unwrap_or(0.0) >= 1e-3
}

#[test]
fn every_fixture_expectation_scores_one_and_a_perturbed_field_is_named() {
    let mut failures = Vec::new();
    let gradable: Vec<&str> = pulso::api::grade::GRADABLE
        .iter()
        .map(|o| o.name())
        .collect();
    for case in load_cases() {
        // a case expecting an error has no answer to grade
        if !gradable.contains(&case["op"].as_str().unwrap()) || case.get("expect_error").is_some() {
            continue;
        }
        let id = case["id"].as_str().unwrap().to_string();
        let body = |answer: &Value| json!({"op": case["op"], "params": case["request"], "answer": answer, "tolerance": case["tol"]});
        let g = match run(Op::Grade, body(&case["expect"])) {
            Ok(g) => g,
            Err(e) => {
                failures.push(format!("{id}: {e:?}"));
                continue;
            }
        };
        if g["score"] != 1.0 {
            let wrong: Vec<String> = g["fields"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|f| f["correct"] != true)
                .map(|f| format!("{} {}", f["field"], f["message"]))
                .collect();
            failures.push(format!("{id}: score {} ({})", g["score"], wrong.join("; ")));
            continue;
        }
        for key in case["expect"].as_object().unwrap().keys() {
            // info members are graded one by one: perturb them individually
            let subkeys: Vec<(String, String)> = if key == "info" {
                case["expect"]["info"]
                    .as_object()
                    .unwrap()
                    .keys()
                    .map(|k| (k.clone(), format!("/info/{k}")))
                    .collect()
            } else {
                vec![(key.clone(), format!("/{key}"))]
            };
            for (k, ptr) in subkeys {
                if lenient(&case["tol"], &k) || (key != "info" && lenient(&case["tol"], key)) {
                    continue;
                }
                let answer = if key == "info" {
                    let mut e = case["expect"].clone();
                    match perturbed(&case["expect"]["info"], &k) {
                        Some(info) => e["info"] = info,
                        None => continue,
                    }
                    e
                } else {
                    match perturbed(&case["expect"], key) {
                        Some(e) => e,
                        None => continue,
                    }
                };
                let g = run(Op::Grade, body(&answer)).unwrap();
                let wrong: Vec<&str> = g["fields"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|f| f["correct"] != true)
                    .map(|f| f["field"].as_str().unwrap())
                    .collect();
                // an object member (partial_fractions) is graded by its own members
                let named = wrong.len() == 1
                    && (wrong[0] == ptr || wrong[0].starts_with(&format!("{ptr}/")));
                if g["score"].as_f64().unwrap() >= 1.0 || !named {
                    failures.push(format!(
                        "{id}: {ptr} perturbed by 1%: score {}, wrong fields {wrong:?}",
                        g["score"]
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---- an invariant ----

fn roots_strategy(max: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<C64>> {
    prop::collection::vec((any::<bool>(), lo..hi, 0.2f64..3.0), 1..=max).prop_map(move |specs| {
        let mut out = Vec::new();
        for (pair, a, b) in specs {
            if pair && out.len() + 2 <= max {
                out.push(C64::new(a, b));
                out.push(C64::new(a, -b));
            } else if out.len() < max {
                out.push(C64::new(a, 0.0));
            }
        }
        out
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::cases(64), .. ProptestConfig::default() })]

    /// compare(G, G (s+a)/(s+a)) is equivalent with cancellation and not without.
    #[test]
    fn a_common_factor_cancels_only_with_cancel(
        poles in roots_strategy(6, -4.0, -0.1),
        zeros in roots_strategy(3, -3.0, 3.0),
        k in 0.2f64..5.0,
        a in -5.0f64..5.0,
    ) {
        let zeros: Vec<C64> = zeros.into_iter().take_while(|_| true).collect();
        let zeros = if zeros.len() >= poles.len() { Vec::new() } else { zeros };
        let g = zpk_to_tf(&Zpk::new(zeros.clone(), poles.clone(), k).unwrap(), Timebase::Continuous, 0.0).unwrap();
        let f = Poly::new(vec![1.0, a]);
        let h = pulso::core::system::Tf::new(g.num().mul(&f), g.den().mul(&f), Timebase::Continuous, 0.0).unwrap();
        let on = compare(&g, &h, &CompareOptions::default()).unwrap();
        prop_assert!(on.equivalent, "{:?}", on.findings);
        prop_assert!(on.response.unwrap().max_relative < 1e-6);
        let off = compare(&g, &h, &CompareOptions { cancel_tolerance: None, ..CompareOptions::default() }).unwrap();
        prop_assert!(!off.equivalent);
        prop_assert!(off.findings.iter().any(|f| f.code.code() == "order_differs"));
    }

    /// Roots and gain rounded to 5 significant digits (a factored answer) are a rounding;
    /// one pole (or pair) moved by 5% is not.
    #[test]
    fn rounded_roots_are_a_rounding_and_a_moved_pole_is_not(
        poles in roots_strategy(6, -4.0, -0.1),
        zeros in roots_strategy(3, -3.0, 3.0),
        k in 0.2f64..5.0,
        which in 0usize..6,
    ) {
        let zeros = if zeros.len() >= poles.len() { Vec::new() } else { zeros };
        // a pole and a zero closer than the rounding's resolution can merge into an exact
        // cancellation when rounded: that answer has another order, not a rounding
        prop_assume!(poles.iter().all(|p| zeros.iter().all(|z| (p - z).norm() > 1e-3 * p.norm().max(1.0))));
        let r5 = |x: f64| if x == 0.0 { 0.0 } else {
            let u = 10f64.powi(x.abs().log10().floor() as i32 - 4);
            (x / u).round() * u
        };
        let rc = |v: &[C64]| -> Vec<C64> { v.iter().map(|z| C64::new(r5(z.re), r5(z.im))).collect() };
        let tf = |z: &[C64], p: &[C64], k: f64| zpk_to_tf(&Zpk::new(z.to_vec(), p.to_vec(), k).unwrap(), Timebase::Continuous, 0.0).unwrap();
        let g = tf(&zeros, &poles, k);
        let student = tf(&rc(&zeros), &rc(&poles), r5(k));
        let c = compare(&g, &student, &CompareOptions::default()).unwrap();
        prop_assert!(c.equivalent, "{:?}", c.findings);
        let mut moved = poles.clone();
        let i = which % moved.len();
        moved[i] *= 1.05;
        if moved[i].im != 0.0 {
            // keep the pair conjugate
            let j = if i + 1 < moved.len() && (moved[i + 1] - poles[i].conj()).norm() == 0.0 { i + 1 } else { i - 1 };
            moved[j] = moved[i].conj();
        }
        let wrong = tf(&zeros, &moved, k);
        let c = compare(&g, &wrong, &CompareOptions::default()).unwrap();
        prop_assert!(!c.equivalent);
        prop_assert!(c.findings.iter().any(|f| f.code.code() == "poles_differ"), "{:?}", c.findings);
    }

    /// A zoh discretisation with every coefficient rounded to 5 significant digits (and
    /// scaled by an arbitrary factor) is equivalent at rel 1e-3; one sample of delay less is not.
    #[test]
    fn rounded_coefficients_are_a_rounding(
        poles in roots_strategy(5, -4.0, -0.1),
        k in 0.2f64..5.0,
        t in 0.01f64..1.0,
        scale in -4.0f64..4.0,
    ) {
        let g = zpk_to_tf(&Zpk::new(Vec::new(), poles, k).unwrap(), Timebase::Continuous, 0.0).unwrap();
        let ts = pulso::core::system::SampleTime::new(t).unwrap();
        let gd = pulso::core::discretize::c2d(&g, ts, pulso::core::discretize::Method::Zoh).unwrap().system;
        let round = |p: &Poly| -> Poly {
            Poly::new(p.coeffs().iter().map(|&c| {
                if c == 0.0 { return 0.0; }
                let e = c.abs().log10().floor() as i32 - 4;
                let u = 10f64.powi(e);
                (c / u).round() * u * scale.exp()
            }).collect::<Vec<_>>())
        };
        let student = pulso::core::system::Tf::new(round(gd.num()), round(gd.den()), gd.timebase(), 1.0).unwrap();
        let delayed = gd.with_delay(1.0).unwrap();
        let c = compare(&delayed, &student, &CompareOptions::default()).unwrap();
        prop_assert!(c.equivalent, "{:?} vs {:?}: {:?}", delayed, student, c.findings);
        let c = compare(&delayed, &student.without_delay(), &CompareOptions::default()).unwrap();
        prop_assert!(!c.equivalent);
        prop_assert_eq!(c.findings[0].code.code(), "delay_differs");
    }
}

// ---- the doors ----

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn compare_and_grade_over_http_and_grpc_match_execute() {
    use pulso::grpc::convert::json_to_struct;
    use pulso::grpc::pb;
    use pulso::grpc::pb::analysis_service_client::AnalysisServiceClient;

    let srv = crate::http::spawn(pulso::config::ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let cbody = json!({"reference": {"num": [6.0], "den": [1.0, 5.0, 4.0]},
        "candidate": {"expr": "6/((s+1)*(s+4.1))"}, "tolerance": {"rel": 1e-3}});
    let gbody = json!({"op": "c2d",
        "params": {"system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": 0.5, "method": "pulse"},
        "answer": {"system": "0.94239 z / ((z - 0.60653)(z - 0.13533))", "method": "zoh"},
        "tolerance": {"rel": 1e-3, "fields": {"system": {"rel": 1e-4}}}});
    for (path, op, body) in [
        ("/v1/compare", Op::Compare, &cbody),
        ("/v1/grade", Op::Grade, &gbody),
    ] {
        let r = c
            .post(format!("{base}{path}"))
            .json(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{path}");
        let got: Value = r.json().await.unwrap();
        assert_eq!(got, run(op, body.clone()).unwrap(), "{path}");
    }
    // batch and the openapi document know them
    let r = c.post(format!("{base}/v1/batch")).json(&json!({"requests": [
        {"id": 1, "op": "compare", "params": cbody}, {"id": 2, "op": "grade", "params": gbody},
        {"id": 3, "op": "grade", "params": {"op": "c2d", "params": {}, "answer": {"method": "zoh"}}}]}))
        .send().await.unwrap();
    let b: Value = r.json().await.unwrap();
    assert_eq!(b["results"][0]["result"]["equivalent"], false);
    assert_eq!(b["results"][1]["result"]["score"], 0.5);
    assert_eq!(b["results"][2]["error"]["field"], "/params/params/system");
    let doc: Value = c
        .get(format!("{base}/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(doc["paths"]["/v1/compare"]["post"].is_object());
    assert!(doc["paths"]["/v1/grade"]["post"].is_object());
    let grpc_addr = srv.grpc_addr;
    let mut client = AnalysisServiceClient::connect(format!("http://{grpc_addr}"))
        .await
        .unwrap();
    let want = match execute(
        &Request::from_value(Op::Compare, cbody.clone()).unwrap(),
        &Limits::default(),
    )
    .unwrap()
    {
        Response::Compare(r) => pb::CompareResponse::from(r),
        _ => unreachable!(),
    };
    let got = client
        .compare(pb::CompareRequest {
            reference: Some(pb::System {
                num: vec![6.0],
                den: vec![1.0, 5.0, 4.0],
                ..Default::default()
            }),
            candidate: Some(pb::System {
                expr: Some("6/((s+1)*(s+4.1))".into()),
                ..Default::default()
            }),
            tolerance: Some(pb::Tolerance {
                rel: Some(1e-3),
                abs: None,
            }),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got, want);
    assert_eq!(got.findings[0].code, "poles_differ");
    let want = match execute(
        &Request::from_value(Op::Grade, gbody.clone()).unwrap(),
        &Limits::default(),
    )
    .unwrap()
    {
        Response::Grade(r) => pb::GradeResponse::from(r),
        _ => unreachable!(),
    };
    let got = client
        .grade(pb::GradeRequest {
            op: "c2d".into(),
            params: Some(json_to_struct(gbody["params"].clone()).unwrap()),
            answer: Some(json_to_struct(gbody["answer"].clone()).unwrap()),
            tolerance: Some(pb::GradeTolerance {
                rel: Some(1e-3),
                abs: None,
                fields: [(
                    "system".to_string(),
                    pb::Tolerance {
                        rel: Some(1e-4),
                        abs: None,
                    },
                )]
                .into(),
            }),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got, want);
    assert_eq!(got.score, 0.5);
    // a bad candidate: INVALID_ARGUMENT naming the pointer
    let st = client
        .compare(pb::CompareRequest {
            reference: Some(pb::System {
                num: vec![1.0],
                den: vec![1.0, 1.0],
                ..Default::default()
            }),
            candidate: Some(pb::System {
                expr: Some("1/(s+".into()),
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(st.code(), tonic::Code::InvalidArgument);
    srv.shutdown().await;
}

#[test]
fn grading_lines_through_pulso_batch() {
    let mut input = String::new();
    for (i, ans) in [
        "0.94239 z / ((z - 0.60653)(z - 0.13533))",
        "0.94239 / ((z - 0.60653)(z - 0.13533))",
        "0.94239 z / ((z - 0.60653)(z - 0.13533)",
    ]
    .iter()
    .enumerate()
    {
        let line = json!({"id": i, "op": "grade", "params": {"op": "c2d",
            "params": {"system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": 0.5, "method": "pulse"},
            "answer": {"system": ans}}});
        input.push_str(&line.to_string());
        input.push('\n');
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .arg("batch")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let lines: Vec<Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["result"]["score"], 1.0);
    assert_eq!(lines[1]["result"]["score"], 0.0);
    assert_eq!(
        lines[1]["result"]["fields"][0]["comparison"]["findings"][0]["code"],
        "delay_differs"
    );
    assert_eq!(lines[2]["result"]["fields"][0]["verdict"], "invalid");
}

// ---- grade: simulate, steady_state, loop transfers, difference equations ----

/// The verdict and message of one graded field.
fn verdict<'a>(g: &'a Value, ptr: &str) -> (bool, &'a str) {
    let f = field(g, ptr);
    (
        f["correct"].as_bool().unwrap(),
        f["message"].as_str().unwrap(),
    )
}

fn assert_wrong_saying(g: &Value, ptr: &str, says: &str) {
    let (ok, m) = verdict(g, ptr);
    assert!(!ok, "{ptr} should be wrong: {g:#}");
    assert!(m.contains(says), "{ptr}: '{m}' does not say '{says}'");
}

#[test]
fn grade_steady_state_answers_with_infinite_values_and_classic_slips() {
    // unity loop, P = 10/((s+1)(s+2)): type 0, Kp = 5, e_step = 1/(1 + 5) = 1/6, kv = ka = 0,
    // e_ramp = e_parabola = inf, disturbance Y/W(0) = P/(1 + P)(0) = 5/6
    let p = json!({"plant": {"num": [10.0], "den": [1.0, 3.0, 2.0]}});
    let g = grade(json!({"op": "steady_state", "params": p, "answer": {
        "type": 0, "kp": 5.0, "kv": 0, "ka": 0,
        "errors": {"step": 0.16667, "ramp": "inf", "parabola": null},
        "disturbance": {"step": 0.83333}, "stable": true}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    assert_eq!(g["total"], 9);
    assert_eq!(
        field(&g, "/type")["tolerance"],
        json!({"rel": 0.0, "abs": 0.0})
    );
    // 1/Kp for the step error, a number where the error is infinite, "inf" where it is 0,
    // the disturbance with the wrong sign
    let g = grade(json!({"op": "steady_state", "params": p, "answer": {
        "errors": {"step": 0.2, "parabola": 1e9}, "kv": "infinity",
        "disturbance": {"step": -0.83333}}}));
    assert_eq!(g["score"], 0.0, "{g:#}");
    assert_wrong_saying(
        &g,
        "/errors/step",
        "this is 1/Kp; the step error of a unity negative-feedback loop is 1/(1 + Kp)",
    );
    assert_wrong_saying(
        &g,
        "/errors/parabola",
        "the reference is infinite (null, or \"inf\")",
    );
    assert_wrong_saying(&g, "/errors/parabola", "a loop of type 0 cannot follow");
    assert_wrong_saying(&g, "/kv", "infinite (\"infinity\") instead of 0");
    assert_wrong_saying(&g, "/disturbance/step", "the sign is wrong");
    // type 1, P = 4/(s(s + 2)): Kv = 2; type is exact; a finite Kp; Kv inverted
    let p1 = json!({"plant": {"num": [4.0], "den": [1.0, 2.0, 0.0]}});
    let g = grade(json!({"op": "steady_state", "params": p1, "answer": {
        "type": 1.0005, "kp": 1e6, "kv": 0.5, "errors": {"ramp": 0.5, "step": "∞"}}}));
    assert_eq!(
        (g["correct"].as_u64(), g["total"].as_u64()),
        (Some(1), Some(5)),
        "{g:#}"
    );
    assert_wrong_saying(&g, "/type", "1.0005 instead of 1");
    assert_wrong_saying(&g, "/kp", "1 integrator at the DC point");
    assert_wrong_saying(&g, "/kv", "this is 1/kv");
    assert_wrong_saying(&g, "/errors/step", "infinite");
    // a non-unity loop: H = 2, L = 20/((s+1)(s+2)), Kp = 10, T(0) = 5/11, e_step = 6/11 (not 1/11)
    let ph = json!({"plant": {"num": [10.0], "den": [1.0, 3.0, 2.0]}, "sensor": {"num": [2.0], "den": [1.0]}});
    let g = grade(json!({"op": "steady_state", "params": ph, "answer": {
        "kp": 10, "errors": {"step": 0.090909}}}));
    assert!(verdict(&g, "/kp").0);
    assert_wrong_saying(
        &g,
        "/errors/step",
        "hold for a unity negative-feedback loop only",
    );
    let g = grade(
        json!({"op": "steady_state", "params": ph, "answer": {"errors": {"step": 0.545454}}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    // discrete loop (public case pub-steady-discrete-0001): kv = 3.10588..., T = 0.1;
    // lim (z - 1) L(z) without the 1/T is kv T
    let pd = json!({"plant": {"num": [0.4266761031203942], "den": [1.0, -0.5878696731223465], "ts": 0.1},
        "controller": {"num": [1.5, -1.2], "den": [1.0, -1.0], "ts": 0.1}});
    let g =
        grade(json!({"op": "steady_state", "params": pd, "answer": {"kv": 0.310588, "kp": "inf"}}));
    assert_wrong_saying(&g, "/kv", "this is kv times T = 0.1");
    assert!(verdict(&g, "/kp").0);
    // an unstable hybrid loop (pub-steady-hybrid-0001): every error null, not infinite
    let pu = json!({"plant": {"num": [7.25], "den": [1.0, 2.5, 0.0], "delay": 0.2},
        "controller": {"num": [3.1036, -2.903], "den": [1.0, -1.0], "ts": 0.2}, "hold": "zoh"});
    let g = grade(json!({"op": "steady_state", "params": pu, "answer": {
        "errors": {"step": 0, "ramp": "inf", "parabola": null}, "stable": false, "kp": "inf"}}));
    assert_eq!(
        (g["correct"].as_u64(), g["total"].as_u64()),
        (Some(3), Some(5)),
        "{g:#}"
    );
    assert_wrong_saying(
        &g,
        "/errors/step",
        "the closed loop is unstable, so this steady-state value does not exist",
    );
    assert_wrong_saying(&g, "/errors/ramp", "unstable");
}

#[test]
fn grade_simulate_answers_samples_final_value_and_the_classic_mistakes() {
    // 1/(z - 0.5), T = 0.5, unit sample: y = 0, 1, 0.5, 0.25, ...
    let d = json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.5});
    let imp = json!({"system": d, "input": {"kind": "impulse"}, "t_final": 2.0});
    let g = grade(json!({"op": "simulate", "params": imp, "answer": {
        "samples": [[0.0, 0.0], [0.5, 1.0], [1.0, 0.5], [1.5, 0.25]],
        "u_samples": [[0.0, 1.0], [1.0, 0.0]], "final_value": 0, "stable": true,
        "output_impulse": 0}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    // the unit-area impulse (MATLAB) is 1/T times that
    let g = grade(json!({"op": "simulate", "params": imp, "answer": {
        "samples": [[0.5, 2.0], [1.0, 1.0], [1.5, 0.5]], "u_samples": [[0.0, 2.0]]}}));
    assert_wrong_saying(
        &g,
        "/samples",
        "the response to the unit-area impulse delta[k]/T",
    );
    assert_wrong_saying(&g, "/u_samples", "u(t = 0): 2 instead of 1");
    let mut ua = imp.clone();
    ua["input"]["impulse_scaling"] = json!("unit_area");
    let g = grade(
        json!({"op": "simulate", "params": ua, "answer": {"samples": [[0.5, 1.0], [1.0, 0.5]]}}),
    );
    assert_wrong_saying(&g, "/samples", "the response to the unit sample");
    // a step one sample late: y = 0, 1, 1.5, 1.75 answered as 0, 0, 1, 1.5
    let st = json!({"system": d, "input": {"kind": "step"}, "t_final": 2.0});
    let g = grade(json!({"op": "simulate", "params": st, "answer": {
        "samples": [[0.0, 0.0], [0.5, 0.0], [1.0, 1.0], [1.5, 1.5]], "final_value": 2}}));
    assert_wrong_saying(&g, "/samples", "one sample late");
    assert!(verdict(&g, "/final_value").0);
    // continuous 1/(s+1), step, y(0-) = 2: y = 1 + e^-t; from rest 1 - e^-t; free 2 e^-t
    let c = json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "input": {"kind": "step"},
        "initial": {"output": [2.0]}, "t_final": 2.0, "dt": 0.5});
    let at = |f: &dyn Fn(f64) -> f64| json!([[1.0, f(1.0)], [2.0, f(2.0)]]);
    let g = grade(json!({"op": "simulate", "params": c, "answer": {
        "samples": at(&|t| 1.0 + (-t).exp()), "final_value": 1.0}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    let g = grade(
        json!({"op": "simulate", "params": c, "answer": {"samples": at(&|t| 1.0 - (-t).exp())}}),
    );
    assert_wrong_saying(
        &g,
        "/samples",
        "the response from rest: the initial conditions are left out",
    );
    let g = grade(
        json!({"op": "simulate", "params": c, "answer": {"samples": at(&|t| 2.0 * (-t).exp())}}),
    );
    assert_wrong_saying(
        &g,
        "/samples",
        "the free response to the initial conditions alone",
    );
    // a sample off the grid is named with the nearest grid point
    let g = grade(json!({"op": "simulate", "params": c, "answer": {"samples": [[0.7, 1.5]]}}));
    assert_wrong_saying(
        &g,
        "/samples",
        "t = 0.7 is not on the reference's time grid (nearest 0.5)",
    );
    // final values that do not exist: a sine input, an unstable system
    let sine = json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "input": {"kind": "sine", "frequency": 2.0}});
    let g = grade(
        json!({"op": "simulate", "params": sine, "answer": {"final_value": 0, "stable": true}}),
    );
    assert_wrong_saying(
        &g,
        "/final_value",
        "y(t) has no limit (null): the response keeps moving",
    );
    let g = grade(json!({"op": "simulate", "params": sine, "answer": {"final_value": null}}));
    assert_eq!(g["score"], 1.0);
    let un = json!({"system": {"num": [1.0], "den": [1.0, -1.0]}, "input": {"kind": "step"}});
    let g = grade(
        json!({"op": "simulate", "params": un, "answer": {"final_value": -1, "stable": false}}),
    );
    assert_wrong_saying(&g, "/final_value", "the system is not stable");
    let g = grade(json!({"op": "simulate", "params": un, "answer": {"final_value": "inf"}}));
    assert_wrong_saying(&g, "/final_value", "no limit");
    // a continuous ramp's input samples and a biproper impulse's Dirac weight:
    // (2s + 1)/(s + 1) = 2 - 1/(s + 1), A = 3 -> output_impulse 6, y(t) = -3 e^-t
    let bi = json!({"system": {"num": [2.0, 1.0], "den": [1.0, 1.0]}, "input": {"kind": "impulse", "amplitude": 3.0}, "t_final": 1.0, "dt": 0.5});
    let g = grade(json!({"op": "simulate", "params": bi, "answer": {
        "output_impulse": 6.0, "samples": [[0.5, -3.0 * (-0.5f64).exp()]]}}));
    assert_eq!(g["score"], 1.0, "{g:#}");
    let ramp = json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "input": {"kind": "ramp", "amplitude": 2.0}, "t_final": 2.0, "dt": 0.5});
    let g = grade(
        json!({"op": "simulate", "params": ramp, "answer": {"u_samples": [[1.0, 2.0], [2.0, 4.0]]}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    // answers that cannot be read are invalid, with their pointer
    let g = grade(json!({"op": "simulate", "params": ramp, "answer": {"u_samples": [[1.0]]}}));
    assert_eq!(
        field(&g, "/u_samples")["error"]["field"],
        "/answer/u_samples/0"
    );
}

#[test]
fn grade_feedback_loop_transfers_say_which_transfer_was_answered() {
    // P = 2/(s(s+4)): T = 2/(s^2 + 4s + 2), S = s(s+4)/(s^2 + 4s + 2), L = 2/(s(s+4))
    let p = json!({"plant": {"num": [2.0], "den": [1.0, 4.0, 0.0]}});
    let g = grade(json!({"op": "feedback", "params": p, "answer": {"system": "2/(s*(s+4))"}}));
    assert_wrong_saying(&g, "/system", "the answer is the open loop L = C P H");
    let g =
        grade(json!({"op": "feedback", "params": p, "answer": {"system": "2/(s^2 + 4 s - 2)"}}));
    assert_wrong_saying(&g, "/system", "the loop closed with positive feedback");
    let mut pe = p.clone();
    pe["output"] = json!("e");
    let g = grade(
        json!({"op": "feedback", "params": pe, "answer": {"system": "s (s + 4)/(s^2 + 4 s + 2)"}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    let g =
        grade(json!({"op": "feedback", "params": pe, "answer": {"system": "2/(s^2 + 4 s + 2)"}}));
    assert_wrong_saying(
        &g,
        "/system",
        "the answer is Y/R = C P S (the closed loop T) (input r, output y), not E/R = S",
    );
    // Y/W = P S = 2/(s^2 + 4s + 2) too for C = 1: asked U/W = -C H P S, the answer Y/W
    let mut pw = p.clone();
    pw["input"] = json!("w");
    pw["output"] = json!("u");
    pw["controller"] = json!({"num": [3.0], "den": [1.0]});
    let g =
        grade(json!({"op": "feedback", "params": pw, "answer": {"system": "2/(s^2 + 4 s + 6)"}}));
    assert_wrong_saying(&g, "/system", "(input w, output y), not U/W");
    let g = grade(
        json!({"op": "feedback", "params": pw, "answer": {"system": "-6/(s^2 + 4 s + 6)", "stable": true}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    // w into a hybrid loop is a request error naming the problem's /input
    let h = json!({"plant": {"num": [2.0], "den": [1.0, 4.0, 0.0]}, "controller": {"num": [1.5, -1.2], "den": [1.0, -1.0], "ts": 1.0}, "input": "w"});
    let e = run(
        Op::Grade,
        json!({"op": "feedback", "params": h, "answer": {"stable": true}}),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("/params/input"), "{e:?}");
}

#[test]
fn grade_difference_equations_read_the_text_and_compare_coefficients() {
    // z^-10 (0.07462 z - 0.09162)/(z^2 - 1.571 z + 0.7408), T = 0.1 (docs/CONVENTIONS.md §4b)
    let p = json!({"system": {"num": [0.07462343352233504, -0.09161657903736814],
        "den": [1.0, -1.570886765531387, 0.7408182206817179], "ts": 0.1, "delay": 10}});
    let g = grade(
        json!({"op": "analyze", "params": p, "answer": {"difference_equation": {
        "text": "y[k] = 1.571*y[k-1] - 0.7408*y[k-2] + 0.07462*u[k-11] - 0.09162*u[k-12]",
        "a": [1, -1.5709, 0.74082], "b": [0.074623, -0.091617], "input_delay": 11}}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    assert_eq!(g["total"], 4);
    // the same equation written with every y on the left
    let g = grade(
        json!({"op": "analyze", "params": p, "answer": {"difference_equation": {
        "text": "y(k) - 1.5709 y(k-1) + 0.74082 y(k-2) = 0.074623 u(k-11) - 0.091617 u(k-12)"}}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
    // wrong: the delay one sample short, a's signs flipped, an integer off, a typo
    let g = grade(
        json!({"op": "analyze", "params": p, "answer": {"difference_equation": {
        "text": "y[k] = 1.571*y[k-1] - 0.7408*y[k-2] + 0.07462*u[k-10] - 0.09162*u[k-11]",
        "a": [1, 1.5709, -0.74082], "input_delay": 10}}}),
    );
    assert_eq!(g["score"], 0.0, "{g:#}");
    assert_wrong_saying(
        &g,
        "/difference_equation/text",
        "the coefficient of u[k-10]: 0.07462 instead of 0",
    );
    assert_wrong_saying(
        &g,
        "/difference_equation/text",
        "the input enters 10 samples late in the answer, 11 in the reference",
    );
    assert_wrong_saying(
        &g,
        "/difference_equation/a",
        "the signs of the recursion's right-hand side",
    );
    assert_wrong_saying(&g, "/difference_equation/input_delay", "10 instead of 11");
    let g = grade(
        json!({"op": "analyze", "params": p, "answer": {"difference_equation": {
        "text": "y[k] = 1.571*y[k-1] + 0.7408*y[k-2] + 0.07462*u[k-11] - 0.09162*u[k-12]"}}}),
    );
    assert_wrong_saying(
        &g,
        "/difference_equation/text",
        "the coefficient of y[k-2] (solved for y[k]): 0.7408 instead of -0.740818",
    );
    let g = grade(
        json!({"op": "analyze", "params": p, "answer": {"difference_equation": {"text": "y[k] = 1.571*y[k-1"}}}),
    );
    let f = field(&g, "/difference_equation/text");
    assert_eq!(f["verdict"], "invalid");
    assert_eq!(f["error"]["field"], "/answer/difference_equation/text");
    assert!(
        f["error"]["message"].as_str().unwrap().contains("column"),
        "{f}"
    );
    // a continuous system has none
    let g = grade(
        json!({"op": "analyze", "params": {"system": {"num": [1.0], "den": [1.0, 1.0]}},
        "answer": {"difference_equation": null, "order": 1}}),
    );
    assert_eq!(g["score"], 1.0, "{g:#}");
}
