//! The Nyquist plot: G(jω) (discrete G(e^{jωT})) for ω ≥ 0 of every system with arrows in
//! the direction of increasing ω, its mirror image (ω ≤ 0), the critical point −1 and the
//! unit circle, on equal axes. Every number comes from the `frequency` operation.

use plotters::backend::SVGBackend;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, LegendEntry, Shape, equal_axes_chart, extent, legend, legend_height, marker, padded,
    polyline, text, title,
};
use super::style::{self, Meta, Styles, TRACE_COLORS, num};
use super::{PlotOptions, overlay_grid, run_frequency, sources};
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

/// Renders the Nyquist plot of a validated request.
pub(crate) fn render(
    r: &FrequencyRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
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

    let w = o.width.unwrap_or(super::DEFAULT_WIDTH);
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let title_text = o.title.clone().unwrap_or_else(|| "Nyquist diagram".into());
    let discrete = srcs.iter().any(|s| s.discrete());
    let continuous = srcs.iter().any(|s| !s.discrete());
    let gname = match (continuous, discrete) {
        (true, false) => "G(jω)",
        (false, true) => "G(e^jωT)",
        _ => "G",
    };

    // the automatic view: the curve within the view radius, −1 and the unit circle
    let rad = view_radius(&runs);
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
    let x_auto = padded(xlo, xhi, 0.06);
    let y_auto = padded(-yabs, yabs, 0.06);

    let mut styles = Styles::new();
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
    let entries: Vec<LegendEntry> = srcs
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            color: colors[i],
            width: style::trace_width(i),
            shape: None,
            label: s.label.clone(),
        })
        .collect();

    let (show_legend, _) = geom::fit(h, srcs.len(), 0, 160)?;
    let entries = if show_legend { entries } else { Vec::new() };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&style::BACKGROUND).map_err(geom::draw_err)?;
        title(&root, &mut styles, w, &title_text)?;
        legend(&root, &mut styles, w, geom::TITLE_BAND, &entries)?;
        let chart_top = geom::TITLE_BAND + legend_height(entries.len());
        let area = root.margin(chart_top, 0, 0, 0);
        let (mut chart, (x0, x1), (y0, y1)) =
            equal_axes_chart(&area, x_auto, y_auto, &o.x_range, &o.y_range)?;
        let f = geom::linear_mesh(
            &mut chart,
            (x0, x1),
            (y0, y1),
            &format!("real axis: Re {gname}"),
            &format!("imaginary axis: Im {gname}"),
        )?;

        // axes through the origin and the unit circle
        let axc = styles.role("real-axis", (150, 150, 150), None);
        geom::hline(&root, &f, 0.0, axc, 1)?;
        let iac = styles.role("imaginary-axis", (150, 150, 150), None);
        geom::vline(&root, &f, 0.0, iac, 1)?;
        let uc = styles.role("unit-circle", (120, 120, 120), Some("2 3"));
        polyline(
            &root,
            &f,
            (0..=360).map(|k| {
                let a = (k as f64).to_radians();
                (a.cos(), a.sin())
            }),
            uc,
            1,
        )?;

        // mirrors under the curves
        for (i, run) in runs.iter().enumerate() {
            polyline(
                &root,
                &f,
                run.real.iter().copied().zip(run.imag.iter().map(|v| -v)),
                mirror[i],
                1,
            )?;
        }
        for (i, run) in runs.iter().enumerate() {
            let pts: Vec<(f64, f64)> = run
                .real
                .iter()
                .copied()
                .zip(run.imag.iter().copied())
                .collect();
            polyline(
                &root,
                &f,
                pts.iter().copied(),
                colors[i],
                style::trace_width(i),
            )?;
            // arrows (increasing ω) at a third and two thirds of the visible length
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
            if total > 40.0 {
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
                            geom::polygon(&root, vec![r(tip), r(b1), r(b2)], ac, 1.0)?;
                        }
                    }
                }
            }
        }

        // the critical point
        let cc = styles.role("critical-point", (200, 0, 0), None);
        let p = f.px(-1.0, 0.0);
        marker(&root, &f, p, Shape::Plus, 7, cc, 2)?;
        marker(&root, &f, p, Shape::Circle, 4, cc, 2)?;
        if f.contains_px(p) {
            text(
                &root,
                (p.0 - 6.0, p.1 + 6.0),
                "−1",
                style::note_font(cc),
                HPos::Right,
                VPos::Top,
            )?;
        }
        root.present().map_err(geom::draw_err)?;
    }
    let desc = format!(
        "Nyquist diagram: {gname} for ω ≥ 0 (solid, arrows in the direction of increasing ω) and its mirror for ω ≤ 0 (dotted), the critical point −1 and the unit circle, equal axes, view radius {}. Systems: {}.",
        num(rad),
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
            title: &title_text,
            desc: &desc,
        },
    ))
}
