//! Plots (`POST /v1/plot/{kind}`, gRPC `Plot`) and the playground (`GET /`, `/static/...`)
//! over real loopback sockets: well-formed SVG with the documented classes, the analysis
//! ops' problem details for bad input, both doors answering the same bytes.

use pulso::config::ServeArgs;
use pulso::grpc::pb;
use pulso::grpc::pb::analysis_service_client::AnalysisServiceClient;
use serde_json::{Value, json};
use tonic_types::StatusExt;

use crate::http::{client, spawn};

const G: &str = "5*exp(-1.3*s)/(s+3)^2";

struct Svg {
    status: u16,
    content_type: String,
    body: String,
}

async fn post_raw(c: &reqwest::Client, base: &str, path: &str, body: &Value) -> Svg {
    let r = c
        .post(format!("{base}{path}"))
        .json(body)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    let content_type = r
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    Svg {
        status,
        content_type,
        body: r.text().await.unwrap(),
    }
}

/// The classes of every element of a document.
fn classes(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter_map(|n| n.attribute("class"))
        .flat_map(|c| c.split_whitespace().map(str::to_owned).collect::<Vec<_>>())
        .collect()
}

fn count(doc: &roxmltree::Document, tag: &str, class: &str) -> usize {
    doc.descendants()
        .filter(|n| {
            n.has_tag_name(tag)
                && n.attribute("class")
                    .is_some_and(|c| c.split_whitespace().any(|x| x == class))
        })
        .count()
}

fn texts(doc: &roxmltree::Document) -> String {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .map(str::trim)
        .collect::<Vec<_>>()
        .join("\n")
}

/// Checks the common shape of a plot and returns its classes.
fn check_svg(svg: &Svg, kind: &str) -> Vec<String> {
    assert_eq!(svg.status, 200, "{}", svg.body);
    assert_eq!(svg.content_type, "image/svg+xml");
    let doc = roxmltree::Document::parse(&svg.body).unwrap_or_else(|e| panic!("{e}: {}", svg.body));
    let root = doc.root_element();
    assert!(root.has_tag_name(("http://www.w3.org/2000/svg", "svg")));
    assert_eq!(root.attribute("data-kind"), Some(kind));
    assert_eq!(root.attribute("width"), Some("800"));
    assert_eq!(root.attribute("height"), Some("500"));
    assert_eq!(root.attribute("role"), Some("img"));
    let title = doc
        .descendants()
        .find(|n| n.has_tag_name("title"))
        .and_then(|n| n.text());
    assert!(title.is_some_and(|t| !t.is_empty()));
    let cls = classes(&doc);
    assert!(cls.iter().any(|c| c == "trace-0"), "{cls:?}");
    assert!(count(&doc, "polyline", "trace-0") >= 1);
    cls
}

fn has(cls: &[String], c: &str) -> bool {
    cls.iter().any(|x| x == c)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_plot_is_well_formed_svg_with_its_elements() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();

    // step: G(s) and its pulse c2d in one plot
    let svg = post_raw(
        &c,
        &base,
        "/v1/plot/step",
        &json!({"system": {"expr": G}, "plot": {"c2d": {"ts": 1, "method": "pulse"}}}),
    )
    .await;
    let cls = check_svg(&svg, "step");
    for want in [
        "trace-1",
        "settling-band",
        "settling-band-0",
        "steady-state",
        "rise-time",
        "settling-time",
        "peak",
        "samples-1",
        "legend",
        "info",
    ] {
        assert!(has(&cls, want), "step lacks {want}: {cls:?}");
    }
    let doc = roxmltree::Document::parse(&svg.body).unwrap();
    assert!(
        count(&doc, "rect", "settling-band") >= 1,
        "the band is a filled rect"
    );
    let t = texts(&doc);
    for want in ["time t (s)", "output y(t)", "Tr = ", "Ts = ", "y∞ = 0.5556"] {
        assert!(t.contains(want), "step lacks text {want}: {t}");
    }
    // the values are the step op's
    let step: Value = c
        .post(format!("{base}/v1/step"))
        .json(&json!({"system": {"expr": G}}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let rise = step["info"]["rise_time"].as_f64().unwrap();
    assert!(
        t.contains(&format!("Tr = {} s", pulso::plot::style::num(rise))),
        "{t}"
    );
    // the trace with a dash pattern: greyscale-safe
    let dashed = doc.descendants().any(|n| {
        n.has_tag_name("polyline")
            && n.attribute("class").is_some_and(|c| c.contains("trace-1"))
            && n.attribute("stroke-dasharray").is_some()
    });
    assert!(dashed, "the c2d trace is dashed");

    // bode with margins and a discrete overlay (its Nyquist frequency marked)
    let svg = post_raw(
        &c,
        &base,
        "/v1/plot/bode",
        &json!({"system": {"num": [25.0], "den": [1.0, 10.0, 10.0, 10.0]}, "plot": {"c2d": {"ts": 0.2}}}),
    )
    .await;
    let cls = check_svg(&svg, "bode");
    for want in [
        "phase",
        "trace-1",
        "reference",
        "gain-crossover",
        "phase-crossover",
        "gain-margin",
        "phase-margin",
        "nyquist-frequency",
    ] {
        assert!(has(&cls, want), "bode lacks {want}: {cls:?}");
    }
    let doc = roxmltree::Document::parse(&svg.body).unwrap();
    let t = texts(&doc);
    for want in [
        "frequency ω (rad/s)",
        "magnitude (dB)",
        "phase (deg)",
        "GM = 11.13 dB at 3.162 rad/s",
        "PM = 29.11° at 1.784 rad/s",
    ] {
        assert!(t.contains(want), "bode lacks text {want}: {t}");
    }

    // nyquist
    let svg = post_raw(
        &c,
        &base,
        "/v1/plot/nyquist",
        &json!({"system": {"expr": "25/(s^3+10*s^2+10*s+10)"}}),
    )
    .await;
    let cls = check_svg(&svg, "nyquist");
    for want in ["mirror-0", "critical-point", "unit-circle", "arrow-0"] {
        assert!(has(&cls, want), "nyquist lacks {want}: {cls:?}");
    }

    // pole-zero maps: the unit circle for a discrete system, the imaginary axis otherwise
    let svg = post_raw(
        &c,
        &base,
        "/v1/plot/pzmap",
        &json!({"system": {"expr": "(z-0.5)/((z-0.2)*(z^2-z+0.5))", "ts": 0.1}}),
    )
    .await;
    let cls = check_svg_pz(&svg);
    assert!(has(&cls, "unit-circle"), "{cls:?}");
    assert!(has(&cls, "stable-region"));
    let doc = roxmltree::Document::parse(&svg.body).unwrap();
    // × is two strokes, three poles
    assert_eq!(count(&doc, "polyline", "pole-0"), 6);
    assert_eq!(count(&doc, "circle", "zero-0"), 1);
    assert!(texts(&doc).contains("Re z"));
    let svg = post_raw(
        &c,
        &base,
        "/v1/plot/pzmap",
        &json!({"system": {"expr": "(s+2)/((s+1)^2*(s^2+2*s+5))"}}),
    )
    .await;
    let cls = check_svg_pz(&svg);
    assert!(has(&cls, "imaginary-axis"));
    assert!(!has(&cls, "unit-circle"), "{cls:?}");
    let doc = roxmltree::Document::parse(&svg.body).unwrap();
    assert!(
        count(&doc, "text", "multiplicity-0") == 1,
        "the double pole at -1"
    );
    assert!(texts(&doc).contains("Re s (1/s)"));

    // the computations ran through the service, labelled per kind
    let m = c
        .get(format!("{base}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    for k in ["plot_step", "plot_bode", "plot_nyquist", "plot_pzmap"] {
        assert!(
            m.contains(&format!(
                "pulso_operations_total{{op=\"{k}\",outcome=\"ok\"}}"
            )),
            "{k}"
        );
    }
    assert!(m.contains("http_requests_total{route=\"/v1/plot/{kind}\",status=\"200\"}"));
    srv.shutdown().await;
}

fn check_svg_pz(svg: &Svg) -> Vec<String> {
    assert_eq!(svg.status, 200, "{}", svg.body);
    assert_eq!(svg.content_type, "image/svg+xml");
    let doc = roxmltree::Document::parse(&svg.body).unwrap();
    assert_eq!(doc.root_element().attribute("data-kind"), Some("pzmap"));
    let cls = classes(&doc);
    assert!(has(&cls, "pole-0") && has(&cls, "zero-0"), "{cls:?}");
    cls
}

async fn problem(c: &reqwest::Client, base: &str, path: &str, body: &Value) -> (u16, Value) {
    let r = c
        .post(format!("{base}{path}"))
        .json(body)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    assert_eq!(
        r.headers().get("content-type").unwrap(),
        "application/problem+json"
    );
    (status, r.json().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_the_analysis_ops_problem() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    // the same body, through the op and through the plot: the same problem
    for (plot, op, body, field) in [
        (
            "step",
            "step",
            json!({"system": {"expr": "5*exp(-1.3*s)/(s+3"}}),
            "/system/expr",
        ),
        (
            "step",
            "step",
            json!({"system": {"expr": G}, "settling_tolerance": 2}),
            "/settling_tolerance",
        ),
        (
            "bode",
            "frequency",
            json!({"system": {"expr": G}, "w_min": -1}),
            "/w_min",
        ),
        (
            "nyquist",
            "frequency",
            json!({"system": {"num": [1], "den": [0, 0]}}),
            "/system/den",
        ),
        (
            "pzmap",
            "analyze",
            json!({"system": {"expr": "1/(z-0.5)"}}),
            "/system/ts",
        ),
        (
            "step",
            "step",
            json!({"system": {"expr": G}, "tfinal": 3}),
            "/tfinal",
        ),
    ] {
        let (s1, p1) = problem(&c, &base, &format!("/v1/plot/{plot}"), &body).await;
        let (s2, p2) = problem(&c, &base, &format!("/v1/{op}"), &body).await;
        assert_eq!((s1, &p1), (s2, &p2), "{plot} vs {op}");
        assert_eq!(s1, 400);
        assert_eq!(p1["field"], field, "{p1}");
        assert_eq!(p1["code"], "invalid_argument");
    }
    // the plot's own options, and the systems it adds
    for (plot, body, field) in [
        (
            "step",
            json!({"system": {"expr": G}, "plot": {"width": 5}}),
            "/plot/width",
        ),
        (
            "bode",
            json!({"system": {"expr": G}, "plot": {"x_range": [0, 1]}}),
            "/plot/x_range",
        ),
        (
            "step",
            json!({"system": {"expr": G}, "plot": {"c2d": {"ts": 0}}}),
            "/plot/c2d/ts",
        ),
        (
            "step",
            json!({"system": {"expr": G}, "plot": {"c2d": {"ts": 1, "method": "zoh2"}}}),
            "/plot/c2d/method",
        ),
        (
            "nyquist",
            json!({"system": {"expr": G}, "plot": {"overlay": [{"expr": "1/(s+1)"}, {"expr": "1/(s+"}]}}),
            "/plot/overlay/1/expr",
        ),
        (
            "pzmap",
            json!({"system": {"expr": G}, "plot": {"overlay": [{"expr": "1/(z-0.5)", "ts": 1}]}}),
            "/plot/overlay/0",
        ),
        (
            "step",
            json!({"system": {"expr": G}, "plot": {"title": "a\u{7}b"}}),
            "/plot/title",
        ),
        (
            "step",
            json!({"system": {"expr": "1/(z-0.5)", "ts": 1}, "plot": {"c2d": {"ts": 1}}}),
            "/plot/c2d",
        ),
    ] {
        let (s, p) = problem(&c, &base, &format!("/v1/plot/{plot}"), &body).await;
        assert_eq!(s, 400, "{p}");
        assert_eq!(p["field"], field, "{p}");
    }
    // not JSON, an unknown kind
    let r = c
        .post(format!("{base}/v1/plot/step"))
        .header("content-type", "text/plain")
        .body("x")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 415);
    let (s, p) = problem(&c, &base, "/v1/plot/bodé", &json!({"system": {"expr": G}})).await;
    assert_eq!(s, 404);
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("step, bode, nyquist, pzmap")
    );
    srv.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_plot_answers_the_http_bytes() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let body = json!({"system": {"expr": G}, "t_final": 8, "plot": {"c2d": {"ts": 1, "method": "pulse"}, "width": 640, "height": 400}});
    let http = post_raw(&c, &base, "/v1/plot/step", &body).await;
    assert_eq!(http.status, 200);
    let mut g = AnalysisServiceClient::connect(format!("http://{}", srv.grpc_addr))
        .await
        .unwrap();
    let sys = pb::System {
        expr: Some(G.into()),
        ..Default::default()
    };
    let req = pb::PlotRequest {
        kind: "step".into(),
        request: Some(pb::plot_request::Request::Step(pb::StepRequest {
            system: Some(sys.clone()),
            t_final: Some(8.0),
            ..Default::default()
        })),
        plot: Some(pb::PlotOptions {
            width: Some(640),
            height: Some(400),
            c2d: Some(pb::PlotC2d {
                ts: 1.0,
                method: Some("pulse".into()),
                prewarp_frequency: None,
            }),
            ..Default::default()
        }),
    };
    let r = g.plot(req).await.unwrap().into_inner();
    assert_eq!(r.content_type, "image/svg+xml");
    assert_eq!(String::from_utf8(r.svg).unwrap(), http.body);

    // errors: the HTTP pointers
    let bad = pb::PlotRequest {
        kind: "pzmap".into(),
        request: Some(pb::plot_request::Request::Analyze(pb::AnalyzeRequest {
            system: Some(pb::System {
                expr: Some("1/(z-".into()),
                ts: Some(1.0),
                ..Default::default()
            }),
            n_samples: None,
        })),
        plot: None,
    };
    let st = g.plot(bad).await.unwrap_err();
    assert_eq!(st.code(), tonic::Code::InvalidArgument);
    let br = st.get_details_bad_request().expect("a BadRequest detail");
    assert_eq!(br.field_violations[0].field, "/system/expr");
    let wrong = pb::PlotRequest {
        kind: "bode".into(),
        request: Some(pb::plot_request::Request::Step(pb::StepRequest {
            system: Some(sys.clone()),
            ..Default::default()
        })),
        plot: None,
    };
    let st = g.plot(wrong).await.unwrap_err();
    assert_eq!(
        st.get_details_bad_request().unwrap().field_violations[0].field,
        "/frequency"
    );
    let unknown = pb::PlotRequest {
        kind: "polar".into(),
        request: None,
        plot: None,
    };
    let st = g.plot(unknown).await.unwrap_err();
    assert_eq!(
        st.get_details_bad_request().unwrap().field_violations[0].field,
        "/kind"
    );
    srv.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_playground_is_served_from_the_binary() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let r = c.get(format!("{base}/")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(
        r.headers().get("content-type").unwrap(),
        "text/html; charset=utf-8"
    );
    let csp = r
        .headers()
        .get("content-security-policy")
        .unwrap()
        .to_str()
        .unwrap()
        .to_string();
    assert!(csp.contains("connect-src 'self'"), "{csp}");
    let html = r.text().await.unwrap();
    assert!(html.contains("id=\"expr\"") && html.contains("/static/playground.js"));
    for (file, mt) in [
        ("playground.js", "text/javascript; charset=utf-8"),
        ("playground.css", "text/css; charset=utf-8"),
    ] {
        let r = c.get(format!("{base}/static/{file}")).send().await.unwrap();
        assert_eq!(r.status(), 200);
        assert_eq!(r.headers().get("content-type").unwrap(), mt);
        let body = r.text().await.unwrap();
        // no CDN, no other origin: only the page's own API
        assert!(
            !body.contains("http://") && !body.contains("https://"),
            "{file}"
        );
    }
    assert!(!html.contains("http://") && !html.contains("https://"));
    let js = pulso::http::playground::PLAYGROUND_JS;
    for path in ["/v1/c2d", "/v1/step", "/v1/margins", "/v1/plot/"] {
        assert!(js.contains(path), "{path}");
    }
    let r = c
        .get(format!("{base}/static/../Cargo.toml"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let r = c
        .get(format!("{base}/static/nothing.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(
        r.headers().get("content-type").unwrap(),
        "application/problem+json"
    );
    srv.shutdown().await;
}
