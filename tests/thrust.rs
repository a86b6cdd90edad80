//! `studies::thrust` and `stickslip thrust`: the stall force of Table 1
//! against a closed form derived here from MODEL.md §4, the curve's shape,
//! the backward mirror, unsettled points, and the command's exit codes.

use std::process::{Command, Output};

use stickslip::Scenario;
use stickslip::scenario::DriveDirection;
use stickslip::studies::{Cycles, Motion, ThrustOptions, thrust};

/// Table 1 constants (MODEL.md §8).
const M1: f64 = 3.14e-3;
const M2: f64 = 4.18e-3;
const GAIN: f64 = 50.0 * 720e-12;
const TAU: f64 = 60.0 * 0.18e-6;
const U: f64 = 150.0;
const T: f64 = 1e-3;
const G: f64 = 9.81;
const MU: f64 = 0.3;

/// The stall load of Table 1 (rigid, ideal edge, no supports) from the
/// periodic orbit the stage follows near stall: slip in the drive direction
/// from the edge's impulse to a reversal at `s1`, then slip against it to
/// the next edge, no stick (the runs show 2 events a cycle there). `fd`,
/// `fa`: the kinetic friction of slip with and against the drive.
///
/// Forward drive: in the periodic regime `V'(s) = b + A e^{-s/tau}` over a
/// cycle, with `b = -U/T`, `A = (alpha - V_k)/tau`, `alpha = U + U tau/T`
/// and the edge voltage `V_k = alpha + b T / (1 - e^{-T/tau})`. The
/// momentum `p = M v2 - m1 n d33 V'` is continuous at the edge and changes
/// only by the load and friction: `p' = -F - fd` forward, `-F + fa`
/// backward. Write `v2 = c V' + w`, `c = m1 n d33 / M`, `w = p/M`.
/// Periodicity `w(T) = w(0)` fixes `(F + fd) s1 + (F - fa)(T - s1) = 0`:
/// `s1 = T (fa - F) / (fd + fa)`; `v2(s1) = 0` fixes
/// `w(0) = (F + fd) s1/M - c V'(s1)`. `V` is periodic, so the step is
/// `int_0^T w ds`, and the stall is its root in `F`. The backward drive is
/// the mirror image (`u -> U - u`, `x2 -> -x2`), with the roles of the two
/// frictions as named.
fn stall_closed_form(fd: f64, fa: f64) -> f64 {
    let m = M1 + M2;
    let e = (-T / TAU).exp();
    let alpha = U + U * TAU / T;
    let b = -U / T;
    let vk = alpha + b * T / (1.0 - e);
    let a = (alpha - vk) / TAU;
    let c = M1 * GAIN / m;
    let s1_of = |f: f64| T * (fa - f) / (fd + fa);
    let step = |f: f64| {
        let s1 = s1_of(f);
        let w0 = (f + fd) * s1 / m - c * (b + a * (-s1 / TAU).exp());
        w0 * T
            - (f + fd) * s1 * s1 / (2.0 * m)
            - (f + fd) * s1 * (T - s1) / m
            - (f - fa) * (T - s1).powi(2) / (2.0 * m)
    };
    // The orbit's step changes sign between 0.8 fa and fa.
    let (mut lo, mut hi) = (0.8 * fa, fa);
    assert!(step(lo) > 0.0 && step(hi) < 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if step(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    let f = 0.5 * (lo + hi);
    // A reversal, not a stick, at s1: the non-friction force
    // m1 n d33 V''(s1) - F lies beyond the static limit (about -1.6 N
    // against 0.02 N).
    let s1 = s1_of(f);
    let force = -M1 * GAIN * a / TAU * (-s1 / TAU).exp() - f;
    assert!(force < -fa, "reversal at s1 = {s1:e}: force {force}");
    f
}

fn opts(tol: f64, points: usize) -> ThrustOptions {
    ThrustOptions {
        tol,
        points,
        ..Default::default()
    }
}

/// Checks the stall of `s` driven in `direction` against `expected`.
fn check_stall(s: &Scenario, direction: DriveDirection, expected: f64) {
    let tol = 1e-6;
    // Near the stall points settle within 2000 cycles; the first bracket's
    // upper end (the static limit) never does, and the bound sets its cost.
    let o = ThrustOptions {
        directions: vec![direction],
        cycles: Cycles::SettleUpTo(20_000),
        ..opts(tol, 2)
    };
    let t = thrust(s, &o).unwrap();
    let st = &t.stalls[0];
    let (lo, hi) = st.bracket;
    let what = format!("{direction:?}: {expected} against [{lo}, {hi}]");
    assert!(hi - lo <= tol * hi, "{what}");
    // Measured: the closed form lies inside [lo, hi] (1.2e-7 relative from
    // the midpoint, symmetric; 2.3e-9 below hi, backward asymmetric).
    assert!(lo < expected && expected <= hi, "{what}");
    assert!((st.force - expected).abs() <= tol * hi / 2.0, "{what}");
    assert!(st.settled(), "{st:?}");
    // The regime the closed form assumes: impulse and reversal, no stick.
    let epc = st.at_hi.steady.events_per_cycle;
    assert!(epc > 1.9 && epc <= 2.0, "{what}: {epc} events a cycle");
    let sign = if direction == DriveDirection::Forward {
        1.0
    } else {
        -1.0
    };
    assert!(sign * st.at_lo.steady.steady_velocity > 0.0);
    assert!(sign * st.at_hi.steady.steady_velocity <= 0.0);
    assert_eq!(st.load(), sign * st.force);
}

#[test]
fn table1_stall_force_matches_the_closed_form_to_the_tolerance() {
    let fk = MU * (M1 + M2) * G;
    let expected = stall_closed_form(fk, fk);
    assert!((expected / fk - 0.9034).abs() < 1e-3, "{expected}");
    check_stall(&Scenario::table1(), DriveDirection::Forward, expected);
}

#[test]
fn direction_dependent_friction_stalls_as_the_closed_form_says_both_ways() {
    // mu = 0.35 backward, 0.3 forward: a forward-driven stage is pushed
    // back against 0.35, a backward-driven one against 0.3.
    let mut s = Scenario::table1();
    s.friction.mu_static_backward = Some(0.35);
    s.friction.mu_kinetic_backward = Some(0.35);
    let n = (M1 + M2) * G;
    let (ff, fb) = (MU * n, 0.35 * n);
    check_stall(&s, DriveDirection::Forward, stall_closed_form(ff, fb));
    check_stall(&s, DriveDirection::Backward, stall_closed_form(fb, ff));
}

#[test]
fn table1_velocity_falls_monotonically_with_the_load() {
    let t = thrust(&Scenario::table1(), &opts(1e-4, 11)).unwrap();
    let s = &t.stalls[0];
    assert!(s.monotone && !s.earlier_sign_change, "{s:?}");
    let v: Vec<f64> = t
        .rows
        .iter()
        .map(|r| r.outcome.as_ref().unwrap().steady.steady_velocity)
        .collect();
    assert_eq!(v.len(), 11);
    for w in v.windows(2) {
        assert!(w[1] < w[0], "{v:?}");
    }
    // Every row before the stall moves forward; the last (at hi) does not.
    assert!(v[..10].iter().all(|&x| x > 0.0));
    assert!(v[10] <= 0.0);
    assert_eq!(t.rows[0].load, 0.0);
    assert_eq!(t.rows[10].load, s.bracket.1);
}

#[test]
fn backward_drive_mirrors_forward_on_the_symmetric_rigid_model() {
    let o = ThrustOptions {
        directions: vec![DriveDirection::Forward, DriveDirection::Backward],
        // Near the stall points settle within 2000 cycles; at mu N (the
        // first guess) none does, and the bound sets the cost.
        cycles: Cycles::SettleUpTo(20_000),
        ..opts(1e-5, 3)
    };
    let t = thrust(&Scenario::table1(), &o).unwrap();
    let [f, b] = [&t.stalls[0], &t.stalls[1]];
    assert_eq!(b.direction, DriveDirection::Backward);
    assert!(
        (f.force - b.force).abs() <= 1e-6 * f.bracket.1,
        "{} {}",
        f.force,
        b.force
    );
    assert!(f.load() > 0.0 && b.load() < 0.0);
    assert_eq!(f.load(), -b.load());
    let backward: Vec<_> = t
        .rows
        .iter()
        .filter(|r| r.direction == DriveDirection::Backward)
        .collect();
    assert_eq!(backward.len(), 3);
    assert!(backward.iter().all(|r| r.load <= 0.0));
    assert_eq!(backward[0].motion(), Some(Motion::Backward));
    assert_eq!(
        backward[2].motion(),
        Some(Motion::Forward),
        "past stall the load pushes it +"
    );
}

#[test]
fn past_the_stall_the_load_pushes_the_stage_backward() {
    // Past mu N = 21.5 mN no periodic orbit exists (the load outweighs the
    // kinetic friction over a whole cycle): such a point never settles, and
    // 2000 cycles bound its cost.
    let o = ThrustOptions {
        to: Some(0.025),
        cycles: Cycles::SettleUpTo(2000),
        ..opts(1e-3, 6)
    };
    let t = thrust(&Scenario::table1(), &o).unwrap();
    let motions: Vec<_> = t.rows.iter().map(|r| r.motion().unwrap()).collect();
    // Loads 0, 5, 10, 15, 20, 25 mN against a stall at 19.46 mN.
    assert_eq!(motions[..4], [Motion::Forward; 4]);
    assert_eq!(motions[4..], [Motion::Backward; 2]);
}

#[test]
fn unsettled_points_are_marked_and_settling_repeats_a_single_run() {
    let mut s = Scenario::table1();
    s.drive.cycles = 10;
    let as_given = ThrustOptions {
        cycles: Cycles::AsGiven,
        ..opts(1e-3, 3)
    };
    let t = thrust(&s, &as_given).unwrap();
    assert!(!t.cycles_column);
    // Near the stall the transient lasts hundreds of cycles: 10 do not settle.
    assert!(!t.stalls[0].settled());
    assert!(
        t.rows
            .iter()
            .any(|r| !r.outcome.as_ref().unwrap().steady.settled)
    );
    let settled = thrust(&s, &opts(1e-3, 3)).unwrap();
    assert!(settled.cycles_column && settled.stalls[0].settled());
    // A settled row is the single run of its load and cycle count.
    let row = settled.rows.last().unwrap();
    let p = row.outcome.as_ref().unwrap();
    assert!(p.cycles > 10 && p.steady.settled);
    let mut one = s.clone();
    one.environment.load = row.load;
    one.drive.cycles = p.cycles;
    let r = stickslip::run(&one).unwrap();
    assert_eq!(
        r.steady_velocity.to_bits(),
        p.steady.steady_velocity.to_bits()
    );
    assert_eq!(r.mean_velocity.to_bits(), p.steady.mean_velocity.to_bits());
}

fn stickslip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stickslip"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn bad_options_exit_2_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.csv");
    let o = out.to_str().unwrap();
    for args in [
        vec!["--tol", "0"],
        vec!["--tol", "-1e-6"],
        vec!["--tol", "nan"],
        vec!["--tol", "1"],
        vec!["--points", "1"],
        vec!["--to", "-1"],
        vec!["--directions", "sideways"],
        vec!["--directions", "forward,forward"],
        vec!["--max-cycles", "0"],
        vec!["--set", "masses.m1=-1"],
    ] {
        let mut all = vec!["thrust", "--out", o];
        all.extend(&args);
        let r = stickslip(&all);
        assert_eq!(
            r.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(!out.exists(), "{args:?} wrote the CSV");
        assert!(r.stdout.is_empty());
    }
}

#[test]
fn the_command_writes_the_curve_and_prints_the_stall() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.csv");
    let r = stickslip(&[
        "thrust",
        "--tol",
        "1e-3",
        "--points",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let stdout = String::from_utf8(r.stdout).unwrap();
    assert!(stdout.starts_with("forward: stall force "), "{stdout}");
    assert!(
        stdout.contains("(tol 1e-3 relative)") && stdout.contains("moves backward"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some(
            "environment.load,drive.cycles,direction,steady_step,steady_velocity,mean_velocity,settled,transient_cycles,events_per_cycle,error"
        )
    );
    assert_eq!(lines.count(), 3);
    // Unsettled bracket ends are said on stderr.
    let r = stickslip(&["thrust", "--tol", "1e-3", "--no-settle"]);
    assert_eq!(r.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&r.stderr).contains("did not settle"));
}

#[test]
fn a_stage_that_does_not_move_unloaded_stalls_at_zero() {
    let mut s = Scenario::table1();
    s.drive.amplitude = 0.0;
    s.drive.cycles = 3;
    let t = thrust(&s, &opts(1e-6, 2)).unwrap();
    let st = &t.stalls[0];
    assert_eq!((st.force, st.bracket), (0.0, (0.0, 0.0)));
    assert!(t.rows.iter().all(|r| r.motion() == Some(Motion::Still)));
    let r = stickslip(&[
        "thrust",
        "--set",
        "drive.amplitude=0",
        "--set",
        "drive.cycles=3",
    ]);
    assert_eq!(r.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&r.stderr).contains("does not move forward even unloaded"));
}

#[test]
fn a_bound_on_cycles_or_points_is_refused_naming_its_flag() {
    // `--max-cycles 0` said only "settle bound 0"; `--points 100000000`
    // ran for over a minute with nothing to show.
    let started = std::time::Instant::now();
    for (args, flag) in [
        (["--max-cycles", "0"], "--max-cycles 0"),
        (["--points", "100000000"], "--points 100000000"),
    ] {
        let mut all = vec!["thrust"];
        all.extend(args);
        let r = stickslip(&all);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    assert!(started.elapsed().as_secs() < 10, "{:?}", started.elapsed());
}
