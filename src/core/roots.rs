//! Roots of real polynomials.
//!
//! Method: exact roots at the origin are split off (trailing zero coefficients); degrees 1
//! and 2 use the closed forms (the quadratic in its cancellation-free form); higher degrees
//! take the eigenvalues of the balanced companion matrix (real Schur form), then polish
//! every root by Newton's method on the original polynomial, accepting a step only while
//! it reduces `|p(x)|`. Complex roots are returned as exact conjugate pairs, so a polynomial
//! rebuilt from them has real coefficients.

use super::C64;
use super::linalg::{self, LinalgError, Mat};
use super::poly::{Poly, monic_from_roots};

/// Roots of `p`, with multiplicity (exact zeros first, then the rest unordered).
/// The zero polynomial and constants have no roots.
pub fn roots(p: &Poly) -> Result<Vec<C64>, LinalgError> {
    if p.is_zero() || p.degree() == 0 {
        return Ok(Vec::new());
    }
    if !p.is_finite() {
        return Err(LinalgError::NonFinite);
    }
    let k0 = p.trailing_zeros();
    let mut out = vec![C64::new(0.0, 0.0); k0];
    let mut reduced = p.clone();
    reduced.drop_trailing(k0);
    let c = reduced.coeffs();
    match reduced.degree() {
        0 => {}
        1 => out.push(C64::new(-c[1] / c[0], 0.0)),
        2 => out.extend(quadratic_roots(c[0], c[1], c[2])),
        n => {
            let lead = c[0];
            let mut comp = Mat::zeros(n, n);
            for j in 0..n {
                comp[(0, j)] = -c[j + 1] / lead;
            }
            for i in 1..n {
                comp[(i, i - 1)] = 1.0;
            }
            let ev = linalg::eigenvalues(&comp)?;
            let polished = polish_conjugate_closed(&reduced, ev.clone());
            // Polishing improves each root on its own; in a cluster of ill-conditioned roots
            // it can move some and not others, and the set stops being the exact roots of
            // any nearby polynomial. The eigenvalues are (balanced QR is backward stable):
            // keep whichever set rebuilds the coefficients better.
            if backward_error(&reduced, &ev) < 0.25 * backward_error(&reduced, &polished) {
                out.extend(ev);
            } else {
                out.extend(polished);
            }
        }
    }
    Ok(out)
}

/// Componentwise backward error of a root set: `max_k |r_k - c_k| / (|c_k| + eps max|c|)`
/// where `r = c_0 prod (x - z_i)` is the polynomial rebuilt from the roots.
fn backward_error(p: &Poly, z: &[C64]) -> f64 {
    let c = p.coeffs();
    let floor = f64::EPSILON * p.max_abs();
    monic_from_roots(z)
        .iter()
        .zip(c)
        .map(|(r, &ck)| ((r * c[0]).re - ck).abs() / (ck.abs() + floor))
        .fold(0.0, f64::max)
}

/// Roots of `a x^2 + b x + c` (a != 0) without cancellation: `q = -(b + sign(b) sqrt(D))/2`,
/// roots `q/a` and `c/q`; complex pairs as `-b/2a ± i sqrt(-D)/2a`.
fn quadratic_roots(a: f64, b: f64, c: f64) -> [C64; 2] {
    let disc = b * b - 4.0 * a * c;
    if disc >= 0.0 {
        let sq = disc.sqrt();
        let q = -0.5 * (b + b.signum() * sq);
        if q == 0.0 {
            // b == 0 and disc == 0 => c == 0 (handled by trailing zeros), or b == 0, c/a < 0
            let r = (-c / a).sqrt();
            return [C64::new(-r, 0.0), C64::new(r, 0.0)];
        }
        let r1 = q / a;
        let r2 = c / q;
        [C64::new(r1, 0.0), C64::new(r2, 0.0)]
    } else {
        let re = -b / (2.0 * a);
        let im = (-disc).sqrt() / (2.0 * a).abs();
        [C64::new(re, -im), C64::new(re, im)]
    }
}

/// Newton-polishes eigenvalue estimates; real ones stay real, and each complex pair is
/// polished through its upper member and rebuilt as an exact conjugate pair.
///
/// Clusters of estimates (a perturbed multiple root spreads as eps^(1/m)) are tested as one
/// root of multiplicity m: Newton on `p^(m-1)` from the cluster mean, accepted when
/// `p, p', ..., p^(m-1)` all vanish there to within their rounding-error bounds; the
/// multiple root is then returned m times, accurate to ~eps instead of eps^(1/m).
fn polish_conjugate_closed(p: &Poly, estimates: Vec<C64>) -> Vec<C64> {
    let dp = p.derivative();
    let mut out = Vec::with_capacity(estimates.len());
    for (members, center) in clusters_of(&estimates, 1e-3) {
        if center.im < 0.0 {
            continue; // mirror of a cluster with im > 0
        }
        let m = members.len();
        if m > 1
            && let Some(c) = multiple_root(p, center, m)
        {
            for _ in 0..m {
                push_root(&mut out, c, center.im > 0.0);
            }
            continue;
        }
        for z in members {
            if z.im == 0.0 {
                out.push(C64::new(polish_real(p, &dp, z.re), 0.0));
            } else if z.im > 0.0 {
                let w = polish_complex(p, &dp, z);
                push_root(&mut out, w, true);
            } else if center.im == 0.0 {
                // lower member of a pair inside a real-centred cluster: its upper member
                // already added both
            }
        }
    }
    out
}

/// Adds a root; an off-axis one (or one of an off-axis cluster) with its conjugate.
fn push_root(out: &mut Vec<C64>, z: C64, with_conjugate: bool) {
    if with_conjugate && z.im != 0.0 {
        let z = C64::new(z.re, z.im.abs());
        out.push(z.conj());
        out.push(z);
    } else if with_conjugate {
        out.push(z);
        out.push(z);
    } else {
        out.push(C64::new(z.re, 0.0));
    }
}

/// Single-linkage clustering: the partition of `points` into the connected components of
/// the graph whose edges are the pairs with `linked(z_i, z_j)` (union-find with path halving).
/// Returns one label per point; points share a label exactly when they are in one component.
pub fn single_linkage(points: &[C64], linked: impl Fn(C64, C64) -> bool) -> Vec<usize> {
    let n = points.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], i: usize) -> usize {
        let mut i = i;
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for i in 0..n {
        for j in (i + 1)..n {
            if linked(points[i], points[j]) {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                if a != b {
                    parent[b] = a;
                }
            }
        }
    }
    (0..n).map(|i| find(&mut parent, i)).collect()
}

/// Linked when `|a - b| <= rel max(1, |a|, |b|)`: a relative distance with an absolute floor
/// of `rel` near the origin.
fn near(rel: f64) -> impl Fn(C64, C64) -> bool {
    move |a, b| (a - b).norm() <= rel * 1f64.max(a.norm()).max(b.norm())
}

/// The members of each cluster of [`single_linkage`] labels, in order of first appearance
/// (members in input order).
fn groups(points: &[C64], labels: &[usize]) -> Vec<Vec<C64>> {
    let mut out: Vec<(usize, Vec<C64>)> = Vec::new();
    for (&z, &l) in points.iter().zip(labels) {
        match out.iter_mut().find(|g| g.0 == l) {
            Some(g) => g.1.push(z),
            None => out.push((l, vec![z])),
        }
    }
    out.into_iter().map(|(_, m)| m).collect()
}

/// Clusters of estimates at relative distance `rel` ([`near`]) with their means.
fn clusters_of(z: &[C64], rel: f64) -> Vec<(Vec<C64>, C64)> {
    groups(z, &single_linkage(z, near(rel)))
        .into_iter()
        .map(|members| {
            let mut c = members.iter().sum::<C64>() / members.len() as f64;
            // a cluster that contains conjugate pairs only is centred on the real axis
            let conj_closed = members
                .iter()
                .all(|a| a.im == 0.0 || members.iter().any(|b| *b == a.conj()));
            if conj_closed {
                c.im = 0.0;
            }
            (members, c)
        })
        .collect()
}

/// Tests whether `p` has a root of multiplicity `m` near `c` (see [`polish_conjugate_closed`]).
fn multiple_root(p: &Poly, c: C64, m: usize) -> Option<C64> {
    let mut derivs = vec![p.clone()];
    for j in 1..m {
        let d = derivs[j - 1].derivative();
        derivs.push(d);
    }
    let q = &derivs[m - 1];
    let dq = q.derivative();
    let x = if c.im == 0.0 {
        C64::new(polish_real(q, &dq, c.re), 0.0)
    } else {
        polish_complex(q, &dq, c)
    };
    for d in &derivs {
        let bound = d.abs_horner_bound(x.norm()) * f64::EPSILON * 1e3 * (p.degree() as f64);
        if d.eval_c(x).norm() > bound {
            return None;
        }
    }
    Some(x)
}

const NEWTON_STEPS: usize = 8;

/// The typical rounding error of Horner's rule for `p` at a point of modulus `r`:
/// `eps sum |c_i| r^(n-i)` (the worst case is `2n` times that; Higham, *Accuracy and
/// Stability*, §5.1). Below it the value of `p` is noise, and a Newton step would move an
/// ill-conditioned root at random instead of improving it.
fn horner_noise(p: &Poly, r: f64) -> f64 {
    f64::EPSILON * p.abs_horner_bound(r)
}

fn polish_real(p: &Poly, dp: &Poly, x0: f64) -> f64 {
    let mut x = x0;
    let mut fx = p.eval(x).abs();
    for _ in 0..NEWTON_STEPS {
        if fx <= horner_noise(p, x.abs()) {
            break;
        }
        let d = dp.eval(x);
        if d == 0.0 || !d.is_finite() {
            break;
        }
        let xn = x - p.eval(x) / d;
        let fn_ = p.eval(xn).abs();
        if fn_.is_nan() || fn_ >= fx || !xn.is_finite() {
            break;
        }
        x = xn;
        fx = fn_;
    }
    x
}

fn polish_complex(p: &Poly, dp: &Poly, z0: C64) -> C64 {
    let mut z = z0;
    let mut fz = p.eval_c(z).norm();
    for _ in 0..NEWTON_STEPS {
        if fz <= horner_noise(p, z.norm()) {
            break;
        }
        let d = dp.eval_c(z);
        if d.norm() == 0.0 || !d.re.is_finite() || !d.im.is_finite() {
            break;
        }
        let zn = z - p.eval_c(z) / d;
        let fn_ = p.eval_c(zn).norm();
        if fn_.is_nan() || fn_ >= fz || !zn.re.is_finite() || !zn.im.is_finite() {
            break;
        }
        z = zn;
        fz = fn_;
    }
    z
}

/// The positive real roots of a real polynomial (with multiplicity collapsed), ascending:
/// roots with `|im| <= 1e-6 |z|` and `re > 0`, each Newton-polished in real arithmetic.
/// Callers that need full precision refine these estimates on their own function.
pub fn positive_real_roots(p: &Poly) -> Result<Vec<f64>, LinalgError> {
    let all = roots(p)?;
    let dp = p.derivative();
    let mut out: Vec<f64> = all
        .iter()
        .filter(|z| z.re > 0.0 && z.im.abs() <= 1e-6 * z.norm())
        .map(|z| polish_real(p, &dp, z.re))
        .filter(|x| *x > 0.0)
        .collect();
    out.sort_by(|a, b| a.total_cmp(b));
    out.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * a.abs().max(b.abs()));
    Ok(out)
}

/// Sorts roots by real part, then imaginary part, ascending (the contract's order).
pub fn sort_roots(r: &mut [C64]) {
    r.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
}

/// Groups roots into clusters of (numerically) repeated roots: single linkage with distance
/// `<= rel * max(1, |r|)`. Returns `(representative, multiplicity)`, the representative being
/// the cluster mean (the mean of a perturbed multiple root is far more accurate than any of
/// its members). Clusters keep conjugate symmetry because the input has it.
pub fn cluster_roots(r: &[C64], rel: f64) -> Vec<(C64, usize)> {
    groups(r, &single_linkage(r, near(rel)))
        .into_iter()
        .map(|members| {
            let m = members.len();
            let mut c = members[1..].iter().fold(members[0], |acc, &z| acc + z) / m as f64;
            if c.im.abs() <= 1e-300 {
                c.im = 0.0;
            }
            (c, m)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(p: &[f64]) -> Vec<C64> {
        let mut r = roots(&Poly::new(p.to_vec())).unwrap();
        sort_roots(&mut r);
        r
    }

    #[test]
    fn simple_real_roots() {
        let r = sorted(&[1.0, -6.0, 11.0, -6.0]);
        for (z, want) in r.iter().zip([1.0, 2.0, 3.0]) {
            assert!((z.re - want).abs() < 1e-14 && z.im == 0.0, "{z}");
        }
    }

    #[test]
    fn zero_roots_are_exact() {
        let r = sorted(&[1.0, 3.0, 2.0, 0.0, 0.0]);
        assert_eq!(r.iter().filter(|z| z.re == 0.0 && z.im == 0.0).count(), 2);
    }

    #[test]
    fn complex_pairs_are_exact_conjugates() {
        // (x^2 + 2x + 5)(x^2 + 1)(x + 4)
        let p = Poly::from_roots(&[
            C64::new(-1.0, 2.0),
            C64::new(-1.0, -2.0),
            C64::new(0.0, 1.0),
            C64::new(0.0, -1.0),
            C64::new(-4.0, 0.0),
        ]);
        let r = roots(&p).unwrap();
        let rebuilt = Poly::from_roots(&r);
        for (a, b) in rebuilt.coeffs().iter().zip(p.coeffs()) {
            assert!((a - b).abs() <= 1e-13 * b.abs().max(1.0), "{a} vs {b}");
        }
        let mut s = r.clone();
        sort_roots(&mut s);
        assert!((s[0] - C64::new(-4.0, 0.0)).norm() < 1e-14);
        assert!((s[1] - C64::new(-1.0, -2.0)).norm() < 1e-14);
        assert_eq!(s[1].conj(), s[2]);
    }

    #[test]
    fn quadratic_without_cancellation() {
        // x^2 - 1e8 x + 1: roots 1e8 and 1e-8
        let r = sorted(&[1.0, -1e8, 1.0]);
        assert!((r[0].re - 1e-8).abs() < 1e-22);
        assert!((r[1].re - 1e8).abs() < 1e-6);
    }

    #[test]
    fn clusters_merge_double_roots() {
        let r =
            roots(&Poly::new(vec![1.0, -2.0, 1.0, 0.0]).mul(&Poly::new(vec![1.0, 0.5]))).unwrap();
        let mut c = cluster_roots(&r, 1e-6);
        c.sort_by(|a, b| a.0.re.total_cmp(&b.0.re));
        assert_eq!(c.len(), 3);
        assert_eq!(c[2].1, 2);
        assert!((c[2].0.re - 1.0).abs() < 1e-12, "{:?} {:?}", c, r);
    }
}
