//! The compliant model (MODEL.md §5) under the ideal sawtooth, integrated in
//! 320-bit floating point (`astro-float`), against the exact engine's f64
//! report: event times, the slider's position at each event, and the
//! cycle steps. `tests/compliant.rs` checks the exact engine against DOP853
//! at rtol 1e-13/1e-14, whose own error (~2e-15 s) hides the engine's; this
//! reference has none at that level, so what it measures is the engine's.
//!
//! The reference is written from MODEL.md alone (§2 drive and RC, §3
//! friction, §5 equations, §6 transitions), not from the crate's matrices:
//! each mode is a linear ODE forced by `1, s, exp(-s/tau)`, and it is
//! propagated by its own Taylor series (`TERMS` terms over sub-steps of at
//! most `H`, every step checked to have truncated below 1e-50 of its
//! largest term). Every guard crossing is bracketed on sub-samples of each
//! step and refined by safeguarded Newton on the step's guard polynomial to
//! ~1e-85 of the step; each mode starts from the high-precision state at the
//! previous event. The reference decides every transition itself (MODEL.md
//! §6: the first guard to cross, and at `v2 = 0` the force against `Fs`);
//! the engine's log must name the same sequence of kinds and modes.
//!
//! Inputs. The scenario's f64 numbers convert to high precision exactly.
//! The crate rounds a few derived inputs in f64 before it uses them, and so
//! does the reference, in the same order, as `tests/multiprecision.rs` does:
//! `tau = R * C`, `G = n * d33`, `N = (m1 + m2) * g * cos(0) + k_spring * 0`,
//! `Fs = mu_s * N`, `Fk = mu_k * N` (src/friction/mod.rs) and the edge times
//! `t_i = (i as f64) / f` (src/drive/mod.rs). Everything else is exact: the
//! period `T = 1/f`, the ramp's slope `U f`, `V` carried from piece to piece,
//! and the masses (the crate multiplies by `fl(1/m1)`, `fl(1/m2)`; that
//! rounding is the engine's, not the scenario's, and is measured with it:
//! taking those inverses here instead moves every maximum below by < 0.1%).
//!
//! The start (MODEL.md §5, src/model/compliant.rs): without `initial`, at
//! rest in static equilibrium, `x1 = -m1 g sin(incline) / (kp + k1)`, which
//! is 0 on the level: everything at rest at the origin, the slider held.

#[path = "common/hp.rs"]
mod hp;

mod common;

use common::{Tol, assert_close};

use std::time::Instant;

use hp::{Hp, Worst};
use stickslip::Scenario;
use stickslip::report::Report;
use stickslip::scenario::{DampingForm, DriveDirection, EngineKind, ModelKind, Shape};
use stickslip::vocabulary::EventKind;
use stickslip::vocabulary::Mode;

/// Taylor terms per sub-step (powers 0..TERMS-1 of the step).
const TERMS: usize = 36;
/// Longest sub-step, s. The stiffest rate is the stack's ringing,
/// `omega = sqrt(kp (1/m1 + 1/m2)) = 3.4e5 /s` (54 kHz) for Table 1, so
/// `omega H = 0.34` and the terms fall like `0.34^k / k!`: the last one
/// (k = 35) at ~4e-57 of the first. Each step asserts its last term is
/// below `TAIL` of its largest, so a device whose rates are faster fails
/// loudly rather than being integrated short.
const H: f64 = 1e-6;
const TAIL: f64 = 1e-50;
/// Guard samples per step: a crossing is bracketed between two of them.
/// A guard that crossed twice between samples (0.25 us apart, against the
/// ringing's 18.5 us) would be missed here, and the engine, whose isolation
/// is proven, would then disagree on the event kinds.
const SAMPLES: usize = 4;

/// The device's parameters in high precision.
struct Device {
    m1: Hp,
    m2: Hp,
    kp: Hp,
    cp: Hp,
    elastic: bool,
    gain: Hp,
    tau: Hp,
    fs: Hp,
    fk: Hp,
    period: Hp,
    /// `u` at a piece's start and its slope (the same every period).
    a: Hp,
    b: Hp,
}

/// The derivation covers this family: the ideal sawtooth, either way, on the
/// level, without supports, load or spring, one friction per direction.
fn assert_in_family(s: &Scenario) {
    assert_eq!(s.model, ModelKind::Compliant);
    assert_eq!(s.drive.shape, Shape::Sawtooth);
    assert_eq!(s.drive.rise_fraction, 0.0);
    let sup = &s.supports;
    assert_eq!((sup.k1, sup.c1, sup.k3, sup.c3), (0.0, 0.0, 0.0, 0.0));
    assert_eq!((s.environment.incline, s.environment.load), (0.0, 0.0));
    assert_eq!(s.friction.spring_compression, 0.0);
    assert!(s.friction.mu_static_backward.is_none() && s.friction.mu_kinetic_backward.is_none());
    assert!(s.initial.is_none(), "the derivation starts from rest");
    assert!(s.piezo.resistance * s.piezo.capacitance > 0.0, "tau > 0");
}

impl Device {
    fn new(s: &Scenario) -> Self {
        assert_in_family(s);
        // Derived inputs rounded in f64 exactly as the crate forms them.
        let tau64 = s.piezo.resistance * s.piezo.capacitance;
        let gain64 = f64::from(s.piezo.layers) * s.piezo.d33;
        let normal64 = (s.masses.m1 + s.masses.m2) * s.environment.g * s.environment.incline.cos()
            + s.friction.spring_stiffness * s.friction.spring_compression;
        assert_eq!((tau64, gain64), (s.tau(), s.gain()));
        let u = Hp::f(s.drive.amplitude);
        let f = Hp::f(s.drive.frequency);
        // MODEL.md §2, ideal edge: forward, u jumps to U at each period's
        // start (t = 0 included) and falls to 0 over the period; backward,
        // u rises from 0 to U over the period and jumps back to 0 at its end.
        let (a, b) = match s.drive.direction {
            DriveDirection::Forward => (u.clone(), -(&u * &f)),
            DriveDirection::Backward => (Hp::f(0.0), &u * &f),
        };
        Device {
            m1: Hp::f(s.masses.m1),
            m2: Hp::f(s.masses.m2),
            kp: Hp::f(s.piezo.stiffness),
            cp: Hp::f(s.piezo.damping),
            elastic: s.piezo.damping_form == DampingForm::Elastic,
            gain: Hp::f(gain64),
            tau: Hp::f(tau64),
            fs: Hp::f(s.friction.mu_static * normal64),
            fk: Hp::f(s.friction.mu_kinetic * normal64),
            period: Hp::f(1.0) / f,
            a,
            b,
        }
    }
}

/// Physical state `(x1, v1, x2, v2)`.
#[derive(Clone)]
struct State {
    x1: Hp,
    v1: Hp,
    x2: Hp,
    v2: Hp,
}

/// One drive piece: `u = a + b s` from `V(0) = v_k`, so (MODEL.md §2)
/// `V(s) = alpha + b s + gamma e^{-s/tau}`, `alpha = a - b tau`, `gamma = v_k - alpha`.
struct Piece<'d> {
    dev: &'d Device,
    alpha: Hp,
    gamma: Hp,
}

impl<'d> Piece<'d> {
    fn new(dev: &'d Device, v_k: &Hp) -> Self {
        let alpha = &dev.a - &dev.b * &dev.tau;
        let gamma = v_k - &alpha;
        Piece { dev, alpha, gamma }
    }

    fn voltage(&self, s: &Hp) -> Hp {
        let e = (-(s / &self.dev.tau)).exp();
        &self.alpha + &self.dev.b * s + &self.gamma * e
    }

    /// Taylor coefficients of `xp(s0 + u h)` in `u`: with `q_k = gamma
    /// e^{-s0/tau} (-h/tau)^k / k!`, `xp_0 = G (alpha + b s0 + q_0)`,
    /// `xp_1 = G (b h + q_1)`, `xp_k = G q_k` beyond.
    fn elongation_series(&self, s0: &Hp, h: &Hp) -> Vec<Hp> {
        let dev = self.dev;
        let mut q = &self.gamma * (-(s0 / &dev.tau)).exp();
        let r = -(h / &dev.tau);
        let mut out = Vec::with_capacity(TERMS + 1);
        out.push(&dev.gain * (&self.alpha + &dev.b * s0 + &q));
        for k in 1..=TERMS {
            q = &q * &r / Hp::f(k as f64);
            let c = if k == 1 { &dev.b * h + &q } else { q.clone() };
            out.push(&dev.gain * c);
        }
        out
    }

    /// The stack force (MODEL.md §5), `P = kp (xp - d) - cp d'` (relative) or
    /// `kp (xp - d) + cp (xp' - d')` (elastic), `d = x2 - x1`.
    fn stack_force(&self, s: &Hp, x: &State) -> Hp {
        let dev = self.dev;
        let v = self.voltage(s);
        let d = &x.x2 - &x.x1;
        let dd = &x.v2 - &x.v1;
        let elastic = &dev.kp * (&dev.gain * v - d);
        if dev.elastic {
            let vdot = &dev.b - &self.gamma / &dev.tau * (-(s / &dev.tau)).exp();
            elastic + &dev.cp * (&dev.gain * vdot - dd)
        } else {
            elastic - &dev.cp * dd
        }
    }
}

/// Taylor coefficients of one sub-step in `u = (s - s0)/h`, `u` in [0, 1].
struct Step {
    x1: Vec<Hp>,
    v1: Vec<Hp>,
    x2: Vec<Hp>,
    v2: Vec<Hp>,
    /// The stack force `P`.
    p: Vec<Hp>,
}

fn horner(c: &[Hp], u: &Hp) -> Hp {
    let mut acc = c[c.len() - 1].clone();
    for ck in c[..c.len() - 1].iter().rev() {
        acc = &acc * u + ck;
    }
    acc
}

/// Value and derivative in `u`.
fn horner_d(c: &[Hp], u: &Hp) -> (Hp, Hp) {
    let mut acc = c[c.len() - 1].clone();
    let mut der = Hp::f(0.0);
    for ck in c[..c.len() - 1].iter().rev() {
        der = &der * u + &acc;
        acc = &acc * u + ck;
    }
    (acc, der)
}

/// Asserts the series has converged: its last term below `TAIL` of its largest.
fn assert_truncated(name: &str, c: &[Hp], s0: &Hp) {
    let mut big = Hp::f(0.0);
    for ck in c {
        if big.lt(&ck.abs()) {
            big = ck.abs();
        }
    }
    let last = c[c.len() - 1].abs();
    assert!(
        !(&big * &Hp::f(TAIL)).lt(&last),
        "{name}: Taylor series not converged on the step from s = {}",
        s0.to_f64()
    );
}

impl Step {
    /// The mode's ODE (MODEL.md §5) as a recursion on Taylor coefficients:
    /// `x' = v` gives `x_{k+1} = h v_k / (k+1)`, and `m1 a1 = -P`,
    /// `m2 a2 = P - dir Fk` (slip) give `v_{k+1} = h (force)_k / (m (k+1))`;
    /// in stick `x2` stays and `v2 = 0`.
    fn new(piece: &Piece, mode: Mode, s0: &Hp, h: &Hp, x: &State) -> Self {
        let dev = piece.dev;
        let xp = piece.elongation_series(s0, h);
        let zero = Hp::f(0.0);
        let stick = mode == Mode::Stick;
        let mut st = Step {
            x1: vec![x.x1.clone()],
            v1: vec![x.v1.clone()],
            x2: vec![x.x2.clone()],
            v2: vec![if stick { zero.clone() } else { x.v2.clone() }],
            p: Vec::with_capacity(TERMS),
        };
        let friction = match mode {
            Mode::Stick => zero.clone(),
            Mode::SlipForward => -dev.fk.clone(),
            Mode::SlipBackward => dev.fk.clone(),
        };
        for k in 0..TERMS {
            let dd = &st.v2[k] - &st.v1[k];
            let mut p = &dev.kp * (&xp[k] - (&st.x2[k] - &st.x1[k]));
            if dev.elastic {
                // xp' coefficients: (k+1) xp_{k+1} / h.
                let xpd = Hp::f((k + 1) as f64) * &xp[k + 1] / h;
                p = p + &dev.cp * (xpd - dd);
            } else {
                p = p - &dev.cp * dd;
            }
            if k + 1 < TERMS {
                let hk = h / Hp::f((k + 1) as f64);
                st.x1.push(&hk * &st.v1[k]);
                st.v1.push(-(&hk * &p / &dev.m1));
                if stick {
                    st.x2.push(zero.clone());
                    st.v2.push(zero.clone());
                } else {
                    let f2 = if k == 0 { &p + &friction } else { p.clone() };
                    st.x2.push(&hk * &st.v2[k]);
                    st.v2.push(&hk * f2 / &dev.m2);
                }
            }
            st.p.push(p);
        }
        assert_truncated("x1", &st.x1, s0);
        assert_truncated("v1", &st.v1, s0);
        if !stick {
            assert_truncated("x2", &st.x2, s0);
            assert_truncated("v2", &st.v2, s0);
        }
        st
    }

    fn at(&self, u: &Hp) -> State {
        State {
            x1: horner(&self.x1, u),
            v1: horner(&self.v1, u),
            x2: horner(&self.x2, u),
            v2: horner(&self.v2, u),
        }
    }

    /// The guards of the mode as polynomials in `u`, each positive while
    /// the mode holds (MODEL.md §6): in stick `Fs - F2` and `Fs + F2`
    /// (`F2 = P`, the slider held), in slip `dir * v2` (whose target,
    /// stick or the other slip, [`transition`] decides at the crossing).
    fn guards(&self, dev: &Device, mode: Mode) -> Vec<(Mode, Vec<Hp>)> {
        match mode {
            Mode::Stick => {
                let mut fwd: Vec<Hp> = self.p.iter().map(|p| -p.clone()).collect();
                let mut bwd = self.p.clone();
                fwd[0] = &fwd[0] + &dev.fs;
                bwd[0] = &bwd[0] + &dev.fs;
                vec![(Mode::SlipForward, fwd), (Mode::SlipBackward, bwd)]
            }
            Mode::SlipForward => vec![(Mode::Stick, self.v2.clone())],
            Mode::SlipBackward => vec![(Mode::Stick, self.v2.iter().map(|v| -v.clone()).collect())],
        }
    }
}

/// The root of `g` in `[lo, hi]`, `g(lo) > 0 >= g(hi)`: Newton, bisecting
/// whenever a step would leave the bracket; stops at a step below 1e-85
/// (of the sub-step: ~1e-91 s).
fn root(g: &[Hp], mut lo: Hp, mut hi: Hp) -> Hp {
    let half = Hp::f(0.5);
    let tiny = Hp::f(1e-85);
    let mut u = &(&lo + &hi) * &half;
    for _ in 0..600 {
        let (v, d) = horner_d(g, &u);
        if v.is_positive() {
            lo = u.clone();
        } else {
            hi = u.clone();
        }
        let newton = &u - &(&v / &d);
        let next = if lo.lt(&newton) && newton.lt(&hi) {
            newton
        } else {
            &(&lo + &hi) * &half
        };
        let step = (&next - &u).abs();
        u = next;
        if step.lt(&tiny) || (&hi - &lo).lt(&tiny) {
            return u;
        }
    }
    panic!("root refinement did not converge");
}

/// The high-precision run.
struct Reference {
    /// Every event: time, kind, mode after, `x2` there.
    events: Vec<(Hp, EventKind, Mode, Hp)>,
    /// `x2` at each cycle's start, and at the run's end.
    x2_at_edges: Vec<Hp>,
}

/// The transition when the guard of `mode` reaching 0 asks for `to`
/// (MODEL.md §6): a static limit breaks into slip that way; at `v2 = 0` the
/// held slider's force decides between stick and slip the other way.
fn transition(piece: &Piece, mode: Mode, to: Mode, s: &Hp, x: &mut State) -> (EventKind, Mode) {
    let dev = piece.dev;
    if mode == Mode::Stick {
        return (EventKind::StickToSlip, to);
    }
    x.v2 = Hp::f(0.0);
    let f2 = piece.stack_force(s, x);
    if !dev.fs.lt(&f2.abs()) {
        (EventKind::SlipToStick, Mode::Stick)
    } else {
        let after = if f2.is_positive() {
            Mode::SlipForward
        } else {
            Mode::SlipBackward
        };
        assert_ne!(after, mode, "a velocity touch, not expected here");
        (EventKind::Reversal, after)
    }
}

fn reference(s: &Scenario, h_max: f64) -> Reference {
    let dev = Device::new(s);
    let zero = Hp::f(0.0);
    let hmax = Hp::f(h_max);
    let mut out = Reference {
        events: Vec::new(),
        x2_at_edges: Vec::new(),
    };
    let mut x = State {
        x1: zero.clone(),
        v1: zero.clone(),
        x2: zero.clone(),
        v2: zero.clone(),
    };
    let mut mode = Mode::Stick;
    let mut v_k = zero.clone();
    let samples: Vec<Hp> = (1..=SAMPLES)
        .map(|j| Hp::f(j as f64 / SAMPLES as f64))
        .collect();
    for i in 0..s.drive.cycles {
        let t0 = Hp::f(i as f64 / s.drive.frequency);
        let piece = Piece::new(&dev, &v_k);
        out.x2_at_edges.push(x.x2.clone());
        let mut s0 = zero.clone();
        // A stick whose limit is already broken at the piece's start slips
        // at once (MODEL.md §2).
        if mode == Mode::Stick {
            let f2 = piece.stack_force(&s0, &x);
            if dev.fs.lt(&f2.abs()) {
                mode = if f2.is_positive() {
                    Mode::SlipForward
                } else {
                    Mode::SlipBackward
                };
                out.events
                    .push((t0.clone(), EventKind::StickToSlip, mode, x.x2.clone()));
            }
        }
        while s0.lt(&dev.period) {
            let rest = &dev.period - &s0;
            let last = !hmax.lt(&rest);
            let h = if last { rest } else { hmax.clone() };
            let step = Step::new(&piece, mode, &s0, &h, &x);
            // The first sample (over all guards) at which a guard is no
            // longer positive, bracketed by the sample before it. A slip's
            // guard is 0 at its own start (v2 = 0), so only u > 0 counts.
            let mut hit: Option<(Hp, Mode)> = None;
            for (to, g) in step.guards(&dev, mode) {
                let mut prev = zero.clone();
                for u in &samples {
                    if !horner(&g, u).is_positive() {
                        assert!(
                            !prev.is_zero() || g[0].is_positive(),
                            "a crossing within the first sample of a mode's start"
                        );
                        let r = root(&g, prev.clone(), u.clone());
                        if hit.as_ref().is_none_or(|(ur, _)| r.lt(ur)) {
                            hit = Some((r, to));
                        }
                        break;
                    }
                    prev = u.clone();
                }
            }
            match hit {
                None => {
                    x = step.at(&Hp::f(1.0));
                    if mode == Mode::Stick {
                        x.v2 = zero.clone();
                    }
                    s0 = if last { dev.period.clone() } else { &s0 + &h };
                }
                Some((u, to)) => {
                    let se = &s0 + &(&u * &h);
                    x = step.at(&u);
                    let (kind, after) = transition(&piece, mode, to, &se, &mut x);
                    mode = after;
                    out.events.push((&t0 + &se, kind, mode, x.x2.clone()));
                    s0 = se;
                }
            }
        }
        v_k = piece.voltage(&dev.period);
    }
    out.x2_at_edges.push(x.x2.clone());
    out
}

#[derive(Debug, Default)]
struct Measured {
    /// Event times, relative to `max(t, T)`.
    times: Worst,
    /// `x2` at events and cycle starts, relative to the largest `|x2|`.
    positions: Worst,
    /// Cycle steps, relative to themselves.
    steps: Worst,
    /// The same for the events of cycle 0 alone (see the test's comment).
    first_cycle: Worst,
}

/// What a comparison asserts.
struct Bounds {
    /// Event times and `x2` at events in cycle 0.
    first_cycle: f64,
    times: f64,
    positions: f64,
    steps: f64,
}

/// Compares a report with the reference: kinds and modes exactly, then
/// every event time, `x2` at every event and cycle start, and every step
/// within its bound. `MPC_VERBOSE=1` prints each event's differences.
#[track_caller]
fn compare(name: &str, report: &Report, want: &Reference, bounds: &Bounds) -> Measured {
    let mut m = Measured::default();
    let got: Vec<_> = report.events.iter().map(|e| (e.kind, e.mode)).collect();
    let expect: Vec<_> = want.events.iter().map(|e| (e.1, e.2)).collect();
    assert_eq!(got, expect, "{name}: event kinds and modes");
    assert_eq!(
        report.cycles.len() + 1,
        want.x2_at_edges.len(),
        "{name}: cycles"
    );
    let period = report.period;
    let x_scale = want
        .events
        .iter()
        .map(|e| &e.3)
        .chain(&want.x2_at_edges)
        .map(|x| x.to_f64().abs())
        .fold(0.0, f64::max);
    let verbose = std::env::var_os("MPC_VERBOSE").is_some();
    for (k, (e, (t, kind, _, x2))) in report.events.iter().zip(&want.events).enumerate() {
        let t64 = t.to_f64();
        let rel_t = m.times.note(e.t, t, t64.max(period));
        let rel_x = m.positions.note(e.x2, x2, x_scale);
        if verbose {
            eprintln!(
                "{k} {kind:?} t {t64:e}: dt {:e} s, dx2 {:e} m",
                (&Hp::f(e.t) - t).to_f64(),
                (&Hp::f(e.x2) - x2).to_f64()
            );
        }
        let in_first = t64 < period;
        if in_first {
            m.first_cycle.note(e.t, t, t64.max(period));
            m.first_cycle.note(e.x2, x2, x_scale);
        }
        let (bt, bx) = if in_first {
            (bounds.first_cycle, bounds.first_cycle)
        } else {
            (bounds.times, bounds.positions)
        };
        assert_close(
            rel_t,
            0.0,
            Tol::Abs(bt),
            format_args!(
                "{name}: event {k} ({kind:?}) at {} vs {t64}: {rel_t:e} of max(t, T)",
                e.t
            ),
        );
        assert_close(
            rel_x,
            0.0,
            Tol::Abs(bx),
            format_args!(
                "{name}: event {k} x2 {} vs {}: {rel_x:e} of the largest",
                e.x2,
                x2.to_f64()
            ),
        );
    }
    for (i, c) in report.cycles.iter().enumerate() {
        let (a, b) = (&want.x2_at_edges[i], &want.x2_at_edges[i + 1]);
        let step = b - a;
        let rel = m.steps.note(c.step, &step, step.to_f64().abs());
        assert_close(
            rel,
            0.0,
            Tol::Abs(bounds.steps),
            format_args!(
                "{name}: cycle {i} step {} vs {}: {rel:e} relative",
                c.step,
                step.to_f64()
            ),
        );
        let rel = m.positions.note(c.x2_start, a, x_scale);
        assert_close(
            rel,
            0.0,
            Tol::Abs(bounds.positions),
            format_args!(
                "{name}: cycle {i} x2_start {} vs {}: {rel:e} of the largest",
                c.x2_start,
                a.to_f64()
            ),
        );
    }
    eprintln!("{name}: {} events, {m:?}", want.events.len());
    m
}

/// Compliant Table 1 (MODEL.md §8: the paper's Table 1 with the stack of
/// kp = 2.083e8 N/m, cp = 61.1 N s/m), exact engine, 2 cycles.
fn table1() -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.solver.engine = EngineKind::Exact;
    s.drive.cycles = 2;
    s
}

#[test]
fn reference_is_converged_and_starts_as_the_small_time_closed_form_says() {
    let s = table1();
    let a = reference(&s, H);
    // The first slip: for s << tau the slider is held and m1 has not yet
    // moved (its displacement is O(s^3)), so F2 = kp xp = kp G U s / tau
    // (MODEL.md §2, §5) reaches Fs at s = Fs tau / (kp G U) = 2.0685e-10 s;
    // the neglected terms are of relative order s / (2 tau) = 1e-5.
    let (t0, kind, ..) = &a.events[0];
    assert_eq!(*kind, EventKind::StickToSlip);
    let fs = 0.3 * ((s.masses.m1 + s.masses.m2) * s.environment.g);
    let closed = fs * s.tau() / (s.piezo.stiffness * s.gain() * s.drive.amplitude);
    let t0 = t0.to_f64();
    assert!((t0 / closed - 1.0).abs() < 2e-5, "{t0} vs {closed}");
    // Halving the sub-step (twice the steps, each with a smaller tail)
    // moves no event time or position by more than 1e-40 (measured: 1.1e-58
    // of T and of the largest |x2|): the reference is converged far beyond
    // the f64 results it judges.
    let b = reference(&s, H / 2.0);
    assert_eq!(a.events.len(), b.events.len());
    let (period, x_scale) = (Hp::f(1.0 / s.drive.frequency), Hp::f(3.5e-6));
    for (k, (x, y)) in a.events.iter().zip(&b.events).enumerate() {
        assert_eq!((x.1, x.2), (y.1, y.2), "event {k}");
        let dt = ((&x.0 - &y.0).abs() / &period).to_f64();
        let dx = ((&x.3 - &y.3).abs() / &x_scale).to_f64();
        assert!(dt < 1e-40 && dx < 1e-40, "event {k}: {dt:e}, {dx:e}");
    }
}

// The exact engine meets the project's 1e-13 on the compliant model for
// positions and steps, and for event times except at slow crossings of
// the static limit; the bounds below are what it meets, with a margin of
// 2-5x over the measured maxima (release build; the numbers are
// deterministic). Measured, relative (event times to max(t, T), positions
// to the largest |x2|, steps to themselves):
//
//   scenario      events  event times  positions  steps    cycle 0 events
//   table1        82      3.7e-13      9.5e-15    2.2e-14  3.9e-15
//   elastic       82      1.0e-13      4.0e-14    1.2e-13  8.0e-15
//   backward      54      1.2e-13      1.7e-14    1.9e-14  4.4e-14
//
// The worst times are table1's last stick_to_slip and slip_to_stick events
// (1.456-1.473 ms, off by 3-5e-16 s): with mu_static = mu_kinetic the force
// there creeps through Fs, and an event's time error is its state error
// (v1 off by ~2e-15 m/s) over the guard's slope. (In ulps of the f64
// values the largest count is table1's first stick_to_slip at
// t = 2.07e-10 s, off by 1e-21 s: 5e-12 of itself but 1e-18 of T;
// consistent with the engine's V = (a - b tau) w1 + b w2 + w3 there
// cancelling 151.6 V against 151.6 V to leave U s/tau = 2.9e-3 V.)
//
// What this test found, and what fixed it. The engine's total momentum
// m1 v1 + m2 v2 drifted over the slider's long slips (-7.7e-15 m/s times M
// at t = 1 ms in table1), in two ways:
// - carried as two velocities, the stack force had to cancel between
//   m1 v1' and m2 v2', and the double sub-step's propagator kept 1e-16 of
//   ~800 N s/m entries that should cancel: the slip coordinates now carry
//   the momentum itself (src/model/compliant.rs), whose propagator row is
//   exact;
// - at each reversal the engine zeroed v2 at the far side of the event's
//   bracket, up to an event tolerance past the root, taking m2 v2 (~1e-17
//   N s) out of the momentum: a reversal now keeps the located state
//   (src/engine/mod.rs, `cross`).
// Before: table1 positions 1.9e-12, steps 3.6e-12; backward times 1.5e-12,
// positions 1.8e-12, steps 1.2e-12.

/// The scenarios, each with the bounds it is held to (see above).
fn scenarios() -> Vec<(&'static str, Scenario, Bounds)> {
    // Table 1: through the first cycle the 1e-13 claim holds, with a
    // margin of 25x; positions and steps hold it over both.
    let table1_bounds = Bounds {
        first_cycle: 1e-13,
        times: 1e-12,
        positions: 1e-13,
        steps: 1e-13,
    };
    // The Kelvin-Voigt stack: its damper passes the edge's jump of xp' as a
    // 30 N jump of force (cp G U / tau), so the slider slips at t = 0, at the
    // breakpoint itself (MODEL.md §2); the reference finds that too.
    let mut elastic = table1();
    elastic.piezo.damping_form = DampingForm::Elastic;
    let elastic_bounds = Bounds {
        times: 5e-13,
        steps: 5e-13,
        ..table1_bounds
    };
    // The slow rise first (one forward slip over most of cycle 0), then the
    // fast fall at t = T and its ringing.
    let mut backward = table1();
    backward.drive.direction = DriveDirection::Backward;
    let backward_bounds = Bounds {
        times: 5e-13,
        ..table1_bounds
    };
    vec![
        ("table1", table1(), table1_bounds),
        ("elastic", elastic, elastic_bounds),
        ("backward", backward, backward_bounds),
    ]
}

#[test]
fn exact_engine_matches_multiprecision_compliant() {
    for (name, s, bounds) in scenarios() {
        let started = Instant::now();
        let want = reference(&s, H);
        eprintln!(
            "{name}: reference in {:.2} s",
            started.elapsed().as_secs_f64()
        );
        let report = stickslip::run(&s).unwrap();
        compare(name, &report, &want, &bounds);
    }
}

/// A long period (20 Hz, one cycle): the stack's ringing dies out within
/// some 3 ms of each mode start, and the exact engine skips the quiet rest
/// of the 50 ms piece (11,300 sub-steps of 4.4 us) by sampled jumps
/// (src/engine/exact/quiet.rs): a long slip after the edge, then a stick.
#[test]
fn the_skipped_quiet_rest_matches_multiprecision() {
    let mut s = table1();
    s.drive.frequency = 20.0;
    s.drive.cycles = 1;
    let started = Instant::now();
    let want = reference(&s, H);
    eprintln!(
        "long: reference in {:.2} s",
        started.elapsed().as_secs_f64()
    );
    let report = stickslip::run(&s).unwrap();
    // Without the skip the piece alone is 5,650 double sub-steps; with it,
    // the ringing's 54 events and its decay to the rounding (2.4 ms after
    // the last, 550 sub-steps: skipped at the try at 1,024). Measured: 782.
    let steps = report.stats.steps_accepted;
    assert!(steps < 2_000, "{steps} steps");
    // Measured: times 1.3e-14 of the period, positions 1.3e-14 of the
    // largest, the step 1.5e-14: the README's 1e-13, a margin of 7x.
    let bounds = Bounds {
        first_cycle: 1e-13,
        times: 1e-13,
        positions: 1e-13,
        steps: 1e-13,
    };
    compare("long", &report, &want, &bounds);
}
