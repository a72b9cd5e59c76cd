//! Plots: SVG pictures of the core's results. Presentation only: every number drawn comes
//! from the analysis operations (`api::execute` of a `step`, `simulate`, `frequency`,
//! `margins`, `analyze` or `c2d` request), so a plot shows exactly what the JSON answers say.
//!
//! ```text
//! POST /v1/plot/{kind} body ──> PlotRequest::from_value: the op's own fields ─> api::Request (the op's validation)
//!  (gRPC Plot: kind + Struct)                              "plot": {...}     ─> PlotOptions (/plot/...)
//! render(): api::execute per system (the request's, its c2d, overlays) ─> step | response | bode | nyquist | pzmap ─> SVG
//! ```
//!
//! | kind | body (besides `plot`) | drawn |
//! |---|---|---|
//! | `step` | a `step` request | y(t) (discrete: stairs + samples), steady-state line, settling band, rise-time, settling-time and peak markers with their values (the peak only when it is a real extremum, else "peak —") |
//! | `response` | a `simulate` request | y(t) and the input u(t) beside it (discrete: stairs + samples, continuous: lines), the final value line, a continuous impulse's Dirac parts as arrows; one system (no `c2d`, no `overlay`; `labels`: the output's, then the input's) |
//! | `bode` | a `frequency` request | magnitude (dB) and phase (deg) over log ω (2 and 5 × 10^k labelled where a decade is wide), 0 dB and named −180° + k·360° lines, gain and phase crossovers, GM / PM / DM (from `margins`; labels placed off the curves), ω = π/T for discrete systems |
//! | `nyquist` | a `frequency` request | G(jω) for ω ≥ 0 with arrows, its mirror (ω ≤ 0), the −1 point, the unit circle; equal axes |
//! | `pzmap` | an `analyze` request | poles ×, zeros ○ (multiplicities), the unit circle (discrete) or the imaginary axis (continuous), the stable region shaded; equal axes |
//!
//! Overlays ([`PlotOptions::c2d`], [`PlotOptions::overlay`]) draw further systems with the
//! same options: e.g. G(s) and its c2d result in one step or Bode plot.
//!
//! The SVG comes from `plotters`' SVG backend (text stays text: no fonts needed), then one
//! pass ([`style::decorate`]) adds what that backend cannot express: a `class` on every
//! element with a meaning (`trace-0`, `settling-band`, `unit-circle`, `pole`, ...), real
//! `stroke-dasharray`s (line styles that survive greyscale printing), and a `<title>` and
//! `<desc>` for screen readers.

mod bode;
mod geom;
mod nyquist;
mod pzmap;
mod response;
mod step;
pub mod style;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::api::analyze::{AnalyzeRequest, AnalyzeResponse};
use crate::api::c2d::{C2dRequest, C2dResponse};
use crate::api::frequency::{FrequencyRequest, FrequencyResponse};
use crate::api::margins::{MarginsRequest, MarginsResponse};
use crate::api::step::{StepRequest, StepResponse};
use crate::api::system::{SystemOut, SystemSpec, build_system};
use crate::api::{Limits, Op, Request, Response, decode_slice, decode_value, execute};
use crate::core::system::Tf;
use crate::core::system::display::display;
use crate::error::{ApiError, ErrorKind};

/// The media type of every plot.
pub const SVG_CONTENT_TYPE: &str = "image/svg+xml";

/// Default picture size (px).
pub const DEFAULT_WIDTH: u32 = 800;
/// Default picture height (px).
pub const DEFAULT_HEIGHT: u32 = 500;
/// Accepted widths (px).
pub const WIDTH_RANGE: (u32, u32) = (300, 4000);
/// Accepted heights (px).
pub const HEIGHT_RANGE: (u32, u32) = (200, 4000);
/// Most systems drawn besides the request's own (`overlay` entries plus `c2d`).
pub const MAX_OVERLAYS: usize = 6;
/// Longest `title` / label (characters).
pub const MAX_TEXT_LEN: usize = 200;

/// The pictures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlotKind {
    /// Step response.
    Step,
    /// Response to a chosen input (a `simulate` request), with the input.
    Response,
    /// Bode diagram.
    Bode,
    /// Nyquist diagram.
    Nyquist,
    /// Pole-zero map.
    Pzmap,
}

impl PlotKind {
    /// Every kind, in documentation order.
    pub const ALL: [PlotKind; 5] = [
        PlotKind::Step,
        PlotKind::Response,
        PlotKind::Bode,
        PlotKind::Nyquist,
        PlotKind::Pzmap,
    ];

    /// The kind's name (URL segment, gRPC `kind`).
    pub fn name(self) -> &'static str {
        match self {
            PlotKind::Step => "step",
            PlotKind::Response => "response",
            PlotKind::Bode => "bode",
            PlotKind::Nyquist => "nyquist",
            PlotKind::Pzmap => "pzmap",
        }
    }

    /// Looks a kind up by name.
    pub fn from_name(name: &str) -> Option<PlotKind> {
        PlotKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The analysis operation whose body (and validation) the plot takes.
    pub fn op(self) -> Op {
        match self {
            PlotKind::Step => Op::Step,
            PlotKind::Response => Op::Simulate,
            PlotKind::Bode | PlotKind::Nyquist => Op::Frequency,
            PlotKind::Pzmap => Op::Analyze,
        }
    }

    /// The label of its computations in the metrics and spans (`plot_step`, ...).
    pub fn label(self) -> &'static str {
        match self {
            PlotKind::Step => "plot_step",
            PlotKind::Response => "plot_response",
            PlotKind::Bode => "plot_bode",
            PlotKind::Nyquist => "plot_nyquist",
            PlotKind::Pzmap => "plot_pzmap",
        }
    }
}

/// The list of kinds for error messages.
pub fn kind_names() -> String {
    PlotKind::ALL.map(PlotKind::name).join(", ")
}

/// Overlay the request's (continuous) system discretised: the fields of a `c2d` request
/// besides `system`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct C2dOverlay {
    /// Sample time T > 0 in seconds.
    pub ts: f64,
    /// Method (default `zoh`); the names and aliases of `c2d`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Tustin prewarp frequency in rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prewarp_frequency: Option<f64>,
}

/// The `plot` member of a plot body: how to draw (every member optional).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlotOptions {
    /// Width in px (default 800, 300 to 4000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    /// Height in px (default 500, 200 to 4000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    /// Title (default: the kind of plot).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// Also draw the request's continuous system discretised by `c2d` with these fields
    /// (`step`, `bode`, `nyquist`; a pole-zero map shows one plane only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c2d: Option<C2dOverlay>,
    /// Further systems drawn with the same options (at most 6, `c2d` included); a
    /// pole-zero map takes systems of the request's timebase only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overlay: Option<Vec<SystemSpec>>,
    /// Legend labels in drawing order: the request's system, the `c2d` result, then the
    /// overlays (default: `G(s) = ...` / `G(z) = ...` from each system's display).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<String>>,
    /// Horizontal range [lo, hi] in the axis' units (step: s; bode: rad/s; nyquist, pzmap:
    /// real part); default automatic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_range: Option<Vec<f64>>,
    /// Vertical range [lo, hi] (step: output; bode: magnitude in dB; nyquist, pzmap:
    /// imaginary part); default automatic.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_range: Option<Vec<f64>>,
    /// Bode: mark the crossovers and margins (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margins: Option<bool>,
}

/// A validated plot request: the kind, the analysis request of the same body, the options.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotRequest {
    /// The picture.
    pub kind: PlotKind,
    /// The analysis request the body holds besides `plot` (validated by `execute`).
    pub request: Request,
    /// How to draw.
    pub options: PlotOptions,
}

impl PlotRequest {
    /// Decodes a plot body from JSON bytes: errors as the analysis op's.
    pub fn from_slice(kind: PlotKind, body: &[u8]) -> Result<PlotRequest, ApiError> {
        let v: Value = decode_slice(body)?;
        PlotRequest::from_value(kind, v)
    }

    /// Decodes a plot body from a JSON value: `plot` is taken out and read as
    /// [`PlotOptions`] (errors under `/plot`), the rest is the op's body.
    pub fn from_value(kind: PlotKind, mut v: Value) -> Result<PlotRequest, ApiError> {
        let plot = v.as_object_mut().and_then(|o| o.remove("plot"));
        let options = match plot {
            None | Some(Value::Null) => PlotOptions::default(),
            Some(p) => decode_value::<PlotOptions>(p).map_err(|e| e.under("/plot"))?,
        };
        let request = Request::from_value(kind.op(), v)?;
        PlotRequest::new(kind, request, options)
    }

    /// A plot request from its parts (the gRPC door): the request must be the kind's
    /// operation; the options are checked.
    pub fn new(
        kind: PlotKind,
        request: Request,
        options: PlotOptions,
    ) -> Result<PlotRequest, ApiError> {
        if request.op() != kind.op() {
            return Err(ApiError::invalid(
                format!("/{}", kind.op().name()),
                format!(
                    "a {} plot draws a {} request, not a {} one",
                    kind.name(),
                    kind.op().name(),
                    request.op().name()
                ),
            ));
        }
        validate_options(kind, &options)?;
        Ok(PlotRequest {
            kind,
            request,
            options,
        })
    }
}

fn check_text(s: &str, ptr: &str) -> Result<(), ApiError> {
    if s.chars().count() > MAX_TEXT_LEN {
        return Err(ApiError::invalid(
            ptr,
            format!("at most {MAX_TEXT_LEN} characters"),
        ));
    }
    if s.chars().any(|c| c.is_control()) {
        return Err(ApiError::invalid(ptr, "control characters are not allowed"));
    }
    Ok(())
}

fn check_range(r: &Option<Vec<f64>>, ptr: &str, log: bool) -> Result<(), ApiError> {
    if let Some(v) = r {
        let ok =
            v.len() == 2 && v.iter().all(|x| x.is_finite()) && v[0] < v[1] && (!log || v[0] > 0.0);
        if !ok {
            let what = if log {
                "[lo, hi] with 0 < lo < hi (rad/s)"
            } else {
                "[lo, hi] with lo < hi, finite"
            };
            return Err(ApiError::invalid(ptr, format!("give {what}, got {v:?}")));
        }
    }
    Ok(())
}

/// Checks the options that need no computation.
fn validate_options(kind: PlotKind, o: &PlotOptions) -> Result<(), ApiError> {
    if let Some(w) = o.width
        && !(WIDTH_RANGE.0..=WIDTH_RANGE.1).contains(&w)
    {
        return Err(ApiError::invalid(
            "/plot/width",
            format!(
                "width must lie in [{}, {}] px, got {w}",
                WIDTH_RANGE.0, WIDTH_RANGE.1
            ),
        ));
    }
    if let Some(h) = o.height
        && !(HEIGHT_RANGE.0..=HEIGHT_RANGE.1).contains(&h)
    {
        return Err(ApiError::invalid(
            "/plot/height",
            format!(
                "height must lie in [{}, {}] px, got {h}",
                HEIGHT_RANGE.0, HEIGHT_RANGE.1
            ),
        ));
    }
    if let Some(t) = &o.title {
        check_text(t, "/plot/title")?;
    }
    let extra = o.overlay.as_ref().map_or(0, Vec::len) + usize::from(o.c2d.is_some());
    if extra > MAX_OVERLAYS {
        return Err(ApiError::invalid(
            "/plot/overlay",
            format!(
                "at most {MAX_OVERLAYS} systems besides the request's own (c2d included), got {extra}"
            ),
        ));
    }
    if kind == PlotKind::Response && extra > 0 {
        let (ptr, what) = if o.c2d.is_some() {
            ("/plot/c2d", "c2d")
        } else {
            ("/plot/overlay", "overlay")
        };
        return Err(ApiError::invalid(
            ptr,
            format!(
                "a response plot draws one system and its input (no {what}); plot each system's response on its own"
            ),
        ));
    }
    if let Some(labels) = &o.labels {
        if kind == PlotKind::Response {
            if labels.len() > 2 {
                return Err(ApiError::invalid(
                    "/plot/labels",
                    format!(
                        "{} labels; a response plot takes at most 2 (the output's, then the input's)",
                        labels.len()
                    ),
                ));
            }
        } else if labels.len() > extra + 1 {
            return Err(ApiError::invalid(
                "/plot/labels",
                format!(
                    "{} labels for {} systems (the request's, then c2d, then the overlays)",
                    labels.len(),
                    extra + 1
                ),
            ));
        }
        for (i, l) in labels.iter().enumerate() {
            check_text(l, &format!("/plot/labels/{i}"))?;
        }
    }
    check_range(&o.x_range, "/plot/x_range", kind == PlotKind::Bode)?;
    check_range(&o.y_range, "/plot/y_range", false)?;
    if kind == PlotKind::Pzmap && o.c2d.is_some() {
        return Err(ApiError::invalid(
            "/plot/c2d",
            "a pole-zero map shows one plane; plot the c2d result on its own (the system /v1/c2d returns is a valid system)",
        ));
    }
    Ok(())
}

/// Renders a plot: runs the analyses (each through `api::execute`, under the work budget)
/// and draws them. Pure CPU work; the service runs it on its compute pool
/// (`Service::plot`): this module does not depend on the service.
pub fn render(req: &PlotRequest, limits: &Limits) -> Result<String, ApiError> {
    let o = &req.options;
    match (req.kind, &req.request) {
        (PlotKind::Step, Request::Step(r)) => step::render(r, o, limits),
        (PlotKind::Response, Request::Simulate(r)) => response::render(r, o, limits),
        (PlotKind::Bode, Request::Frequency(r)) => bode::render(r, o, limits),
        (PlotKind::Nyquist, Request::Frequency(r)) => nyquist::render(r, o, limits),
        (PlotKind::Pzmap, Request::Analyze(r)) => pzmap::render(r, o, limits),
        (k, r) => Err(ApiError::new(
            ErrorKind::Internal,
            format!(
                "a {} plot was given a {} request (a bug)",
                k.name(),
                r.op().name()
            ),
        )),
    }
}

// ---- the systems of a plot ----

/// One system to draw: its spec (as an op takes it), the model, its legend label, and the
/// JSON pointer its errors are reported at (`/system`, `/plot/c2d`, `/plot/overlay/i`).
#[derive(Clone, Debug)]
pub(crate) struct Source {
    pub spec: SystemSpec,
    pub tf: Tf,
    pub label: String,
    pub pointer: String,
}

impl Source {
    pub fn discrete(&self) -> bool {
        self.tf.timebase().is_discrete()
    }

    pub fn ts(&self) -> Option<f64> {
        self.tf.ts()
    }
}

/// The returned system object as a system spec (read back through num/den with its roots).
fn spec_of(s: &SystemOut) -> SystemSpec {
    SystemSpec {
        num: Some(s.num.clone()),
        den: Some(s.den.clone()),
        zeros: Some(s.zeros.clone()),
        poles: Some(s.poles.clone()),
        gain: Some(s.gain),
        ts: s.ts,
        delay: Some(s.delay.value()),
        ..SystemSpec::default()
    }
}

/// Moves an error about `/system...` of an internal request to `at...`.
fn relocate(mut e: ApiError, at: &str) -> ApiError {
    if let Some(f) = &e.field
        && let Some(rest) = f.strip_prefix("/system")
    {
        e.field = Some(format!("{at}{rest}"));
    }
    e
}

fn mismatch(op: Op) -> ApiError {
    ApiError::new(
        ErrorKind::Internal,
        format!(
            "the {} computation returned another answer (a bug)",
            op.name()
        ),
    )
}

fn truncate(s: &str, max: usize) -> String {
    if s.chars().count() <= max {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(max - 1).collect();
        t.push('…');
        t
    }
}

fn auto_label(tf: &Tf, suffix: &str) -> String {
    let var = if tf.timebase().is_discrete() {
        "G(z)"
    } else {
        "G(s)"
    };
    truncate(&format!("{var} = {}{suffix}", display(tf)), 90)
}

/// The systems of a plot, in drawing order: the request's (already validated by its op),
/// then the c2d result, then the overlays. Errors name `/plot/c2d/...` and
/// `/plot/overlay/i/...`.
pub(crate) fn sources(
    main: &SystemSpec,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<Vec<Source>, ApiError> {
    let mut out = Vec::new();
    let tf = build_system(main, "/system", limits)?;
    out.push(Source {
        label: auto_label(&tf, ""),
        spec: main.clone(),
        tf,
        pointer: "/system".into(),
    });
    if let Some(c) = &o.c2d {
        if out[0].discrete() {
            return Err(ApiError::invalid(
                "/plot/c2d",
                "c2d overlays discretise a continuous system, and /system is discrete (it has ts)",
            ));
        }
        let req = Request::C2d(Box::new(C2dRequest {
            system: main.clone(),
            ts: c.ts,
            method: c.method.clone(),
            prewarp_frequency: c.prewarp_frequency,
        }));
        let r: C2dResponse = match execute(&req, limits) {
            Ok(Response::C2d(r)) => r,
            Ok(_) => return Err(mismatch(Op::C2d)),
            Err(e) if e.field.as_deref().is_some_and(|f| f.starts_with("/system")) => {
                return Err(e);
            }
            Err(e) => return Err(e.under("/plot/c2d")),
        };
        let spec = spec_of(&r.system);
        let tf = build_system(&spec, "/plot/c2d", limits)?;
        let suffix = format!("  ({}, T = {} s)", r.method, c.ts);
        out.push(Source {
            label: auto_label(&tf, &suffix),
            spec,
            tf,
            pointer: "/plot/c2d".into(),
        });
    }
    for (i, spec) in o.overlay.iter().flatten().enumerate() {
        let pointer = format!("/plot/overlay/{i}");
        let tf = build_system(spec, &pointer, limits)?;
        out.push(Source {
            label: auto_label(&tf, ""),
            spec: spec.clone(),
            tf,
            pointer,
        });
    }
    if let Some(labels) = &o.labels {
        for (s, l) in out.iter_mut().zip(labels) {
            s.label = l.clone();
        }
    }
    Ok(out)
}

/// Runs a step request for one source.
pub(crate) fn run_step(
    req: StepRequest,
    src: &Source,
    limits: &Limits,
) -> Result<StepResponse, ApiError> {
    match execute(&Request::Step(Box::new(req)), limits) {
        Ok(Response::Step(r)) => Ok(r),
        Ok(_) => Err(mismatch(Op::Step)),
        Err(e) => Err(relocate(e, &src.pointer)),
    }
}

/// A frequency response as drawn: the answer's points where G is finite, in the answer's
/// field names. A point the answer gives as null (|G| infinite: a pole on the axis, an
/// integrator at ω = 0) is left out, and so is a null dB value (|G| = 0).
#[derive(Clone, Debug, Default)]
pub(crate) struct Curve {
    pub frequencies: Vec<f64>,
    pub magnitude: Vec<f64>,
    pub magnitude_db: Vec<f64>,
    pub phase: Vec<f64>,
    pub real: Vec<f64>,
    pub imag: Vec<f64>,
}

impl Curve {
    fn of(r: FrequencyResponse) -> Curve {
        let mut c = Curve::default();
        for i in 0..r.frequencies.len() {
            let at = |v: &Vec<Option<f64>>| v.get(i).copied().flatten();
            if let (Some(m), Some(db), Some(p), Some(x), Some(y)) = (
                at(&r.magnitude),
                at(&r.magnitude_db),
                at(&r.phase),
                at(&r.real),
                at(&r.imag),
            ) {
                c.frequencies.push(r.frequencies[i]);
                c.magnitude.push(m);
                c.magnitude_db.push(db);
                c.phase.push(p);
                c.real.push(x);
                c.imag.push(y);
            }
        }
        c
    }

    /// The points with ω > 0 (a log-frequency axis has no ω = 0).
    pub fn positive(self) -> Curve {
        let keep: Vec<bool> = self.frequencies.iter().map(|w| *w > 0.0).collect();
        let pick = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .zip(&keep)
                .filter_map(|(x, k)| k.then_some(x))
                .collect()
        };
        Curve {
            frequencies: pick(self.frequencies),
            magnitude: pick(self.magnitude),
            magnitude_db: pick(self.magnitude_db),
            phase: pick(self.phase),
            real: pick(self.real),
            imag: pick(self.imag),
        }
    }
}

/// Runs a frequency request for one source: the curve to draw ([`Curve`]).
pub(crate) fn run_frequency(
    req: FrequencyRequest,
    src: &Source,
    limits: &Limits,
) -> Result<Curve, ApiError> {
    match execute(&Request::Frequency(Box::new(req)), limits) {
        Ok(Response::Frequency(r)) => Ok(Curve::of(r)),
        Ok(_) => Err(mismatch(Op::Frequency)),
        Err(e) => Err(relocate(e, &src.pointer)),
    }
}

/// Runs an analyze request for one source.
pub(crate) fn run_analyze(
    req: AnalyzeRequest,
    src: &Source,
    limits: &Limits,
) -> Result<AnalyzeResponse, ApiError> {
    match execute(&Request::Analyze(Box::new(req)), limits) {
        Ok(Response::Analyze(r)) => Ok(r),
        Ok(_) => Err(mismatch(Op::Analyze)),
        Err(e) => Err(relocate(e, &src.pointer)),
    }
}

/// Runs a margins request for one source (the open loop L = the source's system).
pub(crate) fn run_margins(src: &Source, limits: &Limits) -> Result<MarginsResponse, ApiError> {
    let req = Request::Margins(Box::new(MarginsRequest {
        system: src.spec.clone(),
    }));
    match execute(&req, limits) {
        Ok(Response::Margins(r)) => Ok(r),
        Ok(_) => Err(mismatch(Op::Margins)),
        Err(e) => Err(relocate(e, &src.pointer)),
    }
}

/// The frequency grid of an overlay: the main grid, below the Nyquist frequency π/T for a
/// discrete system, thinned to the frequency limit.
pub(crate) fn overlay_grid(main: &[f64], src: &Source, limits: &Limits) -> Vec<f64> {
    let nyquist = src.ts().map(|t| std::f64::consts::PI / t);
    let w: Vec<f64> = main
        .iter()
        .copied()
        .filter(|w| nyquist.is_none_or(|n| *w <= n))
        .collect();
    let max = limits.max_frequencies.max(1);
    if w.len() <= max {
        w
    } else {
        let step = w.len().div_ceil(max);
        w.into_iter().step_by(step).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn kinds_round_trip() {
        for k in PlotKind::ALL {
            assert_eq!(PlotKind::from_name(k.name()), Some(k));
        }
        assert_eq!(PlotKind::from_name("bodé"), None);
    }

    #[test]
    fn plot_member_is_taken_out_and_the_rest_is_the_op_body() {
        let v = json!({"system": {"expr": "1/(s+1)"}, "t_final": 5, "plot": {"width": 640}});
        let r = PlotRequest::from_value(PlotKind::Step, v).unwrap();
        assert_eq!(r.options.width, Some(640));
        match r.request {
            Request::Step(s) => assert_eq!(s.t_final, Some(5.0)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn errors_name_their_pointers() {
        let e = PlotRequest::from_value(
            PlotKind::Step,
            json!({"system": {"expr": "1/(s+1)"}, "plot": {"widht": 3}}),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plot/widht"), "{e:?}");
        let e = PlotRequest::from_value(
            PlotKind::Bode,
            json!({"system": {"expr": "1/(s+1)"}, "plot": {"width": 3}}),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plot/width"));
        let e = PlotRequest::from_value(
            PlotKind::Step,
            json!({"system": {"expr": "1/(s+1)"}, "tfinal": 1}),
        )
        .unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidArgument);
        let e = PlotRequest::from_value(
            PlotKind::Pzmap,
            json!({"system": {"expr": "1/(s+1)"}, "plot": {"c2d": {"ts": 1}}}),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plot/c2d"));
    }

    #[test]
    fn overlay_and_c2d_errors_are_relocated() {
        let limits = Limits::default();
        let main: SystemSpec = serde_json::from_value(json!({"expr": "1/(s+1)"})).unwrap();
        let o: PlotOptions = serde_json::from_value(json!({
            "c2d": {"ts": -1}
        }))
        .unwrap();
        let e = sources(&main, &o, &limits).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plot/c2d/ts"), "{e:?}");
        let o: PlotOptions = serde_json::from_value(json!({
            "overlay": [{"expr": "1/(s+2)"}, {"expr": "1/(s+"}]
        }))
        .unwrap();
        let e = sources(&main, &o, &limits).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/plot/overlay/1/expr"), "{e:?}");
    }

    /// Every kind at the extreme sizes with the most overlays: a picture or an error
    /// naming a field, never a panic.
    #[test]
    fn extreme_sizes_and_overlays_never_panic() {
        let limits = Limits::default();
        let many: Vec<Value> = (0..5)
            .map(|i| json!({"expr": format!("{}/(s+{})", i + 1, i + 2)}))
            .collect();
        for (w, h) in [
            (300, 200),
            (300, 4000),
            (4000, 200),
            (800, 260),
            (4000, 4000),
        ] {
            for n in [0usize, 1, 5] {
                for kind in PlotKind::ALL {
                    let mut plot = json!({"width": w, "height": h, "overlay": many[..n]});
                    if !matches!(kind, PlotKind::Pzmap | PlotKind::Response) {
                        plot["c2d"] = json!({"ts": 0.5});
                    }
                    let mut body =
                        json!({"system": {"expr": "5*exp(-1.3*s)/(s+3)^2"}, "plot": plot});
                    if kind == PlotKind::Response {
                        // one system: no overlays
                        body["plot"]["overlay"] = json!([]);
                        body["input"] = json!({"kind": "sine", "frequency": 2, "amplitude": 0.5});
                    }
                    let req = PlotRequest::from_value(kind, body).unwrap();
                    match render(&req, &limits) {
                        Ok(svg) => {
                            roxmltree::Document::parse(&svg).unwrap();
                        }
                        Err(e) => assert_eq!(e.field.as_deref(), Some("/plot/height"), "{e:?}"),
                    }
                }
            }
        }
        // odd data: an unstable step, a pure gain, a pure delay, poles at 0, tiny ranges
        for (kind, body) in [
            (
                PlotKind::Step,
                json!({"system": {"expr": "1/(s-3)"}, "t_final": 30}),
            ),
            (PlotKind::Step, json!({"system": {"expr": "2"}})),
            (PlotKind::Step, json!({"system": {"expr": "exp(-2*s)"}})),
            (
                PlotKind::Step,
                json!({"system": {"expr": "1/(s+1)"}, "plot": {"y_range": [0, 1e-300]}}),
            ),
            (
                PlotKind::Response,
                json!({"system": {"expr": "(2*s+1)/(s+1)"}, "input": {"kind": "impulse", "amplitude": -3}}),
            ),
            (
                PlotKind::Response,
                json!({"system": {"expr": "1/(s-3)"}, "input": {"kind": "exponential", "rate": 2}, "t_final": 30}),
            ),
            (
                PlotKind::Response,
                json!({"system": {"expr": "1/(z-1)", "ts": 0.1}, "input": {"kind": "samples", "values": [1e300, -1e300, 0]}}),
            ),
            (
                PlotKind::Response,
                json!({"system": {"expr": "2"}, "input": {"kind": "step"}, "plot": {"y_range": [0, 1e-300]}}),
            ),
            (PlotKind::Bode, json!({"system": {"expr": "1/s^3"}})),
            (PlotKind::Bode, json!({"system": {"expr": "s^2+1"}})),
            (
                PlotKind::Bode,
                json!({"system": {"expr": "z^(-3)", "ts": 0.1}}),
            ),
            (PlotKind::Nyquist, json!({"system": {"expr": "1/s^2"}})),
            (PlotKind::Nyquist, json!({"system": {"expr": "3"}})),
            (PlotKind::Pzmap, json!({"system": {"expr": "1/s^4"}})),
            (PlotKind::Pzmap, json!({"system": {"expr": "2"}})),
            (
                PlotKind::Pzmap,
                json!({"system": {"expr": "z^(-2)", "ts": 1}}),
            ),
            (PlotKind::Pzmap, json!({"system": {"expr": "1/(s+1e6)"}})),
        ] {
            let req = PlotRequest::from_value(kind, body.clone()).unwrap();
            match render(&req, &limits) {
                Ok(svg) => {
                    roxmltree::Document::parse(&svg).unwrap();
                }
                Err(e) => assert!(e.field.is_some(), "{body}: {e:?}"),
            }
        }
    }
}
