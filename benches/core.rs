//! Criterion benches of the core: c2d with every method (2nd and 8th order), a hybrid
//! loop, margins (3rd/8th order, with and without delay), step responses with info,
//! grading (a compare, a whole grade line), simulate (every analytic input of a 4th-order
//! system against its step response; 100 000 held samples), steady_state of hybrid loops
//! with a fractional delay (and of a discrete loop and a continuous one with a delay),
//! grade lines of the course's operations (steady_state, simulate).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pulso::core::C64;
use pulso::core::discretize::hold::HoldKind;
use pulso::core::discretize::{Method, c2d};
use pulso::core::interconnect::{LoopSpec, feedback};
use pulso::core::margins::margins;
use pulso::core::poly::Poly;
use pulso::core::steady_state::steady_state;
use pulso::core::system::convert::zpk_to_tf;
use pulso::core::system::{SampleTime, Tf, Timebase, Zpk};
use pulso::core::timeresp::{StepOptions, step};

/// The server's allocator, so allocation-heavy steps (a 50 KB response buffer) cost here
/// what they cost in `pulso serve`.
#[global_allocator]
static GLOBAL: pulso::alloc::Allocator = pulso::alloc::Allocator;

fn tf(num: &[f64], den: &[f64], delay: f64) -> Tf {
    Tf::new(
        Poly::new(num.to_vec()),
        Poly::new(den.to_vec()),
        Timebase::Continuous,
        delay,
    )
    .unwrap()
}

fn eighth_order() -> Tf {
    let poles = [
        C64::new(-0.5, 1.0),
        C64::new(-0.5, -1.0),
        C64::new(-1.0, 0.0),
        C64::new(-2.0, 3.0),
        C64::new(-2.0, -3.0),
        C64::new(-3.0, 0.0),
        C64::new(-4.0, 0.5),
        C64::new(-4.0, -0.5),
    ];
    let zeros = [
        C64::new(-1.5, 0.0),
        C64::new(-2.5, 1.0),
        C64::new(-2.5, -1.0),
    ];
    zpk_to_tf(
        &Zpk::new(zeros.to_vec(), poles.to_vec(), 40.0).unwrap(),
        Timebase::Continuous,
        0.0,
    )
    .unwrap()
}

fn bench_c2d(c: &mut Criterion) {
    let second = tf(&[1.0, -2.0], &[1.0, 3.0, 20.0], 0.0);
    let eighth = eighth_order();
    let ts = SampleTime::new(0.1).unwrap();
    let methods = [
        Method::Zoh,
        Method::Foh,
        Method::Impulse,
        Method::Pulse,
        Method::Tustin { prewarp: None },
        Method::Matched,
        Method::ForwardEuler,
        Method::BackwardEuler,
        Method::Simpson,
    ];
    for (name, g) in [("order2", &second), ("order8", &eighth)] {
        let mut group = c.benchmark_group(format!("c2d/{name}"));
        for m in methods {
            // a fresh system each time: no cached roots
            group.bench_function(m.name(), |b| {
                b.iter_batched(
                    || {
                        Tf::new(g.num().clone(), g.den().clone(), Timebase::Continuous, 0.0)
                            .unwrap()
                    },
                    |g| c2d(black_box(&g), ts, m).unwrap(),
                    criterion::BatchSize::SmallInput,
                )
            });
        }
        group.finish();
    }
    let delayed = tf(&[1.0, -2.0], &[1.0, 3.0, 20.0], 1.05);
    c.bench_function("c2d/order2/zoh_fractional_delay", |b| {
        b.iter_batched(
            || delayed.clone().with_delay(1.05).unwrap(),
            |g| c2d(black_box(&g), ts, Method::Zoh).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
}

fn bench_feedback(c: &mut Criterion) {
    let plant = tf(&[2.0], &[1.0, 4.0, 0.0], 0.0);
    let tb = Timebase::Discrete(SampleTime::new(1.0).unwrap());
    let ctrl = Tf::new(
        Poly::new(vec![1.5, -1.2]),
        Poly::new(vec![1.0, -1.0]),
        tb,
        0.0,
    )
    .unwrap();
    c.bench_function("feedback/hybrid_zoh_order2", |b| {
        b.iter_batched(
            || LoopSpec {
                plant: plant.clone().with_delay(0.0).unwrap(),
                controller: Some(ctrl.clone()),
                sensor: None,
                sign: -1.0,
                hold: HoldKind::Zoh,
                pade_order: None,
            },
            |spec| feedback(black_box(&spec)).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
}

fn bench_margins(c: &mut Criterion) {
    let third = tf(&[25.0], &[1.0, 10.0, 10.0, 10.0], 0.0);
    let eighth = eighth_order();
    let mut group = c.benchmark_group("margins");
    for (name, g) in [("order3", &third), ("order8", &eighth)] {
        for (suffix, delay) in [("", 0.0), ("_delay", 0.1)] {
            group.bench_function(format!("{name}{suffix}"), |b| {
                b.iter_batched(
                    || {
                        Tf::new(
                            g.num().clone(),
                            g.den().clone(),
                            Timebase::Continuous,
                            delay,
                        )
                        .unwrap()
                    },
                    |g| margins(black_box(&g)).unwrap(),
                    criterion::BatchSize::SmallInput,
                )
            });
        }
    }
    group.finish();
}

fn bench_step(c: &mut Criterion) {
    let third = tf(&[8.0, 18.0, 32.0], &[1.0, 6.0, 14.0, 24.0], 0.0);
    let mut group = c.benchmark_group("step_with_info");
    for n in [1_000usize, 100_000] {
        let o = StepOptions {
            t_final: Some(8.0),
            n_points: Some(n),
            ..StepOptions::default()
        };
        group.bench_function(format!("order3_{n}_points"), |b| {
            b.iter_batched(
                || {
                    Tf::new(
                        third.num().clone(),
                        third.den().clone(),
                        Timebase::Continuous,
                        0.0,
                    )
                    .unwrap()
                },
                |g| step(black_box(&g), &o).unwrap(),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

/// Grading: `core::compare` of a rounded student answer with the exact pulse example, and
/// a whole `grade` line (c2d reference, expression parse, compare, JSON) as `pulso batch`
/// runs it.
fn bench_grading(c: &mut Criterion) {
    use pulso::api::batch::run_line;
    use pulso::api::limits::Limits;
    use pulso::core::compare::{CompareOptions, compare};
    let ts = SampleTime::new(0.5).unwrap();
    let exact = c2d(&tf(&[6.0], &[1.0, 5.0, 4.0], 0.0), ts, Method::Pulse)
        .unwrap()
        .system;
    let student = Tf::new(
        Poly::new(vec![0.94239, 0.0]),
        Poly::new(vec![1.0, -0.74186, 0.082082]),
        Timebase::Discrete(ts),
        0.0,
    )
    .unwrap();
    let mut group = c.benchmark_group("grading");
    group.bench_function("compare_order2", |b| {
        b.iter_batched(
            || (exact.clone(), student.clone()),
            |(r, s)| compare(black_box(&r), black_box(&s), &CompareOptions::default()).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
    let line = br#"{"id":"s1","op":"grade","params":{"op":"c2d","params":{"system":{"expr":"5*exp(-1.3*s)/(s+3)^2"},"ts":1.0,"method":"pulse"},"answer":{"system":"z^-1 * 0.42857 (z + 0.021337) / (z - 0.049787)^2"}}}"#;
    let limits = Limits::default();
    group.bench_function("grade_c2d_line", |b| {
        b.iter(|| serde_json::to_vec(&run_line(black_box(line), Some(1), &limits)).unwrap())
    });
    // the course's operations as problems (issue 15): a steady_state answer with a classic
    // slip (1/Kp: a diagnosis computed), a simulate answer of samples (the reference run and
    // the alternatives of the diagnosis: one sample late, from rest, the free response)
    let steady = br#"{"id":"s2","op":"grade","params":{"op":"steady_state","params":{"plant":{"num":[10],"den":[1,3,2]}},"answer":{"type":0,"kp":5,"errors":{"step":0.2,"ramp":"inf"}}}}"#;
    group.bench_function("grade_steady_state_line", |b| {
        b.iter(|| serde_json::to_vec(&run_line(black_box(steady), Some(1), &limits)).unwrap())
    });
    let sim = br#"{"id":"s3","op":"grade","params":{"op":"simulate","params":{"system":{"num":[1],"den":[1,-0.5],"ts":0.5},"input":{"kind":"step"},"initial":{"output":[1]},"t_final":5},"answer":{"samples":[[0.5,1.2],[1.0,1.4]],"final_value":2}}}"#;
    group.bench_function("grade_simulate_wrong_samples_line", |b| {
        b.iter(|| serde_json::to_vec(&run_line(black_box(sim), Some(1), &limits)).unwrap())
    });
    group.finish();
}

/// The whole step request as the HTTP door serves it, in two halves: the JSON body parsed
/// and executed (validation, simulation, exact events), and the response encoded to JSON
/// (2 000 shortest round-trip floats).
fn bench_step_request(c: &mut Criterion) {
    use pulso::api::limits::Limits;
    use pulso::api::{Op, Request, execute};
    let body = br#"{"system":{"num":[8,18,32],"den":[1,6,14,24]},"t_final":8,"n_points":1000}"#;
    let limits = Limits::default();
    let mut group = c.benchmark_group("step_request");
    group.bench_function("parse_and_execute", |b| {
        b.iter(|| {
            let req = Request::from_slice(Op::Step, black_box(body)).unwrap();
            execute(&req, &limits).unwrap()
        })
    });
    let resp = execute(&Request::from_slice(Op::Step, body).unwrap(), &limits).unwrap();
    group.bench_function("encode_json", |b| {
        b.iter(|| {
            let mut out = Vec::with_capacity(resp.json_size_hint());
            serde_json::to_writer(&mut out, black_box(&resp)).unwrap();
            out
        })
    });
    group.finish();
}

/// simulate of a 4th-order continuous system: every analytic input over 1 000 points
/// against the step response with info of the same system (issue 15: within 1.5x), and a
/// `samples` input of 10 000 and 100 000 points (linear, <= 10 ms).
fn bench_simulate(c: &mut Criterion) {
    use pulso::core::simulate::{Hold, Initial, Input, Signal, simulate};
    let fourth = tf(&[2.0, 3.0, 12.0], &[1.0, 4.0, 12.0, 22.0, 8.0], 0.0);
    let fresh = || {
        Tf::new(
            fourth.num().clone(),
            fourth.den().clone(),
            Timebase::Continuous,
            0.0,
        )
        .unwrap()
    };
    let mut group = c.benchmark_group("simulate_order4");
    let o = StepOptions {
        t_final: Some(10.0),
        n_points: Some(1000),
        ..StepOptions::default()
    };
    group.bench_function("step_with_info_1000", |b| {
        b.iter_batched(
            fresh,
            |g| step(black_box(&g), &o).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
    let dt = 10.0 / 999.0;
    let y0 = [1.0, -0.5, 0.25];
    let inputs = [
        ("impulse", Signal::Impulse { unit_area: false }),
        ("step", Signal::Monomial(0)),
        ("ramp", Signal::Monomial(1)),
        ("monomial3", Signal::Monomial(3)),
        ("exponential", Signal::Exponential(-0.3)),
        (
            "sine",
            Signal::Sine {
                frequency: 2.0,
                phase: 0.5,
            },
        ),
    ];
    for (name, signal) in inputs {
        let input = Input {
            signal,
            amplitude: 1.5,
        };
        group.bench_function(format!("{name}_1000"), |b| {
            b.iter_batched(
                fresh,
                |g| simulate(black_box(&g), &input, &Initial::Rest, dt, 1000).unwrap(),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    let sine = Input {
        signal: Signal::Sine {
            frequency: 2.0,
            phase: 0.5,
        },
        amplitude: 1.5,
    };
    group.bench_function("sine_initial_output_1000", |b| {
        b.iter_batched(
            fresh,
            |g| simulate(black_box(&g), &sine, &Initial::Output(&y0), dt, 1000).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
    for n in [10_000usize, 100_000] {
        let values: Vec<f64> = (0..n).map(|k| ((k * 7919) % 13) as f64 - 6.0).collect();
        for (hname, hold) in [("foh", Hold::Foh), ("zoh", Hold::Zoh)] {
            let input = Input {
                signal: Signal::Samples {
                    values: &values,
                    hold,
                },
                amplitude: 1.0,
            };
            group.bench_function(format!("samples_{hname}_{n}"), |b| {
                b.iter_batched(
                    fresh,
                    |g| simulate(black_box(&g), &input, &Initial::Output(&y0), 1e-3, n).unwrap(),
                    criterion::BatchSize::SmallInput,
                )
            });
        }
    }
    group.finish();
}

/// steady_state of a hybrid loop with a fractional delay (2/(s(s+4)) e^{-0.35s} behind a
/// zoh, D = (1.5z-1.2)/(z-1), T = 1 s), without and with a continuous sensor; issue 15's
/// target is <= 50 us.
fn bench_steady_state(c: &mut Criterion) {
    let tb = Timebase::Discrete(SampleTime::new(1.0).unwrap());
    let ctrl = Tf::new(
        Poly::new(vec![1.5, -1.2]),
        Poly::new(vec![1.0, -1.0]),
        tb,
        0.0,
    )
    .unwrap();
    let mut group = c.benchmark_group("steady_state");
    // the closed loop of the same loop: the hold equivalent and the closed-loop roots that
    // steady_state also computes
    group.bench_function("baseline_feedback_of_the_same_loop", |b| {
        b.iter_batched(
            || LoopSpec {
                plant: tf(&[2.0], &[1.0, 4.0, 0.0], 0.35),
                controller: Some(ctrl.clone()),
                sensor: None,
                sign: -1.0,
                hold: HoldKind::Zoh,
                pade_order: None,
            },
            |spec| feedback(black_box(&spec)).unwrap(),
            criterion::BatchSize::SmallInput,
        )
    });
    // the other loop kinds: discrete (public case pub-steady-discrete-0001) and continuous
    // with a delay (pub-steady-continuous-delay-0001: stability by the argument principle)
    let dtb = Timebase::Discrete(SampleTime::new(0.1).unwrap());
    let dtf = |n: &[f64], d: &[f64]| {
        Tf::new(Poly::new(n.to_vec()), Poly::new(d.to_vec()), dtb, 0.0).unwrap()
    };
    let plain = [
        (
            "discrete",
            dtf(&[0.4266761031203942], &[1.0, -0.5878696731223465]),
            dtf(&[1.5, -1.2], &[1.0, -1.0]),
        ),
        (
            "continuous_delay",
            tf(&[3.25, 8.9375], &[1.0, 4.6875, 0.0], 0.181),
            tf(&[2.288, 3.2672639999999995], &[1.0, 13.51], 0.0),
        ),
    ];
    for (name, plant, controller) in plain {
        group.bench_function(name, |b| {
            b.iter_batched(
                || LoopSpec {
                    plant: plant.clone(),
                    controller: Some(controller.clone()),
                    sensor: None,
                    sign: -1.0,
                    hold: HoldKind::Zoh,
                    pade_order: None,
                },
                |spec| steady_state(black_box(&spec)).unwrap(),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    for (name, sensor) in [
        ("hybrid_zoh_fractional_delay", None),
        (
            "hybrid_zoh_fractional_delay_continuous_sensor",
            Some(tf(&[5.0], &[1.0, 5.0], 0.0)),
        ),
    ] {
        group.bench_function(name, |b| {
            b.iter_batched(
                || LoopSpec {
                    plant: tf(&[2.0], &[1.0, 4.0, 0.0], 0.35),
                    controller: Some(ctrl.clone()),
                    sensor: sensor.as_ref().map(|h| h.with_delay(0.0).unwrap()),
                    sign: -1.0,
                    hold: HoldKind::Zoh,
                    pade_order: None,
                },
                |spec| steady_state(black_box(&spec)).unwrap(),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_c2d,
    bench_feedback,
    bench_margins,
    bench_step,
    bench_step_request,
    bench_grading,
    bench_simulate,
    bench_steady_state
);
criterion_main!(benches);
