//! The Nyquist plot: G(jω) (discrete G(e^{jωT})) for ω ≥ 0 of every system with arrows in
//! the direction of increasing ω, its mirror image (ω ≤ 0), the critical point −1 and the
//! unit circle, on equal axes. Every number comes from the `frequency` operation.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Area, Frame, LegendEntry, Shape, equal_axes_chart, extent, legend, legend_height, marker,
    padded, polyline, text, title,
};
use super::style::{self, Meta, Styles, TRACE_COLORS, num};
use super::{PlotOptions, Source, overlay_grid, run_frequency, sources};
use crate::api::Limits;
use crate::api::frequency::FrequencyRequest;
use crate::error::ApiError;

/// Largest |G| shown whole; beyond, the view keeps the region around −1.
const WHOLE_CURVE: f64 = 10.0;
/// The view radius around the origin when the curve is larger.
const ZOOMED_RADIUS: f64 = 4.0;

/// The automatic view radius: the whole curve when it is small (|G| ≤ 10 everywhere), else
/// the region around −1 and the unit circle that decides stability (±4).
fn view_radius(runs: &[super::Curve]) -> f64 {
    let max = runs
        .iter()
        .flat_map(|r| r.magnitude.iter().copied())
        .filter(|m| m.is_finite())
        .fold(0.0f64, f64::max);
    if max <= WHOLE_CURVE {
        max.max(1.2)
    } else {
        ZOOMED_RADIUS
    }
}

// ---- compute ----

/// The systems and their frequency responses (overlays on the request's grid).
fn compute(
    r: &FrequencyRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<(Vec<Source>, Vec<super::Curve>), ApiError> {
    let srcs = sources(&r.system, o, limits)?;
    let main = run_frequency(r.clone(), &srcs[0], limits)?;
    let mut runs = vec![main];
    for s in &srcs[1..] {
        let grid = overlay_grid(&runs[0].frequencies, s, limits);
        if grid.is_empty() {
            return Err(ApiError::invalid(
                s.pointer.clone(),
                "no frequency of the plot's grid lies below this system's Nyquist frequency π/T; lower w_min",
            ));
        }
        let req = FrequencyRequest {
            system: s.spec.clone(),
            frequencies: Some(grid),
            w_min: None,
            w_max: None,
            n_points: None,
        };
        runs.push(run_frequency(req, s, limits)?);
    }
    Ok((srcs, runs))
}

// ---- lay out ----

/// The picture, the automatic view (before equal axes) and what fits.
struct NyquistLayout {
    w: u32,
    h: u32,
    title: String,
    /// `G(jω)`, `G(e^jωT)` or `G` (both kinds).
    gname: &'static str,
    /// The view radius.
    rad: f64,
    x_auto: (f64, f64),
    y_auto: (f64, f64),
    show_legend: bool,
}

/// The automatic view: the curve within the view radius, −1 and the unit circle.
fn lay_out(
    srcs: &[Source],
    runs: &[super::Curve],
    o: &PlotOptions,
) -> Result<NyquistLayout, ApiError> {
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let discrete = srcs.iter().any(|s| s.discrete());
    let continuous = srcs.iter().any(|s| !s.discrete());
    let gname = match (continuous, discrete) {
        (true, false) => "G(jω)",
        (false, true) => "G(e^jωT)",
        _ => "G",
    };
    let rad = view_radius(runs);
    let pts = runs.iter().flat_map(|r| {
        r.real
            .iter()
            .copied()
            .zip(r.imag.iter().copied())
            .filter(|(x, y)| x.hypot(*y) <= rad)
    });
    let xs: Vec<(f64, f64)> = pts.collect();
    let (xlo, xhi) = extent(xs.iter().map(|p| p.0).chain([-1.0, 1.0])).unwrap_or((-1.0, 1.0));
    let (yabs, _) = extent(xs.iter().map(|p| p.1.abs()).chain([1.0]))
        .map(|(_, hi)| (hi, hi))
        .unwrap_or((1.0, 1.0));
    let (show_legend, _) = geom::fit(h, srcs.len(), 0, 160)?;
    Ok(NyquistLayout {
        w: o.width.unwrap_or(super::DEFAULT_WIDTH),
        h,
        title: o.title.clone().unwrap_or_else(|| "Nyquist diagram".into()),
        gname,
        rad,
        x_auto: padded(xlo, xhi, 0.06),
        y_auto: padded(-yabs, yabs, 0.06),
        show_legend,
    })
}

// ---- draw ----

/// Renders the Nyquist plot of a validated request.
pub(crate) fn render(
    r: &FrequencyRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let (srcs, runs) = compute(r, o, limits)?;
    let l = lay_out(&srcs, &runs, o)?;
    let mut styles = Styles::new();
    let svg = draw(&srcs, &runs, &l, o, &mut styles)?;
    let desc = format!(
        "Nyquist diagram: {} for ω ≥ 0 (solid, arrows in the direction of increasing ω) and its mirror for ω ≤ 0 (dotted), the critical point −1 and the unit circle, equal axes, view radius {}. Systems: {}.",
        l.gname,
        num(l.rad),
        srcs.iter()
            .map(|s| s.label.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(style::decorate(
        &svg,
        &styles,
        &Meta {
            kind: "nyquist",
            title: &l.title,
            desc: &desc,
        },
    ))
}

/// Draws the picture: title, legend, the equal-axes chart, the axes and the unit circle,
/// the mirrors, the curves with their arrows, the critical point.
fn draw(
    srcs: &[Source],
    runs: &[super::Curve],
    l: &NyquistLayout,
    o: &PlotOptions,
    styles: &mut Styles,
) -> Result<String, ApiError> {
    let colors: Vec<RGBColor> = (0..srcs.len()).map(|i| styles.trace(i)).collect();
    let mirror: Vec<RGBColor> = (0..srcs.len())
        .map(|i| {
            styles.role(
                format!("mirror mirror-{i}"),
                style::lighten(TRACE_COLORS[i % TRACE_COLORS.len()], 0.45),
                Some("3 4"),
            )
        })
        .collect();
    let entries: Vec<LegendEntry> = if l.show_legend {
        srcs.iter()
            .enumerate()
            .map(|(i, s)| LegendEntry {
                color: colors[i],
                width: style::trace_width(i),
                shape: None,
                label: s.label.clone(),
            })
            .collect()
    } else {
        Vec::new()
    };
    geom::svg_picture(l.w, l.h, |root| {
        title(root, styles, l.w, &l.title)?;
        legend(root, styles, l.w, geom::TITLE_BAND, &entries)?;
        let chart_top = geom::TITLE_BAND + legend_height(entries.len());
        let area = root.margin(chart_top, 0, 0, 0);
        let (mut chart, (x0, x1), (y0, y1)) =
            equal_axes_chart(&area, l.x_auto, l.y_auto, &o.x_range, &o.y_range)?;
        let f = geom::linear_mesh(
            &mut chart,
            (x0, x1),
            (y0, y1),
            &format!("real axis: Re {}", l.gname),
            &format!("imaginary axis: Im {}", l.gname),
        )?;
        draw_axes(root, &f, styles)?;
        // mirrors under the curves
        for (i, run) in runs.iter().enumerate() {
            polyline(
                root,
                &f,
                run.real.iter().copied().zip(run.imag.iter().map(|v| -v)),
                mirror[i],
                1,
            )?;
        }
        for (i, run) in runs.iter().enumerate() {
            draw_curve(root, &f, run, i, colors[i], styles)?;
        }
        draw_critical_point(root, &f, styles)
    })
}

/// The axes through the origin and the unit circle.
fn draw_axes(root: &Area, f: &Frame, styles: &mut Styles) -> Result<(), ApiError> {
    let axc = styles.role("real-axis", (150, 150, 150), None);
    geom::hline(root, f, 0.0, axc, 1)?;
    let iac = styles.role("imaginary-axis", (150, 150, 150), None);
    geom::vline(root, f, 0.0, iac, 1)?;
    let uc = styles.role("unit-circle", (120, 120, 120), Some("2 3"));
    polyline(
        root,
        f,
        (0..=360).map(|k| {
            let a = (k as f64).to_radians();
            (a.cos(), a.sin())
        }),
        uc,
        1,
    )
}

/// One curve for ω ≥ 0 with arrows (increasing ω) at a third and two thirds of its
/// visible length.
fn draw_curve(
    root: &Area,
    f: &Frame,
    run: &super::Curve,
    i: usize,
    color: RGBColor,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let pts: Vec<(f64, f64)> = run
        .real
        .iter()
        .copied()
        .zip(run.imag.iter().copied())
        .collect();
    polyline(root, f, pts.iter().copied(), color, style::trace_width(i))?;
    let ac = styles.role(
        format!("arrow arrow-{i}"),
        TRACE_COLORS[i % TRACE_COLORS.len()],
        None,
    );
    let px: Vec<geom::Px> = pts
        .iter()
        .map(|(x, y)| f.px(*x, *y))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let visible: Vec<usize> = (1..px.len())
        .filter(|&k| f.contains_px(px[k]) && f.contains_px(px[k - 1]))
        .collect();
    let seg = |k: usize| (px[k].0 - px[k - 1].0).hypot(px[k].1 - px[k - 1].1);
    let total: f64 = visible.iter().map(|&k| seg(k)).sum();
    if total <= 40.0 {
        return Ok(());
    }
    let mut acc = 0.0;
    let mut targets = vec![total / 3.0, 2.0 * total / 3.0];
    for &k in &visible {
        acc += seg(k);
        if let Some(&t) = targets.first()
            && acc >= t
        {
            targets.remove(0);
            // direction from a few pixels back
            let (x, y) = px[k];
            let mut j = k - 1;
            while j > 0 && (px[j].0 - x).hypot(px[j].1 - y) < 6.0 {
                j -= 1;
            }
            let (dx, dy) = (x - px[j].0, y - px[j].1);
            let n = dx.hypot(dy);
            if n > 0.0 {
                let (ux, uy) = (dx / n, dy / n);
                let (l, wd) = (11.0, 5.0);
                let tip = (x, y);
                let b1 = (x - l * ux - wd * uy, y - l * uy + wd * ux);
                let b2 = (x - l * ux + wd * uy, y - l * uy - wd * ux);
                let r = |p: geom::Px| (p.0.round() as i32, p.1.round() as i32);
                geom::polygon(root, vec![r(tip), r(b1), r(b2)], ac, 1.0)?;
            }
        }
    }
    Ok(())
}

/// The critical point −1.
fn draw_critical_point(root: &Area, f: &Frame, styles: &mut Styles) -> Result<(), ApiError> {
    let cc = styles.role("critical-point", (200, 0, 0), None);
    let p = f.px(-1.0, 0.0);
    marker(root, f, p, Shape::Plus, 7, cc, 2)?;
    marker(root, f, p, Shape::Circle, 4, cc, 2)?;
    if f.contains_px(p) {
        text(
            root,
            (p.0 - 6.0, p.1 + 6.0),
            "−1",
            style::note_font(cc),
            HPos::Right,
            VPos::Top,
        )?;
    }
    Ok(())
}
