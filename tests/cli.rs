//! Integration tests of the `stickslip` binary (MODEL.md §9 scenario, §10 report).
//!
//! Every test runs the real executable through `std::process::Command`, so it
//! checks what a user of the command line sees: exit codes, stdout, stderr
//! and the files written.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use common::{Tol, assert_close};
use serde_json::Value;

/// Table 1 masses, kg.
const M1: f64 = 3.14e-3;
const M2: f64 = 4.18e-3;
/// Default drive period `T = 1/f`, s.
const PERIOD: f64 = 1e-3;

/// What one invocation of the binary produced.
struct Output {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn stickslip(args: &[&str], dir: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_stickslip"));
    cmd.args(args);
    if let Some(d) = dir {
        cmd.current_dir(d);
    }
    let out = cmd.output().expect("the stickslip binary starts");
    Output {
        code: out.status.code(),
        stdout: String::from_utf8(out.stdout).expect("stdout is UTF-8"),
        stderr: String::from_utf8(out.stderr).expect("stderr is UTF-8"),
    }
}

/// Runs `stickslip ARGS`, asserts success and returns the JSON report on stdout.
fn report(args: &[&str]) -> Value {
    let out = stickslip(args, None);
    assert_eq!(
        out.code,
        Some(0),
        "stickslip {args:?} failed: {}",
        out.stderr
    );
    serde_json::from_str(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout of {args:?} is not JSON ({e}): {}", out.stdout))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn names_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

/// The report without its one non-deterministic number.
fn without_wall_time(mut r: Value) -> Value {
    let stats = r["stats"].as_object_mut().expect("stats is an object");
    assert!(
        stats.remove("wall_time_s").is_some(),
        "stats.wall_time_s missing"
    );
    r
}

/// The events of a report, split by cycle: `[t_i, t_{i+1})`.
fn events_by_cycle(r: &Value) -> Vec<Vec<Value>> {
    let cycles = r["cycles"].as_array().unwrap();
    let events = r["events"].as_array().unwrap();
    let starts: Vec<f64> = cycles.iter().map(|c| f(&c["t_start"])).collect();
    let period = if starts.len() > 1 {
        starts[1] - starts[0]
    } else {
        PERIOD
    };
    let mut out = vec![Vec::new(); starts.len()];
    for e in events {
        let t = f(&e["t"]);
        let i = starts
            .iter()
            .rposition(|&s| s <= t)
            .unwrap_or_else(|| panic!("event before the run: {e}"));
        assert!(
            t < starts[i] + period * (1.0 + 1e-12),
            "event after the run's end: {e}"
        );
        out[i].push(e.clone());
    }
    out
}

/// Asserts a bad-input failure: exit 2, nothing on stdout, one `error:` line
/// on stderr containing every one of `needles`, and no report file written.
/// `scenario` (if any) is written to a fresh directory and passed first.
fn assert_bad_input(scenario: Option<&str>, args: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let mut full: Vec<String> = vec!["run".into()];
    if let Some(text) = scenario {
        std::fs::write(dir.path().join("scenario.json"), text).unwrap();
        full.push("scenario.json".into());
    }
    full.extend(args.iter().map(|s| s.to_string()));
    full.extend(["--out".into(), "report.json".into()]);
    full.extend(["--trajectory".into(), "traj.csv".into()]);
    let argv: Vec<&str> = full.iter().map(String::as_str).collect();
    let out = stickslip(&argv, Some(dir.path()));
    let what = format!("stickslip {argv:?} (scenario {scenario:?})");
    assert_eq!(out.code, Some(2), "{what}: stderr {:?}", out.stderr);
    assert!(
        out.stdout.is_empty(),
        "{what}: partial output on stdout: {:?}",
        out.stdout
    );
    assert!(
        out.stderr.starts_with("error: "),
        "{what}: {:?}",
        out.stderr
    );
    assert_eq!(
        out.stderr.trim_end().lines().count(),
        1,
        "{what}: not one line: {:?}",
        out.stderr
    );
    assert!(out.stderr.ends_with('\n'), "{what}: {:?}", out.stderr);
    for needle in needles {
        assert!(
            out.stderr.contains(needle),
            "{what}: error does not mention {needle:?}: {:?}",
            out.stderr
        );
    }
    let expected: BTreeSet<String> = scenario
        .iter()
        .map(|_| "scenario.json".to_string())
        .collect();
    assert_eq!(names_in(dir.path()), expected, "{what}: files left behind");
}

// 1. The default run: the §10 fields and the physics of the first edge.
#[test]
fn default_run_reports_the_contract_fields() {
    let r = report(&["run", "--quiet"]);
    assert_eq!(r["model"], "rigid");
    assert_eq!(r["engine"], "adaptive");

    let cycles = r["cycles"].as_array().expect("cycles is an array");
    assert_eq!(cycles.len(), 10);
    for (i, c) in cycles.iter().enumerate() {
        assert_eq!(c["index"].as_u64(), Some(i as u64), "{c}");
        let t_start = f(&c["t_start"]);
        // Edges are i/f, correctly rounded: within 6 ulps of i*T (measured 1.7e-18 s).
        assert_close(
            t_start,
            i as f64 * PERIOD,
            Tol::Abs(1e-17),
            format_args!("{c}"),
        );
        f(&c["step"]);
        f(&c["x2_start"]);
    }
    assert_eq!(
        f(&cycles[0]["x2_start"]),
        0.0,
        "the run starts at rest at x2 = 0"
    );
    // §7: x2_start of the next cycle is this one's plus its step.
    for w in cycles.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let next = f(&a["x2_start"]) + f(&a["step"]);
        // Measured: exact; 4 ulps for a different rounding order.
        assert_close(
            next,
            f(&b["x2_start"]),
            Tol::Rel(4.0 * f64::EPSILON),
            format_args!("{a} then {b}"),
        );
    }
    // §7: mean velocity over all cycles, steady velocity from the last step.
    let travel: f64 = cycles.iter().map(|c| f(&c["step"])).sum();
    let mean = f(&r["mean_velocity"]);
    // Measured: exact for both; 1e-15 is 4.5 ulps.
    assert_close(
        travel / (10.0 * PERIOD),
        mean,
        Tol::Rel(1e-15),
        format_args!("mean {mean}"),
    );
    let steady = f(&r["steady_velocity"]);
    let last = f(&cycles[9]["step"]);
    assert_close(
        last / PERIOD,
        steady,
        Tol::Rel(1e-15),
        format_args!("steady {steady}"),
    );
    assert!(
        steady > 0.0,
        "a forward sawtooth walks towards + (steady {steady})"
    );
    assert!(mean > 0.0);
    assert_eq!(r["settled"], true);
    let transient = r["transient_cycles"]
        .as_u64()
        .expect("transient_cycles is an integer");
    assert!(transient <= 9, "transient_cycles {transient}");

    let events = r["events"].as_array().expect("events is an array");
    assert!(!events.is_empty());
    for e in events {
        for key in ["t", "x1", "v1", "x2", "v2"] {
            assert!(f(&e[key]).is_finite(), "{key} in {e}");
        }
        let kind = e["kind"].as_str().expect("kind is a string");
        assert!(
            ["impulse", "stick_to_slip", "slip_to_stick", "reversal"].contains(&kind),
            "{e}"
        );
        let mode = e["mode"].as_str().expect("mode is a string");
        assert!(
            ["stick", "slip_forward", "slip_backward"].contains(&mode),
            "{e}"
        );
    }
    let times: Vec<f64> = events.iter().map(|e| f(&e["t"])).collect();
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "events not in time order: {times:?}"
    );

    // The ideal forward edge at t = 0 (MODEL.md §4, §8): u jumps 0 -> U, so
    // V' jumps by U/tau and xp' by n*d33*U/tau = (50*720e-12*150) /
    // (60*0.18e-6) = 5.4e-6 m / 10.8e-6 s = 0.5 m/s. Momentum m1*v1 + m2*v2 is
    // conserved and x1 = x2 - xp, so v2 jumps by m1/(m1+m2) * delta(xp')
    // = 3.14/7.32 * 0.5 = 0.21448... m/s (the contract's 0.2145 m/s).
    let xp_dot_jump: f64 = 50.0 * 720e-12 * 150.0 / (60.0 * 0.18e-6);
    assert_close(xp_dot_jump, 0.5, Tol::Abs(1e-15), "xp_dot_jump");
    let v2_expected = M1 / (M1 + M2) * xp_dot_jump;
    let first = &events[0];
    assert_eq!(first["kind"], "impulse", "{first}");
    assert_eq!(first["mode"], "slip_forward", "{first}");
    assert_eq!(f(&first["t"]), 0.0, "{first}");
    assert_eq!(f(&first["x2"]), 0.0, "{first}");
    let v2 = f(&first["v2"]);
    // The contract quotes 4 digits: within half a unit of the last.
    assert_close(v2, 0.2145, Tol::Abs(5e-5), format_args!("v2 = {v2}"));
    // Measured: exact for v2 and v1; 1e-15 is 4.5 ulps of v2, 4 of v1.
    assert_close(
        v2,
        v2_expected,
        Tol::Rel(1e-15),
        format_args!("v2 = {v2}, expected {v2_expected}"),
    );
    // The inertial mass recoils: v1 = v2 - xp'.
    let v1 = f(&first["v1"]);
    assert_close(
        v1,
        v2 - xp_dot_jump,
        Tol::Abs(2e-16),
        format_args!("v1 = {v1}"),
    );

    // Every later cycle: the edge, the reversal in the RC transient, the stick.
    let by_cycle = events_by_cycle(&r);
    for (i, evs) in by_cycle.iter().enumerate().skip(1) {
        let kinds: Vec<&str> = evs.iter().map(|e| e["kind"].as_str().unwrap()).collect();
        assert_eq!(
            kinds,
            ["impulse", "reversal", "slip_to_stick"],
            "cycle {i}: {evs:?}"
        );
        assert_close(
            f(&evs[0]["t"]),
            i as f64 * PERIOD,
            Tol::Abs(1e-17),
            format_args!("cycle {i}: {:?}", evs[0]),
        );
        assert_eq!(evs[0]["mode"], "slip_forward");
        assert_eq!(evs[1]["mode"], "slip_backward");
        assert_eq!(evs[2]["mode"], "stick");
        assert_eq!(f(&evs[2]["v2"]), 0.0);
    }

    let stats = &r["stats"];
    let accepted = stats["steps_accepted"].as_u64().expect("steps_accepted");
    let rejected = stats["steps_rejected"].as_u64().expect("steps_rejected");
    let rhs = stats["rhs_evaluations"].as_u64().expect("rhs_evaluations");
    stats["events"].as_u64().expect("stats.events");
    let wall = f(&stats["wall_time_s"]);
    assert!(accepted > 0);
    assert!(
        rhs > accepted + rejected,
        "rhs {rhs}, steps {accepted} + {rejected}"
    );
    assert!((0.0..60.0).contains(&wall), "wall_time_s {wall}");
}

// 2. The human summary goes to stderr, the report to stdout.
#[test]
fn summary_goes_to_stderr() {
    let out = stickslip(&["run"], None);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let r: Value = serde_json::from_str(&out.stdout).expect("stdout is still the JSON report");
    assert_eq!(r["cycles"].as_array().unwrap().len(), 10);
    assert!(!out.stderr.trim().is_empty(), "no summary on stderr");
    assert!(!out.stderr.starts_with("error"), "{}", out.stderr);
    assert!(out.stderr.contains("um"), "{}", out.stderr);
    assert!(out.stderr.contains("mm/s"), "{}", out.stderr);
    assert!(out.stderr.contains("10 cycles"), "{}", out.stderr);

    let quiet = stickslip(&["run", "--quiet"], None);
    assert_eq!(quiet.code, Some(0));
    assert!(
        quiet.stderr.is_empty(),
        "--quiet still wrote {:?}",
        quiet.stderr
    );
}

// 3. --out and --trajectory write files atomically and nothing else.
#[test]
fn out_and_trajectory_files() {
    let dir = tempfile::tempdir().unwrap();
    // An older report is replaced, not appended to.
    std::fs::write(dir.path().join("report.json"), "stale").unwrap();
    let out = stickslip(
        &[
            "run",
            "--quiet",
            "--out",
            "report.json",
            "--trajectory",
            "traj.csv",
        ],
        Some(dir.path()),
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.is_empty(), "stdout with --out: {:?}", out.stdout);
    assert!(out.stderr.is_empty(), "{:?}", out.stderr);
    let expected: BTreeSet<String> = ["report.json", "traj.csv"].map(String::from).into();
    assert_eq!(names_in(dir.path()), expected, "leftover temporary files");

    let text = std::fs::read_to_string(dir.path().join("report.json")).unwrap();
    let r: Value = serde_json::from_str(&text).expect("the report file is JSON");
    let cycles = r["cycles"].as_array().unwrap();
    assert_eq!(cycles.len(), 10);
    // Recording a trajectory does not change the run.
    let plain = report(&["run", "--quiet"]);
    assert_eq!(r["cycles"], plain["cycles"]);
    assert_eq!(r["events"], plain["events"]);

    let csv = std::fs::read_to_string(dir.path().join("traj.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,u,V,xp,x1,x2,v1,v2,mode"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() > 100, "only {} rows for 10 cycles", rows.len());
    let gain = 50.0 * 720e-12;
    let mut prev_t = f64::NEG_INFINITY;
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), 9, "row {i}: {row:?}");
        let num: Vec<f64> = row[..8]
            .iter()
            .map(|s| {
                s.parse::<f64>()
                    .unwrap_or_else(|e| panic!("row {i}: {s:?}: {e}"))
            })
            .collect();
        assert!(num.iter().all(|x| x.is_finite()), "row {i}: {row:?}");
        let (t, _u, v, xp, x1, x2) = (num[0], num[1], num[2], num[3], num[4], num[5]);
        assert!(t >= prev_t, "time decreases at row {i}: {prev_t} then {t}");
        prev_t = t;
        assert!(
            ["stick", "slip_forward", "slip_backward"].contains(&row[8]),
            "row {i}: mode {:?}",
            row[8]
        );
        // §2: xp = n*d33*V; §4 (rigid): x1 = x2 - xp.
        // Measured: xp exact on every row (bound 4 ulps); x1 off by up to
        // 8.5e-21 m, 2.5 ulps of x2 ~ 2e-5 m (bound 6x).
        assert_close(
            xp,
            gain * v,
            Tol::Abs(4.0 * f64::EPSILON * xp.abs()),
            format_args!("row {i}: {row:?}"),
        );
        assert_close(
            x1,
            x2 - xp,
            Tol::Abs(5e-20),
            format_args!("row {i}: {row:?}"),
        );
        if row[8] == "stick" {
            assert_eq!(num[7], 0.0, "row {i}: v2 in stick: {row:?}");
        }
    }
    let t0: f64 = rows[0][0].parse().unwrap();
    assert_eq!(t0, 0.0);
    // Measured: exact; 1e-17 s is 6 ulps of the end, 2e-20 m 6 of x2.
    assert_close(
        prev_t,
        10.0 * PERIOD,
        Tol::Abs(1e-17),
        format_args!("trajectory ends at {prev_t}"),
    );
    let last_x2: f64 = rows.last().unwrap()[5].parse().unwrap();
    let end_x2 = f(&cycles[9]["x2_start"]) + f(&cycles[9]["step"]);
    assert_close(
        last_x2,
        end_x2,
        Tol::Abs(2e-20),
        format_args!("last row x2 {last_x2}, report {end_x2}"),
    );
}

// 3b. An output that cannot be written is refused before the run (exit 2,
// issue 11 item 12), not a panic.
#[test]
fn unwritable_out_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("no-such-dir").join("report.json");
    let out = stickslip(&["run", "--quiet", "--out", target.to_str().unwrap()], None);
    assert_eq!(out.code, Some(2), "{:?}", out.stderr);
    assert!(out.stdout.is_empty());
    assert!(out.stderr.starts_with("error: "), "{:?}", out.stderr);
    assert_eq!(out.stderr.trim_end().lines().count(), 1, "{:?}", out.stderr);
    assert!(out.stderr.contains("report.json"), "{:?}", out.stderr);
    assert!(names_in(dir.path()).is_empty());
}

// 4. --set overrides.
#[test]
fn set_overrides() {
    let r = report(&["run", "--quiet", "--set", "drive.cycles=3"]);
    assert_eq!(r["cycles"].as_array().unwrap().len(), 3);
    let last_t = r["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| f(&e["t"]))
        .fold(0.0, f64::max);
    assert!(last_t <= 3.0 * PERIOD, "event at {last_t} in a 3-cycle run");

    let forward = report(&["run", "--quiet"]);
    let backward = report(&["run", "--quiet", "--set", "drive.direction=backward"]);
    let vb = f(&backward["steady_velocity"]);
    let vf = f(&forward["steady_velocity"]);
    assert!(vb < 0.0, "backward steady_velocity {vb}");
    // With symmetric friction the backward sawtooth is U - u(t): the mirror
    // image once settled, so the steady velocities are opposite.
    // Measured: exact; 1e-15 is 4.5 ulps.
    assert_close(
        -vb,
        vf,
        Tol::Rel(1e-15),
        "backward steady velocity, mirrored",
    );
    // §2: the slow rise starts at t = 0 with V'' = U*f/tau, so the stick guard
    // is already broken: a backward run slips at once.
    let first = &backward["events"][0];
    assert_eq!(first["kind"], "stick_to_slip", "{first}");
    assert_eq!(f(&first["t"]), 0.0, "{first}");

    let tight = report(&["run", "--quiet", "--set", "solver.rtol=1e-12"]);
    assert_eq!(tight["cycles"].as_array().unwrap().len(), 10);
    let vt = f(&tight["steady_velocity"]);
    // In slip the rigid model integrates momentum, polynomial in t, so the
    // integrator is exact to rounding at either rtol (measured: equal).
    assert_close(
        vt,
        vf,
        Tol::Rel(1e-15),
        format_args!("rtol 1e-12: {vt}, default {vf}"),
    );

    // Several overrides apply together; spaces around `=` are allowed.
    let two = report(&[
        "run",
        "--quiet",
        "--set",
        "drive.cycles=2",
        "--set",
        "drive.frequency = 500",
    ]);
    let cycles = two["cycles"].as_array().unwrap();
    assert_eq!(cycles.len(), 2);
    assert_close(
        f(&cycles[1]["t_start"]),
        2e-3,
        Tol::Abs(1e-17),
        format_args!("{}", cycles[1]),
    );
}

// 5. `stickslip scenario` prints the default scenario, runnable as a file.
#[test]
fn printed_scenario_runs_like_the_default() {
    let out = stickslip(&["scenario"], None);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let scenario: Value = serde_json::from_str(&out.stdout).expect("the scenario is JSON");
    assert_eq!(scenario["model"], "rigid");
    assert_eq!(scenario["drive"]["cycles"], 10);
    assert_eq!(f(&scenario["masses"]["m1"]), M1);
    assert_eq!(f(&scenario["masses"]["m2"]), M2);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("default.json");
    std::fs::write(&path, &out.stdout).unwrap();
    let from_file = report(&["run", path.to_str().unwrap(), "--quiet"]);
    let default = report(&["run", "--quiet"]);
    // Bit-identical: serde_json compares the f64 values exactly.
    assert_eq!(from_file["cycles"], default["cycles"]);
    assert_eq!(from_file["events"], default["events"]);
    assert_eq!(
        names_in(dir.path()),
        BTreeSet::from(["default.json".to_string()])
    );
}

// 6. Determinism: rigid, and compliant with DOP853's step maps built afresh
// in each run.
#[test]
fn runs_are_deterministic() {
    let a = without_wall_time(report(&["run", "--quiet"]));
    let b = without_wall_time(report(&["run", "--quiet"]));
    assert_eq!(a, b);
    let compliant = [
        "run",
        "--quiet",
        "--set",
        "model=compliant",
        "--set",
        "drive.cycles=3",
    ];
    let a = without_wall_time(report(&compliant));
    let b = without_wall_time(report(&compliant));
    assert_eq!(a, b);
}

#[test]
fn step_maps_off_evaluates_every_stage_and_agrees() {
    // `solver.step_maps = false` makes DOP853 evaluate its stages as for a
    // non-linear model. Both are DOP853 at rtol 1e-11 (the tightest at
    // which it steps by maps); over 200 cycles of compliant Table 1 they
    // lie within 1.1e-13 s (maps) and 8e-14 s (stages) of the exact
    // engine's event times, so they must agree to 4e-13 s, event for event.
    let args = |maps: &'static str| {
        [
            "run",
            "--quiet",
            "--set",
            "model=compliant",
            "--set",
            "drive.cycles=3",
            "--set",
            "solver.rtol=1e-11",
            "--set",
            maps,
        ]
    };
    let mapped = report(&args("solver.step_maps=true"));
    let evaluated = report(&args("solver.step_maps=false"));
    let (em, ee) = (
        mapped["events"].as_array().unwrap(),
        evaluated["events"].as_array().unwrap(),
    );
    assert!(em.len() > 100, "{} events", em.len());
    assert_eq!(em.len(), ee.len());
    for (a, b) in em.iter().zip(ee) {
        assert_eq!(a["kind"], b["kind"]);
        assert_close(
            f(&a["t"]),
            f(&b["t"]),
            Tol::Abs(4e-13),
            format_args!("{a} vs {b}"),
        );
    }
    // Evaluated, every attempted step costs at least DOP853's 11 new stages;
    // mapped, one derivative a step besides building the maps (16 stages
    // for each of 6 columns, per mode and step length met: in 3 cycles
    // still most of the count).
    let per_step = |r: &Value| {
        let st = &r["stats"];
        f(&st["rhs_evaluations"]) / (f(&st["steps_accepted"]) + f(&st["steps_rejected"]))
    };
    assert!(per_step(&evaluated) >= 11.0, "{}", per_step(&evaluated));
    assert!(
        per_step(&mapped) < 0.5 * per_step(&evaluated),
        "{}",
        per_step(&mapped)
    );
}

// 7. Bad input: exit 2, one line naming the field, no output.
#[test]
fn unknown_field_is_named() {
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":{"m1":1e-3,"mass3":1}}"#),
        &["--quiet"],
        &["masses", "mass3"],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","mases":{}}"#),
        &["--quiet"],
        &["mases"],
    );
    assert_bad_input(
        None,
        &["--quiet", "--set", "drive.cycle=3"],
        &["drive", "cycle"],
    );
}

#[test]
fn out_of_range_values_are_named() {
    assert_bad_input(
        None,
        &["--set", "masses.m1=-0.001"],
        &["masses.m1", "-0.001"],
    );
    assert_bad_input(None, &["--set", "drive.frequency=0"], &["drive.frequency"]);
    assert_bad_input(
        None,
        &["--set", "friction.mu_static=0.1"],
        &["friction.mu_static", "0.1"],
    );
    assert_bad_input(None, &["--set", "drive.cycles=0"], &["drive.cycles"]);
    assert_bad_input(
        Some(r#"{"model":"rigid","drive":{"cycles":0}}"#),
        &["--quiet"],
        &["drive.cycles"],
    );
    assert_bad_input(None, &["--set", "solver.rtol=0"], &["solver.rtol"]);
    assert_bad_input(
        None,
        &["--set", "environment.incline=2"],
        &["environment.incline"],
    );
}

#[test]
fn malformed_json_is_reported_with_its_position() {
    assert_bad_input(
        Some("{\"model\": \"rigid\",\n  \"masses\": {\"m1\": }\n}"),
        &[],
        &["JSON", "line 2"],
    );
    assert_bad_input(Some(""), &[], &["JSON"]);
}

#[test]
fn model_is_required_and_checked() {
    assert_bad_input(Some(r#"{"model":"elastic"}"#), &[], &["model", "elastic"]);
    assert_bad_input(Some(r#"{"masses":{"m1":1e-3}}"#), &[], &["model"]);
    assert_bad_input(Some("{}"), &[], &["model"]);
}

#[test]
fn missing_file_and_bad_set_syntax() {
    assert_bad_input(
        None,
        &["does-not-exist.json", "--quiet"],
        &["does-not-exist.json"],
    );
    assert_bad_input(None, &["--set", "drive.cycles"], &["drive.cycles"]);
    assert_bad_input(None, &["--set", "drive..cycles=3"], &["drive..cycles"]);
    assert_bad_input(None, &["--set", "model.x=3"], &["model.x"]);

    // A usage error (clap) is bad input too, with its own multi-line help.
    let out = stickslip(&["run", "--no-such-flag"], None);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(out.stdout.is_empty());
    assert!(out.stderr.starts_with("error:"), "{}", out.stderr);
}

#[test]
fn non_finite_values_are_rejected() {
    // 1e999 is valid JSON grammar; serde_json refuses it as out of range.
    // It must not turn into an infinite mass and run.
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":{"m1":1e999}}"#),
        &["--quiet"],
        &["line 1"],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","drive":{"amplitude":-1e999}}"#),
        &["--quiet"],
        &["line 1"],
    );
    // On the command line these are not JSON numbers, hence strings: type errors.
    assert_bad_input(None, &["--set", "masses.m1=1e999"], &["masses.m1"]);
    assert_bad_input(
        None,
        &["--set", "drive.amplitude=NaN"],
        &["drive.amplitude"],
    );
    assert_bad_input(
        None,
        &["--set", "drive.frequency=inf"],
        &["drive.frequency"],
    );
    assert_bad_input(None, &["--set", "initial.v2=-Infinity"], &["initial.v2"]);
}

#[test]
fn pwl_points_go_with_shape_pwl_only() {
    assert_bad_input(
        None,
        &["--set", "drive.points=[[0,0],[1,1]]"],
        &["drive.points"],
    );
    assert_bad_input(None, &["--set", "drive.shape=pwl"], &["drive.points"]);
    assert_bad_input(
        Some(r#"{"model":"rigid","drive":{"shape":"sawtooth","points":[[0,1],[1,0]]}}"#),
        &[],
        &["drive.points"],
    );
    // Well-formed pwl points run.
    let r = report(&[
        "run",
        "--quiet",
        "--set",
        "drive.shape=pwl",
        "--set",
        "drive.points=[[0,0],[0,1],[1,0]]",
        "--set",
        "drive.cycles=2",
    ]);
    assert_eq!(r["cycles"].as_array().unwrap().len(), 2);
    assert_eq!(r["events"][0]["kind"], "impulse");
}

// 8. A simulation that cannot finish exits 1 with one line naming time and mode.
#[test]
fn simulation_failure_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let out = stickslip(
        &[
            "run",
            "--set",
            "solver.max_steps=5",
            "--out",
            "report.json",
            "--trajectory",
            "traj.csv",
        ],
        Some(dir.path()),
    );
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert!(out.stdout.is_empty(), "{:?}", out.stdout);
    assert!(out.stderr.starts_with("error: "), "{:?}", out.stderr);
    assert_eq!(out.stderr.trim_end().lines().count(), 1, "{:?}", out.stderr);
    assert!(out.stderr.contains("too many steps"), "{:?}", out.stderr);
    assert!(out.stderr.contains("t = "), "{:?}", out.stderr);
    assert!(
        ["mode stick", "mode slip_forward", "mode slip_backward"]
            .iter()
            .any(|m| out.stderr.contains(m)),
        "{:?}",
        out.stderr
    );
    assert!(
        names_in(dir.path()).is_empty(),
        "files written by a failed run"
    );
}

// 9. A drive period far below the RC time constant: up to the top of the
// frequency range, 1e12 Hz (f*tau = 1e7), the run is physical: 10 edges
// give a slider at most 10 * 0.2145 m/s. Past it the value is bad input
// (exit 2, src/cli/mod.rs), refused with the range it left.
#[test]
fn extreme_frequency_is_refused_or_physical() {
    let bound = 10.0 * M1 / (M1 + M2) * 0.5 * 1.01;
    let out = stickslip(&["run", "--quiet", "--set", "drive.frequency=1e12"], None);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let r: Value = serde_json::from_str(&out.stdout).unwrap();
    for key in ["steady_velocity", "mean_velocity"] {
        let v = f(&r[key]);
        assert!(v.abs() <= bound, "{key} = {v} m/s (at most {bound})");
    }
    for freq in ["1e16", "1e20"] {
        let set = format!("drive.frequency={freq}");
        let out = stickslip(&["run", "--quiet", "--set", &set], None);
        assert_eq!(out.code, Some(2), "f = {freq} Hz: {}", out.stderr);
        assert!(out.stdout.is_empty());
        assert_eq!(out.stderr.trim_end().lines().count(), 1, "{:?}", out.stderr);
        assert!(
            out.stderr
                .contains("drive.frequency must be within [1e-6, 1000000000000]"),
            "{:?}",
            out.stderr
        );
    }
}

/// Runs `stickslip ARGS` with stdout or stderr (or both) a pipe whose
/// reader is already gone, so the first write fails with EPIPE.
fn with_closed(args: &[&str], stdout: bool, stderr: bool) -> (Option<i32>, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_stickslip"));
    cmd.args(args);
    let mut captured = None;
    let closed = || {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        writer
    };
    if stdout {
        cmd.stdout(closed());
    } else {
        cmd.stdout(std::process::Stdio::null());
    }
    if stderr {
        cmd.stderr(closed());
    } else {
        let (reader, writer) = std::io::pipe().unwrap();
        cmd.stderr(writer);
        captured = Some(reader);
    }
    let mut child = cmd.spawn().unwrap();
    drop(cmd);
    let mut text = String::new();
    if let Some(mut r) = captured {
        use std::io::Read;
        r.read_to_string(&mut text).unwrap();
    }
    (child.wait().unwrap().code(), text)
}

/// Runs `stickslip ARGS > /dev/full`.
fn to_full_device(args: &[&str]) -> Output {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .stdout(full)
        .output()
        .unwrap();
    Output {
        code: out.status.code(),
        stdout: String::new(),
        stderr: String::from_utf8(out.stderr).unwrap(),
    }
}

// Issue 11 item 8: a closed pipe is a quiet end (exit 0), a full device exit 1.
#[test]
fn scenario_to_a_closed_pipe_or_a_full_device() {
    let (code, stderr) = with_closed(&["scenario"], true, false);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.is_empty(), "{stderr:?}");
    let out = to_full_device(&["scenario"]);
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert_eq!(
        out.stderr,
        "error: cannot write stdout: No space left on device (os error 28)\n"
    );
    let help = to_full_device(&["--help"]);
    assert_eq!(help.code, Some(1), "{}", help.stderr);
    assert!(help.stderr.contains("No space left"), "{}", help.stderr);
    // An error message to a closed stderr: still exit 2, and no panic.
    let (code, _) = with_closed(&["run", "--set", "drive.cycles=0"], false, true);
    assert_eq!(code, Some(2));
}

// Issue 11 item 8, the run command.
#[test]
fn run_to_a_closed_pipe_or_a_full_device() {
    let (code, stderr) = with_closed(&["run"], true, false);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.is_empty(),
        "a closed stdout ends quietly: {stderr:?}"
    );
    let (code, _) = with_closed(&["run"], false, true);
    assert_eq!(code, Some(0), "a closed stderr loses only the summary");
    let out = to_full_device(&["run", "--quiet"]);
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert_eq!(
        out.stderr,
        "error: cannot write stdout: No space left on device (os error 28)\n"
    );
    let out = to_full_device(&["run", "--quiet", "--out", "/dev/full"]);
    assert_eq!(out.code, Some(1), "{}", out.stderr);
    assert!(
        out.stderr.contains("No space left on device"),
        "{}",
        out.stderr
    );
}

// Issue 11 item 13: duplicate keys and arrays for sections are errors.
#[test]
fn duplicate_keys_and_positional_sections_are_refused() {
    assert_bad_input(
        Some(r#"{"model":"rigid","model":"compliant"}"#),
        &[],
        &["scenario.json: ", "duplicate key \"model\""],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":{"m1":1e-3,"m1":2e-3}}"#),
        &[],
        &["scenario.json: masses: ", "duplicate key \"m1\""],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":[0.001,0.002]}"#),
        &[],
        &["scenario.json: masses: ", "found an array"],
    );
    assert_bad_input(
        None,
        &["--set", "masses=[0.001,0.002]"],
        &["--set: masses: ", "found an array"],
    );
    assert_bad_input(
        Some(r#"{"model":{"compliant":null}}"#),
        &[],
        &["model: ", "found an object"],
    );
}

// Issue 11 item 14: the file is named, the top level is named, quoted
// values are clipped with an ellipsis and control characters escaped.
#[test]
fn messages_name_the_file_and_clip_and_escape_values() {
    assert_bad_input(
        Some("{\"model\": \"rigid\",\n  \"masses\": {\"m1\": }\n}"),
        &[],
        &[
            "scenario.json: malformed JSON at line 2, column",
            "masses.m1",
        ],
    );
    assert_bad_input(
        Some("{}"),
        &[],
        &["scenario.json: the top level: missing field `model`"],
    );
    assert_bad_input(None, &["--set", "drive.cycles=0"], &["--set: drive.cycles"]);
    let long = format!(
        "{{\"model\":\"{}\\u001b[2J\\u0007\"}}",
        "x".repeat(5_000_000)
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.json");
    std::fs::write(&path, long).unwrap();
    let out = stickslip(&["run", path.to_str().unwrap()], None);
    assert_eq!(out.code, Some(2));
    assert!(out.stderr.len() < 400, "{} bytes", out.stderr.len());
    assert!(
        out.stderr.contains("big.json: model: unknown variant `xxx"),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains('…'), "{}", out.stderr);
    let controls: Vec<char> = out
        .stderr
        .trim_end()
        .chars()
        .filter(|c| c.is_control())
        .collect();
    assert!(controls.is_empty(), "{controls:?} in {:?}", out.stderr);
    let out = stickslip(&["run", "--set", "model=\u{1b}]0;title\u{7}"], None);
    assert_eq!(out.code, Some(2));
    assert!(
        out.stderr.contains("\\u{1b}]0;title\\u{7}"),
        "{}",
        out.stderr
    );
}

// Issue 11 item 9: deep paths and deep nesting are errors, not a stack overflow.
#[test]
fn deep_paths_and_nesting_are_refused() {
    let path = format!("--set=solver{}.x=1", ".a".repeat(52_000));
    let out = stickslip(&["run", &path], None);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr.starts_with("error: --set solver.a.a."),
        "{}",
        out.stderr
    );
    assert!(out.stderr.contains("at most 16 fields") && out.stderr.len() < 400);
    let deep = format!(
        "{{\"model\":\"rigid\",\"drive\":{}0{}}}",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    assert_bad_input(
        Some(&deep),
        &[],
        &["scenario.json: drive", "nested deeper than 32"],
    );
    let value = format!("drive.points={}", "[".repeat(100_000));
    let out = stickslip(&["run", "--set", &value], None);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
}

// Issue 11 item 16: literals read as written, or refused with the reason.
#[test]
fn numbers_are_read_as_written_or_refused() {
    assert_bad_input(
        None,
        &["--set", "masses.m1=1e-400"],
        &["masses.m1", "1e-400", "read as 0"],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":{"m2":-2e-999}}"#),
        &[],
        &["scenario.json: masses.m2", "-2e-999"],
    );
    assert_bad_input(
        Some(r#"{"model":"rigid","masses":{"m1":1e999}}"#),
        &[],
        &["scenario.json: masses.m1", "beyond the range of f64"],
    );
    // An integral float counts cycles; a fraction says why it does not.
    let r = report(&["run", "--quiet", "--set", "drive.cycles=1e1"]);
    let plain = report(&["run", "--quiet"]);
    assert_eq!(r["cycles"], plain["cycles"]);
    assert_bad_input(
        None,
        &["--set", "drive.cycles=2.5"],
        &["drive.cycles", "2.5 is not a whole number"],
    );
    // A subnormal tau: refused with its range, not a NaN in the message.
    assert_bad_input(
        None,
        &[
            "--set",
            "piezo.resistance=1",
            "--set",
            "piezo.capacitance=1e-320",
        ],
        &[
            "piezo.resistance * piezo.capacitance",
            "2.2250738585072014e-308",
        ],
    );
}

/// The mode bits of `path`.
fn mode(path: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).unwrap().permissions().mode() & 0o7777
}

// Issue 11 item 15: new files follow the umask, replaced files keep their
// mode, a dangling symlink is kept and its target written.
#[test]
fn output_files_follow_the_umask_and_keep_modes_and_links() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("kept.json"), "old").unwrap();
    std::fs::set_permissions(d.join("kept.json"), std::fs::Permissions::from_mode(0o640)).unwrap();
    std::os::unix::fs::symlink("made.json", d.join("link.json")).unwrap();
    let bin = env!("CARGO_BIN_EXE_stickslip");
    for (umask, out, traj) in [
        ("002", "new.json", "new.csv"),
        ("022", "kept.json", "link.json"),
    ] {
        let status = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" run --quiet --set drive.cycles=2 --out {out} --trajectory {traj}"
            ))
            .arg(bin)
            .current_dir(d)
            .status()
            .unwrap();
        assert!(status.success());
    }
    assert_eq!(mode(&d.join("new.json")), 0o664);
    assert_eq!(mode(&d.join("new.csv")), 0o664);
    assert_eq!(mode(&d.join("kept.json")), 0o640);
    assert!(
        std::fs::symlink_metadata(d.join("link.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let csv = std::fs::read_to_string(d.join("made.json")).unwrap();
    assert!(csv.starts_with("t,u,V,"), "{}", &csv[..40]);
    assert_eq!(mode(&d.join("made.json")), 0o644);
    let expected: BTreeSet<String> = ["kept.json", "link.json", "made.json", "new.csv", "new.json"]
        .map(String::from)
        .into();
    assert_eq!(names_in(d), expected);
}

/// The child side of the signal test: opens an output file, says so, waits.
fn signal_child(dir: &str) {
    use std::io::Write;
    stickslip::report::AtomicFile::remove_temporaries_on_signals().unwrap();
    let mut file =
        stickslip::report::AtomicFile::create(&Path::new(dir).join("report.json")).unwrap();
    file.write_all(b"half a report").unwrap();
    println!("temporary open");
    std::thread::sleep(std::time::Duration::from_secs(60));
    panic!("not signalled within 60 s");
}

// Issue 11 item 15: SIGINT, SIGTERM and SIGHUP remove the temporary; the
// process ends by the signal. This test binary runs itself as the child.
#[test]
fn signals_remove_the_temporary_files() {
    use std::io::BufRead;
    use std::os::unix::process::ExitStatusExt;
    if let Ok(dir) = std::env::var("STICKSLIP_SIGNAL_CHILD") {
        signal_child(&dir);
        return;
    }
    for (name, number) in [("INT", 2), ("TERM", 15), ("HUP", 1)] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("report.json"), "previous").unwrap();
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "signals_remove_the_temporary_files",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("STICKSLIP_SIGNAL_CHILD", dir.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let stdout = std::io::BufReader::new(child.stdout.take().unwrap());
        let ready = stdout
            .lines()
            .map_while(Result::ok)
            .any(|l| l.contains("temporary open"));
        assert!(ready, "the child did not open its file");
        let names = names_in(dir.path());
        assert_eq!(names.len(), 2, "{names:?}");
        let sent = Command::new("kill")
            .args([format!("-{name}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let status = child.wait().unwrap();
        assert_eq!(status.signal(), Some(number), "SIG{name}: {status:?}");
        assert_eq!(
            names_in(dir.path()),
            BTreeSet::from(["report.json".to_string()]),
            "SIG{name}"
        );
        let kept = std::fs::read_to_string(dir.path().join("report.json")).unwrap();
        assert_eq!(kept, "previous");
    }
}

// Issue 11 item 16: a slider launched at 1e308 m/s ran, and the summary
// printed `inf` for its finite step (1e305 m is 1e311 um, past f64 once
// scaled; `report::tests` pins the scaling). Such a start is now refused:
// positions resolve a nanometre step only within about a kilometre of the
// origin (ulp(1e3) = 1.1e-13 m), and 1e4 m/s is beyond any stage.
#[test]
fn an_initial_state_beyond_the_resolved_range_is_refused() {
    assert_bad_input(
        None,
        &["--set", "initial={\"x2\":1e308,\"v2\":1e308}"],
        &["initial.x2", "within [-1000, 1000]", "1e308"],
    );
    assert_bad_input(
        None,
        &[
            "--set",
            "model=compliant",
            "--set",
            "initial={\"x1\":1e12,\"x2\":1e12}",
        ],
        &["initial.x1", "within [-1000, 1000]"],
    );
    assert_bad_input(
        None,
        &["--set", "initial={\"v2\":-1e308}"],
        &["initial.v2", "within [-10000, 10000]"],
    );
}

// The soak found 1e5 pwl points taking 3 GB on the exact engine (each point
// is a drive piece whose closed forms it keeps, some 30 kB): the count is
// bounded, and the bound named.
#[test]
fn too_many_pwl_points_are_refused_with_the_bound() {
    let n = 10_001;
    let points: Vec<String> = (0..n)
        .map(|i| format!("[{},{}]", i as f64 / (n - 1) as f64, (i % 2) as f64))
        .collect();
    let set = format!("drive.points=[{}]", points.join(","));
    assert_bad_input(
        None,
        &["--set", "drive.shape=pwl", "--set", &set],
        &["drive.points", "at most 10000 points", "10001"],
    );
}
