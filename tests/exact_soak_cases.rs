//! Devices of the extremes soak (`tests/extremes/exact_*.json`) on which
//! the exact engine answered wrongly or slowly: each now ends in the right
//! answer, derived here in closed form or from the adaptive engine at a
//! tight tolerance, or in a refusal that names the range left.

mod common;

use common::{Tol, assert_close, prop_close};

use std::time::Instant;

use proptest::prelude::*;

use stickslip::internals::engine::exact::domain::BASIS_ROUNDING;
use stickslip::scenario::{EngineKind, ModelKind};
use stickslip::{Report, Scenario, SimError};

fn fixture(name: &str) -> Scenario {
    let path = format!("{}/tests/extremes/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Scenario::from_json_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn exact(mut s: Scenario) -> Scenario {
    s.solver.engine = EngineKind::Exact;
    s
}

fn adaptive(mut s: Scenario, rtol: f64) -> Scenario {
    s.solver.engine = EngineKind::Adaptive;
    s.solver.rtol = rtol;
    s
}

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// A refusal of the exact engine's domain whose reason names `what`.
fn assert_refused(result: Result<Report, SimError>, what: &str) {
    match result {
        Err(SimError::ExactDomain { reason, remedy }) => {
            assert!(reason.contains(what), "{reason}");
            assert!(!remedy.is_empty());
        }
        Err(e) => panic!("another error: {e}"),
        Ok(r) => panic!("not refused: steps {:?}", steps(&r)),
    }
}

fn steps(r: &Report) -> Vec<f64> {
    r.cycles.iter().map(|c| c.step).collect()
}

/// The first slide after the ramp's start (`tau = 0`, a rigid slider, a
/// level guide): the slider gets `v0 = m1 n d33 b / M` (the ramp's `xp'`
/// carried by the momentum) and friction `Fk = mu_k (M g + k_s c)`
/// decelerates it uniformly (`xp' ` stays constant, so `p' = M v2' = -Fk`)
/// to rest after `t = v0 M / Fk`, having moved `v0 t / 2`.
fn slide_after_impulse(s: &Scenario) -> f64 {
    let (m1, total) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let b = s.drive.amplitude * s.drive.frequency;
    let v0 = m1 * s.gain() * b / total;
    let f = &s.friction;
    let normal = total * s.environment.g + f.spring_stiffness * f.spring_compression;
    let a = f.mu_kinetic * normal / total;
    v0 * v0 / (2.0 * a)
}

/// The exact engine's result is a closed form evaluated in a few dozen
/// roundings: 64 ulps of the step.
const SLIDE_TOLERANCE: f64 = 64.0 * f64::EPSILON;

#[test]
fn a_short_slide_after_an_impulse_moves_the_slider_by_half_v0_t() {
    // Before: x2 = v0 t = 3.447e-15 m (the Taylor series was cut relative
    // to the largest component and dropped -a t^2 / 2).
    let s = exact(fixture("exact_short_slip_after_impulse"));
    let expected = slide_after_impulse(&s);
    let step = run(&s).cycles[0].step;
    assert_close(
        step,
        expected,
        Tol::Rel(SLIDE_TOLERANCE),
        format_args!("{step:e} vs {expected:e}"),
    );
}

proptest! {
    #![proptest_config(common::cases(24))]

    /// Slides of 1e-12 .. 1e-8 s after the impulse (set through the
    /// amplitude, to which the slide's length is proportional).
    #[test]
    fn slides_of_any_length_after_an_impulse_move_half_v0_t(log_len in -12.0..-8.0f64) {
        let mut s = exact(fixture("exact_short_slip_after_impulse"));
        let length = 10f64.powf(log_len);
        let base = 1.784228059373819e-10; // the fixture's slide: v0 M / Fk
        s.drive.amplitude *= length / base;
        let expected = slide_after_impulse(&s);
        let step = run(&s).cycles[0].step;
        prop_close(step, expected, Tol::Rel(SLIDE_TOLERANCE), format_args!("slide {length:e} s: {step:e} vs {expected:e}"))?;
    }
}

#[test]
fn a_tau_far_above_the_period_is_refused_where_the_drive_basis_cancels() {
    // Before: steps of -1.77e-14 m (adaptive: 9.0e-19 m) and, at 1 GHz,
    // 1.4e-9 m (adaptive: 5.8e-16 m); the second device slipped where the
    // adaptive engine sticks.
    // The devices had no normal force, now refused first (no friction
    // decides their events); a preload of 1e-9 m gives them one.
    let with_preload = |name| {
        let mut s = exact(fixture(name));
        s.friction.spring_compression = 1e-9;
        s
    };
    for name in ["exact_tau_far_above_period", "exact_tau_far_above_period_2"] {
        assert_refused(stickslip::run(&with_preload(name)), "drive basis");
    }
    let mut s = with_preload("exact_tau_far_above_period");
    s.drive.frequency = 1e9;
    assert_refused(stickslip::run(&s), "drive basis");
    // Table 1 (rigid) at tau / T = 1e6: before, steps of 1.82e-18 m
    // against the adaptive engine's 9.12e-19 m.
    let mut s = exact(Scenario::table1());
    s.piezo.resistance = 1.0;
    s.piezo.capacitance = 1e6 / s.drive.frequency;
    assert_refused(stickslip::run(&s), "drive basis");
}

proptest! {
    #![proptest_config(common::cases(16))]

    /// Table 1 (either model) with `tau / T` in 1e2 .. 1e9: refused, or
    /// each cycle's step as the adaptive engine at rtol 1e-13 has it, to
    /// the basis's accepted rounding plus the adaptive run's bound
    /// (`n rtol` of the step over its `n` steps).
    #[test]
    fn a_tau_far_above_the_period_is_refused_or_right(
        log_ratio in 2.0..9.0f64,
        compliant in any::<bool>(),
    ) {
        let mut s = Scenario::table1();
        if compliant {
            s.model = ModelKind::Compliant;
        }
        s.drive.cycles = 2;
        s.piezo.resistance = 1.0;
        s.piezo.capacitance = 10f64.powf(log_ratio) / s.drive.frequency;
        let e = match stickslip::run(&exact(s.clone())) {
            Err(SimError::ExactDomain { reason, .. }) if reason.contains("drive basis") => {
                return Ok(());
            }
            other => other.unwrap_or_else(|e| panic!("run failed: {e}")),
        };
        let a = run(&adaptive(s, 1e-13));
        let n = a.stats.steps_accepted as f64;
        for (x, y) in steps(&e).into_iter().zip(steps(&a)) {
            let bound = (BASIS_ROUNDING + n * 1e-13) * y.abs();
            prop_close(x, y, Tol::Abs(bound), format_args!("tau/T = 1e{log_ratio}: {x:e} vs {y:e}"))?;
        }
    }
}

#[test]
fn a_tau_of_1e_19_is_refused_or_the_tau_0_answer() {
    // At the fixture's period (1.9e5 s) the stack's ringing needs 1e14
    // sub-steps: refused up front, not a NaN.
    let s = exact(fixture("exact_tau_1e-19_nan"));
    assert_refused(stickslip::run(&s), "sub-steps");
    // At 100 kHz it runs: the transient is split off the matrix, and a
    // tau of 1e-19 s against the stack's period (~1e-9 s, 1 over its
    // balanced norm) changes the response by some tau / 1e-9 s = 1e-10
    // of the stroke from the ideal edge (tau = 0).
    let mut s = s;
    s.drive.frequency = 1e5;
    s.solver.max_steps = 1_000_000;
    let mut ideal = s.clone();
    ideal.piezo.resistance = 0.0;
    let stroke = s.gain() * s.drive.amplitude;
    let (r, r0) = (run(&s), run(&ideal));
    for (x, y) in steps(&r).into_iter().zip(steps(&r0)) {
        assert!(
            x.is_finite() && (x - y).abs() <= 1e-10 * stroke,
            "{x:e} vs {y:e}"
        );
    }
}

#[test]
fn a_subnormal_velocity_does_not_slow_the_exact_engine() {
    // A damped stack whose v1 decays into the subnormals (to -5e-324):
    // before, 88 us a sub-step (1e6 sub-steps in 88 s); now 0.4 us. The
    // bound is 20 times the debug build's time, far below the old one. The
    // soak's device had no normal force, which is now refused (no friction
    // decides its events); a preload of 1e-9 m gives it one. The flush
    // itself is unit-tested in `engine::exact::linear`.
    let mut s = fixture("exact_subnormal_slow");
    s.friction.spring_compression = 1e-9;
    s.drive.frequency = 1e-2;
    s.solver.max_steps = 1_000_000;
    let started = Instant::now();
    let e = run(&s);
    let elapsed = started.elapsed().as_secs_f64();
    assert!(elapsed < 5.0, "{elapsed} s");
    // The answer is the adaptive engine's (rtol 1e-12, some 1e3 steps):
    // within 3e-15 of the step (measured 4.1e-16).
    let a = run(&adaptive(s, 1e-12));
    let (x, y) = (e.cycles[0].step, a.cycles[0].step);
    assert_close(x, y, Tol::Rel(3e-15), format_args!("{x:e} vs {y:e}"));
}
