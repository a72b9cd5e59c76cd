//! The expression form of a system: `"5*exp(-1.3*s)/(s+3)^2"`, `"(1.5*z-1.2)/(z-1)"`,
//! `"z^(-10) * (0.07462 z - 0.09162) / (z^2 - 1.571 z + 0.7408)"`.
//!
//! Grammar (precedence low to high; `^` binds tighter than unary minus, as in
//! mathematics: `-s^2 = -(s^2)`):
//!
//! ```text
//! sum      := product (('+' | '-') product)*
//! product  := unary (('*' | '/') unary | <implicit> power)*
//! unary    := ('+' | '-') unary | power
//! power    := primary ('^' exponent)?
//! exponent := ['+'|'-'] integer | '(' ['+'|'-'] integer ')'
//! primary  := number | 's' | 'z' | '(' sum ')' | 'exp' '(' sum ')'
//! ```
//!
//! Implicit multiplication applies when a factor is followed by a variable, `(` or `exp`
//! (`2s`, `0.07462 z`, `3(s+1)`, `(s+1)(s+2)`), with the precedence of `*`. Numbers are
//! read as the nearest double. `exp(-θ s)` (θ a number `>= 0`) is a pure delay factor: it
//! may only multiply (several add up; equal delays may be factored out of a sum). In `z`,
//! a factor `z^-N` at product level is a delay of N samples (kept in `delay`, as the
//! display strings write it); inside a sum the smallest power common to the terms factors
//! out and stays a delay, and only the excess of the others is folded into the
//! polynomials: `(b0 z^-66 + b1 z^-67)/(1 + a1 z^-1)` is `z^-66 (b0 z + b1)/(z + a1)`, of
//! order 1 with a delay of 66 (negative powers that factor out are delay, limited by
//! `max_delay_samples`; the degree limit applies to what is left).
//!
//! Limits (length, nesting depth, polynomial degree, exponent size) are checked before any
//! work or allocation they would cause, and nesting never recurses past `max_depth`.

use crate::core::poly::Poly;

/// Limits that bound the work of one parse.
#[derive(Clone, Copy, Debug)]
pub struct ParseLimits {
    /// Maximum expression length in characters.
    pub max_len: usize,
    /// Maximum nesting depth of parentheses and unary signs.
    pub max_depth: usize,
    /// Maximum degree of any intermediate numerator or denominator.
    pub max_degree: usize,
    /// Maximum discrete delay (samples) written as `z^-N`.
    pub max_delay_samples: usize,
}

impl Default for ParseLimits {
    fn default() -> Self {
        ParseLimits {
            max_len: 10_000,
            max_depth: 200,
            max_degree: 64,
            max_delay_samples: 100_000,
        }
    }
}

/// A parse failure: the 1-based column and what was expected there.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message} at column {column}")]
pub struct ParseError {
    /// 1-based character column.
    pub column: usize,
    /// What went wrong / what was expected.
    pub message: String,
}

/// The parsed expression: rational part, delay and the variable used (`None` for a
/// constant expression).
#[derive(Clone, Debug, PartialEq)]
pub struct Parsed {
    /// Numerator (highest power first).
    pub num: Poly,
    /// Denominator (highest power first).
    pub den: Poly,
    /// Delay: seconds for `s`, samples for `z`.
    pub delay: f64,
    /// `Some('s')`, `Some('z')` or `None` when no variable occurs.
    pub var: Option<char>,
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Var(char),
    Exp,
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    End,
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(v) => format!("number {v}"),
        Tok::Var(c) => format!("'{c}'"),
        Tok::Exp => "'exp'".into(),
        Tok::Plus => "'+'".into(),
        Tok::Minus => "'-'".into(),
        Tok::Star => "'*'".into(),
        Tok::Slash => "'/'".into(),
        Tok::Caret => "'^'".into(),
        Tok::LParen => "'('".into(),
        Tok::RParen => "')'".into(),
        Tok::End => "the end of the expression".into(),
    }
}

fn lex(src: &str) -> Result<Vec<(Tok, usize)>, ParseError> {
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let col = i + 1;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            // exponent part only when followed by digits (so "2exp(..)" and "2e" stay words)
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    while j < chars.len() && chars[j].is_ascii_digit() {
                        j += 1;
                    }
                    i = j;
                }
            }
            let text: String = chars[start..i].iter().collect();
            let v: f64 = text.parse().map_err(|_| ParseError {
                column: col,
                message: format!("'{text}' is not a number"),
            })?;
            if !v.is_finite() {
                return Err(ParseError {
                    column: col,
                    message: format!("'{text}' is not a finite number"),
                });
            }
            out.push((Tok::Num(v), col));
            continue;
        }
        if c.is_alphabetic() {
            let start = i;
            while i < chars.len() && chars[i].is_alphanumeric() {
                i += 1;
            }
            let word: String = chars[start..i].iter().collect();
            let tok = match word.as_str() {
                "s" => Tok::Var('s'),
                "z" => Tok::Var('z'),
                "exp" => Tok::Exp,
                _ => {
                    return Err(ParseError {
                        column: col,
                        message: format!(
                            "unknown name '{word}'; expected the variable s or z, a number, or exp(...)"
                        ),
                    });
                }
            };
            out.push((tok, col));
            continue;
        }
        let tok = match c {
            '+' => Tok::Plus,
            '-' | '\u{2212}' => Tok::Minus,
            '*' | '\u{00b7}' => Tok::Star,
            '/' => Tok::Slash,
            '^' => Tok::Caret,
            '(' => Tok::LParen,
            ')' => Tok::RParen,
            _ => {
                return Err(ParseError {
                    column: col,
                    message: format!(
                        "unexpected character '{c}'; expected a number, s, z, exp, + - * / ^ or parentheses"
                    ),
                });
            }
        };
        out.push((tok, col));
        i += 1;
    }
    out.push((Tok::End, chars.len() + 1));
    Ok(out)
}

/// A rational function with a delay, as built while parsing.
#[derive(Clone, Debug)]
struct Rat {
    num: Poly,
    den: Poly,
    /// seconds (s) or samples (z); may be negative while parsing
    delay: f64,
}

impl Rat {
    fn constant(v: f64) -> Rat {
        Rat {
            num: Poly::constant(v),
            den: Poly::constant(1.0),
            delay: 0.0,
        }
    }
}

struct Parser<'a> {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    depth: usize,
    limits: &'a ParseLimits,
    var: Option<(char, usize)>,
}

type PResult<T> = Result<T, ParseError>;

impl<'a> Parser<'a> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn col(&self) -> usize {
        self.toks[self.pos].1
    }

    fn bump(&mut self) -> (Tok, usize) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn err<T>(&self, col: usize, message: impl Into<String>) -> PResult<T> {
        Err(ParseError {
            column: col,
            message: message.into(),
        })
    }

    fn enter(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > self.limits.max_depth {
            return self.err(
                self.col(),
                format!("nesting deeper than {} levels", self.limits.max_depth),
            );
        }
        Ok(())
    }

    fn is_discrete(&self) -> bool {
        matches!(self.var, Some(('z', _)))
    }

    fn check_degree(&self, deg: usize, col: usize) -> PResult<()> {
        if deg > self.limits.max_degree {
            return self.err(
                col,
                format!(
                    "the expression reaches degree {deg}, above the limit of {}",
                    self.limits.max_degree
                ),
            );
        }
        Ok(())
    }

    /// Folds a discrete delay into the polynomials (z^-N -> 1/z^N), or fails for s.
    fn fold_delay(&self, r: Rat, col: usize) -> PResult<Rat> {
        if r.delay == 0.0 {
            return Ok(r);
        }
        if !self.is_discrete() {
            return self.err(
                col,
                "a delay exp(-θ*s) may only multiply the whole expression; terms with different delays cannot be added",
            );
        }
        let n = r.delay.abs() as usize;
        if r.delay > 0.0 {
            self.check_degree(r.den.degree() + n, col)?;
            Ok(Rat {
                num: r.num,
                den: r.den.shift(n),
                delay: 0.0,
            })
        } else {
            self.check_degree(r.num.degree() + n, col)?;
            Ok(Rat {
                num: r.num.shift(n),
                den: r.den,
                delay: 0.0,
            })
        }
    }

    fn add(&self, a: Rat, b: Rat, negate: bool, col: usize) -> PResult<Rat> {
        let b = if negate {
            Rat {
                num: b.num.scale(-1.0),
                ..b
            }
        } else {
            b
        };
        // z^-d with d the smaller delay factors out of the sum (it stays a delay, counted
        // against max_delay_samples); only the excess of the other term is folded into its
        // polynomials (and counts as order)
        let (a, b, delay) = if a.delay == b.delay {
            let d = a.delay;
            (a, b, d)
        } else {
            let d = a.delay.min(b.delay);
            let excess = |r: Rat| Rat {
                delay: r.delay - d,
                ..r
            };
            (
                self.fold_delay(excess(a), col)?,
                self.fold_delay(excess(b), col)?,
                d,
            )
        };
        if a.den == b.den {
            return Ok(Rat {
                num: a.num.add(&b.num),
                den: a.den,
                delay,
            });
        }
        self.check_degree(a.num.degree() + b.den.degree(), col)?;
        self.check_degree(b.num.degree() + a.den.degree(), col)?;
        self.check_degree(a.den.degree() + b.den.degree(), col)?;
        let num = a.num.mul(&b.den).add(&b.num.mul(&a.den));
        Ok(Rat {
            num,
            den: a.den.mul(&b.den),
            delay,
        })
    }

    fn mul(&self, a: Rat, b: Rat, col: usize) -> PResult<Rat> {
        self.check_degree(a.num.degree() + b.num.degree(), col)?;
        self.check_degree(a.den.degree() + b.den.degree(), col)?;
        Ok(Rat {
            num: a.num.mul(&b.num),
            den: a.den.mul(&b.den),
            delay: a.delay + b.delay,
        })
    }

    fn div(&self, a: Rat, b: Rat, col: usize) -> PResult<Rat> {
        if b.num.is_zero() {
            return self.err(col, "division by zero");
        }
        self.check_degree(a.num.degree() + b.den.degree(), col)?;
        self.check_degree(a.den.degree() + b.num.degree(), col)?;
        Ok(Rat {
            num: a.num.mul(&b.den),
            den: a.den.mul(&b.num),
            delay: a.delay - b.delay,
        })
    }

    fn sum(&mut self) -> PResult<Rat> {
        self.enter()?;
        let mut acc = self.product()?;
        loop {
            let col = self.col();
            match self.peek() {
                Tok::Plus => {
                    self.bump();
                    let rhs = self.product()?;
                    acc = self.add(acc, rhs, false, col)?;
                }
                Tok::Minus => {
                    self.bump();
                    let rhs = self.product()?;
                    acc = self.add(acc, rhs, true, col)?;
                }
                _ => break,
            }
        }
        self.depth -= 1;
        Ok(acc)
    }

    fn product(&mut self) -> PResult<Rat> {
        let mut acc = self.unary()?;
        loop {
            let col = self.col();
            match self.peek() {
                Tok::Star => {
                    self.bump();
                    let rhs = self.unary()?;
                    acc = self.mul(acc, rhs, col)?;
                }
                Tok::Slash => {
                    self.bump();
                    let rhs = self.unary()?;
                    acc = self.div(acc, rhs, col)?;
                }
                Tok::Var(_) | Tok::LParen | Tok::Exp => {
                    let rhs = self.power()?;
                    acc = self.mul(acc, rhs, col)?;
                }
                Tok::Num(_) => {
                    return self.err(col, "expected an operator (+ - * / ^) before this number");
                }
                _ => break,
            }
        }
        Ok(acc)
    }

    fn unary(&mut self) -> PResult<Rat> {
        match self.peek() {
            Tok::Minus => {
                self.bump();
                self.enter()?;
                let v = self.unary()?;
                self.depth -= 1;
                Ok(Rat {
                    num: v.num.scale(-1.0),
                    ..v
                })
            }
            Tok::Plus => {
                self.bump();
                self.enter()?;
                let v = self.unary()?;
                self.depth -= 1;
                Ok(v)
            }
            _ => self.power(),
        }
    }

    fn exponent(&mut self) -> PResult<(i64, usize)> {
        let col = self.col();
        let paren = if *self.peek() == Tok::LParen {
            self.bump();
            true
        } else {
            false
        };
        let mut sign = 1i64;
        match self.peek() {
            Tok::Minus => {
                self.bump();
                sign = -1;
            }
            Tok::Plus => {
                self.bump();
            }
            _ => {}
        }
        let ncol = self.col();
        let k = match self.bump() {
            (Tok::Num(v), _) => {
                if v.fract() != 0.0 {
                    return self.err(ncol, format!("the exponent must be an integer (got {v})"));
                }
                if v > 1e9 {
                    return self.err(ncol, format!("the exponent {v} is too large"));
                }
                v as i64
            }
            (t, c) => {
                return self.err(
                    c,
                    format!("expected an integer exponent, found {}", describe(&t)),
                );
            }
        };
        if paren {
            let c = self.col();
            match self.bump() {
                (Tok::RParen, _) => {}
                (t, _) => {
                    return self.err(
                        c,
                        format!("expected ')' after the exponent, found {}", describe(&t)),
                    );
                }
            }
        }
        Ok((sign * k, col))
    }

    fn power(&mut self) -> PResult<Rat> {
        let (base, pure_var) = self.primary()?;
        if *self.peek() != Tok::Caret {
            return Ok(base);
        }
        self.bump();
        let (k, col) = self.exponent()?;
        if *self.peek() == Tok::Caret {
            return self.err(self.col(), "chained powers need parentheses, e.g. (s^2)^3");
        }
        let n = k.unsigned_abs() as usize;
        // z^-N at product level: a delay of N samples
        if pure_var && k < 0 && self.is_discrete() {
            if n > self.limits.max_delay_samples {
                return self.err(
                    col,
                    format!(
                        "the delay z^-{n} exceeds the limit of {} samples",
                        self.limits.max_delay_samples
                    ),
                );
            }
            return Ok(Rat {
                num: Poly::constant(1.0),
                den: Poly::constant(1.0),
                delay: n as f64,
            });
        }
        if base.num.is_zero() && k < 0 {
            return self.err(col, "division by zero (0 to a negative power)");
        }
        self.check_degree(base.num.degree().saturating_mul(n), col)?;
        self.check_degree(base.den.degree().saturating_mul(n), col)?;
        if base.delay != 0.0 && !self.is_discrete() && n as f64 * base.delay.abs() > 1e12 {
            return self.err(col, "the delay power is too large");
        }
        let (num, den) = if k >= 0 {
            (base.num.pow(n), base.den.pow(n))
        } else {
            (base.den.pow(n), base.num.pow(n))
        };
        Ok(Rat {
            num,
            den,
            delay: base.delay * k as f64,
        })
    }

    fn see_var(&mut self, v: char, col: usize) -> PResult<()> {
        match self.var {
            None => {
                self.var = Some((v, col));
                Ok(())
            }
            Some((w, _)) if w == v => Ok(()),
            Some((w, wcol)) => self.err(
                col,
                format!(
                    "the expression mixes s and z: it uses '{w}' (column {wcol}) and '{v}'; use s for continuous or z for discrete systems"
                ),
            ),
        }
    }

    fn primary(&mut self) -> PResult<(Rat, bool)> {
        let col = self.col();
        match self.bump() {
            (Tok::Num(v), _) => Ok((Rat::constant(v), false)),
            (Tok::Var(v), _) => {
                self.see_var(v, col)?;
                Ok((
                    Rat {
                        num: Poly::x(),
                        den: Poly::constant(1.0),
                        delay: 0.0,
                    },
                    true,
                ))
            }
            (Tok::LParen, _) => {
                let inner = self.sum()?;
                let c = self.col();
                match self.bump() {
                    (Tok::RParen, _) => Ok((inner, false)),
                    (t, _) => self.err(
                        c,
                        format!(
                            "expected ')' to close the '(' at column {col}, found {}",
                            describe(&t)
                        ),
                    ),
                }
            }
            (Tok::Exp, _) => {
                let c = self.col();
                match self.bump() {
                    (Tok::LParen, _) => {}
                    (t, _) => {
                        return self
                            .err(c, format!("expected '(' after exp, found {}", describe(&t)));
                    }
                }
                let arg_col = self.col();
                let arg = self.sum()?;
                let c = self.col();
                match self.bump() {
                    (Tok::RParen, _) => {}
                    (t, _) => {
                        return self.err(
                            c,
                            format!("expected ')' to close exp(, found {}", describe(&t)),
                        );
                    }
                }
                self.exp_factor(arg, arg_col).map(|r| (r, false))
            }
            (t, _) => self.err(
                col,
                format!(
                    "expected a number, s, z, '(' or exp(, found {}",
                    describe(&t)
                ),
            ),
        }
    }

    /// `exp(arg)`: a delay `exp(-θ s)` or a constant `exp(c)`.
    fn exp_factor(&mut self, arg: Rat, col: usize) -> PResult<Rat> {
        if arg.delay != 0.0 || arg.den.degree() != 0 {
            return self.err(col, "exp() takes -θ*s with a number θ >= 0 (a pure delay)");
        }
        let d = arg.den.leading();
        match arg.num.degree() {
            0 => {
                let v = (arg.num.leading() / d).exp();
                if !v.is_finite() {
                    return self.err(col, "exp() of this constant overflows");
                }
                Ok(Rat::constant(v))
            }
            1 if arg.num.coeffs()[1] == 0.0 => {
                if self.is_discrete() {
                    return self.err(
                        col,
                        "exp(-θ*s) is a continuous delay; in z write a delay as z^-N",
                    );
                }
                let c = arg.num.leading() / d;
                if c > 0.0 {
                    return self.err(
                        col,
                        format!("exp({c}*s) is a prediction; a delay is exp(-θ*s) with θ >= 0"),
                    );
                }
                Ok(Rat {
                    num: Poly::constant(1.0),
                    den: Poly::constant(1.0),
                    delay: -c,
                })
            }
            _ => self.err(col, "exp() takes -θ*s with a number θ >= 0 (a pure delay)"),
        }
    }
}

/// Parses an expression (see the module documentation).
pub fn parse(src: &str, limits: &ParseLimits) -> Result<Parsed, ParseError> {
    let len = src.chars().count();
    if len > limits.max_len {
        return Err(ParseError {
            column: limits.max_len + 1,
            message: format!(
                "the expression is {len} characters long, above the limit of {}",
                limits.max_len
            ),
        });
    }
    let toks = lex(src)?;
    if toks.len() == 1 {
        return Err(ParseError {
            column: 1,
            message: "the expression is empty; expected e.g. 1/(s+1)".into(),
        });
    }
    let mut p = Parser {
        toks,
        pos: 0,
        depth: 0,
        limits,
        var: None,
    };
    let r = p.sum()?;
    if *p.peek() != Tok::End {
        let c = p.col();
        let t = p.peek().clone();
        return Err(ParseError {
            column: c,
            message: format!("expected an operator or the end, found {}", describe(&t)),
        });
    }
    if r.den.is_zero() {
        return Err(ParseError {
            column: 1,
            message: "the denominator is zero".into(),
        });
    }
    let var = p.var.map(|(v, _)| v);
    let mut r = r;
    if var == Some('z') {
        if r.delay < 0.0 {
            r = p.fold_delay(r, 1)?;
        }
        // common z^k of num and den first (they cancel, docs/CONVENTIONS.md §1), then
        // z^-N * z^k M(z): the explicit z factors left in num cancel against the delay
        let c = if r.num.is_zero() {
            0
        } else {
            r.num.trailing_zeros().min(r.den.trailing_zeros())
        };
        r.num.drop_trailing(c);
        r.den.drop_trailing(c);
        let mut k = r.num.trailing_zeros().min(r.delay as usize);
        if r.num.is_zero() {
            k = 0;
        }
        r.num.drop_trailing(k);
        r.delay -= k as f64;
    } else if r.delay < 0.0 {
        return Err(ParseError {
            column: 1,
            message: format!(
                "the delays add up to {} s; a delay must be >= 0",
                super::display::format_sig(r.delay, 6)
            ),
        });
    }
    Ok(Parsed {
        num: r.num,
        den: r.den,
        delay: r.delay,
        var,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Parsed {
        parse(s, &ParseLimits::default()).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    fn perr(s: &str) -> ParseError {
        parse(s, &ParseLimits::default()).unwrap_err()
    }

    #[test]
    fn lecture_examples() {
        let a = p("5*exp(-1.3*s)/(s+3)^2");
        assert_eq!(a.num.coeffs(), &[5.0]);
        assert_eq!(a.den.coeffs(), &[1.0, 6.0, 9.0]);
        assert_eq!(a.delay, 1.3);
        assert_eq!(a.var, Some('s'));
        let b = p("(1.5*z-1.2)/(z-1)");
        assert_eq!(b.num.coeffs(), &[1.5, -1.2]);
        assert_eq!(b.den.coeffs(), &[1.0, -1.0]);
        assert_eq!(b.var, Some('z'));
    }

    #[test]
    fn implicit_multiplication_and_powers() {
        assert_eq!(p("2s").num.coeffs(), &[2.0, 0.0]);
        assert_eq!(p("3(s+1)").num.coeffs(), &[3.0, 3.0]);
        assert_eq!(p("(s+1)(s+2)").num.coeffs(), &[1.0, 3.0, 2.0]);
        assert_eq!(p("0.07462 z").num.coeffs(), &[0.07462, 0.0]);
        assert_eq!(p("-s^2").num.coeffs(), &[-1.0, 0.0, 0.0]);
        assert_eq!(p("s^-2").den.coeffs(), &[1.0, 0.0, 0.0]);
        assert_eq!(p("1e-3 s").num.coeffs(), &[1e-3, 0.0]);
        assert_eq!(p("exp(-s*0.5)/(s+1)").delay, 0.5);
        assert_eq!(p("2exp(-0.5s)").delay, 0.5);
    }

    #[test]
    fn discrete_delays() {
        let d = p("z^(-10) * (0.07462 z - 0.09162) / (z^2 - 1.571 z + 0.7408)");
        assert_eq!(d.delay, 10.0);
        assert_eq!(d.num.coeffs(), &[0.07462, -0.09162]);
        assert_eq!(d.den.coeffs(), &[1.0, -1.571, 0.7408]);
        let e = p("0.5 z^-1 / (1 - 0.5 z^-1)");
        // z^-1 * 0.5 z / (z - 0.5): the leading delay cancels the z the folded sum brought
        assert_eq!(e.delay, 0.0);
        assert_eq!(e.num.coeffs(), &[0.5]);
        assert_eq!(e.den.coeffs(), &[1.0, -0.5]);
        let f = p("z^-1 * z");
        assert_eq!(f.delay, 0.0);
        assert_eq!(f.num.coeffs(), &[1.0]);
    }

    #[test]
    fn powers_that_factor_out_are_delay() {
        // order 2 and a delay of 65, within the degree limit of 64
        let want = (vec![0.2, 0.1], vec![1.0, -1.2, 0.35], 65.0);
        for src in [
            "z^(-66) * (0.2 + 0.1*z^(-1))/(1 - 1.2*z^(-1) + 0.35*z^(-2))",
            "(0.2*z^(-66) + 0.1*z^(-67))/(1 - 1.2*z^(-1) + 0.35*z^(-2))",
            "(0.1*z^-67 + 0.2*z^-66) / (1 - 1.2 z^-1 + 0.35 z^-2)",
        ] {
            let r = p(src);
            assert_eq!(
                (r.num.coeffs().to_vec(), r.den.coeffs().to_vec(), r.delay),
                want,
                "{src}"
            );
        }
        // long delays up to the delay limit, not the degree limit: z^-99999 (0.5 z + 0.25)/z
        let r = p("0.5*z^-99999 + 0.25*z^-100000");
        assert_eq!(
            (r.num.coeffs(), r.den.coeffs(), r.delay),
            (&[0.5, 0.25][..], &[1.0, 0.0][..], 99999.0)
        );
        // what does not factor out is order: 1 + z^-66 = (z^66 + 1)/z^66
        assert!(perr("1 + z^-66").message.contains("degree 66"));
        // different continuous delays still cannot be added
        assert!(perr("exp(-s) + exp(-2*s)").message.contains("delay"));
    }

    #[test]
    fn errors_name_the_column() {
        let e = perr("(s+1)/(s+2");
        assert_eq!(e.column, 11);
        assert!(e.message.contains("expected ')'"), "{}", e.message);
        assert!(perr("s+z").message.contains("mixes s and z"));
        assert!(perr("s^0.5").message.contains("integer"));
        assert!(perr("exp(2*s)").message.contains("prediction"));
        assert!(perr("exp(-s) + 1").message.contains("delay"));
        assert!(perr("x+1").message.contains("unknown name"));
        assert!(perr("").message.contains("empty"));
        assert!(perr("2 3").message.contains("operator"));
        assert!(perr("1/(s-s)").message.contains("division by zero"));
    }

    #[test]
    fn limits_are_enforced_before_work() {
        let deep = "(".repeat(100_000) + "s" + &")".repeat(100_000);
        let e = parse(
            &deep,
            &ParseLimits {
                max_len: 1_000_000,
                ..ParseLimits::default()
            },
        )
        .unwrap_err();
        assert!(e.message.contains("nesting"), "{}", e.message);
        assert!(perr("1/s^1000000").message.contains("limit"));
        assert!(perr("(s+1)^99999").message.contains("limit"));
        let long = "s+".repeat(6000) + "1";
        assert!(perr(&long).message.contains("characters"));
    }
}
