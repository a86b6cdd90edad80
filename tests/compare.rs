//! `stickslip compare`: a run against itself, against a report edited in
//! known ways, against bad inputs, and a report written by hand (as
//! another simulator would write one).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn code(out: &Output) -> i32 {
    out.status.code().expect("an exit code")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A 5-cycle Table 1 run's report in `dir`.
fn run_report(dir: &Path) -> PathBuf {
    let path = dir.join("reference.json");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=5",
        "--quiet",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    path
}

fn write_json(dir: &Path, name: &str, value: &Value) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string(value).unwrap()).unwrap();
    path
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn compare_json(reference: &Path, candidate: &Path, extra: &[&str]) -> (i32, Value) {
    let mut args = vec![
        "compare",
        reference.to_str().unwrap(),
        candidate.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = stickslip(&args);
    let json = serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    (code(&out), json)
}

#[test]
fn a_run_against_itself_differs_in_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let reference = run_report(dir.path());
    let events = read_json(&reference)["events"].as_array().unwrap().len();
    let (status, c) = compare_json(&reference, &reference, &[]);
    assert_eq!(status, 0, "{c}");
    assert_eq!(c["matched"].as_array().unwrap().len(), events);
    assert!(c["missed"].as_array().unwrap().is_empty());
    assert!(c["extra"].as_array().unwrap().is_empty());
    assert_eq!(c["max_event_dt"], 0.0);
    assert_eq!(c["cycle_step"]["abs"], 0.0);
    assert_eq!(c["steady_step"]["rel"], 0.0);
    let human = stickslip(&[
        "compare",
        reference.to_str().unwrap(),
        reference.to_str().unwrap(),
    ]);
    assert_eq!(code(&human), 0);
    let text = String::from_utf8(human.stdout).unwrap();
    assert!(
        text.contains("(tolerance 1e-9 s)") && !text.contains("BEYOND"),
        "{text}"
    );
}

/// One event removed, one moved by 1e-9 s, one cycle step scaled by
/// 1 + 1e-6: compare reports exactly these.
#[test]
fn an_edited_report_shows_exactly_its_edits() {
    let dir = tempfile::tempdir().unwrap();
    let reference = run_report(dir.path());
    let mut edited = read_json(&reference);
    let events = edited["events"].as_array_mut().unwrap();
    let removed = events.remove(2);
    let moved_t = events[5]["t"].as_f64().unwrap();
    events[5]["t"] = (moved_t + 1e-9).into();
    let step = edited["cycles"][3]["step"].as_f64().unwrap();
    edited["cycles"][3]["step"] = (step * (1.0 + 1e-6)).into();
    let candidate = write_json(dir.path(), "candidate.json", &edited);

    // --event-tol above the move, so the moved event matches.
    let (status, c) = compare_json(&reference, &candidate, &["--event-tol", "1e-6"]);
    assert_eq!(status, 1, "{c}");
    let missed = c["missed"].as_array().unwrap();
    assert_eq!(missed.len(), 1, "{c}");
    assert_eq!(missed[0]["t"], removed["t"]);
    assert_eq!(missed[0]["kind"], removed["kind"]);
    assert!(c["extra"].as_array().unwrap().is_empty(), "{c}");
    // (t + 1e-9) - t is 1e-9 to the rounding of t + 1e-9: one ulp of t.
    let dt = c["max_event_dt"].as_f64().unwrap();
    let ulp = f64::EPSILON * (moved_t + 1e-9);
    assert!((dt - 1e-9).abs() <= ulp, "{dt}");
    // |s (1 + e) - s| / |s (1 + e)| = e / (1 + e), to rounding.
    let rel = c["cycle_step"]["rel"].as_f64().unwrap();
    assert!((rel - 1e-6 / (1.0 + 1e-6)).abs() <= 1e-15, "{rel}");
    assert_eq!(c["cycle_step"]["cycle"], 3);
    assert_eq!(c["steady_step"]["rel"], 0.0, "the last cycle is untouched");

    // At the default --event-tol (1e-9 s, the move to rounding) the moved
    // event may or may not match; 1e-10 s surely does not match it.
    let (status, c) = compare_json(&reference, &candidate, &["--event-tol", "1e-10"]);
    assert_eq!(status, 1);
    assert_eq!(c["missed"].as_array().unwrap().len(), 2, "{c}");
    assert_eq!(c["extra"].as_array().unwrap()[0]["t"], moved_t + 1e-9);
}

#[test]
fn bad_inputs_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let reference = run_report(dir.path());
    let not_json = dir.path().join("not.json");
    std::fs::write(&not_json, "{ nope").unwrap();
    let not_report = write_json(dir.path(), "other.json", &serde_json::json!({"a": 1}));
    let thinned = dir.path().join("thinned.json");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=5",
        "--quiet",
        "--cycles",
        "summary",
        "--out",
        thinned.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let missing = dir.path().join("missing.json");
    let cases: [(&Path, &str); 5] = [
        (&missing, "cannot read it"),
        (dir.path(), "cannot read it"),
        (&not_json, "not JSON"),
        (&not_report, "not a report"),
        (&thinned, "thinned: it lacks 5 cycles"),
    ];
    for (bad, says) in cases {
        let out = stickslip(&[
            "compare",
            reference.to_str().unwrap(),
            bad.to_str().unwrap(),
        ]);
        let err = stderr(&out);
        assert_eq!(code(&out), 2, "{}: {err}", bad.display());
        assert!(err.contains(&bad.display().to_string()), "{err}");
        assert!(err.contains(says), "{err}");
    }
    let out = stickslip(&[
        "compare",
        reference.to_str().unwrap(),
        reference.to_str().unwrap(),
        "--step-rtol",
        "NaN",
    ]);
    assert_eq!(code(&out), 2, "{}", stderr(&out));
}

/// A report as another simulator would write it, by hand here: the
/// fields the report's type requires, one cycle and two events.
const HAND_WRITTEN: &str = r#"{
  "model": "rigid", "engine": "adaptive", "method": "dopri5", "period": 0.001,
  "cycles": [{"index": 0, "t_start": 0.0, "x2_start": 0.0, "step": 2.0e-6}],
  "mean_velocity": 0.002, "steady_velocity": 0.002, "steady_step": 2.0e-6,
  "settled": false, "transient_cycles": 0,
  "events": [
    {"t": 0.0, "kind": "impulse", "mode": "slip_forward",
     "x1": 0.0, "v1": -0.3, "x2": 0.0, "v2": 0.2},
    {"t": 5.0e-5, "kind": "slip_to_stick", "mode": "stick",
     "x1": -3.0e-6, "v1": 0.0, "x2": 2.0e-6, "v2": 0.0}
  ],
  "final_mode": "stick",
  "final_state": {"x1": 0.0, "v1": 0.0, "x2": 2.0e-6, "v2": 0.0},
  "stats": {"steps_accepted": 0, "steps_rejected": 0, "rhs_evaluations": 0,
            "guard_evaluations": 0, "events": 2, "wall_time_s": 0.0}
}"#;

#[test]
fn a_hand_written_report_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("hand.json");
    std::fs::write(&reference, HAND_WRITTEN).unwrap();
    // It is a report by the shipped schema, as well as by `compare`.
    let schema_path = concat!(env!("CARGO_MANIFEST_DIR"), "/schema/report.schema.json");
    let schema = read_json(Path::new(schema_path));
    let validator = jsonschema::validator_for(&schema).unwrap();
    let hand: Value = serde_json::from_str(HAND_WRITTEN).unwrap();
    assert!(
        validator.is_valid(&hand),
        "the hand-written report is valid"
    );
    let (status, c) = compare_json(&reference, &reference, &[]);
    assert_eq!(status, 0, "{c}");
    assert_eq!(c["matched"].as_array().unwrap().len(), 2);
    assert_eq!(c["matched"][1]["kind"], "slip_to_stick");

    // The same with its step 1e-9 larger: 1e-9 / 2e-6 = 5e-4 relative.
    let mut edited: Value = serde_json::from_str(HAND_WRITTEN).unwrap();
    edited["cycles"][0]["step"] = (2.0e-6 + 1e-9).into();
    let candidate = write_json(dir.path(), "edited.json", &edited);
    let (status, c) = compare_json(&reference, &candidate, &[]);
    assert_eq!(status, 1, "{c}");
    let rel = c["cycle_step"]["rel"].as_f64().unwrap();
    assert!((rel - 1e-9 / (2.0e-6 + 1e-9)).abs() <= 1e-15, "{rel}");
    let (status, _) = compare_json(&reference, &candidate, &["--step-rtol", "1e-3"]);
    assert_eq!(status, 0);
}

/// Events pair in time order, so a tolerance as wide as the gap between two
/// events of one kind pairs a neighbour in place of a missing event and
/// shifts the pairs after it. Compliant Table 1's ringing stack puts events
/// of one kind some 4 us apart (2 us is half of it, the widest unambiguous
/// tolerance): `--event-tol 1e-4` is refused, naming that tolerance.
#[test]
fn an_ambiguous_event_tolerance_is_refused_naming_the_widest() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.json");
    let out = stickslip(&[
        "run",
        "--quiet",
        "--set",
        "model=compliant",
        "--set",
        "drive.cycles=2",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let report: stickslip::Report =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let widest = stickslip::verify::unambiguous_event_tol(&report);
    assert!(widest > 1e-9 && widest < 1e-5, "{widest}");
    let p = path.to_str().unwrap();
    let out = stickslip(&["compare", p, p, "--event-tol", "1e-4"]);
    assert_eq!(code(&out), 2, "{}", stderr(&out));
    assert!(
        stderr(&out).contains(&format!("{widest:e}")),
        "{}",
        stderr(&out)
    );
    let (status, _) = compare_json(&path, &path, &["--event-tol", &format!("{widest:e}")]);
    assert_eq!(status, 0);
}

/// `--json` says what it judged by and what it found.
#[test]
fn the_json_comparison_carries_its_tolerances_and_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let reference = run_report(dir.path());
    let (status, c) = compare_json(&reference, &reference, &["--step-rtol", "1e-6"]);
    assert_eq!(status, 0);
    assert_eq!(c["within"], true);
    assert_eq!(c["tolerances"]["event_tol"], 1e-9);
    assert_eq!(c["tolerances"]["step_rtol"], 1e-6);
    let mut edited = read_json(&reference);
    edited["steady_step"] = (edited["steady_step"].as_f64().unwrap() * 2.0).into();
    let candidate = write_json(dir.path(), "doubled.json", &edited);
    let (status, c) = compare_json(&reference, &candidate, &[]);
    assert_eq!((status, &c["within"]), (1, &Value::Bool(false)));
}

/// Steps at rounding level (a stalled drive) differ by 100 % relative:
/// `--step-atol` lets them agree, by at most that many metres.
#[test]
fn steps_within_step_atol_agree_whatever_their_relative_difference() {
    let dir = tempfile::tempdir().unwrap();
    let mut tiny: Value = serde_json::from_str(HAND_WRITTEN).unwrap();
    tiny["cycles"][0]["step"] = 1e-25.into();
    tiny["steady_step"] = 1e-25.into();
    let reference = write_json(dir.path(), "a.json", &tiny);
    tiny["cycles"][0]["step"] = (-1e-25).into();
    tiny["steady_step"] = (-1e-25).into();
    let candidate = write_json(dir.path(), "b.json", &tiny);
    let (status, c) = compare_json(&reference, &candidate, &[]);
    assert_eq!(status, 1, "{c}");
    // |-1e-25 - 1e-25| = 2e-25 m: beyond 1e-25, within 3e-25.
    let (status, _) = compare_json(&reference, &candidate, &["--step-atol", "1e-25"]);
    assert_eq!(status, 1);
    let (status, c) = compare_json(&reference, &candidate, &["--step-atol", "3e-25"]);
    assert_eq!(status, 0, "{c}");
    assert_eq!(c["tolerances"]["step_atol"], 3e-25);
}

/// Ten missed events are listed, and how many more there are.
#[test]
fn a_long_list_of_missed_events_says_how_many_more() {
    let dir = tempfile::tempdir().unwrap();
    let short = run_report(dir.path());
    let long = dir.path().join("long.json");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=20",
        "--quiet",
        "--out",
        long.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0);
    // Table 1: 3 events a cycle, so 20 cycles have 45 more than 5.
    let out = stickslip(&["compare", long.to_str().unwrap(), short.to_str().unwrap()]);
    assert_eq!(code(&out), 1);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("  missed t ="))
            .count(),
        10,
        "{text}"
    );
    assert!(text.contains("  missed ... and 35 more"), "{text}");
}
