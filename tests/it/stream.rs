//! The streaming form of `POST /v1/batch` (NDJSON in, NDJSON out, in order).

use serde_json::{Value, json};

use crate::http::{client, spawn};
use pulso::config::ServeArgs;

#[tokio::test]
async fn ndjson_batch_streams_results_in_order_with_error_lines() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let mut body = String::new();
    let n = 3000;
    for i in 0..n {
        if i == 7 {
            body.push_str("{not json\n");
        } else if i == 8 {
            body.push('\n'); // blank: not an item
        } else {
            let k = 1.0 + i as f64;
            body.push_str(&json!({"id": i, "op": "c2d", "params": {"system": {"num": [k], "den": [1, 3, 2]}, "ts": 0.1, "method": "zoh"}}).to_string());
            body.push('\n');
        }
    }
    let r = client()
        .post(format!("{base}/v1/batch"))
        .header("content-type", "application/x-ndjson")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/x-ndjson");
    let text = r.text().await.unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), n - 1);
    assert_eq!(lines[7]["ok"], false);
    assert_eq!(lines[7]["error"]["code"], "invalid_argument");
    // the body's 8th line (blank lines count: they are lines of the body)
    assert_eq!(lines[7]["error"]["line"], 8);
    assert!(
        lines[7]["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("line 8: "),
        "{}",
        lines[7]
    );
    let ids: Vec<i64> = lines
        .iter()
        .filter(|l| l["ok"] == true)
        .map(|l| l["id"].as_i64().unwrap())
        .collect();
    let expect: Vec<i64> = (0..n as i64).filter(|&i| i != 7 && i != 8).collect();
    assert_eq!(ids, expect, "results leave in input order");
    // the same item through the JSON form gives the same result
    let one: Value = client()
        .post(format!("{base}/v1/batch"))
        .json(&json!({"requests": [{"id": 0, "op": "c2d", "params": {"system": {"num": [1.0], "den": [1, 3, 2]}, "ts": 0.1, "method": "zoh"}}]}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(one["results"][0], lines[0]);
    srv.shutdown().await;
}
