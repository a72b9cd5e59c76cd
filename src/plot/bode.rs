//! The Bode plot: magnitude (dB, top) and phase (deg, bottom) over a log frequency axis for
//! every system, with the 0 dB and −180° (± k·360°) references, the gain and phase
//! crossovers and the gain, phase and delay margins of the `margins` operation; a discrete
//! system's Nyquist frequency π/T. Every number comes from `frequency` and `margins`.

use plotters::backend::SVGBackend;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Axis, Frame, LegendEntry, Shape, extent, legend, legend_height, marker, padded, polyline,
    text, ticks, title, user_or, vline,
};
use super::style::{
    self, GRID_BOLD, GRID_LIGHT, INK, Meta, Styles, TRACE_COLORS, log_tick, num, tick,
};
use super::{PlotOptions, Source, overlay_grid, run_frequency, run_margins, sources};
use crate::api::Limits;
use crate::api::frequency::FrequencyRequest;
use crate::api::margins::MarginsResponse;
use crate::error::ApiError;

/// Lowest magnitude shown below the highest (dB): zeros on the axis would stretch it.
const MAX_DB_SPAN: f64 = 240.0;

/// Widest phase range shown (deg): a delay's phase falls without bound.
const MAX_PHASE_SPAN: f64 = 1080.0;

/// Most crossovers marked per system (a delay makes infinitely many).
const MAX_MARKS: usize = 12;

/// Linear interpolation of `v` over log ω.
pub(crate) fn interp_log(w: &[f64], v: &[f64], x: f64) -> Option<f64> {
    if w.is_empty() || x.is_nan() || x <= 0.0 {
        return None;
    }
    let i = w.partition_point(|a| *a < x);
    if i == 0 {
        return (w[0] == x).then(|| v[0]);
    }
    if i >= w.len() {
        return None;
    }
    let (a, b) = (w[i - 1].ln(), w[i].ln());
    let t = if b > a { (x.ln() - a) / (b - a) } else { 0.0 };
    Some(v[i - 1] + t * (v[i] - v[i - 1]))
}

/// The margins line of one system for the values box and the description.
fn margins_line(m: &Option<MarginsResponse>) -> String {
    let Some(m) = m else {
        return "margins not available for this system".into();
    };
    let gm = match (m.gain_margin_db, m.phase_crossover_frequency) {
        (Some(db), Some(w)) => format!("GM {} dB at {} rad/s", num(db), num(w)),
        _ => "GM ∞".into(),
    };
    let pm = match (m.phase_margin, m.gain_crossover_frequency) {
        (Some(p), Some(w)) => format!("PM {}° at {} rad/s", num(p), num(w)),
        _ => "PM ∞".into(),
    };
    let dm = match m.delay_margin {
        Some(d) => format!("DM {} s", num(d)),
        None => "DM ∞".into(),
    };
    let st = if m.stable {
        "closed loop stable"
    } else {
        "closed loop unstable"
    };
    format!("{gm} · {pm} · {dm} · {st}")
}

struct Run<'a> {
    src: &'a Source,
    f: super::Curve,
    m: Option<MarginsResponse>,
}

/// Renders the Bode plot of a validated request.
pub(crate) fn render(
    r: &FrequencyRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let srcs = sources(&r.system, o, limits)?;
    let show_margins = o.margins != Some(false);
    // the log-frequency axis: points at ω = 0 (allowed in the request) are not drawn
    let main = run_frequency(r.clone(), &srcs[0], limits)?.positive();
    let mut runs: Vec<Run> = Vec::with_capacity(srcs.len());
    for (i, s) in srcs.iter().enumerate() {
        let f = if i == 0 {
            main.clone()
        } else {
            let grid = overlay_grid(&main.frequencies, s, limits);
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
            run_frequency(req, s, limits)?
        };
        let m = if show_margins {
            run_margins(s, limits).ok()
        } else {
            None
        };
        runs.push(Run { src: s, f, m });
    }

    let w = o.width.unwrap_or(super::DEFAULT_WIDTH);
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let title_text = o.title.clone().unwrap_or_else(|| "Bode diagram".into());

    // ranges
    let (wlo, whi) =
        extent(runs.iter().flat_map(|r| r.f.frequencies.iter().copied())).unwrap_or((0.1, 10.0));
    let (wlo, whi) = if whi > wlo {
        (wlo, whi)
    } else {
        (wlo / 10.0, whi * 10.0)
    };
    let (x0, x1) = user_or(&o.x_range, (wlo, whi));
    let mut mags: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.f.magnitude_db.iter().copied())
        .collect();
    let mut phases: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.f.phase.iter().copied())
        .collect();
    for run in &runs {
        if let Some(m) = &run.m {
            if m.gain_crossover_frequency.is_some() || m.phase_crossover_frequency.is_some() {
                mags.push(0.0);
            }
            if let (Some(pm), Some(wc)) = (m.phase_margin, m.gain_crossover_frequency)
                && let Some(ph) = interp_log(&run.f.frequencies, &run.f.phase, wc)
            {
                phases.push(ph - pm);
            }
        }
    }
    let (mlo, mhi) = extent(mags).unwrap_or((-20.0, 20.0));
    let mlo = mlo.max(mhi - MAX_DB_SPAN);
    let (y0, y1) = user_or(&o.y_range, padded(mlo, mhi, 0.08));
    let (plo, phi) = extent(phases).unwrap_or((-180.0, 0.0));
    // a delay's phase falls without bound: show the top MAX_PHASE_SPAN degrees
    let plo = plo.max(phi - MAX_PHASE_SPAN);
    let (p0, p1) = padded(plo, phi, 0.08);

    let mut styles = Styles::new();
    let mag_colors: Vec<RGBColor> = (0..srcs.len()).map(|i| styles.trace(i)).collect();
    let phase_colors: Vec<RGBColor> = (0..srcs.len())
        .map(|i| {
            let n = TRACE_COLORS.len();
            styles.role(
                format!("trace trace-{i} phase"),
                TRACE_COLORS[i % n],
                style::TRACE_DASHES[i % n],
            )
        })
        .collect();
    let entries: Vec<LegendEntry> = srcs
        .iter()
        .enumerate()
        .map(|(i, s)| LegendEntry {
            color: mag_colors[i],
            width: style::trace_width(i),
            shape: None,
            label: s.label.clone(),
        })
        .collect();
    let refc = styles.role("reference", (110, 110, 110), Some("6 3"));

    let want_footer = if show_margins { srcs.len() } else { 0 };
    let (show_legend, show_footer) = geom::fit(h, srcs.len(), want_footer, 166)?;
    let entries = if show_legend { entries } else { Vec::new() };
    let footer_rows = if show_footer { want_footer } else { 0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&style::BACKGROUND).map_err(geom::draw_err)?;
        title(&root, &mut styles, w, &title_text)?;
        legend(&root, &mut styles, w, geom::TITLE_BAND, &entries)?;
        let chart_top = geom::TITLE_BAND + legend_height(entries.len());
        let foot = geom::footer_height(footer_rows);
        let area = root.margin(chart_top, foot, 0, 0);
        let avail = (h as i32 - chart_top - foot).max(100);
        let (upper, lower) = area.split_vertically(avail * 47 / 100);

        let xf = |v: &f64| log_tick(*v);
        let none = |_: &f64| String::new();
        let yf = |v: &f64| tick(*v);
        let mut mag = ChartBuilder::on(&upper)
            .margin(10)
            .margin_right(28)
            .margin_bottom(2)
            .x_label_area_size(6)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(geom::draw_err)?;
        mag.configure_mesh()
            .y_desc("magnitude (dB)")
            .axis_desc_style(style::label_font())
            .label_style(style::tick_font())
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .y_max_light_lines(4)
            .axis_style(INK)
            .x_labels(12)
            .y_labels(6)
            .x_label_formatter(&none)
            .y_label_formatter(&yf)
            .draw()
            .map_err(geom::draw_err)?;
        let fm = Frame::new(
            Axis::log(x0, x1),
            Axis::linear(y0, y1),
            &mag.plotting_area().get_pixel_range(),
        );

        let mut ph = ChartBuilder::on(&lower)
            .margin(10)
            .margin_right(28)
            .margin_top(4)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), p0..p1)
            .map_err(geom::draw_err)?;
        ph.configure_mesh()
            .disable_y_mesh()
            .x_desc("frequency ω (rad/s)")
            .y_desc("phase (deg)")
            .axis_desc_style(style::label_font())
            .label_style(style::tick_font())
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .axis_style(INK)
            .x_labels(12)
            .y_labels(0)
            .x_label_formatter(&xf)
            .draw()
            .map_err(geom::draw_err)?;
        let fp = Frame::new(
            Axis::log(x0, x1),
            Axis::linear(p0, p1),
            &ph.plotting_area().get_pixel_range(),
        );
        // the phase grid in degrees: multiples of 15, 30, 45, 90, 180 or 360
        for d in ticks(p0, p1, 6, &[15.0, 30.0, 45.0, 90.0, 180.0, 360.0, 720.0]) {
            let py = fp.px(x0, d).1;
            root.draw(&PathElement::new(
                vec![
                    (fp.left().round() as i32, py.round() as i32),
                    (fp.right().round() as i32, py.round() as i32),
                ],
                geom::stroke(GRID_BOLD, 1),
            ))
            .map_err(geom::draw_err)?;
            text(
                &root,
                (fp.left() - 6.0, py),
                &tick(d),
                style::tick_font(),
                HPos::Right,
                VPos::Center,
            )?;
        }

        // references: 0 dB, −180° + k·360°
        geom::hline(&root, &fm, 0.0, refc, 1)?;
        let kmin = ((p0 + 180.0) / 360.0).ceil() as i64;
        let kmax = ((p1 + 180.0) / 360.0).floor() as i64;
        let mut refs: Vec<f64> = if kmax - kmin <= 3 {
            (kmin..=kmax).map(|k| -180.0 + 360.0 * k as f64).collect()
        } else {
            // a long phase (a delay): −180° and the lines the phase margins refer to
            let mut v = vec![-180.0];
            for run in &runs {
                if let Some(m) = &run.m
                    && let (Some(pm), Some(wc)) = (m.phase_margin, m.gain_crossover_frequency)
                    && let Some(ph) = interp_log(&run.f.frequencies, &run.f.phase, wc)
                {
                    v.push(ph - pm);
                }
            }
            v
        };
        refs.dedup();
        for d in refs {
            geom::hline(&root, &fp, d, refc, 1)?;
        }
        // Nyquist frequencies of discrete systems
        for s in &srcs {
            if let Some(t) = s.ts() {
                let wn = std::f64::consts::PI / t;
                if fm.x.contains(wn) {
                    let nc = styles.role("nyquist-frequency", (70, 70, 70), Some("8 3 2 3"));
                    vline(&root, &fm, wn, nc, 2)?;
                    vline(&root, &fp, wn, nc, 2)?;
                    let p = fm.px(wn, y0);
                    text(
                        &root,
                        (p.0 - 4.0, p.1 - 4.0),
                        &format!("π/T = {}", num(wn)),
                        style::note_font(nc),
                        HPos::Right,
                        VPos::Bottom,
                    )?;
                }
            }
        }

        // traces
        for (i, run) in runs.iter().enumerate() {
            let fr = &run.f;
            polyline(
                &root,
                &fm,
                fr.frequencies
                    .iter()
                    .copied()
                    .zip(fr.magnitude_db.iter().copied()),
                mag_colors[i],
                style::trace_width(i),
            )?;
            polyline(
                &root,
                &fp,
                fr.frequencies.iter().copied().zip(fr.phase.iter().copied()),
                phase_colors[i],
                style::trace_width(i),
            )?;
        }

        // crossovers and margins
        for (i, run) in runs.iter().enumerate() {
            let Some(m) = &run.m else { continue };
            let base = TRACE_COLORS[i % TRACE_COLORS.len()];
            let main = i == 0;
            let fr = &run.f;
            let gcc = styles.role(
                format!("gain-crossover gain-crossover-{i}"),
                base,
                Some("3 3"),
            );
            let pmc = styles.role(format!("phase-margin phase-margin-{i}"), base, None);
            for pmo in m.all.phase_margins.iter().take(MAX_MARKS) {
                let wc = pmo.frequency;
                if !(wc > 0.0 && fm.x.contains(wc)) {
                    continue;
                }
                let headline = m.gain_crossover_frequency == Some(wc);
                marker(&root, &fm, fm.px(wc, 0.0), Shape::Circle, 4, gcc, 2)?;
                if let Some(phase) = interp_log(&fr.frequencies, &fr.phase, wc) {
                    let refd = phase - pmo.value;
                    if headline {
                        vline(&root, &fm, wc, gcc, 1)?;
                        vline(&root, &fp, wc, gcc, 1)?;
                    }
                    if headline {
                        polyline(&root, &fp, [(wc, refd), (wc, phase)], pmc, 3)?;
                    }
                    marker(&root, &fp, fp.px(wc, phase), Shape::Circle, 3, pmc, 2)?;
                    if main && headline {
                        let dm = m
                            .delay_margin
                            .map(|d| format!(", DM {} s", num(d)))
                            .unwrap_or_default();
                        geom::label_near(
                            &root,
                            &fp,
                            fp.px(wc, 0.5 * (refd + phase)),
                            &format!("PM = {}° at {} rad/s{dm}", num(pmo.value), num(wc)),
                            style::note_font(pmc),
                        )?;
                    }
                }
            }
            let pcc = styles.role(
                format!("phase-crossover phase-crossover-{i}"),
                base,
                Some("3 3"),
            );
            let gmc = styles.role(format!("gain-margin gain-margin-{i}"), base, None);
            for g in m.all.gain_margins.iter().take(MAX_MARKS) {
                let wp = g.frequency;
                if !(wp > 0.0 && fm.x.contains(wp)) {
                    continue;
                }
                let headline = m.phase_crossover_frequency == Some(wp);
                if headline {
                    vline(&root, &fm, wp, pcc, 1)?;
                    vline(&root, &fp, wp, pcc, 1)?;
                }
                if let Some(phase) = interp_log(&fr.frequencies, &fr.phase, wp) {
                    marker(&root, &fp, fp.px(wp, phase), Shape::Square, 4, pcc, 2)?;
                }
                if headline {
                    polyline(&root, &fm, [(wp, -g.db), (wp, 0.0)], gmc, 3)?;
                }
                marker(&root, &fm, fm.px(wp, -g.db), Shape::Square, 3, gmc, 2)?;
                if main && headline {
                    geom::label_near(
                        &root,
                        &fm,
                        fm.px(wp, -0.5 * g.db),
                        &format!("GM = {} dB at {} rad/s", num(g.db), num(wp)),
                        style::note_font(gmc),
                    )?;
                }
            }
        }

        // the margins, under the chart
        if footer_rows > 0 {
            let rows: Vec<_> = runs
                .iter()
                .enumerate()
                .map(|(i, r)| (mag_colors[i], style::trace_width(i), margins_line(&r.m)))
                .collect();
            geom::footer(&root, &mut styles, h, &rows)?;
        }
        root.present().map_err(geom::draw_err)?;
    }
    let desc = format!(
        "Bode diagram over {} to {} rad/s: magnitude in dB and phase in degrees. {}.",
        num(x0),
        num(x1),
        runs.iter()
            .map(|r| format!("{}: {}", r.src.label, margins_line(&r.m)))
            .collect::<Vec<_>>()
            .join("; ")
    );
    Ok(style::decorate(
        &svg,
        &styles,
        &Meta {
            kind: "bode",
            title: &title_text,
            desc: &desc,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_interpolation() {
        let w = [1.0, 10.0, 100.0];
        let v = [0.0, 10.0, 20.0];
        assert!((interp_log(&w, &v, 10f64.sqrt()).unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(interp_log(&w, &v, 1.0), Some(0.0));
        assert_eq!(interp_log(&w, &v, 0.5), None);
        assert_eq!(interp_log(&w, &v, 1000.0), None);
    }
}
