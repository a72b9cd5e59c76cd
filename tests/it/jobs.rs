//! Async jobs: both stores against real engines (SQLite in a temp dir; PostgreSQL when
//! `PULSO_TEST_POSTGRES_URL` is set), the HTTP routes end to end, and crash recovery of
//! real server processes (`kill -9` mid-job).

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pulso::config::ServeArgs;
use pulso::jobs::store::{
    ClaimedChunk, ItemResult, JobRecord, JobStatus, JobStore, NewChunk, NewJob, Submitted, now_ms,
};
use pulso::jobs::{postgres::PgStore, sqlite::SqliteStore};
use serde_json::{Value, json};

use crate::http::{client, spawn};

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "pulso-test-{tag}-{}-{}",
        std::process::id(),
        uuid::Uuid::new_v4().simple()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The PostgreSQL of the ignored tests (`cargo test -- --ignored postgres`, as `.ci/run`
/// does with a throwaway cluster): without it they fail, saying so, rather than pass.
fn postgres_url() -> String {
    match std::env::var("PULSO_TEST_POSTGRES_URL") {
        Ok(u) if !u.is_empty() => u,
        _ => panic!(
            "the PostgreSQL tests need PULSO_TEST_POSTGRES_URL (e.g. postgres://user@127.0.0.1:5432/db); scripts/postgres.sh starts a throwaway cluster"
        ),
    }
}

/// Fixture requests (every op, and the failing ones) as batch items with ids, cycled to
/// `n` items; the few whose answers exceed 8 KB (long step and frequency responses) are
/// left out so that 20 000 results stay small enough to move around quickly.
fn mixed_items(n: usize) -> Vec<Value> {
    static SMALL: std::sync::OnceLock<Vec<Value>> = std::sync::OnceLock::new();
    let cases = SMALL.get_or_init(|| {
        crate::fixtures::load_cases()
            .into_iter()
            .filter(|c| {
                let line = json!({"op": c["op"], "params": c["request"]}).to_string();
                let r = pulso::api::batch::run_line(
                    line.as_bytes(),
                    None,
                    &pulso::api::limits::Limits::default(),
                );
                serde_json::to_vec(&r).unwrap().len() < 8_000
            })
            .collect()
    });
    (0..n)
        .map(|i| {
            let c = &cases[i % cases.len()];
            json!({"id": i, "op": c["op"], "params": c["request"]})
        })
        .collect()
}

fn record(id: &str, key: Option<&str>, sha: &str, total: u64) -> JobRecord {
    JobRecord {
        id: id.into(),
        owner: String::new(),
        status: JobStatus::Queued,
        total,
        completed: 0,
        failed_items: 0,
        created_ms: now_ms(),
        started_ms: None,
        finished_ms: None,
        expires_ms: None,
        idempotency_key: key.map(Into::into),
        body_sha256: sha.into(),
    }
}

fn two_chunk_job(id: &str, key: Option<&str>, sha: &str) -> NewJob {
    NewJob {
        record: record(id, key, sha, 3),
        chunks: vec![
            NewChunk {
                first_idx: 0,
                n_items: 2,
                payload: b"a\nb".to_vec(),
            },
            NewChunk {
                first_idx: 2,
                n_items: 1,
                payload: b"c".to_vec(),
            },
        ],
    }
}

fn results_of(c: &ClaimedChunk, ok: bool) -> Vec<ItemResult> {
    (0..c.n_items as u64)
        .map(|k| ItemResult {
            idx: c.first_idx + k,
            ok,
            body: format!("{{\"i\":{}}}", c.first_idx + k),
        })
        .collect()
}

/// The store contract, run against each engine.
async fn store_contract(store: &dyn JobStore) {
    let id = uuid::Uuid::new_v4().to_string();
    let key = uuid::Uuid::new_v4().to_string();
    match store
        .submit(two_chunk_job(&id, Some(&key), "h1"))
        .await
        .unwrap()
    {
        Submitted::Created(r) => assert_eq!((r.status, r.total), (JobStatus::Queued, 3)),
        other => panic!("{other:?}"),
    }
    // the same key: the same job (same body) or a conflict (another body)
    match store
        .submit(two_chunk_job("other", Some(&key), "h1"))
        .await
        .unwrap()
    {
        Submitted::Existing(r) => assert_eq!(r.id, id),
        other => panic!("{other:?}"),
    }
    match store
        .submit(two_chunk_job("other2", Some(&key), "h2"))
        .await
        .unwrap()
    {
        Submitted::Conflict(r) => assert_eq!(r.id, id),
        other => panic!("{other:?}"),
    }
    assert_eq!(store.find_by_key("", &key).await.unwrap().unwrap().id, id);

    // claim our chunks (other tests' jobs may share a PostgreSQL database: skip theirs)
    let now = now_ms();
    let mut mine = Vec::new();
    for _ in 0..50 {
        match store.claim("w1", now, 60_000).await.unwrap() {
            Some(c) if c.job_id == id => mine.push(c),
            Some(_) => {}
            None => break,
        }
        if mine.len() == 2 {
            break;
        }
    }
    assert_eq!(mine.len(), 2);
    assert_eq!(mine[0].payload, b"a\nb");
    assert_eq!(
        store.get(&id).await.unwrap().unwrap().status,
        JobStatus::Running
    );
    assert!(store.renew(&mine[0], "w1", now + 90_000).await.unwrap());
    assert!(
        !store
            .renew(&mine[0], "someone-else", now + 90_000)
            .await
            .unwrap()
    );

    // the first chunk completes twice (a re-run after a lost lease): no duplicates
    store
        .complete(&mine[0], results_of(&mine[0], true), now, 1000)
        .await
        .unwrap();
    store
        .complete(&mine[0], results_of(&mine[0], true), now, 1000)
        .await
        .unwrap();
    let j = store.get(&id).await.unwrap().unwrap();
    assert_eq!((j.completed, j.status), (2, JobStatus::Running));
    store
        .complete(&mine[1], results_of(&mine[1], false), now, 1000)
        .await
        .unwrap();
    let j = store.get(&id).await.unwrap().unwrap();
    assert_eq!(
        (j.completed, j.failed_items, j.status),
        (3, 1, JobStatus::Succeeded)
    );
    assert_eq!(j.expires_ms, Some(now + 1000));
    let rows = store.results(&id, 0, 10).await.unwrap();
    assert_eq!(rows.iter().map(|r| r.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_eq!(rows[2].1, "{\"i\":2}");
    assert_eq!(store.results(&id, 1, 1).await.unwrap().len(), 1);

    // an expired lease is claimable again; cancellation stops unclaimed chunks
    let id2 = uuid::Uuid::new_v4().to_string();
    store.submit(two_chunk_job(&id2, None, "h3")).await.unwrap();
    let mut first = None;
    for _ in 0..50 {
        match store.claim("w2", now, 10).await.unwrap() {
            Some(c) if c.job_id == id2 => {
                first = Some(c);
                break;
            }
            Some(_) => {}
            None => break,
        }
    }
    let first = first.expect("a chunk of job 2");
    let again = loop {
        match store.claim("w3", now + 1000, 60_000).await.unwrap() {
            Some(c) if c.job_id == id2 => break c,
            Some(_) => {}
            None => panic!("the expired lease was not reclaimed"),
        }
    };
    assert_eq!(again.chunk, first.chunk);
    let c = store.cancel(&id2, now, 5).await.unwrap().unwrap();
    assert_eq!(c.status, JobStatus::Cancelled);
    for _ in 0..50 {
        match store.claim("w4", now + 2000, 60_000).await.unwrap() {
            Some(c) => assert_ne!(c.job_id, id2, "a cancelled job's chunk was claimed"),
            None => break,
        }
    }
    // the chunk that was running stores nothing: a cancelled job's record is final (what a
    // client reads once it sees the terminal status is all there will ever be)
    store
        .complete(&again, results_of(&again, true), now, 5)
        .await
        .unwrap();
    let j = store.get(&id2).await.unwrap().unwrap();
    assert_eq!(
        (j.status, j.completed, j.failed_items),
        (JobStatus::Cancelled, 0, 0)
    );
    assert!(store.results(&id2, 0, 10).await.unwrap().is_empty());

    // deletion of a running job: the row, its chunks and results go; a chunk that was
    // computing stores nothing afterwards, and nothing of the job comes back
    let id3 = uuid::Uuid::new_v4().to_string();
    store.submit(two_chunk_job(&id3, None, "h4")).await.unwrap();
    let mut running = Vec::new();
    for _ in 0..50 {
        match store.claim("w5", now, 60_000).await.unwrap() {
            Some(c) if c.job_id == id3 => running.push(c),
            Some(_) => {}
            None => break,
        }
        if running.len() == 2 {
            break;
        }
    }
    assert_eq!(running.len(), 2);
    store
        .complete(&running[0], results_of(&running[0], true), now, 1000)
        .await
        .unwrap();
    assert_eq!(store.results(&id3, 0, 10).await.unwrap().len(), 2);
    assert!(store.delete(&id3).await.unwrap());
    assert!(store.get(&id3).await.unwrap().is_none());
    assert!(store.results(&id3, 0, 10).await.unwrap().is_empty());
    store
        .complete(&running[1], results_of(&running[1], true), now, 1000)
        .await
        .unwrap();
    assert!(store.get(&id3).await.unwrap().is_none());
    assert!(store.results(&id3, 0, 10).await.unwrap().is_empty());
    assert!(!store.renew(&running[1], "w5", now + 90_000).await.unwrap());
    for _ in 0..50 {
        match store.claim("w6", now + 120_000, 60_000).await.unwrap() {
            Some(c) => assert_ne!(c.job_id, id3, "a deleted job's chunk was claimed"),
            None => break,
        }
    }
    assert!(!store.delete(&id3).await.unwrap(), "deleted twice");
    // the job's idempotency key is free again
    let key4 = uuid::Uuid::new_v4().to_string();
    let id4 = uuid::Uuid::new_v4().to_string();
    store
        .submit(two_chunk_job(&id4, Some(&key4), "h5"))
        .await
        .unwrap();
    assert!(store.delete(&id4).await.unwrap());
    assert!(store.find_by_key("", &key4).await.unwrap().is_none());
    match store
        .submit(two_chunk_job(&id4, Some(&key4), "h6"))
        .await
        .unwrap()
    {
        Submitted::Created(r) => assert_eq!(r.id, id4),
        other => panic!("{other:?}"),
    }
    assert!(store.delete(&id4).await.unwrap());

    // retention
    assert!(store.expire(now + 10).await.unwrap() >= 1);
    assert!(store.get(&id2).await.unwrap().is_none());
    assert!(store.results(&id2, 0, 10).await.unwrap().is_empty());
    assert!(store.expire(now + 5000).await.unwrap() >= 1);
    assert!(store.get(&id).await.unwrap().is_none());
}

#[tokio::test]
async fn sqlite_store_contract() {
    let dir = temp_dir("sqlite");
    let store = SqliteStore::open(&dir).unwrap();
    store_contract(&store).await;
    // reopening (a restart) keeps the file and migrates nothing twice
    drop(store);
    let store = SqliteStore::open(&dir).unwrap();
    assert_eq!(store.queue_depth().await.unwrap().jobs, 0);
    std::fs::remove_dir_all(dir).ok();
}

/// Bytes of the SQLite database with its WAL.
fn sqlite_bytes(dir: &std::path::Path) -> (u64, Vec<u8>) {
    let mut all = Vec::new();
    for f in ["pulso-jobs.sqlite3", "pulso-jobs.sqlite3-wal"] {
        if let Ok(b) = std::fs::read(dir.join(f)) {
            all.extend_from_slice(&b);
        }
    }
    (all.len() as u64, all)
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

#[tokio::test]
async fn sqlite_deletion_gives_the_space_back_and_leaves_no_copy() {
    let dir = temp_dir("sqlite-delete");
    let store = SqliteStore::open(&dir).unwrap();
    let (empty, _) = sqlite_bytes(&dir);
    // 4 MiB of input marked with a student's name, and its results
    let marker = b"student-Ada-Lovelace-7f3a";
    let mut line = marker.to_vec();
    line.resize(4096, b'x');
    let chunks: Vec<NewChunk> = (0..16)
        .map(|k| NewChunk {
            first_idx: k * 64,
            n_items: 64,
            payload: vec![line.as_slice(); 64].join(&b'\n'),
        })
        .collect();
    let id = uuid::Uuid::new_v4().to_string();
    store
        .submit(NewJob {
            record: record(&id, None, "big", 16 * 64),
            chunks,
        })
        .await
        .unwrap();
    let c = store.claim("w", now_ms(), 60_000).await.unwrap().unwrap();
    let body = format!("{{\"name\":\"{}\"}}", String::from_utf8_lossy(marker));
    let results = (0..64)
        .map(|k| ItemResult {
            idx: k,
            ok: true,
            body: body.clone(),
        })
        .collect();
    store.complete(&c, results, now_ms(), 60_000).await.unwrap();
    let (full, bytes) = sqlite_bytes(&dir);
    assert!(full > empty + 4_000_000, "{empty} -> {full}");
    assert!(contains(&bytes, marker));
    assert!(store.delete(&id).await.unwrap());
    let (after, bytes) = sqlite_bytes(&dir);
    // the file is back to within 64 KiB of the empty store's, and holds no copy
    assert!(
        after <= empty + 65_536,
        "empty {empty}, full {full}, after {after}"
    );
    assert!(
        !contains(&bytes, marker),
        "the deleted data is still in the file"
    );
    drop(store);
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test]
#[ignore = "needs PostgreSQL: PULSO_TEST_POSTGRES_URL=... cargo test -- --ignored postgres"]
async fn postgres_store_contract() {
    let url = postgres_url();
    let store = PgStore::connect(&url)
        .await
        .expect("PostgreSQL at PULSO_TEST_POSTGRES_URL");
    store_contract(&store).await;
}

fn args_with(dir: &std::path::Path) -> ServeArgs {
    let mut a = ServeArgs::ephemeral();
    a.jobs.job_store = "sqlite".into();
    a.jobs.data_dir = dir.to_path_buf();
    a
}

pub(crate) async fn wait_done(c: &reqwest::Client, base: &str, id: &str, limit: Duration) -> Value {
    let t = Instant::now();
    loop {
        let v: Value = c
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if ["succeeded", "failed", "cancelled"].contains(&v["status"].as_str().unwrap()) {
            return v;
        }
        assert!(t.elapsed() < limit, "job not done in time: {v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

pub(crate) async fn all_results(
    c: &reqwest::Client,
    base: &str,
    id: &str,
    page: usize,
) -> Vec<Value> {
    let mut out = Vec::new();
    let mut offset = 0;
    loop {
        let v: Value = c
            .get(format!(
                "{base}/v1/jobs/{id}/results?offset={offset}&limit={page}"
            ))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        out.extend(v["results"].as_array().unwrap().iter().cloned());
        match v["next_offset"].as_u64() {
            Some(n) => offset = n,
            None => return out,
        }
    }
}

#[tokio::test]
async fn jobs_over_http_match_the_synchronous_batch() {
    let dir = temp_dir("http");
    let srv = spawn(args_with(&dir)).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let items = mixed_items(600);
    let body = json!({ "requests": items });
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("idempotency-key", "k-1")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    let v: Value = r.json().await.unwrap();
    let id = v["id"].as_str().unwrap().to_string();
    assert_eq!(loc, format!("/v1/jobs/{id}"));
    assert_eq!(v["total"], 600);
    assert_eq!(v["links"]["results"], format!("/v1/jobs/{id}/results"));

    // the same key and body: the same job; another body: 409
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("idempotency-key", "k-1")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap()["id"], id.as_str());
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("idempotency-key", "k-1")
        .json(&json!({"requests": [items[0]]}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 409);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["field"], "/headers/idempotency-key");

    let done = wait_done(&c, &base, &id, Duration::from_secs(120)).await;
    assert_eq!(done["status"], "succeeded");
    assert_eq!(done["completed"], 600);
    assert_eq!(done["eta_seconds"], 0.0);
    assert!(done["expires_at"].is_string());

    let paged = all_results(&c, &base, &id, 97).await;
    assert_eq!(paged.len(), 600);
    let sync: Value = c
        .post(format!("{base}/v1/batch"))
        .json(&body)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(paged, sync["results"].as_array().unwrap().clone());
    let failed = paged.iter().filter(|r| r["ok"] == false).count() as u64;
    assert_eq!(done["failed_items"].as_u64().unwrap(), failed);

    // NDJSON stream of the results
    let text = c
        .get(format!("{base}/v1/jobs/{id}/results?offset=590"))
        .header("accept", "application/x-ndjson")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines, paged[590..].to_vec());

    // bad paging and unknown jobs
    let r = c
        .get(format!("{base}/v1/jobs/{id}/results?limit=abc"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    assert_eq!(r.json::<Value>().await.unwrap()["field"], "/query/limit");
    let r = c.get(format!("{base}/v1/jobs/nope")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.headers()["content-type"], "application/problem+json");

    // DELETE removes a finished job and its results: 204, then 404 everywhere
    let r = c
        .delete(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    for url in [
        format!("{base}/v1/jobs/{id}"),
        format!("{base}/v1/jobs/{id}/results"),
    ] {
        let r = c.get(url).send().await.unwrap();
        assert_eq!(r.status(), 404);
    }
    let r = c
        .delete(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let r = c
        .post(format!("{base}/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    // and a job that is still queued or running: cancelled, then gone
    let running = submit(&c, &base, &mixed_items(2000)).await;
    let r = c
        .delete(format!("{base}/v1/jobs/{running}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let r = c
        .get(format!("{base}/v1/jobs/{running}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    srv.shutdown().await;
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test]
async fn ndjson_upload_with_malformed_lines_gets_error_results() {
    let dir = temp_dir("ndjson");
    let srv = spawn(args_with(&dir)).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let good = json!({"id": "a", "op": "c2d", "params": {"system": {"num": [1], "den": [1, 1]}, "ts": 0.1, "method": "zoh"}});
    let body = format!(
        "{good}\nthis is not json\n\n{{\"id\": \"c\", \"op\": \"nope\", \"params\": {{}}}}\n{good}"
    );
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "application/x-ndjson")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["total"], 4, "blank lines are not items");
    let id = v["id"].as_str().unwrap();
    let done = wait_done(&c, &base, id, Duration::from_secs(30)).await;
    assert_eq!(
        (done["completed"].as_u64(), done["failed_items"].as_u64()),
        (Some(4), Some(2))
    );
    let res = all_results(&c, &base, id, 10).await;
    assert_eq!(res[0]["ok"], true);
    assert_eq!(res[1]["ok"], false);
    assert_eq!(res[1]["error"]["code"], "invalid_argument");
    assert_eq!(res[2]["id"], "c");
    assert_eq!(res[2]["error"]["field"], "/op");
    assert_eq!(res[3]["ok"], true);
    // an empty upload and a wrong media type
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "application/x-ndjson")
        .body("\n\n")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let r = c
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "text/csv")
        .body("a,b")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 415);
    srv.shutdown().await;
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test]
async fn queue_limits_cancellation_and_retention() {
    let dir = temp_dir("limits");
    let mut args = args_with(&dir);
    args.jobs.max_queued_items = 50;
    args.jobs.max_job_items = 60;
    args.jobs.job_retention_seconds = 1;
    args.jobs.job_janitor_ms = 100;
    let srv = spawn(args).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    // more items than the queue holds: 429 with Retry-After; more than a job holds: 413
    let r = c
        .post(format!("{base}/v1/jobs"))
        .json(&json!({"requests": mixed_items(55)}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 429);
    assert!(r.headers().contains_key("retry-after"));
    let r = c
        .post(format!("{base}/v1/jobs"))
        .json(&json!({"requests": mixed_items(61)}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 413);

    // cancel: the job ends cancelled with at most the items already started
    let r = c
        .post(format!("{base}/v1/jobs"))
        .json(&json!({"requests": mixed_items(40)}))
        .send()
        .await
        .unwrap();
    let id = r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let v: Value = c
        .post(format!("{base}/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(
        ["cancelled", "succeeded"].contains(&v["status"].as_str().unwrap()),
        "{v}"
    );
    let v = wait_done(&c, &base, &id, Duration::from_secs(30)).await;
    assert!(v["completed"].as_u64().unwrap() <= 40);
    // a second cancel leaves it as it is, and what was computed stays readable
    let again: Value = c
        .post(format!("{base}/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(again["status"], v["status"]);
    let page: Value = c
        .get(format!("{base}/v1/jobs/{id}/results"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(
        page["results"].as_array().unwrap().len() as u64,
        v["completed"].as_u64().unwrap()
    );

    // retention: 1 s after the end the job is gone
    let t = Instant::now();
    loop {
        let r = c.get(format!("{base}/v1/jobs/{id}")).send().await.unwrap();
        if r.status() == 404 {
            break;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "the job did not expire"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    srv.shutdown().await;
    std::fs::remove_dir_all(dir).ok();
}

// ---- crash recovery with real processes -------------------------------------------

fn binary() -> String {
    std::env::var("PULSO_TEST_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_pulso").to_string())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Server {
    child: Child,
    base: String,
}

impl Server {
    fn start(store: &str, dir: &std::path::Path, lease_seconds: u64) -> Server {
        let (http, grpc) = (free_port(), free_port());
        let child = Command::new(binary())
            .args([
                "serve",
                "--http-addr",
                &format!("127.0.0.1:{http}"),
                "--grpc-addr",
                &format!("127.0.0.1:{grpc}"),
            ])
            .env("PULSO_JOB_STORE", store)
            .env("PULSO_DATA_DIR", dir)
            .env("PULSO_JOB_LEASE_SECONDS", lease_seconds.to_string())
            .env("RUST_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the pulso binary starts");
        let base = format!("http://127.0.0.1:{http}");
        let t = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", http)).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "the server did not start"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Server { child, base }
    }

    fn kill9(&mut self) {
        // SIGKILL: no drain, no cleanup
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill9();
    }
}

async fn submit(c: &reqwest::Client, base: &str, items: &[Value]) -> String {
    let r = c
        .post(format!("{base}/v1/jobs"))
        .json(&json!({ "requests": items }))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string()
}

async fn wait_progress(c: &reqwest::Client, base: &str, id: &str, at_least: u64) -> u64 {
    let t = Instant::now();
    loop {
        let v: Value = c
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let done = v["completed"].as_u64().unwrap();
        if done >= at_least {
            return done;
        }
        assert!(t.elapsed() < Duration::from_secs(600), "no progress: {v}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn check_complete(c: &reqwest::Client, base: &str, id: &str, items: &[Value]) {
    let done = wait_done(c, base, id, Duration::from_secs(600)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    assert_eq!(done["completed"].as_u64(), Some(items.len() as u64));
    let results = all_results(c, base, id, 1_000).await;
    assert_eq!(results.len(), items.len());
    for (i, r) in results.iter().enumerate() {
        assert_eq!(r["id"], json!(i), "result {i} is out of place or doubled");
    }
    // equal to the synchronous batch of the same items
    for (k, part) in items.chunks(10_000).enumerate() {
        let sync: Value = c
            .post(format!("{base}/v1/batch"))
            .json(&json!({ "requests": part }))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let expect = sync["results"].as_array().unwrap();
        assert_eq!(
            &results[k * 10_000..k * 10_000 + part.len()],
            expect.as_slice()
        );
    }
}

#[tokio::test]
async fn a_job_survives_kill_9_of_its_sqlite_server() {
    let dir = temp_dir("crash");
    let items = mixed_items(20_000);
    let c = client();
    let mut first = Server::start("sqlite", &dir, 15);
    let id = submit(&c, &first.base, &items).await;
    let at = wait_progress(&c, &first.base, &id, 20_000 / 3).await;
    first.kill9();
    eprintln!("killed at {at} of 20000 items");
    let second = Server::start("sqlite", &dir, 15);
    check_complete(&c, &second.base, &id, &items).await;
    drop(second);
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test]
#[ignore = "needs PostgreSQL: PULSO_TEST_POSTGRES_URL=... cargo test -- --ignored postgres"]
async fn two_replicas_on_postgres_one_killed_mid_job() {
    let url = postgres_url();
    let dir = temp_dir("pg");
    let items = mixed_items(20_000);
    let c = client();
    let mut a = Server::start(&url, &dir, 2);
    let b = Server::start(&url, &dir, 2);
    let id = submit(&c, &a.base, &items).await;
    let at = wait_progress(&c, &b.base, &id, 20_000 / 3).await;
    a.kill9();
    eprintln!("replica A killed at {at} of 20000 items");
    check_complete(&c, &b.base, &id, &items).await;
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test]
async fn jobs_over_grpc() {
    use pulso::grpc::pb;
    use pulso::grpc::pb::jobs_service_client::JobsServiceClient;
    let dir = temp_dir("grpc");
    let srv = spawn(args_with(&dir)).await;
    let mut c = JobsServiceClient::connect(format!("http://{}", srv.grpc_addr))
        .await
        .unwrap();
    let items: Vec<pb::BatchItem> = mixed_items(300)
        .into_iter()
        .map(|v| pb::BatchItem {
            id: Some(pulso::grpc::convert::json_to_value(v["id"].clone())),
            op: v["op"].as_str().unwrap().to_string(),
            params: Some(pulso::grpc::convert::json_to_struct(v["params"].clone()).unwrap()),
        })
        .collect();
    let job = c
        .submit(pb::SubmitJobRequest {
            requests: items.clone(),
            idempotency_key: Some("g-1".into()),
        })
        .await
        .unwrap()
        .into_inner();
    assert!(job.created);
    assert_eq!(job.total, 300);
    let again = c
        .submit(pb::SubmitJobRequest {
            requests: items.clone(),
            idempotency_key: Some("g-1".into()),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((again.id.as_str(), again.created), (job.id.as_str(), false));
    let e = c
        .submit(pb::SubmitJobRequest {
            requests: items[..1].to_vec(),
            idempotency_key: Some("g-1".into()),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::AlreadyExists);

    // a followed stream delivers every result in order, then ends
    let mut stream = c
        .results(pb::JobResultsRequest {
            id: job.id.clone(),
            offset: 0,
            follow: true,
        })
        .await
        .unwrap()
        .into_inner();
    let mut n = 0u64;
    while let Some(r) = stream.message().await.unwrap() {
        assert_eq!(
            pulso::grpc::convert::value_to_json(r.id.unwrap(), "/id").unwrap(),
            json!(n)
        );
        assert_eq!(r.ok, r.error.is_none());
        n += 1;
    }
    assert_eq!(n, 300);
    let done = c
        .get(pb::GetJobRequest { id: job.id.clone() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((done.status.as_str(), done.completed), ("succeeded", 300));

    // the same results as HTTP gives
    let http = client();
    let base = format!("http://{}", srv.http_addr);
    let paged = all_results(&http, &base, &job.id, 1000).await;
    assert_eq!(paged.len(), 300);

    let e = c
        .get(pb::GetJobRequest {
            id: "missing".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = c
        .cancel(pb::CancelJobRequest { id: String::new() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);

    // Delete: the job and its results are gone, over gRPC and HTTP
    let gone = c
        .delete(pb::DeleteJobRequest { id: job.id.clone() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(gone.id, job.id);
    let e = c
        .get(pb::GetJobRequest { id: job.id.clone() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = c
        .results(pb::JobResultsRequest {
            id: job.id.clone(),
            offset: 0,
            follow: false,
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = c
        .delete(pb::DeleteJobRequest { id: job.id.clone() })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let r = http
        .get(format!("{base}/v1/jobs/{}/results", job.id))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    srv.shutdown().await;
    std::fs::remove_dir_all(dir).ok();
}

// ---- PostgreSQL down: the synchronous routes serve, job routes answer 503 ----------

/// A c2d request with a closed form: ZOH of 1/(s+1) at T = 0.5 s is
/// (1 - e^-0.5) / (z - e^-0.5).
fn c2d_request() -> Value {
    json!({"system": {"num": [1], "den": [1, 1]}, "ts": 0.5, "method": "zoh"})
}

/// Checks that `POST /v1/c2d` answers 200 with the closed form above.
async fn sync_route_serves(c: &reqwest::Client, base: &str) {
    let r = c
        .post(format!("{base}/v1/c2d"))
        .json(&c2d_request())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200, "the synchronous route must serve");
    let v: Value = r.json().await.unwrap();
    let a = (-0.5f64).exp();
    let text = v.to_string();
    let nums: Vec<f64> = v
        .pointer("/system/num")
        .and_then(Value::as_array)
        .unwrap_or_else(|| panic!("no numerator in {text}"))
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    let den: Vec<f64> = v
        .pointer("/system/den")
        .and_then(Value::as_array)
        .unwrap_or_else(|| panic!("no denominator in {text}"))
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 + 1e-9 * y.abs();
    assert!(nums.len() == 1 && den.len() == 2, "c2d answer {text}");
    assert!(
        close(nums[0], 1.0 - a) && close(den[0], 1.0) && close(den[1], -a),
        "c2d answer {text}"
    );
}

/// Checks that a job submission and a job lookup answer 503 + Retry-After + `unavailable`.
async fn job_routes_unavailable(c: &reqwest::Client, base: &str) {
    let r = c
        .post(format!("{base}/v1/jobs"))
        .json(&json!({"requests": [{"id": 0, "op": "c2d", "params": c2d_request()}]}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 503, "a submission with the store down");
    let retry: u64 = r.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!((1..=60).contains(&retry), "Retry-After {retry}");
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["code"], "unavailable", "{v}");
    let r = c
        .get(format!(
            "{base}/v1/jobs/00000000-0000-0000-0000-000000000000"
        ))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 503, "a job lookup with the store down");
    assert!(r.headers().contains_key("retry-after"));
}

#[tokio::test]
async fn postgres_unreachable_at_start_sync_routes_serve_jobs_get_503() {
    // nothing listens on this port: every connection is refused
    let mut a = ServeArgs::ephemeral();
    a.jobs.job_store = format!("postgres://pulso@127.0.0.1:{}/pulso", free_port());
    let srv = spawn(a).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let t = Instant::now();
    job_routes_unavailable(&c, &base).await;
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "the 503s took {:?}",
        t.elapsed()
    );
    sync_route_serves(&c, &base).await;
    let r = c.get(format!("{base}/readyz")).send().await.unwrap();
    assert_eq!(
        r.status(),
        200,
        "readiness does not depend on the job store"
    );
}

/// A TCP relay from a loopback port to PostgreSQL that the test can cut (closing every
/// relayed connection and the listener) and restore on the same port.
struct Relay {
    port: u16,
    target: String,
    task: Option<tokio::task::JoinHandle<()>>,
}

impl Relay {
    fn new(target: String) -> Relay {
        Relay {
            port: free_port(),
            target,
            task: None,
        }
    }

    async fn up(&mut self) {
        let listener = tokio::net::TcpListener::bind(("127.0.0.1", self.port))
            .await
            .unwrap();
        let target = self.target.clone();
        self.task = Some(tokio::spawn(async move {
            let mut conns = tokio::task::JoinSet::new();
            loop {
                let Ok((mut inbound, _)) = listener.accept().await else {
                    return;
                };
                let target = target.clone();
                conns.spawn(async move {
                    if let Ok(mut out) = tokio::net::TcpStream::connect(&target).await {
                        let _ = tokio::io::copy_bidirectional(&mut inbound, &mut out).await;
                    }
                });
            }
            // dropping the JoinSet (when this task is aborted) aborts every relay
        }));
    }

    async fn down(&mut self) {
        if let Some(t) = self.task.take() {
            t.abort();
            let _ = t.await;
        }
    }
}

#[tokio::test]
#[ignore = "needs PostgreSQL: PULSO_TEST_POSTGRES_URL=... cargo test -- --ignored postgres"]
async fn postgres_outage_jobs_get_503_sync_routes_serve_then_recover() {
    let url = postgres_url();
    // postgres://user@HOST:PORT/db -> the same URL through the relay
    let at = url.rfind('@').expect("a user@ in PULSO_TEST_POSTGRES_URL");
    let slash = url[at..].find('/').map_or(url.len(), |i| at + i);
    let mut relay = Relay::new(url[at + 1..slash].to_string());
    relay.up().await;
    let relayed = format!(
        "{}127.0.0.1:{}{}",
        &url[..at + 1],
        relay.port,
        &url[slash..]
    );
    let mut a = ServeArgs::ephemeral();
    a.jobs.job_store = relayed;
    let srv = spawn(a).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let items = mixed_items(50);
    let id = submit(&c, &base, &items).await;
    assert_eq!(
        wait_done(&c, &base, &id, Duration::from_secs(60)).await["status"],
        "succeeded"
    );

    relay.down().await;
    job_routes_unavailable(&c, &base).await;
    sync_route_serves(&c, &base).await;

    // back: the pool reconnects, submissions are accepted and run again
    relay.up().await;
    let t = Instant::now();
    let id = loop {
        let r = c
            .post(format!("{base}/v1/jobs"))
            .json(&json!({ "requests": items }))
            .send()
            .await
            .unwrap();
        if r.status() == 202 {
            break r.json::<Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string();
        }
        assert_eq!(r.status(), 503);
        assert!(t.elapsed() < Duration::from_secs(30), "no recovery");
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    check_complete(&c, &base, &id, &items).await;
    relay.down().await;
}
