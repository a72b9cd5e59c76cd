//! Invariants of the core on random stable systems of order 1-8 (proptest).

use proptest::prelude::*;
use pulso::core::C64;
use pulso::core::analysis::{analyze, impulse_samples};
use pulso::core::discretize::hold::HoldKind;
use pulso::core::discretize::hold::map_poles;
use pulso::core::discretize::{Method, c2d};
use pulso::core::interconnect::{LoopSpec, feedback};
use pulso::core::margins::margins;
use pulso::core::poly::Poly;
use pulso::core::system::convert::{realize, ss_to_tf, tf_to_zpk, zpk_to_tf};
use pulso::core::system::{SampleTime, Tf, Timebase, Zpk};
use pulso::core::timeresp::{StepOptions, step};

/// Random conjugate-closed roots: `count` specs, each a real root or a complex pair.
fn roots_strategy(max_order: usize, re: (f64, f64)) -> impl Strategy<Value = Vec<C64>> {
    prop::collection::vec((any::<bool>(), re.0..re.1, 0.2f64..4.0), 1..=max_order).prop_map(
        move |specs| {
            let mut out = Vec::new();
            for (pair, a, b) in specs {
                if out.len() >= max_order {
                    break;
                }
                if pair && out.len() + 2 <= max_order {
                    out.push(C64::new(a, b));
                    out.push(C64::new(a, -b));
                } else {
                    out.push(C64::new(a, 0.0));
                }
            }
            out
        },
    )
}

/// The longest conjugate-closed prefix of `v` (pairs adjacent, upper first) with at most
/// `max` roots.
fn take_closed(v: &[C64], max: usize) -> Vec<C64> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < v.len() {
        if v[i].im > 0.0 {
            if out.len() + 2 <= max {
                out.push(v[i]);
                out.push(v[i + 1]);
            }
            i += 2;
        } else {
            if out.len() < max {
                out.push(v[i]);
            }
            i += 1;
        }
    }
    out
}

/// A random strictly proper (or biproper when `biproper`) stable continuous system.
fn stable_system(biproper: bool) -> impl Strategy<Value = Tf> {
    (
        roots_strategy(8, (-4.0, -0.2)),
        roots_strategy(8, (-3.0, 3.0)),
        0.2f64..5.0,
        any::<bool>(),
    )
        .prop_map(move |(poles, zeros, k, neg)| {
            let n = poles.len();
            let zeros = take_closed(&zeros, if biproper { n } else { n - 1 });
            let zpk = Zpk::new(zeros, poles, if neg { -k } else { k }).unwrap();
            zpk_to_tf(&zpk, Timebase::Continuous, 0.0).unwrap()
        })
}

fn ts(t: f64) -> SampleTime {
    SampleTime::new(t).unwrap()
}

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= abs + rel * b.abs()
}

fn coeffs_close(a: &Poly, b: &Poly, rel: f64) -> bool {
    let s = b.max_abs();
    a.coeffs().len() == b.coeffs().len()
        && a.coeffs()
            .iter()
            .zip(b.coeffs())
            .all(|(x, y)| (x - y).abs() <= rel * s)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::cases(48), .. ProptestConfig::default() })]

    #[test]
    fn zoh_poles_are_e_to_the_pt(g in stable_system(false), t in 0.01f64..1.0) {
        let gd = c2d(&g, ts(t), Method::Zoh).unwrap().system;
        let want = map_poles(&g.poles().unwrap(), t);
        let den = Poly::from_roots(&want);
        prop_assert!(coeffs_close(gd.den(), &den, 1e-12));
        for p in want {
            let v = gd.den().eval_c(p).norm();
            prop_assert!(v <= 1e-10 * gd.den().coeffs().iter().map(|c| c.abs()).sum::<f64>());
        }
    }

    #[test]
    fn zoh_and_matched_keep_the_dc_gain(g in stable_system(true), t in 0.01f64..1.0) {
        let k = g.dc_gain().unwrap();
        // the discrete zeros are known only through the coefficients: num(1) is as accurate
        // as their magnitudes allow, so the gain carries an absolute error of the order of
        // sum|num_j| / |den(1)| times the coefficients' accuracy (1e-9 here: clustered slow
        // poles sampled fast give ~1e-11). Also right when the gain is 0 (zeros at s = 0:
        // num(1) comes out ~1e-12 of the coefficients, not exactly 0)
        for m in [Method::Zoh, Method::Matched] {
            let gd = c2d(&g, ts(t), m).unwrap().system;
            let kd = gd.dc_gain().unwrap();
            let d1 = gd.den().eval(1.0).abs();
            let scale = gd.num().coeffs().iter().map(|c| c.abs()).sum::<f64>() / d1;
            prop_assert!(close(kd, k, 1e-9, 1e-9 * scale), "{:?}: {} vs {} (scale {})", m, kd, k, scale);
        }
    }

    #[test]
    fn tustin_maps_stable_to_stable(g in stable_system(true), t in 0.01f64..2.0) {
        let gd = c2d(&g, ts(t), Method::Tustin { prewarp: None }).unwrap().system;
        for p in gd.poles().unwrap() {
            prop_assert!(p.norm() < 1.0, "pole {} outside", p);
        }
    }

    #[test]
    fn pulse_samples_the_impulse_response(g in stable_system(false), t in 0.05f64..0.8) {
        let gd = c2d(&g, ts(t), Method::Pulse).unwrap().system;
        let pf = analyze(&g, 0).unwrap().partial_fractions;
        let h = impulse_samples(&gd, 12);
        for (k, hk) in h.iter().enumerate() {
            // g(t) = sum over terms r t^(k-1) e^{pt}/(k-1)!
            let tk = k as f64 * t;
            let mut gt = C64::new(0.0, 0.0);
            for term in &pf.terms {
                let pw = term.power as i32 - 1;
                let fact: f64 = (1..=pw).map(|i| i as f64).product();
                gt += term.residue * tk.powi(pw) / fact * (term.pole * tk).exp();
            }
            let scale: f64 = pf.terms.iter().map(|x| x.residue.norm()).sum();
            prop_assert!((hk - gt.re).abs() <= 1e-8 * scale, "k={} {} vs {}", k, hk, gt.re);
        }
    }

    #[test]
    fn whole_sample_delay_is_z_to_the_minus_n(g in stable_system(true), t in 0.05f64..0.5, n in 0usize..6) {
        let base = c2d(&g, ts(t), Method::Zoh).unwrap().system;
        let delayed = c2d(&g.with_delay(n as f64 * t).unwrap(), ts(t), Method::Zoh).unwrap().system;
        prop_assert_eq!(delayed.delay_samples(), n);
        prop_assert!(coeffs_close(delayed.num(), base.num(), 1e-12));
        prop_assert!(coeffs_close(delayed.den(), base.den(), 1e-12));
    }

    #[test]
    fn unity_feedback_poles_are_roots_of_den_plus_num(g in stable_system(false)) {
        let spec = LoopSpec { plant: g.clone(), controller: None, sensor: None, sign: -1.0, hold: HoldKind::Zoh, pade_order: None };
        let r = feedback(&spec).unwrap();
        let cp = g.den().add(g.num());
        prop_assert!(coeffs_close(r.closed.den(), &cp, 1e-14));
        let scale: f64 = cp.coeffs().iter().map(|c| c.abs()).sum();
        for p in r.poles {
            let mag = p.norm().max(1.0).powi(cp.degree() as i32);
            prop_assert!(cp.eval_c(p).norm() <= 1e-9 * scale * mag);
        }
    }

    #[test]
    fn tf_ss_tf_and_tf_zpk_tf_round_trip(g in stable_system(true)) {
        let plain = Tf::new(g.num().clone(), g.den().clone(), Timebase::Continuous, 0.0).unwrap();
        // through a state space: the numerator is interpolated from (xI - A)^-1 b, whose
        // conditioning for clustered poles of order 8 costs a few digits
        let back = ss_to_tf(&realize(&plain).unwrap(), Timebase::Continuous, 0.0).unwrap();
        prop_assert!(coeffs_close(back.den(), plain.den(), 1e-9), "{:?} vs {:?}", back.den(), plain.den());
        prop_assert!(coeffs_close(back.num(), plain.num(), 1e-7), "{:?} vs {:?}", back.num(), plain.num());
        let z = tf_to_zpk(&plain).unwrap();
        let back = zpk_to_tf(&z, Timebase::Continuous, 0.0).unwrap();
        prop_assert!(coeffs_close(back.den(), plain.den(), 1e-9));
        prop_assert!(coeffs_close(back.num(), plain.num(), 1e-9));
    }

    #[test]
    fn gain_margin_scales_inversely_with_gain(g in stable_system(false), k in 0.1f64..10.0) {
        let m1 = margins(&g).unwrap();
        let scaled = Tf::new(g.num().scale(k), g.den().clone(), Timebase::Continuous, 0.0).unwrap();
        let mk = margins(&scaled).unwrap();
        // every phase crossover stays; its GM divides by k
        prop_assert_eq!(m1.gain_margins.len(), mk.gain_margins.len());
        for (a, b) in m1.gain_margins.iter().zip(&mk.gain_margins) {
            prop_assert!(close(b.frequency, a.frequency, 1e-8, 1e-12));
            prop_assert!(close(b.value, a.value / k, 1e-8, 0.0));
        }
    }

    #[test]
    fn stability_flips_at_the_delay_margin(p in prop::collection::vec(0.3f64..4.0, 2..4), k in 1.5f64..6.0) {
        // L = K prod a_i / prod (s + a_i): |L(0)| = K > 1, so a gain crossover exists
        let roots: Vec<C64> = p.iter().map(|&a| C64::new(-a, 0.0)).collect();
        let gain = k * p.iter().product::<f64>();
        let l = zpk_to_tf(&Zpk::new(vec![], roots, gain).unwrap(), Timebase::Continuous, 0.0).unwrap();
        let m = margins(&l).unwrap();
        prop_assume!(m.stable && m.phase_margin.unwrap_or(0.0) > 1.0);
        let dm = m.delay_margin.unwrap();
        prop_assert!(margins(&l.with_delay(0.99 * dm).unwrap()).unwrap().stable);
        prop_assert!(!margins(&l.with_delay(1.01 * dm).unwrap()).unwrap().stable);
    }

    #[test]
    fn step_settles_to_the_dc_gain(g in stable_system(true)) {
        let k = g.dc_gain().unwrap();
        let sigma = g.poles().unwrap().iter().map(|p| -p.re).fold(f64::INFINITY, f64::min);
        let o = StepOptions { t_final: Some(60.0 / sigma), n_points: Some(2001), ..StepOptions::default() };
        let r = step(&g, &o).unwrap();
        let y_end = *r.y.last().unwrap();
        let peak = r.y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        prop_assert!((y_end - k).abs() <= 1e-8 * peak.max(k.abs()) + 1e-12, "{} vs {}", y_end, k);
        // and the automatic horizon is long enough to settle
        if k.abs() > 1e-3 * peak {
            let auto = step(&g, &StepOptions::default()).unwrap();
            prop_assert!(auto.info.settling_time.is_some(), "auto horizon {} too short", auto.t.last().unwrap());
        }
    }

    #[test]
    fn step_info_does_not_depend_on_the_grid(g in stable_system(false), tau in 0.0f64..0.5) {
        let g = g.with_delay(tau).unwrap();
        let base = StepOptions { t_final: Some(12.0), dt: Some(0.004), ..StepOptions::default() };
        let a = step(&g, &base).unwrap().info;
        let b = step(&g, &StepOptions { dt: Some(0.002), ..base }).unwrap().info;
        // (value, value, scale): percentages are compared on the 100 % scale
        let yscale = a.peak.unwrap_or(1.0).max(1e-3);
        let pairs = [
            (a.rise_time, b.rise_time, 1e-3), (a.settling_time, b.settling_time, 1e-3), (a.peak, b.peak, yscale),
            (a.overshoot, b.overshoot, 100.0), (a.undershoot, b.undershoot, 100.0),
            (a.settling_min, b.settling_min, yscale), (a.settling_max, b.settling_max, yscale),
        ];
        for (x, y, scale) in pairs {
            match (x, y) {
                (Some(x), Some(y)) => prop_assert!((x - y).abs() <= 1e-9 * y.abs().max(scale), "{} vs {}", x, y),
                (None, None) => {}
                _ => prop_assert!(false, "one grid has a value, the other none: {:?} {:?}", x, y),
            }
        }
        // the peak time is defined where the peak is a strict extremum (not a settled plateau
        // at t_final, where rounding makes every late sample equal)
        if let (Some(x), Some(y), Some(os)) = (a.peak_time, b.peak_time, a.overshoot.or(Some(1.0)))
            && os > 1e-3
            && a.peak_time < Some(11.0)
        {
            prop_assert!((x - y).abs() <= 1e-9 * y.max(1.0), "{} vs {}", x, y);
        }
    }
}
