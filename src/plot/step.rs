//! The step plot: y(t) of every system (discrete ones as stairs with their samples), and
//! for each the steady-state line, the settling band, the rise-time, settling-time and peak
//! markers; their values in a box. Every number comes from the `step` operation.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Area, Frame, LegendEntry, Shape, band, extent, footer, footer_height, legend,
    legend_height, marker, padded, polyline, sample_markers, text, title, user_or,
};
use super::style::{self, Meta, Styles, TRACE_COLORS, num};
use super::{PlotOptions, Source, run_step, sources};
use crate::api::Limits;
use crate::api::step::{StepRequest, StepResponse};
use crate::error::ApiError;

/// Most samples drawn with a marker each (beyond, the stairs alone).
/// The response's value at time `t` (linear between samples; a discrete response holds
/// its sample).
fn value_at(r: &StepResponse, t: f64, discrete: bool) -> Option<f64> {
    let i = r.t.partition_point(|x| *x <= t);
    if i == 0 {
        return r.y.first().copied();
    }
    let (t0, y0) = (r.t[i - 1], r.y[i - 1]);
    if discrete || i >= r.t.len() {
        return Some(y0);
    }
    let (t1, y1) = (r.t[i], r.y[i]);
    if t1 > t0 {
        Some(y0 + (y1 - y0) * (t - t0) / (t1 - t0))
    } else {
        Some(y0)
    }
}

/// The first time the response reaches `level` (sgn·(y − level) ≥ 0), interpolated between
/// samples (continuous) or at the sample (discrete).
fn first_reach(r: &StepResponse, level: f64, sgn: f64, discrete: bool) -> Option<f64> {
    let k = r.y.iter().position(|y| sgn * (y - level) >= 0.0)?;
    if discrete || k == 0 {
        return Some(r.t[k]);
    }
    let (t0, y0, t1, y1) = (r.t[k - 1], r.y[k - 1], r.t[k], r.y[k]);
    if y1 != y0 {
        Some(t0 + (level - y0) / (y1 - y0) * (t1 - t0))
    } else {
        Some(t1)
    }
}

/// How far below the peak the response must end for the peak to count as an extremum
/// (relative): the float noise of a plateau is far smaller, a visible overshoot far larger.
const PEAK_SLACK: f64 = 1e-6;

/// The peak (max |y| at its first time, from the `step` operation) when it is a real
/// extremum: reached before the horizon's last sample, with |y| lower again at the end.
/// A response that still rises at the end of the horizon has no peak (its largest value is
/// only where the horizon cut it): `None`, shown as "—".
pub(crate) fn real_peak(r: &StepResponse) -> Option<(f64, f64)> {
    let (pk, tp) = (r.info.peak?, r.info.peak_time?);
    let (&t_end, &y_end) = (r.t.last()?, r.y.last()?);
    (tp < t_end && y_end.abs() < pk * (1.0 - PEAK_SLACK)).then_some((pk, tp))
}

/// One line of the values box.
fn values_line(r: &StepResponse) -> String {
    if !r.stable {
        return "unstable: no step information".into();
    }
    let i = &r.info;
    let mut parts = Vec::new();
    let s = |v: Option<f64>| v.map_or("—".to_string(), num);
    parts.push(format!("Tr {} s", s(i.rise_time)));
    parts.push(format!("Ts {} s", s(i.settling_time)));
    match real_peak(r) {
        Some((p, t)) => parts.push(format!("peak {} at {} s", num(p), num(t))),
        None => parts.push("peak —".into()),
    }
    if let Some(o) = i.overshoot {
        parts.push(format!("OS {} %", num(o)));
    }
    parts.push(format!("y∞ {}", s(i.steady_state)));
    parts.join(" · ")
}

fn describe(src: &Source, r: &StepResponse, tol: f64) -> String {
    if !r.stable {
        return format!(
            "{}: unstable (poles not strictly stable), no step information",
            src.label
        );
    }
    let i = &r.info;
    let s = |v: Option<f64>| v.map_or("none".to_string(), num);
    let peak = match real_peak(r) {
        Some((p, t)) => format!("peak {} at {} s", num(p), num(t)),
        None => "no peak (still rising at the end of the horizon)".into(),
    };
    format!(
        "{}: rise time {} s, settling time {} s (±{} %), {peak}, overshoot {} %, steady state {}",
        src.label,
        s(i.rise_time),
        s(i.settling_time),
        num(100.0 * tol),
        s(i.overshoot),
        s(i.steady_state)
    )
}

// ---- compute ----

/// What the step plot shows: the systems and their step responses, all on one horizon.
struct StepData {
    srcs: Vec<Source>,
    runs: Vec<StepResponse>,
    /// Settling tolerance (fraction of |y∞|).
    tol: f64,
    /// Rise-time limits (fractions of y∞).
    rise: (f64, f64),
}

/// Runs the `step` operation for every system: the request's first, then the others on
/// its horizon (its last time, unless the request gives `t_final`).
fn compute(r: &StepRequest, o: &PlotOptions, limits: &Limits) -> Result<StepData, ApiError> {
    let srcs = sources(&r.system, o, limits)?;
    let mut runs: Vec<StepResponse> = Vec::with_capacity(srcs.len());
    runs.push(run_step(r.clone(), &srcs[0], limits)?);
    let t_end = runs[0].t.last().copied().filter(|t| *t > 0.0);
    for s in &srcs[1..] {
        let both_continuous = !srcs[0].discrete() && !s.discrete();
        let req = StepRequest {
            system: s.spec.clone(),
            t_final: r.t_final.or(t_end),
            dt: r.dt.filter(|_| both_continuous),
            n_points: r.n_points.filter(|_| both_continuous),
            settling_tolerance: r.settling_tolerance,
            rise_time_limits: r.rise_time_limits.clone(),
            amplitude: r.amplitude,
        };
        runs.push(run_step(req, s, limits)?);
    }
    let tol = r.settling_tolerance.unwrap_or(0.02);
    let rise = match r.rise_time_limits.as_deref() {
        Some([a, b]) => (*a, *b),
        _ => (0.1, 0.9),
    };
    Ok(StepData {
        srcs,
        runs,
        tol,
        rise,
    })
}

// ---- lay out ----

/// Where the step plot goes: the picture, its data ranges and what fits besides the chart.
struct StepLayout {
    w: u32,
    h: u32,
    title: String,
    x: (f64, f64),
    y: (f64, f64),
    show_legend: bool,
    show_footer: bool,
}

/// The ranges (every sample, 0 and the settling bands; the user's when given) and the
/// rows that fit.
fn lay_out(d: &StepData, o: &PlotOptions) -> Result<StepLayout, ApiError> {
    let t_max = d
        .runs
        .iter()
        .filter_map(|r| r.t.last().copied())
        .fold(0.0f64, f64::max);
    let x_auto = if t_max > 0.0 {
        (0.0, t_max)
    } else {
        (0.0, 1.0)
    };
    let mut ys: Vec<f64> = vec![0.0];
    for run in &d.runs {
        ys.extend(run.y.iter().copied());
        if run.stable
            && let Some(yf) = run.info.steady_state
        {
            ys.push(yf + d.tol * yf.abs());
            ys.push(yf - d.tol * yf.abs());
        }
    }
    let (ylo, yhi) = extent(ys).unwrap_or((0.0, 1.0));
    let y_auto = padded(ylo, yhi, 0.07);
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let n = d.srcs.len();
    let (show_legend, show_footer) = geom::fit(h, n, n, 160)?;
    Ok(StepLayout {
        w: o.width.unwrap_or(super::DEFAULT_WIDTH),
        h,
        title: o.title.clone().unwrap_or_else(|| "Step response".into()),
        x: user_or(&o.x_range, x_auto),
        y: user_or(&o.y_range, y_auto),
        show_legend,
        show_footer,
    })
}

// ---- draw ----

/// Renders the step plot of a validated request.
pub(crate) fn render(
    r: &StepRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let d = compute(r, o, limits)?;
    let l = lay_out(&d, o)?;
    let mut styles = Styles::new();
    let svg = draw(&d, &l, &mut styles)?;
    let desc = format!(
        "Step response y(t) for t from 0 to {} s. {}.",
        num(l.x.1),
        d.srcs
            .iter()
            .zip(&d.runs)
            .map(|(s, r)| describe(s, r, d.tol))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(style::decorate(
        &svg,
        &styles,
        &Meta {
            kind: "step",
            title: &l.title,
            desc: &desc,
        },
    ))
}

/// Draws the picture: title, legend, chart, then under the traces the settling bands,
/// the traces, the markers on top, the values under the chart.
fn draw(d: &StepData, l: &StepLayout, styles: &mut Styles) -> Result<String, ApiError> {
    let colors: Vec<RGBColor> = (0..d.srcs.len()).map(|i| styles.trace(i)).collect();
    let entries: Vec<LegendEntry> = if l.show_legend {
        d.srcs
            .iter()
            .enumerate()
            .map(|(i, s)| LegendEntry {
                color: colors[i],
                width: style::trace_width(i),
                shape: s.discrete().then(|| geom::trace_shape(i)),
                label: s.label.clone(),
            })
            .collect()
    } else {
        Vec::new()
    };
    let footer_rows = if l.show_footer { d.runs.len() } else { 0 };
    geom::svg_picture(l.w, l.h, |root| {
        title(root, styles, l.w, &l.title)?;
        let top = geom::TITLE_BAND;
        legend(root, styles, l.w, top, &entries)?;
        let chart_top = top + legend_height(entries.len());
        let area = root.margin(chart_top, footer_height(footer_rows), 0, 0);
        let mut chart = geom::linear_chart(&area, l.x, l.y)?;
        let f = geom::linear_mesh(&mut chart, l.x, l.y, "time t (s)", "output y(t)")?;
        draw_bands(root, &f, d, styles)?;
        draw_traces(root, &f, d, &colors, styles)?;
        draw_markers(root, &f, d, l, styles)?;
        if l.show_footer {
            let rows: Vec<_> = d
                .runs
                .iter()
                .enumerate()
                .map(|(i, r)| (colors[i], style::trace_width(i), values_line(r)))
                .collect();
            footer(root, styles, l.h, &rows)?;
        }
        Ok(())
    })
}

/// The settling bands and steady-state lines (under the traces), y∞ written at the right.
fn draw_bands(root: &Area, f: &Frame, d: &StepData, styles: &mut Styles) -> Result<(), ApiError> {
    let (x0, x1) = (f.x.lo, f.x.hi);
    for (i, run) in d.runs.iter().enumerate() {
        let Some(yf) = run.info.steady_state.filter(|_| run.stable) else {
            continue;
        };
        let base = TRACE_COLORS[i % TRACE_COLORS.len()];
        let bc = styles.role(
            format!("settling-band settling-band-{i}"),
            base,
            Some("4 3"),
        );
        let beta = d.tol * yf.abs();
        band(root, f, (x0, yf - beta), (x1, yf + beta), bc, 0.12)?;
        for y in [yf - beta, yf + beta] {
            polyline(root, f, [(x0, y), (x1, y)], bc, 1)?;
        }
        let sc = styles.role(
            format!("steady-state steady-state-{i}"),
            style::lighten(base, 0.25),
            Some("7 4"),
        );
        polyline(root, f, [(x0, yf), (x1, yf)], sc, 1)?;
        if i == 0 {
            // right end, just outside the band
            let p = f.px(x1, yf);
            let off = beta_px(f, beta) + 3.0;
            let (y, v) = if yf >= 0.0 {
                (p.1 - off, VPos::Bottom)
            } else {
                (p.1 + off, VPos::Top)
            };
            text(
                root,
                (p.0 - 4.0, y),
                &format!("y∞ = {} (±{} %)", num(yf), num(100.0 * d.tol)),
                style::note_font(sc),
                HPos::Right,
                v,
            )?;
        }
    }
    Ok(())
}

/// The responses: continuous ones as lines, discrete ones as stairs with their samples
/// (a marker each when few enough are visible).
fn draw_traces(
    root: &Area,
    f: &Frame,
    d: &StepData,
    colors: &[RGBColor],
    styles: &mut Styles,
) -> Result<(), ApiError> {
    for (i, (run, s)) in d.runs.iter().zip(&d.srcs).enumerate() {
        let pts: Vec<(f64, f64)> = if s.discrete() {
            geom::stairs(&run.t, &run.y)
        } else {
            run.t.iter().copied().zip(run.y.iter().copied()).collect()
        };
        polyline(root, f, pts, colors[i], style::trace_width(i))?;
        if s.discrete() {
            let classes = format!("samples samples-{i}");
            sample_markers(root, f, &run.t, &run.y, i, classes, styles)?;
        }
    }
    Ok(())
}

/// The rise-time, settling-time and peak markers of every stable response (the peak only
/// when it is a real extremum); the request's own carry their values.
fn draw_markers(
    root: &Area,
    f: &Frame,
    d: &StepData,
    l: &StepLayout,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let (r_lo, r_hi) = d.rise;
    let (y0, y1) = l.y;
    for (i, (run, s)) in d.runs.iter().zip(&d.srcs).enumerate() {
        if !run.stable {
            continue;
        }
        let Some(yf) = run.info.steady_state else {
            continue;
        };
        let base = TRACE_COLORS[i % TRACE_COLORS.len()];
        let main = i == 0;
        let sgn = if yf < 0.0 { -1.0 } else { 1.0 };
        if let Some(tr) = run.info.rise_time
            && yf != 0.0
        {
            let rc = styles.role(format!("rise-time rise-time-{i}"), base, Some("2 2"));
            let (ylo, yhi) = (r_lo * yf, r_hi * yf);
            if let Some(thi) = first_reach(run, yhi, sgn, s.discrete()) {
                let tlo = thi - tr;
                polyline(root, f, [(tlo, ylo), (thi, ylo), (thi, yhi)], rc, 1)?;
                let mc = styles.role(format!("rise-time-mark rise-time-{i}"), base, None);
                marker(root, f, f.px(tlo, ylo), Shape::Circle, 4, mc, 2)?;
                marker(root, f, f.px(thi, yhi), Shape::Circle, 4, mc, 2)?;
                if main {
                    let p = f.px(thi, ylo);
                    let v = if yf >= 0.0 { VPos::Top } else { VPos::Bottom };
                    let dy = if yf >= 0.0 { 4.0 } else { -4.0 };
                    text(
                        root,
                        (p.0 + 6.0, p.1 + dy),
                        &format!("Tr = {} s", num(tr)),
                        style::note_font(mc),
                        HPos::Left,
                        v,
                    )?;
                }
            }
        }
        if let Some(ts) = run.info.settling_time
            && let Some(yts) = value_at(run, ts, s.discrete())
        {
            let tc = styles.role(
                format!("settling-time settling-time-{i}"),
                base,
                Some("5 3"),
            );
            polyline(root, f, [(ts, y0.max(0.0f64.min(y1))), (ts, yts)], tc, 1)?;
            let mc = styles.role(format!("settling-time-mark settling-time-{i}"), base, None);
            marker(root, f, f.px(ts, yts), Shape::Diamond, 4, mc, 2)?;
            if main {
                let p = f.px(ts, 0.5 * yts);
                text(
                    root,
                    (p.0 + 5.0, p.1),
                    &format!("Ts = {} s", num(ts)),
                    style::note_font(mc),
                    HPos::Left,
                    VPos::Center,
                )?;
            }
        }
        if let Some((pk, tp)) = real_peak(run) {
            let sign =
                value_at(run, tp, s.discrete()).map_or(1.0, |v| if v < 0.0 { -1.0 } else { 1.0 });
            let yp = sign * pk;
            let pc = styles.role(format!("peak peak-{i}"), base, None);
            let p = f.px(tp, yp);
            marker(root, f, p, Shape::Triangle, 5, pc, 1)?;
            if main && let Some(os) = run.info.overshoot.filter(|v| *v > 0.0) {
                geom::label_near(
                    root,
                    f,
                    (p.0, p.1 - 4.0),
                    &format!(
                        "peak {} at {} s ({} % overshoot)",
                        num(yp),
                        num(tp),
                        num(os)
                    ),
                    style::note_font(pc),
                )?;
            }
        }
    }
    Ok(())
}

/// The settling band's half height in pixels.
fn beta_px(f: &Frame, beta: f64) -> f64 {
    (f.height() * beta / (f.y.hi - f.y.lo)).abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::conventions;
    use crate::api::step::StepInfoOut;

    fn resp(t: Vec<f64>, y: Vec<f64>) -> StepResponse {
        StepResponse {
            t,
            y,
            info: StepInfoOut {
                rise_time: None,
                settling_time: None,
                settling_min: None,
                settling_max: None,
                overshoot: None,
                undershoot: None,
                peak: None,
                peak_time: None,
                steady_state: None,
            },
            stable: true,
            conventions: conventions::step(false),
        }
    }

    #[test]
    fn interpolation_and_stairs() {
        let r = resp(vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 3.0]);
        assert_eq!(value_at(&r, 1.5, false), Some(2.0));
        assert_eq!(value_at(&r, 1.5, true), Some(1.0));
        assert_eq!(first_reach(&r, 2.0, 1.0, false), Some(1.5));
        assert_eq!(first_reach(&r, 2.0, 1.0, true), Some(2.0));
        assert_eq!(geom::stairs(&r.t, &r.y).len(), 5);
    }
}
