//! The Bode plot: magnitude (dB, top) and phase (deg, bottom) over a log frequency axis for
//! every system, with the 0 dB and −180° (± k·360°) references, the gain and phase
//! crossovers and the gain, phase and delay margins of the `margins` operation; a discrete
//! system's Nyquist frequency π/T. Every number comes from `frequency` and `margins`.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::geom::{
    self, Area, Axis, Frame, LegendEntry, Shape, extent, legend, legend_height, marker, padded,
    polyline, text, ticks, title, user_or, vline,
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

/// A decade at least this wide (px) gets its 2 and 5 labelled too (plotters labels the
/// decades only): 45 px from 1 to 2, room for a label like `0.02`.
const MINOR_LABEL_DECADE_PX: f64 = 150.0;

/// The minor values labelled in a wide decade (× 10^k).
const MINOR_LABELS: [f64; 2] = [2.0, 5.0];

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

// ---- compute ----

/// One system's data: its frequency response and (when marked) its margins.
struct Run<'a> {
    src: &'a Source,
    f: super::Curve,
    m: Option<MarginsResponse>,
}

/// Runs `frequency` for every system (overlays on the request's grid, below their
/// Nyquist frequency) and, unless `margins` is false, `margins`.
fn compute<'a>(
    r: &FrequencyRequest,
    srcs: &'a [Source],
    show_margins: bool,
    limits: &Limits,
) -> Result<Vec<Run<'a>>, ApiError> {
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
    Ok(runs)
}

/// The phase a phase margin is measured from at the gain crossover (−180° + k·360°):
/// the phase there minus the margin.
fn margin_reference(run: &Run) -> Option<f64> {
    let m = run.m.as_ref()?;
    let (pm, wc) = (m.phase_margin?, m.gain_crossover_frequency?);
    interp_log(&run.f.frequencies, &run.f.phase, wc).map(|ph| ph - pm)
}

// ---- lay out ----

/// Where the Bode plot goes: the picture, the frequency, magnitude and phase ranges,
/// what fits.
struct BodeLayout {
    w: u32,
    h: u32,
    title: String,
    /// Frequencies (rad/s).
    x: (f64, f64),
    /// Magnitude (dB).
    y: (f64, f64),
    /// Phase (deg).
    p: (f64, f64),
    show_legend: bool,
    footer_rows: usize,
}

/// The ranges: every frequency; every magnitude (at most [`MAX_DB_SPAN`] below the top)
/// and 0 dB when a crossover is marked; every phase (the top [`MAX_PHASE_SPAN`]) and the
/// margins' reference lines.
fn lay_out(runs: &[Run], o: &PlotOptions, show_margins: bool) -> Result<BodeLayout, ApiError> {
    let (wlo, whi) =
        extent(runs.iter().flat_map(|r| r.f.frequencies.iter().copied())).unwrap_or((0.1, 10.0));
    let (wlo, whi) = if whi > wlo {
        (wlo, whi)
    } else {
        (wlo / 10.0, whi * 10.0)
    };
    let mut mags: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.f.magnitude_db.iter().copied())
        .collect();
    let mut phases: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.f.phase.iter().copied())
        .collect();
    for run in runs {
        if let Some(m) = &run.m
            && (m.gain_crossover_frequency.is_some() || m.phase_crossover_frequency.is_some())
        {
            mags.push(0.0);
        }
        phases.extend(margin_reference(run));
    }
    let (mlo, mhi) = extent(mags).unwrap_or((-20.0, 20.0));
    let mlo = mlo.max(mhi - MAX_DB_SPAN);
    let (plo, phi) = extent(phases).unwrap_or((-180.0, 0.0));
    // a delay's phase falls without bound: show the top MAX_PHASE_SPAN degrees
    let plo = plo.max(phi - MAX_PHASE_SPAN);
    let h = o.height.unwrap_or(super::DEFAULT_HEIGHT);
    let want_footer = if show_margins { runs.len() } else { 0 };
    let (show_legend, show_footer) = geom::fit(h, runs.len(), want_footer, 166)?;
    Ok(BodeLayout {
        w: o.width.unwrap_or(super::DEFAULT_WIDTH),
        h,
        title: o.title.clone().unwrap_or_else(|| "Bode diagram".into()),
        x: user_or(&o.x_range, (wlo, whi)),
        y: user_or(&o.y_range, padded(mlo, mhi, 0.08)),
        p: padded(plo, phi, 0.08),
        show_legend,
        footer_rows: if show_footer { want_footer } else { 0 },
    })
}

/// The −180° + k·360° reference lines in the phase range: all of them when there are at
/// most four, else (a delay's long phase) −180° and the lines the phase margins refer to.
fn phase_references(runs: &[Run], p: (f64, f64)) -> Vec<f64> {
    let kmin = ((p.0 + 180.0) / 360.0).ceil() as i64;
    let kmax = ((p.1 + 180.0) / 360.0).floor() as i64;
    let mut refs: Vec<f64> = if kmax - kmin <= 3 {
        (kmin..=kmax).map(|k| -180.0 + 360.0 * k as f64).collect()
    } else {
        let mut v = vec![-180.0];
        v.extend(runs.iter().filter_map(margin_reference));
        v
    };
    refs.dedup();
    refs
}

// ---- draw ----

/// Renders the Bode plot of a validated request.
pub(crate) fn render(
    r: &FrequencyRequest,
    o: &PlotOptions,
    limits: &Limits,
) -> Result<String, ApiError> {
    let srcs = sources(&r.system, o, limits)?;
    let show_margins = o.margins != Some(false);
    let runs = compute(r, &srcs, show_margins, limits)?;
    let l = lay_out(&runs, o, show_margins)?;
    let mut styles = Styles::new();
    let svg = draw(&runs, &l, &mut styles)?;
    let desc = format!(
        "Bode diagram over {} to {} rad/s: magnitude in dB and phase in degrees. {}.",
        num(l.x.0),
        num(l.x.1),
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
            title: &l.title,
            desc: &desc,
        },
    ))
}

/// Draws the picture: title, legend, the magnitude and phase panes, the references, the
/// traces, the crossovers and margins, the margins' values under the chart.
fn draw(runs: &[Run], l: &BodeLayout, styles: &mut Styles) -> Result<String, ApiError> {
    let n = runs.len();
    let mag_colors: Vec<RGBColor> = (0..n).map(|i| styles.trace(i)).collect();
    let phase_colors: Vec<RGBColor> = (0..n)
        .map(|i| {
            let k = TRACE_COLORS.len();
            styles.role(
                format!("trace trace-{i} phase"),
                TRACE_COLORS[i % k],
                style::TRACE_DASHES[i % k],
            )
        })
        .collect();
    let entries: Vec<LegendEntry> = if l.show_legend {
        runs.iter()
            .enumerate()
            .map(|(i, r)| LegendEntry {
                color: mag_colors[i],
                width: style::trace_width(i),
                shape: None,
                label: r.src.label.clone(),
            })
            .collect()
    } else {
        Vec::new()
    };
    let refc = styles.role("reference", (110, 110, 110), Some("6 3"));
    geom::svg_picture(l.w, l.h, |root| {
        title(root, styles, l.w, &l.title)?;
        legend(root, styles, l.w, geom::TITLE_BAND, &entries)?;
        let chart_top = geom::TITLE_BAND + legend_height(entries.len());
        let (fm, fp) = draw_panes(root, l, chart_top)?;

        // references: 0 dB, −180° + k·360° (named after the traces are known)
        geom::hline(root, &fm, 0.0, refc, 1)?;
        let refs = phase_references(runs, l.p);
        for d in &refs {
            geom::hline(root, &fp, *d, refc, 1)?;
        }
        draw_nyquist_frequencies(root, &fm, &fp, runs, styles)?;
        // what a note must not cover: the traces, then the crossover lines and margin bars
        let mut mag_lines = Vec::new();
        let mut phase_lines = Vec::new();
        for (i, run) in runs.iter().enumerate() {
            let fr = &run.f;
            let w = || fr.frequencies.iter().copied();
            let width = style::trace_width(i);
            let mag = || w().zip(fr.magnitude_db.iter().copied());
            let phase = || w().zip(fr.phase.iter().copied());
            polyline(root, &fm, mag(), mag_colors[i], width)?;
            polyline(root, &fp, phase(), phase_colors[i], width)?;
            mag_lines.extend(geom::clip_polyline(&fm, mag().map(|(x, y)| fm.px(x, y))));
            phase_lines.extend(geom::clip_polyline(&fp, phase().map(|(x, y)| fp.px(x, y))));
        }
        let mut notes = Vec::new();
        for (i, run) in runs.iter().enumerate() {
            let (mut n, bars_m, bars_p) = draw_margins(root, &fm, &fp, run, i, styles)?;
            notes.append(&mut n);
            mag_lines.extend(bars_m);
            phase_lines.extend(bars_p);
        }
        for n in notes {
            let (f, lines) = match n.pane {
                Pane::Magnitude => (&fm, &mag_lines),
                Pane::Phase => (&fp, &phase_lines),
            };
            let at = geom::place_note(f, &n.text, &geom::candidates_beside(f, n.near), lines);
            geom::draw_note(root, at, &n.text, style::note_font(n.color))?;
        }
        name_references(root, &fp, &refs, &phase_lines, refc)?;
        if l.footer_rows > 0 {
            let rows: Vec<_> = runs
                .iter()
                .enumerate()
                .map(|(i, r)| (mag_colors[i], style::trace_width(i), margins_line(&r.m)))
                .collect();
            geom::footer(root, styles, l.h, &rows)?;
        }
        Ok(())
    })
}

/// The magnitude pane (top, 47 % of the chart height) and the phase pane (bottom, with the
/// frequency axis and its own grid in degrees); returns their pixel frames.
fn draw_panes(root: &Area, l: &BodeLayout, chart_top: i32) -> Result<(Frame, Frame), ApiError> {
    let (x0, x1) = l.x;
    let (y0, y1) = l.y;
    let (p0, p1) = l.p;
    let foot = geom::footer_height(l.footer_rows);
    let area = root.margin(chart_top, foot, 0, 0);
    let avail = (l.h as i32 - chart_top - foot).max(100);
    let (upper, lower) = area.split_vertically(avail * 47 / 100);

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

    // both panes span the same pixels horizontally
    let wide = decade_px(&fm) >= MINOR_LABEL_DECADE_PX;
    let xf = move |v: &f64| {
        if wide && !is_decade(*v) {
            String::new()
        } else {
            log_tick(*v)
        }
    };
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
    if wide {
        draw_minor_labels(root, &fp)?;
    }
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
            root,
            (fp.left() - 6.0, py),
            &tick(d),
            style::tick_font(),
            HPos::Right,
            VPos::Center,
        )?;
    }
    Ok((fm, fp))
}

/// The width of one decade of a log frequency axis in pixels.
fn decade_px(f: &Frame) -> f64 {
    let decades = (f.x.hi / f.x.lo).log10();
    if decades > 0.0 {
        (f.right() - f.left()) / decades
    } else {
        0.0
    }
}

/// `v` is a power of ten.
fn is_decade(v: f64) -> bool {
    let e = v.log10();
    (e - e.round()).abs() < 1e-9
}

/// The values m·10^k (m in [`MINOR_LABELS`]) inside the axis.
pub(crate) fn minor_values(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    (k0..=k1)
        .flat_map(|k| MINOR_LABELS.map(|m| m * 10f64.powi(k)))
        .filter(|v| *v >= lo && *v <= hi)
        .collect()
}

/// Labels (and short tick marks) at 2·10^k and 5·10^k under the phase pane, where the
/// decades are wide enough.
fn draw_minor_labels(root: &Area, fp: &Frame) -> Result<(), ApiError> {
    let b = fp.bottom();
    for v in minor_values(fp.x.lo, fp.x.hi) {
        let x = fp.px(v, fp.y.lo).0.round() as i32;
        root.draw(&PathElement::new(
            vec![(x, b as i32 + 1), (x, b as i32 + 4)],
            geom::stroke(INK, 1),
        ))
        .map_err(geom::draw_err)?;
        text(
            root,
            (f64::from(x), b + 11.0),
            &log_tick(v),
            style::tick_font(),
            HPos::Center,
            VPos::Top,
        )?;
    }
    Ok(())
}

/// The Nyquist frequency π/T of each discrete system, across both panes.
fn draw_nyquist_frequencies(
    root: &Area,
    fm: &Frame,
    fp: &Frame,
    runs: &[Run],
    styles: &mut Styles,
) -> Result<(), ApiError> {
    for s in runs.iter().map(|r| r.src) {
        if let Some(t) = s.ts() {
            let wn = std::f64::consts::PI / t;
            if fm.x.contains(wn) {
                let nc = styles.role("nyquist-frequency", (70, 70, 70), Some("8 3 2 3"));
                vline(root, fm, wn, nc, 2)?;
                vline(root, fp, wn, nc, 2)?;
                let p = fm.px(wn, fm.y.lo);
                text(
                    root,
                    (p.0 - 4.0, p.1 - 4.0),
                    &format!("π/T = {}", num(wn)),
                    style::note_font(nc),
                    HPos::Right,
                    VPos::Bottom,
                )?;
            }
        }
    }
    Ok(())
}

/// One system's crossovers and margins: every gain crossover (○ on 0 dB and on the
/// phase) and phase crossover (□), the headline ones with their margin drawn as a bar;
/// the request's own headline margins labelled. Returns the labels (placed later, off the
/// curves) and the lines drawn in the magnitude and the phase pane (pixels).
#[allow(clippy::type_complexity)]
fn draw_margins(
    root: &Area,
    fm: &Frame,
    fp: &Frame,
    run: &Run,
    i: usize,
    styles: &mut Styles,
) -> Result<(Vec<Note>, Vec<Vec<(i32, i32)>>, Vec<Vec<(i32, i32)>>), ApiError> {
    let mut notes = Vec::new();
    let (mut lines_m, mut lines_p) = (Vec::new(), Vec::new());
    let Some(m) = &run.m else {
        return Ok((notes, lines_m, lines_p));
    };
    let vert = |f: &Frame, x: f64| {
        let px = f.px(x, f.y.lo).0;
        geom::clip_polyline(f, [(px, f.top()), (px, f.bottom())])
    };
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
        marker(root, fm, fm.px(wc, 0.0), Shape::Circle, 4, gcc, 2)?;
        if let Some(phase) = interp_log(&fr.frequencies, &fr.phase, wc) {
            let refd = phase - pmo.value;
            if headline {
                vline(root, fm, wc, gcc, 1)?;
                vline(root, fp, wc, gcc, 1)?;
                polyline(root, fp, [(wc, refd), (wc, phase)], pmc, 3)?;
                lines_m.extend(vert(fm, wc));
                lines_p.extend(vert(fp, wc));
            }
            marker(root, fp, fp.px(wc, phase), Shape::Circle, 3, pmc, 2)?;
            if main && headline {
                let dm = m
                    .delay_margin
                    .map(|d| format!(", DM {} s", num(d)))
                    .unwrap_or_default();
                notes.push(Note {
                    pane: Pane::Phase,
                    near: fp.px(wc, 0.5 * (refd + phase)),
                    text: format!("PM = {}° at {} rad/s{dm}", num(pmo.value), num(wc)),
                    color: pmc,
                });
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
            vline(root, fm, wp, pcc, 1)?;
            vline(root, fp, wp, pcc, 1)?;
            lines_m.extend(vert(fm, wp));
            lines_p.extend(vert(fp, wp));
        }
        if let Some(phase) = interp_log(&fr.frequencies, &fr.phase, wp) {
            marker(root, fp, fp.px(wp, phase), Shape::Square, 4, pcc, 2)?;
        }
        if headline {
            polyline(root, fm, [(wp, -g.db), (wp, 0.0)], gmc, 3)?;
        }
        marker(root, fm, fm.px(wp, -g.db), Shape::Square, 3, gmc, 2)?;
        if main && headline {
            notes.push(Note {
                pane: Pane::Magnitude,
                near: fm.px(wp, -0.5 * g.db),
                text: format!("GM = {} dB at {} rad/s", num(g.db), num(wp)),
                color: gmc,
            });
        }
    }
    Ok((notes, lines_m, lines_p))
}

/// The two panes of the picture.
#[derive(Clone, Copy)]
enum Pane {
    Magnitude,
    Phase,
}

/// A margin's label: its text, the pixel it is about, its pane and colour.
struct Note {
    pane: Pane,
    near: geom::Px,
    text: String,
    color: RGBColor,
}

/// The name of a phase reference line: `−180°`, `−540°`, `+180°` (the line a phase margin
/// is measured from, −180° + k·360°).
pub(crate) fn reference_name(d: f64) -> String {
    let v = d.round() as i64;
    match v.signum() {
        -1 => format!("−{}°", -v),
        1 => format!("+{v}°"),
        _ => "0°".into(),
    }
}

/// Names each phase reference line at one of its ends (right first), above or below it,
/// where it covers the fewest curve segments.
fn name_references(
    root: &Area,
    fp: &Frame,
    refs: &[f64],
    lines: &[Vec<(i32, i32)>],
    color: RGBColor,
) -> Result<(), ApiError> {
    for &d in refs {
        if !fp.y.contains(d) {
            continue;
        }
        let py = fp.px(fp.x.lo, d).1;
        let name = reference_name(d);
        let (r, l) = (fp.right() - 4.0, fp.left() + 4.0);
        let mid = 0.5 * (fp.left() + fp.right());
        let candidates = [
            ((r, py - 2.0), HPos::Right, VPos::Bottom),
            ((r, py + 2.0), HPos::Right, VPos::Top),
            ((l, py - 2.0), HPos::Left, VPos::Bottom),
            ((l, py + 2.0), HPos::Left, VPos::Top),
            ((mid, py - 2.0), HPos::Center, VPos::Bottom),
            ((mid, py + 2.0), HPos::Center, VPos::Top),
        ];
        let at = geom::place_note(fp, &name, &candidates, lines);
        geom::draw_note(root, at, &name, style::note_font(color))?;
    }
    Ok(())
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
