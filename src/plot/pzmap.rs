//! The pole-zero map: poles ×, zeros ○ (multiplicities written next to them) of every
//! system, the unit circle (discrete) or the imaginary axis (continuous), the stable region
//! shaded, on equal axes. Every number comes from the `analyze` operation.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Area, Frame, LegendEntry, Shape, equal_axes_chart, extent, legend, legend_height, marker,
    padded, polyline, text, title,
};
use super::style::{self, Meta, Styles, TRACE_COLORS, num};
use super::{PlotOptions, Source, run_analyze, sources};
use crate::api::Limits;
use crate::api::analyze::{AnalyzeRequest, AnalyzeResponse};
use crate::api::system::Complex;
use crate::error::ApiError;

const POLE_SHAPES: [Shape; 3] = [Shape::Cross, Shape::Plus, Shape::Triangle];
const ZERO_SHAPES: [Shape; 3] = [Shape::Circle, Shape::Square, Shape::Diamond];

/// Roots grouped with their multiplicity (within 1e-4·max(1, |r|): the display groups what
/// a root finder splits).
pub(crate) fn group(roots: &[Complex]) -> Vec<(Complex, usize)> {
    let mut out: Vec<(Complex, usize)> = Vec::new();
    for r in roots {
        let near = out.iter_mut().find(|(c, _)| {
            let d = (c.re - r.re).hypot(c.im - r.im);
            d <= 1e-4 * c.re.hypot(c.im).max(1.0)
        });
        match near {
            Some((_, n)) => *n += 1,
            None => out.push((*r, 1)),
        }
    }
    out
}

fn list(roots: &[Complex]) -> String {
    if roots.is_empty() {
        return "none".into();
    }
    roots
        .iter()
        .map(|c| {
            if c.im == 0.0 {
                num(c.re)
            } else if c.im > 0.0 {
                format!("{}+{}j", num(c.re), num(c.im))
            } else {
                format!("{}−{}j", num(c.re), num(-c.im))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

// ---- compute ----

/// The systems (all of one plane) and their poles and zeros.
fn compute(
    r: &AnalyzeRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<(Vec<Source>, Vec<AnalyzeResponse>), ApiError> {
    let srcs = sources(&r.system, o, limits)?;
    let discrete = srcs[0].discrete();
    if let Some(s) = srcs.iter().find(|s| s.discrete() != discrete) {
        return Err(ApiError::invalid(
            s.pointer.clone(),
            if discrete {
                "a pole-zero map shows one plane: this overlay is continuous and /system is discrete (give it a ts, or plot it on its own)"
            } else {
                "a pole-zero map shows one plane: this overlay is discrete and /system is continuous (plot it on its own)"
            },
        ));
    }
    let mut runs: Vec<AnalyzeResponse> = vec![run_analyze(r.clone(), &srcs[0], limits)?];
    for s in &srcs[1..] {
        let req = AnalyzeRequest {
            system: s.spec.clone(),
            n_samples: None,
        };
        runs.push(run_analyze(req, s, limits)?);
    }
    Ok((srcs, runs))
}

// ---- lay out ----

/// The picture, the automatic view (before equal axes) and what fits.
struct PzLayout {
    w: u32,
    h: u32,
    title: String,
    discrete: bool,
    x_auto: (f64, f64),
    y_auto: (f64, f64),
    show_legend: bool,
}

/// The automatic view: every root, and the unit circle (discrete) or the origin.
fn lay_out(
    srcs: &[Source],
    runs: &[AnalyzeResponse],
    o: &PlotOptions,
) -> Result<PzLayout, ApiError> {
    let discrete = srcs[0].discrete();
    let roots = || {
        runs.iter()
            .flat_map(|a| a.poles.iter().chain(a.zeros.iter()))
            .copied()
    };
    let fixed: &[(f64, f64)] = if discrete {
        &[(-1.0, -1.0), (1.0, 1.0)]
    } else {
        &[(0.0, 0.0)]
    };
    let (xlo, xhi) =
        extent(roots().map(|c| c.re).chain(fixed.iter().map(|p| p.0))).unwrap_or((-1.0, 1.0));
    let yabs = extent(
        roots()
            .map(|c| c.im.abs())
            .chain(fixed.iter().map(|p| p.1.abs())),
    )
    .map_or(1.0, |e| e.1);
    let yabs = if yabs > 0.0 {
        yabs
    } else {
        0.5 * (xhi - xlo).max(1.0)
    };
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let (show_legend, _) = geom::fit(h, srcs.len(), 0, 160)?;
    Ok(PzLayout {
        w: o.width.unwrap_or(super::DEFAULT_WIDTH),
        h,
        title: o.title.clone().unwrap_or_else(|| "Pole-zero map".into()),
        discrete,
        x_auto: padded(xlo, xhi, 0.12),
        y_auto: padded(-yabs, yabs, 0.12),
        show_legend,
    })
}

// ---- draw ----

/// Renders the pole-zero map of a validated request.
pub(crate) fn render(
    r: &AnalyzeRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let (srcs, runs) = compute(r, o, limits)?;
    let l = lay_out(&srcs, &runs, o)?;
    let mut styles = Styles::new();
    let svg = draw(&srcs, &runs, &l, o, &mut styles)?;
    let (var, boundary) = if l.discrete {
        ("z", "the unit circle |z| = 1 (stable inside)")
    } else {
        ("s", "the imaginary axis (stable to its left)")
    };
    let desc = format!(
        "Pole-zero map in the {var}-plane with {boundary}. {}.",
        srcs.iter()
            .zip(&runs)
            .map(|(s, a)| format!(
                "{}: poles {}; zeros {}; {}",
                s.label,
                list(&a.poles),
                list(&a.zeros),
                if a.stable { "stable" } else { "not stable" }
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(style::decorate(
        &svg,
        &styles,
        &Meta {
            kind: "pzmap",
            title: &l.title,
            desc: &desc,
        },
    ))
}

/// The legend entry of system `i`: its pole marker and the shapes of its roots.
fn entry(i: usize, s: &Source, color: RGBColor) -> LegendEntry {
    LegendEntry {
        color,
        width: style::trace_width(i),
        shape: Some(POLE_SHAPES[i % 3]),
        label: format!(
            "{}   ({} poles, {} zeros)",
            s.label,
            match POLE_SHAPES[i % 3] {
                Shape::Cross => "×",
                Shape::Plus => "+",
                _ => "▲",
            },
            match ZERO_SHAPES[i % 3] {
                Shape::Circle => "○",
                Shape::Square => "□",
                _ => "◇",
            }
        ),
    }
}

/// Draws the picture: title, legend, the equal-axes chart, the stable region and its
/// boundary, the roots with their multiplicities, the note on a discrete delay.
fn draw(
    srcs: &[Source],
    runs: &[AnalyzeResponse],
    l: &PzLayout,
    o: &PlotOptions,
    styles: &mut Styles,
) -> Result<String, ApiError> {
    let pole_c: Vec<RGBColor> = (0..srcs.len())
        .map(|i| {
            styles.role(
                format!("pole pole-{i}"),
                TRACE_COLORS[i % TRACE_COLORS.len()],
                None,
            )
        })
        .collect();
    let zero_c: Vec<RGBColor> = (0..srcs.len())
        .map(|i| {
            styles.role(
                format!("zero zero-{i}"),
                TRACE_COLORS[i % TRACE_COLORS.len()],
                None,
            )
        })
        .collect();
    let legend_c: Vec<RGBColor> = (0..srcs.len()).map(|i| styles.trace(i)).collect();
    let entries: Vec<LegendEntry> = if l.show_legend {
        srcs.iter()
            .enumerate()
            .map(|(i, s)| entry(i, s, legend_c[i]))
            .collect()
    } else {
        Vec::new()
    };
    let discrete = l.discrete;
    geom::svg_picture(l.w, l.h, |root| {
        title(root, styles, l.w, &l.title)?;
        legend(root, styles, l.w, geom::TITLE_BAND, &entries)?;
        let chart_top = geom::TITLE_BAND + legend_height(entries.len());
        let area = root.margin(chart_top, 0, 0, 0);
        let (mut chart, (x0, x1), (y0, y1)) =
            equal_axes_chart(&area, l.x_auto, l.y_auto, &o.x_range, &o.y_range)?;
        let (xd, yd) = if discrete {
            ("real axis: Re z", "imaginary axis: Im z")
        } else {
            ("real axis: Re s (1/s)", "imaginary axis: Im s (rad/s)")
        };
        let f = geom::linear_mesh(&mut chart, (x0, x1), (y0, y1), xd, yd)?;
        draw_region(root, &f, discrete, styles)?;
        for (i, a) in runs.iter().enumerate() {
            let mc = styles.role(format!("multiplicity multiplicity-{i}"), (30, 30, 30), None);
            for (roots, shape, c, size) in [
                (&a.zeros, ZERO_SHAPES[i % 3], zero_c[i], 6),
                (&a.poles, POLE_SHAPES[i % 3], pole_c[i], 6),
            ] {
                for (z, n) in group(roots) {
                    let p = f.px(z.re, z.im);
                    marker(root, &f, p, shape, size, c, 2)?;
                    if n > 1 && f.contains_px(p) {
                        text(
                            root,
                            (p.0 + 8.0, p.1 - 6.0),
                            &n.to_string(),
                            style::note_font(mc),
                            HPos::Left,
                            VPos::Bottom,
                        )?;
                    }
                }
            }
        }
        // a discrete delay z^-N: N poles at z = 0 that `analyze` does not list
        let n = runs[0].system.delay.value();
        if discrete && n > 0.0 {
            let nc = styles.role("delay-note", (40, 40, 40), None);
            text(
                root,
                (f.left() + 6.0, f.bottom() - 6.0),
                &format!("z^(-{n}): the delay adds {n} pole(s) at z = 0, not drawn"),
                style::note_font(nc),
                HPos::Left,
                VPos::Bottom,
            )?;
        }
        Ok(())
    })
}

/// The stable region (the unit disk or the left half plane) shaded, then its boundary
/// and the axes.
fn draw_region(
    root: &Area,
    f: &Frame,
    discrete: bool,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let sc = styles.role("stable-region", (225, 238, 225), None);
    if discrete {
        let disk: Vec<geom::Px> = (0..=180)
            .map(|k| {
                let a = (2 * k) as f64 * std::f64::consts::PI / 180.0;
                f.px(a.cos(), a.sin())
            })
            .collect();
        if disk.iter().all(|p| f.contains_px(*p)) {
            let pts = disk
                .iter()
                .map(|p| (p.0.round() as i32, p.1.round() as i32))
                .collect();
            geom::polygon(root, pts, sc, 0.6)?;
        }
    } else {
        let (x1, y0, y1) = (f.x.hi, f.y.lo, f.y.hi);
        geom::band(root, f, (f.x.lo, y0), (0.0f64.min(x1), y1), sc, 0.6)?;
    }
    let rc = styles.role("real-axis", (150, 150, 150), None);
    geom::hline(root, f, 0.0, rc, 1)?;
    if discrete {
        let ic = styles.role("imaginary-axis", (150, 150, 150), None);
        geom::vline(root, f, 0.0, ic, 1)?;
        let uc = styles.role("unit-circle", (60, 60, 60), Some("5 3"));
        polyline(
            root,
            f,
            (0..=360).map(|k| {
                let a = (k as f64).to_radians();
                (a.cos(), a.sin())
            }),
            uc,
            2,
        )
    } else {
        let ic = styles.role("imaginary-axis", (60, 60, 60), Some("5 3"));
        geom::vline(root, f, 0.0, ic, 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multiplicities() {
        let c = |re, im| Complex { re, im };
        let g = group(&[c(-1.0, 0.0), c(-1.0 + 1e-9, 0.0), c(0.5, 0.5), c(0.5, -0.5)]);
        assert_eq!(g.len(), 3);
        assert_eq!(g[0].1, 2);
    }
}
