//! Comparison of two systems — a reference and a candidate (typically a student's answer) —
//! with a diagnosis: are they the same transfer function up to rounding, and if not, how do
//! they differ.
//!
//! Both systems are first reduced ([`reduce`]): with a cancellation tolerance, every zero
//! within `tol max(1, |p|)` of a pole cancels ([`minreal`]); a discrete delay `z^-N` and the
//! poles and zeros at `z = 0` are then counted together as the net delay
//! `N + #poles at 0 - #zeros at 0` samples (so `z^-1 N(z)/D(z)` and `N(z)/(z D(z))` are the
//! same answer; a root within [`ORIGIN_TOL`] of 0 counts as at 0), and the remaining
//! roots are the *dynamic* poles and zeros. Continuous
//! systems keep every root (an integrator is dynamics) and their delay in seconds.
//!
//! The comparison, in this order (each difference is one [`Finding`]):
//!
//! * timebase (continuous / discrete): if they differ nothing else is compared;
//! * sample time: `|T_c - T_r| <= max(rel, 1e-12) T_r`;
//! * delay: discrete net delays equal (whole samples); continuous
//!   `|tau_c - tau_r| <= max(rel tau_r, 1e-12 max(1, tau_r))`;
//! * order: the number of dynamic poles;
//! * properness: the candidate improper (numerator degree above the denominator's, delays
//!   folded) while the reference is proper;
//! * gain (unless `up_to_gain`): the zpk gain `k` (leading numerator coefficient over a
//!   monic denominator) within `|k_c - k_r| <= abs + rel |k_r|`;
//! * poles and zeros: they match when the candidate's dynamic polynomial has the
//!   reference's coefficients rounded (both with leading coefficient 1,
//!   `|q_k - p_k| <= abs + rel |p_k|`, [`coefficients_close`]: an expanded answer), or when
//!   its roots are the reference's roots rounded (a factored answer): the candidate's
//!   roots are assigned to the reference's by an optimal assignment ([`assignment`], the
//!   Hungarian method) minimising the sum of distances, and each root must lie within
//!   `abs + rel |p|` of its partner — except that reference roots closer together than
//!   `2 sqrt(rel) |p|` form a group, compared through the coefficients of the monic product
//!   of its roots: rounded coefficients move an m-fold root by about `rel^(1/m)`, far more
//!   than `rel |p|`, while the product's coefficients move by `rel` only. Each unmatched
//!   pair is reported with its distance and its componentwise backward error
//!   `|P(q)| / sum_k |c_k| |q|^k` as a root of the reference polynomial
//!   ([`backward_error`]).
//!
//! `equivalent` is true when there is no finding. Independently of the verdict, the largest
//! relative difference of the frequency responses ([`response_difference`]) over a log
//! grid covering the poles and zeros of both (discrete: up to the reference's Nyquist
//! frequency `pi/T`) is reported as one closeness figure.

use crate::core::freqresp::{auto_grid, log_grid};
use crate::core::interconnect::minreal;
use crate::core::poly::{Poly, monic_from_roots};
use crate::core::roots::single_linkage;
use crate::core::system::display::format_sig;
use crate::core::system::{Tf, Timebase};
use crate::core::{C64, CoreError};

/// Default relative tolerance of a comparison: a rounding to about 4 significant digits.
pub const DEFAULT_REL: f64 = 1e-3;

/// Default cancellation tolerance: a zero within `1e-6 max(1, |p|)` of a pole cancels it.
pub const DEFAULT_CANCEL_TOLERANCE: f64 = 1e-6;

/// Points of the frequency grid of [`response_difference`].
pub const GRID_POINTS: usize = 128;

/// Below this fraction of the reference's median magnitude on the grid, differences are
/// measured relative to that floor instead of the local magnitude (-60 dB), so that a zero
/// on the frequency axis (e.g. at z = -1) does not make the figure infinite.
pub const RESPONSE_FLOOR: f64 = 1e-3;

/// Options of [`compare`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompareOptions {
    /// Relative tolerance (>= 0).
    pub rel: f64,
    /// Absolute tolerance of the gain and of root distances (>= 0).
    pub abs: f64,
    /// Cancellation tolerance of the minimal realisations (`None`: no cancellation).
    pub cancel_tolerance: Option<f64>,
    /// Compare up to a constant gain (no `gain_differs` finding; the frequency responses
    /// are compared after scaling the candidate to the reference's gain).
    pub up_to_gain: bool,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            rel: DEFAULT_REL,
            abs: 0.0,
            cancel_tolerance: Some(DEFAULT_CANCEL_TOLERANCE),
            up_to_gain: false,
        }
    }
}

/// What a finding is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FindingCode {
    /// One system is continuous, the other discrete.
    TimebaseDiffers,
    /// Both discrete, with different sample times.
    SampleTimeDiffers,
    /// Different delays (discrete: samples, poles at z = 0 included; continuous: seconds).
    DelayDiffers,
    /// Different numbers of (dynamic) poles after cancellation.
    OrderDiffers,
    /// Different zpk gains.
    GainDiffers,
    /// Some poles unmatched or too far apart.
    PolesDiffer,
    /// Some zeros unmatched or too far apart.
    ZerosDiffer,
    /// The candidate is improper (not causal) while the reference is proper.
    NotProper,
}

impl FindingCode {
    /// The machine code.
    pub fn code(self) -> &'static str {
        match self {
            FindingCode::TimebaseDiffers => "timebase_differs",
            FindingCode::SampleTimeDiffers => "sample_time_differs",
            FindingCode::DelayDiffers => "delay_differs",
            FindingCode::OrderDiffers => "order_differs",
            FindingCode::GainDiffers => "gain_differs",
            FindingCode::PolesDiffer => "poles_differ",
            FindingCode::ZerosDiffer => "zeros_differ",
            FindingCode::NotProper => "not_proper",
        }
    }
}

/// One pair of the root assignment that does not match (or a root without a partner).
#[derive(Clone, Debug, PartialEq)]
pub struct RootMatch {
    /// The reference's root (None: an extra root of the candidate).
    pub reference: Option<C64>,
    /// The candidate's root (None: a root of the reference the candidate lacks).
    pub candidate: Option<C64>,
    /// `|candidate - reference|` when both are present.
    pub distance: Option<f64>,
    /// The candidate root's componentwise backward error as a root of the reference
    /// polynomial ([`backward_error`]), when both are present.
    pub backward_error: Option<f64>,
}

/// One difference between the systems.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// What it is about.
    pub code: FindingCode,
    /// A sentence for a human.
    pub message: String,
    /// The reference's value (sample time, delay, order, gain), when a number.
    pub reference: Option<f64>,
    /// The candidate's value, when a number.
    pub candidate: Option<f64>,
    /// `candidate - reference` (delay: samples or seconds; order; sample time).
    pub difference: Option<f64>,
    /// `candidate / reference` (gain; sample time).
    pub ratio: Option<f64>,
    /// The root pairs that do not match (poles / zeros findings).
    pub roots: Vec<RootMatch>,
}

/// The largest relative difference of the frequency responses on a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResponseDifference {
    /// `max_w |G_c - G_r| / max(|G_r|, RESPONSE_FLOOR median_w |G_r|)`.
    pub max_relative: f64,
    /// The frequency (rad/s) where it occurs.
    pub frequency: f64,
    /// Lowest grid frequency (rad/s).
    pub w_min: f64,
    /// Highest grid frequency (rad/s).
    pub w_max: f64,
    /// Number of grid points.
    pub points: usize,
}

/// The outcome of [`compare`].
#[derive(Clone, Debug)]
pub struct Comparison {
    /// No finding.
    pub equivalent: bool,
    /// Every difference found, in the order of the module documentation.
    pub findings: Vec<Finding>,
    /// The reference after cancellation (delay as given).
    pub reference: Tf,
    /// The candidate after cancellation (delay as given).
    pub candidate: Tf,
    /// `k_c / k_r` (None when the reference's gain is 0).
    pub gain_ratio: Option<f64>,
    /// The frequency-response closeness (None when the timebases differ or the
    /// reference is zero on the whole grid).
    pub response: Option<ResponseDifference>,
}

/// A system reduced for comparison (see the module documentation).
#[derive(Clone, Debug)]
pub struct Reduced {
    /// After cancellation, delay as given.
    pub tf: Tf,
    /// Dynamic poles (discrete: those not exactly at z = 0).
    pub poles: Vec<C64>,
    /// Dynamic zeros.
    pub zeros: Vec<C64>,
    /// The monic polynomial of the dynamic poles.
    pub den: Poly,
    /// The numerator without its zeros at z = 0 (discrete).
    pub num: Poly,
    /// Continuous: seconds. Discrete: `N + #poles at 0 - #zeros at 0` samples.
    pub delay: f64,
    /// Numerator degree minus denominator degree with delays folded (> 0: improper).
    pub excess_degree: i64,
}

/// A discrete root within this distance of z = 0 counts as at the origin: a mode `e^{pT}`
/// that small dies within one sample (|pT| > 20), and a conversion (state space, a
/// substitution) leaves a true root at 0 there only to rounding.
pub const ORIGIN_TOL: f64 = 1e-9;

fn at_origin(z: &C64) -> bool {
    z.norm() <= ORIGIN_TOL
}

/// `p` without its roots at the origin (`origin`): the exact trailing zeros dropped, then
/// the quotient by the product of the other near-origin roots.
fn deflate(p: &Poly, origin: &[C64]) -> Poly {
    let exact = origin.iter().filter(|z| z.norm() == 0.0).count();
    let mut q = p.clone();
    q.drop_trailing(q.trailing_zeros().min(exact));
    let rest: Vec<C64> = origin.iter().copied().filter(|z| z.norm() != 0.0).collect();
    if rest.is_empty() {
        q
    } else {
        q.div_rem(&Poly::from_roots(&rest)).0
    }
}

/// Reduces a system for comparison: cancellation within `cancel_tolerance` (none when
/// `None`), then (discrete) the delay and the roots at z = 0 counted as one net delay.
pub fn reduce(x: &Tf, cancel_tolerance: Option<f64>) -> Result<Reduced, CoreError> {
    let tf = match cancel_tolerance {
        Some(tol) if !x.num().is_zero() => {
            let m = minreal(x, tol)?;
            // nothing cancelled: keep the given coefficients (minreal rebuilds them from
            // the roots, which perturbs the small ones of ill-conditioned polynomials)
            if m.den().degree() == x.den().degree() {
                x.clone()
            } else {
                m
            }
        }
        _ => x.clone(),
    };
    let poles = tf.poles()?;
    let zeros = tf.zeros()?;
    let discrete = tf.timebase().is_discrete();
    if !discrete {
        let excess = if tf.num().is_zero() {
            0
        } else {
            tf.num().degree() as i64 - tf.den().degree() as i64
        };
        return Ok(Reduced {
            poles,
            zeros,
            den: tf.den().clone(),
            num: tf.num().clone(),
            delay: tf.delay(),
            excess_degree: excess,
            tf,
        });
    }
    let n = tf.delay_samples() as i64;
    let (op, dyn_poles): (Vec<C64>, Vec<C64>) = poles.into_iter().partition(at_origin);
    let (oz, dyn_zeros): (Vec<C64>, Vec<C64>) = zeros.into_iter().partition(at_origin);
    let (origin_poles, origin_zeros) = (op.len(), oz.len());
    let den = deflate(tf.den(), &op);
    let num = if tf.num().is_zero() {
        tf.num().clone()
    } else {
        deflate(tf.num(), &oz)
    };
    let excess = if tf.num().is_zero() {
        0
    } else {
        tf.num().degree() as i64 - tf.den().degree() as i64 - n
    };
    Ok(Reduced {
        poles: dyn_poles,
        zeros: dyn_zeros,
        den,
        num,
        delay: (n + origin_poles as i64 - origin_zeros as i64) as f64,
        excess_degree: excess,
        tf,
    })
}

/// The optimal assignment of a rectangular cost matrix (`cost[i][j]`; entries beyond
/// ±1e300 or NaN are taken as 1e300):
/// for each row its column, or `None` when there are more rows than columns and the row is
/// left out; the sum of the chosen costs is minimal (Hungarian method with potentials,
/// O(n^2 m)).
pub fn assignment(cost: &[Vec<f64>]) -> Vec<Option<usize>> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return vec![None; n];
    }
    // a cost that is not finite (an overflowing distance) would stall the search: clamp it
    if cost.iter().flatten().any(|c| c.is_nan() || c.abs() > 1e300) {
        let clamped: Vec<Vec<f64>> = cost
            .iter()
            .map(|r| {
                r.iter()
                    .map(|&c| {
                        if c.is_nan() {
                            1e300
                        } else {
                            c.clamp(-1e300, 1e300)
                        }
                    })
                    .collect()
            })
            .collect();
        return assignment(&clamped);
    }
    if n > m {
        // solve the transpose and invert it
        let t: Vec<Vec<f64>> = (0..m)
            .map(|j| (0..n).map(|i| cost[i][j]).collect())
            .collect();
        let cols = assignment(&t);
        let mut out = vec![None; n];
        for (j, i) in cols.into_iter().enumerate() {
            if let Some(i) = i {
                out[i] = Some(j);
            }
        }
        return out;
    }
    // n <= m; 1-based potentials u (rows), v (columns); p[j] = row assigned to column j
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = Some(j - 1);
        }
    }
    out
}

/// Pairs the roots `b` with the roots `a` by an optimal assignment of distances: for each
/// root of `a`, the index of its partner in `b` (None when `b` has fewer roots).
pub fn match_roots(a: &[C64], b: &[C64]) -> Vec<Option<usize>> {
    let cost: Vec<Vec<f64>> = a
        .iter()
        .map(|x| b.iter().map(|y| (x - y).norm()).collect())
        .collect();
    if b.is_empty() {
        return vec![None; a.len()];
    }
    assignment(&cost)
}

/// The componentwise relative backward error of `q` as a root of `p`:
/// `|p(q)| / sum_k |c_k| |q|^k`, the smallest `e` such that `q` is an exact root of a
/// polynomial whose coefficients differ from `p`'s by at most `e |c_k|` each (0 when `q` is
/// an exact root).
pub fn backward_error(p: &Poly, q: C64) -> f64 {
    let v = p.eval_c(q).norm();
    if v == 0.0 {
        return 0.0;
    }
    let bound = p.abs_horner_bound(q.norm());
    if bound == 0.0 {
        f64::INFINITY
    } else {
        v / bound
    }
}

/// Whether the coefficients of `q` are those of `p` rounded: same degree and, both scaled to
/// a leading coefficient of 1, `|q_k - p_k| <= abs + rel |p_k|` for every k (plus a few ulps).
pub fn coefficients_close(p: &Poly, q: &Poly, rel: f64, abs: f64) -> bool {
    if p.degree() != q.degree() || p.is_zero() || q.is_zero() {
        return p.degree() == q.degree() && p.is_zero() == q.is_zero();
    }
    let (lp, lq) = (p.leading(), q.leading());
    p.coeffs().iter().zip(q.coeffs()).all(|(&a, &b)| {
        let (a, b) = (a / lp, b / lq);
        (a - b).abs() <= abs + rel * a.abs() + 8.0 * f64::EPSILON * a.abs().max(b.abs())
    })
}

/// Groups of reference roots that a rounding at `rel` cannot tell apart: single linkage
/// with `|p_i - p_j| <= 2 sqrt(rel) max(|p_i|, |p_j|)` (a perturbation `rel` of the
/// coefficients moves an m-fold root by about `rel^(1/m)`). Returns a group label per root.
fn root_groups(roots: &[C64], rel: f64) -> Vec<usize> {
    let reach = 2.0 * rel.sqrt();
    single_linkage(roots, |a, b| {
        (a - b).norm() <= reach * a.norm().max(b.norm())
    })
}

/// The pairs of an optimal assignment of `cand` (roots of `q`) to `reference` (roots of
/// `p`) that do not match, and the roots left without a partner (module rules): none when
/// the coefficients of `q` are those of `p` rounded ([`coefficients_close`]); otherwise each
/// group of reference roots ([`root_groups`]) must match its assigned candidate roots through
/// the coefficients of their monic products, `|g_c,k - g_r,k| <= abs + rel |g_r,k|` (for a
/// single root: `|q - p| <= abs + rel |p|`).
fn root_mismatches(
    p: &Poly,
    q: &Poly,
    reference: &[C64],
    cand: &[C64],
    o: &CompareOptions,
) -> Vec<RootMatch> {
    if reference.len() == cand.len() && coefficients_close(p, q, o.rel, o.abs) {
        return Vec::new();
    }
    let pairs = match_roots(reference, cand);
    let labels = root_groups(reference, o.rel);
    let mut out = Vec::new();
    let mut used = vec![false; cand.len()];
    let pair_out = |i: usize, j: usize| {
        let d = (cand[j] - reference[i]).norm();
        RootMatch {
            reference: Some(reference[i]),
            candidate: Some(cand[j]),
            distance: Some(d),
            backward_error: Some(backward_error(p, cand[j])),
        }
    };
    let mut seen = Vec::new();
    for i in 0..reference.len() {
        let g = labels[i];
        if seen.contains(&g) {
            continue;
        }
        seen.push(g);
        let members: Vec<usize> = (0..reference.len()).filter(|&k| labels[k] == g).collect();
        let matched: Vec<(usize, usize)> = members
            .iter()
            .filter_map(|&k| pairs[k].map(|j| (k, j)))
            .collect();
        for &(_, j) in &matched {
            used[j] = true;
        }
        for &k in &members {
            if pairs[k].is_none() {
                out.push(RootMatch {
                    reference: Some(reference[k]),
                    candidate: None,
                    distance: None,
                    backward_error: None,
                });
            }
        }
        let gr = monic_from_roots(
            &matched
                .iter()
                .map(|&(k, _)| reference[k])
                .collect::<Vec<_>>(),
        );
        let gc = monic_from_roots(&matched.iter().map(|&(_, j)| cand[j]).collect::<Vec<_>>());
        let ok = gr.iter().zip(&gc).all(|(a, b)| {
            (b - a).norm() <= o.abs + o.rel * a.norm() + 8.0 * f64::EPSILON * a.norm().max(b.norm())
        });
        if !ok {
            let far: Vec<&(usize, usize)> = matched
                .iter()
                .filter(|&&(k, j)| {
                    (cand[j] - reference[k]).norm() > o.abs + o.rel * reference[k].norm()
                })
                .collect();
            let report: Vec<&(usize, usize)> = if far.is_empty() {
                matched.iter().collect()
            } else {
                far
            };
            out.extend(report.into_iter().map(|&(k, j)| pair_out(k, j)));
        }
    }
    for (j, z) in cand.iter().enumerate() {
        if !used[j] {
            out.push(RootMatch {
                reference: None,
                candidate: Some(*z),
                distance: None,
                backward_error: None,
            });
        }
    }
    // conjugate pairs: report the upper member of each pair once
    out.retain(|m| {
        let im = m.reference.or(m.candidate).map_or(0.0, |z| z.im);
        im >= 0.0
    });
    out
}

/// A complex number as short text: `0.5`, `-1+2j`.
pub fn format_complex(z: C64) -> String {
    if z.im == 0.0 {
        return format_sig(z.re, 5);
    }
    let im = format_sig(z.im.abs(), 5);
    if z.re == 0.0 {
        return format!("{}{im}j", if z.im < 0.0 { "-" } else { "" });
    }
    format!(
        "{}{}{im}j",
        format_sig(z.re, 5),
        if z.im < 0.0 { "-" } else { "+" }
    )
}

fn pm(z: C64) -> String {
    if z.im == 0.0 {
        format_complex(z)
    } else {
        format!("{} ± {}j", format_sig(z.re, 5), format_sig(z.im.abs(), 5))
    }
}

fn roots_sentence(what: &str, list: &[RootMatch]) -> String {
    let parts: Vec<String> = list
        .iter()
        .map(|m| match (m.reference, m.candidate) {
            (Some(r), Some(c)) => format!(
                "the reference's {what} {} is matched by the answer's {} (distance {})",
                pm(r),
                pm(c),
                format_sig(m.distance.unwrap_or(f64::NAN), 3)
            ),
            (Some(r), None) => format!("the reference's {what} {} is missing", pm(r)),
            (None, Some(c)) => format!("the answer's {what} {} is extra", pm(c)),
            (None, None) => String::new(),
        })
        .collect();
    parts.join("; ")
}

fn samples(n: f64) -> String {
    let k = n.abs();
    if k == 1.0 {
        "1 sample".into()
    } else {
        format!("{k} samples")
    }
}

/// Compares `candidate` with `reference` (see the module documentation): each aspect (timebase,
/// sample time, delay, order, properness, gain, poles, zeros) is checked by its own
/// `*_finding` function, which detects the difference and then words it.
pub fn compare(
    reference: &Tf,
    candidate: &Tf,
    o: &CompareOptions,
) -> Result<Comparison, CoreError> {
    let r = reduce(reference, o.cancel_tolerance)?;
    let c = reduce(candidate, o.cancel_tolerance)?;
    let (kr, kc) = (r.tf.gain(), c.tf.gain());
    let gain_ratio = (kr != 0.0).then(|| kc / kr).filter(|x| x.is_finite());
    let (tr, tc) = (reference.timebase(), candidate.timebase());
    if let Some(f) = timebase_finding(tr, tc) {
        // nothing else is comparable across timebases
        return Ok(Comparison {
            equivalent: false,
            findings: vec![f],
            reference: r.tf,
            candidate: c.tf,
            gain_ratio,
            response: None,
        });
    }
    let pair = Pair {
        r: &r,
        c: &c,
        discrete: tr.is_discrete(),
        // the zero system has no delay, order or roots to compare: only its gain
        dynamics: !(r.tf.num().is_zero() || c.tf.num().is_zero()),
        o,
    };
    let mut findings: Vec<Finding> = [
        sample_time_finding(tr, tc, o),
        delay_finding(&pair),
        order_finding(&pair),
        properness_finding(&pair),
        gain_finding(kr, kc, gain_ratio, o),
    ]
    .into_iter()
    .flatten()
    .collect();
    findings.extend(root_findings(&pair));
    let scale = if o.up_to_gain {
        gain_ratio.filter(|q| *q != 0.0).map_or(1.0, |q| 1.0 / q)
    } else {
        1.0
    };
    let response = response_difference(&r.tf, &c.tf, scale, GRID_POINTS)?;
    Ok(Comparison {
        equivalent: findings.is_empty(),
        findings,
        reference: r.tf,
        candidate: c.tf,
        gain_ratio,
        response,
    })
}

/// Relative difference below which two sample times or delays are the same whatever the
/// options say (and a gain ratio is exactly −1): a few thousand ulps, the rounding of a value
/// computed as 1/f or as a sum of steps.
const SAME_VALUE_REL: f64 = 1e-12;

/// The reduced reference and candidate of one comparison, and what applies to both.
struct Pair<'a> {
    r: &'a Reduced,
    c: &'a Reduced,
    discrete: bool,
    /// Neither is the zero system.
    dynamics: bool,
    o: &'a CompareOptions,
}

/// A finding about one number (reference, candidate, their difference and ratio).
fn scalar_finding(
    code: FindingCode,
    message: String,
    reference: f64,
    candidate: f64,
    ratio: Option<f64>,
) -> Finding {
    Finding {
        code,
        message,
        reference: Some(reference),
        candidate: Some(candidate),
        difference: Some(candidate - reference),
        ratio,
        roots: Vec::new(),
    }
}

/// A finding with a message only (and optionally the difference).
fn plain_finding(code: FindingCode, message: String, difference: Option<f64>) -> Finding {
    Finding {
        code,
        message,
        reference: None,
        candidate: None,
        difference,
        ratio: None,
        roots: Vec::new(),
    }
}

/// One continuous and one discrete system.
fn timebase_finding(tr: Timebase, tc: Timebase) -> Option<Finding> {
    if tr.is_discrete() == tc.is_discrete() {
        return None;
    }
    let name = |t: Timebase| match t.ts() {
        Some(ts) => format!("discrete (ts = {} s)", format_sig(ts, 6)),
        None => "continuous".to_string(),
    };
    Some(plain_finding(
        FindingCode::TimebaseDiffers,
        format!(
            "the reference is {} but the answer is {}",
            name(tr),
            name(tc)
        ),
        None,
    ))
}

/// Sample times that differ by more than the relative tolerance.
fn sample_time_finding(tr: Timebase, tc: Timebase, o: &CompareOptions) -> Option<Finding> {
    let (a, b) = (tr.ts()?, tc.ts()?);
    if (b - a).abs() <= o.rel.max(SAME_VALUE_REL) * a {
        return None;
    }
    Some(scalar_finding(
        FindingCode::SampleTimeDiffers,
        format!(
            "the answer's sample time is {} s, the reference's {} s",
            format_sig(b, 6),
            format_sig(a, 6)
        ),
        a,
        b,
        Some(b / a),
    ))
}

/// Delays that differ: by any sample (discrete), beyond the tolerance (continuous).
fn delay_finding(p: &Pair) -> Option<Finding> {
    if !p.dynamics {
        return None;
    }
    let (rd, cd) = (p.r.delay, p.c.delay);
    let d = cd - rd;
    let differs = if p.discrete {
        d != 0.0
    } else {
        d.abs() > (p.o.rel * rd).max(SAME_VALUE_REL * rd.max(1.0))
    };
    if !differs {
        return None;
    }
    let message = if p.discrete {
        discrete_delay_sentence(rd, cd)
    } else {
        format!(
            "the answer's delay is {} s, the reference's {} s ({} s too {})",
            format_sig(cd, 6),
            format_sig(rd, 6),
            format_sig(d.abs(), 4),
            if d < 0.0 { "little" } else { "much" }
        )
    };
    Some(scalar_finding(
        FindingCode::DelayDiffers,
        message,
        rd,
        cd,
        None,
    ))
}

fn discrete_delay_sentence(rd: f64, cd: f64) -> String {
    let d = cd - rd;
    let hint = if d < 0.0 {
        format!(
            "{} too few (a z^-{} factor is missing)",
            samples(d),
            d.abs()
        )
    } else {
        format!("{} too many (an extra z^-{} factor)", samples(d), d)
    };
    format!(
        "the answer's delay is {cd} samples, the reference's {rd} (z^-N and poles at z = 0 count as delay, zeros at z = 0 as negative delay): {hint}"
    )
}

/// Orders (after the cancellation of the options) that differ.
fn order_finding(p: &Pair) -> Option<Finding> {
    let (nr, nc) = (p.r.poles.len(), p.c.poles.len());
    if !p.dynamics || nr == nc {
        return None;
    }
    let after = match p.o.cancel_tolerance {
        Some(t) => format!(
            " after cancelling pole-zero pairs within {}",
            format_sig(t, 3)
        ),
        None => " (no cancellation)".into(),
    };
    let origin = if p.discrete {
        ", not counting poles at z = 0 (they count as delay)"
    } else {
        ""
    };
    Some(scalar_finding(
        FindingCode::OrderDiffers,
        format!("the answer has order {nc}, the reference order {nr}{after}{origin}"),
        nr as f64,
        nc as f64,
        None,
    ))
}

/// An improper answer to a proper reference.
fn properness_finding(p: &Pair) -> Option<Finding> {
    if !p.dynamics || p.c.excess_degree <= 0 || p.r.excess_degree > 0 {
        return None;
    }
    Some(plain_finding(
        FindingCode::NotProper,
        format!(
            "the answer is not proper: its numerator degree exceeds the denominator degree by {}{}, so it is not causal",
            p.c.excess_degree,
            if p.discrete { " (delays folded)" } else { "" }
        ),
        Some(p.c.excess_degree as f64),
    ))
}

/// Gains beyond the tolerances (ignored up to gain, unless exactly one is zero).
fn gain_finding(kr: f64, kc: f64, gain_ratio: Option<f64>, o: &CompareOptions) -> Option<Finding> {
    let one_zero = (kr == 0.0) != (kc == 0.0);
    if (o.up_to_gain && !one_zero) || (kc - kr).abs() <= o.abs + o.rel * kr.abs() {
        return None;
    }
    let message = match gain_ratio {
        Some(q) if q < 0.0 && (q + 1.0).abs() <= o.rel.max(SAME_VALUE_REL) => format!(
            "the gain has the wrong sign: the answer's is {}, the reference's {}",
            format_sig(kc, 5),
            format_sig(kr, 5)
        ),
        Some(q) => format!(
            "the gain differs: the answer's {} is {} times the reference's {}",
            format_sig(kc, 5),
            format_sig(q, 5),
            format_sig(kr, 5)
        ),
        None => format!(
            "the gain differs: the answer's is {}, the reference's 0",
            format_sig(kc, 5)
        ),
    };
    Some(scalar_finding(
        FindingCode::GainDiffers,
        message,
        kr,
        kc,
        gain_ratio,
    ))
}

/// Poles, then zeros, that have no match within the tolerances.
fn root_findings(p: &Pair) -> Vec<Finding> {
    if !p.dynamics {
        return Vec::new();
    }
    let (r, c) = (p.r, p.c);
    [
        (
            FindingCode::PolesDiffer,
            "pole",
            &r.den,
            &c.den,
            &r.poles,
            &c.poles,
        ),
        (
            FindingCode::ZerosDiffer,
            "zero",
            &r.num,
            &c.num,
            &r.zeros,
            &c.zeros,
        ),
    ]
    .into_iter()
    .filter_map(|(code, what, pr, pc, a, b)| {
        let bad = root_mismatches(pr, pc, a, b, p.o);
        (!bad.is_empty()).then(|| Finding {
            roots: bad.clone(),
            ..plain_finding(code, roots_differ_sentence(what, &bad), None)
        })
    })
    .collect()
}

fn roots_differ_sentence(what: &str, bad: &[RootMatch]) -> String {
    // a complex pair counts as two roots
    let count = bad
        .iter()
        .map(|m| {
            let z = m.reference.or(m.candidate).unwrap_or_default();
            if z.im == 0.0 { 1 } else { 2 }
        })
        .sum::<usize>();
    format!(
        "{count} {what}{} differ{}: {}",
        if count == 1 { "" } else { "s" },
        if count == 1 { "s" } else { "" },
        roots_sentence(what, bad)
    )
}

/// The largest relative difference of the frequency responses (delays included) of
/// `scale * candidate` and `reference` on a log grid of `points` frequencies covering the
/// poles and zeros of both ([`auto_grid`]: a decade beyond the slowest and fastest; discrete:
/// up to the reference's Nyquist frequency): `max_w |G_c - G_r| / max(|G_r|, F)` with
/// `F = RESPONSE_FLOOR median_w |G_r|` (the largest |G_r| when the median is 0). Points
/// where either response is not finite (a pole on the axis) are skipped. None when the
/// timebases differ or `G_r` is 0 on the whole grid.
pub fn response_difference(
    reference: &Tf,
    candidate: &Tf,
    scale: f64,
    points: usize,
) -> Result<Option<ResponseDifference>, CoreError> {
    let (tr, tc) = (reference.timebase(), candidate.timebase());
    if tr.is_discrete() != tc.is_discrete() || points < 2 {
        return Ok(None);
    }
    let gr = auto_grid(reference, 2)?;
    let gc = auto_grid(candidate, 2)?;
    let lo = gr[0].min(gc[0]);
    let hi = if tr.is_discrete() {
        gr[1]
    } else {
        gr[1].max(gc[1])
    };
    let w = log_grid(lo, hi.max(lo), points);
    crate::core::budget::charge(
        (points * 4 * (reference.den().coeffs().len() + candidate.den().coeffs().len())) as u64,
    )?;
    let mut vals = Vec::with_capacity(points);
    for &wk in &w {
        let a = reference.freq_response(wk);
        let b = candidate.freq_response(wk) * scale;
        if a.re.is_finite() && a.im.is_finite() && b.re.is_finite() && b.im.is_finite() {
            vals.push((wk, a, b));
        }
    }
    // the floor from the median magnitude: a grid point next to a pole on the axis (an
    // integrator, a pole at z = -1) must not lift it over the whole response
    let mut mags: Vec<f64> = vals.iter().map(|(_, a, _)| a.norm()).collect();
    if mags.is_empty() {
        return Ok(None);
    }
    mags.sort_by(f64::total_cmp);
    let median = mags[mags.len() / 2];
    let peak = mags[mags.len() - 1];
    if peak == 0.0 || !peak.is_finite() {
        return Ok(None);
    }
    let floor = RESPONSE_FLOOR * if median > 0.0 { median } else { peak };
    let mut best = (0.0, w[0]);
    for (wk, a, b) in vals {
        let d = (b - a).norm() / a.norm().max(floor);
        if d > best.0 {
            best = (d, wk);
        }
    }
    Ok(Some(ResponseDifference {
        max_relative: best.0,
        frequency: best.1,
        w_min: w[0],
        w_max: w[w.len() - 1],
        points,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::system::{SampleTime, Timebase};

    fn d(num: &[f64], den: &[f64], ts: f64, delay: f64) -> Tf {
        Tf::new(
            Poly::new(num.to_vec()),
            Poly::new(den.to_vec()),
            Timebase::Discrete(SampleTime::new(ts).unwrap()),
            delay,
        )
        .unwrap()
    }

    fn codes(c: &Comparison) -> Vec<&'static str> {
        c.findings.iter().map(|f| f.code.code()).collect()
    }

    #[test]
    fn hungarian_is_optimal() {
        // greedy (row 0 takes column 0) would cost 1 + 100; optimal is 2 + 3
        let cost = vec![vec![1.0, 2.0], vec![100.0, 3.0]];
        assert_eq!(assignment(&cost), vec![Some(0), Some(1)]);
        let cost = vec![vec![1.0, 2.0], vec![1.5, 100.0]];
        assert_eq!(assignment(&cost), vec![Some(1), Some(0)]);
        // rectangular both ways
        let inf = vec![vec![f64::INFINITY, f64::NAN], vec![1.0, f64::INFINITY]];
        assert_eq!(assignment(&inf), vec![Some(1), Some(0)]);
        let tall = vec![vec![5.0], vec![1.0], vec![3.0]];
        assert_eq!(assignment(&tall), vec![None, Some(0), None]);
        let wide = vec![vec![5.0, 1.0, 3.0]];
        assert_eq!(assignment(&wide), vec![Some(1)]);
        // against brute force on a 5x5
        let c: Vec<Vec<f64>> = (0..5)
            .map(|i| {
                (0..5)
                    .map(|j| ((i * 7 + j * 13) % 11) as f64 + 0.1 * j as f64)
                    .collect()
            })
            .collect();
        let a = assignment(&c);
        let total: f64 = a.iter().enumerate().map(|(i, j)| c[i][j.unwrap()]).sum();
        let mut best = f64::INFINITY;
        let mut perm = [0usize, 1, 2, 3, 4];
        fn permute(k: usize, p: &mut [usize; 5], c: &[Vec<f64>], best: &mut f64) {
            if k == 5 {
                let s: f64 = (0..5).map(|i| c[i][p[i]]).sum();
                *best = best.min(s);
                return;
            }
            for i in k..5 {
                p.swap(k, i);
                permute(k + 1, p, c, best);
                p.swap(k, i);
            }
        }
        permute(0, &mut perm, &c, &mut best);
        assert!((total - best).abs() < 1e-12, "{total} vs {best}");
    }

    #[test]
    fn backward_error_of_rounded_double_root() {
        // (z - 0.049787)^2 with coefficients rounded to 5 digits: the roots split by 5e-3
        // relative, yet they are roots of the reference within 1e-5 coefficient perturbations
        let p = Poly::from_roots(&[C64::new(0.049787, 0.0), C64::new(0.049787, 0.0)]);
        let rounded = Poly::new(vec![1.0, -0.099574, 0.0024788]);
        for q in crate::core::roots::roots(&rounded).unwrap() {
            assert!((q.re - 0.049787).abs() + q.im.abs() > 1e-4);
            assert!(backward_error(&p, q) < 1e-4, "{q}");
        }
    }

    #[test]
    fn scaled_and_folded_forms_are_equivalent() {
        let r = d(&[0.4286, 0.009145], &[1.0, -0.09957, 0.002479], 1.0, 1.0);
        let scaled = d(&[0.8572, 0.01829], &[2.0, -0.19914, 0.004958], 1.0, 1.0);
        let folded = d(
            &[0.4286, 0.009145],
            &[1.0, -0.09957, 0.002479, 0.0],
            1.0,
            0.0,
        );
        let o = CompareOptions::default();
        for c in [&scaled, &folded] {
            let cmp = compare(&r, c, &o).unwrap();
            assert!(cmp.equivalent, "{:?}", cmp.findings);
            assert!(cmp.response.unwrap().max_relative < 1e-9);
        }
        let missing = d(&[0.4286, 0.009145], &[1.0, -0.09957, 0.002479], 1.0, 0.0);
        let cmp = compare(&r, &missing, &o).unwrap();
        assert_eq!(codes(&cmp), vec!["delay_differs"]);
        assert_eq!(cmp.findings[0].difference, Some(-1.0));
    }

    #[test]
    fn wrong_gain_pole_and_sample_time() {
        let r = d(&[0.9424, 0.0], &[1.0, -0.7419, 0.08208], 0.5, 0.0);
        let o = CompareOptions::default();
        let g = d(&[1.8848, 0.0], &[1.0, -0.7419, 0.08208], 0.5, 0.0);
        let cmp = compare(&r, &g, &o).unwrap();
        assert_eq!(codes(&cmp), vec!["gain_differs"]);
        assert!((cmp.findings[0].ratio.unwrap() - 2.0).abs() < 1e-12);
        let up = CompareOptions {
            up_to_gain: true,
            ..o
        };
        assert!(compare(&r, &g, &up).unwrap().equivalent);
        // poles 0.60653 and 0.13533; the answer has 0.7 instead of 0.60653
        let p = Poly::from_roots(&[C64::new(0.7, 0.0), C64::new(0.13533, 0.0)]);
        let wrong = d(&[0.9424, 0.0], p.coeffs(), 0.5, 0.0);
        let cmp = compare(&r, &wrong, &o).unwrap();
        assert_eq!(codes(&cmp), vec!["poles_differ"]);
        let m = &cmp.findings[0].roots;
        assert_eq!(m.len(), 1);
        assert!((m[0].reference.unwrap().re - 0.60653).abs() < 1e-4);
        assert!((m[0].candidate.unwrap().re - 0.7).abs() < 1e-12);
        let ts = d(&[0.9424, 0.0], &[1.0, -0.7419, 0.08208], 1.0, 0.0);
        assert_eq!(
            codes(&compare(&r, &ts, &o).unwrap()),
            vec!["sample_time_differs"]
        );
    }

    #[test]
    fn a_repeated_root_is_not_a_rounding_of_two() {
        // poles e^-0.05 and e^-0.1; the answer repeats e^-0.1: an exact root of the
        // reference denominator, but in place of the other one
        let (a, b) = ((-0.05f64).exp(), (-0.1f64).exp());
        let r = d(
            &[1.0, 0.0],
            Poly::from_roots(&[C64::new(a, 0.0), C64::new(b, 0.0)]).coeffs(),
            0.05,
            0.0,
        );
        let c = d(
            &[1.0, 0.0],
            Poly::from_roots(&[C64::new(b, 0.0), C64::new(b, 0.0)]).coeffs(),
            0.05,
            0.0,
        );
        let cmp = compare(&r, &c, &CompareOptions::default()).unwrap();
        assert_eq!(codes(&cmp), vec!["poles_differ"]);
        // a rounded double pole is a rounding of a double pole
        let r2 = d(
            &[1.0],
            Poly::from_roots(&[C64::new(b, 0.0), C64::new(b, 0.0)]).coeffs(),
            0.05,
            0.0,
        );
        let c2 = d(&[1.0], &[1.0, -1.8097, 0.81873], 0.05, 0.0);
        assert!(
            compare(&r2, &c2, &CompareOptions::default())
                .unwrap()
                .equivalent
        );
    }

    #[test]
    fn zero_systems_compare_by_gain_only() {
        let z1 = d(&[0.0], &[1.0, 0.5], 1.0, 0.0);
        let z2 = d(&[0.0], &[1.0, -0.3, 0.1], 1.0, 3.0);
        assert!(
            compare(&z1, &z2, &CompareOptions::default())
                .unwrap()
                .equivalent
        );
        let g = d(&[1.0], &[1.0, 0.5], 1.0, 0.0);
        let up = CompareOptions {
            up_to_gain: true,
            ..CompareOptions::default()
        };
        assert_eq!(codes(&compare(&g, &z1, &up).unwrap()), vec!["gain_differs"]);
    }

    #[test]
    fn cancellation_is_optional() {
        let c = Timebase::Continuous;
        let g = Tf::new(Poly::new(vec![6.0]), Poly::new(vec![1.0, 5.0, 4.0]), c, 0.0).unwrap();
        let f = Poly::new(vec![1.0, 2.5]);
        let h = Tf::new(
            Poly::new(vec![6.0]).mul(&f),
            Poly::new(vec![1.0, 5.0, 4.0]).mul(&f),
            c,
            0.0,
        )
        .unwrap();
        assert!(
            compare(&g, &h, &CompareOptions::default())
                .unwrap()
                .equivalent
        );
        let no = CompareOptions {
            cancel_tolerance: None,
            ..CompareOptions::default()
        };
        let cmp = compare(&g, &h, &no).unwrap();
        assert_eq!(
            codes(&cmp),
            vec!["order_differs", "poles_differ", "zeros_differ"]
        );
    }
}
