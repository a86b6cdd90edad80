//! The work estimate on the rigid model with supports (issue 11, item 7):
//! a rigid stick has no dynamics, but it holds only while the held force
//! stays within the static window, so a support that turns the drive's
//! motion into a fast-moving force forces slip, and the slip's spectrum
//! bounds the steps. Stiff devices are refused before the run; nothing
//! that finishes is refused.

mod common;

use std::time::{Duration, Instant};

use proptest::prelude::*;

use stickslip::internals::integrators::{Dopri5, Integrator};
use stickslip::scenario::EngineKind;
use stickslip::{Report, Scenario, SimError};

fn with_engine(s: &Scenario, engine: EngineKind) -> Scenario {
    let mut s = s.clone();
    s.solver.engine = engine;
    s
}

/// The bound the estimate gives `s`, read off its refusal at a budget of
/// one step (`None` where the bound is at most one step).
fn estimate(s: &Scenario) -> Option<f64> {
    let mut s = s.clone();
    s.solver.max_steps = 1;
    match stickslip::run(&s) {
        Err(SimError::WorkEstimate { steps, .. }) => Some(steps),
        _ => None,
    }
}

fn steps(r: &Report) -> u64 {
    r.stats.steps_accepted + r.stats.steps_rejected
}

#[test]
fn a_rigid_slider_on_a_stiff_support_is_refused_before_the_run() {
    // `stickslip run --set supports.k1=1e25 --set drive.cycles=1` stepped
    // for 30 s to "too many steps" at t = 8.5e-8 s. The held force moves by
    // k1 dxp: with xp sweeping ~1e-6 m in a cycle it crosses the window
    // 2 Fs (~4e-2 N) some 1e17 times, so the slider slips nearly the whole
    // cycle, in a mode that rings at w = sqrt(k1 / M).
    let mut s = Scenario::table1();
    s.supports.k1 = 1e25;
    s.drive.cycles = 1;
    let w = (s.supports.k1 / (s.masses.m1 + s.masses.m2)).sqrt();
    let period = 1.0 / s.drive.frequency;
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        let started = Instant::now();
        let e = stickslip::run(&with_engine(&s, engine)).expect_err("refused");
        assert!(
            started.elapsed() < Duration::from_secs(1),
            "{engine:?}: {:?}",
            started.elapsed()
        );
        let SimError::WorkEstimate { steps, .. } = e else {
            panic!("{engine:?}: {e}");
        };
        // Adaptive: every slip step at most r / w (the trusted radius);
        // exact: at most two sub-steps of one radian. Of the estimate's 64
        // sub-intervals of the cycle, all count as slip but two: one that
        // stick may hold in any case, and the one where f' passes zero
        // (the RC transient's rate against the ramp's), which it cannot bound.
        let per_radian = match engine {
            EngineKind::Adaptive => 1.0 / Dopri5::<2>::new().trusted_radius(),
            EngineKind::Exact => 0.5,
        };
        let slipped = w * period * per_radian;
        assert!(
            steps <= slipped && steps >= slipped * (62.0 / 64.0) * (1.0 - 1e-12),
            "{engine:?}: bound {steps:e}, a whole cycle of slip {slipped:e}"
        );
        assert!(e.to_string().contains("slip_forward the slowest"), "{e}");
    }
}

/// Rigid devices with supports, from soft to stiff, with and without the
/// RC transient and a finite rise.
fn device() -> impl Strategy<Value = Scenario> {
    (
        3.0f64..11.0,
        prop_oneof![Just(0.0), -6.0f64..-1.0],
        prop_oneof![Just(0.0), 3.0f64..9.0],
        prop_oneof![Just(0.0), Just(1.0), 2.0f64..4.0],
        prop_oneof![Just(0.0), 0.01f64..0.5],
        1u64..3,
        prop_oneof![Just(EngineKind::Adaptive), Just(EngineKind::Exact)],
    )
        .prop_map(|(k1, c1, k3, resistance, rise, cycles, engine)| {
            let mut s = Scenario::table1();
            s.supports.k1 = 10f64.powf(k1);
            s.supports.c1 = if c1 == 0.0 { 0.0 } else { 10f64.powf(c1) };
            s.supports.k3 = if k3 == 0.0 { 0.0 } else { 10f64.powf(k3) };
            s.piezo.resistance = if resistance == 0.0 {
                0.0
            } else {
                10f64.powf(resistance)
            };
            s.drive.rise_fraction = rise;
            s.drive.cycles = cycles;
            s.solver.engine = engine;
            s.solver.max_steps = 10_000_000;
            s
        })
}

proptest! {
    #![proptest_config(common::cases(48))]

    /// A run that finishes in `n` steps is not refused with a budget of `n`:
    /// the estimate is a lower bound. It is also not vacuous on stiff
    /// supports (k1 >= 1e8, where slip dominates): measured over 48 cases,
    /// the steps are at most 31.6 times the bound on the adaptive engine
    /// (rtol, not stability, sets its steps) and 2.73 on the exact one
    /// (two sub-steps a step at most); 25% margin.
    #[test]
    fn the_estimate_bounds_the_steps_from_below(s in device()) {
        let Ok(report) = stickslip::run(&s) else { return Ok(()) };
        let taken = steps(&report) as f64;
        let bound = estimate(&s).unwrap_or(1.0);
        prop_assert!(bound <= taken, "bound {bound} over {taken} steps: {s:?}");
        let slack = match s.solver.engine {
            EngineKind::Adaptive => 40.0,
            EngineKind::Exact => 3.4,
        };
        prop_assert!(
            s.supports.k1 < 1e8 || taken <= slack * bound,
            "bound {bound} is vacuous against {taken} steps: {s:?}"
        );
    }
}
