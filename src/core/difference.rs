//! The difference equation of a discrete system (docs/CONVENTIONS.md §4b,
//! `difference_equation`).
//!
//! With `G = z^{-N} B(z)/A(z)`, A monic of degree n and B of degree m <= n (leading zeros
//! trimmed, trailing zeros kept):
//! `a` = A's coefficients (`a_0 = 1`), `b` = B's, `input_delay = N + n - m`, so that
//! `y[k] = -sum_{i>=1} a_i y[k-i] + sum_j b_j u[k - input_delay - j]`
//! (dividing `A(z) Y = z^{-N} B(z) U` by `z^n`). `text` writes that recursion out with 4
//! significant digits, zero terms left out.

use crate::core::system::Tf;
use crate::core::system::display::format_sig;

/// A difference equation `y[k] = -sum a_i y[k-i] + sum b_j u[k-d-j]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DifferenceEquation {
    /// `A`'s coefficients, `a[0] = 1`.
    pub a: Vec<f64>,
    /// `B`'s coefficients (highest power of z first, trailing zeros kept).
    pub b: Vec<f64>,
    /// `d = N + n - m` samples.
    pub input_delay: usize,
    /// The recursion as text, e.g. `y[k] = 1.571*y[k-1] - 0.7408*y[k-2] + 0.07462*u[k-11]`.
    pub text: String,
}

/// The difference equation of a discrete system; `None` for a continuous one and for an
/// improper (non-causal) one, which no recursion computes.
pub fn difference_equation(g: &Tf) -> Option<DifferenceEquation> {
    if !g.timebase().is_discrete() || !g.is_proper() {
        return None;
    }
    let a = g.den().coeffs().to_vec();
    let b = g.num().coeffs().to_vec();
    let n = g.den().degree();
    let m = g.num().degree();
    let input_delay = g.delay_samples() + n - m;
    let text = recursion_text(&a, &b, input_delay);
    Some(DifferenceEquation {
        a,
        b,
        input_delay,
        text,
    })
}

/// `y[k] = ...` with the terms `-a_i*y[k-i]` (i >= 1) then `b_j*u[k-d-j]`; a coefficient
/// printed as `1` is left out (`u[k]`), zero ones are skipped, `y[k] = 0` when none is left.
fn recursion_text(a: &[f64], b: &[f64], d: usize) -> String {
    let mut terms: Vec<(f64, String)> = Vec::new();
    for (i, &ai) in a.iter().enumerate().skip(1) {
        terms.push((-ai, format!("y[k-{i}]")));
    }
    for (j, &bj) in b.iter().enumerate() {
        let lag = d + j;
        let var = if lag == 0 {
            "u[k]".to_string()
        } else {
            format!("u[k-{lag}]")
        };
        terms.push((bj, var));
    }
    let mut out = String::from("y[k] =");
    let mut first = true;
    for (c, var) in terms {
        let mag = format_sig(c.abs(), 4);
        if c == 0.0 || mag == "0" {
            continue;
        }
        let sign = if c < 0.0 { "-" } else { "+" };
        if first {
            out.push(' ');
            if c < 0.0 {
                out.push('-');
            }
        } else {
            out.push(' ');
            out.push_str(sign);
            out.push(' ');
        }
        if mag != "1" {
            out.push_str(&mag);
            out.push('*');
        }
        out.push_str(&var);
        first = false;
    }
    if first {
        out.push_str(" 0");
    }
    out
}

/// A difference equation read back from text: `sum_i alpha_i y[k-i] = sum_l beta_l u[k-l]`
/// normalised so that `alpha_0 = 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Recursion {
    /// `a[i]`: the coefficient of `y[k-i]` with every y term on the left (`a[0] = 1`), i.e.
    /// `A`'s coefficients of [`DifferenceEquation`].
    pub a: Vec<f64>,
    /// `u_lags[l]`: the coefficient of `u[k-l]` on the right.
    pub u_lags: Vec<f64>,
}

/// Reads a linear difference equation such as `y[k] = 1.571*y[k-1] - 0.7408 y[k-2] +
/// 0.07462*u[k-11]` or `y[k] + 0.5y[k-1] = 2u[k-1]` (the inverse of `text`): each side a sum
/// of terms `[+|-] [c [*]] y[k-i]` / `u[k-l]` (also `y(k-1)`, `x` for `u`, a constant
/// after its signal `y[k-1]*0.5`); every y term is moved to the left, every u term to the
/// right, and the equation divided by the coefficient of `y[k]`. The error names the
/// column (1-based) of what cannot be read.
pub fn parse_recursion(text: &str) -> Result<Recursion, String> {
    let chars: Vec<char> = text.chars().collect();
    let sides: Vec<usize> = (0..chars.len()).filter(|&i| chars[i] == '=').collect();
    let [eq] = sides[..] else {
        return Err(format!(
            "a difference equation has one '=' (found {})",
            sides.len()
        ));
    };
    let mut ys: Vec<f64> = Vec::new();
    let mut us: Vec<f64> = Vec::new();
    for (lo, hi, side) in [(0, eq, 1.0), (eq + 1, chars.len(), -1.0)] {
        let mut i = lo;
        let skip = |i: &mut usize| {
            while *i < hi && chars[*i].is_whitespace() {
                *i += 1;
            }
        };
        let number = |i: &mut usize| -> Option<f64> {
            let start = *i;
            while *i < hi && (chars[*i].is_ascii_digit() || chars[*i] == '.') {
                *i += 1;
            }
            if *i > start && *i < hi && (chars[*i] == 'e' || chars[*i] == 'E') {
                let mut j = *i + 1;
                if j < hi && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < hi && chars[j].is_ascii_digit() {
                    *i = j;
                    while *i < hi && chars[*i].is_ascii_digit() {
                        *i += 1;
                    }
                }
            }
            let s: String = chars[start..*i].iter().collect();
            if s.is_empty() { None } else { s.parse().ok() }
        };
        let mut terms = 0;
        loop {
            skip(&mut i);
            if i >= hi {
                break;
            }
            let mut sign = 1.0;
            let mut signed = false;
            while i < hi && (chars[i] == '+' || chars[i] == '-' || chars[i].is_whitespace()) {
                if chars[i] == '-' {
                    sign = -sign;
                }
                signed |= !chars[i].is_whitespace();
                i += 1;
            }
            if terms > 0 && !signed {
                return Err(format!("column {}: expected + or - between terms", i + 1));
            }
            let mut coef = 1.0;
            if let Some(c) = number(&mut i) {
                coef = c;
                skip(&mut i);
                if i < hi && chars[i] == '*' {
                    i += 1;
                    skip(&mut i);
                }
            }
            let col = i + 1;
            let at_var = i < hi && matches!(chars[i], 'y' | 'Y' | 'u' | 'U' | 'x' | 'X');
            if coef == 0.0 && !at_var {
                // `y[k] = 0`: a zero constant
                terms += 1;
                continue;
            }
            let var = match chars.get(i) {
                Some('y' | 'Y') if i < hi => 'y',
                Some('u' | 'U' | 'x' | 'X') if i < hi => 'u',
                _ => {
                    return Err(format!(
                        "column {col}: expected a term y[k-i] or u[k-i] (with a coefficient)"
                    ));
                }
            };
            i += 1;
            skip(&mut i);
            let close = match chars.get(i) {
                Some('[') if i < hi => ']',
                Some('(') if i < hi => ')',
                _ => return Err(format!("column {}: expected [ after {var}", i + 1)),
            };
            i += 1;
            skip(&mut i);
            if !(i < hi && (chars[i] == 'k' || chars[i] == 'n')) {
                return Err(format!("column {}: expected the index k", i + 1));
            }
            i += 1;
            skip(&mut i);
            let mut lag = 0usize;
            if i < hi && (chars[i] == '-' || chars[i] == '+') {
                let minus = chars[i] == '-';
                i += 1;
                skip(&mut i);
                let start = i;
                while i < hi && chars[i].is_ascii_digit() {
                    i += 1;
                }
                let n: String = chars[start..i].iter().collect();
                let n: usize = n.parse().map_err(|_| {
                    format!("column {}: expected a whole number of samples", start + 1)
                })?;
                if !minus && n != 0 {
                    return Err(format!(
                        "column {}: {var}[k+{n}] is a future sample; write the equation with k and past samples (k-1, k-2, ...)",
                        start + 1
                    ));
                }
                lag = n;
                skip(&mut i);
            }
            if !(i < hi && chars[i] == close) {
                return Err(format!("column {}: expected {close}", i + 1));
            }
            i += 1;
            skip(&mut i);
            if i < hi && chars[i] == '*' {
                i += 1;
                skip(&mut i);
                coef *= number(&mut i)
                    .ok_or_else(|| format!("column {}: expected a number after *", i + 1))?;
            }
            if lag > 100_000 {
                return Err(format!("column {col}: a lag above 100000 samples"));
            }
            let list = if var == 'y' { &mut ys } else { &mut us };
            if list.len() <= lag {
                list.resize(lag + 1, 0.0);
            }
            // y terms to the left, u terms to the right
            let to = if var == 'y' { side } else { -side };
            list[lag] += to * sign * coef;
            terms += 1;
        }
        if terms == 0 {
            return Err(format!(
                "column {}: this side of the equation has no term",
                lo + 1
            ));
        }
    }
    let a0 = ys.first().copied().unwrap_or(0.0);
    if a0 == 0.0 || !a0.is_finite() {
        return Err("the equation has no y[k] term to solve for".into());
    }
    Ok(Recursion {
        a: ys.iter().map(|c| c / a0).collect(),
        u_lags: us.iter().map(|c| c / a0).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::poly::Poly;
    use crate::core::system::{SampleTime, Timebase};

    fn dtf(num: &[f64], den: &[f64], t: f64, delay: usize) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Discrete(SampleTime::new(t).unwrap()),
            delay as f64,
        )
        .unwrap()
    }

    #[test]
    fn conventions_example_zoh_with_delay() {
        // docs/CONVENTIONS.md §4b/§7: z^-10 (0.07462z - 0.09162)/(z^2 - 1.571z + 0.7408)
        let g = dtf(
            &[0.07462343352233504, -0.09161657903736814],
            &[1.0, -1.570886765531387, 0.7408182206817179],
            0.1,
            10,
        );
        let d = difference_equation(&g).unwrap();
        assert_eq!(d.input_delay, 11);
        assert_eq!(d.a, g.den().coeffs());
        assert_eq!(d.b, g.num().coeffs());
        assert_eq!(
            d.text,
            "y[k] = 1.571*y[k-1] - 0.7408*y[k-2] + 0.07462*u[k-11] - 0.09162*u[k-12]"
        );
    }

    #[test]
    fn lecture_notes_example_keeps_trailing_zeros() {
        // T(z) = z^2/(z^2 + 0.4z - 0.5): y(k) = x(k) + 0.5 y(k-2) - 0.4 y(k-1)
        let g = dtf(&[1.0, 0.0, 0.0], &[1.0, 0.4, -0.5], 1.0, 0);
        let d = difference_equation(&g).unwrap();
        assert_eq!(d.b, vec![1.0, 0.0, 0.0]);
        assert_eq!(d.input_delay, 0);
        assert_eq!(d.text, "y[k] = -0.4*y[k-1] + 0.5*y[k-2] + u[k]");
    }

    #[test]
    fn recursion_reproduces_the_impulse_response() {
        // z/((z+2)(z+1)): h = 0, 1, -3, 7, -15 (the lecture notes' long division)
        let g = dtf(&[1.0, 0.0], &[1.0, 3.0, 2.0], 1.0, 0);
        let d = difference_equation(&g).unwrap();
        assert_eq!(d.input_delay, 1);
        let u = |k: i64| if k == 0 { 1.0 } else { 0.0 };
        let mut y: Vec<f64> = Vec::new();
        for k in 0..5i64 {
            let mut v = 0.0;
            for (i, ai) in d.a.iter().enumerate().skip(1) {
                let idx = k - i as i64;
                if idx >= 0 {
                    v -= ai * y[idx as usize];
                }
            }
            for (j, bj) in d.b.iter().enumerate() {
                v += bj * u(k - d.input_delay as i64 - j as i64);
            }
            y.push(v);
        }
        assert_eq!(y, vec![0.0, 1.0, -3.0, 7.0, -15.0]);
    }

    #[test]
    fn continuous_and_zero_systems() {
        let c = Tf::new(
            Poly::constant(1.0),
            Poly::new(vec![1.0, 1.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        assert!(difference_equation(&c).is_none());
        let z = dtf(&[0.0], &[1.0, -0.5], 1.0, 2);
        let d = difference_equation(&z).unwrap();
        assert_eq!(d.text, "y[k] = 0.5*y[k-1]");
        assert_eq!(d.input_delay, 3);
    }

    #[test]
    fn the_text_reads_back() {
        // the writer's own output, the conventions example (4 significant digits)
        let g = dtf(
            &[0.07462343352233504, -0.09161657903736814],
            &[1.0, -1.570886765531387, 0.7408182206817179],
            0.1,
            10,
        );
        let d = difference_equation(&g).unwrap();
        let r = parse_recursion(&d.text).unwrap();
        let close = |x: f64, e: f64| (x - e).abs() <= 5e-4 * e.abs() + 1e-15;
        assert_eq!(r.a.len(), 3);
        assert!(close(r.a[1], -1.570886765531387) && close(r.a[2], 0.7408182206817179));
        assert_eq!(r.u_lags.len(), 13);
        assert!(r.u_lags[..11].iter().all(|&c| c == 0.0));
        assert!(close(r.u_lags[11], 0.07462343352233504));
        assert!(close(r.u_lags[12], -0.09161657903736814));
        // the other side, parentheses, x for u, a coefficient after its signal, 2y[k]
        let r = parse_recursion("2 y(k) + y(k-1)*0.5 = 3x(k-1) - u[k - 2]").unwrap();
        assert_eq!(r.a, vec![1.0, 0.25]);
        assert_eq!(r.u_lags, vec![0.0, 1.5, -0.5]);
        let r = parse_recursion("y[k] = 1e-1*y[k-1] + u[k]").unwrap();
        assert_eq!(r.a, vec![1.0, -0.1]);
        assert_eq!(r.u_lags, vec![1.0]);
        assert_eq!(parse_recursion("y[k] = 0").unwrap().a, vec![1.0]);
    }

    #[test]
    fn unreadable_text_names_the_column() {
        for (text, want) in [
            ("y[k] 0.5*y[k-1]", "one '='"),
            ("y[k] = 0.5*y[k+1]", "future sample"),
            ("y[k] = 0.5*z[k-1]", "column 12"),
            ("y[k] = 0.5*y[k-1] u[k]", "expected + or -"),
            ("0.5*y[k-1] = u[k]", "no y[k] term"),
            ("y[k] = ", "no term"),
            ("y[k = u[k]", "expected ]"),
        ] {
            let e = parse_recursion(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
