//! Analysis of one system (docs/CONVENTIONS.md §4b): poles, zeros, gain, DC gain, order, type,
//! stability, modes, partial fractions and the first samples of the inverse z-transform.
//!
//! * Boundary: a root within `1e-6 max(1,|p|)` of s = 0, the imaginary axis, the unit circle
//!   or z = 1 counts as on it. `stable`: every pole strictly inside; `marginal`: not stable,
//!   no pole outside, every boundary pole simple.
//! * `type` = (#poles - #zeros) at s = 0 (discrete z = 1), at least 0.
//! * Modes: continuous `s = p`, discrete `s = ln(z)/T` (principal branch);
//!   `natural_frequency = |s|`, `damping = -Re s/|s|` (None when s = 0),
//!   `time_constant = -1/Re s` (None when Re s = 0); a discrete pole at z = 0 has
//!   natural frequency None, damping 1, time constant 0. A pole on the boundary (above) is
//!   exactly on it here too: `Re s = 0`, and `s = 0` at s = 0 / z = 1, so `stable`,
//!   `marginal` and `modes` never disagree about a pole.
//! * Partial fractions: continuous `G = sum_p sum_{k<=m} r_{p,k}/(s-p)^k + direct(s)` with
//!   `direct` the polynomial quotient; discrete: the expansion of `G(z)/z` (the lecture
//!   notes' method: `G(z) = sum r z/(z-p)^k`). For a pole p of multiplicity m with
//!   `den = (x-p)^m D_rest`, `r_{p,k}` is the Taylor coefficient of order `m-k` of
//!   `R(x)/D_rest(x)` at p (R the remainder), computed by exact Taylor shifts and
//!   power-series division. Every power 1..m is listed (zero residues included).
//! * `impulse_samples`: the first n samples of the inverse z-transform by long division
//!   of `z^-N num(z)/den(z)` in powers of `z^-1` (discrete only).

use crate::core::interconnect::{BOUNDARY_TOL, pole_is_stable};
use crate::core::poly::Poly;
use crate::core::roots::{cluster_roots, sort_roots};
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

/// One mode (per pole).
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// The pole.
    pub pole: C64,
    /// `|s|` in rad/s.
    pub natural_frequency: Option<f64>,
    /// `-Re s/|s|`.
    pub damping: Option<f64>,
    /// `-1/Re s` in seconds.
    pub time_constant: Option<f64>,
}

/// One partial-fraction term `r / (x - p)^k`.
#[derive(Clone, Debug, PartialEq)]
pub struct PfTerm {
    /// The pole p.
    pub pole: C64,
    /// The power k >= 1.
    pub power: usize,
    /// The residue r.
    pub residue: C64,
}

/// A partial-fraction expansion.
#[derive(Clone, Debug, PartialEq)]
pub struct PartialFractions {
    /// Terms sorted by (re, im, power).
    pub terms: Vec<PfTerm>,
    /// Direct polynomial part (highest power first; empty when strictly proper).
    pub direct: Vec<f64>,
}

/// Everything `analyze` reports.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// Poles sorted by (re, im).
    pub poles: Vec<C64>,
    /// Zeros sorted by (re, im).
    pub zeros: Vec<C64>,
    /// zpk gain.
    pub gain: f64,
    /// DC gain, None when infinite.
    pub dc_gain: Option<f64>,
    /// deg den.
    pub order: usize,
    /// deg den - deg num.
    pub relative_order: i64,
    /// System type (integrators).
    pub system_type: usize,
    /// Every pole strictly stable.
    pub stable: bool,
    /// Marginally stable (see module docs).
    pub marginal: bool,
    /// One mode per pole, in the order of `poles`.
    pub modes: Vec<Mode>,
    /// Partial fractions.
    pub partial_fractions: PartialFractions,
    /// First samples of the impulse response (discrete only).
    pub impulse_samples: Option<Vec<f64>>,
}

/// A root on the stability boundary by the tolerance `1e-6 max(1, |p|)` (module docs).
pub(crate) fn on_boundary(p: C64, discrete: bool) -> bool {
    let tol = BOUNDARY_TOL * p.norm().max(1.0);
    if discrete {
        (p.norm() - 1.0).abs() <= tol
    } else {
        p.re.abs() <= tol
    }
}

pub(crate) fn at_dc_point(p: C64, discrete: bool) -> bool {
    let x = if discrete {
        C64::new(1.0, 0.0)
    } else {
        C64::new(0.0, 0.0)
    };
    (p - x).norm() <= BOUNDARY_TOL * p.norm().max(1.0)
}

/// Analyses a system (see the module documentation).
pub fn analyze(g: &Tf, n_samples: usize) -> Result<Analysis, CoreError> {
    let discrete = g.timebase().is_discrete();
    let mut poles = g.poles()?;
    let mut zeros = g.zeros()?;
    sort_roots(&mut poles);
    sort_roots(&mut zeros);
    let stable = poles.iter().all(|&p| pole_is_stable(p, discrete));
    let outside = poles
        .iter()
        .any(|&p| !pole_is_stable(p, discrete) && !on_boundary(p, discrete));
    let boundary: Vec<C64> = poles
        .iter()
        .copied()
        .filter(|&p| on_boundary(p, discrete))
        .collect();
    let boundary_simple = cluster_roots(&boundary, BOUNDARY_TOL)
        .iter()
        .all(|(_, m)| *m == 1);
    let marginal = !stable && !outside && boundary_simple;
    let pc = poles.iter().filter(|&&p| at_dc_point(p, discrete)).count();
    let zc = zeros.iter().filter(|&&z| at_dc_point(z, discrete)).count();
    let modes = poles.iter().map(|&p| mode(p, g.timebase())).collect();
    let partial_fractions = partial_fractions(g, &poles)?;
    if discrete {
        crate::core::budget::charge((n_samples * g.den().coeffs().len()) as u64)?;
    }
    let impulse_samples = discrete.then(|| impulse_samples(g, n_samples));
    Ok(Analysis {
        poles,
        zeros,
        gain: g.gain(),
        // infinite with a pole at the DC point by the boundary tolerance (not a huge
        // number from coefficients that sum to a residual)
        dc_gain: if pc > zc { None } else { g.dc_gain() },
        order: g.order(),
        relative_order: g.relative_degree(),
        system_type: pc.saturating_sub(zc),
        stable,
        marginal,
        modes,
        partial_fractions,
        impulse_samples,
    })
}

/// The mode of one pole (module documentation). A pole on the boundary by the tolerance of
/// `stable` / `marginal` (docs/CONVENTIONS.md §4b) is taken as exactly on it: `Re s = 0`
/// (time constant None, damping 0), and `s = 0` at s = 0 / z = 1 (natural frequency 0,
/// damping None), so that a residual of 1e-17 never shows as a time constant of 1e17.
pub fn mode(p: C64, tb: Timebase) -> Mode {
    let discrete = tb.is_discrete();
    if at_dc_point(p, discrete) {
        return Mode {
            pole: p,
            natural_frequency: Some(0.0),
            damping: None,
            time_constant: None,
        };
    }
    let s = match tb {
        Timebase::Continuous => p,
        Timebase::Discrete(t) => {
            if p.norm() == 0.0 {
                return Mode {
                    pole: p,
                    natural_frequency: None,
                    damping: Some(1.0),
                    time_constant: Some(0.0),
                };
            }
            // +0.0 imaginary part: z = -1 must give the principal branch i*pi, not -i*pi
            let z = C64::new(p.re, if p.im == 0.0 { 0.0 } else { p.im });
            z.ln() / t.get()
        }
    };
    // on the imaginary axis / unit circle: exactly Re s = 0 (0.0, never -0.0)
    let s = if on_boundary(p, discrete) {
        C64::new(0.0, s.im)
    } else {
        s
    };
    let wn = s.norm();
    let damping = (wn != 0.0).then(|| if s.re == 0.0 { 0.0 } else { -s.re / wn });
    let time_constant = (s.re != 0.0).then(|| -1.0 / s.re);
    Mode {
        pole: p,
        natural_frequency: Some(wn),
        damping,
        time_constant,
    }
}

/// The partial-fraction expansion of `g` (continuous: of G(s); discrete: of G(z)/z).
pub fn partial_fractions_of(g: &Tf) -> Result<PartialFractions, CoreError> {
    let mut poles = g.poles()?;
    sort_roots(&mut poles);
    partial_fractions(g, &poles)
}

fn partial_fractions(g: &Tf, poles_sorted: &[C64]) -> Result<PartialFractions, CoreError> {
    let (num, den, poles) = if g.timebase().is_discrete() {
        // G(z)/z
        let mut num = g.num().clone();
        let mut poles = poles_sorted.to_vec();
        let den = if num.trailing_zeros() > 0 {
            num.drop_trailing(1);
            g.den().clone()
        } else {
            poles.push(C64::new(0.0, 0.0));
            g.den().shift(1)
        };
        (num, den, poles)
    } else {
        (g.num().clone(), g.den().clone(), poles_sorted.to_vec())
    };
    let (q, r) = if num.degree() >= den.degree() && !num.is_zero() {
        num.div_rem(&den)
    } else {
        (Poly::zero(), num)
    };
    let direct = if q.is_zero() {
        Vec::new()
    } else {
        q.into_coeffs()
    };
    let clusters = cluster_roots(&poles, BOUNDARY_TOL);
    let mut terms = Vec::new();
    for (i, &(p, m)) in clusters.iter().enumerate() {
        // Taylor series of D_rest at p to order m-1: prod over other clusters of (p - p_j + h)^{m_j}
        let mut drest = vec![C64::new(1.0, 0.0); 1];
        drest.resize(m, C64::new(0.0, 0.0));
        for (j, &(pj, mj)) in clusters.iter().enumerate() {
            if i == j {
                continue;
            }
            let a = p - pj;
            for _ in 0..mj {
                // multiply by (a + h), truncated to m terms
                for k in (0..m).rev() {
                    let lower = if k > 0 {
                        drest[k - 1]
                    } else {
                        C64::new(0.0, 0.0)
                    };
                    drest[k] = drest[k] * a + lower;
                }
            }
        }
        let rt = r.taylor_at(p);
        let mut t = vec![C64::new(0.0, 0.0); m];
        for k in 0..m {
            let mut acc = rt.get(k).copied().unwrap_or(C64::new(0.0, 0.0));
            for j in 1..=k {
                acc -= drest[j] * t[k - j];
            }
            t[k] = acc / drest[0];
        }
        for k in 1..=m {
            terms.push(PfTerm {
                pole: p,
                power: k,
                residue: t[m - k],
            });
        }
    }
    terms.sort_by(|a, b| {
        a.pole
            .re
            .total_cmp(&b.pole.re)
            .then(a.pole.im.total_cmp(&b.pole.im))
            .then(a.power.cmp(&b.power))
    });
    if terms
        .iter()
        .any(|t| !t.residue.re.is_finite() || !t.residue.im.is_finite())
    {
        return Err(CoreError::not_computable(
            "the partial-fraction residues overflow",
        ));
    }
    Ok(PartialFractions { terms, direct })
}

/// First `n` samples of the inverse z-transform of a discrete system by long division.
pub fn impulse_samples(g: &Tf, n: usize) -> Vec<f64> {
    let den = g.den().coeffs();
    let num = g.num().coeffs();
    let lag = g.delay_samples() + (den.len() - num.len().min(den.len()));
    let mut y = vec![0.0; n];
    // num/den in powers of z^-1: sum_i num_i z^-(lag + i) / sum_i den_i z^-i
    for k in 0..n {
        let mut acc = if k >= lag && k - lag < num.len() {
            num[k - lag]
        } else {
            0.0
        };
        for i in 1..den.len().min(k + 1) {
            acc -= den[i] * y[k - i];
        }
        y[k] = acc / den[0];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::system::SampleTime;

    #[test]
    fn modes_agree_with_the_boundary_tolerance() {
        // continuous poles on both sides of the tolerance 1e-6 max(1, |p|)
        let c = Timebase::Continuous;
        let d = Timebase::Discrete(SampleTime::new(0.5).unwrap());
        let cases: Vec<(C64, Timebase)> = vec![
            (C64::new(1e-17, 0.0), c),
            (C64::new(-4.7e-17, 0.0), c),
            (C64::new(-5e-18, 2.0), c),
            (C64::new(3e-7, -40.0), c),
            (C64::new(-3e-5, 40.0), c),
            (C64::new(2e-6, 0.0), c),
            (C64::new(-0.25, 1.0), c),
            (C64::new(1.0 + 1e-12, 0.0), d),
            (C64::new(1.0 - 3e-7, 0.0), d),
            (C64::from_polar(1.0 + 5e-7, 0.8), d),
            (C64::from_polar(1.0 - 2e-6, 0.8), d),
            (C64::new(-1.0, 0.0), d),
            (C64::new(0.5, 0.0), d),
        ];
        for (p, tb) in cases {
            let disc = tb.is_discrete();
            let m = mode(p, tb);
            let boundary = on_boundary(p, disc);
            assert_eq!(m.time_constant.is_none(), boundary, "{p} {m:?}");
            assert_eq!(m.damping.is_none(), at_dc_point(p, disc), "{p} {m:?}");
            if at_dc_point(p, disc) {
                assert_eq!(m.natural_frequency, Some(0.0), "{p}");
            } else if boundary {
                assert_eq!(m.damping, Some(0.0), "{p} {m:?}");
                // |s| = |Im s|: |w| (continuous) or |arg z|/T (discrete)
                let w = if disc {
                    p.arg().abs() / 0.5
                } else {
                    p.im.abs()
                };
                assert!(
                    (m.natural_frequency.unwrap() - w).abs() <= 1e-12 * w,
                    "{p} {m:?}"
                );
            } else {
                // off the boundary: the sign of the time constant is stability
                let tc = m.time_constant.unwrap();
                assert_eq!(tc > 0.0, pole_is_stable(p, disc), "{p} {m:?}");
            }
        }
    }

    #[test]
    fn seed_example_discrete() {
        let tb = Timebase::Discrete(SampleTime::new(1.0).unwrap());
        let g = Tf::new(
            Poly::new(vec![1.0, 0.0]),
            Poly::new(vec![1.0, 3.0, 2.0]),
            tb,
            0.0,
        )
        .unwrap();
        let a = analyze(&g, 5).unwrap();
        assert_eq!(a.impulse_samples.unwrap(), vec![0.0, 1.0, -3.0, 7.0, -15.0]);
        assert!(!a.stable && !a.marginal);
        let pf = &a.partial_fractions.terms;
        assert_eq!(pf.len(), 2);
        assert!((pf[0].residue.re + 1.0).abs() < 1e-14 && (pf[1].residue.re - 1.0).abs() < 1e-14);
    }

    #[test]
    fn double_integrator_residues() {
        // -4.875 (s+1.8125)/(s^2 (s+1.96875))
        let g = Tf::new(
            Poly::new(vec![-4.875, -4.875 * 1.8125]),
            Poly::new(vec![1.0, 1.96875, 0.0, 0.0]),
            Timebase::Continuous,
            0.0,
        )
        .unwrap();
        let a = analyze(&g, 0).unwrap();
        assert_eq!(a.system_type, 2);
        let t = &a.partial_fractions.terms;
        // residue of 1/s^2: -4.875*1.8125/1.96875
        let want = -4.875 * 1.8125 / 1.96875;
        let s2 = t.iter().find(|x| x.power == 2).unwrap();
        assert!((s2.residue.re - want).abs() < 1e-13);
    }

    #[test]
    fn modes_of_discrete_poles() {
        let m = mode(
            C64::new(-1.0, 0.0),
            Timebase::Discrete(SampleTime::new(1.0).unwrap()),
        );
        assert!((m.natural_frequency.unwrap() - std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(m.time_constant, None);
        let z0 = mode(
            C64::new(0.0, 0.0),
            Timebase::Discrete(SampleTime::new(1.0).unwrap()),
        );
        assert_eq!(
            (z0.natural_frequency, z0.damping, z0.time_constant),
            (None, Some(1.0), Some(0.0))
        );
    }
}
