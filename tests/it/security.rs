//! API keys, job isolation, rate limits, hostile inputs, slow clients.

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use pulso::access::hash_key;
use pulso::config::ServeArgs;
use serde_json::{Value, json};

use crate::http::{client, spawn};

const ALICE: &str = "pk_alice_0123456789abcdef0123456789abcdef";
const BOB: &str = "pk_bob_fedcba9876543210fedcba9876543210";

fn keys_file() -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!(
        "pulso-keys-{}-{}",
        std::process::id(),
        uuid::Uuid::new_v4().simple()
    ));
    std::fs::write(
        &p,
        format!(
            "# test keys\nalice:{}\nbob:{}\n",
            hash_key(ALICE),
            hash_key(BOB)
        ),
    )
    .unwrap();
    p
}

fn with_keys() -> ServeArgs {
    let mut a = ServeArgs::ephemeral();
    a.access.api_keys_file = Some(keys_file());
    a
}

/// Starts a server on `args` (made by [`with_keys`]) and removes its keys file, which the
/// server reads once at start: no test leaves a file behind in the temporary directory.
async fn spawn_keyed(args: ServeArgs) -> pulso::server::Running {
    let keys = args.access.api_keys_file.clone();
    let srv = spawn(args).await;
    if let Some(p) = keys {
        std::fs::remove_file(p).expect("the keys file is removed");
    }
    srv
}

fn c2d() -> Value {
    json!({"system": {"num": [1], "den": [1, 1]}, "ts": 0.1, "method": "zoh"})
}

#[tokio::test]
async fn keys_guard_http_and_jobs_belong_to_their_key() {
    let srv = spawn_keyed(with_keys()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let r = c
        .post(format!("{base}/v1/c2d"))
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    assert!(
        r.headers()["www-authenticate"]
            .to_str()
            .unwrap()
            .starts_with("Bearer")
    );
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let r = c
        .post(format!("{base}/v1/c2d"))
        .bearer_auth("pk_wrong")
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    let r = c
        .post(format!("{base}/v1/c2d"))
        .header("authorization", ALICE)
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(
        r.status(),
        401,
        "a key without the Bearer scheme is refused"
    );
    let r = c
        .post(format!("{base}/v1/c2d"))
        .bearer_auth(ALICE)
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // health stays open
    assert_eq!(
        c.get(format!("{base}/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );

    let r = c
        .post(format!("{base}/v1/jobs"))
        .bearer_auth(ALICE)
        .json(&json!({"requests": [{"id": 1, "op": "c2d", "params": c2d()}]}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(id.len(), 36, "a UUIDv4: 122 random bits");
    // bob cannot see, read or cancel it, and is not told it exists
    for (method, path) in [
        ("GET", format!("/v1/jobs/{id}")),
        ("GET", format!("/v1/jobs/{id}/results")),
        ("DELETE", format!("/v1/jobs/{id}")),
    ] {
        let req = c
            .request(method.parse().unwrap(), format!("{base}{path}"))
            .bearer_auth(BOB);
        assert_eq!(req.send().await.unwrap().status(), 404, "{method} {path}");
    }
    let r = c
        .get(format!("{base}/v1/jobs/{id}"))
        .bearer_auth(ALICE)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    srv.shutdown().await;
}

#[tokio::test]
async fn keys_guard_grpc() {
    use pulso::grpc::pb;
    let srv = spawn_keyed(with_keys()).await;
    let url = format!("http://{}", srv.grpc_addr);
    let mut a = pb::analysis_service_client::AnalysisServiceClient::connect(url.clone())
        .await
        .unwrap();
    let req = || pb::C2dRequest {
        system: Some(pb::System {
            num: vec![1.0],
            den: vec![1.0, 1.0],
            ..Default::default()
        }),
        ts: 0.1,
        method: Some("zoh".into()),
        ..Default::default()
    };
    let e = a.c2d(req()).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unauthenticated);
    let mut bad = tonic::Request::new(req());
    bad.metadata_mut()
        .insert("authorization", "Bearer nope".parse().unwrap());
    assert_eq!(
        a.c2d(bad).await.unwrap_err().code(),
        tonic::Code::Unauthenticated
    );
    let mut good = tonic::Request::new(req());
    good.metadata_mut()
        .insert("authorization", format!("Bearer {ALICE}").parse().unwrap());
    assert!(a.c2d(good).await.is_ok());

    let mut j = pb::jobs_service_client::JobsServiceClient::connect(url)
        .await
        .unwrap();
    let mut submit = tonic::Request::new(pb::SubmitJobRequest {
        requests: vec![pb::BatchItem {
            id: None,
            op: "c2d".into(),
            params: Some(pulso::grpc::convert::json_to_struct(c2d()).unwrap()),
        }],
        idempotency_key: None,
    });
    submit
        .metadata_mut()
        .insert("authorization", format!("Bearer {ALICE}").parse().unwrap());
    let job = j.submit(submit).await.unwrap().into_inner();
    let mut get = tonic::Request::new(pb::GetJobRequest { id: job.id.clone() });
    get.metadata_mut()
        .insert("authorization", format!("Bearer {BOB}").parse().unwrap());
    assert_eq!(j.get(get).await.unwrap_err().code(), tonic::Code::NotFound);
    let mut get = tonic::Request::new(pb::GetJobRequest { id: job.id.clone() });
    get.metadata_mut()
        .insert("authorization", format!("Bearer {ALICE}").parse().unwrap());
    assert!(j.get(get).await.is_ok());
    srv.shutdown().await;
}

#[tokio::test]
async fn rate_limits_are_per_key() {
    let mut args = with_keys();
    args.access.rate_limit_rps = 5.0;
    args.access.rate_limit_burst = 5.0;
    args.access.item_rate_limit = 100.0;
    let srv = spawn_keyed(args).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let mut statuses = Vec::new();
    let mut retry = None;
    for _ in 0..8 {
        let r = c
            .post(format!("{base}/v1/c2d"))
            .bearer_auth(ALICE)
            .json(&c2d())
            .send()
            .await
            .unwrap();
        statuses.push(r.status().as_u16());
        if r.status() == 429 {
            retry = r
                .headers()
                .get("retry-after")
                .map(|v| v.to_str().unwrap().to_string());
        }
    }
    assert_eq!(&statuses[..5], &[200; 5]);
    assert!(statuses[5..].contains(&429), "{statuses:?}");
    assert_eq!(retry.as_deref(), Some("1"));
    // bob has his own bucket
    let r = c
        .post(format!("{base}/v1/c2d"))
        .bearer_auth(BOB)
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // items: a batch above the item burst is refused with a clear message
    let items: Vec<Value> = (0..101)
        .map(|i| json!({"id": i, "op": "c2d", "params": c2d()}))
        .collect();
    let r = c
        .post(format!("{base}/v1/batch"))
        .bearer_auth(BOB)
        .json(&json!({"requests": items}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 429);
    srv.shutdown().await;
}

/// Without keys the request limit holds per client address: a client that used up its
/// burst is refused while one from another loopback address (127.0.0.2) is served.
#[tokio::test]
async fn without_keys_the_rate_limit_is_per_address() {
    let mut args = ServeArgs::ephemeral();
    args.access.rate_limit_rps = 0.5;
    args.access.rate_limit_burst = 3.0;
    let srv = spawn(args).await;
    let base = format!("http://{}", srv.http_addr);
    let from = |ip: &str| {
        reqwest::Client::builder()
            .local_address(ip.parse::<std::net::IpAddr>().unwrap())
            .timeout(Duration::from_secs(30))
            .build()
            .unwrap()
    };
    let (one, two) = (from("127.0.0.1"), from("127.0.0.2"));
    let mut statuses = Vec::new();
    for _ in 0..5 {
        let r = one
            .post(format!("{base}/v1/c2d"))
            .json(&c2d())
            .send()
            .await
            .unwrap();
        statuses.push(r.status().as_u16());
    }
    assert_eq!(&statuses[..3], &[200; 3]);
    assert!(statuses[3..].contains(&429), "{statuses:?}");
    let r = two
        .post(format!("{base}/v1/c2d"))
        .json(&c2d())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "another address has its own bucket");
    srv.shutdown().await;
}

#[tokio::test]
async fn grpc_batches_count_items_against_the_item_rate() {
    use futures_util::StreamExt;
    use pulso::grpc::pb;
    let mut args = ServeArgs::ephemeral();
    args.access.item_rate_limit = 20.0;
    args.access.item_rate_burst = 10.0;
    let srv = spawn(args).await;
    let mut a = pb::analysis_service_client::AnalysisServiceClient::connect(format!(
        "http://{}",
        srv.grpc_addr
    ))
    .await
    .unwrap();
    let item = |i: usize| pb::BatchItem {
        id: Some(prost_types::Value {
            kind: Some(prost_types::value::Kind::NumberValue(i as f64)),
        }),
        op: "c2d".into(),
        params: Some(pulso::grpc::convert::json_to_struct(c2d()).unwrap()),
    };
    // a unary batch above the item burst is refused whole, with a retry time
    let e = a
        .batch(pb::BatchRequest {
            requests: (0..11).map(item).collect(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("items"), "{}", e.message());
    // a stream is slowed to the rate instead: 10 from the burst, then 20 items/s; every
    // item gets its own result, in order
    let start = Instant::now();
    let results: Vec<pb::BatchResult> = a
        .batch_stream(tokio_stream::iter((0..40).map(item)))
        .await
        .unwrap()
        .into_inner()
        .map(|r| r.unwrap())
        .collect()
        .await;
    let took = start.elapsed();
    assert_eq!(results.len(), 40);
    for (i, r) in results.iter().enumerate() {
        assert!(r.ok, "item {i}: {r:?}");
        let id = r.id.as_ref().and_then(|v| match v.kind {
            Some(prost_types::value::Kind::NumberValue(x)) => Some(x),
            _ => None,
        });
        assert_eq!(id, Some(i as f64));
    }
    // 30 items beyond the (partly spent) burst at 20/s: at least ~1 s
    assert!(took >= Duration::from_millis(900), "took {took:?}");
    srv.shutdown().await;
}

#[tokio::test]
async fn hostile_inputs_get_a_4xx_naming_the_field_quickly() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let nested = format!("{}s{}", "(".repeat(100_000), ")".repeat(100_000));
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "c2d",
            json!({"system": {"expr": nested}, "ts": 0.1}),
            "/system/expr",
        ),
        (
            "c2d",
            json!({"system": {"expr": "1/s^1000000"}, "ts": 0.1}),
            "/system/expr",
        ),
        (
            "c2d",
            json!({"system": {"expr": "(s+1)^99999"}, "ts": 0.1}),
            "/system/expr",
        ),
        (
            "step",
            json!({"system": {"num": [1], "den": [1, 1]}, "t_final": 1e300}),
            "/t_final",
        ),
        (
            "step",
            json!({"system": {"num": [1], "den": [1, 1]}, "n_points": 1_000_000_000u64}),
            "/n_points",
        ),
        (
            "step",
            json!({"system": {"num": [1], "den": [1, 1]}, "dt": 1e-300, "t_final": 10}),
            "/dt",
        ),
        (
            "c2d",
            json!({"system": {"num": [1], "den": [1, 1]}, "ts": -1}),
            "/ts",
        ),
        (
            "c2d",
            json!({"system": {"num": [1], "den": [1, 1], "delay": -2}, "ts": 0.1}),
            "/system/delay",
        ),
        (
            "c2d",
            json!({"system": {"num": [1], "den": [1, 1], "delay": 1e9}, "ts": 1e-6}),
            "/system/delay",
        ),
        (
            "c2d",
            json!({"system": {"num": [1], "den": vec![1.0; 500]}, "ts": 0.1}),
            "/system/den",
        ),
    ];
    for (op, body, field) in cases {
        let t = Instant::now();
        let r = c
            .post(format!("{base}/v1/{op}"))
            .json(&body)
            .send()
            .await
            .unwrap();
        let status = r.status().as_u16();
        let p: Value = r.json().await.unwrap();
        assert!((400..500).contains(&status), "{op} {field}: {status} {p}");
        assert!(
            p["field"].as_str().unwrap_or("").starts_with(field),
            "{op}: {p} (want {field})"
        );
        assert!(
            t.elapsed() < Duration::from_secs(1),
            "{op} {field} took {:?}",
            t.elapsed()
        );
    }
    // coefficients near 1e308: a 422 with a message, never NaN in an answer
    let r = c
        .post(format!("{base}/v1/margins"))
        .json(&json!({"system": {"num": [1e308, 1e308], "den": [1e-308, 1, 1e308]}}))
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    let text = r.text().await.unwrap();
    assert!(
        !text.contains("NaN") && !text.contains("null,null"),
        "{text}"
    );
    assert!(
        status == 200 || (400..500).contains(&status),
        "{status} {text}"
    );
    assert_eq!(
        c.get(format!("{base}/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    srv.shutdown().await;
}

#[tokio::test]
async fn slow_clients_are_cut_off() {
    let mut args = ServeArgs::ephemeral();
    args.header_timeout_seconds = 1;
    args.body_timeout_seconds = 1;
    let srv = spawn(args).await;
    let addr = srv.http_addr;
    let t = tokio::task::spawn_blocking(move || {
        // headers one byte a second: the connection is closed after the header timeout
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let start = Instant::now();
        let mut closed = false;
        for b in b"POST /v1/c2d HTTP/1.1\r\nHost: x\r\n".iter() {
            if s.write_all(&[*b]).is_err() {
                closed = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(1000));
            if start.elapsed() > Duration::from_secs(6) {
                break;
            }
        }
        let mut buf = [0u8; 1024];
        let n = s.read(&mut buf).unwrap_or(0);
        let header_cut = closed || n == 0 || String::from_utf8_lossy(&buf[..n]).contains("408");
        let header_secs = start.elapsed().as_secs_f64();

        // a body one byte a second: 408 after the body timeout
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        s.write_all(b"POST /v1/c2d HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{").unwrap();
        let start = Instant::now();
        let mut answer = String::new();
        for _ in 0..8 {
            std::thread::sleep(Duration::from_millis(700));
            let _ = s.write_all(b" ");
            s.set_nonblocking(true).unwrap();
            let mut buf = [0u8; 4096];
            if let Ok(n) = s.read(&mut buf) {
                answer.push_str(&String::from_utf8_lossy(&buf[..n]));
            }
            s.set_nonblocking(false).unwrap();
            if !answer.is_empty() {
                break;
            }
        }
        (header_cut, header_secs, answer, start.elapsed().as_secs_f64())
    })
    .await
    .unwrap();
    assert!(t.0, "the slow header was not cut off");
    assert!(t.1 < 6.5, "header cut after {} s", t.1);
    assert!(t.2.starts_with("HTTP/1.1 408"), "body answer: {:?}", t.2);
    assert!(t.3 < 4.0, "body cut after {} s", t.3);
    srv.shutdown().await;
}

#[test]
fn keys_never_reach_the_log() {
    let keys = keys_file();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let grpc = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let log = std::env::temp_dir().join(format!(
        "pulso-keylog-{}.txt",
        uuid::Uuid::new_v4().simple()
    ));
    let bin =
        std::env::var("PULSO_TEST_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_pulso").to_string());
    let mut child = std::process::Command::new(bin)
        .args([
            "serve",
            "--http-addr",
            &format!("127.0.0.1:{port}"),
            "--grpc-addr",
            &format!("127.0.0.1:{grpc}"),
        ])
        .env("PULSO_API_KEYS_FILE", &keys)
        .env("PULSO_JOB_STORE", "memory")
        .env("RUST_LOG", "trace")
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::fs::File::options().append(true).open(&log).unwrap())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(50));
    }
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let c = client();
        let base = format!("http://127.0.0.1:{port}");
        for key in [ALICE, "pk_attempted_guess_123"] {
            let _ = c
                .post(format!("{base}/v1/c2d"))
                .bearer_auth(key)
                .json(&c2d())
                .send()
                .await
                .unwrap();
        }
    });
    let _ = child.kill();
    let _ = child.wait();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("request done"), "the log was captured");
    assert!(text.contains("alice"), "the label is logged");
    assert!(!text.contains(ALICE), "the key leaked into the log");
    assert!(
        !text.contains("pk_attempted_guess_123"),
        "a wrong key leaked into the log"
    );
    std::fs::remove_file(log).ok();
    std::fs::remove_file(keys).ok();
}
