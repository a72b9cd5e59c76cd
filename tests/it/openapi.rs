//! The committed `openapi.json` equals the document generated from the types
//! (`UPDATE_OPENAPI=1 cargo test openapi` rewrites it).

#[test]
fn committed_openapi_matches_the_types() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.json");
    let generated = pulso::http::openapi::document_json() + "\n";
    if std::env::var_os("UPDATE_OPENAPI").is_some() {
        std::fs::write(path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi.json is out of date with the types; run UPDATE_OPENAPI=1 cargo test openapi and commit it"
    );
}

/// The sum of `http_requests_total` over the statuses of `route` in a metrics text.
fn route_count(metrics: &str, route: &str) -> f64 {
    let prefix = format!("http_requests_total{{route=\"{route}\",");
    metrics
        .lines()
        .filter(|l| l.starts_with(&prefix))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<f64>().ok())
        .sum()
}

/// Every path and method of the document is a route of the router: each is called once and
/// the counter of its template as a `route` label goes up by one, which the access
/// middleware takes from the template axum matched (a path the router does not have would
/// count as `unmatched`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_route_is_served() {
    use serde_json::Value;
    let doc: Value = serde_json::from_str(&pulso::http::openapi::document_json()).unwrap();
    let srv = crate::http::spawn(pulso::config::ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let metrics = || async {
        c.get(format!("{base}/metrics"))
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap()
    };
    let paths = doc["paths"].as_object().unwrap();
    let mut probed = 0;
    for (template, item) in paths {
        let concrete = template
            .replace("{id}", "0000000000000000")
            .replace("{kind}", "step")
            .replace("{file}", "playground.js");
        for method in item.as_object().unwrap().keys() {
            let url = format!("{base}{concrete}");
            let req = match method.as_str() {
                "get" => c.get(&url),
                "post" => c.post(&url).json(&serde_json::json!({})),
                "delete" => c.delete(&url),
                other => panic!("{template}: method {other} not probed"),
            };
            // the metrics route counts its own scrape: read it twice around the probe
            let before = route_count(&metrics().await, template);
            let status = req.send().await.unwrap().status().as_u16();
            let after = route_count(&metrics().await, template);
            assert_ne!(
                status, 405,
                "{method} {template} is documented but not routed"
            );
            let scrapes = if template == "/metrics" { 1.0 } else { 0.0 };
            assert!(
                after - before >= 1.0 + scrapes,
                "{method} {template} was not matched by the router (counted {before} -> {after})"
            );
            probed += 1;
        }
    }
    assert!(probed >= pulso::api::Op::ALL.len() + 10);
    for op in pulso::api::Op::ALL {
        let post = &doc["paths"][op.route()]["post"];
        assert_eq!(post["summary"], op.summary(), "{}", op.name());
    }
    srv.shutdown().await;
}
