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
}
