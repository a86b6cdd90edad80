//! The last adaptive/exact disagreements of the extremes soak
//! (`tests/extremes/*.json`): each engine ends in the right answer,
//! derived here from physics, or in a refusal that names the range left.

use stickslip::events::EventKind;
use stickslip::scenario::EngineKind;
use stickslip::{Report, Scenario, SimError};

fn fixture(name: &str) -> Scenario {
    let path = format!("{}/tests/extremes/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Scenario::from_json_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn with_engine(mut s: Scenario, engine: EngineKind) -> Scenario {
    s.solver.engine = engine;
    s
}

/// The events of the first `n` reversals and sticks after the run's start.
fn slip_events(r: &Report, n: usize) -> Vec<(EventKind, f64, f64)> {
    r.events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Reversal | EventKind::SlipToStick))
        .take(n)
        .map(|e| (e.kind, e.t, e.x2))
        .collect()
}

/// The located events carry the run's `rtol` (7.3e-8) and the drive's
/// force drifts by `2e-11 s / tau = 4e-8` of itself over the ringing:
/// 1e-6 relative is above both with a margin of 10.
const RINGING_TOLERANCE: f64 = 1e-6;

fn assert_close(what: &str, got: f64, expected: f64) {
    assert!(
        (got - expected).abs() <= RINGING_TOLERANCE * expected.abs(),
        "{what}: {got:e}, expected {expected:e}"
    );
}

#[test]
fn a_slider_ringing_on_a_stiff_support_reverses_every_half_period_and_sticks() {
    // A slip from rest at t = 0 on a support k3 = 2.2e21 N/m (c3 gives a
    // damping ratio of 1e-15, none): with the drive's force F_d constant
    // over the ringing (tau = 5e-4 s against 2e-11 s), x2 rings at
    // w = sqrt(k3 / M) about F_d - Fk / k3 going forward, about F_d + Fk / k3
    // going back. From rest at 0 it reverses at t = pi / w at 2 (F_d - Fk) / k3,
    // again at 2 pi / w at 4 Fk / k3 (the centres differ by 2 Fk / k3, so the
    // amplitude falls by that per half period), and comes to rest at 3 pi / w
    // at the first reversal's place less the second's, where F_d - k3 x2 is
    // within Fs: it sticks.
    let s = with_engine(fixture("exact_false_zeno_rigid_pwl"), EngineKind::Adaptive);
    let (m, k3) = (s.masses.m1 + s.masses.m2, s.supports.k3);
    let f = &s.friction;
    let normal = m * s.environment.g * s.environment.incline.cos()
        + f.spring_stiffness * f.spring_compression;
    let fk = f.mu_kinetic * normal;
    let half = std::f64::consts::PI / (k3 / m).sqrt();
    let r = stickslip::run(&s).unwrap_or_else(|e| panic!("adaptive: {e}"));
    let events = slip_events(&r, 3);
    let kinds: Vec<_> = events.iter().map(|e| e.0).collect();
    assert_eq!(
        kinds,
        [
            EventKind::Reversal,
            EventKind::Reversal,
            EventKind::SlipToStick
        ]
    );
    for (i, (_, t, _)) in events.iter().enumerate() {
        assert_close("event time", *t, (i + 1) as f64 * half);
    }
    let (x_first, x_second, x_stick) = (events[0].2, events[1].2, events[2].2);
    assert_close("second reversal's x2", x_second, 4.0 * fk / k3);
    assert_close("stick's x2", x_stick, x_first - x_second);
}

#[test]
fn the_exact_engine_refuses_a_slip_its_coordinates_cannot_resolve() {
    // Before: "chattering (Zeno) run: 200 mode switches within 1.56e-11 s
    // at t = 1.9e-24 s". The velocity guard's coordinates carry v2 as a
    // difference of 5.9e-2 m/s terms (the drive's xp' in its RC transient's
    // particular parts), and its slope as k3 = 2.2e21 times their position
    // terms: a rounding of 1.7e-8 m/s on the first Taylor coefficient over
    // the 6.9e-13 s sub-step, against the true a h = 3e-11 m/s. Every
    // coefficient is rounding, and each search put a crossing at the first
    // tolerance (9.8e-27 s) again; a velocity floor at that rounding only
    // let the rounding decide the reversals (x2 to 1.3e-19 m, 400 times
    // the ringing's 3.5e-22 m). So it is refused, naming the cause.
    let s = with_engine(fixture("exact_false_zeno_rigid_pwl"), EngineKind::Exact);
    match stickslip::run(&s) {
        Err(SimError::ExactDomain { reason, remedy }) => {
            assert!(
                reason.contains("rounding hides all of its motion"),
                "{reason}"
            );
            assert!(remedy.contains("adaptive"), "{remedy}");
        }
        Err(e) => panic!("another error: {e}"),
        Ok(r) => panic!("not refused: {} events", r.events.len()),
    }
}
