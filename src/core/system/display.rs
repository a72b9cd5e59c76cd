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
    let mut out = String::new();
    write_sig(&mut out, x, sig);
    out
}

/// Appends [`format_sig`]`(x, sig)` to `out` (no intermediate strings on the common path:
/// the display of every response is built from these).
pub fn write_sig(out: &mut String, x: f64, sig: usize) {
    use std::fmt::Write as _;
    if x == 0.0 {
        out.push('0');
        return;
    }
    if !x.is_finite() {
        let _ = write!(out, "{x}");
        return;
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
            out.push_str(m);
            out.push('e');
            out.push_str(ex);
        } else {
            out.push_str(&s);
        }
        return;
    }
    let decimals = (sig as i32 - 1 - e).max(0) as usize;
    if sig as i32 - 1 - e < 0 {
        // large integers: keep `sig` significant digits, e.g. 123456 -> 123500
        let unit = 10f64.powi(e + 1 - sig as i32);
        let r = (a / unit).round() * unit;
        if x < 0.0 {
            out.push('-');
        }
        let _ = write!(out, "{}", r as u64);
        return;
    }
    // an integer mantissa of `sig` digits by one scaling (exact formatting with a precision
    // is ~10x slower, and the display is a 4-digit summary)
    let m = (a * 10f64.powi(decimals as i32)).round();
    if !m.is_finite() || m >= 1e15 {
        let s = format!("{:.*}", decimals, x);
        out.push_str(if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.')
        } else {
            &s
        });
        return;
    }
    // the decimal digits of m (below 1e15: at most 15)
    let mut buf = [b'0'; 20];
    let mut start = buf.len();
    let mut v = m as u64;
    loop {
        start -= 1;
        buf[start] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    // the text is assembled in `text` and appended once (a push per character was a third
    // of this function): sign, integer digits, then `.` and the fraction without its
    // trailing zeros; `digits` left-padded with zeros to at least decimals + 1 digits and
    // split before the last `decimals` of them
    let digits = &buf[start..];
    let pad = (decimals + 1).saturating_sub(digits.len());
    let total = pad + digits.len();
    // sign + digits + point: at most 22 bytes (m < 1e15 with |x| >= 1e-4 bounds decimals
    // by 19, so total <= 20); the heap only guards that bound
    let mut stack = [b'0'; 32];
    let mut heap;
    let text: &mut [u8] = if total + 2 <= stack.len() {
        &mut stack
    } else {
        heap = vec![b'0'; total + 2];
        &mut heap
    };
    let mut len = 0;
    if x < 0.0 && m > 0.0 {
        text[0] = b'-';
        len = 1;
    }
    let int_len = total - decimals;
    // the padded digits at `len`: `pad` zeros (already there), then `digits`
    text[len + pad..len + total].copy_from_slice(digits);
    // the fraction's last nonzero digit (none: no fraction)
    let end = (int_len..total)
        .rev()
        .find(|&j| text[len + j] != b'0')
        .map_or(int_len, |j| j + 1);
    if end > int_len {
        // the fraction moves one place right to make room for the point
        text.copy_within(len + int_len..len + end, len + int_len + 1);
        text[len + int_len] = b'.';
        len += end + 1;
    } else {
        len += int_len;
    }
    // (ASCII digits, sign and point only)
    if let Ok(t) = std::str::from_utf8(&text[..len]) {
        out.push_str(t);
    }
}

/// A count for people: `n` (at 6 significant digits) and the noun in the singular when
/// `|n| = 1`, else the plural: `1 sample`, `3 samples`, `2.1 samples`, `0 pairs`.
pub fn count_of(n: f64, one: &str, many: &str) -> String {
    let noun = if n.abs() == 1.0 { one } else { many };
    format!("{} {noun}", format_sig(n, 6))
}

/// A polynomial in `var` as text, and whether it has more than one term.
pub fn format_poly(p: &Poly, var: char) -> (String, bool) {
    let mut out = String::new();
    let multi = write_poly(&mut out, p, var);
    (out, multi)
}

/// Appends [`format_poly`]'s text to `out`; answers whether it has more than one term.
fn write_poly(out: &mut String, p: &Poly, var: char) -> bool {
    use std::fmt::Write as _;
    let c = p.coeffs();
    let n = p.degree();
    let mut terms = 0;
    for (i, &v) in c.iter().enumerate() {
        if v == 0.0 {
            continue;
        }
        let k = n - i;
        if terms == 0 {
            if v < 0.0 {
                out.push('-');
            }
        } else {
            out.push_str(if v < 0.0 { " - " } else { " + " });
        }
        let mag = out.len();
        write_sig(out, v.abs(), 4);
        if k > 0 {
            if &out[mag..] == "1" {
                out.truncate(mag);
            } else {
                out.push(' ');
            }
            out.push(var);
            if k > 1 {
                out.push('^');
                // (one digit without the formatting machinery: most orders are below 10)
                if k < 10 {
                    out.push(char::from(b'0' + k as u8));
                } else {
                    let _ = write!(out, "{k}");
                }
            }
        }
        terms += 1;
    }
    if terms == 0 {
        out.push('0');
    }
    terms > 1
}

/// Appends a polynomial, in parentheses when it has more than one term.
fn write_factor(out: &mut String, p: &Poly, var: char) {
    let open = out.len();
    if write_poly(out, p, var) {
        out.insert(open, '(');
        out.push(')');
    }
}

/// The display string of a system.
pub fn display(tf: &Tf) -> String {
    use std::fmt::Write as _;
    let var = tf.timebase().var();
    let mut out = String::with_capacity(64);
    if tf.delay() > 0.0 {
        if tf.timebase().is_discrete() {
            let _ = write!(out, "z^(-{}) * ", tf.delay_samples());
        } else {
            out.push_str("exp(-");
            write_sig(&mut out, tf.delay(), 10);
            out.push_str("*s) * ");
        }
    }
    write_factor(&mut out, tf.num(), var);
    if tf.den().degree() > 0 {
        out.push_str(" / ");
        write_factor(&mut out, tf.den(), var);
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

    // the implementation before the allocation-free rewrite (issue 17), kept as the
    // reference the rewrite must equal character for character
    fn ref_format_sig(x: f64, sig: usize) -> String {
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
    fn ref_format_poly(p: &Poly, var: char) -> (String, bool) {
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
            let mag = ref_format_sig(v.abs(), 4);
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
    fn ref_display(tf: &Tf) -> String {
        let var = tf.timebase().var();
        let mut out = String::new();
        if tf.delay() > 0.0 {
            if tf.timebase().is_discrete() {
                out.push_str(&format!("z^(-{}) * ", tf.delay_samples()));
            } else {
                out.push_str(&format!("exp(-{}*s) * ", ref_format_sig(tf.delay(), 10)));
            }
        }
        let (num, multi) = ref_format_poly(tf.num(), var);
        if multi {
            out.push_str(&format!("({num})"));
        } else {
            out.push_str(&num);
        }
        if tf.den().degree() > 0 {
            let (den, multi) = ref_format_poly(tf.den(), var);
            if multi {
                out.push_str(&format!(" / ({den})"));
            } else {
                out.push_str(&format!(" / {den}"));
            }
        }
        out
    }

    /// Every number shape: zero, signs, each decade from 1e-310 to 1e300, values near a
    /// rounding carry (0.99996, 9.99996), integers, non-finite values, at 0..=17 digits and
    /// a few up to 60.
    #[test]
    fn write_sig_equals_the_reference() {
        let mut xs = vec![0.0, -0.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        for e in -310..300 {
            for m in [
                1.0,
                1.5,
                2.0,
                0.99996,
                9.99996,
                9.9999999,
                1.23456789012345,
                5.0,
            ] {
                let x = m * 10f64.powi(e);
                xs.push(x);
                xs.push(-x);
            }
            for _ in 0..4 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let m = 1.0 + (state >> 11) as f64 / (1u64 << 53) as f64 * 9.0;
                xs.push(m * 10f64.powi(e));
            }
        }
        xs.extend([
            123456.0, 999999.5, 1e15, 0.00012345, 0.0746213, 1.5713, 7.0, 100.0, 1e5,
        ]);
        for &x in &xs {
            for sig in (0..=17).chain([20, 30, 40, 41, 45, 60]) {
                assert_eq!(
                    format_sig(x, sig),
                    ref_format_sig(x, sig),
                    "x = {x:e}, sig = {sig}"
                );
            }
        }
    }

    #[test]
    fn display_equals_the_reference() {
        let polys: Vec<Vec<f64>> = vec![
            vec![0.0],
            vec![1.0],
            vec![-1.0],
            vec![2.5],
            vec![1.0, 0.0],
            vec![-1.0, 2.0],
            vec![1.0, -1.570886765531387, 0.7408182206817179],
            vec![0.07462343352233503, -0.09161657903736814],
            vec![1.0, 0.0, 0.0, -3e-7, 12345678.0],
            vec![-0.5, 1.0, -1.0, 0.0, 1.0],
            // powers of two digits: z^11, z^10
            vec![1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 3.0],
        ];
        let tbs = [
            Timebase::Continuous,
            Timebase::Discrete(SampleTime::new(0.1).unwrap()),
        ];
        for num in &polys {
            for den in polys.iter().filter(|d| d.iter().any(|&c| c != 0.0)) {
                for tb in tbs {
                    for delay in [0.0, 1.0, 1.3, 10.0] {
                        let Ok(tf) =
                            Tf::new(Poly::new(num.clone()), Poly::new(den.clone()), tb, delay)
                        else {
                            continue;
                        };
                        assert_eq!(display(&tf), ref_display(&tf), "{num:?} / {den:?}");
                        for var in ['s', 'z'] {
                            assert_eq!(format_poly(tf.num(), var), ref_format_poly(tf.num(), var));
                        }
                    }
                }
            }
        }
    }
}
