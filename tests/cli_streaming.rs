//! The streamed report, trajectory and events file of `stickslip run`: the
//! same bytes as the in-memory report, memory that does not grow with the
//! run, output paths checked before the work, and observing that changes
//! nothing.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use proptest::prelude::*;
use serde_json::Value;
use stickslip::Scenario;
use stickslip::scenario::{EngineKind, Method, ModelKind};

struct Output {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn stickslip(args: &[&str], dir: &Path) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the stickslip binary starts");
    Output {
        code: out.status.code(),
        stdout: String::from_utf8(out.stdout).expect("stdout is UTF-8"),
        stderr: String::from_utf8(out.stderr).expect("stderr is UTF-8"),
    }
}

/// The text with the one line that varies between runs blanked.
fn without_wall_time(text: &str) -> String {
    text.lines()
        .map(|l| {
            if l.trim_start().starts_with("\"wall_time_s\": ") {
                "    \"wall_time_s\": _"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Asserts two reports are the same text but for `wall_time_s`, naming
/// the first line that differs.
fn assert_same_report(got: &str, want: &str, what: &str) {
    let (got, want) = (without_wall_time(got), without_wall_time(want));
    if let Some((n, (g, w))) = got
        .lines()
        .zip(want.lines())
        .enumerate()
        .find(|(_, (g, w))| g != w)
    {
        panic!("{what}: line {}: {g:?}, want {w:?}", n + 1);
    }
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
}

/// The report as JSON without `wall_time_s`, and without what thinning
/// removes (the `cycles` and `events` arrays and the `thinned` note).
fn kept_fields(text: &str) -> Value {
    let mut r: Value = serde_json::from_str(text).expect("the report is JSON");
    let o = r.as_object_mut().unwrap();
    o["stats"].as_object_mut().unwrap().remove("wall_time_s");
    for key in ["cycles", "events", "thinned"] {
        o.remove(key);
    }
    r
}

fn scenario(model: ModelKind, engine: EngineKind, method: Method, cycles: u64) -> Scenario {
    let mut s = Scenario::table1();
    s.model = model;
    s.solver.engine = engine;
    s.solver.method = method;
    s.drive.cycles = cycles;
    s
}

/// Every (model, engine, method) a run can take.
fn every_way(cycles: u64) -> Vec<(String, Scenario)> {
    let mut all = Vec::new();
    for model in [ModelKind::Rigid, ModelKind::Compliant] {
        for method in [Method::Dopri5, Method::Tsit5, Method::Vern7, Method::Dop853] {
            let s = scenario(model, EngineKind::Adaptive, method, cycles);
            all.push((format!("{model:?} adaptive {method:?}"), s));
        }
        let s = scenario(model, EngineKind::Exact, Method::Auto, cycles);
        all.push((format!("{model:?} exact"), s));
    }
    all
}

fn write_scenario(dir: &Path, s: &Scenario) -> PathBuf {
    let path = dir.join("scenario.json");
    std::fs::write(&path, serde_json::to_string_pretty(s).unwrap()).unwrap();
    path
}

// Items 10, 11: the report is written as the run goes; unthinned it is
// byte for byte the pretty report of the in-memory run (and a newline),
// on stdout and in a file.
#[test]
fn the_streamed_report_is_the_pretty_report() {
    let dir = tempfile::tempdir().unwrap();
    for (what, s) in every_way(12).into_iter().step_by(2) {
        let path = write_scenario(dir.path(), &s);
        let scenario = path.to_str().unwrap();
        let want = serde_json::to_string_pretty(&stickslip::run(&s).unwrap()).unwrap() + "\n";
        let out = stickslip(&["run", "--quiet", scenario], dir.path());
        assert_eq!(out.code, Some(0), "{what}: {}", out.stderr);
        assert_same_report(&out.stdout, &want, &what);
        let out = stickslip(&["run", "--quiet", scenario, "--out", "r.json"], dir.path());
        assert_eq!(out.code, Some(0), "{what}: {}", out.stderr);
        let file = std::fs::read_to_string(dir.path().join("r.json")).unwrap();
        assert_same_report(&file, &want, &what);
        assert!(file.ends_with("}\n"));
    }
}

// Item 17: `--trajectory` changed stats.rhs_evaluations (DOP853 completed
// the dense output of screened steps for the observer and counted it:
// 82,640 against 82,631 on 100 compliant cycles). Watched or not, the
// report must be the same bytes but for wall_time_s.
#[test]
fn watching_the_trajectory_changes_no_figure() {
    let dir = tempfile::tempdir().unwrap();
    for (what, s) in every_way(30) {
        let path = write_scenario(dir.path(), &s);
        let scenario = path.to_str().unwrap();
        let plain = stickslip(&["run", "--quiet", scenario], dir.path());
        assert_eq!(plain.code, Some(0), "{what}: {}", plain.stderr);
        let watched = stickslip(
            &["run", "--quiet", scenario, "--trajectory", "t.csv"],
            dir.path(),
        );
        assert_eq!(watched.code, Some(0), "{what}: {}", watched.stderr);
        assert_same_report(&watched.stdout, &plain.stdout, &what);
    }
}

// Item 17: a trajectory window, an events file or a thinned report
// change none of the fields they keep.
#[test]
fn thinning_changes_no_kept_figure() {
    let dir = tempfile::tempdir().unwrap();
    for (what, s) in every_way(30) {
        let path = write_scenario(dir.path(), &s);
        let scenario = path.to_str().unwrap();
        let plain = stickslip(&["run", "--quiet", scenario], dir.path());
        assert_eq!(plain.code, Some(0), "{what}: {}", plain.stderr);
        let ways: [&[&str]; 3] = [
            &[
                "--trajectory",
                "t.csv",
                "--from",
                "3",
                "--to",
                "20",
                "--every",
                "4",
            ],
            &[
                "--events-file",
                "e.ndjson",
                "--events",
                "transitions",
                "--cycles",
                "summary",
            ],
            &["--events", "none", "--cycles", "summary"],
        ];
        for extra in ways {
            let mut args = vec!["run", "--quiet", scenario];
            args.extend_from_slice(extra);
            let thinned = stickslip(&args, dir.path());
            assert_eq!(
                thinned.code,
                Some(0),
                "{what} {extra:?}: {}",
                thinned.stderr
            );
            assert_eq!(
                kept_fields(&thinned.stdout),
                kept_fields(&plain.stdout),
                "{what} {extra:?}"
            );
        }
    }
}

/// A report's figures as bits: everything but `wall_time_s` and what
/// thinning removes.
fn figures(r: &stickslip::Report) -> Value {
    let mut v = serde_json::to_value(r).unwrap();
    let o = v.as_object_mut().unwrap();
    o["stats"].as_object_mut().unwrap().remove("wall_time_s");
    for key in ["cycles", "events", "thinned"] {
        o.remove(key);
    }
    v
}

proptest! {
    #![proptest_config(common::cases(48))]

    // Item 17, generalised: on varied devices, drives and ways to run,
    // a trajectory (all of it or a window) and thinning change no figure.
    #[test]
    fn observing_changes_no_figure_on_any_device(
        way in 0usize..10,
        amplitude in 40.0f64..200.0,
        frequency in 300.0f64..3000.0,
        rise in prop_oneof![Just(0.0), 0.01f64..0.5],
        m1 in 1e-3f64..8e-3,
        every in 1u64..4,
    ) {
        let (_, mut s) = every_way(4).swap_remove(way);
        s.drive.amplitude = amplitude;
        s.drive.frequency = frequency;
        s.drive.rise_fraction = rise;
        s.masses.m1 = m1;
        let plain = stickslip::run(&s).unwrap();
        let (traced, _) = stickslip::run_with_trajectory(&s).unwrap();
        prop_assert_eq!(figures(&traced), figures(&plain));
        prop_assert_eq!(&traced.cycles, &plain.cycles);
        prop_assert_eq!(&traced.events, &plain.events);
        let window = stickslip::report::Window { from: 1, to: 4, every };
        let mut writer = stickslip::report::TrajectoryWriter::new(std::io::sink(), window).unwrap();
        let keep = stickslip::report::Keep {
            cycles: stickslip::report::CyclesKept::Summary,
            events: stickslip::report::EventsKept::Transitions,
        };
        let thinned = stickslip::run_kept(&s, keep, &mut writer).unwrap();
        prop_assert_eq!(figures(&thinned), figures(&plain));
    }
}

// Items 10, 11: what thinning keeps, and that the report says what it
// left out; the events file holds exactly the kept events.
#[test]
fn a_thinned_report_says_what_it_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(ModelKind::Rigid, EngineKind::Adaptive, Method::Auto, 20);
    let full = stickslip::run(&s).unwrap();
    let path = write_scenario(dir.path(), &s);
    let scenario = path.to_str().unwrap();
    let impulses = full
        .events
        .iter()
        .filter(|e| e.kind == stickslip::vocabulary::EventKind::Impulse)
        .count() as u64;
    // Table 1 forward: an impulse at each edge, then slips that end in stick.
    assert_eq!(impulses, 20);
    let out = stickslip(
        &[
            "run",
            "--quiet",
            scenario,
            "--events",
            "transitions",
            "--cycles",
            "summary",
        ],
        dir.path(),
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let r: Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(r["cycles"], Value::Array(vec![]));
    let events = r["events"].as_array().unwrap();
    assert_eq!(events.len() as u64, full.stats.events - impulses);
    assert!(events.iter().all(|e| e["kind"] != "impulse"));
    let thinned = &r["thinned"];
    assert_eq!(thinned["cycles"], "summary");
    assert_eq!(thinned["cycles_left_out"], 20);
    assert_eq!(thinned["events"], "transitions");
    assert_eq!(thinned["events_left_out"], impulses);
    assert_eq!(thinned["events_file"], Value::Null);
    assert_eq!(r["stats"]["events"], full.stats.events);

    for (name, lines_of) in [("e.csv", 1usize), ("e.ndjson", 0)] {
        let out = stickslip(
            &["run", "--quiet", scenario, "--events-file", name],
            dir.path(),
        );
        assert_eq!(out.code, Some(0), "{}", out.stderr);
        let r: Value = serde_json::from_str(&out.stdout).unwrap();
        assert_eq!(r["events"], Value::Array(vec![]));
        assert_eq!(r["thinned"]["events_file"], name);
        assert_eq!(r["thinned"]["events_left_out"], 0);
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), full.events.len() + lines_of, "{name}");
        // Both formats read back to the report's events, bit for bit.
        for (line, e) in lines[lines_of..].iter().zip(&full.events) {
            let t: f64 = if lines_of == 1 {
                line.split(',').next().unwrap().parse().unwrap()
            } else {
                serde_json::from_str::<stickslip::vocabulary::Event>(line)
                    .unwrap()
                    .t
            };
            assert_eq!(t.to_bits(), e.t.to_bits(), "{name}: {line}");
        }
    }
}

/// A scenario that fails after it starts (the step budget runs out), so a
/// check that comes first is seen by its exit code (2, not 1).
fn failing_scenario(dir: &Path) -> PathBuf {
    let mut s = Scenario::table1();
    s.solver.max_steps = 5;
    write_scenario(dir, &s)
}

fn assert_refused(out: &Output, option: &str, path: &str) {
    assert_eq!(out.code, Some(2), "{option} {path}: {}", out.stderr);
    assert!(out.stdout.is_empty(), "{:?}", out.stdout);
    assert!(
        out.stderr.contains(option) && out.stderr.contains(path),
        "{option} {path}: {:?}",
        out.stderr
    );
    assert!(!out.stderr.contains("too many steps"), "{:?}", out.stderr);
}

// Item 12: output paths are checked before the simulation starts (they
// were found wrong only after it, exit 1, or the scenario was overwritten).
#[test]
fn output_paths_are_checked_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let path = failing_scenario(dir.path());
    let before = std::fs::read_to_string(&path).unwrap();
    let scenario = path.to_str().unwrap();
    let cases: [(&[&str], &str, &str); 7] = [
        (&["--out", "missing/r.json"], "--out", "missing/r.json"),
        (
            &["--trajectory", "missing/t.csv"],
            "--trajectory",
            "missing/t.csv",
        ),
        (
            &["--events-file", "missing/e.csv"],
            "--events-file",
            "missing/e.csv",
        ),
        (&["--out", scenario], "--out", scenario),
        (
            &["--trajectory", "scenario.json"],
            "--trajectory",
            "scenario.json",
        ),
        (
            &["--out", "x.json", "--trajectory", "./x.json"],
            "--trajectory",
            "x.json",
        ),
        (
            &["--out", "x.json", "--events-file", "e.txt"],
            "--events-file",
            "e.txt",
        ),
    ];
    for (extra, option, path) in cases {
        let mut args = vec!["run", scenario];
        args.extend_from_slice(extra);
        assert_refused(&stickslip(&args, dir.path()), option, path);
    }
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "files left behind: {names:?}");
    // A hard link to the scenario is the scenario.
    std::fs::hard_link(&path, dir.path().join("link.json")).unwrap();
    let out = stickslip(&["run", scenario, "--out", "link.json"], dir.path());
    assert_refused(&out, "--out", "link.json");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
}

// Item 12: a directory that cannot be written is refused before the work.
#[cfg(unix)]
#[test]
fn an_unwritable_directory_is_refused_before_the_work() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let path = failing_scenario(dir.path());
    let locked = dir.path().join("locked");
    std::fs::create_dir(&locked).unwrap();
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o555)).unwrap();
    // Root writes anywhere: then there is nothing to refuse.
    if std::fs::write(locked.join("probe"), "").is_ok() {
        return;
    }
    let out = stickslip(
        &["run", path.to_str().unwrap(), "--out", "locked/r.json"],
        dir.path(),
    );
    assert_refused(&out, "--out", "locked/r.json");
}

// The trajectory window needs a trajectory, and must hold a cycle.
#[test]
fn a_bad_trajectory_window_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["--from", "2"], "--from"),
        (&["--trajectory", "t.csv", "--every", "0"], "--every"),
        (
            &["--trajectory", "t.csv", "--from", "5", "--to", "5"],
            "--from",
        ),
        (&["--trajectory", "t.csv", "--to", "11"], "--to"),
        (&["--trajectory", "t.csv", "--from", "10"], "--from"),
    ];
    for (extra, option) in cases {
        let mut args = vec!["run"];
        args.extend_from_slice(extra);
        let out = stickslip(&args, dir.path());
        assert_eq!(out.code, Some(2), "{extra:?}: {}", out.stderr);
        assert!(out.stderr.contains(option), "{extra:?}: {:?}", out.stderr);
    }
}

/// Peak resident set of `stickslip ARGS`, bytes (from `wait4`).
#[cfg(target_os = "linux")]
fn peak_rss(args: &[&str], dir: &Path) -> u64 {
    // Reaped by wait4 below, for the child's own rusage.
    #[allow(clippy::zombie_processes)]
    let child = Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the stickslip binary starts");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid out-parameter; the child is ours
    // and not yet reaped (std's `Child` is never waited on).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let got = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(got, pid, "wait4 failed");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{args:?} failed"
    );
    // Linux reports ru_maxrss in KiB.
    usage.ru_maxrss as u64 * 1024
}

// Items 10, 11: peak memory does not depend on the run's length. The
// in-memory report took 1.7 kB a rigid cycle (with --out twice that), and
// the trajectory 27 kB more: 90,000 cycles more were 150 MB more, and
// 2,700 cycles with a trajectory 73 MB. Streamed, only buffers of 64 KiB
// are held; 8 MiB allows for allocator and page noise.
#[cfg(target_os = "linux")]
#[test]
fn peak_memory_does_not_grow_with_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let margin = 8 << 20;
    let exact = |cycles: &str| {
        let set = format!("drive.cycles={cycles}");
        let args = [
            "run",
            "--set",
            "solver.engine=exact",
            "--set",
            &set,
            "--out",
            "r.json",
        ];
        peak_rss(&args, dir.path())
    };
    let (short, long) = (exact("10000"), exact("100000"));
    assert!(
        long < short + margin,
        "report: {short} B at 1e4 cycles, {long} B at 1e5"
    );
    let traj = |cycles: &str| {
        let set = format!("drive.cycles={cycles}");
        let args = [
            "run",
            "--set",
            &set,
            "--out",
            "r.json",
            "--trajectory",
            "t.csv",
        ];
        peak_rss(&args, dir.path())
    };
    let (short, long) = (traj("300"), traj("3000"));
    assert!(
        long < short + margin,
        "trajectory: {short} B at 300 cycles, {long} B at 3000"
    );
}

// `--out /dev/stdout` with stdout a pipe (as in `stickslip run --out
// /dev/stdout | gzip`): the link leads to `pipe:[N]`, which only the kernel
// resolves; it was refused as "cannot write there". The report written in
// place must be the one stdout gets without --out.
#[cfg(target_os = "linux")]
#[test]
fn out_to_dev_stdout_on_a_pipe_writes_the_report_there() {
    let dir = tempfile::tempdir().unwrap();
    let piped = stickslip(&["run", "--quiet", "--out", "/dev/stdout"], dir.path());
    assert_eq!(piped.code, Some(0), "{}", piped.stderr);
    let plain = stickslip(&["run", "--quiet"], dir.path());
    assert_eq!(
        without_wall_time(&piped.stdout),
        without_wall_time(&plain.stdout)
    );
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(names.is_empty(), "left behind: {names:?}");
}
