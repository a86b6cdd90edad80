//! The exact engine as the oracle: the adaptive engines must match it event
//! for event on random devices, and their error must fall at their order.

mod common;

use common::{Tol, assert_close, prop_close};
use proptest::prelude::*;

use stickslip::internals::drive::Drive;
use stickslip::internals::model::Guard;
use stickslip::internals::model::{Compliant, HybridModel};
use stickslip::scenario::{DampingForm, DriveDirection, EngineKind, Initial, Method, ModelKind};
use stickslip::vocabulary::Event;
use stickslip::vocabulary::{Mode, PhysState};
use stickslip::{Report, Scenario};

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("run failed: {e}"))
}

fn exact(s: &Scenario) -> Report {
    let mut s = s.clone();
    s.solver.engine = EngineKind::Exact;
    run(&s)
}

/// Drops graze pairs: two events within `dt` of each other that bring the
/// slider back to the mode it had (a slip that ends where it starts, or a
/// stick that lasts no time). Below the adaptive engine's time resolution
/// such a pair is decided by rounding, and either answer is right to it.
fn without_grazes(events: &[Event], dt: f64) -> Vec<Event> {
    let mut out: Vec<Event> = Vec::with_capacity(events.len());
    let mut i = 0;
    while i < events.len() {
        let e = events[i];
        let before = out.last().map(|p| p.mode);
        if i + 1 < events.len() && events[i + 1].t - e.t < dt && before == Some(events[i + 1].mode)
        {
            i += 2;
            continue;
        }
        out.push(e);
        i += 1;
    }
    out
}

/// Event logs agree once grazes shorter than `graze` are dropped: same
/// kinds and modes, times within `dt`, positions within `dx`.
#[track_caller]
fn assert_same_events(
    a: &[Event],
    b: &[Event],
    graze: f64,
    (dt, dx): (f64, f64),
) -> Result<(), TestCaseError> {
    let (a, b) = (without_grazes(a, graze), without_grazes(b, graze));
    prop_assert_eq!(a.len(), b.len(), "event counts differ");
    for (x, y) in a.iter().zip(&b) {
        prop_assert_eq!(
            (x.kind, x.mode),
            (y.kind, y.mode),
            "at t = {} / {}",
            x.t,
            y.t
        );
        prop_close(x.t, y.t, Tol::Abs(dt), "event time")?;
        prop_close(x.x2, y.x2, Tol::Abs(dx), format_args!("x2 at t = {}", y.t))?;
    }
    Ok(())
}

/// Whether a stick shorter than `dt` sits between two slips in the same direction.
fn has_touch(events: &[Event], dt: f64) -> bool {
    events.windows(3).any(|w| {
        w[0].mode != stickslip::vocabulary::Mode::Stick
            && w[1].mode == stickslip::vocabulary::Mode::Stick
            && w[2].t - w[1].t < dt
            && w[2].mode == w[0].mode
    })
}

fn rigid_device() -> impl Strategy<Value = Scenario> {
    (
        (
            1e-3..1e-2f64,
            1e-3..1e-2f64,
            10.0..200.0f64,
            30.0..200.0f64,
            300.0..3000.0f64,
        ),
        (
            prop_oneof![Just(0.0), 0.01..0.3f64],
            any::<bool>(),
            0.1..0.5f64,
            1.0..1.5f64,
        ),
        (-0.1..0.1f64, -2e-3..2e-3f64),
        prop_oneof![
            Just([0.0; 4]),
            (0.0..200.0f64, 0.0..0.05f64, 0.0..500.0f64, 0.0..0.05f64)
                .prop_map(|(a, b, c, d)| [a, b, c, d])
        ],
    )
        .prop_map(
            |((m1, m2, r, u, f), (rise, back, mu_k, ratio), (incline, load), [k1, c1, k3, c3])| {
                let mut s = Scenario::table1();
                s.masses.m1 = m1;
                s.masses.m2 = m2;
                s.piezo.resistance = r;
                s.drive.amplitude = u;
                s.drive.frequency = f;
                s.drive.rise_fraction = rise;
                s.drive.direction = if back {
                    DriveDirection::Backward
                } else {
                    DriveDirection::Forward
                };
                s.drive.cycles = 3;
                s.friction.mu_kinetic = mu_k;
                s.friction.mu_static = mu_k * ratio;
                s.environment.incline = incline;
                s.environment.load = load;
                s.supports = stickslip::scenario::Supports { k1, c1, k3, c3 };
                s.solver.rtol = 1e-12;
                s
            },
        )
}

fn compliant_device() -> impl Strategy<Value = Scenario> {
    (
        (
            2e-3..8e-3f64,
            2e-3..8e-3f64,
            40.0..150.0f64,
            5e7..3e8f64,
            0.03..0.2f64,
        ),
        // mu_static / mu_kinetic (the last): equal in a quarter of the cases,
        // where a slip starts with zero acceleration and rounding alone once
        // decided whether it went on.
        (
            any::<bool>(),
            any::<bool>(),
            0.15..0.4f64,
            -0.1..0.1f64,
            0.0..0.3f64,
            prop_oneof![1 => Just(1.0), 3 => 1.0..1.5f64],
        ),
        // Supports, a load and backward friction of their own, each in some
        // of the cases.
        (
            prop_oneof![
                2 => Just([0.0; 4]),
                1 => (0.0..1e4f64, 0.0..1.0f64, 0.0..1e3f64, 0.0..0.5f64)
                    .prop_map(|(a, b, c, d)| [a, b, c, d])
            ],
            prop_oneof![2 => Just(0.0), 1 => -3e-3..3e-3f64],
            prop_oneof![2 => Just(None), 1 => (0.15..0.4f64, 1.0..1.3f64).prop_map(Some)],
        ),
    )
        .prop_map(
            |(
                (m1, m2, u, kp, zeta),
                (elastic, back, mu, incline, rise, ratio),
                ([k1, c1, k3, c3], load, backward),
            )| {
                let mut s = Scenario::table1();
                s.model = ModelKind::Compliant;
                s.masses.m1 = m1;
                s.masses.m2 = m2;
                s.drive.amplitude = u;
                s.drive.cycles = 2;
                s.drive.rise_fraction = rise;
                s.drive.direction = if back {
                    DriveDirection::Backward
                } else {
                    DriveDirection::Forward
                };
                s.piezo.stiffness = kp;
                s.piezo.damping = 2.0 * zeta * (kp * m1 * m2 / (m1 + m2)).sqrt();
                s.piezo.damping_form = if elastic {
                    DampingForm::Elastic
                } else {
                    DampingForm::Relative
                };
                s.friction.mu_static = mu * ratio;
                s.friction.mu_kinetic = mu;
                if let Some((mu_b, ratio_b)) = backward {
                    s.friction.mu_kinetic_backward = Some(mu_b);
                    s.friction.mu_static_backward = Some(mu_b * ratio_b);
                }
                s.environment.incline = incline;
                s.environment.load = load;
                s.supports = stickslip::scenario::Supports { k1, c1, k3, c3 };
                // The tightest rtol, not the rigid test's 1e-12: an event's
                // time error is the state error over the guard's slope, and
                // where the force rises slowly through Fs, or v2 slowly comes
                // to rest, DOP853 was off by 2.1e-12 s at 1e-12 (one device in
                // 400) and 1.4e-12 s at 1e-13 (one in 4,000; 8.7e-16 s at 1e-14).
                s.solver.rtol = 1e-14;
                s
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig {
        max_global_rejects: 100_000,
        ..common::cases(32)
    })]

    /// Rigid devices with supports, incline and load: the adaptive engine at
    /// rtol 1e-12 sees the exact engine's events, at times within 3e-11 of
    /// the period and positions and steps within 3e-11 of the stroke n d33 U
    /// (measured over the default cases: 3.0e-12, 4.5e-12 and 5.4e-12; a
    /// soak of 400 fresh cases found a time 1.23e-11 of the period off).
    #[test]
    fn rigid_adaptive_matches_exact(s in rigid_device()) {
        let (a, e) = (run(&s), exact(&s));
        let period = 1.0 / s.drive.frequency;
        let stroke = s.gain() * s.drive.amplitude;
        assert_same_events(&a.events, &e.events, 1e-9 * period, (3e-11 * period, 3e-11 * stroke))?;
        for (x, y) in a.cycles.iter().zip(&e.cycles) {
            prop_close(x.step, y.step, Tol::Abs(3e-11 * stroke), "step")?;
        }
    }

    /// The compliant devices below at the default rtol 1e-10, which DOP853
    /// steps by maps (`solver.step_maps`, the default): within bounds
    /// derived from the tolerance ([`assert_matches_by_tolerance`]). Soaked:
    /// seeds 1, 2, 5, 11, 99, 777, 4242 and 31337 at 4,000 cases; before the
    /// step cap was cut from DOP853's stability radius (5.96) to its trusted
    /// radius (5.0), four of them failed on slow come-to-rests (2-7 times
    /// the bound), and with the evaluated stages two.
    #[test]
    fn compliant_mapped_matches_exact(s in compliant_device()) {
        let mut s = s;
        s.solver.rtol = 1e-10;
        s.solver.method = Method::Dop853;
        let (a, e) = (run(&s), exact(&s));
        prop_assume!(!has_touch(&e.events, 1e-3 * 1e-3));
        assert_matches_by_tolerance(&s, &a, &e)?;
    }

    /// Compliant devices, both damping forms, with supports, load and
    /// direction-dependent friction in some cases: the same, the stack's
    /// ringing included.
    #[test]
    fn compliant_adaptive_matches_exact(s in compliant_device()) {
        let (a, e) = (run(&s), exact(&s));
        // A touch of v2 = 0 (its minimum within rounding of zero) gives the
        // exact engine a brief stick, the slider resuming its direction, that
        // sampling at any tolerance can miss (seen: 40 and 120 ns); after it
        // the two runs differ by that stick. Such runs are not compared.
        prop_assume!(!has_touch(&e.events, 1e-3 * 1e-3));
        // At rtol 1e-14 (measured over the default cases: times 4.4e-16 s,
        // positions 6.1e-14 and steps 4.3e-14 of the stroke; soaks found
        // 8.7e-16 s in 4,000 cases, and up to 4.7e-14 s in 1,300 fresh
        // ones, on slow crossings, where an event's time is the state's
        // error over the guard's slope): bounds 2-8x.
        let stroke = s.gain() * s.drive.amplitude;
        assert_same_events(&a.events, &e.events, 1e-9 * 1e-3, (1e-13, 5e-13 * stroke))?;
        for (x, y) in a.cycles.iter().zip(&e.cycles) {
            prop_close(x.step, y.step, Tol::Abs(3e-13 * stroke), "step")?;
        }
    }
}

/// The slope `g'` of the guard that ended `before` at the exact engine's
/// event `e`: `c · y' + d/ds (drive part)`, from the model's ODE in that
/// mode at the event's state. An event's time is off by its guard's error
/// over this slope, so slow crossings are ill-conditioned.
fn guard_slope(model: &Compliant, drive: &Drive, before: Mode, e: &Event) -> f64 {
    let guard = match (before.direction(), e.mode.direction()) {
        (Some(dir), _) => Guard::VelocityZero(dir),
        (None, Some(dir)) => Guard::StaticLimit(dir),
        (None, None) => return f64::INFINITY,
    };
    let mut piece = drive.first_piece();
    while piece.t1 <= e.t {
        match drive.next_piece(&piece) {
            Some(next) => piece = next,
            None => break,
        }
    }
    let s = e.t - piece.t0;
    let x = PhysState {
        x1: e.x1,
        v1: e.v1,
        x2: e.x2,
        v2: 0.0,
    };
    let y = model.coords(before, &piece, s, &x);
    let form = model.guard_form(before, &piece, guard);
    let [_, d2, d3] = form.drive.expect("drive terms").d;
    let transient = -d3 * piece.inv_tau * (-s * piece.inv_tau).exp();
    form.state.dot(&model.rhs(before, &piece, s, &y)) + d2 + if d3 == 0.0 { 0.0 } else { transient }
}

/// The adaptive run `a` of `s` against the exact run `e`, with bounds
/// derived from the tolerance: a run of `n` accepted steps, each with a
/// local error within `rtol` of the state (which the estimate vouches for
/// inside the integrator's trusted radius, where the engine keeps every
/// mode), is off by at most `eps = n rtol` of the state's scale (errors
/// add; these damped modes do not amplify them over a few cycles). So,
/// after dropping grazes:
/// - the same kinds and modes;
/// - `x2` within `eps` of the position scale at every event, where the
///   slider is at rest and `x2` does not depend on the event's time;
/// - times within the guard's error over its slope ([`guard_slope`]):
///   `eps` of the velocity scale for a slip's end, `eps` of the force the
///   state's error makes (`kp dx + cp dv`) for a stick's.
fn assert_matches_by_tolerance(s: &Scenario, a: &Report, e: &Report) -> Result<(), TestCaseError> {
    let model = Compliant::of(s);
    let drive = Drive::new(&s.drive, &s.piezo);
    let eps = a.stats.steps_accepted as f64 * s.solver.rtol;
    let stroke = s.gain() * s.drive.amplitude;
    let x_scale = e
        .events
        .iter()
        .fold(stroke, |m, x| m.max(x.x1.abs()).max(x.x2.abs()));
    let v_scale = e
        .events
        .iter()
        .fold(0.0f64, |m, x| m.max(x.v1.abs()).max(x.v2.abs()));
    let dx = eps * x_scale;
    let dv = eps * v_scale;
    let df = s.piezo.stiffness * dx + s.piezo.damping * dv;
    // Grazes below the time resolution (1e-6 of the period) are dropped.
    let resolution = 1e-6 / s.drive.frequency;
    let (ae, ee) = (
        without_grazes(&a.events, resolution),
        without_grazes(&e.events, resolution),
    );
    prop_assert_eq!(ae.len(), ee.len(), "event counts differ");
    let mut before = Mode::Stick;
    for (x, y) in ae.iter().zip(&ee) {
        prop_assert_eq!(
            (x.kind, x.mode),
            (y.kind, y.mode),
            "at t = {} / {}",
            x.t,
            y.t
        );
        prop_close(x.x2, y.x2, Tol::Abs(dx), format_args!("x2 at t = {}", y.t))?;
        let slope = guard_slope(&model, &drive, before, y).abs();
        let dg = if before == Mode::Stick { df } else { dv };
        // The located crossing itself is within 4 ulps of t.
        let dt = 8.0 * f64::EPSILON * y.t.abs() + dg / slope;
        prop_close(
            x.t,
            y.t,
            Tol::Abs(dt),
            format_args!("{:?} time (slope {slope:e})", y.kind),
        )?;
        before = y.mode;
    }
    for (x, y) in a.cycles.iter().zip(&e.cycles) {
        prop_close(x.step, y.step, Tol::Abs(2.0 * dx), "step")?;
    }
    Ok(())
}

/// Events of `s` against the exact engine's: same kinds and modes, times
/// within `dt`.
#[track_caller]
fn assert_events_match(s: &Scenario, dt: f64) {
    let (a, e) = (run(s), exact(s));
    assert_eq!(a.events.len(), e.events.len());
    for (x, y) in a.events.iter().zip(&e.events) {
        assert_eq!((x.kind, x.mode), (y.kind, y.mode));
        assert_close(x.t, y.t, Tol::Abs(dt), "event time");
    }
}

#[test]
fn a_long_ramp_with_supports_matches_exact() {
    // Soak seed 11 of `compliant_adaptive_matches_exact` (3,000 cases):
    // elastic damping, supports, a backward sawtooth whose ramp lasts
    // 0.83 ms, and a 0.68 ms slip that comes slowly to rest. Stepped by
    // maps at this rtol, each mapped step had covered its rung's length
    // while the clock advanced by the rounded `s + h` (since corrected; see
    // `tests/step_maps.rs`), and the slip ended 3.4e-12 s early. Now every
    // event is within 4.9e-16 s by maps (6.7e-15 s by the stages): 6x.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.masses.m1 = 0.0038627040784993487;
    s.masses.m2 = 0.002426803216769507;
    s.piezo.stiffness = 69393227.34230454;
    s.piezo.damping = 123.26797168615032;
    s.piezo.damping_form = DampingForm::Elastic;
    s.friction.mu_static = 0.38410694244564664;
    s.friction.mu_kinetic = 0.3064662705225209;
    s.friction.mu_static_backward = Some(0.2664644745173626);
    s.friction.mu_kinetic_backward = Some(0.2664644745173626);
    s.environment.incline = -0.011417209681432314;
    s.environment.load = 0.0008633418619586784;
    s.supports = stickslip::scenario::Supports {
        k1: 8682.601518294785,
        c1: 0.323580196949022,
        k3: 961.6131404054153,
        c3: 0.197263845379509,
    };
    s.drive.direction = DriveDirection::Backward;
    s.drive.amplitude = 40.0;
    s.drive.rise_fraction = 0.16822548738765286;
    s.drive.cycles = 2;
    s.solver.rtol = 1e-14;
    assert_events_match(&s, 3e-15);
}

#[test]
fn dead_modes_stay_inside_the_stability_region() {
    // The fixed seed of a mapped cross-validation proptest (1,500 cases, rtol
    // 1e-10): elastic damping, supports, a backward sawtooth. During the
    // second cycle's 0.53 ms slip the stack's ringing had died out, and
    // DOP853 grew its steps to 37 us, `h |lambda|` = 12.7 against its
    // stability radius 5.96: the dead mode's rounding grew unseen by the
    // error estimate, `v2` was off by 1.3e-9 m/s and the final reversal
    // 1.3e-12 s early. With steps capped at its trusted radius (5.0) it is
    // 1e-17 s off.
    // The reversal is well conditioned (v2' = 877 m/s^2): its time is off by
    // the velocity's error over that slope, some n rtol v = 500 x 1e-10 x
    // 1.7e-3 m/s, over 877 m/s^2: 1e-13 s. Measured over all events:
    // 1.7e-15 s; bound 6x that.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.masses.m1 = 0.004362277062571075;
    s.masses.m2 = 0.0020935960613055805;
    s.piezo.stiffness = 236216522.60787246;
    s.piezo.damping = 222.96550275858186;
    s.piezo.damping_form = DampingForm::Elastic;
    s.friction.mu_static = 0.4719170823638956;
    s.friction.mu_kinetic = 0.3887527962160187;
    s.friction.mu_static_backward = Some(0.2625254351557702);
    s.friction.mu_kinetic_backward = Some(0.2625254351557702);
    s.environment.incline = -0.08074239864131001;
    s.supports = stickslip::scenario::Supports {
        k1: 9512.185515053021,
        c1: 0.8217709501951076,
        k3: 379.99212330593787,
        c3: 0.49474993647918974,
    };
    s.drive.direction = DriveDirection::Backward;
    s.drive.amplitude = 73.39918525043139;
    s.drive.rise_fraction = 0.2355612340139225;
    s.drive.cycles = 2;
    s.solver.method = Method::Dop853;
    s.solver.rtol = 1e-10;
    assert_events_match(&s, 1e-14);
}

#[test]
fn reference_tolerances_by_maps_match_exact() {
    // Soak seed 11 of `compliant_adaptive_matches_exact` (4,000 cases): a
    // 0.69 ms slip that comes slowly to rest, at rtol 1e-14. By maps, whose
    // rounding repeats at every step that reuses them, it ended 1.6e-12 s
    // late, with steps beyond DOP853's trusted radius; maps were then kept
    // to rtol >= 1e-11. Within the radius every event is 4.5e-16 s off by
    // maps (7.6e-17 s by the stages): bound 6.7x.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.masses.m1 = 0.002758941913237618;
    s.masses.m2 = 0.0029382400191158395;
    s.piezo.stiffness = 108661606.32831451;
    s.piezo.damping = 149.3735301619276;
    s.piezo.damping_form = DampingForm::Elastic;
    s.friction.mu_static = 0.36234878572276674;
    s.friction.mu_kinetic = 0.2616867825988945;
    s.friction.mu_static_backward = Some(0.3341958923167139);
    s.friction.mu_kinetic_backward = Some(0.3341958923167139);
    s.environment.incline = 0.0989783809162751;
    s.environment.load = -0.0008889494431508767;
    s.supports = stickslip::scenario::Supports {
        k1: 3756.075913903594,
        c1: 0.016065514918805587,
        k3: 24.743870334054915,
        c3: 0.013304877727160087,
    };
    s.drive.amplitude = 118.27847662471991;
    s.drive.rise_fraction = 0.22296268008918244;
    s.drive.cycles = 2;
    s.solver.rtol = 1e-14;
    assert_events_match(&s, 3e-15);

    // Soak seed 11 of a mapped cross-validation proptest (4,000 cases, then
    // at rtol 1e-12): the same kind of slow come-to-rest ended 1.6e-10 s
    // early by maps; now 1.3e-16 s (1.5e-15 s by the stages): bound 7.8x.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.masses.m1 = 0.006454191983990466;
    s.masses.m2 = 0.004831121083903764;
    s.piezo.stiffness = 232028759.17967188;
    s.piezo.damping = 244.50891331570836;
    s.piezo.damping_form = DampingForm::Elastic;
    s.friction.mu_static = 0.38800326300469523;
    s.friction.mu_kinetic = 0.3570396991988508;
    s.environment.incline = 0.03361354617080166;
    s.supports = stickslip::scenario::Supports {
        k1: 5653.370420079533,
        c1: 0.6711828051549671,
        k3: 19.476386757970342,
        c3: 0.2960282519563629,
    };
    s.drive.amplitude = 79.61726819005648;
    s.drive.rise_fraction = 0.13108556082900885;
    s.drive.cycles = 2;
    s.solver.rtol = 1e-12;
    assert_events_match(&s, 1e-15);
}

#[test]
fn adaptive_error_falls_at_the_integrators_order() {
    // The undamped stack ringing with the slider held (mu = 10, released
    // from x1 = 1e-10 m, no drive, tau = 0, one 2 ms piece, 82 periods of
    // sqrt(kp/m1) = 41 kHz): against the
    // exact engine, the error of the final state after N accepted steps
    // falls like N^-p for a method of order p (the work-precision slope).
    // Fit the slope over rtol 1e-6..1e-10: within 0.5 of the order
    // (measured: dopri5 -5.11, dop853 -7.95).
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.piezo.resistance = 0.0;
    s.piezo.damping = 0.0;
    s.drive.amplitude = 0.0;
    s.drive.frequency = 500.0;
    s.drive.cycles = 1;
    s.friction.mu_static = 10.0;
    s.friction.mu_kinetic = 10.0;
    s.initial = Some(Initial {
        x1: 1e-10,
        ..Default::default()
    });
    let reference = exact(&s).final_state;
    assert!(reference.x1.abs() > 1e-14, "still ringing at the end");
    for (method, order) in [(Method::Dopri5, 5.0), (Method::Dop853, 8.0)] {
        let mut points = Vec::new();
        for rtol in [1e-6, 1e-7, 1e-8, 1e-9, 1e-10] {
            let mut t = s.clone();
            t.solver.method = method;
            t.solver.rtol = rtol;
            t.solver.atol = 1e-22;
            let r = run(&t);
            let err = (r.final_state.x1 - reference.x1).abs()
                + (r.final_state.v1 - reference.v1).abs() * 1e-5;
            points.push(((r.stats.steps_accepted as f64).ln(), err.max(1e-30).ln()));
        }
        // Least-squares slope of ln(error) against ln(steps).
        let n = points.len() as f64;
        let (mx, my) = (
            points.iter().map(|p| p.0).sum::<f64>() / n,
            points.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let slope = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / points.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        assert_close(
            slope,
            -order,
            Tol::Abs(0.5),
            format_args!("{method:?}: work-precision slope of {points:?}"),
        );
    }
}

#[test]
fn a_sub_step_cut_short_by_rounding_is_not_propagated_in_full() {
    // A 1.4 us rise piece (rise_fraction 1.4e-3) whose last sub-step fell
    // an ulp short of the piece's end: the exact engine once propagated it
    // by a whole sub-step anyway, and v2 jumped by 17% at the breakpoint.
    // The first reversal must agree with the adaptive engine's, an
    // independent integration: DOP853 and Vern7 at rtol 1e-14, whose
    // spread bounds their own error. Measured: the two 3.3e-18 s apart
    // (about 1,000 ulps of t), the exact engine 3.3e-18 s from DOP853 (and
    // on Vern7); bound 3x. The bug moved the reversal by far more.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.masses.m1 = 0.004502736225284927;
    s.masses.m2 = 0.005532375600745135;
    s.piezo.stiffness = 55793152.521716304;
    s.piezo.damping = 51.25014333937837;
    s.friction.mu_static = 0.4224443018950253;
    s.friction.mu_kinetic = 0.28274281522147565;
    s.environment.incline = 0.01836688367644184;
    s.drive.amplitude = 118.81920081807296;
    s.drive.rise_fraction = 0.0013777878323150334;
    s.drive.cycles = 1;
    let first_reversal = |r: &Report| {
        r.events
            .iter()
            .find(|e| e.kind == stickslip::vocabulary::EventKind::Reversal)
            .expect("a reversal")
            .t
    };
    let adaptive = |method| {
        let mut s = s.clone();
        s.solver.method = method;
        s.solver.rtol = 1e-14;
        first_reversal(&run(&s))
    };
    let (dop853, vern7) = (adaptive(Method::Dop853), adaptive(Method::Vern7));
    assert_close(vern7, dop853, Tol::Abs(1e-17), "Vern7 against DOP853");
    assert_close(
        first_reversal(&exact(&s)),
        dop853,
        Tol::Abs(1e-17),
        "the exact engine against DOP853",
    );
}

/// No two events within `dt` of each other: a run that chatters fails.
fn assert_apart(events: &[Event], dt: f64) {
    for w in events.windows(2) {
        assert!(w[1].t - w[0].t > dt, "events at {} and {}", w[0].t, w[1].t);
    }
}

/// `a` logs `e`'s events one for one: kinds and modes, times within `dt`.
#[track_caller]
fn assert_one_for_one(a: &[Event], e: &[Event], dt: f64, what: &str) {
    assert_eq!(a.len(), e.len(), "{what}: event counts");
    for (x, y) in a.iter().zip(e) {
        assert_eq!((x.kind, x.mode), (y.kind, y.mode), "{what}: at t = {}", x.t);
        assert_close(x.t, y.t, Tol::Abs(dt), format_args!("{what}: event time"));
    }
}

#[test]
fn a_slip_that_starts_with_zero_acceleration_does_not_chatter() {
    // Compliant Table 1 has mu_static = mu_kinetic, so a stick-to-slip
    // starts with a2 = (Fs - Fk)/m2 = 0 and v2's first Taylor coefficient is
    // pure rounding. The exact engine once read a negative rounding as the
    // slip's end, and logged slip/stick/slip within 3e-16 s (at 1.4698 ms).
    // DOP853 at rtol 1e-13, an independent integration, is the reference:
    // the same events, within 5e-15 s (measured 1.3e-15 s).
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 3;
    let e = exact(&s);
    assert_apart(&e.events, 1e-9);
    s.solver.method = Method::Dop853;
    s.solver.rtol = 1e-13;
    assert_one_for_one(&run(&s).events, &e.events, 5e-15, "DOP853 at rtol 1e-13");
}

#[test]
fn a_slip_from_rest_never_leaves_backwards_over_many_cycles() {
    // The rounding of a zero-acceleration slip start grows as the run goes
    // on; past cycle 108 of compliant Table 1 it passed the 16-ulp bound
    // and the exact engine logged stick/slip/stick/slip within 5e-15 s once
    // a cycle. The transition rule makes a slip from rest leave forwards
    // (g' = (s F - Fk)/m2 >= 0), so over 150 cycles no two events are a
    // nanosecond apart, and the events are the adaptive engine's at rtol
    // 1e-12, one for one, within 5e-14 s (measured 9.1e-15 s).
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 150;
    let e = exact(&s);
    assert_apart(&e.events, 1e-9);
    s.solver.rtol = 1e-12;
    assert_one_for_one(&run(&s).events, &e.events, 5e-14, "adaptive at rtol 1e-12");
}

/// Counts what an observer is shown.
#[derive(Default)]
struct Watcher {
    records: usize,
    dense: usize,
    last: f64,
}

impl stickslip::internals::engine::Observer for Watcher {
    fn record(
        &mut self,
        t: f64,
        _: &stickslip::internals::drive::Piece,
        _: stickslip::vocabulary::Mode,
        x: &stickslip::vocabulary::PhysState,
    ) {
        assert!(t >= self.last, "recorded {t} after {}", self.last);
        assert!(x.is_finite());
        self.last = t;
        self.records += 1;
    }
    fn step(
        &mut self,
        _: &stickslip::internals::drive::Piece,
        _: stickslip::vocabulary::Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> stickslip::vocabulary::PhysState,
    ) {
        assert!(dense(0.5 * (t0 + t1)).is_finite());
        self.dense += 1;
    }
}

#[test]
fn watching_an_exact_run_does_not_change_it() {
    // The exact engine takes double sub-steps where the guards allow and
    // shows an observer each half; the run itself must be the same bits.
    for model in [ModelKind::Rigid, ModelKind::Compliant] {
        let mut s = Scenario::table1();
        s.model = model;
        s.drive.cycles = 5;
        s.solver.engine = EngineKind::Exact;
        let plain = run(&s);
        let mut watcher = Watcher::default();
        let watched = stickslip::run_observed(&s, &mut watcher).unwrap();
        let strip = |mut r: Report| {
            r.stats.wall_time_s = 0.0;
            r
        };
        assert_eq!(strip(plain), strip(watched), "{model:?}");
        assert!(
            watcher.dense > 100,
            "{model:?}: {} steps shown",
            watcher.dense
        );
    }
}

/// The two devices on which random soaks (seeds 99) caught the adaptive
/// engine missing a brief excursion: in both the dip's bottom lay in a
/// step's last sample interval, where the dip shows only at the next
/// step's first sample, after this step's dense output is gone.
fn dip_at_a_step_end(brief_slip: bool) -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 2;
    if brief_slip {
        // A 0.22 us slip inside a stick (|F2| passes Fs), at 1.7971 ms.
        s.masses.m1 = 0.004599053049862659;
        s.masses.m2 = 0.006053986799810918;
        s.drive.amplitude = 86.92125219779123;
        s.piezo.stiffness = 95900785.79236904;
        s.piezo.damping = 36.69882313402825;
        s.friction.mu_static = 0.27453999713024907;
        s.environment.incline = 0.08644677882291295;
        s.drive.direction = DriveDirection::Backward;
        s.drive.rise_fraction = 0.027268816237944804;
    } else {
        // A 57 ns stick between two backward slips (v2 touches 0), at 1.1673 ms.
        s.masses.m1 = 0.002626605030082184;
        s.masses.m2 = 0.007273540626268225;
        s.drive.amplitude = 110.335511698535;
        s.piezo.stiffness = 249110561.40788603;
        s.piezo.damping = 180.6125266110178;
        s.friction.mu_static = 0.2059198236451469;
        s.environment.incline = 0.028936052453396883;
    }
    s.friction.mu_kinetic = s.friction.mu_static;
    s
}

#[test]
fn a_dip_whose_bottom_ends_a_step_is_found() {
    // The exact engine isolates both excursions with a proof; the adaptive
    // engine at rtol 1e-12 and 1e-13 must log the same events (it missed
    // both pairs before the end-of-step slope check: 58 of 60, 35 of 37),
    // within 3e-12 s (measured 5.7e-13 s).
    for brief_slip in [true, false] {
        let s = dip_at_a_step_end(brief_slip);
        let e = exact(&s);
        assert_eq!(e.events.len(), if brief_slip { 60 } else { 37 });
        for rtol in [1e-12, 1e-13] {
            let mut s = s.clone();
            s.solver.rtol = rtol;
            let what = format!("rtol {rtol}");
            assert_one_for_one(&run(&s).events, &e.events, 3e-12, &what);
        }
    }
}

#[test]
fn an_rc_time_constant_on_an_eigenvalue_needs_no_special_case() {
    // Compliant Table 1 with the stack over-damped (zeta = 2 for m1 on the
    // stack: eigenvalues -w0 (2 -+ sqrt 3) of the stick mode) and the RC
    // constant set on the slow one, tau = 1 / (w0 (2 - sqrt 3)): the
    // forcing e^{-s/tau} is then resonant with the stick mode, where a
    // modal or undetermined-coefficients solution needs an s e^{-s/tau}
    // term. The matrix exponential needs none: the events are DOP853's at
    // rtol 1e-14 (an independent integration), one for one, within 2e-15 s
    // (measured: 6 events, 2.6e-16 s).
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 2;
    let (kp, m1) = (s.piezo.stiffness, s.masses.m1);
    let w0 = (kp / m1).sqrt();
    s.piezo.damping = 4.0 * (kp * m1).sqrt();
    let tau = 1.0 / (w0 * (2.0 - 3.0f64.sqrt()));
    s.piezo.resistance = tau / s.piezo.capacitance;
    let e = exact(&s);
    assert!(e.events.len() >= 4, "{} events", e.events.len());
    s.solver.method = Method::Dop853;
    s.solver.rtol = 1e-14;
    assert_one_for_one(&run(&s).events, &e.events, 2e-15, "DOP853 at rtol 1e-14");
}

#[test]
fn momentum_changes_only_by_friction_between_reversals() {
    // In slip, with no supports, load or incline, the stack force is
    // internal: m1 v1 + m2 v2 changes by -s Fk dt alone (MODEL.md §5). Between
    // two events of one slip (reversal to reversal, the state after each)
    // the exact engine's momentum must follow that to its rounding: within
    // 5e-20 N s (measured 6.4e-21 N s, below an ulp of the momentum scale
    // M x 0.2 m/s). Zeroing v2 on the far side of each reversal's bracket
    // once took ~1e-17 N s out at each.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = 2;
    let e = exact(&s);
    let (m1, m2) = (s.masses.m1, s.masses.m2);
    let fk = s.friction.mu_kinetic * (m1 + m2) * s.environment.g;
    let mut checked = 0;
    for w in e.events.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let Some(dir) = a.mode.direction() else {
            continue;
        };
        if b.kind != stickslip::vocabulary::EventKind::Reversal {
            continue;
        }
        let dq = m1 * (b.v1 - a.v1) + m2 * (b.v2 - a.v2);
        let impulse = -dir.sign() * fk * (b.t - a.t);
        assert_close(
            dq,
            impulse,
            Tol::Abs(5e-20),
            format_args!(
                "{} to {}: momentum change against friction's impulse",
                a.t, b.t
            ),
        );
        checked += 1;
    }
    assert!(checked > 50, "{checked} slips checked");
}

/// Long periods: the stack's ringing dies out early in each stretch of a
/// 1-20 Hz cycle, and the exact engine skips the quiet rest, whose
/// sub-step the dead mode would set. DOP853 at rtol 1e-14 without maps, an
/// independent integration of every step, sees the same events; times
/// within 3e-10 s, positions and steps within 3e-9 of the stroke. Measured
/// over the default cases and 1,900 fresh ones: 7.0e-11 s and 1.2e-9, on
/// crossings that are slow (a force rising slowly through Fs
/// against a support, a slip coming slowly to rest), where the event's time
/// is the state's error over the guard's slope and every engine's rounding
/// over a 1 s run shows: on such a case Tsit5 and Vern7 at rtol 1e-14
/// differ by 8e-12 s and DOP853 and Vern7 steps by 1.1e-10 of the stroke,
/// and the exact engine with and without the skip lies among them (3.7e-12
/// s, 3.5e-11 of the stroke apart). Elsewhere the skip moves no event by
/// more than 2e-16 s; it takes 1.3-190 times fewer steps.
fn long_period_device() -> impl Strategy<Value = Scenario> {
    (compliant_device(), 1.0..20.0f64).prop_map(|(mut s, f)| {
        s.drive.frequency = f;
        s.solver.method = Method::Dop853;
        s.solver.step_maps = false;
        s
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        max_global_rejects: 100_000,
        ..common::cases(16)
    })]

    #[test]
    fn long_periods_skip_the_quiet_rest_and_match_adaptive(s in long_period_device()) {
        let (a, e) = (run(&s), exact(&s));
        let period = 1.0 / s.drive.frequency;
        prop_assume!(!has_touch(&e.events, 1e-6 * period));
        let stroke = s.gain() * s.drive.amplitude;
        assert_same_events(&a.events, &e.events, 1e-9 * period, (3e-10, 3e-9 * stroke))?;
        for (x, y) in a.cycles.iter().zip(&e.cycles) {
            prop_close(x.step, y.step, Tol::Abs(3e-9 * stroke), "step")?;
        }
    }
}

/// Issue 11's long-period command: a stack mode damped out within 3 ms set
/// the sub-step (4.4 us) of the whole 1 s ramp, 452,504 sub-steps for two
/// cycles. The ringing reaches the rounding after ln(2^45)/(zeta omega) =
/// 2.4 ms, 600 sub-steps, so the skip comes at the first try past them
/// (1,024) in each long stretch, four of them: under 8,000 steps. The
/// steps match DOP853 at rtol 1e-14 to 4e-13 of the step (measured 9e-14).
#[test]
fn a_damped_out_stack_mode_does_not_set_the_sub_step_of_a_long_ramp() {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.frequency = 1.0;
    s.piezo.resistance = 0.01;
    s.drive.cycles = 2;
    let e = exact(&s);
    assert!(
        e.stats.steps_accepted < 8_000,
        "{} steps",
        e.stats.steps_accepted
    );
    s.solver.method = Method::Dop853;
    s.solver.step_maps = false;
    s.solver.rtol = 1e-14;
    let a = run(&s);
    for (x, y) in a.cycles.iter().zip(&e.cycles) {
        assert_close(y.step, x.step, Tol::Rel(4e-13), "step");
    }
    // Watching the skipped stretch changes nothing.
    let mut observed = s.clone();
    observed.solver.engine = EngineKind::Exact;
    let (watched, trajectory) = stickslip::run_with_trajectory(&observed).unwrap();
    assert!(
        trajectory.rows.len() > 200_000,
        "{} points",
        trajectory.rows.len()
    );
    assert_eq!(watched.cycles, e.cycles);
    assert_eq!(watched.events, e.events);
    assert_eq!(watched.stats.steps_accepted, e.stats.steps_accepted);
}
