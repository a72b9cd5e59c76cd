//! The response plot: y(t) of the `simulate` operation with the input u(t) drawn beside it
//! (a second trace, in the legend), discrete responses as stairs with their samples,
//! continuous ones as lines; the final value line when the limit exists; a continuous
//! impulse's Dirac parts as arrows (the input's A·δ(t) at t = 0, the output's
//! `output_impulse`·δ(t − τ) at the delay). Every number comes from `simulate`
//! (docs/CONVENTIONS.md §5b).

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Area, Frame, LegendEntry, Shape, extent, footer, footer_height, legend, legend_height,
    marker, padded, polyline, sample_markers, text, title, user_or,
};
use super::style::{self, Meta, Styles, TRACE_COLORS, TRACE_DASHES, num};
use super::{PlotOptions, Source, mismatch, relocate, sources};
use crate::api::simulate::{InputSpec, SimulateRequest, SimulateResponse};
use crate::api::{Limits, Op, Request, Response, execute};
use crate::error::ApiError;

/// Most samples drawn with a marker each (beyond, the stairs alone).
/// `A·` in front of a signal (nothing for A = 1, `−` for A = −1).
fn amp(a: f64) -> String {
    if a == 1.0 {
        String::new()
    } else if a == -1.0 {
        "−".into()
    } else {
        format!("{}·", num(a))
    }
}

/// The input as a formula: `u(t) = 2·t (ramp)`, `u[k] = δ[k] (unit sample)`, ...
pub(crate) fn input_label(i: &InputSpec, discrete: bool) -> String {
    let a = amp(i.amplitude.unwrap_or(1.0));
    let (u, t) = if discrete {
        ("u[k]", "kT")
    } else {
        ("u(t)", "t")
    };
    let kind = i.kind.trim().to_ascii_lowercase();
    match kind.as_str() {
        "impulse" if discrete => {
            if i.impulse_scaling.as_deref() == Some("unit_area") {
                format!("{u} = {a}δ[k]/T (unit-area impulse)")
            } else {
                format!("{u} = {a}δ[k] (unit sample)")
            }
        }
        "impulse" => format!("{u} = {a}δ(t) (impulse)"),
        "step" => format!("{u} = {} (step)", num(i.amplitude.unwrap_or(1.0))),
        "ramp" => format!("{u} = {a}{t} (ramp)"),
        "parabola" => format!("{u} = {a}({t})²/2 (parabola)"),
        "monomial" => match i.order.unwrap_or(0) {
            0 => format!("{u} = {} (step)", num(i.amplitude.unwrap_or(1.0))),
            1 => format!("{u} = {a}{t} (ramp)"),
            n => format!("{u} = {a}({t})^{n}/{n}!"),
        },
        "exponential" => format!("{u} = {a}e^({}·{t})", num(i.rate.unwrap_or(0.0))),
        "sine" => {
            let phase = i.phase.unwrap_or(0.0);
            let p = if phase == 0.0 {
                String::new()
            } else if phase < 0.0 {
                format!(" − {}°", num(-phase))
            } else {
                format!(" + {}°", num(phase))
            };
            format!("{u} = {a}sin({}·{t}{p})", num(i.frequency.unwrap_or(0.0)))
        }
        "samples" => {
            let n = i.values.as_ref().map_or(0, Vec::len);
            if discrete {
                format!("{u}: {n} given samples")
            } else {
                let hold = i.hold.as_deref().unwrap_or("foh");
                format!("{u}: {n} given samples ({hold} between them)")
            }
        }
        other => format!("{u}: {other}"),
    }
}

/// The initial conditions in words (empty when at rest).
fn initial_label(r: &SimulateRequest, discrete: bool) -> String {
    let list = |v: &[f64]| v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ");
    match &r.initial {
        Some(i) if i.output.as_ref().is_some_and(|v| !v.is_empty()) => {
            let v = i.output.as_deref().unwrap_or_default();
            if discrete {
                format!("y[−1], y[−2], … = {}", list(v))
            } else {
                format!("y(0⁻), y′(0⁻), … = {}", list(v))
            }
        }
        Some(i) if i.state.is_some() => {
            format!("x(0) = [{}]", list(i.state.as_deref().unwrap_or_default()))
        }
        _ => String::new(),
    }
}

// ---- compute ----

/// What the response plot shows.
struct ResponseData {
    src: Source,
    run: SimulateResponse,
    /// The input's formula.
    input: String,
    /// The initial conditions in words ("" at rest).
    initial: String,
    /// A continuous impulse: the input's Dirac weight A at t = 0.
    input_dirac: Option<f64>,
    /// The output's Dirac weight and where it sits (t = τ), when not 0.
    output_dirac: Option<(f64, f64)>,
}

fn compute(
    r: &SimulateRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<ResponseData, ApiError> {
    let mut srcs = sources(&r.system, o, limits)?;
    let mut src = srcs.swap_remove(0);
    let run = match execute(&Request::Simulate(Box::new(r.clone())), limits) {
        Ok(Response::Simulate(s)) => s,
        Ok(_) => return Err(mismatch(Op::Simulate)),
        Err(e) => return Err(relocate(e, &src.pointer)),
    };
    let discrete = src.discrete();
    let mut input = input_label(&r.input, discrete);
    if let Some(l) = o.labels.as_ref().and_then(|l| l.get(1)) {
        input = l.clone();
    }
    if o.labels.as_ref().is_none_or(|l| l.is_empty()) {
        src.label = format!("y: {}", src.label);
    }
    let impulse = r.input.kind.trim().eq_ignore_ascii_case("impulse");
    let input_dirac = (impulse && !discrete).then(|| r.input.amplitude.unwrap_or(1.0));
    let output_dirac = (run.output_impulse != 0.0).then(|| (run.output_impulse, src.tf.delay()));
    Ok(ResponseData {
        initial: initial_label(r, discrete),
        src,
        run,
        input,
        input_dirac,
        output_dirac,
    })
}

// ---- lay out ----

struct ResponseLayout {
    w: u32,
    h: u32,
    title: String,
    x: (f64, f64),
    y: (f64, f64),
    show_legend: bool,
    show_footer: bool,
}

/// The ranges: every sample of y and u, 0, the final value and the Dirac weights (the
/// user's ranges when given).
fn lay_out(d: &ResponseData, o: &PlotOptions) -> Result<ResponseLayout, ApiError> {
    let t_max = d.run.t.last().copied().unwrap_or(0.0);
    let x_auto = if t_max > 0.0 {
        (0.0, t_max)
    } else {
        (0.0, 1.0)
    };
    let mut ys: Vec<f64> = vec![0.0];
    ys.extend(d.run.y.iter().copied());
    ys.extend(d.run.u.iter().copied());
    ys.extend(d.run.final_value);
    ys.extend(d.input_dirac);
    ys.extend(d.output_dirac.map(|(w, _)| w));
    let (ylo, yhi) = extent(ys).unwrap_or((0.0, 1.0));
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let (show_legend, show_footer) = geom::fit(h, 2, 1, 160)?;
    Ok(ResponseLayout {
        w: o.width.unwrap_or(super::DEFAULT_WIDTH),
        h,
        title: o.title.clone().unwrap_or_else(|| "Response".into()),
        x: user_or(&o.x_range, x_auto),
        y: user_or(&o.y_range, padded(ylo, yhi, 0.07)),
        show_legend,
        show_footer,
    })
}

/// The values row: final value, stability, the output's Dirac part, the initial conditions.
fn values_line(d: &ResponseData) -> String {
    let mut parts = vec![format!(
        "y∞ {}",
        d.run.final_value.map_or("— (no limit)".to_string(), num)
    )];
    parts.push(if d.run.stable { "stable" } else { "not stable" }.into());
    if let Some((w, tau)) = d.output_dirac {
        parts.push(format!("output impulse {}·δ(t − {})", num(w), num(tau)));
    }
    if !d.initial.is_empty() {
        parts.push(format!("from {}", d.initial));
    }
    parts.join(" · ")
}

// ---- draw ----

/// Renders the response plot of a validated simulate request.
pub(crate) fn render(
    r: &SimulateRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let d = compute(r, o, limits)?;
    let l = lay_out(&d, o)?;
    let mut styles = Styles::new();
    let svg = draw(&d, &l, &mut styles)?;
    let desc = format!(
        "Response y(t) of {} to the input {}{}, for t from 0 to {} s ({}): {}.",
        d.src.label,
        d.input,
        if d.initial.is_empty() {
            " from rest".to_string()
        } else {
            format!(" from {}", d.initial)
        },
        num(l.x.1),
        if d.src.discrete() {
            "samples held as stairs"
        } else {
            "exact, lines between the grid points"
        },
        values_line(&d)
    );
    Ok(style::decorate(
        &svg,
        &styles,
        &Meta {
            kind: "response",
            title: &l.title,
            desc: &desc,
        },
    ))
}

fn draw(d: &ResponseData, l: &ResponseLayout, styles: &mut Styles) -> Result<String, ApiError> {
    let yc = styles.trace(0);
    let uc = styles.role("trace trace-1 input", TRACE_COLORS[1], TRACE_DASHES[1]);
    let discrete = d.src.discrete();
    let entries: Vec<LegendEntry> = if l.show_legend {
        vec![
            LegendEntry {
                color: yc,
                width: style::trace_width(0),
                shape: discrete.then(|| geom::trace_shape(0)),
                label: d.src.label.clone(),
            },
            LegendEntry {
                color: uc,
                width: style::trace_width(1),
                shape: discrete.then(|| geom::trace_shape(1)),
                label: d.input.clone(),
            },
        ]
    } else {
        Vec::new()
    };
    geom::svg_picture(l.w, l.h, |root| {
        title(root, styles, l.w, &l.title)?;
        let top = geom::TITLE_BAND;
        legend(root, styles, l.w, top, &entries)?;
        let chart_top = top + legend_height(entries.len());
        let footer_rows = usize::from(l.show_footer);
        let area = root.margin(chart_top, footer_height(footer_rows), 0, 0);
        let mut chart = geom::linear_chart(&area, l.x, l.y)?;
        let f = geom::linear_mesh(
            &mut chart,
            l.x,
            l.y,
            "time t (s)",
            "output y(t), input u(t)",
        )?;
        draw_final_value(root, &f, d, styles)?;
        // the input under the output
        draw_signal(
            root,
            &f,
            &d.run.t,
            &d.run.u,
            discrete,
            uc,
            1,
            "input-samples",
            styles,
        )?;
        draw_signal(
            root,
            &f,
            &d.run.t,
            &d.run.y,
            discrete,
            yc,
            0,
            "output-samples",
            styles,
        )?;
        draw_diracs(root, &f, d, styles)?;
        if l.show_footer {
            footer(
                root,
                styles,
                l.h,
                &[(yc, style::trace_width(0), values_line(d))],
            )?;
        }
        Ok(())
    })
}

/// One signal: stairs with a marker per visible sample (discrete, when few enough), or a
/// line through the grid points (continuous).
#[allow(clippy::too_many_arguments)]
fn draw_signal(
    root: &Area,
    f: &Frame,
    t: &[f64],
    v: &[f64],
    discrete: bool,
    c: RGBColor,
    i: usize,
    class: &str,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let pts: Vec<(f64, f64)> = if discrete {
        geom::stairs(t, v)
    } else {
        t.iter().copied().zip(v.iter().copied()).collect()
    };
    polyline(root, f, pts, c, style::trace_width(i))?;
    if discrete {
        sample_markers(
            root,
            f,
            t,
            v,
            i,
            format!("samples samples-{i} {class}"),
            styles,
        )?;
    }
    Ok(())
}

/// The final value's line (dashed, under the traces) with its value at the right end.
fn draw_final_value(
    root: &Area,
    f: &Frame,
    d: &ResponseData,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let Some(yf) = d.run.final_value else {
        return Ok(());
    };
    let c = styles.role(
        "final-value",
        style::lighten(TRACE_COLORS[0], 0.25),
        Some("7 4"),
    );
    polyline(root, f, [(f.x.lo, yf), (f.x.hi, yf)], c, 1)?;
    if f.y.contains(yf) {
        let p = f.px(f.x.hi, yf);
        text(
            root,
            (p.0 - 4.0, p.1 - 3.0),
            &format!("y∞ = {}", num(yf)),
            style::note_font(c),
            HPos::Right,
            VPos::Bottom,
        )?;
    }
    Ok(())
}

/// The Dirac parts of a continuous impulse response: arrows of their weight's height.
fn draw_diracs(
    root: &Area,
    f: &Frame,
    d: &ResponseData,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let arrows = [
        d.input_dirac.map(|a| {
            (
                a,
                0.0,
                1usize,
                "dirac dirac-input",
                format!("{}δ(t)", amp(a)),
            )
        }),
        d.output_dirac.map(|(w, tau)| {
            let at = if tau == 0.0 {
                "δ(t)".to_string()
            } else {
                format!("δ(t − {})", num(tau))
            };
            (
                w,
                tau,
                0usize,
                "dirac dirac-output",
                format!("{}{at}", amp(w)),
            )
        }),
    ];
    for (w, t, i, class, label) in arrows.into_iter().flatten() {
        let c = styles.role(class, TRACE_COLORS[i], None);
        polyline(root, f, [(t, 0.0), (t, w)], c, 2)?;
        let tip = f.px(t, w);
        let shape = Shape::Triangle;
        marker(root, f, tip, shape, 5, c, 1)?;
        if f.contains(t, w) {
            let (dy, v) = if w >= 0.0 {
                (-7.0, VPos::Bottom)
            } else {
                (7.0, VPos::Top)
            };
            text(
                root,
                (tip.0 + 6.0, tip.1 + dy),
                &label,
                style::note_font(c),
                HPos::Left,
                v,
            )?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(v: serde_json::Value) -> InputSpec {
        serde_json::from_value(v).unwrap()
    }

    #[test]
    fn stairs_hold_each_sample() {
        let s = geom::stairs(&[0.0, 1.0, 2.0], &[0.0, 1.0, 3.0]);
        assert_eq!(
            s,
            vec![(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (2.0, 1.0), (2.0, 3.0)]
        );
    }

    #[test]
    fn input_formulas() {
        use serde_json::json;
        let cases = [
            (
                json!({"kind": "ramp", "amplitude": 2}),
                false,
                "u(t) = 2·t (ramp)",
            ),
            (
                json!({"kind": "impulse"}),
                true,
                "u[k] = δ[k] (unit sample)",
            ),
            (
                json!({"kind": "impulse", "impulse_scaling": "unit_area"}),
                true,
                "u[k] = δ[k]/T (unit-area impulse)",
            ),
            (json!({"kind": "step"}), false, "u(t) = 1 (step)"),
            (
                json!({"kind": "sine", "frequency": 2, "phase": -30}),
                false,
                "u(t) = sin(2·t − 30°)",
            ),
            (
                json!({"kind": "monomial", "order": 3, "amplitude": -1}),
                true,
                "u[k] = −(kT)^3/3!",
            ),
            (
                json!({"kind": "samples", "values": [1, 2, 3], "hold": "zoh"}),
                false,
                "u(t): 3 given samples (zoh between them)",
            ),
        ];
        for (spec, discrete, want) in cases {
            assert_eq!(input_label(&input(spec), discrete), want);
        }
    }
}
