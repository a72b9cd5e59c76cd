//! Bad input is rejected with an error that names the field (a JSON pointer) and says what
//! would be accepted.

use pulso::api::batch::run_item;
use pulso::api::{Limits, Op, Request, execute};
use pulso::error::{ApiError, ErrorKind};
use serde_json::{Value, json};

fn run(op: Op, body: Value) -> Result<Value, ApiError> {
    let req = Request::from_value(op, body)?;
    execute(&req, &Limits::default()).map(|r| serde_json::to_value(r).unwrap())
}

#[track_caller]
fn rejects(op: Op, body: Value, field: &str, says: &str) {
    let e = run(op, body).expect_err("must be rejected");
    assert_eq!(e.kind, ErrorKind::InvalidArgument, "{e:?}");
    assert_eq!(e.field.as_deref(), Some(field), "{e:?}");
    assert!(
        e.message.contains(says),
        "message {:?} should mention {says:?}",
        e.message
    );
}

#[test]
fn bad_systems_name_their_field() {
    let c2d = |sys: Value| json!({"system": sys, "ts": 0.1, "method": "zoh"});
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": []})),
        "/system/den",
        "empty",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": [0.0, 0.0]})),
        "/system/den",
        "all zeros",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [], "den": [1.0, 1.0]})),
        "/system/num",
        "empty",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": ["NaN"], "den": [1.0, 1.0]})),
        "/system/num/0",
        "NaN",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": [1.0, "Infinity"]})),
        "/system/den/1",
        "numbers",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": [1.0, 1.0], "delay": -0.5})),
        "/system/delay",
        ">= 0",
    );
    rejects(
        Op::C2d,
        c2d(json!({"expr": "s + z"})),
        "/system/expr",
        "mixes s and z",
    );
    rejects(
        Op::C2d,
        c2d(json!({"expr": "(s+1"})),
        "/system/expr",
        "column",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0]})),
        "/system/den",
        "den is missing",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": [1.0], "zeros": []})),
        "/system",
        "mixes forms",
    );
    rejects(
        Op::C2d,
        c2d(json!({"zeros": [{"re": 1.0, "im": 2.0}], "poles": [], "gain": 1.0})),
        "/system/zeros",
        "conjugate",
    );
    let big: Vec<f64> = vec![1.0; 66];
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0], "den": big})),
        "/system/den",
        "limit of 64",
    );
    rejects(
        Op::C2d,
        c2d(json!({"num": [1.0, 2.0, 3.0], "den": [1.0, 1.0]})),
        "/system",
        "improper",
    );
}

#[test]
fn bad_options_name_their_field() {
    let sys = json!({"num": [1.0], "den": [1.0, 1.0]});
    rejects(Op::C2d, json!({"system": sys, "ts": 0.0}), "/ts", "> 0");
    rejects(Op::C2d, json!({"system": sys, "ts": -1.0}), "/ts", "> 0");
    rejects(
        Op::C2d,
        json!({"system": sys, "ts": 0.1, "method": "euler2"}),
        "/method",
        "unknown method",
    );
    rejects(Op::C2d, json!({"system": sys}), "/ts", "missing field");
    rejects(
        Op::C2d,
        json!({"system": sys, "ts": 0.1, "metod": "zoh"}),
        "/metod",
        "unknown field",
    );
    rejects(
        Op::C2d,
        json!({"system": sys, "ts": 0.1, "method": "zoh", "prewarp_frequency": 3.0}),
        "/prewarp_frequency",
        "tustin only",
    );
    rejects(
        Op::C2d,
        json!({"system": sys, "ts": 0.1, "method": "tustin", "prewarp_frequency": 100.0}),
        "/prewarp_frequency",
        "pi/T",
    );
    let dsys = json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.1, "delay": 1.5});
    rejects(
        Op::Analyze,
        json!({"system": dsys}),
        "/system/delay",
        "whole number",
    );
    let dsys0 = json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.0});
    rejects(Op::Analyze, json!({"system": dsys0}), "/system/ts", "> 0");
    rejects(
        Op::Step,
        json!({"system": sys, "n_points": 1_000_000_000u64}),
        "/n_points",
        "limit",
    );
    rejects(
        Op::Step,
        json!({"system": sys, "t_final": 1e6, "dt": 1e-3}),
        "/dt",
        "limit",
    );
    rejects(
        Op::Step,
        json!({"system": sys, "settling_tolerance": 1.5}),
        "/settling_tolerance",
        "(0, 1)",
    );
    rejects(
        Op::Step,
        json!({"system": sys, "rise_time_limits": [0.9, 0.1]}),
        "/rise_time_limits",
        "lo < hi",
    );
    rejects(
        Op::Frequency,
        json!({"system": sys, "frequencies": []}),
        "/frequencies",
        "empty",
    );
    rejects(
        Op::Frequency,
        json!({"system": sys, "frequencies": [1.0, -2.0]}),
        "/frequencies/1",
        ">= 0",
    );
    rejects(
        Op::Feedback,
        json!({"plant": sys, "sign": 2}),
        "/sign",
        "-1",
    );
    rejects(
        Op::Feedback,
        json!({"plant": sys, "hold": "toh"}),
        "/hold",
        "zoh, foh",
    );
    rejects(
        Op::Feedback,
        json!({"plant": sys, "input": "d"}),
        "/input",
        "accepted: r",
    );
    rejects(
        Op::Feedback,
        json!({"plant": sys, "output": "v"}),
        "/output",
        "accepted: y",
    );
    // a disturbance input in a hybrid loop has no pulse transfer function
    rejects(
        Op::Feedback,
        json!({"plant": sys, "controller": {"num": [2.0], "den": [1.0, -1.0], "ts": 0.1}, "input": "w"}),
        "/input",
        "unsampled",
    );
    rejects(
        Op::SteadyState,
        json!({"plant": sys, "sign": 0.5}),
        "/sign",
        "-1",
    );
    rejects(
        Op::SteadyState,
        json!({"plant": sys, "hold": "toh"}),
        "/hold",
        "zoh, foh",
    );
    rejects(
        Op::SteadyState,
        json!({"plant": {"num": [1.0, 2.0], "den": [1.0, 1.0], "delay": 0.3}}),
        "/plant",
        "strictly proper",
    );
    let delayed = json!({"num": [1.0], "den": [1.0, 1.0], "delay": 0.3});
    rejects(
        Op::Feedback,
        json!({"plant": delayed}),
        "/plant/delay",
        "pade_order",
    );
    let d1 = json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.1});
    let d2 = json!({"num": [1.0], "den": [1.0, -0.5], "ts": 0.2});
    rejects(
        Op::Feedback,
        json!({"plant": d1, "controller": d2}),
        "/plant/ts",
        "sample time",
    );
}

#[test]
fn batch_items_report_pointers_under_params() {
    let r = run_item(
        json!({"id": "a", "op": "c2d", "params": {"system": {"num": [1], "den": []}, "ts": 1}}),
        &Limits::default(),
    );
    assert!(!r.ok);
    let e = r.error.unwrap();
    assert_eq!(e.field.as_deref(), Some("/params/system/den"));
    let r = run_item(
        json!({"id": 7, "op": "nope", "params": {}}),
        &Limits::default(),
    );
    assert_eq!(r.id, json!(7));
    assert_eq!(r.error.unwrap().code, "unimplemented");
}

#[test]
fn expression_errors_carry_the_column() {
    let e = run(Op::Analyze, json!({"system": {"expr": "(s+1)/(s+2"}})).unwrap_err();
    assert!(
        e.message.contains("expected ')'") && e.message.contains("column 11"),
        "{}",
        e.message
    );
}
