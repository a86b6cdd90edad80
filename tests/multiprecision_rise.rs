//! The rigid model's forward sawtooth with a finite rise (`rise_fraction`
//! > 0), in 320-bit floating point, against both engines' f64 results.
//!
//! The derivation (MODEL.md §2, §4, §6): on a piece `u = a + b s`,
//! `V = a - b tau + b s + A e^{-s/tau}` with `A = V(0) - a + b tau`, so
//! `V' = b - (A/tau) e^{-s/tau}` and `V'' = (A/tau^2) e^{-s/tau}`. Without
//! supports or load the force friction must hold is `m1 n d33 V''`, whose
//! size only decays on a piece: a stick can break only where a piece
//! starts (a corner of `u`, where `V''` jumps). In slip the momentum
//! `M v2 - m1 n d33 V'` changes only by friction, so
//! `v2(s) = v2(s0) + c (V'(s) - V'(s0)) - d (Fk/M)(s - s0)`,
//! `c = m1 n d33 / M`: of the form `alpha + beta s + gamma e^{-s/tau}`,
//! with at most one extremum. Its first zero is bracketed on a monotone
//! stretch and bisected to 2^-300; at a zero the stick test decides
//! between stick and reversal. `V` and `V'` are continuous at the corners
//! (no impulses), so a slip runs on across them.
//!
//! Inputs are rounded in f64 as the crate rounds them (`tau = R C`,
//! `G = n d33`, `M`, `Fs = Fk = mu M g`), and the pieces are the crate's:
//! breakpoints `(i + phase)/f` in f64 (for the absolute times), slopes
//! `(u1 - u0)/((p1 - p0)/f)` over pieces `(p1 - p0)/f` long in f64, the
//! same in every period; everything else is exact.
//!
//! Soak: `STICKSLIP_SOAK=1` runs 1,000 cycles instead of 100 (ten times
//! the time).

#[path = "common/hp.rs"]
mod hp;

mod common;

use common::{Tol, assert_close};

use hp::{Hp, Worst};
use stickslip::Scenario;
use stickslip::report::Report;
use stickslip::scenario::{DriveDirection, EngineKind};
use stickslip::vocabulary::EventKind;

/// The reference run: events `(kind, t, x2)`, and per cycle `x2(t_i)`.
struct Reference {
    events: Vec<(EventKind, Hp, Hp)>,
    x2_start: Vec<Hp>,
}

/// A slip's `d v2(s)` on a piece: `alpha + beta s + gamma e^{-s/tau}`.
struct ExpLinear<'a> {
    alpha: Hp,
    beta: Hp,
    gamma: Hp,
    tau: &'a Hp,
}

impl ExpLinear<'_> {
    fn value(&self, s: &Hp) -> Hp {
        &self.alpha + &self.beta * s + &self.gamma * (-(s / self.tau)).exp()
    }

    fn slope(&self, s: &Hp) -> Hp {
        &self.beta - &self.gamma / self.tau * (-(s / self.tau)).exp()
    }

    /// The first zero in `(lo, hi]` of `value` (positive just after `lo`),
    /// if any: on the monotone stretches either side of the extremum.
    fn first_zero(&self, lo: &Hp, hi: &Hp) -> Option<Hp> {
        let mut cuts = vec![lo.clone()];
        // The slope is monotone: its sign change, if any, is the extremum.
        if let Some(x) = bisect(lo, hi, |s| self.slope(s)) {
            cuts.push(x);
        }
        cuts.push(hi.clone());
        for w in cuts.windows(2) {
            if !self.value(&w[1]).is_positive() {
                return bisect(&w[0], &w[1], |s| self.value(s)).or(Some(w[1].clone()));
            }
        }
        None
    }
}

/// Bisection of a monotone `f` on `[lo, hi]` to `2^-300` of `hi`: the
/// point where its sign changes, if `f(lo)` and `f(hi)` differ in sign.
fn bisect(lo: &Hp, hi: &Hp, f: impl Fn(&Hp) -> Hp) -> Option<Hp> {
    let (flo, fhi) = (f(lo), f(hi));
    if flo.is_positive() == fhi.is_positive() || flo.is_zero() {
        return None;
    }
    let (mut a, mut b) = (lo.clone(), hi.clone());
    let half = Hp::f(0.5);
    let tiny = &hi.abs() * &Hp::f(2f64.powi(-300));
    while tiny.lt(&(&b - &a)) {
        let m = &half * (&a + &b);
        if f(&m).is_positive() == flo.is_positive() {
            a = m;
        } else {
            b = m;
        }
    }
    Some(b)
}

fn reference(s: &Scenario) -> Reference {
    let sup = &s.supports;
    assert_eq!((sup.k1, sup.c1, sup.k3, sup.c3), (0.0, 0.0, 0.0, 0.0));
    assert_eq!((s.environment.incline, s.environment.load), (0.0, 0.0));
    assert_eq!(s.friction.mu_static, s.friction.mu_kinetic);
    assert_eq!(s.drive.direction, DriveDirection::Forward);
    let r = s.drive.rise_fraction;
    assert!(r > 0.0 && s.initial.is_none());
    let m64 = s.masses.m1 + s.masses.m2;
    let fk64 = s.friction.mu_kinetic * (m64 * s.environment.g);
    let (tau, m1, m) = (Hp::f(s.tau()), Hp::f(s.masses.m1), Hp::f(m64));
    let (fk, gain) = (Hp::f(fk64), Hp::f(s.gain()));
    let c = &m1 * &gain / &m;
    let decel = &fk / &m;
    let f = s.drive.frequency;
    let amplitude = s.drive.amplitude;
    let zero = Hp::f(0.0);
    let half = Hp::f(0.5);
    let mut out = Reference {
        events: Vec::new(),
        x2_start: Vec::new(),
    };
    // State: V, V' at the piece start, x2, v2, slip direction (0: stick).
    let (mut v, mut vd) = (zero.clone(), zero.clone());
    let (mut x2, mut v2, mut dir) = (zero.clone(), zero.clone(), 0.0f64);
    for i in 0..s.drive.cycles {
        out.x2_start.push(x2.clone());
        for (p0, p1, u0, u1) in [(0.0, r, 0.0, amplitude), (r, 1.0, amplitude, 0.0)] {
            let t0 = (i as f64 + p0) / f;
            let b = Hp::f((u1 - u0) / ((p1 - p0) / f));
            let len = Hp::f((p1 - p0) / f);
            let a_ = &v - Hp::f(u0) + &b * &tau;
            // V(s), V'(s), V''(s) on this piece.
            let vv = |s: &Hp| Hp::f(u0) - &b * &tau + &b * s + &a_ * (-(s / &tau)).exp();
            let vdv = |s: &Hp| &b - &a_ / &tau * (-(s / &tau)).exp();
            let force = |s: &Hp| &m1 * &gain * (&a_ / (&tau * &tau)) * (-(s / &tau)).exp();
            let mut s0 = zero.clone();
            // A stick breaks only here, where the piece starts.
            if dir == 0.0 {
                let f0 = force(&s0);
                if fk.lt(&f0.abs()) {
                    dir = if f0.is_positive() { 1.0 } else { -1.0 };
                    out.events
                        .push((EventKind::StickToSlip, Hp::f(t0), x2.clone()));
                }
            }
            while dir != 0.0 {
                let d = Hp::f(dir);
                // d v2(s) = d (v2(s0) - c V'(s0) + c b) - (Fk/M)(s - s0) - d c A/tau e^{-s/tau}.
                let g = ExpLinear {
                    alpha: &d * (&v2 - &c * vdv(&s0) + &c * &b) + &decel * &s0,
                    beta: -decel.clone(),
                    gamma: -(&d * &c * &a_ / &tau),
                    tau: &tau,
                };
                let x_at = |s: &Hp| {
                    let ds = s - &s0;
                    &x2 + (&v2 - &c * vdv(&s0)) * &ds + &c * (vv(s) - vv(&s0))
                        - &d * &half * &decel * &ds * &ds
                };
                let Some(se) = g.first_zero(&s0, &len) else {
                    // Slipping through the corner.
                    x2 = x_at(&len);
                    v2 = &d * g.value(&len);
                    break;
                };
                x2 = x_at(&se);
                v2 = zero.clone();
                let fe = force(&se);
                let t = Hp::f(t0) + &se;
                if fk.lt(&fe.abs()) {
                    dir = if fe.is_positive() { 1.0 } else { -1.0 };
                    out.events.push((EventKind::Reversal, t, x2.clone()));
                } else {
                    dir = 0.0;
                    out.events.push((EventKind::SlipToStick, t, x2.clone()));
                }
                s0 = se;
            }
            v = vv(&len);
            vd = vdv(&len);
        }
    }
    let _ = vd;
    out.x2_start.push(x2);
    out
}

/// Worst distances of a report from the reference.
#[derive(Debug, Default)]
struct Measured {
    times: Worst,
    steps: Worst,
    positions: Worst,
}

#[track_caller]
fn measure(report: &Report, want: &Reference) -> Measured {
    let kinds: Vec<_> = report.events.iter().map(|e| e.kind).collect();
    let want_kinds: Vec<_> = want.events.iter().map(|e| e.0).collect();
    assert_eq!(kinds, want_kinds, "event kinds");
    let mut m = Measured::default();
    let x_scale = want
        .x2_start
        .iter()
        .map(|x| x.to_f64().abs())
        .fold(0.0, f64::max);
    for (e, (_, t, x)) in report.events.iter().zip(&want.events) {
        m.times.note(e.t, t, t.to_f64().max(1e-3));
        m.positions.note(e.x2, x, x_scale);
    }
    for (i, c) in report.cycles.iter().enumerate() {
        let step = &want.x2_start[i + 1] - &want.x2_start[i];
        m.steps.note(c.step, &step, step.to_f64());
        m.positions.note(c.x2_start, &want.x2_start[i], x_scale);
    }
    m
}

fn scenario(engine: EngineKind, rise: f64, cycles: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.solver.engine = engine;
    s.drive.rise_fraction = rise;
    s.drive.cycles = cycles;
    s
}

/// Cycles per run: long enough that a step's resolution, and the drive's,
/// would show a dependence on the run's length (x2 reaches 0.24 mm, the
/// absolute time 0.1 s); ten times that in a soak.
fn cycles() -> u64 {
    if common::soak() { 1000 } else { 100 }
}

#[test]
fn finite_rise_matches_multiprecision() {
    // Measured over 300 cycles (release build), both engines, rise 0.05
    // and 0.02: event times within 3.9e-15 relative (22 ulps), steps within
    // 1.5e-15 (7 ulps), positions within 1.3e-15 of the largest. Before
    // the steps were measured in a frame that moves with the slider, and
    // before every period's pieces had the same length, the steps were off
    // by 2.6e-14 (exact) and 9.9e-14 (adaptive) at 300 cycles, growing
    // with the run as the ulp of x2 does, and by up to 5e-13 in cycles
    // whose breakpoints rounded unluckily. Bounds: the measured values
    // with a margin of about 3.
    for rise in [0.05, 0.02] {
        let want = reference(&scenario(EngineKind::Exact, rise, cycles()));
        for engine in [EngineKind::Exact, EngineKind::Adaptive] {
            let report = stickslip::run(&scenario(engine, rise, cycles())).unwrap();
            let m = measure(&report, &want);
            eprintln!("rise {rise} {engine:?}: {m:?}");
            assert_close(
                m.times.rel,
                0.0,
                Tol::Abs(1e-14),
                format_args!("rise {rise} {engine:?}: times"),
            );
            assert_close(
                m.steps.rel,
                0.0,
                Tol::Abs(5e-15),
                format_args!("rise {rise} {engine:?}: steps"),
            );
            assert_close(
                m.positions.rel,
                0.0,
                Tol::Abs(4e-15),
                format_args!("rise {rise} {engine:?}: positions"),
            );
        }
    }
}

#[test]
fn finite_rise_forward_backward_mirror() {
    // With symmetric friction and no supports the backward drive is
    // U - u(t) shifted in time: the periodic step flips sign exactly
    // (tests/properties.rs). Measured: 1.4e-15 relative at 10, 150 and
    // 1,000 cycles on both engines; it was 4.1e-13 at 10 cycles and
    // 1.7e-11 at 150, from pieces whose lengths were differences of late
    // absolute breakpoints. Bound: 5e-15.
    for rise in [0.05, 0.02] {
        for engine in [EngineKind::Exact, EngineKind::Adaptive] {
            let forward = stickslip::run(&scenario(engine, rise, cycles())).unwrap();
            let mut s = scenario(engine, rise, cycles());
            s.drive.direction = DriveDirection::Backward;
            let backward = stickslip::run(&s).unwrap();
            let (f, b) = (forward.steady_step, backward.steady_step);
            assert_close(
                -b,
                f,
                Tol::Rel(5e-15),
                format_args!("rise {rise} {engine:?}: the backward step, mirrored"),
            );
        }
    }
}

#[test]
fn every_period_has_the_same_pieces() {
    // A piece's length is its phase span over f, not the difference of
    // its absolute breakpoints, whose ulp grows with the run.
    let s = scenario(EngineKind::Exact, 0.05, 100_000);
    let drive = stickslip::internals::drive::Drive::new(&s.drive, &s.piezo);
    let mut piece = Some(drive.first_piece());
    let mut first = Vec::new();
    while let Some(p) = piece {
        if p.period == 0 {
            first.push(p.duration());
        } else {
            assert_eq!(
                p.duration(),
                first[p.segment],
                "period {} segment {}",
                p.period,
                p.segment
            );
        }
        piece = drive.next_piece(&p);
    }
}
