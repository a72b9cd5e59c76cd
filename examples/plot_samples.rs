//! Writes sample plots (SVG) to a directory, for looking at them and for comparing the
//! pictures before and after a change to the renderers:
//!
//! ```text
//! cargo run --example plot_samples -- /tmp/pulso-plots
//! ```
//!
//! Each file is `NAME.svg`; one line per picture (name, bytes, render time) goes to stdout.
//! `diff -r` of two such directories shows exactly which pictures a change touched.

use pulso::api::Limits;
use pulso::plot::{PlotKind, PlotRequest, render};
use serde_json::{Value, json};

/// The sample pictures: name, kind, body (as POST /v1/plot/{kind} takes it).
fn cases() -> Vec<(&'static str, PlotKind, Value)> {
    let g = json!({"expr": "5*exp(-1.3*s)/(s+3)^2"});
    let loop3 = json!({"num": [25.0], "den": [1.0, 10.0, 10.0, 10.0]});
    vec![
        (
            "step",
            PlotKind::Step,
            json!({"system": g, "plot": {"c2d": {"ts": 1, "method": "pulse"}}}),
        ),
        (
            "step-zoh",
            PlotKind::Step,
            json!({"system": {"expr": "4/(s^2+1.2*s+4)"}, "plot": {"c2d": {"ts": 0.3, "method": "zoh"}}}),
        ),
        (
            "step-small",
            PlotKind::Step,
            json!({"system": g, "plot": {"c2d": {"ts": 1, "method": "pulse"}, "width": 300, "height": 200}}),
        ),
        (
            "response-discrete-ramp",
            PlotKind::Response,
            json!({"system": {"expr": "0.5/(z-0.5)", "ts": 0.5}, "input": {"kind": "ramp", "amplitude": 2},
                   "n_points": 20, "initial": {"output": [1]}}),
        ),
        (
            "response-continuous-sine",
            PlotKind::Response,
            json!({"system": {"expr": "1/(s^2+s+1)"}, "input": {"kind": "sine", "frequency": 2}, "t_final": 10}),
        ),
        (
            "response-impulse-biproper",
            PlotKind::Response,
            json!({"system": {"expr": "(s+2)/(s+1)"}, "input": {"kind": "impulse"}}),
        ),
        (
            "step-discrete",
            PlotKind::Step,
            json!({"system": {"expr": "0.3/(z-0.7)", "ts": 0.5}}),
        ),
        (
            "step-unstable",
            PlotKind::Step,
            json!({"system": {"expr": "1/(s-0.5)"}, "t_final": 4}),
        ),
        (
            "step-negative",
            PlotKind::Step,
            json!({"system": {"expr": "-2*(1-s)/(s^2+s+1)"}, "plot": {"overlay": [{"expr": "1/(s+1)"}]}}),
        ),
        (
            "step-ranges",
            PlotKind::Step,
            json!({"system": {"expr": "4/(s^2+1.2*s+4)"}, "t_final": 8, "settling_tolerance": 0.05,
                   "plot": {"x_range": [0, 6], "y_range": [-0.2, 1.6], "labels": ["plant"], "title": "Custom"}}),
        ),
        (
            "bode",
            PlotKind::Bode,
            json!({"system": loop3, "plot": {"c2d": {"ts": 0.2}}}),
        ),
        (
            "bode-small",
            PlotKind::Bode,
            json!({"system": loop3, "plot": {"width": 300, "height": 200}}),
        ),
        ("bode-delay", PlotKind::Bode, json!({"system": g})),
        (
            "bode-delay-c2d",
            PlotKind::Bode,
            json!({"system": g, "plot": {"c2d": {"ts": 1, "method": "pulse"}}}),
        ),
        (
            "bode-integrator",
            PlotKind::Bode,
            json!({"system": {"expr": "2/(s*(s+4))", "ts": null}}),
        ),
        (
            "bode-narrow",
            PlotKind::Bode,
            json!({"system": loop3, "w_min": 0.5, "w_max": 20}),
        ),
        (
            "bode-nomargins",
            PlotKind::Bode,
            json!({"system": loop3, "plot": {"margins": false, "x_range": [0.01, 1000]}}),
        ),
        ("nyquist", PlotKind::Nyquist, json!({"system": loop3})),
        (
            "nyquist-integrator",
            PlotKind::Nyquist,
            json!({"system": {"expr": "2/(s*(s+1))"}, "plot": {"c2d": {"ts": 0.5}}}),
        ),
        ("nyquist-delay", PlotKind::Nyquist, json!({"system": g})),
        (
            "nyquist-overlays",
            PlotKind::Nyquist,
            json!({"system": {"expr": "1/(s+1)^2"}, "plot": {"overlay": [{"expr": "2/(s+1)^3"}, {"expr": "0.5/(z-0.5)", "ts": 0.1}]}}),
        ),
        (
            "pzmap",
            PlotKind::Pzmap,
            json!({"system": {"expr": "z^(-1)*0.4286*(z+0.02134)/(z-0.04979)^2", "ts": 1}}),
        ),
        (
            "pzmap-c",
            PlotKind::Pzmap,
            json!({"system": {"expr": "(s+2)/((s+1)^2*(s^2+2*s+5))"}}),
        ),
        (
            "pzmap-overlay",
            PlotKind::Pzmap,
            json!({"system": {"expr": "(z-0.5)/(z^2-1.2*z+0.52)", "ts": 0.1}, "plot": {"overlay": [{"expr": "1/(z-0.9)^2", "ts": 0.1}]}}),
        ),
    ]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/pulso-plots".into());
    std::fs::create_dir_all(&dir)?;
    let limits = Limits::default();
    for (name, kind, body) in cases() {
        let req = PlotRequest::from_value(kind, body)?;
        let t = std::time::Instant::now();
        let svg = render(&req, &limits)?;
        let dt = t.elapsed();
        std::fs::write(format!("{dir}/{name}.svg"), &svg)?;
        println!(
            "{name}: {} bytes, {:.2} ms",
            svg.len(),
            dt.as_secs_f64() * 1e3
        );
    }
    Ok(())
}
