//! Geometry and drawing helpers shared by the four pictures: ranges, the data-to-pixel map
//! of a chart (linear or log10 axes, taken from plotters' own map so marks and mesh agree),
//! polylines clipped to the plotting area (plotters' SVG backend does not clip), markers,
//! text, the title and the legend.
//!
//! Everything is drawn on the root drawing area in pixels; plotters' charts only draw the
//! frame, the mesh and the tick labels.

use std::ops::Range;

use plotters::backend::SVGBackend;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{self, LEGEND_BORDER, Styles};
use crate::error::{ApiError, ErrorKind};

/// The root drawing area of a picture.
pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// A pixel position.
pub(crate) type Px = (f64, f64);

/// A drawing failure (a bug: the SVG backend writes to a string).
pub(crate) fn draw_err<E: std::fmt::Debug>(e: E) -> ApiError {
    ApiError::new(
        ErrorKind::Internal,
        format!("the plot could not be drawn (a bug): {e:?}"),
    )
}

// ---- ranges ----

/// `[lo, hi]` of the finite values, or None.
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// A range widened by `pad` (a fraction of its span) on both sides; a point becomes a
/// range of ±max(1, |x|)·10 %.
pub(crate) fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    let span = hi - lo;
    if span.is_nan() || span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let d = 0.1 * lo.abs().max(1.0);
        return (lo - d, hi + d);
    }
    (lo - pad * span, hi + pad * span)
}

/// Ranges widened so that one unit spans as many pixels horizontally as vertically.
pub(crate) fn equal_aspect(
    x: (f64, f64),
    y: (f64, f64),
    w_px: f64,
    h_px: f64,
) -> ((f64, f64), (f64, f64)) {
    let (w_px, h_px) = (w_px.max(1.0), h_px.max(1.0));
    let ux = (x.1 - x.0) / w_px;
    let uy = (y.1 - y.0) / h_px;
    if ux > uy {
        let c = 0.5 * (y.0 + y.1);
        let half = 0.5 * ux * h_px;
        (x, (c - half, c + half))
    } else {
        let c = 0.5 * (x.0 + x.1);
        let half = 0.5 * uy * w_px;
        ((c - half, c + half), y)
    }
}

/// A chart with linear f64 axes on an SVG drawing area.
pub(crate) type LinearChart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A linear chart over `x` × `y` on `area`, with the house margins and label areas
/// (building draws nothing).
pub(crate) fn linear_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<LinearChart<'a, 'b>, ApiError> {
    ChartBuilder::on(area)
        .margin(10)
        .margin_right(28)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_err)
}

/// Draws a linear chart's grid, tick labels and axis titles in the house style, and
/// returns the pixel frame of its data range `x` × `y`.
pub(crate) fn linear_mesh(
    chart: &mut LinearChart<'_, '_>,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Frame, ApiError> {
    let label = |v: &f64| style::tick(*v);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(style::label_font())
        .label_style(style::tick_font())
        .bold_line_style(style::GRID_BOLD)
        .light_line_style(style::GRID_LIGHT)
        .max_light_lines(4)
        .axis_style(style::INK)
        .x_labels(10)
        .y_labels(8)
        .x_label_formatter(&label)
        .y_label_formatter(&label)
        .draw()
        .map_err(draw_err)?;
    Ok(Frame::new(
        Axis::linear(x.0, x.1),
        Axis::linear(y.0, y.1),
        &chart.plotting_area().get_pixel_range(),
    ))
}

/// A chart of the complex plane on `area` with equal axes (one unit spans as many pixels
/// both ways) around the automatic ranges, unless the caller gave `x_range`/`y_range`.
/// The first build only measures the plotting area; building draws nothing. Returns the
/// chart and its x and y ranges.
#[allow(clippy::type_complexity)]
pub(crate) fn equal_axes_chart<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    x_auto: (f64, f64),
    y_auto: (f64, f64),
    x_range: &Option<Vec<f64>>,
    y_range: &Option<Vec<f64>>,
) -> Result<(LinearChart<'a, 'b>, (f64, f64), (f64, f64)), ApiError> {
    let build = |x: (f64, f64), y: (f64, f64)| linear_chart(area, x, y);
    let (px, py) = build(x_auto, y_auto)?.plotting_area().get_pixel_range();
    let (xa, ya) = equal_aspect(
        x_auto,
        y_auto,
        f64::from(px.end - px.start),
        f64::from(py.end - py.start),
    );
    let (x, y) = (user_or(x_range, xa), user_or(y_range, ya));
    Ok((build(x, y)?, x, y))
}

/// A user range `[lo, hi]` when given, else `auto`.
pub(crate) fn user_or(r: &Option<Vec<f64>>, auto: (f64, f64)) -> (f64, f64) {
    match r.as_deref() {
        Some([lo, hi]) => (*lo, *hi),
        _ => auto,
    }
}

/// "Nice" tick positions of step 1, 2 or 5 × 10^k (or `steps` given in units) across a range.
pub(crate) fn ticks(lo: f64, hi: f64, max: usize, steps: &[f64]) -> Vec<f64> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return vec![];
    }
    let mut step = f64::NAN;
    for s in steps {
        if span / s <= max as f64 {
            step = *s;
            break;
        }
    }
    if step.is_nan() {
        let raw = span / max as f64;
        let mag = 10f64.powf(raw.log10().floor());
        step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * mag)
            .find(|s| span / s <= max as f64)
            .unwrap_or(10.0 * mag);
    }
    if !(step.is_finite() && step > 0.0) {
        return vec![];
    }
    let first = (lo / step).ceil();
    let last = (hi / step).floor();
    if !(first.is_finite() && last.is_finite()) || last - first > 4.0 * max as f64 + 4.0 {
        return vec![];
    }
    (first as i64..=last as i64)
        .map(|k| k as f64 * step)
        .collect()
}

// ---- the data-to-pixel map of a chart ----

/// One axis of a chart.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Axis {
    /// Lowest value shown.
    pub lo: f64,
    /// Highest value shown.
    pub hi: f64,
    /// log10 axis.
    pub log: bool,
}

impl Axis {
    pub fn linear(lo: f64, hi: f64) -> Axis {
        Axis { lo, hi, log: false }
    }

    pub fn log(lo: f64, hi: f64) -> Axis {
        Axis { lo, hi, log: true }
    }

    /// The fraction of the axis at `v` (0 at lo, 1 at hi), NaN when undefined.
    pub fn frac(&self, v: f64) -> f64 {
        if self.log {
            if v <= 0.0 {
                return f64::NAN;
            }
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    pub fn contains(&self, v: f64) -> bool {
        v >= self.lo.min(self.hi) && v <= self.hi.max(self.lo)
    }
}

/// A chart's plotting rectangle and axes: maps data to (fractional) pixels.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    pub x: Axis,
    pub y: Axis,
    /// Pixel of (x.lo, y.lo).
    pub p0: Px,
    /// Pixel of (x.hi, y.hi).
    pub p1: Px,
}

impl Frame {
    /// The frame of a plotting area of pixel ranges `px`: the data range spans the area
    /// as plotters maps it (lo at the left/bottom pixel, hi at the right/top one: the
    /// ranges' ends are exclusive).
    pub fn new(x: Axis, y: Axis, px: &(Range<i32>, Range<i32>)) -> Frame {
        Frame {
            x,
            y,
            p0: (f64::from(px.0.start), f64::from(px.1.end - 1)),
            p1: (f64::from(px.0.end - 1), f64::from(px.1.start)),
        }
    }

    pub fn px(&self, x: f64, y: f64) -> Px {
        (
            self.p0.0 + self.x.frac(x) * (self.p1.0 - self.p0.0),
            self.p0.1 + self.y.frac(y) * (self.p1.1 - self.p0.1),
        )
    }

    pub fn left(&self) -> f64 {
        self.p0.0.min(self.p1.0)
    }
    pub fn right(&self) -> f64 {
        self.p0.0.max(self.p1.0)
    }
    pub fn top(&self) -> f64 {
        self.p0.1.min(self.p1.1)
    }
    pub fn bottom(&self) -> f64 {
        self.p0.1.max(self.p1.1)
    }
    pub fn height(&self) -> f64 {
        self.bottom() - self.top()
    }

    pub fn contains_px(&self, p: Px) -> bool {
        p.0 >= self.left() - 0.5
            && p.0 <= self.right() + 0.5
            && p.1 >= self.top() - 0.5
            && p.1 <= self.bottom() + 0.5
    }

    /// The data point lies inside the frame.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.x.contains(x) && self.y.contains(y)
    }
}

/// Liang–Barsky: the part of segment a→b inside the rectangle, as fractions [t0, t1].
fn clip_segment(a: Px, b: Px, f: &Frame) -> Option<(f64, f64)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [
        (-dx, a.0 - f.left()),
        (dx, f.right() - a.0),
        (-dy, a.1 - f.top()),
        (dy, f.bottom() - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                if r > t1 {
                    return None;
                }
                t0 = t0.max(r);
            } else {
                if r < t0 {
                    return None;
                }
                t1 = t1.min(r);
            }
        }
    }
    Some((t0, t1))
}

fn lerp(a: Px, b: Px, t: f64) -> Px {
    (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
}

fn round(p: Px) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// A polyline in pixels, clipped to the frame: the visible runs, rounded to whole pixels
/// with repeated points dropped. A non-finite point breaks the line.
pub(crate) fn clip_polyline(f: &Frame, pts: impl IntoIterator<Item = Px>) -> Vec<Vec<(i32, i32)>> {
    let mut runs: Vec<Vec<(i32, i32)>> = Vec::new();
    let mut cur: Vec<(i32, i32)> = Vec::new();
    let mut prev: Option<Px> = None;
    let push = |cur: &mut Vec<(i32, i32)>, p: Px| {
        let r = round(p);
        if cur.last() != Some(&r) {
            cur.push(r);
        }
    };
    let flush = |cur: &mut Vec<(i32, i32)>, runs: &mut Vec<Vec<(i32, i32)>>| {
        if cur.len() >= 2 {
            runs.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    for p in pts {
        if !(p.0.is_finite() && p.1.is_finite()) {
            flush(&mut cur, &mut runs);
            prev = None;
            continue;
        }
        if let Some(a) = prev {
            match clip_segment(a, p, f) {
                Some((t0, t1)) => {
                    if t0 > 0.0 || cur.is_empty() {
                        flush(&mut cur, &mut runs);
                        push(&mut cur, lerp(a, p, t0));
                    }
                    push(&mut cur, lerp(a, p, t1));
                    if t1 < 1.0 {
                        flush(&mut cur, &mut runs);
                    }
                }
                None => flush(&mut cur, &mut runs),
            }
        }
        prev = Some(p);
    }
    flush(&mut cur, &mut runs);
    // a lone visible point (a one-point line) is not drawn: markers show samples
    runs
}

/// Thins points of a run that lie on one pixel column between their neighbours' extremes:
/// keeps first, last, min and max of each column (the picture is unchanged).
pub(crate) fn thin(run: Vec<(i32, i32)>) -> Vec<(i32, i32)> {
    if run.len() < 64 {
        return run;
    }
    let mut out = Vec::with_capacity(run.len().min(4096));
    let mut i = 0;
    while i < run.len() {
        let x = run[i].0;
        let mut j = i;
        while j + 1 < run.len() && run[j + 1].0 == x {
            j += 1;
        }
        if j - i < 3 {
            out.extend_from_slice(&run[i..=j]);
        } else {
            let col = &run[i..=j];
            let (mut lo, mut hi) = (0, 0);
            for (k, p) in col.iter().enumerate() {
                if p.1 < col[lo].1 {
                    lo = k;
                }
                if p.1 > col[hi].1 {
                    hi = k;
                }
            }
            let mut keep = vec![0, lo.min(hi), lo.max(hi), col.len() - 1];
            keep.dedup();
            for k in keep {
                if out.last() != Some(&col[k]) {
                    out.push(col[k]);
                }
            }
        }
        i = j + 1;
    }
    out
}

// ---- drawing ----

/// The stroke of a line.
pub(crate) fn stroke(c: RGBColor, width: u32) -> ShapeStyle {
    ShapeStyle {
        color: c.to_rgba(),
        filled: false,
        stroke_width: width,
    }
}

/// A fill.
pub(crate) fn fill(c: RGBColor, opacity: f64) -> ShapeStyle {
    ShapeStyle {
        color: c.mix(opacity),
        filled: true,
        stroke_width: 0,
    }
}

/// Draws a data polyline clipped to the frame.
pub(crate) fn polyline(
    area: &Area,
    f: &Frame,
    pts: impl IntoIterator<Item = (f64, f64)>,
    c: RGBColor,
    width: u32,
) -> Result<(), ApiError> {
    let px = pts.into_iter().map(|(x, y)| f.px(x, y));
    pixel_polyline(area, f, px, c, width)
}

/// Draws a pixel polyline clipped to the frame.
pub(crate) fn pixel_polyline(
    area: &Area,
    f: &Frame,
    pts: impl IntoIterator<Item = Px>,
    c: RGBColor,
    width: u32,
) -> Result<(), ApiError> {
    for run in clip_polyline(f, pts) {
        area.draw(&PathElement::new(thin(run), stroke(c, width)))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// A horizontal line across the frame at data y (if visible).
pub(crate) fn hline(
    area: &Area,
    f: &Frame,
    y: f64,
    c: RGBColor,
    width: u32,
) -> Result<(), ApiError> {
    if !f.y.contains(y) {
        return Ok(());
    }
    let py = f.px(f.x.lo, y).1;
    pixel_polyline(area, f, [(f.left(), py), (f.right(), py)], c, width)
}

/// A vertical line across the frame at data x (if visible).
pub(crate) fn vline(
    area: &Area,
    f: &Frame,
    x: f64,
    c: RGBColor,
    width: u32,
) -> Result<(), ApiError> {
    if !f.x.contains(x) {
        return Ok(());
    }
    let px = f.px(x, f.y.lo).0;
    pixel_polyline(area, f, [(px, f.top()), (px, f.bottom())], c, width)
}

/// A filled data polygon (not clipped: callers keep it inside the frame).
pub(crate) fn polygon(
    area: &Area,
    pts: Vec<(i32, i32)>,
    c: RGBColor,
    opacity: f64,
) -> Result<(), ApiError> {
    area.draw(&Polygon::new(pts, fill(c, opacity)))
        .map_err(draw_err)
}

/// A filled rectangle between two data corners, clipped to the frame.
pub(crate) fn band(
    area: &Area,
    f: &Frame,
    (x0, y0): (f64, f64),
    (x1, y1): (f64, f64),
    c: RGBColor,
    opacity: f64,
) -> Result<(), ApiError> {
    let a = f.px(x0, y0);
    let b = f.px(x1, y1);
    let l = a.0.min(b.0).max(f.left());
    let r = a.0.max(b.0).min(f.right());
    let t = a.1.min(b.1).max(f.top());
    let btm = a.1.max(b.1).min(f.bottom());
    if !(l < r && t < btm) {
        return Ok(());
    }
    area.draw(&Rectangle::new(
        [round((l, t)), round((r, btm))],
        fill(c, opacity),
    ))
    .map_err(draw_err)
}

/// Marker shapes (told apart in greyscale).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shape {
    /// ○
    Circle,
    /// ●
    Dot,
    /// ×
    Cross,
    /// +
    Plus,
    /// ■ outline
    Square,
    /// ▲ filled
    Triangle,
    /// ◆ outline
    Diamond,
}

/// The sample-marker shape of trace `i`.
pub(crate) fn trace_shape(i: usize) -> Shape {
    [
        Shape::Dot,
        Shape::Square,
        Shape::Diamond,
        Shape::Circle,
        Shape::Triangle,
        Shape::Plus,
        Shape::Cross,
    ][i % 7]
}

/// The stairs of a discrete signal `v` over the instants `t`: each sample held to the next
/// instant (a zero-order hold's picture).
pub(crate) fn stairs(t: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * t.len());
    for k in 0..t.len().min(v.len()) {
        out.push((t[k], v[k]));
        if let Some(&tn) = t.get(k + 1) {
            out.push((tn, v[k]));
        }
    }
    out
}

/// A discrete trace's samples drawn with more markers than this would be a smear: none
/// are drawn then (the stairs show the samples).
pub(crate) const MAX_SAMPLE_MARKERS: usize = 150;

/// The markers of trace `i`'s samples `(t, v)` that lie inside the frame, each in the
/// trace's shape and colour with the CSS `classes`, when at most [`MAX_SAMPLE_MARKERS`]
/// are visible.
pub(crate) fn sample_markers(
    area: &Area,
    f: &Frame,
    t: &[f64],
    v: &[f64],
    i: usize,
    classes: String,
    styles: &mut Styles,
) -> Result<(), ApiError> {
    let visible: Vec<(f64, f64)> = t
        .iter()
        .copied()
        .zip(v.iter().copied())
        .filter(|(t, y)| f.contains(*t, *y))
        .collect();
    if visible.len() <= MAX_SAMPLE_MARKERS {
        let c = styles.role(
            classes,
            style::TRACE_COLORS[i % style::TRACE_COLORS.len()],
            None,
        );
        for (t, y) in visible {
            marker(area, f, f.px(t, y), trace_shape(i), 3, c, 2)?;
        }
    }
    Ok(())
}

/// Draws a marker centred at pixel `p` (skipped outside the frame).
pub(crate) fn marker(
    area: &Area,
    f: &Frame,
    p: Px,
    shape: Shape,
    size: i32,
    c: RGBColor,
    width: u32,
) -> Result<(), ApiError> {
    if !(p.0.is_finite() && p.1.is_finite() && f.contains_px(p)) {
        return Ok(());
    }
    let (x, y) = round(p);
    let s = size;
    let st = stroke(c, width);
    let r = match shape {
        Shape::Circle => area.draw(&Circle::new((x, y), s as u32, st)),
        Shape::Dot => area.draw(&Circle::new((x, y), s as u32, fill(c, 1.0))),
        Shape::Cross => area
            .draw(&PathElement::new(vec![(x - s, y - s), (x + s, y + s)], st))
            .and_then(|_| area.draw(&PathElement::new(vec![(x - s, y + s), (x + s, y - s)], st))),
        Shape::Plus => area
            .draw(&PathElement::new(vec![(x - s, y), (x + s, y)], st))
            .and_then(|_| area.draw(&PathElement::new(vec![(x, y - s), (x, y + s)], st))),
        Shape::Square => area.draw(&PathElement::new(
            vec![
                (x - s, y - s),
                (x + s, y - s),
                (x + s, y + s),
                (x - s, y + s),
                (x - s, y - s),
            ],
            st,
        )),
        Shape::Triangle => area.draw(&Polygon::new(
            vec![(x, y - s - 1), (x + s + 1, y + s), (x - s - 1, y + s)],
            fill(c, 1.0),
        )),
        Shape::Diamond => area.draw(&PathElement::new(
            vec![
                (x, y - s - 1),
                (x + s + 1, y),
                (x, y + s + 1),
                (x - s - 1, y),
                (x, y - s - 1),
            ],
            st,
        )),
    };
    r.map_err(draw_err)
}

/// Draws text at pixel `p` with the given anchor.
pub(crate) fn text(
    area: &Area,
    p: Px,
    s: &str,
    font: TextStyle,
    h: HPos,
    v: VPos,
) -> Result<(), ApiError> {
    if s.is_empty() {
        return Ok(());
    }
    let font = font.pos(Pos::new(h, v));
    area.draw(&Text::new(s.to_string(), round(p), font))
        .map_err(draw_err)
}

/// Text placed next to a pixel, flipped to stay inside the frame: right of and above `p`
/// by default.
pub(crate) fn label_near(
    area: &Area,
    f: &Frame,
    p: Px,
    s: &str,
    font: TextStyle,
) -> Result<(), ApiError> {
    let est = 7.6 * s.chars().count() as f64;
    let (x, h) = if p.0 + 6.0 + est <= f.right() {
        (p.0 + 6.0, HPos::Left)
    } else if p.0 - 6.0 - est >= f.left() {
        (p.0 - 6.0, HPos::Right)
    } else {
        // fits on neither side: from the frame's left edge
        (f.left() + 4.0, HPos::Left)
    };
    let (y, v) = if p.1 - 24.0 < f.top() {
        (p.1 + 6.0, VPos::Top)
    } else {
        (p.1 - 6.0, VPos::Bottom)
    };
    text(area, (x, y), s, font, h, v)
}

/// The pixel box `(left, top, right, bottom)` a note-font text takes when drawn at `p`
/// with anchor `h`/`v` (estimated: 7.6 px a character, 16 px high).
pub(crate) fn note_box(p: Px, s: &str, h: HPos, v: VPos) -> (f64, f64, f64, f64) {
    let w = 7.6 * s.chars().count() as f64;
    let (l, r) = match h {
        HPos::Left => (p.0, p.0 + w),
        HPos::Right => (p.0 - w, p.0),
        HPos::Center => (p.0 - w / 2.0, p.0 + w / 2.0),
    };
    let (t, b) = match v {
        VPos::Top => (p.1, p.1 + 16.0),
        VPos::Bottom => (p.1 - 16.0, p.1),
        VPos::Center => (p.1 - 8.0, p.1 + 8.0),
    };
    (l, t, r, b)
}

/// How many segments of the pixel polylines `lines` cross the box (Liang–Barsky).
pub(crate) fn box_hits(bx: (f64, f64, f64, f64), lines: &[Vec<(i32, i32)>]) -> usize {
    let (l, t, r, b) = bx;
    let rect = Frame {
        x: Axis::linear(0.0, 1.0),
        y: Axis::linear(0.0, 1.0),
        p0: (l, b),
        p1: (r, t),
    };
    let px = |q: (i32, i32)| (f64::from(q.0), f64::from(q.1));
    lines
        .iter()
        .flat_map(|run| run.windows(2))
        .filter(|w| clip_segment(px(w[0]), px(w[1]), &rect).is_some())
        .count()
}

/// A place for a note among `candidates` (position and anchor, in order of preference)
/// whose box lies inside the frame and crosses the fewest segments of `lines` (the
/// curves it must not cover); the first candidate when none lies inside.
pub(crate) fn place_note(
    f: &Frame,
    s: &str,
    candidates: &[(Px, HPos, VPos)],
    lines: &[Vec<(i32, i32)>],
) -> (Px, HPos, VPos) {
    let inside = |bx: (f64, f64, f64, f64)| {
        bx.0 >= f.left() + 2.0
            && bx.2 <= f.right() - 2.0
            && bx.1 >= f.top() + 2.0
            && bx.3 <= f.bottom() - 2.0
    };
    let mut best: Option<(usize, usize)> = None;
    for (k, &(p, h, v)) in candidates.iter().enumerate() {
        let bx = note_box(p, s, h, v);
        if !inside(bx) {
            continue;
        }
        let hits = box_hits(bx, lines);
        if best.is_none_or(|(bh, _)| hits < bh) {
            best = Some((hits, k));
        }
        if hits == 0 {
            break;
        }
    }
    let k = best.map_or(0, |b| b.1);
    let (p, h, v) = candidates[k];
    (p, h, v)
}

/// Candidate places for a note about pixel `p`: beside it (right, then left, 6 px away),
/// stepping up and down from its height to the frame's edges.
pub(crate) fn candidates_beside(f: &Frame, p: Px) -> Vec<(Px, HPos, VPos)> {
    let mut out = Vec::new();
    let reach = f.height().max(0.0);
    let mut dy = 0.0;
    while dy <= reach {
        for d in if dy == 0.0 { vec![0.0] } else { vec![-dy, dy] } {
            out.push(((p.0 + 6.0, p.1 + d), HPos::Left, VPos::Center));
            out.push(((p.0 - 6.0, p.1 + d), HPos::Right, VPos::Center));
        }
        dy += 12.0;
    }
    out
}

/// Draws a note at a place [`place_note`] chose.
pub(crate) fn draw_note(
    area: &Area,
    at: (Px, HPos, VPos),
    s: &str,
    font: TextStyle,
) -> Result<(), ApiError> {
    let (p, h, v) = at;
    text(area, p, s, font, h, v)
}

/// Estimated width in px of a text in the tick/legend font.
pub(crate) fn text_width(s: &str) -> f64 {
    7.4 * s.chars().count() as f64
}

/// Draws a picture `w`×`h` px on a white background with `f` and returns its SVG (as
/// plotters writes it, before [`style::decorate`]).
pub(crate) fn svg_picture(
    w: u32,
    h: u32,
    f: impl FnOnce(&Area) -> Result<(), ApiError>,
) -> Result<String, ApiError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&style::BACKGROUND).map_err(draw_err)?;
        f(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

// ---- title and legend ----

/// Height of one legend row.
pub(crate) const LEGEND_ROW: i32 = 19;
/// Height of the title band.
pub(crate) const TITLE_BAND: i32 = 34;

/// Draws the title centred at the top (in the `title` colour).
pub(crate) fn title(area: &Area, styles: &mut Styles, w: u32, s: &str) -> Result<(), ApiError> {
    let c = styles.role("title", (10, 10, 10), None);
    let font = style::title_font().color(&c);
    text(
        area,
        (f64::from(w) / 2.0, 8.0),
        s,
        font,
        HPos::Center,
        VPos::Top,
    )
}

/// One legend entry: a line sample (trace colour and dash), an optional marker, a label.
pub(crate) struct LegendEntry {
    pub color: RGBColor,
    pub width: u32,
    pub shape: Option<Shape>,
    pub label: String,
}

/// The height the legend of `n` entries takes (0 for none).
pub(crate) fn legend_height(n: usize) -> i32 {
    if n == 0 { 0 } else { n as i32 * LEGEND_ROW + 8 }
}

/// Height of one footer row.
pub(crate) const FOOTER_ROW: i32 = 18;

/// The height the footer of `n` rows takes (0 for none).
pub(crate) fn footer_height(n: usize) -> i32 {
    if n == 0 { 0 } else { n as i32 * FOOTER_ROW + 6 }
}

/// Draws value rows (a line sample of the system's trace, then the text in the `info`
/// colour) at the bottom of the picture, under the axis description, left-aligned.
pub(crate) fn footer(
    area: &Area,
    styles: &mut Styles,
    h: u32,
    rows: &[(RGBColor, u32, String)],
) -> Result<(), ApiError> {
    if rows.is_empty() {
        return Ok(());
    }
    let ic = styles.role("info", (20, 20, 20), None);
    let y0 = f64::from(h as i32 - footer_height(rows.len()));
    for (i, (c, width, line)) in rows.iter().enumerate() {
        let cy = y0 + f64::from(FOOTER_ROW) * (i as f64 + 0.5);
        area.draw(&PathElement::new(
            vec![round((16.0, cy)), round((40.0, cy))],
            stroke(*c, *width),
        ))
        .map_err(draw_err)?;
        text(
            area,
            (48.0, cy),
            line,
            style::note_font(ic),
            HPos::Left,
            VPos::Center,
        )?;
    }
    Ok(())
}

/// What fits in a picture `h` px high besides a chart of at least `min` px: (the legend of
/// `legend_rows`, the footer of `footer_rows`). A short picture drops the footer first
/// (its values stay in the `<desc>`), then the legend; when even the chart does not fit,
/// an error names `/plot/height` (input never makes the drawing fail).
pub(crate) fn fit(
    h: u32,
    legend_rows: usize,
    footer_rows: usize,
    min: i32,
) -> Result<(bool, bool), ApiError> {
    let room = |l: usize, f: usize| {
        i64::from(h) >= i64::from(TITLE_BAND + legend_height(l) + footer_height(f) + min)
    };
    if room(legend_rows, footer_rows) {
        Ok((true, true))
    } else if room(legend_rows, 0) {
        Ok((true, false))
    } else if room(0, 0) {
        Ok((false, false))
    } else {
        Err(ApiError::invalid(
            "/plot/height",
            format!(
                "a height of {h} px leaves no room for the chart; give at least {} px",
                TITLE_BAND + min
            ),
        ))
    }
}

/// Draws the legend as a box of rows under the title, from `y0`, centred horizontally.
pub(crate) fn legend(
    area: &Area,
    styles: &mut Styles,
    w: u32,
    y0: i32,
    entries: &[LegendEntry],
) -> Result<(), ApiError> {
    if entries.is_empty() {
        return Ok(());
    }
    let sample = 36.0;
    let widest = entries
        .iter()
        .map(|e| text_width(&e.label))
        .fold(0.0, f64::max);
    let box_w = (sample + 16.0 + widest + 16.0).min(f64::from(w) - 20.0);
    let x0 = ((f64::from(w) - box_w) / 2.0).max(10.0);
    let h = f64::from(legend_height(entries.len())) - 4.0;
    let bg = styles.role("legend", (255, 255, 255), None);
    area.draw(&Rectangle::new(
        [
            round((x0, f64::from(y0))),
            round((x0 + box_w, f64::from(y0) + h)),
        ],
        ShapeStyle {
            color: bg.to_rgba(),
            filled: true,
            stroke_width: 0,
        },
    ))
    .map_err(draw_err)?;
    area.draw(&Rectangle::new(
        [
            round((x0, f64::from(y0))),
            round((x0 + box_w, f64::from(y0) + h)),
        ],
        stroke(LEGEND_BORDER, 1),
    ))
    .map_err(draw_err)?;
    for (i, e) in entries.iter().enumerate() {
        let cy = f64::from(y0) + 2.0 + (i as f64 + 0.5) * f64::from(LEGEND_ROW);
        let a = round((x0 + 8.0, cy));
        let b = round((x0 + 8.0 + sample, cy));
        area.draw(&PathElement::new(vec![a, b], stroke(e.color, e.width)))
            .map_err(draw_err)?;
        if let Some(s) = e.shape {
            let mid = (x0 + 8.0 + sample / 2.0, cy);
            let whole = Frame {
                x: Axis::linear(0.0, 1.0),
                y: Axis::linear(0.0, 1.0),
                p0: (0.0, 1e6),
                p1: (1e6, 0.0),
            };
            marker(area, &whole, mid, s, 4, e.color, 2)?;
        }
        text(
            area,
            (x0 + 8.0 + sample + 10.0, cy),
            &e.label,
            style::tick_font(),
            HPos::Left,
            VPos::Center,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        Frame::new(
            Axis::linear(0.0, 10.0),
            Axis::linear(0.0, 10.0),
            &(0..100, 0..100),
        )
    }

    #[test]
    fn clipping_keeps_the_visible_parts() {
        let f = frame();
        let runs = clip_polyline(
            &f,
            [
                (-50.0, 50.0),
                (50.0, 50.0),
                (150.0, 50.0),
                (150.0, 60.0),
                (50.0, 60.0),
            ],
        );
        assert_eq!(
            runs,
            vec![vec![(0, 50), (50, 50), (99, 50)], vec![(99, 60), (50, 60)]]
        );
        // entirely outside
        assert!(clip_polyline(&f, [(-5.0, -5.0), (-1.0, -7.0)]).is_empty());
        // a NaN breaks the line
        let runs = clip_polyline(
            &f,
            [
                (1.0, 1.0),
                (2.0, 2.0),
                (f64::NAN, 0.0),
                (3.0, 3.0),
                (4.0, 4.0),
            ],
        );
        assert_eq!(runs.len(), 2);
        // huge but finite coordinates are fine
        let runs = clip_polyline(&f, [(50.0, 50.0), (50.0, 1e300)]);
        assert_eq!(runs, vec![vec![(50, 50), (50, 99)]]);
    }

    #[test]
    fn the_map_matches_plotters() {
        let mut s = String::new();
        let root = SVGBackend::with_string(&mut s, (400, 300)).into_drawing_area();
        let chart = ChartBuilder::on(&root)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d((0.1f64..100.0).log_scale(), -3.0f64..7.0)
            .unwrap();
        let f = Frame::new(
            Axis::log(0.1, 100.0),
            Axis::linear(-3.0, 7.0),
            &chart.plotting_area().get_pixel_range(),
        );
        for (x, y) in [(0.1, -3.0), (100.0, 7.0), (3.0, 1.5), (0.5, 6.0)] {
            let (a, b) = chart.backend_coord(&(x, y));
            let (p, q) = f.px(x, y);
            assert!((f64::from(a) - p).abs() <= 1.01, "{x} {a} {p}");
            assert!((f64::from(b) - q).abs() <= 1.01, "{y} {b} {q}");
        }
    }

    #[test]
    fn helpers() {
        assert_eq!(
            extent([1.0, f64::NAN, -2.0, f64::INFINITY]),
            Some((-2.0, 1.0))
        );
        assert_eq!(extent([f64::NAN]), None);
        let (lo, hi) = padded(1.0, 1.0, 0.05);
        assert!(lo < 1.0 && hi > 1.0);
        let (x, y) = equal_aspect((-1.0, 1.0), (-1.0, 1.0), 200.0, 100.0);
        assert_eq!(y, (-1.0, 1.0));
        assert!((x.1 - x.0 - 4.0).abs() < 1e-12);
        assert_eq!(
            ticks(-200.0, 10.0, 8, &[45.0, 90.0]),
            vec![-180.0, -135.0, -90.0, -45.0, 0.0]
        );
        assert_eq!(ticks(0.0, 1.0, 5, &[]).len(), 6);
        let run: Vec<(i32, i32)> = (0..100).map(|i| (i / 50, i % 7)).collect();
        let t = thin(run);
        assert!(t.len() <= 8, "{t:?}");
    }
}
