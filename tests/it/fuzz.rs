//! Fuzzing (proptest-driven): mutated JSON bodies and random expressions thrown at
//! `api::execute`, the batch-line parser and the HTTP router. Nothing may panic and the
//! router may never answer 5xx. `PROPTEST_CASES` bounds the run (CI sets it).

use std::sync::OnceLock;

use proptest::prelude::*;
use pulso::api::batch::run_line;
use pulso::api::{Limits, Op, Request, execute};
use pulso::error::ErrorKind;
use serde_json::{Value, json};

fn fixture_requests() -> &'static Vec<(String, Value)> {
    static REQS: OnceLock<Vec<(String, Value)>> = OnceLock::new();
    REQS.get_or_init(|| {
        crate::fixtures::load_cases()
            .into_iter()
            // cases of operations this build does not know yet are left out
            .filter(|c| Op::from_name(c["op"].as_str().unwrap()).is_some())
            .map(|c| (c["op"].as_str().unwrap().to_string(), c["request"].clone()))
            .collect()
    })
}

/// The default limits with a tenth of the work budget: the fuzz checks that every input
/// ends in an answer or a proper error (never a panic, never Internal), and a request that
/// runs into the budget ends in its 422 ten times sooner in a debug build (the default
/// budget is about a second of release time, tens of seconds in debug).
fn fuzz_limits() -> Limits {
    Limits {
        max_work: Limits::DEFAULT.max_work / 10,
        ..Limits::DEFAULT
    }
}

/// Hostile leaf values.
fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        prop_oneof![
            Just(0.0),
            Just(-0.0),
            Just(1e308),
            Just(-1e308),
            Just(5e-324),
            Just(1e-300),
            Just(-1.0),
            Just(1e12),
            Just(0.5)
        ]
        .prop_map(|v: f64| json!(v)),
        any::<f64>()
            .prop_filter("finite", |v| v.is_finite())
            .prop_map(|v| json!(v)),
        "[a-z0-9_^*/+()\\-. ]{0,24}".prop_map(Value::from),
        Just(json!("NaN")),
        Just(json!([])),
        Just(json!({})),
        Just(json!([1e308, -1e308, 1e308])),
        prop::collection::vec(-1e3f64..1e3, 0..70).prop_map(|v| json!(v)),
    ]
}

/// Replaces the member at a random path of `v` with `new` (or adds / removes one).
fn mutate(v: &mut Value, path: &[usize], new: Value, remove: bool) {
    if path.is_empty() {
        *v = new;
        return;
    }
    match v {
        Value::Object(map) if !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let k = &keys[path[0] % keys.len()];
            if remove && path.len() == 1 {
                map.remove(k);
            } else if let Some(child) = map.get_mut(k) {
                mutate(child, &path[1..], new, remove);
            }
        }
        Value::Array(a) if !a.is_empty() => {
            let i = path[0] % a.len();
            mutate(&mut a[i], &path[1..], new, remove);
        }
        _ => *v = new,
    }
}

fn expr_strategy() -> impl Strategy<Value = String> {
    prop_oneof![
        "[sz0-9+\\-*/^(). e]{0,40}",
        prop::collection::vec(
            prop_oneof![
                Just("s"),
                Just("z"),
                Just("("),
                Just(")"),
                Just("^"),
                Just("-"),
                Just("2"),
                Just("exp(-1.5*s)"),
                Just("*"),
                Just("/"),
                Just("1e308"),
                Just("^-99")
            ],
            0..30
        )
        .prop_map(|v| v.concat()),
        (1usize..3000).prop_map(|n| "(".repeat(n) + "s" + &")".repeat(n)),
        (1usize..200).prop_map(|n| format!("(s+1)^{n}")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::cases(256), .. ProptestConfig::default() })]

    #[test]
    fn mutated_fixture_requests_never_panic(i in 0usize..1000, path in prop::collection::vec(0usize..8, 0..5), new in leaf(), remove in any::<bool>()) {
        let reqs = fixture_requests();
        let (op, body) = &reqs[i % reqs.len()];
        let mut body = body.clone();
        mutate(&mut body, &path, new, remove);
        let op = Op::from_name(op).unwrap();
        if let Ok(r) = Request::from_value(op, body.clone()) {
            let t = std::time::Instant::now();
            let out = execute(&r, &fuzz_limits());
            prop_assert!(t.elapsed().as_secs_f64() < 20.0, "{} s for {}", t.elapsed().as_secs_f64(), body);
            if let Err(e) = out {
                prop_assert!(e.kind != ErrorKind::Internal, "an internal error (a bug) for {}: {}", body, e.message);
            }
        }
    }

    #[test]
    fn random_expressions_never_panic(e in expr_strategy(), ts in prop::option::of(0.01f64..2.0), op in 0usize..6) {
        let mut sys = json!({"expr": e});
        if let Some(t) = ts {
            sys["ts"] = json!(t);
        }
        let body = match Op::ALL[op] {
            Op::C2d => json!({"system": sys, "ts": 0.1, "method": "zoh"}),
            Op::Feedback => json!({"plant": sys}),
            _ => json!({"system": sys}),
        };
        if let Ok(r) = Request::from_value(Op::ALL[op], body.clone()) {
            let t = std::time::Instant::now();
            let out = execute(&r, &fuzz_limits());
            prop_assert!(t.elapsed().as_secs_f64() < 20.0, "{} s for {}", t.elapsed().as_secs_f64(), body);
            if let Err(e) = out {
                prop_assert!(e.kind != ErrorKind::Internal, "an internal error (a bug) for {}: {}", body, e.message);
            }
        }
    }

    #[test]
    fn random_batch_lines_never_panic(line in prop::collection::vec(any::<u8>(), 0..200)) {
        let r = run_line(&line, Some(1), &fuzz_limits());
        prop_assert!(!r.ok || r.result.is_some());
        if let Some(e) = &r.error {
            prop_assert!(e.code != ErrorKind::Internal.code(), "an internal error (a bug): {}", e.message);
        }
    }
}

/// The router: mutated bodies never give a 5xx.
#[test]
fn mutated_bodies_through_the_router_never_5xx() {
    use pulso::http::{AppState, HttpSettings, router};
    use pulso::service::{Service, ServiceConfig};
    use tower::ServiceExt;
    let cases: u32 = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let state = AppState::new(pulso::http::AppParts {
        service: Service::new(&ServiceConfig::default()).unwrap(),
        http: std::sync::Arc::new(HttpSettings::default()),
        metrics: pulso::telemetry::metrics_handle(),
        jobs: None,
        access: Default::default(),
    });
    let app = router(state);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    let strategy = (
        0usize..1000,
        prop::collection::vec(0usize..8, 0..5),
        leaf(),
        any::<bool>(),
        prop::collection::vec(any::<u8>(), 0..40),
    );
    let result = runner.run(&strategy, |(i, path, new, remove, junk)| {
        let reqs = fixture_requests();
        let (op, body) = &reqs[i % reqs.len()];
        let mut body = body.clone();
        mutate(&mut body, &path, new, remove);
        let mut bytes = serde_json::to_vec(&body).unwrap();
        if remove && !junk.is_empty() {
            // a byte-level mutation too
            let at = junk[0] as usize % bytes.len().max(1);
            bytes.splice(at..at, junk.iter().copied());
        }
        let req = axum::http::Request::post(format!("/v1/{op}"))
            .header("content-type", "application/json")
            .body(axum::body::Body::from(bytes))
            .unwrap();
        let status = rt.block_on(app.clone().oneshot(req)).unwrap().status();
        prop_assert!(status.as_u16() < 500, "status {}", status);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}
