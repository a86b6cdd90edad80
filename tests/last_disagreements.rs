//! The last adaptive/exact disagreements of the extremes soak
//! (`tests/extremes/*.json`): each engine ends in the right answer,
//! derived here from physics, or in a refusal that names the range left.

use stickslip::scenario::EngineKind;
use stickslip::vocabulary::EventKind;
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

/// Both engines, in the order adaptive, exact.
fn both(name: &str) -> [Report; 2] {
    [EngineKind::Adaptive, EngineKind::Exact].map(|engine| {
        let s = with_engine(fixture(name), engine);
        stickslip::run(&s).unwrap_or_else(|e| panic!("{engine:?}: {e}"))
    })
}

#[test]
fn jumps_move_a_stuck_rigid_slider_by_m1_dxp_over_m_to_the_stick_placement_bound() {
    // tau = 0, Fs = 382 N against drive forces of 0.05 N: the slider sticks
    // but at the drive's jumps and corners. A jump of u moves x2 by
    // m1 gain du / M; a corner gives v2 some 1e-14 m/s, which friction
    // stops within v2 M / Fk = 6e-20 s after v2^2 M / (2 Fk) = 1e-33 m. So
    // every cycle's step is m1 gain A sum(du) / M = 8.2919708750e-10 m.
    // Neither engine reaches it exactly (the soak saw them 5e-5 apart): a
    // stick is placed at the far side of its bracket, up to one event
    // tolerance `4 eps t_cycle` (7.4e-10 s late in the cycle) past the
    // root, and over that overshoot the slip's friction moves the slider by
    // (Fk / M) delta^2 / 2 (7.4e-14 m at 0.93 T). The bound is the sum of
    // that over the cycle's four slips; reached: 0.7 of it (adaptive), 0.3
    // (exact).
    let s = fixture("adaptive_exact_step_disagreement_5e-5");
    let (m1, m) = (s.masses.m1, s.masses.m1 + s.masses.m2);
    let points = s.drive.points.as_ref().expect("a pwl drive");
    let du: f64 = points
        .windows(2)
        .filter(|w| w[0][0] == w[1][0])
        .map(|w| w[1][1] - w[0][1])
        .sum();
    let expected = m1 * s.gain() * s.drive.amplitude * du / m;
    let f = &s.friction;
    let normal = m * s.environment.g * s.environment.incline.cos()
        + f.spring_stiffness * f.spring_compression;
    let fk = f.mu_kinetic.max(f.mu_kinetic_backward.unwrap_or(0.0)) * normal;
    let period = 1.0 / s.drive.frequency;
    let slips = [
        0.1778778045844283,
        0.3223192281547035,
        0.5459204981314063,
        0.9316343168199264,
    ];
    let bound: f64 = slips
        .iter()
        .map(|phase| 0.5 * fk / m * (4.0 * f64::EPSILON * phase * period).powi(2))
        .sum();
    for r in both("adaptive_exact_step_disagreement_5e-5") {
        for c in &r.cycles {
            assert!(
                (c.step - expected).abs() <= bound,
                "{:?} cycle {}: step {:e}, expected {expected:e} within {bound:e}",
                r.engine,
                c.index,
                c.step
            );
        }
    }
}

#[test]
fn an_overdamped_slide_to_a_support_spring_ends_where_the_spring_holds_it() {
    // A level slider pushed by load = -0.54 N against Fk = 0.083 N onto
    // k3 = 2.4e-3 N/m, with c1 = 0.029 N s/m (damping ratio 4.4): after the
    // start's impulse (v0 = -1.3e-13 m/s) friction and load reverse it at
    // t = |v0| M / (|load| + Fk) = 9.81e-16 s, and it creeps to
    // (|load| - Fk) / k3 = 190.387 m at the slow rate 0.082 /s, never
    // reaching v2 = 0 in exact arithmetic: where an engine sticks on the way
    // (the exact engine at 383 s, with v2 at the rounding of x2) is rounding.
    // The reversal is checked to the event tolerance 4 eps 1e-6 T, and the
    // second cycle's step, zero (the transient has decayed by e^-1600 and
    // the drive repeats), to 16 eps of x2, the positions' rounding
    // (reached: 0.7 eps x2 adaptive, 4.7 exact: the soak's disagreement was
    // a comparison relative to the step), as is the place it rests at
    // (reached: 0.7 and 2).
    let s = fixture("adaptive_exact_event_count_6_vs_7");
    let m = s.masses.m1 + s.masses.m2;
    let f = &s.friction;
    let fk = f.mu_kinetic * m * s.environment.g;
    let tolerance = 4.0 * f64::EPSILON * 1e-6 / s.drive.frequency;
    let rest = (s.environment.load.abs() - fk) / s.supports.k3;
    // At a cycle's start the slider rests where the spring also takes the
    // damper's c1 xp' of the drive's last segment (0.5 nm).
    let points = s.drive.points.as_ref().expect("a pwl drive");
    let [a, b] = [points[points.len() - 2], points[points.len() - 1]];
    let xp_dot = s.gain() * s.drive.amplitude * (b[1] - a[1]) / (b[0] - a[0]) * s.drive.frequency;
    let held = rest + s.supports.c1 * xp_dot / s.supports.k3;
    for r in both("adaptive_exact_event_count_6_vs_7") {
        let v0 = r.events[0].v2;
        let reversal = r.events[1];
        assert_eq!(reversal.kind, EventKind::Reversal, "{:?}", r.engine);
        let expected = v0.abs() * m / (s.environment.load.abs() + fk);
        assert!(
            (reversal.t - expected).abs() <= tolerance,
            "{:?}: reversal at {:e}, expected {expected:e} within {tolerance:e}",
            r.engine,
            reversal.t
        );
        let last = r.cycles.last().expect("two cycles");
        let ulp = 16.0 * f64::EPSILON * rest;
        assert!(
            last.step.abs() <= ulp,
            "{:?}: step {:e} beyond {ulp:e}",
            r.engine,
            last.step
        );
        assert!(
            (last.x2_start - held).abs() <= ulp,
            "{:?}: x2 = {:e}, spring's rest {held:e}",
            r.engine,
            last.x2_start
        );
    }
}
