//! Colours, line styles, fonts, number formats, and the post-pass that turns plotters' SVG
//! into a documented one.
//!
//! plotters' SVG backend writes one element per line and knows nothing of classes or dash
//! patterns. So every element with a meaning is drawn in a colour of its own: a
//! [`Styles`] registry hands out colours, nudging the blue channel by a unit when one is
//! taken (invisible, but unique), and remembers each colour's class and dash pattern.
//! [`decorate`] then finds each element's `stroke`/`fill` colour and adds
//! `class="..."` (and `stroke-dasharray` on lines), plus `<title>`/`<desc>` under the root.
//! The classes are a stable interface: tests, the playground's CSS and screen readers
//! rely on them (`trace`, `trace-0`, `mirror`, `steady-state`, `settling-band`,
//! `rise-time`, `settling-time`, `peak`, `reference`, `gain-crossover`,
//! `phase-crossover`, `gain-margin`, `phase-margin`, `nyquist-frequency`,
//! `critical-point`, `unit-circle`, `imaginary-axis`, `real-axis`, `stable-region`,
//! `pole`, `zero`, `legend`).
//!
//! Greyscale: the traces differ in lightness *and* in dash pattern, the markers in shape
//! (×, ○, ▲, ●), so a black-and-white print keeps them apart.

use plotters::style::{FontDesc, FontFamily, FontStyle, IntoFont, RGBColor, TextStyle};

use crate::core::system::display::format_sig;

/// Background.
pub const BACKGROUND: RGBColor = RGBColor(255, 255, 255);
/// Axes, tick labels, captions.
pub const INK: RGBColor = RGBColor(0, 0, 0);
/// Major grid lines.
pub const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
/// Minor grid lines.
pub const GRID_LIGHT: RGBColor = RGBColor(236, 236, 236);
/// Legend box border.
pub const LEGEND_BORDER: RGBColor = RGBColor(160, 160, 160);

/// Trace colours: dark to light, distinct in hue (colour-blind safe, Okabe-Ito based).
pub const TRACE_COLORS: [(u8, u8, u8); 8] = [
    (0, 45, 110),   // dark blue
    (213, 94, 0),   // vermillion
    (0, 130, 90),   // bluish green
    (170, 51, 119), // reddish purple
    (86, 150, 215), // sky blue
    (140, 110, 0),  // ochre
    (90, 90, 90),   // grey
    (230, 159, 0),  // orange
];

/// Trace dash patterns (SVG `stroke-dasharray`; `None` = solid).
pub const TRACE_DASHES: [Option<&str>; 8] = [
    None,
    Some("9 4"),
    Some("2 3"),
    Some("10 3 2 3"),
    Some("5 2"),
    Some("14 4"),
    Some("1 2"),
    Some("6 2 2 2"),
];

/// Trace stroke widths: the request's system drawn heaviest.
pub fn trace_width(i: usize) -> u32 {
    if i == 0 { 3 } else { 2 }
}

/// One registered colour.
#[derive(Clone, Debug)]
struct Entry {
    color: RGBColor,
    class: Option<String>,
    dash: Option<&'static str>,
}

/// The colour registry of one picture.
#[derive(Clone, Debug)]
pub struct Styles {
    entries: Vec<Entry>,
}

impl Default for Styles {
    fn default() -> Self {
        Styles::new()
    }
}

impl Styles {
    /// A registry with the neutral colours reserved (they get no class).
    pub fn new() -> Styles {
        let reserved = [BACKGROUND, INK, GRID_BOLD, GRID_LIGHT, LEGEND_BORDER];
        Styles {
            entries: reserved
                .into_iter()
                .map(|color| Entry {
                    color,
                    class: None,
                    dash: None,
                })
                .collect(),
        }
    }

    fn taken(&self, c: RGBColor) -> bool {
        self.entries.iter().any(|e| e.color == c)
    }

    /// A colour of its own for the elements of `class` (space-separated classes), near
    /// `rgb`; lines of that colour get `dash` as their `stroke-dasharray`.
    pub fn role(
        &mut self,
        class: impl Into<String>,
        rgb: (u8, u8, u8),
        dash: Option<&'static str>,
    ) -> RGBColor {
        let (r, g, b) = rgb;
        let mut c = RGBColor(r, g, b);
        // b+1, b-1, b+2, b-2, ... within 0..=255 (then the same on g): invisible, unique
        let mut k: i32 = 0;
        while self.taken(c) {
            k += 1;
            let delta = (k + 1) / 2 * if k % 2 == 1 { 1 } else { -1 };
            let (nb, ng) = if k <= 600 {
                (i32::from(b) + delta, i32::from(g))
            } else {
                let d = (k - 600 + 1) / 2 * if k % 2 == 1 { 1 } else { -1 };
                (i32::from(b), i32::from(g) + d)
            };
            if (0..=255).contains(&nb) && (0..=255).contains(&ng) {
                c = RGBColor(r, ng as u8, nb as u8);
            } else if k > 1200 {
                // more roles than colours near rgb: give up uniqueness (never happens)
                break;
            }
        }
        self.entries.push(Entry {
            color: c,
            class: Some(class.into()),
            dash,
        });
        c
    }

    /// The colour of trace `i` (class `trace trace-i`).
    pub fn trace(&mut self, i: usize) -> RGBColor {
        let n = TRACE_COLORS.len();
        self.role(
            format!("trace trace-{i}"),
            TRACE_COLORS[i % n],
            TRACE_DASHES[i % n],
        )
    }

    fn lookup(&self, hex: &str) -> Option<&Entry> {
        self.entries
            .iter()
            .find(|e| e.class.is_some() && hex_of(e.color).eq_ignore_ascii_case(hex))
    }
}

/// `#RRGGBB`, as plotters writes it.
pub fn hex_of(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// A colour mixed towards white by `t` in [0, 1].
pub fn lighten(rgb: (u8, u8, u8), t: f64) -> (u8, u8, u8) {
    let m = |v: u8| (f64::from(v) + (255.0 - f64::from(v)) * t).round() as u8;
    (m(rgb.0), m(rgb.1), m(rgb.2))
}

/// The value of attribute `name` in one tag line.
fn attr<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    let end = line[start..].find('"')? + start;
    Some(&line[start..end])
}

/// Escapes text for XML content and attributes.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// What the picture shows, for its root element and `<title>`/`<desc>`.
pub struct Meta<'a> {
    /// `step`, `bode`, `nyquist`, `pzmap`.
    pub kind: &'a str,
    /// The title.
    pub title: &'a str,
    /// A sentence or two on what is drawn (for screen readers and tests).
    pub desc: &'a str,
}

/// Adds classes, dash patterns, the root's class/role and `<title>`/`<desc>` to the SVG
/// that plotters wrote (one element per line).
pub fn decorate(svg: &str, styles: &Styles, meta: &Meta) -> String {
    let mut out = String::with_capacity(svg.len() + svg.len() / 8 + 512);
    let mut root_done = false;
    for line in svg.lines() {
        if !root_done && line.starts_with("<svg ") {
            root_done = true;
            let rest = &line[4..];
            out.push_str(&format!(
                "<svg class=\"pulso-plot pulso-{kind}\" data-kind=\"{kind}\" role=\"img\" aria-labelledby=\"pulso-title pulso-desc\"",
                kind = xml_escape(meta.kind)
            ));
            out.push_str(rest);
            out.push('\n');
            out.push_str(&format!(
                "<title id=\"pulso-title\">{}</title>\n<desc id=\"pulso-desc\">{}</desc>\n",
                xml_escape(meta.title),
                xml_escape(meta.desc)
            ));
            continue;
        }
        let tag = [
            "<polyline ",
            "<line ",
            "<rect ",
            "<circle ",
            "<polygon ",
            "<text ",
        ]
        .iter()
        .find(|t| line.starts_with(**t));
        let Some(tag) = tag else {
            out.push_str(line);
            out.push('\n');
            continue;
        };
        let stroke = attr(line, "stroke").and_then(|h| styles.lookup(h).map(|e| (e, true)));
        let fill = attr(line, "fill").and_then(|h| styles.lookup(h).map(|e| (e, false)));
        match stroke.or(fill) {
            Some((e, by_stroke)) => {
                let name_end = tag.len() - 1;
                out.push_str(&line[..name_end]);
                if let Some(class) = &e.class {
                    out.push_str(" class=\"");
                    out.push_str(class);
                    out.push('"');
                }
                let is_line = *tag == "<polyline " || *tag == "<line ";
                if let (Some(d), true, true) = (e.dash, by_stroke, is_line) {
                    out.push_str(" stroke-dasharray=\"");
                    out.push_str(d);
                    out.push('"');
                }
                if *tag == "<polyline " {
                    out.push_str(" stroke-linejoin=\"round\" stroke-linecap=\"round\"");
                }
                out.push_str(&line[name_end..]);
            }
            None => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

// ---- fonts ----

/// plotters writes `font-size` = size / 1.24: these are the sizes it is given.
const TITLE_SIZE: f64 = 22.0;
const LABEL_SIZE: f64 = 17.0;
const TICK_SIZE: f64 = 15.5;
const NOTE_SIZE: f64 = 15.5;

/// The title font.
pub fn title_font() -> TextStyle<'static> {
    FontDesc::new(FontFamily::SansSerif, TITLE_SIZE, FontStyle::Bold).color(&INK)
}

/// Axis descriptions.
pub fn label_font() -> TextStyle<'static> {
    ("sans-serif", LABEL_SIZE).into_font().color(&INK)
}

/// Tick labels and legend entries.
pub fn tick_font() -> TextStyle<'static> {
    ("sans-serif", TICK_SIZE).into_font().color(&INK)
}

/// An annotation in a role's colour.
pub fn note_font(c: RGBColor) -> TextStyle<'static> {
    ("sans-serif", NOTE_SIZE).into_font().color(&c)
}

// ---- numbers ----

/// A value with 4 significant digits (as the `display` strings), `-0` as `0`.
pub fn num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    format_sig(x, 4)
}

/// Tick label: few digits, no trailing zeros.
pub fn tick(x: f64) -> String {
    if x.abs() < 1e-12 {
        return "0".into();
    }
    format_sig(x, 3)
}

/// A log-axis tick label (`0.01`, `1`, `100`, `1e+04`).
pub fn log_tick(x: f64) -> String {
    let e = x.log10();
    if (e - e.round()).abs() < 1e-9 && !(-3.0..=3.0).contains(&e.round()) {
        format!("1e{:+}", e.round() as i32)
    } else {
        tick(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_get_unique_colours() {
        let mut s = Styles::new();
        let a = s.role("a", (10, 10, 10), None);
        let b = s.role("b", (10, 10, 10), None);
        let c = s.role("c", (10, 10, 10), None);
        let w = s.role("d", (255, 255, 255), None);
        assert_ne!(a, b);
        assert_ne!(b, c);
        assert_ne!(a, c);
        assert_ne!(w, BACKGROUND);
        let t: Vec<_> = (0..8).map(|i| s.trace(i)).collect();
        for i in 0..t.len() {
            for j in 0..i {
                assert_ne!(t[i], t[j]);
            }
        }
    }

    #[test]
    fn decorate_adds_classes_dashes_and_a_title() {
        let mut s = Styles::new();
        let band = s.role("settling-band", (120, 120, 120), Some("4 4"));
        let h = hex_of(band);
        let svg = format!(
            "<svg width=\"10\" height=\"10\" viewBox=\"0 0 10 10\" xmlns=\"http://www.w3.org/2000/svg\">\n<polyline fill=\"none\" opacity=\"1\" stroke=\"{h}\" stroke-width=\"1\" points=\"0,0 1,1 \"/>\n<rect x=\"0\" y=\"0\" width=\"1\" height=\"1\" opacity=\"1\" fill=\"#FFFFFF\" stroke=\"none\"/>\n</svg>\n"
        );
        let out = decorate(
            &svg,
            &s,
            &Meta {
                kind: "step",
                title: "a <b>",
                desc: "d",
            },
        );
        assert!(out.contains("<polyline class=\"settling-band\" stroke-dasharray=\"4 4\""));
        assert!(out.contains("<title id=\"pulso-title\">a &lt;b&gt;</title>"));
        assert!(out.contains("<rect x="), "{out}");
        assert!(out.starts_with("<svg class=\"pulso-plot pulso-step\""));
        assert!(roxmltree::Document::parse(&out).is_ok());
    }

    #[test]
    fn numbers() {
        assert_eq!(num(0.55555), "0.5556");
        assert_eq!(log_tick(1e4), "1e+4");
        assert_eq!(log_tick(0.01), "0.01");
        assert_eq!(tick(-0.0), "0");
    }
}
