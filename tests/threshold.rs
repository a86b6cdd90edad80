//! Amplitudes just above the stick threshold (MODEL.md §4, §6): one slip
//! per corner, about `2 eps tau` long, then stick; never a false Zeno.
//!
//! With `mu_static = mu_kinetic` such a slip starts with zero acceleration
//! and its speed stays near `(Fs/M) eps^2 tau/2`, 1e-23 m/s at
//! `eps = 1e-9`, below the rounding of the momentum coordinate
//! (`M v2 - m1 xp'`, ~1e-21 m/s). Both engines read that rounding as the
//! slip's end with the force still beyond the limit, restarted it, and
//! stopped with "chattering (Zeno)": 8 of the 25 amplitudes below on the
//! adaptive engine and 18 on the exact one (Table 1, rise 0.5).

mod common;

use proptest::prelude::*;
use stickslip::Scenario;
use stickslip::scenario::EngineKind;
use stickslip::vocabulary::EventKind;

/// Table 1 constants (MODEL.md §8).
const M1: f64 = 3.14e-3;
const M2: f64 = 4.18e-3;
const GAIN: f64 = 50.0 * 720e-12;
const TAU: f64 = 60.0 * 0.18e-6;
const T: f64 = 1e-3;
const FS: f64 = 0.3 * (M1 + M2) * 9.81;

/// The threshold amplitude of the forward sawtooth with rise fraction `r`
/// over `cycles` cycles (rigid, no supports or load). At rest the friction
/// needed is `m1 xp''`; `V''` jumps by (slope change of `u`)/`tau` at each
/// corner and decays as `e^{-s/tau}` between them (`tau V''' = -V''` on a
/// linear piece), so its largest magnitude is just after a corner. Per
/// volt of amplitude the slopes are `1/(rT)` and `-1/((1-r)T)`; the slider
/// stays iff `m1 n d33 U max|V''/U| <= Fs`.
fn threshold(r: f64, cycles: u64) -> f64 {
    let (up, down) = (1.0 / (r * T), -1.0 / ((1.0 - r) * T));
    let (mut vdd, mut slope, mut peak) = (0.0f64, 0.0, 0.0f64);
    for _ in 0..cycles {
        for (next, length) in [(up, r * T), (down, (1.0 - r) * T)] {
            vdd += (next - slope) / TAU;
            slope = next;
            peak = peak.max(vdd.abs());
            vdd *= (-length / TAU).exp();
        }
    }
    FS / (M1 * GAIN * peak)
}

/// Checks a run at `U* (1 + eps)`: it ends cleanly, every slip starts at a
/// corner and lasts `2 eps tau` (the force `Fs (1 + eps) e^{-s/tau}`
/// against `Fk = Fs`: `v2 = (Fs/M)(eps s - s^2/(2 tau))` returns to zero at
/// `2 eps tau`) plus the engine's resolution of a speed below rounding,
/// and each step is the slips' closed-form displacement,
/// `(2/3)(Fs/M) eps^3 tau^2` each, to the rounding of `x2`.
fn check(engine: EngineKind, r: f64, eps: f64, cycles: u64) {
    let mut s = Scenario::table1();
    s.solver.engine = engine;
    s.drive.rise_fraction = r;
    s.drive.cycles = cycles;
    s.drive.amplitude = threshold(r, cycles) * (1.0 + eps);
    let report = stickslip::run(&s).unwrap_or_else(|e| panic!("{engine:?} r {r} eps {eps:e}: {e}"));
    let what = format!("{engine:?} r {r} eps {eps:e}");
    assert!(
        !report.events.is_empty(),
        "{what}: above the threshold the slider slips"
    );
    // A slip ends where v2 is resolvably past zero: the floor of 64 ulps of
    // |v1| (5e-19 m/s here) is reached after sqrt(2 tau floor M / Fs),
    // 1.8e-12 s (seen: at most 1.97e-12 s); 5e-12 s allows for it.
    let longest = 2.0 * eps * TAU * 1.01 + 5e-12;
    for pair in report.events.chunks(2) {
        let [start, end] = pair else {
            panic!("{what}: a slip that never ends: {pair:?}")
        };
        assert_eq!(start.kind, EventKind::StickToSlip, "{what}: {start:?}");
        assert_eq!(end.kind, EventKind::SlipToStick, "{what}: {end:?}");
        let corner = [0.0, r * T, T]
            .iter()
            .fold(f64::INFINITY, |m, c| m.min((start.t_cycle - c).abs()));
        assert!(
            corner <= 1e-15,
            "{what}: a slip away from a corner: {start:?}"
        );
        let length = (end.cycle - start.cycle) as f64 * T + (end.t_cycle - start.t_cycle);
        assert!(
            length > 0.0 && length <= longest,
            "{what}: a slip of {length:e} s, at most {longest:e}"
        );
    }
    let x2 = report
        .cycles
        .iter()
        .fold(GAIN * s.drive.amplitude, |m, c| m.max(c.x2_start.abs()));
    let per_slip = 2.0 / 3.0 * FS / (M1 + M2) * eps.powi(3) * TAU * TAU;
    let bound = 2.0 * per_slip + 4.0 * (x2.next_up() - x2);
    for c in &report.cycles {
        assert!(
            c.step.abs() <= bound,
            "{what}: cycle {} steps {:e}, at most {bound:e}",
            c.index,
            c.step
        );
    }
}

#[test]
fn threshold_helper_is_the_triangle_closed_form() {
    // tests/closed_forms.rs: U* = Fs T tau / (2 m1 n d33 (2 - e^{-T/(2 tau)})).
    let triangle = FS * T * TAU / (2.0 * M1 * GAIN * (2.0 - (-T / (2.0 * TAU)).exp()));
    assert!((threshold(0.5, 10) / triangle - 1.0).abs() < 1e-14);
}

/// The sweep: 25 log-spaced `eps` in [1e-12, 1e-6] on the triangle.
fn sweep(engine: EngineKind) {
    for i in 0..25 {
        let eps = 10f64.powf(-12.0 + 6.0 * f64::from(i) / 24.0);
        check(engine, 0.5, eps, 10);
    }
}

#[test]
fn adaptive_amplitude_sweep_through_the_threshold_runs_clean() {
    sweep(EngineKind::Adaptive);
}

#[test]
fn exact_amplitude_sweep_through_the_threshold_runs_clean() {
    sweep(EngineKind::Exact);
}

proptest! {
    #![proptest_config(common::cases(32))]

    /// Any rise fraction, any `eps` in [1e-12, 1e-6], both engines.
    #[test]
    fn near_threshold_runs_are_clean_and_physical(
        exponent in -12.0..-6.0f64,
        r in 0.02..0.98f64,
    ) {
        let eps = 10f64.powf(exponent);
        check(EngineKind::Adaptive, r, eps, 3);
        check(EngineKind::Exact, r, eps, 3);
    }
}
