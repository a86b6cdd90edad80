//! `solver.events`: "sampled" (the default: guard samples inside each
//! step and a search of every dip) against "endpoints" (guards checked at
//! step ends only, as CVODE and SciPy's `solve_ivp` do). The exact engine,
//! which proves where every crossing is, is the judge of which events each
//! finds, matched with `stickslip::verify::compare`.

use std::process::{Command, Output};

use stickslip::internals::drive::Piece;
use stickslip::report::Report;
use stickslip::scenario::{EngineKind, EventLocation, ModelKind};
use stickslip::verify::{CompareTol, Comparison, compare};
use stickslip::vocabulary::{EventKind, Mode, PhysState};
use stickslip::{Observer, Scenario};

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn with(mut s: Scenario, events: EventLocation, rtol: f64) -> Scenario {
    s.solver.events = events;
    s.solver.rtol = rtol;
    s
}

fn exact(s: &Scenario) -> Report {
    let mut s = s.clone();
    s.solver.engine = EngineKind::Exact;
    s.solver.events = EventLocation::Sampled;
    stickslip::run(&s).expect("the exact engine runs")
}

fn compliant(cycles: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s.drive.cycles = cycles;
    s
}

/// The report without its one varying field.
fn timeless(mut r: Report) -> Report {
    r.stats.wall_time_s = 0.0;
    r
}

fn kinds(c: &Comparison) -> Vec<(EventKind, f64)> {
    c.missed.iter().map(|e| (e.kind, e.t)).collect()
}

/// The accepted steps of a run, as (mode, t0, t1).
#[derive(Default)]
struct Steps(Vec<(Mode, f64, f64)>);

impl Observer for Steps {
    fn record(&mut self, _: f64, _: &Piece, _: Mode, _: &PhysState) {}

    fn step(&mut self, _: &Piece, mode: Mode, t0: f64, t1: f64, _: &dyn Fn(f64) -> PhysState) {
        self.0.push((mode, t0, t1));
    }
}

#[test]
fn sampled_is_the_default_and_explicitly_set_changes_nothing() {
    assert_eq!(Scenario::table1().solver.events, EventLocation::Sampled);
    // A scenario written with the default leaves the field out.
    let written = serde_json::to_value(Scenario::table1()).unwrap();
    assert!(written["solver"].get("events").is_none(), "{written}");
    for base in [Scenario::table1(), compliant(2)] {
        let mut value = serde_json::to_value(&base).unwrap();
        value["solver"]["events"] = "sampled".into();
        let explicit = Scenario::from_value(value).expect("\"sampled\" is accepted");
        assert_eq!(explicit, base);
        let a = timeless(stickslip::run(&base).unwrap());
        let b = timeless(stickslip::run(&explicit).unwrap());
        assert_eq!(a, b);
    }
    // Through the CLI and the streamed report: the same bytes but for the
    // wall time, and no `event_location` in a default report.
    let dir = tempfile::tempdir().unwrap();
    let report = |name: &str, set: &[&str]| {
        let path = dir.path().join(name);
        let mut args = vec!["run", "--quiet", "--set", "drive.cycles=3"];
        for s in set {
            args.extend(["--set", s]);
        }
        args.extend(["--out", path.to_str().unwrap()]);
        let out = stickslip(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(out.stderr.is_empty(), "{}", stderr(&out));
        let text = std::fs::read_to_string(path).unwrap();
        text.lines()
            .filter(|l| !l.contains("wall_time_s"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let default = report("default.json", &[]);
    assert_eq!(default, report("sampled.json", &["solver.events=sampled"]));
    assert!(!default.contains("event_location"));
}

#[test]
fn endpoints_is_recorded_in_the_report_and_run_says_what_it_may_miss() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("endpoints.json");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=3",
        "--set",
        "solver.events=endpoints",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(err.matches("note:").count(), 1, "{err}");
    assert!(
        err.contains("step ends") && err.contains("missed") && err.contains("\"sampled\""),
        "{err}"
    );
    let read: Report = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(read.event_location, EventLocation::Endpoints);
    // The in-memory report says the same.
    let mut s = Scenario::table1();
    s.drive.cycles = 3;
    s.solver.events = EventLocation::Endpoints;
    let r = stickslip::run(&s).unwrap();
    assert_eq!(r.event_location, EventLocation::Endpoints);
    assert_eq!(timeless(r), timeless(read));
}

/// Where checking step ends misses slips that sampling finds, with the
/// exact engine as the judge. Each case is a short slip that the stack's
/// ringing starts by pushing the slider's force just past `Fs`:
/// - compliant Table 1 at rtol 1e-8: in cycle 1 the exact engine finds a
///   2.9 us slip (stick_to_slip at 1.46978 ms, slip_to_stick at 1.47264
///   ms). Held in stick, the force goes past `Fs` and back within one
///   4.3 us adaptive step (1.4681 to 1.4725 ms);
/// - compliant Table 1 at 40 V, at the default rtol (DOP853's long mapped
///   steps): a 2.2 us slip at 386.5 us into every cycle after the first.
///
/// The stick guard is within `Fs` at both ends of that step, so checking
/// ends alone misses the slip, and its end with it. Sampling (4 samples a
/// step, and the dip search) finds it.
#[test]
fn endpoints_misses_short_slips_inside_one_step_that_sampling_finds() {
    let mut near_threshold = compliant(3);
    near_threshold.drive.amplitude = 40.0;
    let rtol = near_threshold.solver.rtol;
    for (base, rtol) in [(compliant(2), 1e-8), (near_threshold, rtol)] {
        misses_what_sampling_finds(base, rtol);
    }
}

fn misses_what_sampling_finds(base: Scenario, rtol: f64) {
    let tol = CompareTol::default();
    let judge = exact(&base);
    let sampled = stickslip::run(&with(base.clone(), EventLocation::Sampled, rtol)).unwrap();
    let mut steps = Steps::default();
    let endpoints_scenario = with(base, EventLocation::Endpoints, rtol);
    let endpoints = stickslip::run_observed(&endpoints_scenario, &mut steps).unwrap();

    let by_sampling = compare(&judge, &sampled, &tol);
    assert!(
        by_sampling.missed.is_empty() && by_sampling.extra.is_empty(),
        "sampled at rtol {rtol}: missed {:?}, extra {:?}",
        kinds(&by_sampling),
        by_sampling.extra
    );
    let by_ends = compare(&judge, &endpoints, &tol);
    assert!(
        !by_ends.missed.is_empty(),
        "rtol {rtol}: endpoints missed nothing"
    );
    assert!(by_ends.extra.is_empty(), "{:?}", by_ends.extra);
    // Every miss is a whole slip, stick_to_slip then slip_to_stick, whose
    // start lies inside one stick step of the endpoints run that the next
    // stick step continues: no crossing was seen at its ends.
    let missed = kinds(&by_ends);
    assert_eq!(missed.len() % 2, 0, "{missed:?}");
    for pair in missed.chunks(2) {
        let [(EventKind::StickToSlip, ta), (EventKind::SlipToStick, tb)] = pair else {
            panic!("not a slip: {pair:?}");
        };
        let i = steps.0.iter().position(|&(_, t0, t1)| t0 < *ta && *ta < t1);
        let i = i.unwrap_or_else(|| panic!("the slip [{ta}, {tb}] starts in no step"));
        let (mode, _, t1) = steps.0[i];
        assert_eq!(
            mode,
            Mode::Stick,
            "the slip at {ta} starts in a step of {mode:?}"
        );
        let (next, t0, _) = steps.0[i + 1];
        assert!(next == Mode::Stick && t0 == t1, "{:?}", &steps.0[i..i + 2]);
    }
}

/// At rtol 1e-12 every step is short against the guards' time scales, so
/// no guard can cross and come back within one: checking ends finds every
/// event sampling finds, each within the compare tolerance, at a fraction
/// of the guard evaluations. Sampling evaluates each guard at 4 points a
/// step (twice each where the cheap interpolant screens), ends at one;
/// locating the same events costs about the same either way, so endpoints
/// must take under half of sampling's evaluations. The step control is
/// the same (the RC-transient cap stays), so are the steps taken.
#[test]
fn at_a_tight_rtol_endpoints_finds_the_same_events_for_fewer_guard_evaluations() {
    let tol = CompareTol::default();
    for base in [Scenario::table1(), compliant(2)] {
        let sampled = stickslip::run(&with(base.clone(), EventLocation::Sampled, 1e-12)).unwrap();
        let ends = stickslip::run(&with(base.clone(), EventLocation::Endpoints, 1e-12)).unwrap();
        let c = compare(&sampled, &ends, &tol);
        assert!(c.missed.is_empty() && c.extra.is_empty(), "{c:?}");
        assert!(c.max_event_dt <= tol.event_tol, "{}", c.max_event_dt);
        // Both against the judge as well.
        let judge = exact(&base);
        assert!(compare(&judge, &ends, &tol).missed.is_empty());
        let (g_sampled, g_ends) = (
            sampled.stats.guard_evaluations,
            ends.stats.guard_evaluations,
        );
        assert!(
            2 * g_ends < g_sampled,
            "{:?}: endpoints {g_ends} guard evaluations, sampled {g_sampled}",
            base.model
        );
        assert_eq!(ends.stats.steps_accepted, sampled.stats.steps_accepted);
    }
}

#[test]
fn endpoints_with_the_exact_engine_is_refused_saying_what_to_change() {
    let mut s = Scenario::table1();
    s.solver.engine = EngineKind::Exact;
    s.solver.events = EventLocation::Endpoints;
    let e = s.validate().expect_err("refused").to_string();
    for part in [
        "solver.events",
        "\"endpoints\"",
        "exact",
        "\"sampled\"",
        "adaptive",
    ] {
        assert!(e.contains(part), "{part}: {e}");
    }
    assert!(matches!(
        stickslip::run(&s),
        Err(stickslip::SimError::Scenario(_))
    ));
    let out = stickslip(&[
        "run",
        "--set",
        "solver.engine=exact",
        "--set",
        "solver.events=endpoints",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("solver.events"), "{}", stderr(&out));
    // With the default it runs.
    s.solver.events = EventLocation::Sampled;
    assert!(stickslip::run(&s).is_ok());
}

#[test]
fn a_bad_value_names_the_field_and_the_allowed_values() {
    let out = stickslip(&["run", "--set", "solver.events=sometimes"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    for part in ["solver.events", "sometimes", "sampled", "endpoints"] {
        assert!(err.contains(part), "{part}: {err}");
    }
    let text = r#"{"model": "rigid", "solver": {"events": "sometimes"}}"#;
    let e = Scenario::from_json_str(text).unwrap_err().to_string();
    assert!(
        e.contains("solver.events") && e.contains("endpoints"),
        "{e}"
    );
    // Not a name at all: read as one, not by serde's enum-as-object rule.
    let text = r#"{"model": "rigid", "solver": {"events": 5}}"#;
    let e = Scenario::from_json_str(text).unwrap_err().to_string();
    assert!(
        e.contains("solver.events") && e.contains("a name in quotes"),
        "{e}"
    );
}
