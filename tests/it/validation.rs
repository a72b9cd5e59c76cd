//! Bad input is rejected with an error that names the field (a JSON pointer) and says what
//! would be accepted.

use pulso::api::batch::{run_item, run_line};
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
    rejects(
        Op::C2d,
        json!({"system": sys}),
        "/ts",
        "ts is missing; give the sample time in seconds, a number > 0",
    );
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
    // a hybrid loop turns the plant's delay into whole samples of the controller's T:
    // 0.5 s of a T of 1e-210 s is far beyond any delay limit (it was a capacity-overflow
    // panic, found by the router fuzz)
    let plant = json!({"num": [2.5], "den": [1.0, 2.875, 0.0], "delay": 0.5});
    for op in [Op::Feedback, Op::SteadyState] {
        rejects(
            op,
            json!({"plant": plant, "controller": {"num": [1.468, -1.05], "den": [1.0, -0.01], "ts": 1.8562585321682438e-210}}),
            "/plant/delay",
            "max_delay_samples",
        );
    }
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

/// Issue 20 item 1: a polynomial given as text says which array to send, or the expr form.
#[test]
fn text_coefficients_say_what_to_send() {
    rejects(
        Op::C2d,
        json!({"system": {"num": [1], "den": "s^2+3s+2"}, "ts": 0.1}),
        "/system/den",
        r#"send "den": [1, 3, 2] for "s^2+3s+2""#,
    );
    rejects(
        Op::Margins,
        json!({"system": {"num": "10*(s+1)", "den": [1, 0, 0]}}),
        "/system/num",
        r#""num": [10, 10]"#,
    );
    let e = run(
        Op::C2d,
        json!({"system": {"num": [1], "den": "s^2+3s+2"}, "ts": 0.1}),
    )
    .unwrap_err();
    assert!(
        e.message.contains(r#""system": {"expr": "1/(s^2+3s+2)"}"#),
        "{}",
        e.message
    );
    // the same in a batch line, under /params
    let r = run_item(
        json!({"id": 1, "op": "step", "params": {"system": {"num": [1], "den": "s+1"}}}),
        &Limits::default(),
    );
    let e = r.error.unwrap();
    assert_eq!(e.field.as_deref(), Some("/params/system/den"));
    assert!(e.message.contains("[1, 1]"), "{}", e.message);
}

/// Issue 20 item 2: a bare string is an expression wherever a system is taken, with the
/// same answer as `{"expr": ...}`; other types name the forms, not an internal type.
#[test]
fn a_bare_string_is_a_system_everywhere() {
    let e = "5/(s+3)^2";
    let o = json!({"expr": e});
    let cases = [
        (
            Op::C2d,
            json!({"system": e, "ts": 0.1}),
            json!({"system": o, "ts": 0.1}),
        ),
        (Op::Margins, json!({"system": e}), json!({"system": o})),
        (Op::Step, json!({"system": e}), json!({"system": o})),
        (Op::Analyze, json!({"system": e}), json!({"system": o})),
        (
            Op::Frequency,
            json!({"system": e, "frequencies": [1.0]}),
            json!({"system": o, "frequencies": [1.0]}),
        ),
        (
            Op::Feedback,
            json!({"plant": e, "controller": "2"}),
            json!({"plant": o, "controller": {"expr": "2"}}),
        ),
        (
            Op::Compare,
            json!({"reference": e, "candidate": "5/(s^2+6*s+9)"}),
            json!({"reference": o, "candidate": {"expr": "5/(s^2+6*s+9)"}}),
        ),
    ];
    for (op, bare, object) in cases {
        let a = run(op, bare.clone()).unwrap_or_else(|e| panic!("{bare}: {e:?}"));
        let b = run(op, object).unwrap();
        assert_eq!(a, b, "{bare}");
    }
    let e = run(Op::Step, json!({"system": 5})).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("/system"));
    assert!(
        e.message.contains("an expression string such as") && !e.message.contains("SystemSpec"),
        "{}",
        e.message
    );
}

/// Issue 20 item 3: c2d of a discrete system says first that c2d needs G(s).
#[test]
fn c2d_of_a_discrete_system_says_it_needs_g_of_s() {
    for sys in [
        json!({"expr": "1/(z-0.5)"}),
        json!({"expr": "1/(z-0.5)", "ts": 0.1}),
        json!("1/(z-0.5)"),
    ] {
        rejects(
            Op::C2d,
            json!({"system": sys, "ts": 0.1}),
            "/system/expr",
            "c2d takes a continuous system G(s), but this expression is in z",
        );
    }
    rejects(
        Op::C2d,
        json!({"system": {"num": [1], "den": [1, -0.5], "ts": 0.1}, "ts": 0.1}),
        "/system/ts",
        "c2d takes a continuous system G(s): leave /system/ts out; the sample time goes in /ts",
    );
    rejects(
        Op::C2d,
        json!({"system": {"expr": "1/(s+1)", "ts": 0.1}, "ts": 0.1}),
        "/system/ts",
        "c2d takes a continuous system G(s)",
    );
    // elsewhere a z expression without ts still asks for the sample time
    rejects(
        Op::Analyze,
        json!({"system": {"expr": "1/(z-0.5)"}}),
        "/system/ts",
        "ts is missing",
    );
}

/// Issue 20 item 6: an id-less error result of `pulso batch` / the NDJSON stream names
/// its input line.
#[test]
fn unreadable_lines_name_their_line() {
    let limits = Limits::default();
    let r = run_line(b"{not json", Some(17), &limits);
    assert_eq!(r.id, Value::Null);
    let e = r.error.unwrap();
    assert_eq!(e.line, Some(17));
    assert!(
        e.message
            .starts_with("line 17: the line is not valid JSON: ")
            && e.message.ends_with("at column 2"),
        "{}",
        e.message
    );
    // a JSON line that is not an item, and an item without an id
    let e = run_line(b"[1, 2]", Some(3), &limits).error.unwrap();
    assert_eq!(e.line, Some(3));
    let e = run_line(br#"{"op": "nope"}"#, Some(4), &limits)
        .error
        .unwrap();
    assert_eq!(e.line, Some(4));
    assert!(e.message.starts_with("line 4: unknown op"), "{}", e.message);
    // with an id the result is found by it: no line member, the message unchanged
    let r = run_line(br#"{"id": "a", "op": "nope"}"#, Some(5), &limits);
    let e = r.error.unwrap();
    assert_eq!(e.line, None);
    assert!(e.message.starts_with("unknown op"), "{}", e.message);
    let v =
        serde_json::to_value(run_line(br#"{"id": "a", "op": "nope"}"#, Some(5), &limits)).unwrap();
    assert!(v["error"].get("line").is_none(), "{v}");
    // without a line number (a job's stored item) nothing is added
    let e = run_line(b"{not json", None, &limits).error.unwrap();
    assert_eq!(e.line, None);
    assert!(
        e.message.starts_with("the line is not valid JSON"),
        "{}",
        e.message
    );
}

fn codes(v: &Value) -> Vec<String> {
    v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["code"].as_str().unwrap().to_string())
        .collect()
}

fn warning<'a>(v: &'a Value, code: &str) -> &'a str {
    v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["code"] == code)
        .unwrap_or_else(|| panic!("no {code} in {v}"))["message"]
        .as_str()
        .unwrap()
}

/// Issue 20 item 8: a sample time in milliseconds, far beyond the time constants, is
/// named with what was probably meant, in c2d and in a hybrid loop; underflowing
/// coefficients are named; a plausible one warns of nothing.
#[test]
fn implausible_sample_times_warn() {
    let g = json!({"num": [1], "den": [1, 3, 2]});
    let v = run(Op::C2d, json!({"system": g, "ts": 100})).unwrap();
    let m = warning(&v, "sample_time_long");
    assert!(m.contains("did you mean ts: 0.1 (100 ms)?"), "{m}");
    assert!(
        m.contains("100 times the slowest time constant of the system (1 s)"),
        "{m}"
    );
    assert!(warning(&v, "coefficients_underflow").contains("1.86e-44"));
    let v = run(Op::C2d, json!({"system": g, "ts": 1e-7})).unwrap();
    assert!(warning(&v, "sample_time_short").contains("within 2e-7 of z = 1"));
    let v = run(Op::C2d, json!({"system": g, "ts": 0.1})).unwrap();
    assert!(codes(&v).is_empty(), "{v}");
    // a hybrid loop discretises the plant behind the hold at the controller's ts
    let v = run(
        Op::Feedback,
        json!({"plant": g, "controller": {"num": [1], "den": [1], "ts": 100}}),
    )
    .unwrap();
    assert!(warning(&v, "sample_time_long").contains("did you mean ts: 0.1 (100 ms)?"));
    let v = run(
        Op::Feedback,
        json!({"plant": g, "controller": {"num": [1], "den": [1], "ts": 0.1}}),
    )
    .unwrap();
    assert!(codes(&v).is_empty(), "{v}");
}

/// Issue 20 item 9: warning numbers without float noise, and plurals that agree.
#[test]
fn warnings_read_for_people() {
    let v = run(
        Op::C2d,
        json!({"system": {"num": [1], "den": [1, 1], "delay": 1.3}, "ts": 1, "method": "tustin"}),
    )
    .unwrap();
    let m = warning(&v, "delay_rounded");
    assert!(m.contains("(1.3 samples)"), "{m}");
    assert!(
        m.contains("rounded to 1 sample (1 s, 0.3 s shorter)"),
        "{m}"
    );
    assert!(!m.contains("0000000"), "{m}");
    let v = run(
        Op::Feedback,
        json!({"plant": "(s+1)/((s+1)*(s+2))", "minreal": true}),
    )
    .unwrap();
    let m = warning(&v, "minreal_cancelled");
    assert!(
        m.starts_with("minreal cancelled 1 pole/zero pair within relative tolerance 1.49012e-8"),
        "{m}"
    );
}

/// Issue 20 items 4, 5, 7 over the doors: one sample-time message from JSON and gRPC; a
/// 405 problem that says 405; the gRPC message carries the pointer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn door_messages_match() {
    use pulso::grpc::pb;
    use pulso::grpc::pb::analysis_service_client::AnalysisServiceClient;
    let srv = crate::http::spawn(pulso::config::ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();

    // 405 with a matching body and Allow
    let r = c.get(format!("{base}/v1/c2d")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(r.headers()["allow"], "POST");
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["status"], 405, "{p}");
    assert_eq!(p["title"], "Method Not Allowed", "{p}");
    assert_eq!(p["code"], "method_not_allowed", "{p}");
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("does not accept GET"),
        "{p}"
    );
    let r = c.delete(format!("{base}/v1/batch")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["code"], "method_not_allowed", "{p}");

    // a missing ts over HTTP and an unset (0) ts over gRPC say the same
    let sys = json!({"num": [1.0], "den": [1.0, 1.0]});
    let r = c
        .post(format!("{base}/v1/c2d"))
        .json(&json!({"system": sys}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let http: Value = r.json().await.unwrap();
    assert_eq!(http["field"], "/ts");
    let accepted = "give the sample time in seconds, a number > 0 (e.g. \"ts\": 0.1)";
    assert!(
        http["detail"].as_str().unwrap().ends_with(accepted),
        "{http}"
    );
    let mut g = AnalysisServiceClient::connect(format!("http://{}", srv.grpc_addr))
        .await
        .unwrap();
    let status = g
        .c2d(pb::C2dRequest {
            system: Some(pb::System {
                num: vec![1.0],
                den: vec![1.0, 1.0],
                ..Default::default()
            }),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert_eq!(
        status.message(),
        format!("/ts: ts is missing or 0; {accepted}")
    );
    // a nested pointer leads the gRPC message
    let status = g
        .margins(pb::MarginsRequest {
            system: Some(pb::System {
                num: vec![1.0],
                den: vec![],
                ..Default::default()
            }),
        })
        .await
        .unwrap_err();
    assert!(
        status.message().starts_with("/system/"),
        "{}",
        status.message()
    );
    srv.shutdown().await;
}
