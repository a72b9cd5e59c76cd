//! The HTTP door over real loopback sockets (servers bound to 127.0.0.1:0).

use std::time::Duration;

use pulso::config::ServeArgs;
use pulso::server::{Running, start};
use serde_json::{Value, json};

use crate::compare::check_case;
use crate::fixtures::load_cases;

pub async fn spawn(args: ServeArgs) -> Running {
    start(&args).await.expect("server starts")
}

pub fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap()
}

async fn post(
    c: &reqwest::Client,
    base: &str,
    path: &str,
    body: &Value,
) -> (u16, reqwest::header::HeaderMap, Value) {
    let r = c
        .post(format!("{base}{path}"))
        .json(body)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    let headers = r.headers().clone();
    let v = r.json::<Value>().await.unwrap_or(Value::Null);
    (status, headers, v)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_public_fixture_over_http() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let mut failures = Vec::new();
    let cases = load_cases();
    for case in &cases {
        let op = case["op"].as_str().unwrap();
        let (status, _, body) = post(&c, &base, &format!("/v1/{op}"), &case["request"]).await;
        if case.get("expect_error").is_some() {
            let errs = if (400..500).contains(&status) {
                crate::compare::check_error(
                    case,
                    body["code"].as_str().unwrap_or(""),
                    body["field"].as_str(),
                )
            } else {
                vec![format!("expected a 4xx, got HTTP {status} {body}")]
            };
            if !errs.is_empty() {
                failures.push(format!("{}: {}", case["id"], errs.join("; ")));
            }
            continue;
        }
        if status != 200 {
            failures.push(format!("{}: HTTP {status} {body}", case["id"]));
            continue;
        }
        let errs = check_case(case, &body);
        if !errs.is_empty() {
            failures.push(format!("{}: {}", case["id"], errs.join("; ")));
        }
    }
    srv.shutdown().await;
    assert!(
        failures.is_empty(),
        "{} of {} failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_endpoint_answers() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let g = json!({"num": [25.0], "den": [1.0, 10.0, 10.0, 10.0]});
    for (path, body, key) in [
        (
            "/v1/c2d",
            json!({"system": g, "ts": 0.1, "method": "tustin"}),
            "system",
        ),
        ("/v1/feedback", json!({"plant": g}), "poles"),
        ("/v1/margins", json!({"system": g}), "gain_margin"),
        (
            "/v1/step",
            json!({"system": g, "t_final": 10.0, "n_points": 101}),
            "info",
        ),
        ("/v1/analyze", json!({"system": g}), "modes"),
        (
            "/v1/frequency",
            json!({"system": g, "n_points": 50}),
            "phase",
        ),
    ] {
        let (status, headers, v) = post(&c, &base, path, &body).await;
        assert_eq!(status, 200, "{path}: {v}");
        assert!(v.get(key).is_some(), "{path}: no {key} in {v}");
        assert!(
            v.get("conventions").is_some_and(Value::is_object),
            "{path}: no conventions"
        );
        assert!(headers.contains_key("x-request-id"));
    }
    // margins of the MATLAB example
    let (_, _, m) = post(&c, &base, "/v1/margins", &json!({"system": g})).await;
    assert!((m["gain_margin"].as_f64().unwrap() - 3.6).abs() < 1e-12);
    // batch: results in order, a failing item does not fail the batch
    let (status, _, b) = post(
        &c,
        &base,
        "/v1/batch",
        &json!({"requests": [
            {"id": "a", "op": "c2d", "params": {"system": g, "ts": 0.1}},
            {"id": "b", "op": "c2d", "params": {"system": g, "ts": -1}},
            {"id": "c", "op": "margins", "params": {"system": g}},
        ]}),
    )
    .await;
    assert_eq!(status, 200);
    let r = b["results"].as_array().unwrap();
    assert_eq!(r.len(), 3);
    assert_eq!(
        (r[0]["id"].as_str(), r[0]["ok"].as_bool()),
        (Some("a"), Some(true))
    );
    assert_eq!(r[1]["error"]["field"], "/params/ts");
    assert_eq!(r[2]["result"]["stable"], true);
    for path in ["/healthz", "/readyz", "/openapi.json"] {
        let r = c.get(format!("{base}{path}")).send().await.unwrap();
        assert_eq!(r.status(), 200, "{path}");
    }
    let doc: Value = c
        .get(format!("{base}/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(doc["paths"]["/v1/c2d"]["post"].is_object());
    srv.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_inputs_get_problems_and_the_server_keeps_serving() {
    let mut args = ServeArgs::ephemeral();
    args.max_body_bytes = 64 * 1024;
    let srv = spawn(args).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let sys = json!({"num": [1.0], "den": [1.0, 1.0]});
    let big_den: Vec<f64> = vec![1.0; 100];
    let cases: Vec<(&str, String, Option<&str>, u16, &str)> = vec![
        (
            "/v1/c2d",
            "{not json".into(),
            Some("application/json"),
            400,
            "",
        ),
        (
            "/v1/c2d",
            json!({"system": sys, "ts": "0.1"}).to_string(),
            None,
            400,
            "/ts",
        ),
        (
            "/v1/c2d",
            json!({"system": {"num": ["NaN"], "den": [1.0]}, "ts": 0.1}).to_string(),
            None,
            400,
            "/system/num/0",
        ),
        (
            "/v1/c2d",
            json!({"system": {"num": [1.0], "den": []}, "ts": 0.1}).to_string(),
            None,
            400,
            "/system/den",
        ),
        (
            "/v1/c2d",
            json!({"system": sys, "ts": 0.1, "method": "warp"}).to_string(),
            None,
            400,
            "/method",
        ),
        (
            "/v1/c2d",
            json!({"system": {"num": [1.0], "den": big_den}, "ts": 0.1}).to_string(),
            None,
            400,
            "/system/den",
        ),
        (
            "/v1/step",
            json!({"system": sys, "n_points": 10_000_000_000u64}).to_string(),
            None,
            400,
            "/n_points",
        ),
        (
            "/v1/c2d",
            json!({"system": sys, "ts": 0.0}).to_string(),
            None,
            400,
            "/ts",
        ),
        (
            "/v1/c2d",
            json!({"system": {"num": [1.0], "den": [1.0, 1.0], "delay": -1.0}, "ts": 0.1})
                .to_string(),
            None,
            400,
            "/system/delay",
        ),
        (
            "/v1/c2d",
            json!({"system": sys, "ts": 0.1}).to_string(),
            Some("text/plain"),
            415,
            "",
        ),
        (
            "/v1/c2d",
            format!(
                "{{\"system\": {{\"expr\": \"{}\"}}, \"ts\": 0.1}}",
                "s+".repeat(40_000)
            ),
            None,
            413,
            "",
        ),
    ];
    for (path, body, ct, want, field) in cases {
        let mut rb = c.post(format!("{base}{path}")).body(body.clone());
        rb = rb.header("content-type", ct.unwrap_or("application/json"));
        let r = rb.send().await.unwrap();
        let status = r.status().as_u16();
        assert_eq!(
            r.headers().get("content-type").unwrap(),
            "application/problem+json",
            "{body:.80}"
        );
        let v: Value = r.json().await.unwrap();
        assert_eq!(status, want, "{body:.80}: {v}");
        assert!(v["code"].is_string() && v["detail"].is_string(), "{v}");
        if !field.is_empty() {
            assert_eq!(v["field"], field, "{body:.80}: {v}");
        }
    }
    let r = c.get(format!("{base}/nope")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(
        r.headers().get("content-type").unwrap(),
        "application/problem+json"
    );
    let r = c.get(format!("{base}/v1/c2d")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    // still serving
    let (status, _, _) = post(&c, &base, "/v1/c2d", &json!({"system": sys, "ts": 0.1})).await;
    assert_eq!(status, 200);
    srv.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn request_ids_are_echoed_and_metrics_count() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let r = c
        .post(format!("{base}/v1/analyze"))
        .header("x-request-id", "grader-42")
        .header(
            "traceparent",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01",
        )
        .json(&json!({"system": {"expr": "1/(s+1)"}}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers().get("x-request-id").unwrap(), "grader-42");
    let tp = r
        .headers()
        .get("traceparent")
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(
        tp.starts_with("00-4bf92f3577b34da6a3ce929d0e0e4736-") && tp.ends_with("-01"),
        "{tp}"
    );
    let r = c
        .post(format!("{base}/v1/analyze"))
        .json(&json!({"system": {"expr": "1/(s+1)"}}))
        .send()
        .await
        .unwrap();
    assert_eq!(
        r.headers().get("x-request-id").unwrap().len(),
        36,
        "a generated UUID"
    );
    let text = c
        .get(format!("{base}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        text.contains("http_requests_total{route=\"/v1/analyze\",status=\"200\"}"),
        "{text}"
    );
    assert!(text.contains("http_request_duration_seconds_bucket{route=\"/v1/analyze\""));
    assert!(text.contains("pulso_operations_total{op=\"analyze\",outcome=\"ok\"}"));
    srv.shutdown().await;
}

/// `/v1/echo` answers the very bytes it received (spacing, number spellings and escapes
/// kept) once they parse as JSON; a body that does not parse, or is not JSON by its media
/// type, gets a problem instead.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn echo_answers_the_received_json_unchanged() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let bodies = [
        r#"{"system":{"num":[1,-2],"den":[1,3,20]},"ts":0.1,"method":"zoh"}"#,
        " {\"a\" : [1e2, -0.0, 1.50, 12345678901234567890],\n \"b\": \"caf\\u00e9 é\", \"c\": null} ",
        "[]",
        "\"just a string\"",
    ];
    for body in bodies {
        let r = c
            .post(format!("{base}/v1/echo"))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status().as_u16(), 200, "{body}");
        assert_eq!(
            r.headers().get("content-type").unwrap(),
            "application/json",
            "{body}"
        );
        assert_eq!(r.headers().get("x-request-id").unwrap().len(), 36);
        assert_eq!(r.bytes().await.unwrap().as_ref(), body.as_bytes());
    }
    for (body, media, status) in [
        ("{\"a\": 1", "application/json", 400),
        ("{\"a\": 1} trailing", "application/json", 400),
        ("{\"a\": 1}", "text/plain", 415),
    ] {
        let r = c
            .post(format!("{base}/v1/echo"))
            .header("content-type", media)
            .body(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status().as_u16(), status, "{body} as {media}");
        assert_eq!(
            r.headers().get("content-type").unwrap(),
            "application/problem+json",
            "{body}"
        );
    }
    srv.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graceful_shutdown_finishes_an_in_flight_request() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    // a batch that takes a while in a debug build
    let item = json!({"op": "step", "params": {"system": {"num": [8, 18, 32], "den": [1, 6, 14, 24]}, "t_final": 8.0, "n_points": 20000}});
    let items: Vec<Value> = (0..40).map(|_| item.clone()).collect();
    let slow = {
        let c = c.clone();
        let base = base.clone();
        tokio::spawn(async move {
            c.post(format!("{base}/v1/batch"))
                .json(&json!({"requests": items}))
                .send()
                .await
        })
    };
    tokio::time::sleep(Duration::from_millis(150)).await;
    let ready = c
        .get(format!("{base}/readyz"))
        .send()
        .await
        .unwrap()
        .status();
    assert_eq!(ready, 200);
    let stop = tokio::spawn(srv.shutdown());
    let r = slow
        .await
        .unwrap()
        .expect("the in-flight request completes");
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["results"].as_array().unwrap().len(), 40);
    stop.await.unwrap();
    // and the listener is gone
    assert!(c.get(format!("{base}/healthz")).send().await.is_err());
}

async fn boom() -> &'static str {
    panic!("boom")
}

#[tokio::test]
async fn a_panicking_handler_becomes_a_500_problem() {
    use tower::ServiceExt;
    let app = axum::Router::new()
        .route("/boom", axum::routing::get(boom))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(
            pulso::http::panic_response,
        ));
    let r = app
        .oneshot(
            axum::http::Request::get("/boom")
                .body(axum::body::Body::empty())
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(r.status(), 500);
    assert_eq!(
        r.headers().get("content-type").unwrap(),
        "application/problem+json"
    );
}
