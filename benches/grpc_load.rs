//! A small gRPC load client (there is no ghz here): `N` concurrent workers call one RPC for
//! a fixed time over one HTTP/2 connection each and report requests/s and p50/p99 latency.
//!
//! `cargo bench --bench grpc_load -- ADDR RPC CONCURRENCY SECONDS` with RPC one of `health`
//! (grpc.health.v1 Check, the no-op), `c2d`, `step`, `margins`. Prints one line of JSON.

use std::time::{Duration, Instant};

use pulso::grpc::pb;
use pulso::grpc::pb::analysis_service_client::AnalysisServiceClient;

fn system(num: &[f64], den: &[f64]) -> pb::System {
    pb::System {
        num: num.to_vec(),
        den: den.to_vec(),
        ..Default::default()
    }
}

async fn call(ch: &tonic::transport::Channel, rpc: &str) -> Result<(), tonic::Status> {
    match rpc {
        "health" => {
            let mut c = tonic_health::pb::health_client::HealthClient::new(ch.clone());
            c.check(tonic_health::pb::HealthCheckRequest {
                service: String::new(),
            })
            .await?;
        }
        "c2d" => {
            let mut c = AnalysisServiceClient::new(ch.clone());
            c.c2d(pb::C2dRequest {
                system: Some(system(&[1.0, -2.0], &[1.0, 3.0, 20.0])),
                ts: 0.1,
                method: Some("zoh".into()),
                ..Default::default()
            })
            .await?;
        }
        "step" => {
            let mut c = AnalysisServiceClient::new(ch.clone());
            c.step(pb::StepRequest {
                system: Some(system(&[8.0, 18.0, 32.0], &[1.0, 6.0, 14.0, 24.0])),
                t_final: Some(8.0),
                n_points: Some(1000),
                ..Default::default()
            })
            .await?;
        }
        "margins" => {
            let mut c = AnalysisServiceClient::new(ch.clone());
            c.margins(pb::MarginsRequest {
                system: Some(system(&[25.0], &[1.0, 10.0, 10.0, 10.0])),
            })
            .await?;
        }
        other => {
            return Err(tonic::Status::invalid_argument(format!(
                "unknown rpc {other}"
            )));
        }
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if args.len() < 4 {
        eprintln!("usage: grpc_load ADDR RPC CONCURRENCY SECONDS");
        std::process::exit(2);
    }
    let addr = format!("http://{}", args[0]);
    let rpc = args[1].clone();
    let conc: usize = args[2].parse().expect("concurrency");
    let secs: f64 = args[3].parse().expect("seconds");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async move {
        let mut tasks = Vec::new();
        let start = Instant::now();
        let until = start + Duration::from_secs_f64(secs);
        for _ in 0..conc {
            let ch = tonic::transport::Endpoint::from_shared(addr.clone()).expect("addr").connect().await.expect("connect");
            let rpc = rpc.clone();
            tasks.push(tokio::spawn(async move {
                let mut lat = Vec::new();
                let mut errors = 0u64;
                while Instant::now() < until {
                    let t = Instant::now();
                    match call(&ch, &rpc).await {
                        Ok(()) => lat.push(t.elapsed().as_secs_f64()),
                        Err(_) => errors += 1,
                    }
                }
                (lat, errors)
            }));
        }
        let mut all = Vec::new();
        let mut errors = 0;
        for t in tasks {
            let (l, e) = t.await.expect("worker");
            all.extend(l);
            errors += e;
        }
        let elapsed = start.elapsed().as_secs_f64();
        all.sort_by(|a, b| a.total_cmp(b));
        let pct = |p: f64| if all.is_empty() { f64::NAN } else { all[((all.len() - 1) as f64 * p).round() as usize] * 1e3 };
        println!(
            "{{\"rpc\":\"{rpc}\",\"concurrency\":{conc},\"requests\":{},\"errors\":{errors},\"rps\":{:.0},\"p50_ms\":{:.3},\"p99_ms\":{:.3}}}",
            all.len(),
            all.len() as f64 / elapsed,
            pct(0.5),
            pct(0.99)
        );
    });
}
