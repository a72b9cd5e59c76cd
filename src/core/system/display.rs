//! The one-line display string of a system, e.g.
//! `z^(-10) * (0.07462 z - 0.09162) / (z^2 - 1.571 z + 0.7408)`.
//!
//! Coefficients are printed with 4 significant digits (scientific notation outside
//! [1e-4, 1e6)); a continuous delay is written `exp(-τ*s) * `, a discrete one `z^(-N) * `.
//! The string is valid input for [`super::expr::parse`] and gives back the system within
//! its printed precision.

use super::Tf;
use crate::core::poly::Poly;

/// Formats a number with `sig` significant digits, trailing zeros removed.
pub fn format_sig(x: f64, sig: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    let e = a.log10().floor() as i32;
    if !(-4..6).contains(&e) {
        let s = format!("{:.*e}", sig.saturating_sub(1), x);
        // strip trailing zeros in the mantissa: 1.500e-5 -> 1.5e-5
        if let Some((m, ex)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{ex}");
        }
        return s;
    }
    let decimals = (sig as i32 - 1 - e).max(0) as usize;
    if sig as i32 - 1 - e < 0 {
        // large integers: keep `sig` significant digits, e.g. 123456 -> 123500
        let unit = 10f64.powi(e + 1 - sig as i32);
        let r = (a / unit).round() * unit;
        return format!("{}{}", if x < 0.0 { "-" } else { "" }, r as u64);
    }
    // an integer mantissa of `sig` digits by one scaling (exact formatting with a precision
    // is ~10x slower, and the display is a 4-digit summary)
    let m = (a * 10f64.powi(decimals as i32)).round();
    if !m.is_finite() || m >= 1e15 {
        let s = format!("{:.*}", decimals, x);
        return if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
    }
    let digits = (m as u64).to_string();
    let mut out = String::with_capacity(digits.len() + 3);
    if x < 0.0 && m > 0.0 {
        out.push('-');
    }
    if decimals == 0 {
        out.push_str(&digits);
        return out;
    }
    let padded = if digits.len() <= decimals {
        "0".repeat(decimals + 1 - digits.len()) + &digits
    } else {
        digits
    };
    let (int, frac) = padded.split_at(padded.len() - decimals);
    out.push_str(int);
    let frac = frac.trim_end_matches('0');
    if !frac.is_empty() {
        out.push('.');
        out.push_str(frac);
    }
    out
}

/// A count for people: `n` (at 6 significant digits) and the noun in the singular when
/// `|n| = 1`, else the plural: `1 sample`, `3 samples`, `2.1 samples`, `0 pairs`.
pub fn count_of(n: f64, one: &str, many: &str) -> String {
    let noun = if n.abs() == 1.0 { one } else { many };
    format!("{} {noun}", format_sig(n, 6))
}

/// A polynomial in `var` as text, and whether it has more than one term.
pub fn format_poly(p: &Poly, var: char) -> (String, bool) {
    let c = p.coeffs();
    let n = p.degree();
    let mut out = String::new();
    let mut terms = 0;
    for (i, &v) in c.iter().enumerate() {
        if v == 0.0 {
            continue;
        }
        let k = n - i;
        let neg = v < 0.0;
        let mag = format_sig(v.abs(), 4);
        let power = match k {
            0 => String::new(),
            1 => var.to_string(),
            _ => format!("{var}^{k}"),
        };
        let body = if k == 0 {
            mag
        } else if mag == "1" {
            power
        } else {
            format!("{mag} {power}")
        };
        if terms == 0 {
            if neg {
                out.push('-');
            }
        } else {
            out.push_str(if neg { " - " } else { " + " });
        }
        out.push_str(&body);
        terms += 1;
    }
    if terms == 0 {
        return ("0".into(), false);
    }
    (out, terms > 1)
}

/// The display string of a system.
pub fn display(tf: &Tf) -> String {
    let var = tf.timebase().var();
    let mut out = String::new();
    if tf.delay() > 0.0 {
        if tf.timebase().is_discrete() {
            out.push_str(&format!("z^(-{}) * ", tf.delay_samples()));
        } else {
            out.push_str(&format!("exp(-{}*s) * ", format_sig(tf.delay(), 10)));
        }
    }
    let (num, multi) = format_poly(tf.num(), var);
    if multi {
        out.push_str(&format!("({num})"));
    } else {
        out.push_str(&num);
    }
    if tf.den().degree() > 0 {
        let (den, multi) = format_poly(tf.den(), var);
        if multi {
            out.push_str(&format!(" / ({den})"));
        } else {
            out.push_str(&format!(" / {den}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::system::expr::{ParseLimits, parse};
    use crate::core::system::{SampleTime, Timebase};

    #[test]
    fn significant_digits() {
        assert_eq!(format_sig(0.0746213, 4), "0.07462");
        assert_eq!(format_sig(1.5713, 4), "1.571");
        assert_eq!(format_sig(2.0, 4), "2");
        assert_eq!(format_sig(6.857255e-5, 4), "6.857e-5");
        assert_eq!(format_sig(1234567.0, 4), "1.235e6");
        assert_eq!(format_sig(-0.5, 4), "-0.5");
        assert_eq!(format_sig(0.99996, 4), "1");
        assert_eq!(format_sig(9.99996, 4), "10");
        assert_eq!(format_sig(123456.0, 4), "123500");
        assert_eq!(format_sig(0.00012345, 4), "0.0001235");
    }

    #[test]
    fn seed_display_round_trips() {
        let ts = Timebase::Discrete(SampleTime::new(0.1).unwrap());
        let tf = Tf::new(
            Poly::new(vec![0.0746213, -0.0916222]),
            Poly::new(vec![1.0, -1.5713, 0.74082]),
            ts,
            10.0,
        )
        .unwrap();
        let s = display(&tf);
        assert_eq!(
            s,
            "z^(-10) * (0.07462 z - 0.09162) / (z^2 - 1.571 z + 0.7408)"
        );
        let back = parse(&s, &ParseLimits::default()).unwrap();
        assert_eq!(back.delay, 10.0);
        for (a, b) in back.den.coeffs().iter().zip(tf.den().coeffs()) {
            assert!((a - b).abs() <= 5e-4 * b.abs().max(1e-3));
        }
    }

    #[test]
    fn continuous_delay_and_monomials() {
        let tf = Tf::new(
            Poly::new(vec![5.0]),
            Poly::new(vec![1.0, 6.0, 9.0]),
            Timebase::Continuous,
            1.3,
        )
        .unwrap();
        assert_eq!(display(&tf), "exp(-1.3*s) * 5 / (s^2 + 6 s + 9)");
        let p = parse(&display(&tf), &ParseLimits::default()).unwrap();
        assert_eq!(p.delay, 1.3);
        assert_eq!(p.den.coeffs(), &[1.0, 6.0, 9.0]);
    }
}
