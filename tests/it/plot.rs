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
    // both responses rise without overshoot: no peak marker, "peak —" (issue 20 item 16)
    assert!(!has(&cls, "peak"), "a monotone rise has no peak: {cls:?}");
    assert_eq!(t.matches("peak —").count(), 2, "{t}");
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
            .contains("step, response, bode, nyquist, pzmap")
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

// ---- the pictures' content (rendered in-process: plot::render is what both doors run) ----

fn render(kind: pulso::plot::PlotKind, body: Value) -> String {
    let req = pulso::plot::PlotRequest::from_value(kind, body).unwrap();
    pulso::plot::render(&req, &pulso::api::Limits::default()).unwrap()
}

/// A text element's pixel box as the SVG places it: `x`/`y` with `text-anchor` and the
/// baseline shift plotters writes (`dy` 0.76em: top, 0.5ex: centre, -0.5ex: bottom),
/// 0.62 em a character (wider than the average sans-serif glyph), 1.2 em high.
fn text_box(n: roxmltree::Node) -> (f64, f64, f64, f64) {
    let f = |a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
    let (x, y, size) = (f("x"), f("y"), f("font-size"));
    let w = 0.62 * size * n.text().unwrap_or("").trim().chars().count() as f64;
    let h = 1.2 * size;
    let (l, r) = match n.attribute("text-anchor") {
        Some("end") => (x - w, x),
        Some("middle") => (x - w / 2.0, x + w / 2.0),
        _ => (x, x + w),
    };
    let (t, b) = match n.attribute("dy") {
        Some("0.76em") => (y, y + h),
        Some("-0.5ex") => (y - h, y),
        _ => (y - h / 2.0, y + h / 2.0),
    };
    (l, t, r, b)
}

/// The segments of every polyline whose class has `class`.
fn segments(doc: &roxmltree::Document, class: &str) -> Vec<((f64, f64), (f64, f64))> {
    let mut out = Vec::new();
    for n in doc.descendants().filter(|n| {
        n.has_tag_name("polyline")
            && n.attribute("class")
                .is_some_and(|c| c.split_whitespace().any(|x| x == class))
    }) {
        let pts: Vec<(f64, f64)> = n
            .attribute("points")
            .unwrap()
            .split_whitespace()
            .map(|p| {
                let (a, b) = p.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        out.extend(pts.windows(2).map(|w| (w[0], w[1])));
    }
    out
}

/// Segment a→b meets the box (l, t, r, b) (sampled every half pixel: exact enough here).
fn crosses(s: ((f64, f64), (f64, f64)), bx: (f64, f64, f64, f64)) -> bool {
    let ((x0, y0), (x1, y1)) = s;
    let n = ((x1 - x0).hypot(y1 - y0) * 2.0).ceil().max(1.0) as usize;
    (0..=n).any(|k| {
        let t = k as f64 / n as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        x > bx.0 && x < bx.2 && y > bx.1 && y < bx.3
    })
}

fn class_of<'a>(n: &roxmltree::Node<'a, '_>) -> &'a str {
    n.attribute("class").unwrap_or("")
}

/// Issue 20 item 17: the margin labels and the reference names lie off every curve; the
/// −180° + k·360° reference lines are named at their height; a wide decade has its 2 and 5
/// labelled, a narrow one only its decades.
#[test]
fn bode_labels_lie_off_the_curves_and_references_are_named() {
    use pulso::plot::PlotKind::Bode;
    let loop3 = json!({"num": [25.0], "den": [1.0, 10.0, 10.0, 10.0]});
    let cases = [
        json!({"system": {"expr": G}}),
        json!({"system": {"expr": G}, "plot": {"c2d": {"ts": 1, "method": "pulse"}}}),
        json!({"system": loop3, "plot": {"c2d": {"ts": 0.2}}}),
        json!({"system": loop3, "w_min": 0.5, "w_max": 20}),
        json!({"system": {"expr": "2/(s*(s+4))"}}),
    ];
    for body in cases {
        let svg = render(Bode, body.clone());
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let traces = segments(&doc, "trace");
        assert!(traces.len() > 100, "{body}");
        let labels: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter(|n| {
                let c = class_of(n);
                c.contains("gain-margin") || c.contains("phase-margin") || c == "reference"
            })
            .collect();
        assert!(!labels.is_empty(), "{body}");
        for n in &labels {
            let bx = text_box(*n);
            let hit = traces.iter().find(|s| crosses(**s, bx));
            assert!(
                hit.is_none(),
                "{body}: label {:?} at {bx:?} covers the curve segment {hit:?}",
                n.text()
            );
        }
    }

    // the reference lines of a delay's long phase: −180°, −540°, −900°, each named at its
    // own height (its name's box touches the line)
    let svg = render(Bode, json!({"system": {"expr": G}}));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let lines = segments(&doc, "reference");
    for name in ["−180°", "−540°", "−900°"] {
        let n = doc
            .descendants()
            .find(|n| n.has_tag_name("text") && n.text().map(str::trim) == Some(name))
            .unwrap_or_else(|| panic!("no reference named {name}"));
        assert_eq!(class_of(&n), "reference");
        let (_, t, _, b) = text_box(n);
        let at_height = lines
            .iter()
            .filter(|((_, y0), (_, y1))| (y0 - y1).abs() < 0.5)
            .any(|((_, y), _)| *y >= t - 4.0 && *y <= b + 4.0);
        assert!(at_height, "{name} is not next to a reference line");
    }
    // the GM of that delay system (the 7.389 dB) is labelled
    assert!(texts(&doc).contains("GM = 7.389 dB at 1.645 rad/s"));

    // frequency labels: 800 px over 3.6 decades (about 190 px each) labels 2 and 5 too;
    // 300 px over the same range (about 50 px a decade) the decades only
    let freq_labels = |svg: &str| -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        let bottom = doc
            .descendants()
            .filter(|n| n.has_tag_name("text") && n.attribute("dy") == Some("0.76em"))
            .filter_map(|n| n.attribute("y").and_then(|y| y.parse::<f64>().ok()))
            .fold(0.0f64, f64::max);
        doc.descendants()
            .filter(|n| n.has_tag_name("text") && n.attribute("dy") == Some("0.76em"))
            .filter(|n| n.attribute("y").and_then(|y| y.parse::<f64>().ok()) == Some(bottom))
            .filter_map(|n| n.text().map(|t| t.trim().to_string()))
            .filter(|t| !t.is_empty() && t.parse::<f64>().is_ok())
            .collect()
    };
    let wide = freq_labels(&render(Bode, json!({"system": loop3})));
    for want in ["0.2", "0.5", "1", "2", "5", "10", "20", "50", "100"] {
        assert!(wide.iter().any(|t| t == want), "{want} not in {wide:?}");
    }
    let narrow = freq_labels(&render(
        Bode,
        json!({"system": loop3, "plot": {"width": 300, "height": 300}}),
    ));
    assert!(
        narrow
            .iter()
            .all(|t| ["1", "10", "100"].contains(&t.as_str())),
        "{narrow:?}"
    );
}

/// Issue 20 item 16: the step plot marks and states a peak only where the response has a
/// real extremum (its value and time are the step operation's); a response still rising at
/// the end of the horizon shows "peak —" and no marker.
#[test]
fn step_peak_only_when_it_is_an_extremum() {
    use pulso::api::{Request, Response, execute};
    use pulso::plot::PlotKind::Step;
    let limits = pulso::api::Limits::default();
    let step = |sys: Value| -> pulso::api::step::StepResponse {
        let req = Request::from_value(pulso::api::Op::Step, json!({ "system": sys })).unwrap();
        match execute(&req, &limits).unwrap() {
            Response::Step(r) => r,
            other => panic!("{other:?}"),
        }
    };
    // underdamped: a real peak (ζ = 0.3, ωn = 2: 1 + e^(−πζ/√(1−ζ²)) = 1.3723 at π/ωd)
    let sys = json!({"expr": "4/(s^2+1.2*s+4)"});
    let r = step(sys.clone());
    let (pk, tp) = (r.info.peak.unwrap(), r.info.peak_time.unwrap());
    let zeta: f64 = 0.3;
    let want = 1.0 + (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    assert!((pk - want).abs() <= 1e-6 * want + 1e-9, "{pk} vs {want}");
    let wd = 2.0 * (1.0 - zeta * zeta).sqrt();
    assert!((tp - std::f64::consts::PI / wd).abs() <= 1e-6, "{tp}");
    let svg = render(Step, json!({ "system": sys }));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(count(&doc, "polygon", "peak-0"), 1);
    let t = texts(&doc);
    let num = pulso::plot::style::num;
    assert!(
        t.contains(&format!("peak {} at {} s", num(pk), num(tp))),
        "{t}"
    );

    // critically damped 5/(s+3)^2 and first order 1/(s+1): monotone, the largest value is
    // the horizon's last sample
    for sys in [json!({"expr": "5/(s+3)^2"}), json!({"expr": "1/(s+1)"})] {
        let r = step(sys.clone());
        assert_eq!(r.info.peak_time, r.t.last().copied(), "{sys}");
        let svg = render(Step, json!({ "system": sys }));
        let doc = roxmltree::Document::parse(&svg).unwrap();
        assert_eq!(count(&doc, "polygon", "peak-0"), 0, "{sys}");
        let t = texts(&doc);
        assert!(
            t.contains("peak —") && !t.contains("peak 0") && !t.contains("peak 1"),
            "{t}"
        );
        let desc = doc
            .descendants()
            .find(|n| n.has_tag_name("desc"))
            .and_then(|n| n.text())
            .unwrap();
        assert!(desc.contains("no peak (still rising"), "{desc}");
    }
}

/// The points of every polyline whose class has `class`, one list per polyline.
fn polylines(doc: &roxmltree::Document, class: &str) -> Vec<Vec<(f64, f64)>> {
    doc.descendants()
        .filter(|n| {
            n.has_tag_name("polyline")
                && n.attribute("class")
                    .is_some_and(|c| c.split_whitespace().any(|x| x == class))
        })
        .map(|n| {
            n.attribute("points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (a, b) = p.split_once(',').unwrap();
                    (a.parse().unwrap(), b.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

fn desc_of(doc: &roxmltree::Document) -> String {
    doc.descendants()
        .find(|n| n.has_tag_name("desc"))
        .and_then(|n| n.text())
        .unwrap()
        .to_string()
}

/// Issue 15: the response plot of a discrete system: y as stairs with a marker per sample,
/// the input beside it (its own trace, in the legend), the final value line; each sample
/// placed at its value (pixel positions proportional to t and y: 1/(z − 0.5), T = 1, unit
/// step: y = 0, 1, 1.5, 1.75, 1.875, y∞ = 2).
#[test]
fn response_plot_discrete_stairs_input_and_values_in_place() {
    use pulso::plot::PlotKind::Response;
    let body = json!({"system": {"num": [1.0], "den": [1.0, -0.5], "ts": 1.0},
        "input": {"kind": "step"}, "t_final": 4.0});
    let svg = render(Response, body);
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert_eq!(doc.root_element().attribute("data-kind"), Some("response"));
    let cls = classes(&doc);
    for want in [
        "trace-0",
        "trace-1",
        "input",
        "samples-0",
        "samples-1",
        "final-value",
        "legend",
        "info",
    ] {
        assert!(has(&cls, want), "lacks {want}: {cls:?}");
    }
    assert!(!has(&cls, "dirac"), "{cls:?}");
    let t = texts(&doc);
    for want in [
        "u[k] = 1 (step)",
        "y: G(z) = ",
        "y∞ = 2",
        "time t (s)",
        "output y(t), input u(t)",
    ] {
        assert!(t.contains(want), "lacks text {want}: {t}");
    }
    // one y trace: stairs (every segment horizontal or vertical), corners at (t_k, y_k)
    // (the longest trace-0 polyline: the others are the legend's and the footer's samples)
    let longest = |c: &str| polylines(&doc, c).into_iter().max_by_key(Vec::len).unwrap();
    let y = &longest("trace-0");
    for w in y.windows(2) {
        assert!(w[0].0 == w[1].0 || w[0].1 == w[1].1, "not a stair: {w:?}");
    }
    // the corners after each rise are the samples: x_k - x_0 = k (x_1 - x_0), and
    // (py_k - py_0) / (py_1 - py_0) = y_k / y_1
    let tops: Vec<(f64, f64)> = std::iter::once(y[0])
        .chain(y.windows(2).filter(|w| w[0].0 == w[1].0).map(|w| w[1]))
        .collect();
    let want = [0.0, 1.0, 1.5, 1.75, 1.875];
    assert_eq!(tops.len(), want.len(), "{tops:?}");
    let (x0, p0) = tops[0];
    let (dx, dp) = (tops[1].0 - x0, tops[1].1 - p0);
    for (k, (&(x, p), w)) in tops.iter().zip(want).enumerate() {
        assert!(
            (x - x0 - k as f64 * dx).abs() <= 1.0,
            "x of sample {k}: {x}"
        );
        assert!(
            (p - p0 - w * dp).abs() <= 1.0,
            "y of sample {k}: {p} vs {}",
            p0 + w * dp
        );
    }
    assert!(dp < 0.0, "larger values are higher up");
    // the input u = 1 lies at y = 1's height, from t = 0 to t = 4
    let u = longest("input");
    assert!(!u.is_empty());
    for &(_, p) in &u {
        assert!(
            (p - tops[1].1).abs() <= 1.0,
            "u at {p}, y = 1 at {}",
            tops[1].1
        );
    }
    assert!(
        (u.first().unwrap().0 - x0).abs() <= 1.0
            && (u.last().unwrap().0 - (x0 + 4.0 * dx)).abs() <= 1.0
    );
    // one marker per sample of y and of u (5 instants)
    let markers = |c: &str| {
        doc.descendants()
            .filter(|n| {
                n.attribute("class")
                    .is_some_and(|x| x.split_whitespace().any(|x| x == c))
            })
            .count()
    };
    assert_eq!(markers("output-samples"), 5);
    assert_eq!(markers("input-samples"), 5);
    // the final value line at y = 2
    let fv = polylines(&doc, "final-value").concat();
    assert!(
        fv.iter().all(|&(_, p)| (p - (p0 + 2.0 * dp)).abs() <= 1.0),
        "{fv:?}"
    );
    let d = desc_of(&doc);
    assert!(
        d.contains("from rest") && d.contains("stairs") && d.contains("y∞ 2"),
        "{d}"
    );
}

/// A continuous response is a line (not stairs) with no sample markers; initial conditions
/// are stated; a ramp has no final value (no final-value line); a biproper impulse has its
/// Dirac parts drawn as arrows with their weights; labels name the two traces.
#[test]
fn response_plot_continuous_lines_initial_conditions_and_diracs() {
    use pulso::plot::PlotKind::Response;
    let svg = render(
        Response,
        json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "input": {"kind": "ramp", "amplitude": 2.0},
            "initial": {"output": [1.0]}, "t_final": 5.0, "dt": 0.05,
            "plot": {"labels": ["plant", "reference"]}}),
    );
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let cls = classes(&doc);
    assert!(
        !has(&cls, "samples-0") && !has(&cls, "final-value"),
        "{cls:?}"
    );
    let y = polylines(&doc, "trace-0").concat();
    assert!(
        y.windows(2).any(|w| w[0].0 != w[1].0 && w[0].1 != w[1].1),
        "a continuous response is a line"
    );
    let t = texts(&doc);
    assert!(t.contains("plant") && t.contains("reference"), "{t}");
    assert!(
        t.contains("y∞ — (no limit)") && t.contains("from y(0⁻), y′(0⁻), … = 1"),
        "{t}"
    );
    // (2s + 1)/(s + 1), A = 3: 3·δ(t) in, 6·δ(t) + y(t) = -3 e^-t out
    let svg = render(
        Response,
        json!({"system": {"num": [2.0, 1.0], "den": [1.0, 1.0]}, "input": {"kind": "impulse", "amplitude": 3.0}}),
    );
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let cls = classes(&doc);
    assert!(
        has(&cls, "dirac-input") && has(&cls, "dirac-output"),
        "{cls:?}"
    );
    let t = texts(&doc);
    assert!(
        t.contains("3·δ(t)") && t.contains("6·δ(t)") && t.contains("u(t) = 3·δ(t) (impulse)"),
        "{t}"
    );
    // the output arrow is twice as tall as the input's, both from y = 0
    let arrow = |c: &str| polylines(&doc, c).concat();
    let (a_in, a_out) = (arrow("dirac-input"), arrow("dirac-output"));
    let h = |a: &[(f64, f64)]| a[0].1 - a[a.len() - 1].1;
    assert!((a_in[0].1 - a_out[0].1).abs() <= 1.0, "both start at 0");
    assert!(
        (h(&a_out) - 2.0 * h(&a_in)).abs() <= 2.0,
        "{a_in:?} {a_out:?}"
    );
}

/// Bad response-plot bodies are the simulate operation's problems (or /plot/...), over HTTP;
/// a good one is an SVG.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn response_plot_over_http_and_its_problems() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let good = json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "sine", "frequency": 2.0}, "t_final": 10});
    let svg = post_raw(&c, &base, "/v1/plot/response", &good).await;
    let cls = check_svg(&svg, "response");
    assert!(has(&cls, "trace-0") && has(&cls, "input"), "{cls:?}");
    for (body, field) in [
        (
            json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "chirp"}}),
            "/input/kind",
        ),
        (
            json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "step"}, "initial": {"output": [1, 2]}}),
            "/initial/output",
        ),
        (
            json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "step"}, "plot": {"overlay": [{"expr": "1/(s+2)"}]}}),
            "/plot/overlay",
        ),
        (
            json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "step"}, "plot": {"c2d": {"ts": 0.1}}}),
            "/plot/c2d",
        ),
        (
            json!({"system": {"expr": "1/(s+1)"}, "input": {"kind": "step"}, "plot": {"labels": ["a", "b", "c"]}}),
            "/plot/labels",
        ),
    ] {
        let (status, p) = problem(&c, &base, "/v1/plot/response", &body).await;
        assert_eq!(status, 400, "{body}: {p}");
        assert_eq!(p["field"], field, "{body}: {p}");
    }
    srv.shutdown().await;
}

/// The response plot over gRPC (`Plot` with kind "response" and a `SimulateRequest`) is the
/// SVG of `POST /v1/plot/response` byte for byte; a step request under kind "response" is
/// refused at `/simulate`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_response_plot_answers_the_http_bytes() {
    let srv = spawn(ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = client();
    let body = json!({"system": {"expr": "0.5/(z-0.5)", "ts": 0.5},
                      "input": {"kind": "ramp", "amplitude": 2}, "n_points": 20,
                      "initial": {"output": [1]}, "plot": {"width": 640, "height": 400}});
    let http = post_raw(&c, &base, "/v1/plot/response", &body).await;
    assert_eq!(http.status, 200);
    let mut g = AnalysisServiceClient::connect(format!("http://{}", srv.grpc_addr))
        .await
        .unwrap();
    let system = pb::System {
        expr: Some("0.5/(z-0.5)".into()),
        ts: Some(0.5),
        ..Default::default()
    };
    let req = pb::PlotRequest {
        kind: "response".into(),
        request: Some(pb::plot_request::Request::Simulate(pb::SimulateRequest {
            system: Some(system.clone()),
            input: Some(pb::SimulateInput {
                kind: "ramp".into(),
                amplitude: Some(2.0),
                ..Default::default()
            }),
            initial: Some(pb::SimulateInitial {
                output: vec![1.0],
                state: vec![],
            }),
            n_points: Some(20),
            ..Default::default()
        })),
        plot: Some(pb::PlotOptions {
            width: Some(640),
            height: Some(400),
            ..Default::default()
        }),
    };
    let r = g.plot(req).await.unwrap().into_inner();
    assert_eq!(r.content_type, "image/svg+xml");
    assert_eq!(String::from_utf8(r.svg).unwrap(), http.body);

    let wrong = pb::PlotRequest {
        kind: "response".into(),
        request: Some(pb::plot_request::Request::Step(pb::StepRequest {
            system: Some(system),
            ..Default::default()
        })),
        plot: None,
    };
    let e = g.plot(wrong).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().starts_with("/simulate"), "{}", e.message());
    srv.shutdown().await;
}
