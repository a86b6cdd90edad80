//! `studies::{response, threshold, rigid_threshold}` and `stickslip
//! response`: the threshold bisection against closed forms derived here,
//! response rows as single runs, unsettled marking, exit codes.

use std::process::{Command, Output};

use stickslip::Scenario;
use stickslip::scenario::DriveDirection;
use stickslip::studies::{
    Cycles, ResponseOptions, ThresholdOptions, response, rigid_threshold, threshold,
};

/// Table 1 constants (MODEL.md §8).
const M1: f64 = 3.14e-3;
const M2: f64 = 4.18e-3;
const GAIN: f64 = 50.0 * 720e-12;
const TAU: f64 = 60.0 * 0.18e-6;
const T: f64 = 1e-3;
const FS: f64 = 0.3 * (M1 + M2) * 9.81;

/// The triangle (`rise_fraction = 0.5`) from rest (tests/closed_forms.rs):
/// `V''` peaks at `T/2+` at `-(2/(T tau))(2 - e^{-T/(2 tau)})` per volt, and
/// from the second cycle on at `T+` at `+(2/(T tau))(2 - e^{-T/(2 tau)} + O(e^{-T/tau}))`
/// (the same to 1e-19 relative). With a load `F` (pushing towards -) the
/// force at rest is `m1 xp'' - F`: the side the load adds to binds, and
/// the slider stays iff `|F| + m1 n d33 U P <= Fs`.
fn triangle_threshold(load: f64) -> f64 {
    let peak = 2.0 / (T * TAU) * (2.0 - (-T / (2.0 * TAU)).exp());
    (FS - load) / (M1 * GAIN * peak)
}

fn table1(rise: f64, cycles: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.drive.rise_fraction = rise;
    s.drive.cycles = cycles;
    s
}

#[test]
fn library_closed_form_is_the_triangle_formula() {
    for load in [0.0, 0.005, -0.005] {
        let mut s = table1(0.5, 3);
        s.environment.load = load;
        let expected = triangle_threshold(load.abs());
        let got = rigid_threshold(&s).unwrap();
        // Measured 1e-16; a few ulps of margin.
        assert!(
            (got / expected - 1.0).abs() < 1e-14,
            "load {load}: {got} vs {expected}"
        );
    }
    // An ideal edge moves the slider at any amplitude; the compliant model has no closed form.
    assert_eq!(rigid_threshold(&table1(0.0, 3)), Some(0.0));
    let mut c = table1(0.5, 3);
    c.model = stickslip::scenario::ModelKind::Compliant;
    assert_eq!(rigid_threshold(&c), None);
}

#[test]
fn threshold_bisection_brackets_the_closed_form_to_the_tolerance() {
    let tol = 1e-6;
    for (rise, load, direction) in [
        (0.5, 0.0, DriveDirection::Forward),
        (0.5, 0.005, DriveDirection::Forward),
        (0.2, 0.0, DriveDirection::Forward),
        (0.2, 0.003, DriveDirection::Backward),
    ] {
        let mut s = table1(rise, 3);
        s.environment.load = load;
        let o = ThresholdOptions {
            tol,
            directions: vec![direction],
        };
        let t = &threshold(&s, &o).unwrap()[0];
        let closed = t.closed_form.unwrap();
        let (lo, hi) = t.bracket;
        let what = format!("rise {rise} load {load} {direction:?}: [{lo}, {hi}] vs {closed}");
        assert!(hi - lo <= tol * hi, "{what}");
        // The bisection never sees the closed form; it must bracket it.
        assert!(lo <= closed && closed < hi, "{what}");
        assert!((t.amplitude - closed).abs() <= tol * hi / 2.0, "{what}");
    }
    // The triangle's closed form, independently: 0.5146 V unloaded.
    let t = &threshold(&table1(0.5, 3), &ThresholdOptions::default()).unwrap()[0];
    assert!(t.bracket.0 <= triangle_threshold(0.0) && triangle_threshold(0.0) < t.bracket.1);
}

#[test]
fn an_ideal_edge_has_threshold_zero() {
    let t = &threshold(&table1(0.0, 3), &ThresholdOptions::default()).unwrap()[0];
    assert_eq!(t.bracket.0, 0.0);
    assert!(t.bracket.1 < 1e-15, "{:?}", t.bracket);
}

#[test]
fn a_slider_that_slides_undriven_has_no_threshold() {
    let mut s = table1(0.5, 3);
    s.environment.load = 2.0 * FS;
    assert!(threshold(&s, &ThresholdOptions::default()).is_err());
}

#[test]
fn response_rows_are_single_runs_bit_for_bit() {
    let s = table1(0.0, 4);
    let o = ResponseOptions {
        frequencies: vec![300.0, 3000.0],
        amplitudes: vec![40.0, 150.0],
        directions: vec![DriveDirection::Forward, DriveDirection::Backward],
        cycles: Cycles::AsGiven,
    };
    let r = response(&s, &o).unwrap();
    assert_eq!(r.paths, ["drive.frequency", "drive.amplitude"]);
    assert_eq!(r.rows.len(), 8);
    for row in &r.rows {
        let mut one = s.clone();
        one.drive.frequency = row.frequency.unwrap();
        one.drive.amplitude = row.amplitude.unwrap();
        one.drive.direction = row.direction;
        let report = stickslip::run(&one).unwrap();
        let p = row.outcome.as_ref().unwrap();
        assert_eq!(
            report.steady_velocity.to_bits(),
            p.steady.steady_velocity.to_bits()
        );
        assert_eq!(report.settled, p.steady.settled);
        assert_eq!(p.cycles, 4);
    }
    // Grid order: frequency outer, then amplitude, then direction.
    assert_eq!(r.rows[1].direction, DriveDirection::Backward);
    assert_eq!(
        (r.rows[2].frequency, r.rows[2].amplitude),
        (Some(300.0), Some(150.0))
    );
}

#[test]
fn unsettled_points_are_marked_and_settle_runs_them_longer() {
    // Under a load near the stall the transient lasts about 200 cycles.
    let mut s = table1(0.0, 10);
    s.environment.load = 0.019;
    let mut o = ResponseOptions {
        frequencies: vec![1000.0],
        amplitudes: vec![],
        directions: vec![],
        cycles: Cycles::AsGiven,
    };
    let r = response(&s, &o).unwrap();
    assert!(!r.rows[0].outcome.as_ref().unwrap().steady.settled);
    o.cycles = Cycles::SettleUpTo(100_000);
    let r = response(&s, &o).unwrap();
    let p = r.rows[0].outcome.as_ref().unwrap();
    assert!(p.steady.settled && p.cycles > 10, "{p:?}");
    assert_eq!(r.paths, ["drive.frequency", "drive.cycles"]);
    // The bound reached: marked, with the longest run's numbers.
    o.cycles = Cycles::SettleUpTo(40);
    let p = response(&s, &o).unwrap().rows[0].outcome.clone().unwrap();
    assert!(!p.steady.settled);
    assert_eq!(p.cycles, 40);
}

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn bad_values_and_options_exit_2_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let o = out.to_str().unwrap();
    for args in [
        vec!["--frequency", "1000,x"],
        vec!["--frequency", "100:1000"],
        vec!["--frequency", "0:1000:3:log"],
        vec!["--amplitude", "1:2:0"],
        vec!["--amplitude", "1:2:3:lin"],
        vec!["--threshold", "--tol", "0"],
        vec!["--threshold", "--tol", "2"],
        vec![],
        // Values outside the scenario's ranges are bad input, as a sweep's
        // first point is (they once ran into a CSV of error rows, exit 0).
        vec!["--frequency", "1e13"],
        vec!["--frequency", "0:20000:3"],
        vec!["--amplitude", "nan"],
    ] {
        let mut all = vec!["response", "--out", o];
        all.extend(&args);
        let r = stickslip(&all);
        assert_eq!(
            r.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(!out.exists(), "{args:?} wrote the CSV");
    }
    // A curve needs somewhere to go.
    assert_eq!(
        stickslip(&["response", "--frequency", "1000"])
            .status
            .code(),
        Some(2)
    );
}

#[test]
fn the_command_prints_the_threshold_beside_the_closed_form() {
    let r = stickslip(&[
        "response",
        "--threshold",
        "--set",
        "drive.rise_fraction=0.5",
        "--set",
        "drive.cycles=3",
    ]);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let s = String::from_utf8(r.stdout).unwrap();
    assert!(s.starts_with("forward: threshold amplitude 5.1455"), "{s}");
    assert!(s.contains("closed form (rigid) 5.1455"), "{s}");
}

#[test]
fn rows_do_not_depend_on_the_thread_count() {
    let s = table1(0.0, 5);
    let o = ResponseOptions {
        frequencies: vec![200.0, 700.0, 2000.0, 5000.0],
        amplitudes: vec![30.0, 90.0, 150.0],
        directions: vec![DriveDirection::Forward, DriveDirection::Backward],
        cycles: Cycles::SettleUpTo(1000),
    };
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| response(&s, &o).unwrap())
    };
    let one = on(1);
    assert_eq!(one.rows.len(), 24);
    assert_eq!(one, on(2));
    assert_eq!(one, on(3));
}

#[test]
fn negative_values_are_read_without_an_equals_sign() {
    // `--amplitude -5,5` was read as a flag `-5` (exit 2, with clap's
    // advice to write `-- -5`, which makes it a scenario path).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.csv");
    let r = stickslip(&[
        "response",
        "--amplitude",
        "-5,5",
        "--set",
        "drive.cycles=3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let steps: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    // The rigid model is odd in the amplitude: -U walks the mirror step.
    assert_eq!(steps.len(), 2);
    assert_eq!(steps[0], -steps[1]);
    assert!(steps[1] > 0.0);
}
