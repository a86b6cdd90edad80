//! Devices at the edges of what the scenario accepts (issue 11): every run
//! ends, within a time budget, in a report without NaN or a typed
//! [`SimError`]; nothing panics or hangs; where both engines finish they
//! agree to the bound their tolerance implies.
//!
//! Scale: `PROPTEST_CASES` (default 1,000 here, some 5 s on one core in
//! the test profile) and `PROPTEST_RNG_SEED` (default the fixed seed of
//! `tests/common`); `EXTREMES_MAX_STEPS` sets every run's `solver.max_steps`
//! (default 20,000). A soak, which logs each failing case to a file and
//! goes on, and lists every typed error with its scenario in another:
//!
//! ```text
//! EXTREMES_LOG=fail.log EXTREMES_TRACE=errors.tsv PROPTEST_CASES=5000 \
//!   PROPTEST_RNG_SEED=7 nice cargo test --test extremes -- --nocapture
//! ```
//!
//! (a summary line every 50 cases gives the counts). A failure prints the
//! scenario as JSON: save it and run `stickslip run FILE`.
//! `tests/extremes/*.json` are devices the soak found that show issues
//! left to other changes (named for what they show).

mod common;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use stickslip::scenario::{
    DampingForm, DriveDirection, EngineKind, Initial, Method, ModelKind, Shape,
};
use stickslip::vocabulary::Mode;
use stickslip::vocabulary::{Event, EventKind};
use stickslip::{Report, Scenario, SimError};

/// Wall-clock limit of one run. The step budget ([`MAX_STEPS`]) ends a
/// run long before: some 0.1 s at a few microseconds a step.
const WALL_LIMIT: Duration = Duration::from_secs(20);

/// `solver.max_steps` of every soak run unless `EXTREMES_MAX_STEPS` says
/// otherwise: small, so that the work estimate and the step cap are
/// exercised, and every run is short.
const MAX_STEPS: u64 = 20_000;

fn max_steps() -> u64 {
    std::env::var("EXTREMES_MAX_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(MAX_STEPS)
}

/// Cases when `PROPTEST_CASES` is not set.
const DEFAULT_CASES: u32 = 1000;

/// What a run in a watched thread came to.
enum Outcome<T> {
    Done(T),
    Panicked(String),
    TimedOut,
}

/// Runs `f` in a thread of its own, waiting at most `limit`. A run that
/// overstays is left behind (its thread spins on; the test fails anyway).
fn watched<T: Send + 'static>(
    limit: Duration,
    f: impl FnOnce() -> T + Send + 'static,
) -> Outcome<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
        let _ = tx.send(result);
    });
    match rx.recv_timeout(limit) {
        Ok(Ok(value)) => Outcome::Done(value),
        Ok(Err(payload)) => Outcome::Panicked(
            payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default(),
        ),
        Err(_) => Outcome::TimedOut,
    }
}

/// `stickslip::run` of `s`, watched.
fn run_watched(s: &Scenario, limit: Duration) -> Outcome<Result<Report, SimError>> {
    let s = s.clone();
    watched(limit, move || stickslip::run(&s))
}

fn compliant() -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s
}

fn with_engine(s: &Scenario, engine: EngineKind) -> Scenario {
    let mut s = s.clone();
    s.solver.engine = engine;
    s
}

/// Item 7's devices, refused at once on both engines with the work
/// estimate's error, which names the budget and the time scale.
fn assert_refused_promptly(s: &Scenario) {
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        let s = with_engine(s, engine);
        let started = Instant::now();
        match run_watched(&s, Duration::from_secs(10)) {
            Outcome::Done(Err(e @ SimError::WorkEstimate { .. })) => {
                let text = e.to_string();
                assert!(text.contains("solver.max_steps = 1000"), "{text}");
                assert!(text.contains("time scale"), "{text}");
                assert!(text.contains("to run it:"), "{text}");
            }
            Outcome::Done(other) => panic!("{engine:?}: not refused by the estimate: {other:?}"),
            Outcome::Panicked(m) => panic!("{engine:?}: panicked: {m}"),
            Outcome::TimedOut => panic!("{engine:?}: no answer within 10 s (it hangs)"),
        }
        // The estimate is a few eigenvalue problems.
        assert!(
            started.elapsed() < Duration::from_secs(2),
            "{engine:?} took {:?}",
            started.elapsed()
        );
    }
}

#[test]
fn a_stack_stiffness_of_1e200_is_refused_promptly_on_both_engines() {
    // `stickslip run --set model=compliant --set piezo.stiffness=1e200
    // --set solver.max_steps=1000` hung in the balancing.
    let mut s = compliant();
    s.piezo.stiffness = 1e200;
    s.solver.max_steps = 1000;
    assert_refused_promptly(&s);
}

#[test]
fn a_support_stiffness_of_1e160_is_refused_promptly_on_both_engines() {
    let mut s = compliant();
    s.supports.k1 = 1e160;
    s.solver.max_steps = 1000;
    assert_refused_promptly(&s);
}

#[test]
fn the_work_estimate_names_what_would_run_a_merely_stiff_device() {
    // kp = 1e12: the stack rings at sqrt(kp / m1) = 1.8e7 rad/s, so DOP853
    // (trusted radius 5) needs at least 1.8e7 * 0.002 s / 5 = 7.1e3 steps
    // over 2 cycles; every mode holds m1 on the stack.
    let mut s = compliant();
    s.piezo.stiffness = 1e12;
    s.drive.cycles = 2;
    s.solver.max_steps = 1000;
    let text = match stickslip::run(&s) {
        Err(e @ SimError::WorkEstimate { .. }) => e.to_string(),
        other => panic!("{other:?}"),
    };
    let bound = (1e12f64 / s.masses.m1).sqrt() * 0.002 / 5.0;
    assert!(
        text.contains(&format!("{bound:.3e} steps")),
        "{text} (expected {bound:.3e})"
    );
    assert!(
        text.contains("drive.cycles <= 0") || !text.contains("drive.cycles <="),
        "{text}"
    );
    assert!(
        text.contains(&format!("solver.max_steps >= {:.3e}", bound.ceil())),
        "{text}"
    );
    // With that budget it runs.
    s.solver.max_steps = 200_000;
    let report = stickslip::run(&s).expect("within the budget it runs");
    let taken = report.stats.steps_accepted + report.stats.steps_rejected;
    assert!(taken as f64 >= bound, "{taken} steps, bound {bound}");
}

#[test]
fn a_rigid_slider_on_a_support_of_1e160_is_refused_before_the_run_on_both_engines() {
    // The slip rings at sqrt(k1 / M) = 1.2e81 rad/s, a time scale of
    // 8.6e-82 s, and the stick cannot hold: the support turns the drive's
    // motion into a force that leaves the static window at once. Before:
    // both engines hung in the balancing.
    let mut s = Scenario::table1();
    s.supports.k1 = 1e160;
    let scale = ((s.masses.m1 + s.masses.m2) / s.supports.k1).sqrt();
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        match run_watched(&with_engine(&s, engine), Duration::from_secs(10)) {
            // The work estimate: the slip's time scale is 1 over its
            // spectral radius, sqrt(M / k1), to rounding.
            Outcome::Done(Err(SimError::WorkEstimate {
                scale: got, mode, ..
            })) => {
                assert_eq!(mode, Mode::SlipForward);
                assert!(
                    (got / scale - 1.0).abs() < 1e-12,
                    "{engine:?}: {got:e} vs {scale:e}"
                );
            }
            Outcome::Done(other) => panic!("{engine:?}: {other:?}"),
            Outcome::Panicked(m) => panic!("{engine:?}: panicked: {m}"),
            Outcome::TimedOut => panic!("{engine:?}: no answer within 10 s"),
        }
    }
}

#[test]
fn a_peak_search_a_few_ulps_wide_ends() {
    // A slip on a support of 7e41 N/m rings at 3.4e20 rad/s: at t = 6.6e-9 s
    // its steps (3e-21 s) are a few ulps of t, and the search for a guard's
    // peak to a thousandth of one never ended (the soak's one hang). Now
    // the run ends at once with a typed error: events are resolved to 4 ulp
    // of the time within the cycle, so its reversals are followed one by one
    // (each 1e-20 s apart) until its 20,000 steps are spent; where that
    // resolution is coarser they read as chattering.
    let s = Scenario::from_json_str(HANG).expect("valid");
    match run_watched(&s, Duration::from_secs(10)) {
        Outcome::Done(Err(SimError::Zeno { .. } | SimError::TooManySteps { .. })) => {}
        Outcome::Done(other) => panic!("{other:?}"),
        Outcome::Panicked(m) => panic!("panicked: {m}"),
        Outcome::TimedOut => panic!("no answer within 10 s (it hangs)"),
    }
}

/// The device of [`a_peak_search_a_few_ulps_wide_ends`], as the soak found it.
const HANG: &str = r#"{"model":"compliant","masses":{"m1":41.76552377027818,"m2":6.065987483477848},"piezo":{"d33":2.2329879991395426e-11,"layers":320,"capacitance":2.328813108121228e-15,"resistance":0.0,"stiffness":64721153.60558303,"damping":0.221085525767564,"damping_form":"relative"},"friction":{"mu_static":0.8254129634281592,"mu_kinetic":0.663274365122112,"mu_static_backward":0.08651890904398614,"mu_kinetic_backward":0.08651890904398614,"spring_stiffness":13.802738299695243,"spring_compression":0.0007220625962665535},"environment":{"g":0.0,"incline":-1.006023719420188,"load":0.0},"supports":{"k1":0.0,"c1":0.0,"k3":6.976056329382626e+41,"c3":0.0},"drive":{"shape":"sawtooth","direction":"backward","amplitude":-141.21449082017023,"frequency":2007.0542965631087,"rise_fraction":1.3586752114041294e-7,"cycles":4},"initial":null,"solver":{"engine":"adaptive","method":"dopri5","rtol":2.9684164951776244e-11,"atol":2.453651054729568e-16,"max_steps":20000,"step_maps":true}}"#;

#[test]
fn a_long_closed_form_jump_on_a_fine_grain_is_exact() {
    // The exact engine carries a closed-form mode across a piece in one
    // jump, a product per set bit of the piece in grains of h / 8; with
    // tau = 1e-17 s (h below it) a 770 s piece is 6e20 grains, past 64 bits:
    // the shift panicked in the test profile (it wrapped in release).
    // Free fall down a frictionless vertical guide, undriven: each cycle's
    // step is g T^2 (2i + 1) / 2.
    let mut s = Scenario::table1();
    s.solver.engine = EngineKind::Exact;
    (s.piezo.resistance, s.piezo.capacitance) = (1.0, 1e-17);
    s.drive.amplitude = 0.0;
    (s.drive.frequency, s.drive.cycles) = (1.3e-3, 2);
    s.environment.incline = -std::f64::consts::FRAC_PI_2;
    (s.friction.mu_static, s.friction.mu_kinetic) = (0.0, 0.0);
    let report = match run_watched(&s, Duration::from_secs(10)) {
        Outcome::Done(Ok(r)) => r,
        Outcome::Done(Err(e)) => panic!("{e}"),
        Outcome::Panicked(m) => panic!("panicked: {m}"),
        Outcome::TimedOut => panic!("no answer within 10 s"),
    };
    let t = 1.0 / s.drive.frequency;
    for (i, c) in report.cycles.iter().enumerate() {
        let expected = s.environment.g * t * t * (2 * i + 1) as f64 / 2.0;
        // Reached: 1 ulp; allowed 4 (the positions and their difference).
        assert!(
            (c.step - expected).abs() <= 4.0 * f64::EPSILON * expected,
            "cycle {i}: {} vs {expected}",
            c.step
        );
    }
}

// ---------------------------------------------------------------------------
// The soak.

/// Log-uniform on `[lo, hi]`.
fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..=hi.ln()).prop_map(f64::exp)
}

/// 0 with probability `zero_weight / (zero_weight + 3)`, else log-uniform.
fn zero_or(lo: f64, hi: f64, zero_weight: u32) -> impl Strategy<Value = f64> {
    prop_oneof![zero_weight => Just(0.0), 3 => log_uniform(lo, hi)]
}

/// Mostly `lo..hi`, now and then far beyond (up to `extreme`).
fn mostly(lo: f64, hi: f64, extreme: f64) -> impl Strategy<Value = f64> {
    prop_oneof![9 => log_uniform(lo, hi), 1 => log_uniform(hi, extreme)]
}

fn masses() -> impl Strategy<Value = (f64, f64)> {
    (log_uniform(1e-6, 1e2), log_uniform(1e-6, 1e2))
}

/// `(d33, layers, capacitance, resistance, stiffness, damping, form)`.
fn piezo() -> impl Strategy<Value = (f64, u32, f64, f64, f64, f64, DampingForm)> {
    (
        log_uniform(1e-13, 1e-9),
        1u32..400,
        // With R, tau from 0 (either 0) through 1e-18 s to seconds.
        zero_or(1e-16, 1e-3, 1),
        zero_or(1e-3, 1e5, 1),
        mostly(1e2, 1e15, 1e300),
        zero_or(1e-6, 1e5, 1),
        prop_oneof![Just(DampingForm::Relative), Just(DampingForm::Elastic)],
    )
}

/// `(mu_kinetic, extra static, backward (kinetic, extra), spring k, compression)`.
fn friction() -> impl Strategy<Value = (f64, f64, Option<(f64, f64)>, f64, f64)> {
    (
        0.0..1.5f64,
        prop_oneof![Just(0.0), 0.0..0.5f64],
        prop::option::weighted(0.2, (0.0..1.5f64, prop_oneof![Just(0.0), 0.0..0.5f64])),
        zero_or(1.0, 1e5, 1),
        prop_oneof![Just(0.0), 0.0..1e-2f64],
    )
}

/// `(g, incline, load)`.
fn environment() -> impl Strategy<Value = (f64, f64, f64)> {
    let half_pi = std::f64::consts::FRAC_PI_2;
    (
        prop_oneof![Just(0.0), Just(9.81), 0.0..30.0f64],
        prop_oneof![4 => Just(0.0), 4 => -half_pi..=half_pi, 1 => Just(half_pi), 1 => Just(-half_pi)],
        prop_oneof![Just(0.0), -5.0..5.0f64],
    )
}

/// `(k1, c1, k3, c3)`.
fn supports() -> impl Strategy<Value = [f64; 4]> {
    let k =
        || prop_oneof![6 => Just(0.0), 3 => log_uniform(1e-3, 1e12), 1 => log_uniform(1e12, 1e200)];
    let c = || zero_or(1e-6, 1e4, 6);
    (k(), c(), k(), c()).prop_map(|(a, b, c, d)| [a, b, c, d])
}

/// Drive pieces as pwl points: 2 to 6 phases, a repeated phase a jump.
fn points() -> impl Strategy<Value = Vec<[f64; 2]>> {
    prop::collection::vec((0.0..1.0f64, prop::bool::weighted(0.2), -1.5..1.5f64), 0..5).prop_map(
        |inner| {
            let mut phases: Vec<(f64, bool, f64)> = inner;
            phases.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut out = vec![[0.0, 0.0]];
            for (phase, jump, value) in phases {
                let last = out.last().expect("one point")[0];
                // Gaps the validation accepts (>= 1e-9 of the period).
                if phase - last < 1e-6 || 1.0 - phase < 1e-6 {
                    continue;
                }
                out.push([phase, value]);
                if jump {
                    out.push([phase, -value]);
                }
            }
            out.push([1.0, 0.0]);
            out
        },
    )
}

/// `(shape, points, direction, amplitude, frequency, rise_fraction, cycles)`.
#[allow(clippy::type_complexity)]
fn drive() -> impl Strategy<
    Value = (
        Shape,
        Option<Vec<[f64; 2]>>,
        DriveDirection,
        f64,
        f64,
        f64,
        u64,
    ),
> {
    let shape = prop_oneof![
        6 => Just(Shape::Sawtooth).prop_map(|s| (s, None)),
        1 => Just(Shape::Step).prop_map(|s| (s, None)),
        2 => points().prop_map(|p| (Shape::Pwl, Some(p))),
    ];
    (
        shape,
        prop_oneof![Just(DriveDirection::Forward), Just(DriveDirection::Backward)],
        prop_oneof![8 => -400.0..400.0f64, 1 => Just(0.0), 1 => log_uniform(400.0, 1e6)],
        prop_oneof![8 => log_uniform(1.0, 1e6), 1 => log_uniform(1e-6, 1.0), 1 => log_uniform(1e6, 1e12)],
        prop_oneof![
            3 => Just(0.0),
            1 => Just(1.0),
            3 => log_uniform(1e-9, 0.5),
            1 => (1e-9..0.5f64).prop_map(|x| 1.0 - x),
        ],
        1u64..5,
    )
        .prop_map(|((shape, points), d, a, f, r, n)| (shape, points, d, a, f, r, n))
}

/// `(method, rtol, atol, step_maps)`.
fn solver() -> impl Strategy<Value = (Method, f64, f64, bool)> {
    (
        prop_oneof![
            Just(Method::Auto),
            Just(Method::Dopri5),
            Just(Method::Tsit5),
            Just(Method::Vern7),
            Just(Method::Dop853),
        ],
        log_uniform(1e-12, 1e-6),
        log_uniform(1e-18, 1e-10),
        prop::bool::weighted(0.8),
    )
}

fn initial() -> impl Strategy<Value = Option<Initial>> {
    prop::option::weighted(
        0.15,
        (
            -1e-5..1e-5f64,
            -0.1..0.1f64,
            -1e-5..1e-5f64,
            prop_oneof![Just(0.0), -0.1..0.1f64],
        )
            .prop_map(|(x1, v1, x2, v2)| Initial { x1, v1, x2, v2 }),
    )
}

prop_compose! {
    /// A scenario the validation accepts, from the documented ranges and
    /// beyond them where it still accepts; the adaptive engine.
    fn device()(
        compliant in prop::bool::ANY,
        (m1, m2) in masses(),
        (d33, layers, c, r, kp, cp, form) in piezo(),
        (mu_k, extra, backward, spring, compression) in friction(),
        (g, incline, load) in environment(),
        [k1, c1, k3, c3] in supports(),
        (shape, points, direction, amplitude, frequency, rise, cycles) in drive(),
        (method, rtol, atol, step_maps) in solver(),
        initial in initial(),
    ) -> Scenario {
        let mut s = Scenario::table1();
        s.model = if compliant { ModelKind::Compliant } else { ModelKind::Rigid };
        (s.masses.m1, s.masses.m2) = (m1, m2);
        let p = &mut s.piezo;
        (p.d33, p.layers, p.capacitance, p.resistance) = (d33, layers, c, r);
        (p.stiffness, p.damping, p.damping_form) = (kp, cp, form);
        let f = &mut s.friction;
        (f.mu_kinetic, f.mu_static) = (mu_k, mu_k + extra);
        (f.mu_kinetic_backward, f.mu_static_backward) = match backward {
            Some((k, e)) => (Some(k), Some(k + e)),
            None => (None, None),
        };
        (f.spring_stiffness, f.spring_compression) = (spring, compression);
        (s.environment.g, s.environment.incline, s.environment.load) = (g, incline, load);
        let sp = &mut s.supports;
        (sp.k1, sp.c1, sp.k3, sp.c3) = (k1, c1, k3, c3);
        let d = &mut s.drive;
        (d.shape, d.points, d.direction, d.amplitude) = (shape, points, direction, amplitude);
        (d.frequency, d.rise_fraction, d.cycles) = (frequency, rise, cycles);
        s.initial = initial;
        let sv = &mut s.solver;
        (sv.method, sv.rtol, sv.atol, sv.step_maps) = (method, rtol, atol, step_maps);
        sv.max_steps = max_steps();
        s
    }
}

/// Counts of the soak, printed at its end.
#[derive(Default)]
struct Tally {
    cases: AtomicU64,
    invalid: AtomicU64,
    completed: AtomicU64,
    refused_by_estimate: AtomicU64,
    other_errors: AtomicU64,
    compared: AtomicU64,
    events_not_compared: AtomicU64,
    events_ill_conditioned: AtomicU64,
    one_engine_only: AtomicU64,
    excluded: AtomicU64,
    excluded_disagreeing: AtomicU64,
    runs: AtomicU64,
    unresolvable: AtomicU64,
    non_finite: AtomicU64,
    /// Refusals of a domain: no friction, sharp edges, drive rounding, the
    /// exact engine's own.
    domain: AtomicU64,
    too_many_steps: AtomicU64,
    underflow: AtomicU64,
    zeno: AtomicU64,
    failures: AtomicU64,
    run_nanos: AtomicU64,
}

static TALLY: Tally = Tally {
    cases: AtomicU64::new(0),
    invalid: AtomicU64::new(0),
    completed: AtomicU64::new(0),
    refused_by_estimate: AtomicU64::new(0),
    other_errors: AtomicU64::new(0),
    compared: AtomicU64::new(0),
    events_not_compared: AtomicU64::new(0),
    events_ill_conditioned: AtomicU64::new(0),
    one_engine_only: AtomicU64::new(0),
    excluded: AtomicU64::new(0),
    excluded_disagreeing: AtomicU64::new(0),
    runs: AtomicU64::new(0),
    unresolvable: AtomicU64::new(0),
    non_finite: AtomicU64::new(0),
    domain: AtomicU64::new(0),
    too_many_steps: AtomicU64::new(0),
    underflow: AtomicU64::new(0),
    zeno: AtomicU64::new(0),
    failures: AtomicU64::new(0),
    run_nanos: AtomicU64::new(0),
};

fn bump(counter: &AtomicU64) {
    counter.fetch_add(1, Ordering::Relaxed);
}

fn json(s: &Scenario) -> String {
    serde_json::to_string(s).expect("a scenario serialises")
}

/// One watched run: a report or a typed error, else the test fails with
/// the scenario.
fn soak_run(s: &Scenario) -> Result<Result<Report, SimError>, TestCaseError> {
    let started = Instant::now();
    let outcome = run_watched(s, WALL_LIMIT);
    bump(&TALLY.runs);
    TALLY
        .run_nanos
        .fetch_add(started.elapsed().as_nanos() as u64, Ordering::Relaxed);
    match outcome {
        Outcome::Done(result) => {
            match &result {
                Ok(report) => {
                    bump(&TALLY.completed);
                    assert_finite(report).map_err(|m| {
                        TestCaseError::fail(format!("{m} in the report of {}", json(s)))
                    })?;
                }
                Err(SimError::WorkEstimate { .. }) => bump(&TALLY.refused_by_estimate),
                Err(SimError::Scenario(e)) => {
                    return Err(TestCaseError::fail(format!(
                        "a validated scenario refused as invalid ({e}): {}",
                        json(s)
                    )));
                }
                Err(e) => {
                    bump(&TALLY.other_errors);
                    bump(match e {
                        SimError::Zeno { .. } | SimError::Ringing { .. } => &TALLY.zeno,
                        SimError::StepSizeUnderflow { .. } => &TALLY.underflow,
                        SimError::TooManySteps { .. } => &TALLY.too_many_steps,
                        SimError::Unresolvable { .. } => &TALLY.unresolvable,
                        SimError::NonFinite { .. } => &TALLY.non_finite,
                        _ => &TALLY.domain,
                    });
                }
            }
            Ok(result)
        }
        Outcome::Panicked(m) => Err(TestCaseError::fail(format!("panic ({m}): {}", json(s)))),
        Outcome::TimedOut => Err(TestCaseError::fail(format!(
            "no answer within {WALL_LIMIT:?}: {}",
            json(s)
        ))),
    }
}

/// Every number of a completed report is finite.
fn assert_finite(r: &Report) -> Result<(), String> {
    let mut numbers = vec![r.mean_velocity, r.steady_velocity, r.steady_step, r.period];
    let f = &r.final_state;
    numbers.extend([f.x1, f.v1, f.x2, f.v2]);
    for c in &r.cycles {
        numbers.extend([c.t_start, c.x2_start, c.step]);
    }
    for e in &r.events {
        numbers.extend([e.t, e.x1, e.v1, e.x2, e.v2]);
    }
    match numbers.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{x} among {} numbers", numbers.len())),
        None => Ok(()),
    }
}

/// Events closer than `dt` to each other are one instant at the time
/// resolution: a run of them counts as one event if it changes the mode
/// and as none if it comes back to it (a guard touched, not crossed, or a
/// slip begun the wrong way and reversed at once: which engine sees such
/// a touch is rounding).
fn without_grazes(events: &[Event], dt: f64) -> Vec<Event> {
    let mut out: Vec<Event> = Vec::with_capacity(events.len());
    let mut i = 0;
    while i < events.len() {
        let mut j = i;
        while j + 1 < events.len() && events[j + 1].t - events[j].t < dt {
            j += 1;
        }
        let before = out.last().map_or(Mode::Stick, |p| p.mode);
        let impulse = events[i..=j].iter().any(|e| e.kind == EventKind::Impulse);
        if j == i || events[j].mode != before || impulse {
            out.push(events[j]);
        }
        i = j + 1;
    }
    out
}

/// Known disagreements that a change in progress fixes: a comparison that
/// meets one is skipped and counted as excluded. None are known now.
fn known_exact_engine_issue(s: &Scenario, adaptive: &Report) -> Option<&'static str> {
    let _ = (s, adaptive);
    None
}

/// Both engines' reports of `s`, against the bound `rtol` implies: a run
/// of `n` accepted steps, each with a local error within `rtol` of the
/// state's scale (plus `atol`), is off by at most `eps = n rtol` of it
/// (errors add; over a few cycles of these damped or friction-held devices
/// they are not amplified). So every cycle's step within `2 eps` of the
/// position scale (`x2` at both ends), and the same events once touches
/// within the time resolution (1e-6 of the period) are dropped.
fn assert_engines_agree(s: &Scenario, a: &Report, e: &Report) -> Result<(), TestCaseError> {
    let n = a.stats.steps_accepted as f64;
    let eps = n * s.solver.rtol;
    let stroke = (s.gain() * s.drive.amplitude).abs();
    let x_scale = e
        .events
        .iter()
        .map(|x| x.x1.abs().max(x.x2.abs()))
        .chain(e.cycles.iter().map(|c| c.x2_start.abs()))
        .chain([e.final_state.x1.abs(), e.final_state.x2.abs()])
        .fold(stroke, f64::max);
    // And the rounding of the positions, a few ulps a step.
    let rounding = 4.0 * (n + 1.0) * f64::EPSILON;
    let dx = (eps + rounding) * x_scale + n * s.solver.atol;
    for (x, y) in a.cycles.iter().zip(&e.cycles) {
        prop_assert!(
            (x.step - y.step).abs() <= 2.0 * dx,
            "cycle {}: step {:e} (adaptive) vs {:e} (exact), bound {:e}: {}",
            x.index,
            x.step,
            y.step,
            2.0 * dx,
            json(s)
        );
    }
    // Event counts are a fair test only where the state is good to 1e-6
    // (`EVENT_EPS`): a guard that peaks within its error of the limit (a
    // decaying ring of the stack touching the static limit, peak after
    // peak) is crossed or not as the error falls. Without kinetic friction a damped slip comes to rest only in the
    // limit, and where its velocity, decayed to the rounding, first shows
    // the other sign is rounding too.
    let f = &s.friction;
    let normal = (s.masses.m1 + s.masses.m2) * s.environment.g * s.environment.incline.cos()
        + f.spring_stiffness * f.spring_compression;
    let kinetic = f
        .mu_kinetic
        .min(f.mu_kinetic_backward.unwrap_or(f.mu_kinetic))
        * normal;
    if eps > EVENT_EPS || kinetic <= 0.0 {
        bump(&TALLY.events_not_compared);
        return Ok(());
    }
    let window = graze_window(s, eps).max(1e-6 / s.drive.frequency);
    let count = |r: &Report| without_grazes(&r.events, window).len();
    if count(a) == count(e) {
        return Ok(());
    }
    // A count that the tolerance decides (a touch of a limit within the
    // error, an event pushed across the run's end by the error in time, a
    // ring at the rounding level) is not one the tolerance implies: where
    // the adaptive count moves at 100 times tighter tolerances, the counts
    // are not compared.
    let mut tight = s.clone();
    tight.solver.rtol = (s.solver.rtol / 100.0).max(1e-14);
    tight.solver.atol = s.solver.atol / 100.0;
    tight.solver.max_steps = s.solver.max_steps.saturating_mul(10);
    let conditioned = match soak_run(&tight)? {
        Ok(t) => count(&t) == count(a),
        Err(_) => false,
    };
    if !conditioned {
        bump(&TALLY.events_ill_conditioned);
        trace_text("event count set by the tolerance", &json(s));
        return Ok(());
    }
    prop_assert_eq!(
        count(a),
        count(e),
        "event counts {} (adaptive, also at 100 times tighter tolerances) vs {} (exact), \
         eps {:e}: {}",
        count(a),
        count(e),
        eps,
        json(s)
    );
    Ok(())
}

/// Events are compared where `n rtol` is at most this.
const EVENT_EPS: f64 = 1e-6;

/// The longest excursion past a guard that a relative error `eps` may
/// make or unmake: near its peak a guard is `g_peak - g'' (t - tp)^2 / 2`,
/// so an excursion of depth `delta` lasts `d = sqrt(8 delta / g'')`; with
/// `delta = eps G` and `g'' = w^2 G` (`G` the guard's scale, `w` its
/// fastest rate: the stack's ringing, the supports', the RC charge's, the
/// drive's), `d = sqrt(8 eps) / w`. At least the time resolution, 1e-6 of
/// the period.
fn graze_window(s: &Scenario, eps: f64) -> f64 {
    let (m1, m2) = (s.masses.m1, s.masses.m2);
    let sp = &s.supports;
    let mechanical = match s.model {
        ModelKind::Compliant => {
            let kp = s.piezo.stiffness;
            ((2.0 * kp + sp.k1) / m1)
                .max((2.0 * kp + sp.k3) / m2)
                .sqrt()
        }
        ModelKind::Rigid => ((sp.k1 + sp.k3) / (m1 + m2)).sqrt(),
    };
    let rc = if s.tau() > 0.0 { 1.0 / s.tau() } else { 0.0 };
    let w = mechanical
        .max(rc)
        .max(2.0 * std::f64::consts::PI * s.drive.frequency);
    (8.0 * eps).sqrt() / w
}

/// A completed run still runs with `solver.max_steps` at the steps it took:
/// the work estimate is a lower bound, so it refuses nothing that finishes.
fn assert_estimate_is_a_lower_bound(s: &Scenario, r: &Report) -> Result<(), TestCaseError> {
    let mut tight = s.clone();
    tight.solver.max_steps = (r.stats.steps_accepted + r.stats.steps_rejected).max(1);
    if let Ok(Err(e @ SimError::WorkEstimate { .. })) = soak_run(&tight) {
        return Err(TestCaseError::fail(format!(
            "refused ({e}) though it ran in {} steps: {}",
            tight.solver.max_steps,
            json(&tight)
        )));
    }
    Ok(())
}

fn config() -> ProptestConfig {
    let mut config = common::fixed_seed();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = DEFAULT_CASES;
    }
    // A failure prints its scenario whole; shrinking would rerun hangs.
    config.max_shrink_iters = 0;
    config
}

proptest! {
    #![proptest_config(config())]

    /// With `EXTREMES_LOG=FILE` a failing case is logged there (one line,
    /// with its scenario) and the soak goes on, to find every failure class.
    #[test]
    fn every_extreme_device_ends_in_a_report_or_a_typed_error(s in device()) {
        bump(&TALLY.cases);
        let checked = check_device(&s);
        if get(&TALLY.cases).is_multiple_of(50) {
            print_tally();
        }
        if let (Err(e), Some(path)) = (&checked, std::env::var_os("EXTREMES_LOG")) {
            use std::io::Write;
            let mut log = std::fs::OpenOptions::new().create(true).append(true).open(path)
                .expect("the EXTREMES_LOG file opens");
            writeln!(log, "{e}").expect("the EXTREMES_LOG file takes a line");
            bump(&TALLY.failures);
            return Ok(());
        }
        checked?;
    }
}

/// The soak's checks on one device.
fn check_device(s: &Scenario) -> Result<(), TestCaseError> {
    if s.validate().is_err() {
        bump(&TALLY.invalid);
        return Ok(());
    }
    let adaptive = soak_run(s)?;
    let exact = soak_run(&with_engine(s, EngineKind::Exact))?;
    for report in [&adaptive, &exact].into_iter().flatten() {
        assert_estimate_is_a_lower_bound(&with_engine(s, report.engine), report)?;
    }
    match (&adaptive, &exact) {
        (Ok(a), Ok(e)) => match known_exact_engine_issue(s, a) {
            Some(item) => {
                bump(&TALLY.excluded);
                if let Err(why) = assert_engines_agree(s, a, e) {
                    bump(&TALLY.excluded_disagreeing);
                    trace_text(item, &why.to_string());
                }
            }
            None => {
                bump(&TALLY.compared);
                assert_engines_agree(s, a, e)?;
            }
        },
        (Ok(_), Err(e)) | (Err(e), Ok(_)) => {
            bump(&TALLY.one_engine_only);
            trace("one engine only", e, s);
        }
        (Err(a), Err(e)) => {
            trace("adaptive error", a, s);
            trace("exact error", e, s);
        }
    }
    Ok(())
}

/// With `EXTREMES_TRACE=FILE`, typed errors are listed there with their
/// scenarios, to sort them into refusals and false errors by hand.
fn trace(what: &str, e: &SimError, s: &Scenario) {
    let Some(path) = std::env::var_os("EXTREMES_TRACE") else {
        return;
    };
    use std::io::Write;
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .expect("the EXTREMES_TRACE file opens");
    let kind = format!("{e:?}");
    let kind = kind.split([' ', '{', '(']).next().unwrap_or("");
    writeln!(log, "{what}\t{kind}\t{e}\t{}", json(s))
        .expect("the EXTREMES_TRACE file takes a line");
}

fn get(counter: &AtomicU64) -> u64 {
    counter.load(Ordering::Relaxed)
}

fn print_tally() {
    let t = &TALLY;
    eprintln!(
        "extremes: {} cases ({} invalid), {} runs, {} reports, {} refused by the estimate, \
         {} other typed errors ({} zeno, {} step underflow, {} too many steps, {} unresolvable, {} non-finite, {} domain refusals), \
         {} compared ({} steps only, {} counts set by the tolerance), {} excluded (known items; {} of them disagree), {} on one engine only, \
         {:.2} ms a run, {} failures logged",
        get(&t.cases),
        get(&t.invalid),
        get(&t.runs),
        get(&t.completed),
        get(&t.refused_by_estimate),
        get(&t.other_errors),
        get(&t.zeno),
        get(&t.underflow),
        get(&t.too_many_steps),
        get(&t.unresolvable),
        get(&t.non_finite),
        get(&t.domain),
        get(&t.compared),
        get(&t.events_not_compared),
        get(&t.events_ill_conditioned),
        get(&t.excluded),
        get(&t.excluded_disagreeing),
        get(&t.one_engine_only),
        get(&t.run_nanos) as f64 / get(&t.runs).max(1) as f64 / 1e6,
        get(&t.failures),
    );
}

/// A line of text to the `EXTREMES_TRACE` file.
fn trace_text(what: &str, text: &str) {
    let Some(path) = std::env::var_os("EXTREMES_TRACE") else {
        return;
    };
    use std::io::Write;
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .expect("the EXTREMES_TRACE file opens");
    writeln!(log, "{what}\t{text}").expect("the EXTREMES_TRACE file takes a line");
}
