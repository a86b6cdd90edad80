//! `stickslip check`: every invariant holds on the fixtures and on random
//! devices; each fails, by name, on a run's outputs corrupted in the way it
//! guards against; the command's exit codes and its one line per invariant.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use proptest::prelude::*;
use stickslip::Scenario;
use stickslip::verify::check::{CheckReport, Invariant, Status, check, check_outputs};
use stickslip::vocabulary::Mode;

fn scenario(path: Option<&Path>, set: &[&str]) -> Scenario {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    stickslip::scenario::load(path, &set).expect("a valid scenario")
}

fn failures(c: &CheckReport) -> Vec<String> {
    c.lines
        .iter()
        .filter(|l| l.status == Status::Fail)
        .map(|l| format!("{:?}", l))
        .collect()
}

fn line(c: &CheckReport, inv: Invariant) -> &stickslip::verify::check::Line {
    c.lines
        .iter()
        .find(|l| l.invariant == inv)
        .expect("the line")
}

/// The line of `inv` when the default scenario with `set` is checked,
/// asserting that it holds (`Ok`), with the failures shown where not.
fn holding(set: &[&str], inv: Invariant) -> stickslip::verify::check::Line {
    let c = check(&scenario(None, set)).unwrap();
    let l = line(&c, inv).clone();
    assert_eq!(l.status, Status::Ok, "{set:?}: {:#?}", failures(&c));
    l
}

fn status(c: &CheckReport, inv: Invariant) -> Status {
    c.line(inv).expect("the invariant has a line").status
}

#[test]
fn every_fixture_passes_on_both_models_and_engines() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    for file in &files {
        for set in [
            &["drive.cycles=5"][..],
            &["drive.cycles=5", "model=compliant"],
            &["drive.cycles=5", "solver.engine=exact"],
        ] {
            let c = check(&scenario(Some(file), set)).expect("the fixture runs");
            assert!(c.holds(), "{} {set:?}: {:#?}", file.display(), failures(&c));
            // Nothing a fixture has is out of reach of the checks but what the
            // compliant model cannot have (a rigid constraint, a closed-form energy).
            for l in &c.lines {
                if l.status == Status::Skipped {
                    assert!(
                        l.note.starts_with("compliant model"),
                        "{} {set:?}: {l:?}",
                        file.display()
                    );
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(common::cases(12))]

    /// Random devices without supports (so that every invariant applies),
    /// either model, a few cycles.
    #[test]
    fn random_devices_pass(
        compliant in any::<bool>(),
        m1 in 1e-3f64..2e-2,
        m2 in 1e-3f64..2e-2,
        amplitude in 30.0f64..150.0,
        mu in 0.1f64..0.5,
        frequency in 200.0f64..2000.0,
        rise in prop_oneof![Just(0.0), 0.01f64..0.2],
        backward in any::<bool>(),
    ) {
        let model = if compliant { "compliant" } else { "rigid" };
        let direction = if backward { "backward" } else { "forward" };
        let set = [
            format!("model={model}"),
            format!("masses.m1={m1}"),
            format!("masses.m2={m2}"),
            format!("drive.amplitude={amplitude}"),
            format!("friction.mu_static={mu}"),
            format!("friction.mu_kinetic={mu}"),
            format!("drive.frequency={frequency}"),
            format!("drive.rise_fraction={rise}"),
            format!("drive.direction={direction}"),
            "drive.cycles=3".to_string(),
        ];
        let s = stickslip::scenario::load(None, &set).expect("a valid scenario");
        // A device outside the engines' domain is refused, not checked.
        let Ok(c) = check(&s) else { return Ok(()) };
        prop_assert!(c.holds(), "{set:?}: {:#?}", failures(&c));
    }

    /// Devices with supports, an incline and a load: the balances are taken
    /// along the model's flow over whole steps and hold; the mirror is
    /// skipped, saying why; the rest holds.
    #[test]
    fn random_devices_with_supports_pass(
        compliant in any::<bool>(),
        k1 in 1.0f64..1e3,
        c3 in 1e-3f64..0.5,
        k3 in prop_oneof![Just(0.0), 1.0f64..1e3],
        c1 in prop_oneof![Just(0.0), 1e-3f64..0.5],
        elastic in any::<bool>(),
        incline in 0.01f64..0.3,
        load in -0.005f64..-1e-4,
    ) {
        let model = if compliant { "compliant" } else { "rigid" };
        let form = if elastic { "elastic" } else { "relative" };
        let set = [
            format!("model={model}"),
            format!("supports.k1={k1}"),
            format!("supports.c3={c3}"),
            format!("supports.k3={k3}"),
            format!("supports.c1={c1}"),
            format!("piezo.damping_form={form}"),
            format!("environment.incline={incline}"),
            format!("environment.load={load}"),
            "drive.cycles=3".to_string(),
        ];
        let s = stickslip::scenario::load(None, &set).expect("a valid scenario");
        let Ok(c) = check(&s) else { return Ok(()) };
        prop_assert!(c.holds(), "{set:?}: {:#?}", failures(&c));
        for inv in [Invariant::Momentum, Invariant::Energy] {
            prop_assert_eq!(status(&c, inv), Status::Ok);
            prop_assert!(line(&c, inv).items > 0, "{inv:?} checked nothing");
        }
        prop_assert_eq!(status(&c, Invariant::Mirror), Status::Skipped);
    }
}

/// A 5-cycle Table 1 run and its trajectory.
fn table1_run() -> (Scenario, stickslip::Report, stickslip::Trajectory) {
    run_of(&["drive.cycles=5"])
}

fn run_of(set: &[&str]) -> (Scenario, stickslip::Report, stickslip::Trajectory) {
    let s = scenario(None, set);
    let (r, t) = stickslip::run_with_trajectory(&s).unwrap();
    (s, r, t)
}

/// The index of a row of `mode` whose neighbours are of the same mode at
/// other times: inside a segment, away from its events.
fn interior_row(t: &stickslip::Trajectory, mode: Mode) -> usize {
    (1..t.rows.len() - 1)
        .find(|&i| {
            let (a, r, b) = (&t.rows[i - 1], &t.rows[i], &t.rows[i + 1]);
            r.mode == mode && a.mode == mode && b.mode == mode && a.t < r.t && r.t < b.t
        })
        .expect("such a row")
}

/// The index of the fastest (`|v1|`) row of `mode` that ends a whole
/// step (four equal quarters since the step's start) and starts the next.
fn step_end_row(t: &stickslip::Trajectory, mode: Mode) -> usize {
    (4..t.rows.len() - 1)
        .filter(|&i| {
            let w = &t.rows[i - 4..=i + 1];
            let q = w[1].t - w[0].t;
            w.iter().all(|r| r.mode == mode)
                && w.windows(2)
                    .take(4)
                    .all(|p| (p[1].t - p[0].t - q).abs() < 1e-9 * q)
                && w[5].t > w[4].t
        })
        .max_by(|&a, &b| {
            t.rows[a]
                .state
                .v1
                .abs()
                .total_cmp(&t.rows[b].state.v1.abs())
        })
        .expect("such a row")
}

#[test]
fn a_stick_whose_slider_moves_fails_stick_position() {
    let (s, r, mut t) = table1_run();
    assert!(check_outputs(&s, &r, &t).holds());
    let i = interior_row(&t, Mode::Stick);
    // 1e-15 m: a femtometre, 10^5 times the rounding of x2 (~2e-22 m here).
    t.rows[i].state.x2 += 1e-15;
    t.rows[i].state.x1 += 1e-15;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::StickPosition), Status::Fail, "{c:#?}");
}

#[test]
fn a_reversed_slip_fails_slip_sign() {
    let (s, r, mut t) = table1_run();
    let i = interior_row(&t, Mode::SlipForward);
    let row = &mut t.rows[i];
    assert!(row.state.v2 > 0.0);
    // v2 of the wrong sign, and v1 with it so that the rigid constraint
    // v2 - v1 = xp' still holds: only the sign is wrong.
    row.state.v2 = -row.state.v2;
    row.state.v1 -= 2.0 * -row.state.v2;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::SlipSign), Status::Fail, "{c:#?}");
    assert_eq!(status(&c, Invariant::RigidVelocity), Status::Ok, "{c:#?}");
}

#[test]
fn events_out_of_order_fail_event_order() {
    let (s, mut r, t) = table1_run();
    r.events.swap(3, 4);
    let c = check_outputs(&s, &r, &t);
    let line = c.line(Invariant::EventOrder).unwrap();
    assert_eq!(line.status, Status::Fail, "{line:?}");
    // Swapping two neighbours breaks the order once.
    assert_eq!(line.residual, 1.0);
}

#[test]
fn a_point_off_the_rigid_constraint_fails_rigid_position() {
    let (s, r, mut t) = table1_run();
    let i = interior_row(&t, Mode::SlipForward);
    // 1e-18 m, against a rounding bound of ~2e-20 m at these positions.
    t.rows[i].state.x1 += 1e-18;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::RigidPosition), Status::Fail, "{c:#?}");
}

#[test]
fn a_momentum_jump_inside_a_slip_fails_momentum() {
    let (s, r, mut t) = table1_run();
    let i = interior_row(&t, Mode::SlipForward);
    // Both velocities up by 1e-12 m/s: v2 - v1 unchanged, momentum up by M 1e-12.
    t.rows[i].state.v1 += 1e-10;
    t.rows[i].state.v2 += 1e-10;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::Momentum), Status::Fail, "{c:#?}");
    assert_eq!(status(&c, Invariant::RigidVelocity), Status::Ok, "{c:#?}");
}

/// Compliant: `m1`'s speed at a step's end up by 1e-7 m/s moves the
/// energy by `m1 v1 1e-7` at the step's end and back at the next step's
/// start: 2 m1 |v1| 1e-7 = 2.3e-10 J at the fastest step end (m1 = 3.14
/// g, |v1| = 0.37 m/s), against the cycle's `rtol` bound of 2.6e-11 J
/// (docs/check.md). The row is still a slip (`slip_sign` holds).
#[test]
fn a_compliant_energy_error_fails_energy() {
    let (s, r, mut t) = run_of(&["model=compliant", "drive.cycles=3"]);
    let i = step_end_row(&t, Mode::SlipForward);
    t.rows[i].state.v1 += 1e-7;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::Energy), Status::Fail, "{c:#?}");
    assert_eq!(status(&c, Invariant::SlipSign), Status::Ok, "{c:#?}");
}

/// Rigid with a support spring and damper: both velocities up by 1e-10
/// m/s at a step's end (the constraint kept) moves the momentum by `M
/// 1e-10` there and back at the next step's start, 1.5e-12 N s, against
/// the cycle's `rtol` bound of 1.5e-13 N s (docs/check.md).
#[test]
fn a_momentum_error_with_supports_fails_momentum() {
    let (s, r, mut t) = run_of(&["supports.k3=500", "supports.c1=0.2", "drive.cycles=3"]);
    let i = step_end_row(&t, Mode::SlipForward);
    t.rows[i].state.v1 += 1e-10;
    t.rows[i].state.v2 += 1e-10;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::Momentum), Status::Fail, "{c:#?}");
    assert_eq!(status(&c, Invariant::RigidVelocity), Status::Ok, "{c:#?}");
}

// ---- the command ----

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn code(out: &Output) -> i32 {
    out.status.code().expect("an exit code")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const NAMES: [&str; 14] = [
    "event_order",
    "events_rows",
    "rigid_position",
    "rigid_velocity",
    "stick_velocity",
    "stick_position",
    "stick_force",
    "slip_sign",
    "momentum",
    "energy",
    "engines_events",
    "engines_steps",
    "mirror",
    "",
];

#[test]
fn cli_prints_one_line_per_invariant_and_exits_0() {
    let out = stickslip(&["check", "--set", "drive.cycles=3"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), NAMES.len() - 1, "{stdout}");
    for (line, name) in lines.iter().zip(NAMES) {
        assert!(line.starts_with(name), "{line}");
        assert!(line.ends_with("  ok"), "{line}");
        assert!(line.contains("(bound "), "{line}");
    }
}

#[test]
fn cli_checks_given_outputs_and_exits_1_on_a_violation() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r.json");
    let traj = dir.path().join("t.csv");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=3",
        "--quiet",
        "--out",
        report.to_str().unwrap(),
        "--trajectory",
        traj.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    let args = |t: &Path| {
        vec![
            "check".to_string(),
            "--set".to_string(),
            "drive.cycles=3".to_string(),
            "--report".to_string(),
            report.to_str().unwrap().to_string(),
            "--trajectory".to_string(),
            t.to_str().unwrap().to_string(),
        ]
    };
    let run = |a: Vec<String>| stickslip(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let out = run(args(&traj));
    assert_eq!(code(&out), 0, "{}{}", text(&out.stdout), text(&out.stderr));
    // Without a run there are no engine or mirror lines: 10 of the 13.
    assert_eq!(
        text(&out.stdout).lines().count(),
        10,
        "{}",
        text(&out.stdout)
    );
    // The file with one slip row's v2 negated.
    let csv = std::fs::read_to_string(&traj).unwrap();
    let mut rows: Vec<String> = csv.lines().map(str::to_string).collect();
    let i = (2..rows.len() - 1)
        .find(|&i| {
            [i - 1, i, i + 1]
                .iter()
                .all(|&k| rows[k].ends_with(",slip_forward"))
        })
        .unwrap();
    let mut fields: Vec<String> = rows[i].split(',').map(str::to_string).collect();
    fields[7] = format!("-{}", fields[7]);
    rows[i] = fields.join(",");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, rows.join("\n") + "\n").unwrap();
    let out = run(args(&bad));
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let line = stdout.lines().find(|l| l.starts_with("slip_sign")).unwrap();
    assert!(line.contains("FAIL"), "{stdout}");
    assert!(
        text(&out.stderr).contains("slip_sign"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn cli_bad_input_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.json");
    let out = stickslip(&["check", missing.to_str().unwrap()]);
    assert_eq!(code(&out), 2);
    assert!(
        text(&out.stderr).contains("missing.json"),
        "{}",
        text(&out.stderr)
    );
    // A report that is a report, a trajectory that is not a trajectory.
    let report = dir.path().join("r.json");
    let out = stickslip(&[
        "run",
        "--set",
        "drive.cycles=1",
        "--quiet",
        "--out",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0);
    let not_csv = dir.path().join("notes.csv");
    std::fs::write(&not_csv, "hello\n").unwrap();
    let out = stickslip(&[
        "check",
        "--report",
        report.to_str().unwrap(),
        "--trajectory",
        not_csv.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 2);
    let err = text(&out.stderr);
    assert!(err.contains("notes.csv") && err.contains("header"), "{err}");
    // --report alone is a usage error.
    let out = stickslip(&["check", "--report", report.to_str().unwrap()]);
    assert_eq!(code(&out), 2);
    // A bad --set.
    let out = stickslip(&["check", "--set", "drive.cycles=-1"]);
    assert_eq!(code(&out), 2);
}

#[test]
fn cli_checks_a_thinned_trajectory_across_its_gaps() {
    // Cycles 3, 7, 11, ... only: the pairs and stick segments across a gap
    // (with events inside) are not compared.
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r.json");
    let traj = dir.path().join("t.csv");
    for model in ["rigid", "compliant"] {
        let model = format!("model={model}");
        let common = ["--set", "drive.cycles=12", "--set", model.as_str()];
        let mut run = vec!["run", "--quiet", "--from", "3", "--every", "4"];
        run.extend(common);
        run.extend([
            "--out",
            report.to_str().unwrap(),
            "--trajectory",
            traj.to_str().unwrap(),
        ]);
        assert_eq!(code(&stickslip(&run)), 0);
        let mut args = vec!["check"];
        args.extend(common);
        args.extend([
            "--report",
            report.to_str().unwrap(),
            "--trajectory",
            traj.to_str().unwrap(),
        ]);
        let out = stickslip(&args);
        assert_eq!(code(&out), 0, "{model}: {}", text(&out.stdout));
    }
}

/// `check` holds the whole dense trajectory, so it caps it: compliant
/// Table 1 records some 4,400 rows a cycle, so 2,000 cycles (8.8e6 rows,
/// 700 MB) pass `MAX_ROWS` (2e6) near cycle 450; the run is refused there,
/// naming the cycles that fit, instead of growing without bound.
#[test]
fn a_run_too_long_to_hold_is_refused_naming_the_cycles_that_fit() {
    use stickslip::verify::check::{CheckError, MAX_ROWS};
    let s = scenario(None, &["model=compliant", "drive.cycles=2000"]);
    match check(&s) {
        Err(CheckError::TooLong { cycle, .. }) => {
            assert!((100..2000).contains(&cycle), "cap reached in cycle {cycle}");
            let fits = scenario(None, &["model=compliant", &format!("drive.cycles={cycle}")]);
            let (_, t) = stickslip::run_with_trajectory(&fits).unwrap();
            assert!(t.rows.len() <= MAX_ROWS, "{} rows", t.rows.len());
        }
        other => panic!("expected TooLong, got {other:?}"),
    }
    let out = stickslip(&[
        "check",
        "--set",
        "model=compliant",
        "--set",
        "drive.cycles=2000",
    ]);
    assert_eq!(code(&out), 1);
    assert!(
        text(&out.stderr).contains("--set drive.cycles="),
        "{}",
        text(&out.stderr)
    );
}

/// An empty trajectory, or a report with an event taken out or moved, once
/// passed every line: nothing tied the report's events to the rows.
#[test]
fn an_empty_trajectory_and_a_report_missing_an_event_fail_events_rows() {
    use stickslip::vocabulary::EventKind;
    let (s, r, t) = table1_run();
    assert_eq!(
        status(&check_outputs(&s, &r, &t), Invariant::EventsRows),
        Status::Ok
    );

    let empty = stickslip::Trajectory::default();
    let c = check_outputs(&s, &r, &empty);
    assert_eq!(status(&c, Invariant::EventsRows), Status::Fail, "{c:#?}");

    let transition = r
        .events
        .iter()
        .position(|e| e.kind != EventKind::Impulse)
        .unwrap();
    let mut missing = r.clone();
    missing.events.remove(transition);
    let c = check_outputs(&s, &missing, &t);
    assert_eq!(status(&c, Invariant::EventsRows), Status::Fail, "{c:#?}");

    // Moved by 1e-6 s: a thousandth of the period, far beyond 4 ulp of t.
    let mut moved = r.clone();
    moved.events[transition].t += 1e-6;
    let c = check_outputs(&s, &moved, &t);
    assert_eq!(status(&c, Invariant::EventsRows), Status::Fail, "{c:#?}");
}

/// Outputs of another run than the scenario's (here 20 cycles against the
/// default 10) are bad input, not physics failures.
#[test]
fn cli_outputs_of_another_run_exit_2_saying_so() {
    let dir = tempfile::tempdir().unwrap();
    let (r, t) = (dir.path().join("r.json"), dir.path().join("t.csv"));
    let (r, t) = (r.to_str().unwrap(), t.to_str().unwrap());
    let run = stickslip(&[
        "run",
        "--quiet",
        "--set",
        "drive.cycles=20",
        "--out",
        r,
        "--trajectory",
        t,
    ]);
    assert_eq!(code(&run), 0);
    let out = stickslip(&["check", "--report", r, "--trajectory", t]);
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("another run"),
        "{}",
        text(&out.stderr)
    );
    let out = stickslip(&[
        "check",
        "--set",
        "drive.cycles=20",
        "--report",
        r,
        "--trajectory",
        t,
    ]);
    assert_eq!(code(&out), 0, "{}", text(&out.stdout));
}

/// The exact engine's run of an endpoints scenario uses its own location:
/// the engines' agreement is checked, not skipped.
#[test]
fn an_endpoints_scenario_still_checks_the_engines() {
    let s = scenario(None, &["drive.cycles=5", "solver.events=endpoints"]);
    let c = check(&s).unwrap();
    assert_eq!(status(&c, Invariant::EnginesEvents), Status::Ok, "{c:#?}");
}

/// On a 0.298 rad incline the weight's pull, `M g sin = 0.2937 M g`, is
/// more than static friction holds, `mu_s M g cos = 0.2867 M g` (Table 1's
/// `mu_s` 0.3), so the state given at rest slips at t = 0: that first
/// stick row was never held by friction, and its force is not checked
/// against `Fs` (a fresh soak seed found `stick_force` failing there).
#[test]
fn a_device_that_slips_from_its_initial_state_passes() {
    let s = scenario(
        None,
        &[
            "supports.k1=1.0",
            "supports.c3=0.001",
            "environment.incline=0.298303318674003",
            "environment.load=-0.0001",
            "drive.cycles=3",
        ],
    );
    let c = check(&s).unwrap();
    assert!(c.holds(), "{:#?}", failures(&c));
    assert_eq!(status(&c, Invariant::StickForce), Status::Ok);
}

/// At the end of a 4 ms ramp `xp''` times the 2 u |t| rounding of the
/// row's local time moves `xp'` by more than the closed form's own
/// rounding: the momentum across the next breakpoint, where the slip takes
/// `xp'` from the new piece, was 2.6 times over a bound without that term
/// (a fresh soak seed's case, shrunk).
#[test]
fn the_momentum_across_a_breakpoint_after_a_long_ramp_holds() {
    let s = scenario(
        None,
        &[
            "masses.m1=0.01903999918086444",
            "masses.m2=0.001",
            "drive.amplitude=120.34244162946044",
            "friction.mu_static=0.1",
            "friction.mu_kinetic=0.1",
            "drive.frequency=200.0",
            "drive.rise_fraction=0.1817254623639391",
            "drive.cycles=3",
        ],
    );
    let c = check(&s).unwrap();
    assert_eq!(
        status(&c, Invariant::Momentum),
        Status::Ok,
        "{:#?}",
        failures(&c)
    );
    assert_eq!(
        status(&c, Invariant::Energy),
        Status::Ok,
        "{:#?}",
        failures(&c)
    );
}

/// A step that ends on the corner after a fast edge: the engine's local
/// time there is the piece's length, the row's `t1 - t0` differs from it by
/// the breakpoints' own rounding (up to 7u|t| in all), and `xp'` times that
/// was 1.1 times over a `rigid_position` bound of 2u|t||xp'| (a fresh soak
/// seed's case, shrunk).
#[test]
fn a_row_on_the_corner_after_a_fast_edge_keeps_the_rigid_constraint() {
    let s = scenario(
        None,
        &[
            "masses.m1=0.001",
            "masses.m2=0.001",
            "drive.amplitude=30.0",
            "friction.mu_static=0.1",
            "friction.mu_kinetic=0.1",
            "drive.frequency=976.4641964278044",
            "drive.rise_fraction=0.017204286193756087",
            "drive.cycles=3",
        ],
    );
    let c = check(&s).unwrap();
    assert!(c.holds(), "{:#?}", failures(&c));
}

/// Rows that are not a step's ends and quarter points (another
/// simulator's, or times nudged by 0, 1 or 2 1e-9 of their gap, in turn)
/// have no whole steps:
/// the balances along the flow say so, skipped, where they claimed 10
/// cycles checked with a residual of 0 (a new user's trial).
#[test]
fn rows_without_whole_steps_skip_the_balances_along_the_flow() {
    let (s, r, mut t) = run_of(&["model=compliant", "supports.k1=500", "supports.c3=0.2"]);
    let before = check_outputs(&s, &r, &t);
    assert_eq!(status(&before, Invariant::Energy), Status::Ok);
    for i in 0..t.rows.len() - 1 {
        let (now, next) = (t.rows[i].t, t.rows[i + 1].t);
        if next > now && (i == 0 || t.rows[i - 1].t < now) {
            t.rows[i].t = now + (i % 3) as f64 * 1e-9 * (next - now);
        }
    }
    let c = check_outputs(&s, &r, &t);
    for inv in [Invariant::Momentum, Invariant::Energy] {
        assert_eq!(status(&c, inv), Status::Skipped, "{inv:?}: {c:#?}");
        assert!(line(&c, inv).note.contains("no whole steps"), "{c:#?}");
    }
}

/// Where not even the first cycle fits in the row cap (the exact engine's
/// compliant Table 1 at 0.1 Hz writes 25 million rows a cycle), the
/// refusal says so; it advised `--set drive.cycles=0`, itself refused (a
/// new user's trial, from Python).
#[test]
fn a_first_cycle_beyond_the_cap_is_refused_without_advising_zero_cycles() {
    let s = scenario(
        None,
        &[
            "model=compliant",
            "solver.engine=exact",
            "drive.frequency=0.1",
            "drive.cycles=1",
        ],
    );
    let msg = check(&s).expect_err("beyond the cap").to_string();
    assert!(msg.contains("inside the first cycle"), "{msg}");
    assert!(!msg.contains("drive.cycles=0"), "{msg}");
}

/// A compliant slip with supports that ends in its first exact sub-step,
/// right after an ideal jump: `v2` falls from 2.3e-3 m/s to zero in one
/// step, and the exact engine's Taylor propagator and guard polynomial round
/// relative to the step's start, not to the row's small values. The last
/// row's `v2` was 2.76e-17 m/s of the wrong sign, 4.6 times over a bound
/// without that term.
#[test]
fn an_exact_slip_ending_in_its_first_sub_step_keeps_its_sign() {
    let l = holding(
        &[
            "piezo.resistance=0",
            "supports.k1=1e4",
            "supports.c3=1",
            "model=compliant",
            "solver.engine=exact",
        ],
        Invariant::SlipSign,
    );
    assert!(l.residual > 0.0, "the case still reaches past zero: {l:?}");
}

/// A rigid slip with supports that spans 16 cycles at `rtol = 1e-13`: the
/// adaptive run's error at its end is every step's since the slip began,
/// not only its last cycle's (1.7e-13 s against a one-cycle bound of
/// 1.05e-13 s).
#[test]
fn a_slip_over_many_cycles_carries_its_errors_into_the_event_times() {
    let l = holding(
        &[
            "supports.k1=1",
            "supports.k3=1",
            "supports.c1=0.001",
            "environment.incline=-1.0",
            "environment.load=0.002",
            "solver.method=dop853",
            "solver.rtol=1e-13",
            "drive.rise_fraction=0.5",
            "drive.frequency=100",
            "drive.cycles=50",
            "masses.m1=0.001",
            "drive.amplitude=60",
        ],
        Invariant::EnginesEvents,
    );
    assert!(l.residual > 0.0, "the engines still differ: {l:?}");
}

/// An ideal jump under the Kelvin-Voigt damper (`damping_form = elastic`,
/// `resistance = 0`) is an impulse `cp * delta(xp)` that pushes the masses
/// apart (MODEL.md §5): the masses' energy changes there by its work, each
/// mass's momentum change times its mean velocity. The balance held the
/// state continuous at an instant and failed by the kinetic energy the
/// impulse gives (3.0e-5 J on Table 1's compliant device), with both engines.
#[test]
fn the_energy_across_an_elastic_ideal_jump_counts_the_impulses_work() {
    for engine in ["adaptive", "exact"] {
        let s = scenario(
            None,
            &[
                "model=compliant",
                "piezo.damping_form=elastic",
                "piezo.resistance=0",
                "drive.cycles=3",
                &format!("solver.engine={engine}"),
            ],
        );
        let c = check(&s).unwrap();
        let l = line(&c, Invariant::Energy);
        assert_eq!(l.status, Status::Ok, "{engine}: {:#?}", failures(&c));
        assert!(l.items >= 3, "{engine}: every cycle is balanced: {l:?}");
    }
}

/// The exact engine's stick ends at the root of its guard's polynomial,
/// rounded relative to the step's start as in a slip
/// (`propagator_rounding`): on a compliant device with supports and an
/// ideal drive the first stick's last row was 2.9e-16 N past the limit,
/// 3.0 times over a bound without that term.
#[test]
fn an_exact_stick_ends_within_the_polynomials_rounding_of_the_limit() {
    let l = holding(
        &[
            "model=compliant",
            "masses.m1=0.0013680258668036576",
            "masses.m2=0.007052570114790883",
            "drive.amplitude=78.31952332025043",
            "drive.frequency=1898.6941077700226",
            "drive.rise_fraction=0.36249693262251353",
            "drive.cycles=10",
            "solver.rtol=1.5931256932862215e-08",
            "solver.method=dopri5",
            "friction.mu_static=0.24814074751507798",
            "friction.mu_kinetic=0.24814074751507798",
            "supports.c3=0.0013512131267281824",
            "supports.k3=17.896359126079062",
            "supports.c1=0.011424795165308872",
            "piezo.resistance=0",
            "solver.engine=exact",
        ],
        Invariant::StickForce,
    );
    assert!(
        l.residual > 0.0,
        "the stick still ends past the limit: {l:?}"
    );
}

/// A slip's momentum at the quarters of its first step from rest: each row
/// is the step's start plus the update `h sum b_i(theta) k_i` with every
/// `k_i = G`, which rounds relative to `h |G|` (Tsit5's interpolant weights
/// cancel to `theta`), not to the row's small momentum. Without that term
/// a compliant device's first quarter was 1.85 times over (soak cases,
/// rigid 1.1 times).
#[test]
fn the_momentum_of_a_first_step_from_rest_keeps_its_update_rounding() {
    for set in [
        &[
            "model=compliant",
            "masses.m1=0.005986122932731052",
            "masses.m2=0.0014624292246651184",
            "drive.amplitude=48.64973453244082",
            "drive.frequency=49.02995568552535",
            "drive.rise_fraction=0.3356468483295683",
            "solver.rtol=3.840326315952181e-10",
            "solver.method=tsit5",
            "friction.mu_static=0.2968789569046567",
            "friction.mu_kinetic=0.2968789569046567",
            "environment.incline=0.296337848598334",
            "environment.load=0.0024269631819065236",
            "drive.cycles=2",
        ][..],
        &[
            "model=rigid",
            "masses.m1=0.011637159910874823",
            "masses.m2=0.0022139414254016224",
            "drive.amplitude=145.9984712423112",
            "drive.frequency=309.52600672213043",
            "drive.rise_fraction=0.29114788774443706",
            "solver.rtol=9.124769664514099e-09",
            "solver.method=tsit5",
            "friction.mu_static=0.28228356889020084",
            "friction.mu_kinetic=0.2655192198851497",
            "environment.incline=-0.34730199785090243",
            "environment.load=-0.00445741195653312",
            "drive.cycles=2",
        ],
    ] {
        let c = check(&scenario(None, set)).unwrap();
        assert_eq!(
            status(&c, Invariant::Momentum),
            Status::Ok,
            "{set:?}: {:#?}",
            failures(&c)
        );
    }
}

/// The rigid row after a drive impulse is formed from the row before it
/// (`v1+ = v2+ - (v2- - v1-) - dxp'`), so `v2 - v1` keeps the rounding of
/// the fast edge's velocities at the start of the slow one: 2.8 times over
/// (4.5 times over ten cycles) a bound of the row's own values (a soak
/// case: supports, ideal edges).
#[test]
fn the_rigid_velocity_after_an_impulse_keeps_the_rounding_of_the_jump() {
    holding(
        &[
            "model=rigid",
            "masses.m1=0.00391700184932492",
            "masses.m2=0.0012722726121760714",
            "drive.amplitude=113.75259420451445",
            "drive.frequency=940.5793985265947",
            "drive.rise_fraction=0.031242822615925488",
            "solver.rtol=3.5838903791015953e-07",
            "solver.method=tsit5",
            "friction.mu_static=0.28079702549513885",
            "friction.mu_kinetic=0.28079702549513885",
            "supports.k1=1638.100153215901",
            "supports.c3=0.012520604162900033",
            "supports.k3=4.3123854729195195",
            "environment.incline=0.35582828380398224",
            "environment.load=0.005179756791191162",
            "piezo.resistance=0",
            "drive.cycles=2",
        ],
        Invariant::RigidVelocity,
    );
}

/// Rigid, without supports: `x1`, `x2` of a slip row up by 1e-14 m (the
/// constraint kept, the velocities untouched) move the centre of mass,
/// whose work `G dx_cm` (G = 0.02 N on Table 1) the balance then misses
/// by 2.2e-16 J, against the pair's bound of 1.3e-17 J (the first slip's
/// second row, right after the edge: docs/check.md).
#[test]
fn a_position_error_inside_a_rigid_slip_fails_energy() {
    let (s, r, mut t) = table1_run();
    let i = interior_row(&t, Mode::SlipForward);
    t.rows[i].state.x1 += 1e-14;
    t.rows[i].state.x2 += 1e-14;
    let c = check_outputs(&s, &r, &t);
    assert_eq!(status(&c, Invariant::Energy), Status::Fail, "{c:#?}");
    assert_eq!(status(&c, Invariant::Momentum), Status::Ok, "{c:#?}");
}

/// A rigid slip's rows inside a step are the dense output of `q = M x_cm`,
/// whose coefficients round relative to the whole step (`h |p|`, `|G|
/// h^2`), not to the row: after an impulse at t = 0 (backward, `tau = 0`)
/// the slip's first step runs far past its reversal at 7.6 us, and Verner
/// 7's large dense weights left `x_cm` 1.1e-20 m off per quarter, the
/// energy 9.1e-22 J, 2400 times over a bound of the rows' own rounding
/// (3.8e-25 J). Both engines agree; the exact engine's rows close the
/// balance to 1e-27 J.
#[test]
fn a_rigid_slip_interpolated_far_inside_its_step_keeps_the_energy() {
    let l = holding(
        &[
            "model=rigid",
            "masses.m1=0.009092569412275917",
            "masses.m2=0.001456761043173849",
            "drive.amplitude=47.57712009414621",
            "drive.frequency=38.49393532851869",
            "drive.rise_fraction=0.0",
            "drive.direction=backward",
            "drive.cycles=10",
            "solver.rtol=1.610255646308137e-08",
            "solver.method=vern7",
            "friction.mu_static=0.3472284971564858",
            "friction.mu_kinetic=0.32597628907071974",
            "environment.incline=0.3832969327353567",
            "environment.load=0.00924402250361636",
            "piezo.resistance=0",
        ],
        Invariant::Energy,
    );
    assert!(l.residual > 0.0, "the balance is still checked: {l:?}");
}

/// A rigid device on an incline whose drive ends each cycle in a stick:
/// the works take `dxp` from the rows' `xp`, their positions were formed
/// with the engine's `xp` at its local time, 7 u |t| |xp'| apart. In the
/// 17th cycle (t = 0.26 s) a stick pair failed by 3.0e-22 J against
/// 2.4e-22 J, with the exact engine as with DOPRI5.
#[test]
fn a_late_stick_on_an_incline_keeps_the_energy() {
    let l = holding(
        &[
            "model=rigid",
            "masses.m1=0.018871126637877926",
            "masses.m2=0.008986599045017647",
            "drive.amplitude=104.66173656692457",
            "drive.frequency=64.50986279455473",
            "drive.rise_fraction=0.45891363902236193",
            "drive.direction=forward",
            "drive.cycles=20",
            "solver.rtol=9.095960387242962e-13",
            "solver.method=dopri5",
            "friction.mu_static=0.6743893572433566",
            "friction.mu_kinetic=0.45847534989284",
            "environment.incline=0.11120237881693373",
            "environment.load=0.008694739343575899",
        ],
        Invariant::Energy,
    );
    assert!(l.residual > 0.0, "the balance is still checked: {l:?}");
}

/// The exact engine's guard polynomials span its whole sub-step
/// (`exact/linear.rs`, at most `1/|B|`), however early a crossing cuts it:
/// a first stick that ends 2.8e-10 s into a 1.9e-5 s ramp rounds relative
/// to the ramp's force over the sub-step. Its last row was 6.3e-15 N past
/// the limit, 20 times over a bound taken over the rows' spacing.
#[test]
fn an_exact_stick_cut_short_keeps_the_rounding_of_its_whole_sub_step() {
    let l = holding(
        &[
            "model=compliant",
            "masses.m1=0.004990325000294521",
            "masses.m2=0.005476494085059123",
            "drive.amplitude=75.23074955981286",
            "drive.frequency=912.3359711760734",
            "drive.rise_fraction=0.017271813704343872",
            "drive.cycles=3",
            "friction.mu_static=0.1411963597061509",
            "friction.mu_kinetic=0.13041708551017736",
            "environment.incline=-0.1028624639677983",
            "environment.load=0.004409282783090487",
            "piezo.resistance=0",
            "solver.engine=exact",
        ],
        Invariant::StickForce,
    );
    assert!(
        l.residual > 0.0,
        "the stick still ends past the limit: {l:?}"
    );
}

/// Events are paired within each one's bound capped by half its gaps to
/// its neighbours of one kind, not by the run's smallest gap: two
/// `stick_to_slip` 5.1e-10 s apart at t = 0 cut the tolerance for every
/// event to 2.6e-10 s, below the engines' 2.7e-10 s on a later reversal
/// (bound 1.0e-7 s at `rtol = 5.3e-7`), which then counted as 5 missed and
/// 5 extra.
#[test]
fn events_are_paired_within_their_own_gaps_not_the_runs_smallest() {
    let l = holding(
        &[
            "model=compliant",
            "masses.m1=0.0018339237291195726",
            "masses.m2=0.002717134919266837",
            "drive.amplitude=72.3813461702978",
            "drive.frequency=38.668063264920434",
            "drive.rise_fraction=0.0",
            "drive.direction=forward",
            "drive.cycles=3",
            "solver.rtol=5.313995994724149e-07",
            "solver.method=dopri5",
            "friction.mu_static=0.2340852921079081",
            "friction.mu_kinetic=0.2340852921079081",
            "supports.k1=98.30837223664422",
            "supports.c3=0.38117629647985496",
            "supports.k3=0",
            "supports.c1=0.36614552020693325",
            "environment.incline=0.27015394812460725",
            "environment.load=0.003858407660970002",
            "solver.engine=exact",
        ],
        Invariant::EnginesEvents,
    );
    assert!(l.items > 80, "every event paired: {l:?}");
}
