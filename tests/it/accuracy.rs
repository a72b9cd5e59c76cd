//! Issue 13: the seven classes of disagreement with the reference definitions
//! (docs/CONVENTIONS.md §4b, §5), each checked against closed forms or an independent
//! computation, through `api::execute` (the path every door uses) and, where the
//! representation differs per door (nulls in `frequency`), over HTTP, gRPC and batch.

use proptest::prelude::*;
use pulso::api::{Limits, Op, Request, execute};
use serde_json::{Value, json};

fn run(op: Op, body: Value) -> Result<Value, pulso::error::ApiError> {
    let req = Request::from_value(op, body)?;
    let resp = execute(&req, &Limits::default())?;
    Ok(serde_json::to_value(resp).unwrap())
}

fn ok(op: Op, body: Value) -> Value {
    run(op, body.clone()).unwrap_or_else(|e| panic!("{body}: {e:?}"))
}

fn close(got: f64, want: f64, rel: f64, abs: f64) -> bool {
    (got - want).abs() <= abs + rel * want.abs()
}

#[track_caller]
fn assert_num(v: &Value, want: f64, rel: f64, abs: f64, what: &str) {
    let got = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: expected {want}, got {v}"));
    assert!(
        close(got, want, rel, abs),
        "{what}: got {got}, want {want} (diff {:e})",
        got - want
    );
}

// ------------------------------------------------------------------------------------
// class 1: biproper step responses (the jump y(tau) = amplitude D)
// ------------------------------------------------------------------------------------

/// Step info of `A (a s + b)/(s + c)` delayed by `tau`, in closed form: for t >= tau,
/// `y = A (k + (a - k) e^{-c (t - tau)})` with `k = b/c` (monotone), y = 0 before.
/// Returns the expected info object (CONVENTIONS §5) on [0, t_last].
fn first_order_biproper_info(a: f64, b: f64, c: f64, amp: f64, tau: f64, t_last: f64) -> Value {
    let k = b / c;
    let (y0, yf) = (amp * a, amp * k);
    let y = |t: f64| {
        if t < tau {
            0.0
        } else {
            amp * (k + (a - k) * (-c * (t - tau)).exp())
        }
    };
    // the time after tau at which y reaches level v (None if never on (tau, inf))
    let reach = |v: f64| -> Option<f64> {
        let r = (v - yf) / (y0 - yf);
        (r > 0.0 && r < 1.0).then(|| tau - r.ln() / c)
    };
    let sgn = yf.signum();
    let (yl, yh, beta) = (0.1 * yf, 0.9 * yf, 0.02 * yf.abs());
    let t_hi = if sgn * (y0 - yh) >= 0.0 {
        tau
    } else {
        reach(yh).unwrap()
    };
    let t_lo = if sgn * (y0 - yl) >= 0.0 {
        tau
    } else {
        reach(yl).unwrap()
    };
    let settling = if (y0 - yf).abs() <= beta {
        tau
    } else {
        reach(yf + (y0 - yf).signum() * beta).unwrap()
    };
    let (lo, hi) = {
        let (u, v) = (y(t_hi), y(t_last));
        (u.min(v), u.max(v))
    };
    let (peak, peak_time) = if y0.abs() >= y(t_last).abs() {
        (y0.abs(), tau)
    } else {
        (y(t_last).abs(), t_last)
    };
    let maxs = (sgn * y0).max(sgn * y(t_last)).max(0.0);
    let mins = (sgn * y0).min(sgn * y(t_last)).min(0.0);
    json!({
        "rise_time": t_hi - t_lo,
        "settling_time": settling,
        "settling_min": lo,
        "settling_max": hi,
        "overshoot": (100.0 * (maxs - yf.abs()) / yf.abs()).max(0.0),
        "undershoot": (-100.0 * mins / yf.abs()).max(0.0),
        "peak": peak,
        "peak_time": peak_time,
        "steady_state": yf,
    })
}

#[track_caller]
fn assert_info(got: &Value, want: &Value, ctx: &str) {
    for (k, w) in want.as_object().unwrap() {
        let g = &got[k];
        let w = w.as_f64().unwrap();
        // event times of a monotone exponential are found to ~1e-12 relative
        assert_num(g, w, 1e-9, 1e-9, &format!("{ctx}: {k}"));
    }
}

#[test]
fn class1_biproper_first_order_every_field_closed_form() {
    // (a, b, c): jump beyond y_hi (falling to y_f), inside (y_lo, y_hi), below y_lo,
    // within the settling band, of the wrong sign (non-minimum phase), exactly y_f
    let shapes = [
        (6.25, 2.0 * 3.77, 2.0),
        (0.5, 1.0, 1.0),
        (0.05, 1.0, 1.0),
        (1.01, 1.0, 1.0),
        (0.99, 1.0, 1.0),
        (-2.0, 1.0, 1.0),
        (1.5, 3.0, 3.0),
    ];
    let (t_final, dt) = (12.0, 0.1);
    for &(a, b, c) in &shapes {
        for amp in [1.0, -2.5] {
            for tau in [0.0, 0.35] {
                let body = json!({
                    "system": {"num": [a, b], "den": [1.0, c], "delay": tau},
                    "t_final": t_final, "dt": dt, "amplitude": amp,
                });
                let r = ok(Op::Step, body);
                let t_last = r["t"].as_array().unwrap().last().unwrap().as_f64().unwrap();
                let want = first_order_biproper_info(a, b, c, amp, tau, t_last);
                assert_info(
                    &r["info"],
                    &want,
                    &format!("({a} s + {b})/(s + {c}), amplitude {amp}, delay {tau}"),
                );
            }
        }
    }
}

#[test]
fn class1_pure_gain_steps_to_its_value() {
    for (k, tau) in [(2.0f64, 0.0), (2.0, 0.5), (-3.0, 0.25)] {
        let r = ok(
            Op::Step,
            json!({"system": {"num": [k], "den": [1.0], "delay": tau}, "t_final": 2.0, "dt": 0.1}),
        );
        let want = json!({
            "rise_time": 0.0, "settling_time": tau, "settling_min": k, "settling_max": k,
            "overshoot": 0.0, "undershoot": 0.0, "peak": k.abs(), "peak_time": tau,
            "steady_state": k,
        });
        assert_info(&r["info"], &want, &format!("{k} delayed {tau}"));
    }
    // the expression form
    let r = ok(Op::Step, json!({"system": {"expr": "2/1"}}));
    assert_eq!(r["info"]["settling_min"], json!(2.0));
    assert_eq!(r["info"]["settling_max"], json!(2.0));
}

#[test]
fn class1_biproper_oscillating_settling_extremes_are_values_of_y() {
    // y jumps to D = 2 (beyond y_hi = 0.9) and rings around y_f = 1; settling_min/max are
    // the extremes of y over [t_hi, t_final] = [0, t_final], the jump included: compare
    // with a dense sampling of the same exact response
    let sys = json!({"num": [2.0, 0.5, 1.0], "den": [1.0, 0.4, 1.0]});
    let r = ok(
        Op::Step,
        json!({"system": sys, "t_final": 30.0, "dt": 0.05}),
    );
    let dense = ok(
        Op::Step,
        json!({"system": sys, "t_final": 30.0, "dt": 5e-4}),
    );
    let ys: Vec<f64> = dense["y"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let (mn, mx) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert_num(&r["info"]["settling_max"], mx, 1e-9, 1e-9, "settling_max");
    // the dense grid brackets each trough within dt: |y'| = 0 there, |y''| <= ~2
    assert_num(&r["info"]["settling_min"], mn, 0.0, 1e-6, "settling_min");
    assert!(r["info"]["settling_min"].as_f64().unwrap() <= mn + 1e-15);
    assert_num(&r["info"]["peak"], 2.0, 1e-12, 0.0, "peak");
    assert_num(&r["info"]["peak_time"], 0.0, 0.0, 0.0, "peak_time");
    assert_num(&r["info"]["rise_time"], 0.0, 0.0, 0.0, "rise_time");
    assert_num(&r["info"]["overshoot"], 100.0, 1e-12, 0.0, "overshoot");
}

// ------------------------------------------------------------------------------------
// class 7: the continuous step's extrema from the analytic response, whatever the grid
// ------------------------------------------------------------------------------------

#[test]
fn class7_peak_is_analytic_whatever_n_points() {
    // 1/(s^2 + 0.8 s + 1): zeta = 0.4, wn = 1: peak at pi/wd, overshoot e^{-zeta pi/sqrt(1-zeta^2)}
    let zeta: f64 = 0.4;
    let wd = (1.0 - zeta * zeta).sqrt();
    let tp = std::f64::consts::PI / wd;
    let os = (-zeta * std::f64::consts::PI / wd).exp();
    let sys = json!({"num": [1.0], "den": [1.0, 0.8, 1.0]});
    let fine = ok(Op::Step, json!({"system": sys}));
    for n in [3u64, 4, 5, 7, 11, 50] {
        let r = ok(Op::Step, json!({"system": sys, "n_points": n}));
        let i = &r["info"];
        assert_num(
            &i["peak"],
            1.0 + os,
            1e-10,
            0.0,
            &format!("n_points {n}: peak"),
        );
        assert_num(
            &i["peak_time"],
            tp,
            1e-9,
            0.0,
            &format!("n_points {n}: peak_time"),
        );
        assert_num(
            &i["overshoot"],
            100.0 * os,
            1e-9,
            0.0,
            &format!("n_points {n}: overshoot"),
        );
        // every other field as the default (fine) grid gives it
        for k in [
            "rise_time",
            "settling_time",
            "settling_min",
            "settling_max",
            "undershoot",
        ] {
            let w = fine["info"][k].as_f64().unwrap();
            assert_num(&i[k], w, 1e-9, 1e-12, &format!("n_points {n}: {k}"));
        }
        // the samples stay on the requested grid
        let t = r["t"].as_array().unwrap();
        assert_eq!(t.len() as u64, n);
        let dt = t[1].as_f64().unwrap();
        for (k, tk) in t.iter().enumerate() {
            assert!((tk.as_f64().unwrap() - k as f64 * dt).abs() <= 1e-12 * (1.0 + k as f64 * dt));
        }
    }
    // the figures
    let r = ok(Op::Step, json!({"system": sys, "n_points": 5}));
    assert_num(&r["info"]["peak"], 1.2538, 0.0, 5e-5, "peak");
    assert_num(&r["info"]["peak_time"], 3.428, 0.0, 5e-4, "peak_time");
    assert_num(&r["info"]["overshoot"], 25.38, 0.0, 5e-3, "overshoot");
}

#[test]
fn class7_settling_and_rise_between_coarse_grid_points() {
    // a lightly damped system on a grid of period ~ its oscillation: the band is left and
    // re-entered between grid points; the info equals the fine grid's
    let sys = json!({"num": [4.0], "den": [1.0, 0.4, 4.0], "delay": 0.3});
    let fine = ok(
        Op::Step,
        json!({"system": sys, "t_final": 40.0, "dt": 0.001}),
    );
    let coarse = ok(Op::Step, json!({"system": sys, "t_final": 40.0, "dt": 0.8}));
    for k in [
        "rise_time",
        "settling_time",
        "settling_min",
        "settling_max",
        "overshoot",
        "undershoot",
        "peak",
        "peak_time",
    ] {
        let w = fine["info"][k].as_f64().unwrap();
        assert_num(&coarse["info"][k], w, 1e-8, 1e-10, k);
    }
}

#[test]
fn class7_discrete_stays_sample_based() {
    // 0.5/(z - 0.5) at T = 1: y_k = 1 - 0.5^k; peak is the last sample, not a limit
    let r = ok(
        Op::Step,
        json!({"system": {"num": [0.5], "den": [1.0, -0.5], "ts": 1.0}, "n_points": 4}),
    );
    assert_num(&r["info"]["peak"], 0.875, 0.0, 1e-15, "peak");
    assert_num(&r["info"]["peak_time"], 3.0, 0.0, 0.0, "peak_time");
}

// ------------------------------------------------------------------------------------
// class 2: frequency at w = 0, nulls where |G| is infinite
// ------------------------------------------------------------------------------------

#[track_caller]
fn assert_point(r: &Value, i: usize, want: [Option<f64>; 5], ctx: &str) {
    for (k, w) in ["magnitude", "magnitude_db", "phase", "real", "imag"]
        .iter()
        .zip(want)
    {
        let g = &r[*k][i];
        match w {
            None => assert!(g.is_null(), "{ctx}: {k}[{i}] = {g}, want null"),
            Some(w) => assert_num(g, w, 1e-12, 1e-14, &format!("{ctx}: {k}[{i}]")),
        }
    }
}

fn freq(system: Value, w: &[f64]) -> Value {
    ok(Op::Frequency, json!({"system": system, "frequencies": w}))
}

#[test]
fn class2_frequency_at_dc_and_on_poles() {
    let db = |m: f64| 20.0 * m.log10();
    // G(0) finite, positive and negative
    let r = freq(json!({"num": [2.0], "den": [1.0, 1.0]}), &[0.0, 1.0]);
    assert_point(
        &r,
        0,
        [Some(2.0), Some(db(2.0)), Some(0.0), Some(2.0), Some(0.0)],
        "2/(s+1)",
    );
    assert_point(
        &r,
        1,
        [
            Some(2f64.sqrt()),
            Some(db(2f64.sqrt())),
            Some(-45.0),
            Some(1.0),
            Some(-1.0),
        ],
        "2/(s+1)",
    );
    let r = freq(json!({"num": [-3.0], "den": [1.0, 2.0]}), &[0.0, 2.0]);
    assert_point(
        &r,
        0,
        [Some(1.5), Some(db(1.5)), Some(180.0), Some(-1.5), Some(0.0)],
        "-3/(s+2)",
    );
    assert_num(&r["phase"][1], 135.0, 1e-12, 0.0, "-3/(s+2) phase at 2");
    // an integrator: null at 0, the phase branch starts at the first finite point
    let r = freq(json!({"num": [1.0], "den": [1.0, 1.0, 0.0]}), &[0.0, 0.5]);
    assert_point(&r, 0, [None; 5], "1/(s(s+1))");
    assert_num(
        &r["phase"][1],
        -90.0 - 0.5f64.atan().to_degrees(),
        1e-12,
        0.0,
        "1/(s(s+1)) phase",
    );
    // a zero at s = 0: |G(0)| = 0 (dB null: -inf), phase the limit from the right (+90)
    let r = freq(json!({"num": [1.0, 0.0], "den": [1.0, 1.0]}), &[0.0, 1.0]);
    assert_point(
        &r,
        0,
        [Some(0.0), None, Some(90.0), Some(0.0), Some(0.0)],
        "s/(s+1)",
    );
    assert_num(&r["phase"][1], 45.0, 1e-12, 0.0, "s/(s+1) phase at 1");
    // a pole on the imaginary axis at the requested frequency
    let r = freq(
        json!({"num": [1.0], "den": [1.0, 0.0, 1.0]}),
        &[0.5, 1.0, 2.0],
    );
    assert_point(&r, 1, [None; 5], "1/(s^2+1) at 1");
    assert_num(&r["magnitude"][2], 1.0 / 3.0, 1e-12, 0.0, "1/(s^2+1) at 2");
    // discrete: G(1), with and without a pole at z = 1 (coefficients that do not sum to 0
    // exactly: (z-1)(z-0.3) = z^2 - 1.3 z + 0.3)
    let r = freq(
        json!({"num": [0.5], "den": [1.0, -0.5], "ts": 0.1}),
        &[0.0, 1.0],
    );
    assert_point(
        &r,
        0,
        [Some(1.0), Some(0.0), Some(0.0), Some(1.0), Some(0.0)],
        "0.5/(z-0.5)",
    );
    let r = freq(
        json!({"num": [0.7], "den": [1.0, -1.3, 0.3], "ts": 0.1}),
        &[0.0, 1.0],
    );
    assert_point(&r, 0, [None; 5], "0.7/((z-1)(z-0.3))");
    assert!(r["magnitude"][1].as_f64().unwrap().is_finite());
    // a delay changes nothing at 0
    let r = freq(
        json!({"num": [2.0], "den": [1.0, 1.0], "delay": 0.7}),
        &[0.0],
    );
    assert_point(
        &r,
        0,
        [Some(2.0), Some(db(2.0)), Some(0.0), Some(2.0), Some(0.0)],
        "delayed",
    );
    // negative frequencies stay errors, naming the element
    let e = run(
        Op::Frequency,
        json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "frequencies": [0.0, -1.0]}),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("/frequencies/1"), "{e:?}");
}

/// The frequency answer with nulls through every door: `api::execute`, HTTP JSON, gRPC
/// (lists of `google.protobuf.Value`, whose canonical JSON is the HTTP body), the batch
/// binary, and the Bode and Nyquist plots (which draw the finite points).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn class2_frequency_nulls_over_every_door() {
    use pulso::grpc::convert::value_to_json;
    use pulso::grpc::pb;
    use std::io::Write;
    use std::process::{Command, Stdio};

    let body =
        json!({"system": {"num": [1.0], "den": [1.0, 1.0, 0.0]}, "frequencies": [0.0, 0.5, 2.0]});
    let direct = ok(Op::Frequency, body.clone());
    assert!(direct["magnitude"][0].is_null() && direct["phase"][0].is_null());
    let parts = ["magnitude", "magnitude_db", "phase", "real", "imag"];

    // HTTP
    let srv = crate::http::spawn(pulso::config::ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let r = c
        .post(format!("{base}/v1/frequency"))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let over_http: Value = r.json().await.unwrap();
    for k in parts {
        assert_eq!(over_http[k], direct[k], "HTTP {k}");
    }
    // plots: the finite points are drawn, nothing is NaN
    for kind in ["bode", "nyquist"] {
        let r = c
            .post(format!("{base}/v1/plot/{kind}"))
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status().as_u16(), 200, "{kind}");
        let svg = r.text().await.unwrap();
        roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{kind}: {e}"));
        for bad in ["NaN", "inf,", ",inf", "-inf", " inf "] {
            if let Some(i) = svg.find(bad) {
                panic!(
                    "{kind}: {bad} in {}",
                    &svg[i.saturating_sub(100)..(i + 300).min(svg.len())]
                );
            }
        }
    }
    srv.shutdown().await;

    // gRPC
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let service = pulso::service::Service::new(&pulso::service::ServiceConfig::default()).unwrap();
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let handle = tokio::spawn(pulso::grpc::serve_with_health(
        listener,
        service,
        None,
        Default::default(),
        tonic_health::server::HealthReporter::new(),
        async move {
            let _ = rx.await;
        },
    ));
    let mut client =
        pb::analysis_service_client::AnalysisServiceClient::connect(format!("http://{addr}"))
            .await
            .unwrap();
    let got = client
        .frequency(pb::FrequencyRequest {
            system: Some(pb::System {
                num: vec![1.0],
                den: vec![1.0, 1.0, 0.0],
                ..Default::default()
            }),
            frequencies: vec![0.0, 0.5, 2.0],
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let lists = [
        got.magnitude,
        got.magnitude_db,
        got.phase,
        got.real,
        got.imag,
    ];
    for (k, list) in parts.iter().zip(lists) {
        let as_json: Vec<Value> = list
            .into_iter()
            .map(|v| value_to_json(v, "/").unwrap())
            .collect();
        assert_eq!(Value::Array(as_json), direct[*k], "gRPC {k}");
    }
    let _ = stop.send(());
    handle.await.unwrap().unwrap();

    // the batch binary
    let line = json!({"id": "dc", "op": "frequency", "params": body}).to_string() + "\n";
    let mut child = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .arg("batch")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(line.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let res: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(res["ok"], json!(true), "{res}");
    for k in parts {
        assert_eq!(res["result"][k], direct[k], "batch {k}");
    }
}

// ------------------------------------------------------------------------------------
// class 3: modes of poles on the boundary
// ------------------------------------------------------------------------------------

#[test]
fn class3_boundary_poles_are_exactly_on_it_in_modes() {
    let an = |sys: Value| ok(Op::Analyze, json!({"system": sys}));
    // a pole a residual away from s = 0: s (s + 1) + 1e-17
    let r = an(json!({"num": [1.0], "den": [1.0, 1.0, 1e-17]}));
    let m = r["modes"].as_array().unwrap();
    let at0 = m
        .iter()
        .find(|m| m["pole"]["re"].as_f64().unwrap().abs() < 1e-6)
        .unwrap();
    assert_eq!(at0["natural_frequency"], json!(0.0), "{at0}");
    assert!(at0["damping"].is_null(), "{at0}");
    assert!(at0["time_constant"].is_null(), "{at0}");
    assert_eq!(r["marginal"], json!(true));
    assert_eq!(r["stable"], json!(false));
    // a pair a residual off the imaginary axis: s^2 + 1e-17 s + 4
    let r = an(json!({"num": [1.0], "den": [1.0, 1e-17, 4.0]}));
    for m in r["modes"].as_array().unwrap() {
        assert!(m["time_constant"].is_null(), "{m}");
        assert_eq!(m["damping"], json!(0.0), "{m}");
        assert_num(&m["natural_frequency"], 2.0, 1e-12, 0.0, "wn");
    }
    assert_eq!(r["marginal"], json!(true));
    // discrete: z = 1 + 1e-12 (on z = 1 by the tolerance) and a pair on the unit circle
    let p = 1.0 + 1e-12;
    let r = an(json!({"num": [1.0], "den": [1.0, -p], "ts": 0.1}));
    let m = &r["modes"][0];
    assert_eq!(m["natural_frequency"], json!(0.0), "{m}");
    assert!(
        m["damping"].is_null() && m["time_constant"].is_null(),
        "{m}"
    );
    assert_eq!(r["marginal"], json!(true));
    let (rho, th) = (1.0 + 1e-9, 0.5f64);
    let r = an(
        json!({"zeros": [], "poles": [{"re": rho * th.cos(), "im": rho * th.sin()},
        {"re": rho * th.cos(), "im": -rho * th.sin()}], "gain": 1.0, "ts": 0.1}),
    );
    for m in r["modes"].as_array().unwrap() {
        assert!(m["time_constant"].is_null(), "{m}");
        assert_eq!(m["damping"], json!(0.0), "{m}");
        assert_num(&m["natural_frequency"], th / 0.1, 1e-12, 0.0, "wn");
    }
    assert_eq!(r["marginal"], json!(true));
    // a pole at z = 1 from coefficients that sum to a residual: (z-1)(z-0.3) = z^2 - 1.3 z
    // + 0.3 sums to -5.6e-17 in double; type 1, DC gain infinite (null), as frequency's G(1)
    let r = an(json!({"num": [0.7], "den": [1.0, -1.3, 0.3], "ts": 0.1}));
    assert_eq!(r["type"], json!(1), "{r}");
    assert!(r["dc_gain"].is_null(), "{r}");
    assert_eq!(r["marginal"], json!(true));
    let m = r["modes"].as_array().unwrap();
    assert!(
        m.iter()
            .any(|m| m["natural_frequency"] == json!(0.0) && m["damping"].is_null())
    );
    // just outside the tolerance: a genuine (huge) time constant, unstable, not marginal
    let r = an(json!({"num": [1.0], "den": [1.0, -1e-5]}));
    assert_num(&r["modes"][0]["time_constant"], -1e5, 1e-9, 0.0, "tc");
    assert_eq!(r["marginal"], json!(false));
}

// ------------------------------------------------------------------------------------
// class 5: z^-N that factors out is delay, not order
// ------------------------------------------------------------------------------------

#[test]
fn class5_negative_powers_that_factor_out_are_delay() {
    // z^-66 (0.2 + 0.1 z^-1)/(1 - 1.2 z^-1 + 0.35 z^-2) = z^-65 (0.2 z + 0.1)/(z^2 - 1.2 z + 0.35)
    let want = json!({"num": [0.2, 0.1], "den": [1.0, -1.2, 0.35], "ts": 0.1, "delay": 65});
    for expr in [
        "z^(-66) * (0.2 + 0.1*z^(-1))/(1 - 1.2*z^(-1) + 0.35*z^(-2))",
        "(0.2*z^(-66) + 0.1*z^(-67))/(1 - 1.2*z^(-1) + 0.35*z^(-2))",
        "(0.2*z^-66 + 0.1*z^-67) * (1 - 1.2*z^-1 + 0.35*z^-2)^-1",
    ] {
        let r = ok(Op::Analyze, json!({"system": {"expr": expr, "ts": 0.1}}));
        let s = &r["system"];
        assert_eq!(s["delay"].as_f64(), Some(65.0), "{expr}: {s}");
        assert_eq!(s["den"].as_array().unwrap().len(), 3, "{expr}: {s}");
        let c = ok(
            Op::Compare,
            json!({"reference": want, "candidate": {"expr": expr, "ts": 0.1}}),
        );
        assert_eq!(c["equivalent"], json!(true), "{expr}: {c}");
    }
    // grading a c2d answer with a 60-sample delay written in powers of z^-1
    let g = ok(
        Op::Grade,
        json!({
            "op": "c2d",
            "params": {"system": {"num": [1.0], "den": [1.0, 1.0], "delay": 6.0}, "ts": 0.1, "method": "zoh"},
            "answer": {"system": "z^(-61) * 0.09516258196404048/(1 - 0.9048374180359595*z^(-1))"},
        }),
    );
    assert_eq!(g["score"], json!(1.0), "{g:#}");
    // the delay limit still applies to delays
    let e = run(
        Op::Analyze,
        json!({"system": {"expr": "z^(-200000) * 0.5/(1 - 0.5*z^(-1))", "ts": 0.1}}),
    )
    .unwrap_err();
    assert!(e.message.contains("delay"), "{e:?}");
}

// ------------------------------------------------------------------------------------
// class 6: a stable system sampled slowly
// ------------------------------------------------------------------------------------

#[test]
fn class6_stable_system_sampled_slowly() {
    // 1/(s+1) at T = 1e6: (1 - e^-T)/(z - e^-T) = 1/z in double, for every exact method
    for (method, num) in [("zoh", 1.0), ("impulse", 0.0), ("pulse", 0.0)] {
        let r = ok(
            Op::C2d,
            json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": 1e6, "method": method}),
        );
        let s = &r["system"];
        if method == "zoh" {
            assert_eq!(s["num"], json!([num]), "{method}: {s}");
            assert_eq!(s["den"], json!([1.0, 0.0]), "{method}: {s}");
        } else {
            // T e^{0} z/(z - 0) -> impulse T, pulse 1: a static gain
            assert_eq!(s["den"].as_array().unwrap().len(), 1, "{method}: {s}");
        }
    }
    // a second-order lag: zoh at T = 1000 is 0.5/z (the step has settled in one sample)
    let r = ok(
        Op::C2d,
        json!({"system": {"num": [1.0], "den": [1.0, 3.0, 2.0]}, "ts": 1000.0, "method": "zoh"}),
    );
    assert_eq!(r["system"]["num"].as_array().unwrap().len(), 1, "{r}");
    assert_num(&r["system"]["num"][0], 0.5, 1e-14, 0.0, "num");
    assert_eq!(r["system"]["den"], json!([1.0, 0.0]));
    // stable, with a large norm and a fractional delay
    let r = ok(
        Op::C2d,
        json!({"system": {"num": [1.0], "den": [1.0, 1.0], "delay": 2.5e5}, "ts": 1e5, "method": "zoh"}),
    );
    assert_eq!(r["system"]["delay"].as_f64(), Some(2.0), "{r}");
    // unstable: e^{pT} with p T > 709 is out of range, below it is computed
    let e = run(
        Op::C2d,
        json!({"system": {"num": [1.0], "den": [1.0, -1.0]}, "ts": 710.0, "method": "zoh"}),
    )
    .unwrap_err();
    assert_eq!(e.kind, pulso::error::ErrorKind::OutOfRange, "{e:?}");
    let r = ok(
        Op::C2d,
        json!({"system": {"num": [1.0], "den": [1.0, -1.0]}, "ts": 700.0, "method": "zoh"}),
    );
    let p = 700f64.exp();
    assert_num(&r["system"]["den"][1], -p, 1e-12, 0.0, "den");
    assert_num(&r["system"]["num"][0], p - 1.0, 1e-12, 0.0, "num");
}

// ------------------------------------------------------------------------------------
// class 4: discrete step samples on clustered poles near z = 1
// ------------------------------------------------------------------------------------

/// A high-precision reference: fixed point with 2^-400 resolution on big integers, in
/// which every double (a dyadic rational) and every product of one with a fixed-point
/// value is exact up to one truncation of 2^-400: 340 bits more than a double.
mod exact {
    use num_bigint::BigInt;
    use num_traits::{ToPrimitive, Zero};

    const P: i64 = 400;

    /// `x = m 2^e` with an integer mantissa m.
    fn parts(x: f64) -> (i64, i64) {
        if x == 0.0 {
            return (0, 0);
        }
        let bits = x.to_bits();
        let sign = if bits >> 63 == 1 { -1 } else { 1 };
        let exp = ((bits >> 52) & 0x7ff) as i64;
        let frac = (bits & ((1u64 << 52) - 1)) as i64;
        let (m, e) = if exp == 0 {
            (frac, -1074)
        } else {
            (frac | (1i64 << 52), exp - 1075)
        };
        (sign * m, e)
    }

    fn shift(v: BigInt, by: i64) -> BigInt {
        if by >= 0 {
            v << (by as usize)
        } else {
            v >> ((-by) as usize)
        }
    }

    /// `c * y` for a double c and a fixed-point y.
    fn mul(c: f64, y: &BigInt) -> BigInt {
        let (m, e) = parts(c);
        shift(y * BigInt::from(m), e)
    }

    fn fixed(x: f64) -> BigInt {
        let (m, e) = parts(x);
        shift(BigInt::from(m), e + P)
    }

    fn to_f64(y: &BigInt) -> f64 {
        if y.is_zero() {
            return 0.0;
        }
        // the top 64 bits, then one rounding to a double (2^-64 relative before it)
        let excess = (y.bits() as i64 - 64).max(0);
        let top = (y >> (excess as usize)).to_i128().unwrap() as f64;
        top * 2f64.powi((excess - P) as i32)
    }

    /// `y_k = sum_i b_i u_{k-lag-i} - sum_{i>=1} a_i y_{k-i}` for a unit step u (a monic),
    /// each sample rounded to a double at the end only.
    pub fn step(b: &[f64], a: &[f64], lag: usize, count: usize) -> Vec<f64> {
        let mut y: Vec<BigInt> = Vec::with_capacity(count);
        for k in 0..count {
            let mut acc = BigInt::zero();
            for (i, &bi) in b.iter().enumerate() {
                if k >= lag + i {
                    acc += fixed(bi);
                }
            }
            for i in 1..a.len() {
                if k >= i {
                    acc -= mul(a[i], &y[k - i]);
                }
            }
            y.push(acc);
        }
        y.iter().map(to_f64).collect()
    }

    #[test]
    fn fixed_point_round_trips_doubles() {
        for x in [1.0, -0.3, 1e-7, 6.25, -1234.5678e10, 1e-100] {
            assert_eq!(to_f64(&fixed(x)), x, "{x}");
        }
        // 0.1 * 3 exactly, then rounded once: the nearest double to 0.1*3 (not 0.1+0.1+0.1)
        let y = mul(0.1, &fixed(3.0));
        assert_eq!(to_f64(&y), 0.30000000000000004);
    }
}

/// The plain double-precision direct-form recursion on the same coefficients.
fn plain_step(b: &[f64], a: &[f64], lag: usize, count: usize) -> Vec<f64> {
    let mut y = vec![0.0; count];
    for k in 0..count {
        let mut acc = 0.0;
        for (i, bi) in b.iter().enumerate() {
            if k >= lag + i {
                acc += bi;
            }
        }
        for i in 1..a.len() {
            if k >= i {
                acc -= a[i] * y[k - i];
            }
        }
        y[k] = acc;
    }
    y
}

fn poly_from_real_roots(r: &[f64]) -> Vec<f64> {
    let mut c = vec![1.0];
    for &p in r {
        let mut n = vec![0.0; c.len() + 1];
        for (i, &v) in c.iter().enumerate() {
            n[i] += v;
            n[i + 1] -= p * v;
        }
        c = n;
    }
    c
}

/// pulso's discrete step samples against the exact recursion and the plain one: the max
/// error of pulso's is no larger, and every sample within 1 ulp of the exact value.
fn check_discrete_accuracy(b: &[f64], a: &[f64], count: usize) -> Result<(f64, f64), String> {
    let r = ok(
        Op::Step,
        json!({"system": {"num": b, "den": a, "ts": 0.01}, "n_points": count}),
    );
    let got: Vec<f64> = r["y"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let lag = a.len() - b.len();
    let exact = exact::step(b, a, lag, count);
    let plain = plain_step(b, a, lag, count);
    let (mut ep, mut eq) = (0.0f64, 0.0f64);
    for k in 0..count {
        let e_pulso = (got[k] - exact[k]).abs();
        let e_plain = (plain[k] - exact[k]).abs();
        let ulp = f64::EPSILON * exact[k].abs().max(f64::MIN_POSITIVE);
        if e_pulso > ulp {
            return Err(format!(
                "sample {k}: pulso {} vs exact {} (err {e_pulso:e} > 1 ulp {ulp:e})",
                got[k], exact[k]
            ));
        }
        ep = ep.max(e_pulso);
        eq = eq.max(e_plain);
    }
    if ep > eq {
        return Err(format!("max error pulso {ep:e} > plain {eq:e}"));
    }
    Ok((ep, eq))
}

#[test]
fn class4_sampled_servo_clustered_poles() {
    // four poles around 0.92 (a 4th-order servo sampled fast), DC gain a 1e-7/1e-7 ratio
    let a = poly_from_real_roots(&[0.9213, 0.9207, 0.9191, 0.9179]);
    let s: f64 = a.iter().sum();
    // numerator with the same tiny sum as the denominator: DC gain ~ 1
    let b0 = [1.3e-5, -2.1e-5, 0.2e-5];
    let bs: f64 = b0.iter().sum();
    let b: Vec<f64> = b0.iter().map(|v| v * s / bs).collect();
    let (ep, eq) = check_discrete_accuracy(&b, &a, 545).unwrap();
    assert!(ep <= eq, "{ep:e} vs {eq:e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::cases(48)))]

    /// Random clustered real poles near z = 1 (spread 1e-4..1e-2 around a centre in
    /// [0.9, 0.999]), order 2-6, a random numerator: pulso's step samples are no further
    /// from the exact recursion than the plain double recursion, and within 1 ulp.
    #[test]
    fn class4_clustered_poles_as_accurate_as_the_recursion(
        centre in 0.9f64..0.999,
        spread in 1e-4f64..1e-2,
        offsets in prop::collection::vec(-1.0f64..1.0, 2..=6),
        nums in prop::collection::vec(-1.0f64..1.0, 1..=3),
        count in 50usize..300,
    ) {
        let roots: Vec<f64> = offsets.iter().map(|o| (centre + spread * o).min(0.99999)).collect();
        let a = poly_from_real_roots(&roots);
        let b: Vec<f64> = nums.iter().take(roots.len()).cloned().collect();
        prop_assume!(b.iter().any(|v| *v != 0.0) && b[0] != 0.0);
        check_discrete_accuracy(&b, &a, count).map_err(TestCaseError::fail)?;
    }
}
