//! The gRPC door end to end: `grpc::serve` on 127.0.0.1:0, a tonic client calling every
//! AnalysisService RPC, and the answers checked against `api::execute` on the same input;
//! errors with their BadRequest field violation, request ids, health and reflection.

use std::net::SocketAddr;

use pulso::api::batch::run_item;
use pulso::api::{Limits, Op, Request, Response, execute};
use pulso::grpc::convert::{json_to_struct, json_to_value, struct_to_json, value_to_json};
use pulso::grpc::pb;
use pulso::grpc::pb::analysis_service_client::AnalysisServiceClient;
use pulso::service::{Service, ServiceConfig};
use serde_json::{Value, json};
use tokio::sync::oneshot;
use tonic::transport::Channel;
use tonic_types::StatusExt;

use crate::fixtures::load_cases;

/// A server on an ephemeral loopback port, stopped by [`TestServer::stop`].
struct TestServer {
    addr: SocketAddr,
    service: Service,
    health: tonic_health::server::HealthReporter,
    shutdown: oneshot::Sender<()>,
    handle: tokio::task::JoinHandle<Result<(), tonic::transport::Error>>,
}

impl TestServer {
    async fn start() -> TestServer {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let service = Service::new(&ServiceConfig::default()).unwrap();
        let health = tonic_health::server::HealthReporter::new();
        let (shutdown, rx) = oneshot::channel::<()>();
        let handle = tokio::spawn(pulso::grpc::serve_with_health(
            listener,
            service.clone(),
            None,
            Default::default(),
            health.clone(),
            async move {
                let _ = rx.await;
            },
        ));
        TestServer {
            addr,
            service,
            health,
            shutdown,
            handle,
        }
    }

    async fn channel(&self) -> Channel {
        Channel::from_shared(format!("http://{}", self.addr))
            .unwrap()
            .connect()
            .await
            .unwrap()
    }

    async fn client(&self) -> AnalysisServiceClient<Channel> {
        AnalysisServiceClient::new(self.channel().await)
    }

    async fn stop(self) {
        let _ = self.shutdown.send(());
        self.handle.await.unwrap().unwrap();
    }
}

// ---- JSON bodies to request messages (what json_format.ParseDict does in Python) ----

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().map(|x| x.as_f64().unwrap()).collect())
        .unwrap_or_default()
}

fn complexes(v: &Value) -> Vec<pb::Complex> {
    v.as_array()
        .map(|a| {
            a.iter()
                .map(|z| pb::Complex {
                    re: z["re"].as_f64().unwrap_or(0.0),
                    im: z["im"].as_f64().unwrap_or(0.0),
                })
                .collect()
        })
        .unwrap_or_default()
}

fn rows(v: &Value) -> Vec<pb::Row> {
    match v {
        Value::Array(a) if a.iter().all(Value::is_array) => {
            a.iter().map(|r| pb::Row { values: f64s(r) }).collect()
        }
        Value::Array(a) => a
            .iter()
            .map(|x| pb::Row {
                values: vec![x.as_f64().unwrap()],
            })
            .collect(),
        Value::Number(n) => vec![pb::Row {
            values: vec![n.as_f64().unwrap()],
        }],
        _ => Vec::new(),
    }
}

fn system(v: &Value) -> Option<pb::System> {
    if v.is_null() {
        return None;
    }
    Some(pb::System {
        num: f64s(&v["num"]),
        den: f64s(&v["den"]),
        zeros: complexes(&v["zeros"]),
        poles: complexes(&v["poles"]),
        gain: v["gain"].as_f64(),
        a: rows(&v["a"]),
        b: rows(&v["b"]),
        c: rows(&v["c"]),
        d: rows(&v["d"]),
        expr: v["expr"].as_str().map(str::to_owned),
        ts: v["ts"].as_f64(),
        delay: v["delay"].as_f64(),
        display: v["display"].as_str().map(str::to_owned),
    })
}

fn string(v: &Value) -> Option<String> {
    v.as_str().map(str::to_owned)
}

/// Calls the RPC of `op` with the JSON body `body`, and runs `api::execute` on the same
/// body; asserts both answers are the same message.
async fn call_and_compare(
    client: &mut AnalysisServiceClient<Channel>,
    op: Op,
    body: &Value,
) -> Result<(), String> {
    let limits = Limits::default();
    let expected = Request::from_value(op, body.clone())
        .and_then(|r| execute(&r, &limits))
        .map_err(|e| format!("execute failed: {e:?}"))?;
    let b = body;
    let mismatch = || format!("{} answers differ", op.name());
    match (op, expected) {
        (Op::C2d, Response::C2d(e)) => {
            let got = client
                .c2d(pb::C2dRequest {
                    system: system(&b["system"]),
                    ts: b["ts"].as_f64().unwrap_or(0.0),
                    method: string(&b["method"]),
                    prewarp_frequency: b["prewarp_frequency"].as_f64(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::C2dResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Feedback, Response::Feedback(e)) => {
            let got = client
                .feedback(pb::FeedbackRequest {
                    plant: system(&b["plant"]),
                    controller: system(&b["controller"]),
                    sensor: system(&b["sensor"]),
                    sign: b["sign"].as_f64(),
                    hold: string(&b["hold"]),
                    pade_order: b["pade_order"].as_u64().map(|n| n as u32),
                    minreal: b["minreal"].as_bool(),
                    minreal_tolerance: b["minreal_tolerance"].as_f64(),
                    input: string(&b["input"]),
                    output: string(&b["output"]),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::FeedbackResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Margins, Response::Margins(e)) => {
            let got = client
                .margins(pb::MarginsRequest {
                    system: system(&b["system"]),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::MarginsResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Step, Response::Step(e)) => {
            let got = client
                .step(pb::StepRequest {
                    system: system(&b["system"]),
                    t_final: b["t_final"].as_f64(),
                    dt: b["dt"].as_f64(),
                    n_points: b["n_points"].as_u64(),
                    settling_tolerance: b["settling_tolerance"].as_f64(),
                    rise_time_limits: f64s(&b["rise_time_limits"]),
                    amplitude: b["amplitude"].as_f64(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::StepResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Analyze, Response::Analyze(e)) => {
            let got = client
                .analyze(pb::AnalyzeRequest {
                    system: system(&b["system"]),
                    n_samples: b["n_samples"].as_u64(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::AnalyzeResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Frequency, Response::Frequency(e)) => {
            let got = client
                .frequency(pb::FrequencyRequest {
                    system: system(&b["system"]),
                    frequencies: f64s(&b["frequencies"]),
                    w_min: b["w_min"].as_f64(),
                    w_max: b["w_max"].as_f64(),
                    n_points: b["n_points"].as_u64(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::FrequencyResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Simulate, Response::Simulate(e)) => {
            let i = &b["input"];
            let initial = b["initial"].as_object().map(|_| pb::SimulateInitial {
                output: f64s(&b["initial"]["output"]),
                state: f64s(&b["initial"]["state"]),
            });
            let got = client
                .simulate(pb::SimulateRequest {
                    system: system(&b["system"]),
                    input: Some(pb::SimulateInput {
                        kind: i["kind"].as_str().unwrap_or_default().to_string(),
                        amplitude: i["amplitude"].as_f64(),
                        order: i["order"].as_i64(),
                        rate: i["rate"].as_f64(),
                        frequency: i["frequency"].as_f64(),
                        phase: i["phase"].as_f64(),
                        values: f64s(&i["values"]),
                        hold: string(&i["hold"]),
                        impulse_scaling: string(&i["impulse_scaling"]),
                    }),
                    initial,
                    t_final: b["t_final"].as_f64(),
                    dt: b["dt"].as_f64(),
                    n_points: b["n_points"].as_u64(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::SimulateResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::SteadyState, Response::SteadyState(e)) => {
            let got = client
                .steady_state(pb::SteadyStateRequest {
                    plant: system(&b["plant"]),
                    controller: system(&b["controller"]),
                    sensor: system(&b["sensor"]),
                    sign: b["sign"].as_f64(),
                    hold: string(&b["hold"]),
                    pade_order: b["pade_order"].as_u64().map(|n| n as u32),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::SteadyStateResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Compare, Response::Compare(e)) => {
            let tolerance = b.get("tolerance").map(|t| pb::Tolerance {
                rel: t["rel"].as_f64(),
                abs: t["abs"].as_f64(),
            });
            let got = client
                .compare(pb::CompareRequest {
                    reference: system(&b["reference"]),
                    candidate: system(&b["candidate"]),
                    tolerance,
                    cancel: b["cancel"].as_bool(),
                    cancel_tolerance: b["cancel_tolerance"].as_f64(),
                    up_to_gain: b["up_to_gain"].as_bool(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::CompareResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::Grade, Response::Grade(e)) => {
            let tolerance = b.get("tolerance").map(|t| pb::GradeTolerance {
                rel: t["rel"].as_f64(),
                abs: t["abs"].as_f64(),
                fields: t["fields"]
                    .as_object()
                    .map(|m| {
                        m.iter()
                            .map(|(k, v)| {
                                (
                                    k.clone(),
                                    pb::Tolerance {
                                        rel: v["rel"].as_f64(),
                                        abs: v["abs"].as_f64(),
                                    },
                                )
                            })
                            .collect()
                    })
                    .unwrap_or_default(),
            });
            let got = client
                .grade(pb::GradeRequest {
                    op: b["op"].as_str().unwrap_or_default().to_string(),
                    params: Some(json_to_struct(b["params"].clone()).map_err(|e| e.message)?),
                    answer: Some(json_to_struct(b["answer"].clone()).map_err(|e| e.message)?),
                    tolerance,
                    cancel: b["cancel"].as_bool(),
                    cancel_tolerance: b["cancel_tolerance"].as_f64(),
                    up_to_gain: b["up_to_gain"].as_bool(),
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::GradeResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (Op::GradeStudent, Response::GradeStudent(e)) => {
            let obj = |k: &str| -> Result<Option<prost_types::Struct>, String> {
                b.get(k)
                    .map(|v| json_to_struct(v.clone()).map_err(|e| e.message))
                    .transpose()
            };
            let got = client
                .grade_student(pb::GradeStudentRequest {
                    assignment: obj("assignment")?,
                    student: string(&b["student"]).unwrap_or_default(),
                    answers: obj("answers")?,
                    submitted: b["submitted"].as_bool(),
                    variables: obj("variables")?,
                })
                .await
                .map_err(|s| format!("{s:?}"))?
                .into_inner();
            (got == pb::GradeStudentResponse::from(e))
                .then_some(())
                .ok_or_else(mismatch)
        }
        (op, _) => Err(format!("execute answered another op than {}", op.name())),
    }
}

/// Numbers compared as f64 (a Struct holds every number as a double).
fn same_json(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x.as_f64() == y.as_f64(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_json(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => a == b,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn c2d_pulse_seed_example() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let mut req = tonic::Request::new(pb::C2dRequest {
        system: Some(pb::System {
            num: vec![6.0],
            den: vec![1.0, 5.0, 4.0],
            ..Default::default()
        }),
        ts: 0.5,
        method: Some("pulse".into()),
        prewarp_frequency: None,
    });
    req.metadata_mut()
        .insert("x-request-id", "it-grpc-c2d".parse().unwrap());
    let resp = client.c2d(req).await.unwrap();
    assert_eq!(
        resp.metadata().get("x-request-id").unwrap(),
        "it-grpc-c2d",
        "the request id is echoed"
    );
    let r = resp.into_inner();
    let s = r.system.unwrap();
    assert_eq!(r.method, "pulse");
    assert_eq!(s.num.len(), 2);
    assert!(close(s.num[0], 0.9423907529520414), "{:?}", s.num);
    assert_eq!(s.num[1], 0.0);
    assert_eq!(s.den.len(), 3);
    assert!(close(s.den[0], 1.0));
    assert!(close(s.den[1], -0.7418659429492461), "{:?}", s.den);
    assert!(close(s.den[2], 0.0820849986238988), "{:?}", s.den);
    assert_eq!(s.ts, Some(0.5));
    assert_eq!(s.delay, Some(0.0));
    assert!(s.display.unwrap().contains('z'));
    assert!(!r.conventions.is_empty());

    // without an id, a fresh UUID comes back
    let resp = client
        .c2d(pb::C2dRequest {
            system: Some(pb::System {
                num: vec![1.0],
                den: vec![1.0, 1.0],
                ..Default::default()
            }),
            ts: 0.1,
            ..Default::default()
        })
        .await
        .unwrap();
    let id = resp
        .metadata()
        .get("x-request-id")
        .unwrap()
        .to_str()
        .unwrap();
    assert!(uuid::Uuid::parse_str(id).is_ok(), "{id}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_rpc_equals_execute_on_every_fixture() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let cases = load_cases();
    let mut failures = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for case in &cases {
        let id = case["id"].as_str().unwrap();
        let Some(op) = Op::from_name(case["op"].as_str().unwrap()) else {
            failures.push(format!("{id}: unknown op {}", case["op"]));
            continue;
        };
        // cases that expect an error are checked through the error tests
        if Request::from_value(op, case["request"].clone())
            .and_then(|r| execute(&r, &Limits::default()))
            .is_err()
        {
            continue;
        }
        seen.insert(op.name());
        if let Err(e) = call_and_compare(&mut client, op, &case["request"]).await {
            failures.push(format!("{id}: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(
        seen.len(),
        Op::ALL.len(),
        "every unary RPC was called: {seen:?}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_space_and_defaults_equal_execute() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let ss = json!({"a": [[0.0, 1.0], [-2.0, -3.0]], "b": [[0.0], [1.0]], "c": [[1.0, 0.0]], "d": [[0.0]]});
    for (op, body) in [
        (
            Op::C2d,
            json!({"system": ss, "ts": 0.1, "method": "tustin", "prewarp_frequency": 1.0}),
        ),
        (
            Op::Analyze,
            json!({"system": {"num": [1.0, 0.5], "den": [1.0, -1.2, 0.35], "ts": 0.1}, "n_samples": 5}),
        ),
        (
            Op::Step,
            json!({"system": ss, "t_final": 4.0, "n_points": 41, "amplitude": 2.0}),
        ),
        (
            Op::Frequency,
            json!({"system": ss, "w_min": 0.01, "w_max": 100.0, "n_points": 50}),
        ),
        (
            Op::Feedback,
            json!({"plant": ss, "controller": {"num": [2.0], "den": [1.0]}, "minreal": true}),
        ),
        (
            Op::Margins,
            json!({"system": {"expr": "5*exp(-0.1*s)/(s+1)^2"}}),
        ),
    ] {
        call_and_compare(&mut client, op, &body)
            .await
            .unwrap_or_else(|e| panic!("{body}: {e}"));
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_invalid_argument_with_a_field_violation() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let mut req = tonic::Request::new(pb::C2dRequest {
        system: Some(pb::System {
            num: vec![1.0],
            den: vec![1.0, 1.0],
            ..Default::default()
        }),
        ts: 0.0,
        ..Default::default()
    });
    req.metadata_mut()
        .insert("x-request-id", "it-grpc-bad".parse().unwrap());
    let status = client.c2d(req).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    let expected = execute(
        &Request::from_value(
            Op::C2d,
            json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": 0.0}),
        )
        .unwrap(),
        &Limits::default(),
    )
    .unwrap_err();
    // the message carries the pointer too: "/ts: ..."
    assert_eq!(status.message(), format!("/ts: {}", expected.message));
    let details = status.get_error_details();
    let br = details.bad_request().expect("a BadRequest detail");
    assert_eq!(br.field_violations.len(), 1);
    assert_eq!(br.field_violations[0].field, "/ts");
    assert_eq!(
        status.metadata().get("x-request-id").unwrap(),
        "it-grpc-bad"
    );

    // a nested field, and a missing system
    let status = client
        .margins(pb::MarginsRequest {
            system: Some(pb::System {
                num: vec![1.0],
                den: vec![1.0, 1.0],
                ts: Some(-1.0),
                ..Default::default()
            }),
        })
        .await
        .unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    let br = status.get_details_bad_request().unwrap();
    assert_eq!(br.field_violations[0].field, "/system/ts");
    let status = client.step(pb::StepRequest::default()).await.unwrap_err();
    assert_eq!(status.code(), tonic::Code::InvalidArgument);
    assert_eq!(
        status.get_details_bad_request().unwrap().field_violations[0].field,
        "/system"
    );
    server.stop().await;
}

fn item(id: Value, op: &str, params: Value) -> pb::BatchItem {
    pb::BatchItem {
        id: Some(json_to_value(id)),
        op: op.into(),
        params: Some(json_to_struct(params).unwrap()),
    }
}

fn result_json(r: pb::BatchResult) -> Value {
    let mut obj = serde_json::Map::new();
    obj.insert("id".into(), value_to_json(r.id.unwrap(), "/id").unwrap());
    obj.insert("ok".into(), Value::Bool(r.ok));
    if let Some(s) = r.result {
        obj.insert("result".into(), struct_to_json(s, "/result").unwrap());
    }
    if let Some(e) = r.error {
        obj.insert(
            "error".into(),
            json!({"code": e.code, "message": e.message, "field": e.field}),
        );
    }
    Value::Object(obj)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batch_equals_run_item() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let limits = Limits::default();
    let mut lines: Vec<Value> = load_cases()
        .iter()
        .map(|c| json!({"id": c["id"], "op": c["op"], "params": c["request"]}))
        .collect();
    lines.push(json!({"id": 7, "op": "nope", "params": {}}));
    lines.push(json!({"id": "bad-ts", "op": "c2d", "params": {"system": {"num": [1], "den": [1, 1]}, "ts": 0}}));
    let items = lines
        .iter()
        .map(|l| {
            item(
                l["id"].clone(),
                l["op"].as_str().unwrap(),
                l["params"].clone(),
            )
        })
        .collect();
    let got = client
        .batch(pb::BatchRequest { requests: items })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(got.results.len(), lines.len());
    for (line, r) in lines.iter().zip(got.results) {
        let want = serde_json::to_value(run_item(line.clone(), &limits)).unwrap();
        let mut got = result_json(r);
        if want.get("error").is_some_and(|e| e.get("field").is_none()) {
            got["error"].as_object_mut().unwrap().remove("field");
        }
        assert!(
            same_json(&got, &want),
            "{}:\n got {got}\nwant {want}",
            line["id"]
        );
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batch_stream_keeps_order_and_reports_errors_as_data() {
    let server = TestServer::start().await;
    let mut client = server.client().await;
    let items = vec![
        item(
            json!("a"),
            "c2d",
            json!({"system": {"num": [6], "den": [1, 5, 4]}, "ts": 0.5, "method": "pulse"}),
        ),
        item(json!("b"), "no_such_op", json!({})),
        item(
            json!("c"),
            "margins",
            json!({"system": {"num": [4], "den": [1, 2, 1]}}),
        ),
    ];
    let mut stream = client
        .batch_stream(tokio_stream::iter(items))
        .await
        .unwrap()
        .into_inner();
    let mut results = Vec::new();
    while let Some(r) = stream.message().await.unwrap() {
        results.push(result_json(r));
    }
    assert_eq!(results.len(), 3);
    let ids: Vec<&Value> = results.iter().map(|r| &r["id"]).collect();
    assert_eq!(ids, [&json!("a"), &json!("b"), &json!("c")]);
    assert_eq!(results[0]["ok"], json!(true));
    let num = &results[0]["result"]["system"]["num"];
    assert!(close(num[0].as_f64().unwrap(), 0.9423907529520414));
    assert_eq!(results[1]["ok"], json!(false));
    assert_eq!(results[1]["error"]["code"], json!("unimplemented"));
    assert_eq!(results[1]["error"]["field"], json!("/op"));
    assert_eq!(results[2]["ok"], json!(true));
    let limits = Limits::default();
    let want = serde_json::to_value(run_item(
        json!({"id": "c", "op": "margins", "params": {"system": {"num": [4], "den": [1, 2, 1]}}}),
        &limits,
    ))
    .unwrap();
    assert!(same_json(&results[2], &want));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_follows_readiness() {
    use tonic_health::pb::HealthCheckRequest;
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::health_client::HealthClient;
    let server = TestServer::start().await;
    let mut health = HealthClient::new(server.channel().await);
    for name in ["", "pulso.v1.AnalysisService"] {
        let r = health
            .check(HealthCheckRequest {
                service: name.into(),
            })
            .await
            .unwrap()
            .into_inner();
        assert_eq!(r.status, ServingStatus::Serving as i32, "{name:?}");
    }
    // the caller's reporter flips it at once
    pulso::grpc::set_health(&server.health, false).await;
    let r = health
        .check(HealthCheckRequest {
            service: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.status, ServingStatus::NotServing as i32);
    pulso::grpc::set_health(&server.health, true).await;
    // and readiness of the service is followed
    server.service.set_ready(false);
    let mut status = ServingStatus::Serving as i32;
    for _ in 0..50 {
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        status = health
            .check(HealthCheckRequest {
                service: "pulso.v1.AnalysisService".into(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        if status == ServingStatus::NotServing as i32 {
            break;
        }
    }
    assert_eq!(status, ServingStatus::NotServing as i32);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reflection_lists_the_services() {
    let server = TestServer::start().await;
    let channel = server.channel().await;
    // v1
    {
        use tonic_reflection::pb::v1::ServerReflectionRequest;
        use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
        let mut client = ServerReflectionClient::new(channel.clone());
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::ListServices(String::new())),
        };
        let mut stream = client
            .server_reflection_info(tokio_stream::iter([req]))
            .await
            .unwrap()
            .into_inner();
        let msg = stream.message().await.unwrap().unwrap();
        let Some(MessageResponse::ListServicesResponse(list)) = msg.message_response else {
            panic!("not a list: {msg:?}");
        };
        let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
        assert!(
            names.iter().any(|n| n == "pulso.v1.AnalysisService"),
            "{names:?}"
        );
        assert!(
            names.iter().any(|n| n == "grpc.health.v1.Health"),
            "{names:?}"
        );
    }
    // v1alpha
    {
        use tonic_reflection::pb::v1alpha::ServerReflectionRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_client::ServerReflectionClient;
        use tonic_reflection::pb::v1alpha::server_reflection_request::MessageRequest;
        use tonic_reflection::pb::v1alpha::server_reflection_response::MessageResponse;
        let mut client = ServerReflectionClient::new(channel);
        let req = ServerReflectionRequest {
            host: String::new(),
            message_request: Some(MessageRequest::FileContainingSymbol(
                "pulso.v1.AnalysisService".into(),
            )),
        };
        let mut stream = client
            .server_reflection_info(tokio_stream::iter([req]))
            .await
            .unwrap()
            .into_inner();
        let msg = stream.message().await.unwrap().unwrap();
        let Some(MessageResponse::FileDescriptorResponse(fd)) = msg.message_response else {
            panic!("no descriptor: {msg:?}");
        };
        assert!(!fd.file_descriptor_proto.is_empty());
    }
    server.stop().await;
}
