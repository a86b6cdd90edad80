//! The rigid model's ideal forward sawtooth, evaluated in 320-bit floating
//! point (`astro-float`), against the engines' f64 results: "Rigid Table 1:
//! event times and steps within 1e-13 relative of the multi-precision values".
//!
//! The derivation is the one of `tests/closed_forms.rs` (`sawtooth_cycle`),
//! from MODEL.md §2, §4, §6, §7, but its root equations are solved here by
//! Newton's method in high precision instead of with Lambert's W in f64,
//! and the cycles are chained exactly: each cycle starts from the previous
//! cycle's `V(T)`, `V'(T)` and position.
//!
//! Inputs. The scenario's f64 numbers convert to high precision exactly.
//! The crate rounds a few derived inputs in f64 before it uses them, and so
//! does the reference, in the same order, so that like is compared with
//! like: `tau = R * C`, `G = n * d33`, `M = m1 + m2`,
//! `Fk = Fs = mu * ((m1 + m2) * g)` (src/friction/mod.rs: `N = M g cos(0) + 0`)
//! and the edge times `t_i = (i as f64) / f`. Everything else, the period
//! `T = 1/f` and the ramp's slope `-U f` included, is exact.
//!
//! Measured (release build): the exact engine meets 1e-13 with a margin
//! of 5x or more on every scenario here, typically at 1e-15 (a few to a few
//! dozen ulps); the tables are at the two engine tests below. Where its
//! error comes from, and where 1e-13 stops holding, is at
//! `exact_engine_error_after_a_sharp_edge_is_set_by_the_event_width`.

#[path = "common/hp.rs"]
mod hp;

mod common;

use common::{Tol, assert_close};

use hp::{Hp, Worst};
use stickslip::Scenario;
use stickslip::report::Report;
use stickslip::scenario::{DriveDirection, EngineKind, ModelKind, Shape};
use stickslip::vocabulary::EventKind;

/// Newton's method for `f(s) = 0` from `s0`, `f` returning `(f, f')`. The
/// callers start on the side where the convex `f` makes Newton monotone;
/// stops when the step is below `2^-300` of `s`.
fn newton(s0: Hp, f: impl Fn(&Hp) -> (Hp, Hp)) -> Hp {
    let tiny = Hp::f(2f64.powi(-300));
    let mut s = s0;
    for _ in 0..200 {
        let (v, d) = f(&s);
        let ds = v / d;
        s = &s - &ds;
        if !(&s.abs() * &tiny).lt(&ds.abs()) {
            return s;
        }
    }
    panic!("Newton did not converge");
}

/// The high-precision run: every event `(kind, t)`, and per cycle
/// `x2(t_i)` and the step.
struct Reference {
    events: Vec<(EventKind, Hp)>,
    x2_start: Vec<Hp>,
    steps: Vec<Hp>,
    /// `x2` after each event (the slider's position is continuous).
    event_x2: Vec<Hp>,
}

/// The derivation applies to this family only; refuse anything else.
fn assert_in_family(s: &Scenario) {
    assert_eq!(s.model, ModelKind::Rigid);
    assert_eq!(s.drive.shape, Shape::Sawtooth);
    assert_eq!(s.drive.direction, DriveDirection::Forward);
    assert_eq!(s.drive.rise_fraction, 0.0);
    let sup = &s.supports;
    assert_eq!((sup.k1, sup.c1, sup.k3, sup.c3), (0.0, 0.0, 0.0, 0.0));
    assert_eq!((s.environment.incline, s.environment.load), (0.0, 0.0));
    assert_eq!(s.friction.spring_compression, 0.0);
    assert_eq!(s.friction.mu_static, s.friction.mu_kinetic);
    assert!(s.friction.mu_static_backward.is_none() && s.friction.mu_kinetic_backward.is_none());
    assert!(s.initial.is_none(), "the derivation starts from rest");
}

/// Cycle by cycle, from rest (MODEL.md §2, §4): on the falling ramp
/// `u = U - (U/T) s`, with `alpha = U + U tau/T`, `b = -U/T`, `A = alpha - V_k`,
/// `V(s) = alpha + b s - A e^{-s/tau}`, `V' = b + A/tau e^{-s/tau}`,
/// `V'' = -A/tau^2 e^{-s/tau}`. The edge makes `v2` jump to
/// `c (V'(0) - V'_before)`, `c = m1 G / M` (momentum `M v2 - m1 G V'` is
/// conserved); in forward slip `v2 = c (V' - V'_before) - Fk s/M` until the
/// reversal at `s1`, then `v2 = c (V' - V'(s1)) + Fk (s - s1)/M` until the
/// stick at `s2`; both `v2` are convex in `s`.
fn reference(s: &Scenario) -> Reference {
    assert_in_family(s);
    // Derived inputs rounded in f64 exactly as the crate forms them.
    let tau64 = s.piezo.resistance * s.piezo.capacitance;
    let gain64 = f64::from(s.piezo.layers) * s.piezo.d33;
    let m64 = s.masses.m1 + s.masses.m2;
    let normal64 = m64 * s.environment.g * s.environment.incline.cos()
        + s.friction.spring_stiffness * s.friction.spring_compression;
    let fk64 = s.friction.mu_kinetic * normal64;
    let fs64 = s.friction.mu_static * normal64;
    assert_eq!((tau64, gain64), (s.tau(), s.gain()));
    assert_eq!(normal64, m64 * s.environment.g, "cos(0) = 1, no spring");

    let (tau, gain, m, fk, fs) = (
        Hp::f(tau64),
        Hp::f(gain64),
        Hp::f(m64),
        Hp::f(fk64),
        Hp::f(fs64),
    );
    let m1 = Hp::f(s.masses.m1);
    let u = Hp::f(s.drive.amplitude);
    let f = Hp::f(s.drive.frequency);
    let period = Hp::f(1.0) / &f;
    let b = -(&u * &f);
    let alpha = &u + &u * &tau * &f;
    let c = &m1 * &gain / &m;
    let decel = &fk / &m;
    let zero = Hp::f(0.0);
    let half = Hp::f(0.5);

    let mut out = Reference {
        events: Vec::new(),
        x2_start: Vec::new(),
        steps: Vec::new(),
        event_x2: Vec::new(),
    };
    // At rest before t = 0: V = V' = 0, x2 = 0.
    let (mut vk, mut vdot_before, mut x0) = (zero.clone(), zero.clone(), zero.clone());
    for i in 0..s.drive.cycles {
        let t_edge = Hp::f(i as f64 / s.drive.frequency);
        let a = &alpha - &vk;
        let ex = |t: &Hp| (-(t / &tau)).exp();
        let v = |t: &Hp| &alpha + &b * t - &a * ex(t);
        let vd = |t: &Hp| &b + &a / &tau * ex(t);
        let vdd = |t: &Hp| -(&a / (&tau * &tau) * ex(t));

        // The edge: v2 jumps to a positive value (forward slip).
        let v2_edge = &c * (vd(&zero) - &vdot_before);
        assert!(
            zero.lt(&v2_edge),
            "cycle {i}: the edge must start a forward slip"
        );

        // Forward slip: v2 = c (V' - V'_before) - Fk s/M is convex and
        // decreasing, so Newton from s = 0 rises monotonically to its root.
        let s1 = newton(zero.clone(), |t| {
            let e = ex(t);
            let val = &c * (&b + &a / &tau * &e - &vdot_before) - &decel * t;
            let der = -(&c * &a / (&tau * &tau) * &e) - &decel;
            (val, der)
        });
        let x_s1 = &c * (v(&s1) - &vk - &vdot_before * &s1) - &half * &decel * &s1 * &s1;
        // Reversal: at v2 = 0 the non-friction force m1 G V'' exceeds Fs backwards.
        let force_s1 = &m1 * &gain * vdd(&s1);
        assert!(
            force_s1.lt(&(-&fs)),
            "cycle {i}: no reversal at s1 (force {} vs Fs {})",
            force_s1.to_f64(),
            fs64
        );

        // Backward slip: v2 = c (V' - V'(s1)) + Fk (s - s1)/M, convex, zero at
        // s1 and falling there. Dropping its positive exponential term gives
        // a lower bound that vanishes at s_hi, so s2 <= s_hi, and Newton from
        // s_hi falls monotonically onto s2.
        let vd_s1 = vd(&s1);
        let s_hi = &s1 + &c * (&vd_s1 - &b) / &decel;
        let s2 = newton(s_hi, |t| {
            let e = ex(t);
            let val = &c * (&b + &a / &tau * &e - &vd_s1) + &decel * (t - &s1);
            let der = -(&c * &a / (&tau * &tau) * &e) + &decel;
            (val, der)
        });
        assert!(s1.lt(&s2), "cycle {i}: s2 must follow s1");
        // The stick must come before the next edge, and hold until it:
        // |m1 G V''| <= Fs at s2, and |V''| only decays afterwards.
        assert!(
            s2.lt(&period),
            "cycle {i}: the slider must stick before the next edge"
        );
        let force_s2 = (&m1 * &gain * vdd(&s2)).abs();
        assert!(!fs.lt(&force_s2), "cycle {i}: stick does not hold at s2");
        let d12 = &s2 - &s1;
        let step = &x_s1 + &c * (v(&s2) - v(&s1) - &vd_s1 * &d12) + &half * &decel * &d12 * &d12;

        out.events.push((EventKind::Impulse, t_edge.clone()));
        out.events.push((EventKind::Reversal, &t_edge + &s1));
        out.events.push((EventKind::SlipToStick, &t_edge + &s2));
        out.event_x2.push(x0.clone());
        out.event_x2.push(&x0 + &x_s1);
        out.event_x2.push(&x0 + &step);
        out.x2_start.push(x0.clone());
        out.steps.push(step.clone());
        x0 = &x0 + &step;
        // The next cycle starts where this ramp ends, at the exact T. (The
        // crate's pieces run from one f64 edge to the next, with the slope
        // -U / fl(1/f); taking that f64 T and slope here instead moves every
        // measured maximum below by less than 0.2 ulp.)
        let (v_end, vd_end) = (v(&period), vd(&period));
        vk = v_end;
        vdot_before = vd_end;
    }
    out
}

#[derive(Debug, Default)]
struct Measured {
    times: Worst,
    /// Times since the cycle's edge, relative to themselves (stricter than `times`).
    offsets: Worst,
    steps: Worst,
    positions: Worst,
}

/// Compares a report with the reference: kinds exactly, event times
/// within `bound` relative, steps within `bound` relative, positions
/// within `bound` of the largest position.
#[track_caller]
fn compare(name: &str, report: &Report, want: &Reference, bound: f64) -> Measured {
    let mut m = Measured::default();
    let kinds: Vec<_> = report.events.iter().map(|e| e.kind).collect();
    let want_kinds: Vec<_> = want.events.iter().map(|e| e.0).collect();
    assert_eq!(kinds, want_kinds, "{name}: event kinds");
    assert_eq!(report.cycles.len(), want.steps.len(), "{name}: cycles");

    let x_scale = want
        .event_x2
        .iter()
        .map(|x| x.to_f64().abs())
        .fold(0.0, f64::max);
    for (k, (e, (_, t))) in report.events.iter().zip(&want.events).enumerate() {
        let edge = want.events[k - k % 3].1.to_f64();
        if k % 3 == 0 {
            // Edges are breakpoints, placed at (i as f64)/f to the bit.
            assert_eq!(e.t, edge, "{name}: event {k} at the edge");
            assert_eq!(e.t, t.to_f64());
        } else {
            let rel = m.times.note(e.t, t, t.to_f64());
            assert_close(
                rel,
                0.0,
                Tol::Abs(bound),
                format_args!(
                    "{name}: event {k} ({:?}) at {} vs {}: {rel:e} relative",
                    e.kind,
                    e.t,
                    t.to_f64()
                ),
            );
            // Not asserted: the offset from the edge, t - t_i, rounds t_i away.
            let offset = t - &Hp::f(edge);
            m.offsets.note(e.t - edge, &offset, offset.to_f64());
        }
        let rel = m.positions.note(e.x2, &want.event_x2[k], x_scale);
        assert_close(
            rel,
            0.0,
            Tol::Abs(bound),
            format_args!(
                "{name}: event {k} x2 {} vs {}: {rel:e} of the largest",
                e.x2,
                want.event_x2[k].to_f64()
            ),
        );
    }
    for (i, c) in report.cycles.iter().enumerate() {
        let rel = m.steps.note(c.step, &want.steps[i], want.steps[i].to_f64());
        assert_close(
            rel,
            0.0,
            Tol::Abs(bound),
            format_args!(
                "{name}: cycle {i} step {} vs {}: {rel:e} relative",
                c.step,
                want.steps[i].to_f64()
            ),
        );
        let rel = m.positions.note(c.x2_start, &want.x2_start[i], x_scale);
        assert_close(
            rel,
            0.0,
            Tol::Abs(bound),
            format_args!(
                "{name}: cycle {i} x2_start {} vs {}: {rel:e} of the largest",
                c.x2_start,
                want.x2_start[i].to_f64()
            ),
        );
    }
    eprintln!("{name}: {m:?}");
    m
}

/// Table 1 (MODEL.md §8), 3 cycles, with the given engine.
fn table1(engine: EngineKind) -> Scenario {
    let mut s = Scenario::table1();
    s.solver.engine = engine;
    s.drive.cycles = 3;
    s
}

/// The scenarios: Table 1; the prototype (MODEL.md §8: m1 4.18 g, m2 3.12 g,
/// 90 V); a fast, small-RC drive (R 20 ohm so tau 3.6 us, 2.5 kHz, mu 0.2;
/// with Table 1's masses and 150 V its backward slip outlasts the period,
/// so 30 V and 2 g / 6 g); a slow RC (R 200 ohm, tau 36 us, 500 Hz, 100 V, mu 0.2).
fn scenarios() -> Vec<(&'static str, Scenario)> {
    let mut out = vec![("table1", table1(EngineKind::Exact))];

    let mut s = table1(EngineKind::Exact);
    s.masses.m1 = 4.18e-3;
    s.masses.m2 = 3.12e-3;
    s.drive.amplitude = 90.0;
    out.push(("prototype", s));

    let mut s = table1(EngineKind::Exact);
    s.masses.m1 = 2.0e-3;
    s.masses.m2 = 6.0e-3;
    s.drive.amplitude = 30.0;
    s.piezo.resistance = 20.0;
    s.drive.frequency = 2500.0;
    s.friction.mu_static = 0.2;
    s.friction.mu_kinetic = 0.2;
    out.push(("fast_rc", s));

    let mut s = table1(EngineKind::Exact);
    s.drive.amplitude = 100.0;
    s.piezo.resistance = 200.0;
    s.drive.frequency = 500.0;
    s.friction.mu_static = 0.2;
    s.friction.mu_kinetic = 0.2;
    out.push(("slow_rc", s));
    out
}

#[test]
fn reference_solves_its_own_equations() {
    // Table 1, cycle 0 from rest: the jump is m1/M G U/tau = 0.214480874 m/s
    // (MODEL.md §8), and the Lambert-W closed form of tests/closed_forms.rs
    // puts the reversal at 48.376 us and the stick at 883.84 us.
    let r = reference(&table1(EngineKind::Exact));
    let t: Vec<f64> = r.events.iter().map(|e| e.1.to_f64()).collect();
    // To half a unit of the quoted digits.
    assert_close(t[1], 4.837648e-5, Tol::Abs(5e-12), "reversal");
    assert_close(t[2], 8.838387e-4, Tol::Abs(5e-11), "stick");
    // Cycles 1 and 2 start from V_k that agree to e^{-T/tau} = 5.2e-41: the
    // same step to far beyond f64 (measured 7.4e-42 relative).
    let d = (&r.steps[1] - &r.steps[2]).abs() / r.steps[2].abs();
    assert_close(d.to_f64(), 0.0, Tol::Abs(5e-41), "steps of cycles 1 and 2");
}

#[test]
fn exact_engine_matches_multiprecision() {
    // Measured maxima, relative (in ulps of the f64 value), exact engine:
    //   scenario    event times      t - t_i (*)      steps            positions (**)
    //   table1      1.5e-15 (8)      1.2e-14 (65)     7.7e-17 (0.4)    6.7e-17 (0.5)
    //   prototype   5.3e-15 (28)     4.2e-14 (225)    1.5e-15 (13)     1.1e-15 (6)
    //   fast_rc     1.8e-14 (125)    2.5e-14 (192)    3.7e-14 (188)    7.9e-15 (188)
    //   slow_rc     3.8e-16 (2)      3.8e-15 (25)     4.0e-16 (3)      2.8e-16 (2)
    // (since events are located in the time within the cycle and steps
    // measured from the slider's place at the cycle's start; the last
    // digits move with the engine's brackets.)
    // (*) t - t_i relative to itself, not asserted: t_i's rounding is
    // folded in, and the event bracket is as wide as 4 eps max(t, T).
    // (**) relative to the largest position, ulps of the position itself.
    // The worst event times are the sticks (slip_to_stick), 5..22 bracket
    // widths off: see the sharp-edge test below for why.
    // Bounds: each scenario's worst, with a margin of 2.7-8x.
    for (name, s) in scenarios() {
        let bound = match name {
            "table1" => 1e-14,
            "prototype" => 3e-14,
            "fast_rc" => 1e-13,
            _ => 3e-15,
        };
        let want = reference(&s);
        let report = stickslip::run(&s).unwrap();
        compare(name, &report, &want, bound);
    }
}

#[test]
fn adaptive_engine_matches_multiprecision() {
    // The adaptive engine at its defaults (dopri5, rtol 1e-10): in slip the
    // rigid model integrates momentum, which is polynomial in t here, so
    // the integrator is exact up to rounding; what is left is event location.
    // Measured: event times 1.5e-15 (8 ulps), steps 7.7e-17, positions
    // 6.7e-17 of the largest (7.5e-14, 1.4e-13 and 2.9e-14 while events
    // were located to 4 ulp of the absolute time and steps were differences
    // of absolute positions). Bound 1e-14, six times the worst.
    let s = table1(EngineKind::Adaptive);
    let want = reference(&s);
    let report = stickslip::run(&s).unwrap();
    compare("table1 adaptive", &report, &want, 1e-14);
}

#[test]
fn exact_engine_error_after_a_sharp_edge_is_set_by_the_event_width() {
    // Not a requirement of the issue: where the exact engine's 1e-13 ends.
    // tau = 0.9 us (R 5 ohm), T = 20 ms (50 Hz), mu = 0.01: the edge throws
    // the slider to 2.57 m/s, the reversal comes 9 us later while v2 still
    // falls at a2 ~ -128 m/s^2, and the backward slip that follows lasts
    // 1.2 ms at Fk/M = 0.098 m/s^2. Measured: event times 3.0e-13
    // relative (1,700 ulps), steps 6.9e-15, positions 4.6e-15 of the largest
    // (9.8e-12, 6.1e-13 and 2.0e-13 while brackets were 4 ulp of the
    // absolute time).
    //
    // The closed-form propagation is not the cause (its exp(B h) matches a
    // 320-bit exponential of the same matrix to the last bit). The event
    // was, before a reversal kept its located state and brackets were
    // taken in the time within the cycle:
    // the engine brackets the reversal to 4 eps max(t, T) = 1.8e-17 s, takes
    // the bracket's far side te, and restarts the new slip from v2 = 0 there
    // (Engine::cross, VelocityZero -> hold), while the true v2(te) is
    // a2 (te - s1) ~ 1.2e-15 m/s. That error stays in the momentum through
    // the whole backward slip (measured along the trajectory: 1.151e-15 m/s,
    // constant) and moves the stick by 1.2e-15 / 0.098 = 1.2e-14 s. The same
    // mechanism gives the sticks' 5..22 bracket widths in the table above,
    // and, since the bracket grows with t, a step error that grows with the
    // cycle index (Table 1's step was off by 2.6e-13 at cycle 300), until
    // brackets became 4 ulp of the time within the cycle
    // (`long_runs_keep_the_steps_resolution`).
    let mut s = table1(EngineKind::Exact);
    s.piezo.resistance = 5.0;
    s.drive.frequency = 50.0;
    s.friction.mu_static = 0.01;
    s.friction.mu_kinetic = 0.01;
    let want = reference(&s);
    let report = stickslip::run(&s).unwrap();
    compare("sharp_edge_long_period", &report, &want, 1e-12);
}

#[test]
fn long_runs_keep_the_steps_resolution() {
    // The step of cycle i was the difference of two f64 positions of the
    // travelled distance, and events were located to 4 ulp of the absolute
    // time: Table 1's step was off by 2e-14 at cycle 30, 2.6e-13 at cycle
    // 300 and 4.0e-13 at cycle 1000 (exact engine). With the positions
    // measured from the slider's place at each cycle's start and events
    // located in the time within the cycle, 300 cycles are as exact as 3.
    // Measured over 300 cycles: event times 1.5e-15 relative (8 ulps) on
    // both engines, steps 7.7e-17 (exact) and 1.9e-16 (adaptive), positions
    // 2.4e-16 of the largest. Bound 5e-15, three times the worst.
    for engine in [EngineKind::Exact, EngineKind::Adaptive] {
        let mut s = table1(engine);
        s.drive.cycles = 300;
        let want = reference(&s);
        let report = stickslip::run(&s).unwrap();
        compare("table1 300 cycles", &report, &want, 5e-15);
    }
}
