//! Drives whose RC closed form cancels beyond the stick test, and contacts
//! with no friction: refused clearly on both engines, never a false
//! chattering, an event made of rounding, or a run that takes forever.
//!
//! The linear forms carry `V = (a - b tau) + b s + gamma e^{-s/tau}` with
//! `gamma ~ b tau`: a ramp steep against `tau` (a rise of 1e-16 s through
//! `tau = 3.6e-4` s: `b tau = 5.9e14` V against a `V` of 1e-11 V) leaves
//! `eps b tau` of rounding in `V`, and through a stiff stack newtons of
//! rounding in the slider's force, above the static limit.

mod common;

use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use stickslip::scenario::{DampingForm, EngineKind, ModelKind};
use stickslip::{Report, Scenario, SimError};

fn device(file: &str) -> Scenario {
    let path = format!("{}/tests/extremes/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("the device file");
    stickslip::scenario::load_text(&text, &path, &[]).expect("a valid device")
}

/// `stickslip::run` on `engine`, given at most `limit` (a run that
/// overstays is left behind; the test fails anyway).
fn run_within(s: &Scenario, engine: EngineKind, limit: Duration) -> Result<Report, SimError> {
    let mut s = s.clone();
    s.solver.engine = engine;
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(stickslip::run(&s));
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("{engine:?}: no answer within {limit:?}"))
}

const ENGINES: [EngineKind; 2] = [EngineKind::Adaptive, EngineKind::Exact];

/// An upper bound on `|F2|`, the non-friction force on the held slider,
/// over the whole run of a compliant device at rest at `x = 0` (no incline,
/// load or `k3`) under a forward sawtooth from `u = 0` to `A > 0`:
/// `tau V' = u - V` from `V = 0` keeps `0 <= V <= A t/tau` and
/// `|V'| <= A/tau`, so the stack's drive `f = kp xp (+ cp xp')` is within
/// `F`; `m1`, a damped oscillator driven by `f`, has an impulse response
/// `h` with `|h(u)| <= u/m1` and `|h'(u)| <= (1 + sigma u)/m1`
/// (`sigma = (cp + c1)/(2 m1)`), so `|x1| <= F t^2/(2 m1)` and
/// `|x1'| <= F (t + sigma t^2/2)/m1`; and `F2 = P = f + kp x1 + cp x1'`.
fn held_force_bound(s: &Scenario) -> f64 {
    let p = &s.piezo;
    let gain = p.d33 * p.layers as f64;
    let tau = p.resistance * p.capacitance;
    let t = s.drive.cycles as f64 / s.drive.frequency;
    let amplitude = s.drive.amplitude;
    let elastic = match p.damping_form {
        DampingForm::Elastic => p.damping,
        DampingForm::Relative => 0.0,
    };
    let f = p.stiffness * gain * amplitude * t / tau + elastic * gain * amplitude / tau;
    let m1 = s.masses.m1;
    let sigma = (p.damping + s.supports.c1) / (2.0 * m1);
    let x1 = f * t * t / (2.0 * m1);
    let v1 = f * (t + sigma * t * t / 2.0) / m1;
    f + p.stiffness * x1 + p.damping * v1
}

fn static_limit(s: &Scenario) -> f64 {
    s.friction.mu_static * (s.masses.m1 + s.masses.m2) * s.environment.g
}

/// A slider that physically never moves: no event and no step, or the
/// drive's rounding refused. Never a chattering, an event or a motion.
fn assert_still_or_refused(s: &Scenario) -> Result<(), TestCaseError> {
    for engine in ENGINES {
        match run_within(s, engine, Duration::from_secs(20)) {
            Ok(r) => {
                prop_assert_eq!(r.stats.events, 0, "{:?} events", engine);
                for c in &r.cycles {
                    prop_assert_eq!(c.step, 0.0, "{:?} cycle {}", engine, c.index);
                }
            }
            Err(SimError::DriveRounding { .. }) => {}
            // The exact engine's drive basis cancels first where tau is far
            // above a piece (`engine::exact::domain::check_basis`): the same rounding.
            Err(SimError::ExactDomain { reason, .. })
                if engine == EngineKind::Exact && reason.contains("drive basis") => {}
            Err(e) => prop_assert!(false, "{:?}: {}", engine, e),
        }
    }
    Ok(())
}

/// A rise of 1.3e-16 s through tau = 3.6e-4 s on a stiff stack: the
/// slider's force stays below 0.15 N (the bound above) against
/// Fs = 0.31 N, so it never moves. The adaptive engine stopped with
/// "chattering (Zeno)", the exact one reported 8 stick-slip events.
#[test]
fn a_ramp_steep_against_tau_breaks_no_stick_on_either_engine() {
    let s = device("equal_mu_adaptive_zeno.json");
    let (bound, fs) = (held_force_bound(&s), static_limit(&s));
    assert!(bound < 0.5 * fs, "bound {bound:e} N against Fs {fs:e} N");
    assert_still_or_refused(&s).unwrap();
}

/// The same cancellation (0.044 N of rounding against the backward limit
/// of 0.066 N) took the exact engine over a minute (and out of the default
/// max_steps within 4e-23 s); now refused at once, naming what to change.
#[test]
fn a_ramp_steep_against_tau_is_refused_at_once_on_both_engines() {
    let mut s = device("equal_mu_exact_zeno.json");
    s.solver.max_steps = 100_000_000;
    for engine in ENGINES {
        match run_within(&s, engine, Duration::from_secs(10)) {
            Err(e @ SimError::DriveRounding { .. }) => {
                let text = e.to_string();
                assert!(text.contains("drive.rise_fraction"), "{text}");
                assert!(text.contains("piezo.resistance"), "{text}");
            }
            // The exact engine refuses the same cancellation in its drive
            // basis before the run, naming the tau that would run.
            Err(e @ SimError::ExactDomain { .. }) if engine == EngineKind::Exact => {
                let text = e.to_string();
                assert!(text.contains("drive basis"), "{text}");
                assert!(text.contains("piezo.resistance"), "{text}");
            }
            other => panic!("{engine:?}: {other:?}"),
        }
    }
}

/// No normal force (g = 0, no preload): Fs = Fk = 0, and the damped
/// slide's velocity zeros are rounding (236,914 events on one engine,
/// 152,018 on the other). Refused on both, saying why; so is a compliant
/// Table 1 with mu = 0 (a rigid slider without supports runs: its velocity
/// is the drive's, `tests/extremes.rs` lets one fall freely).
#[test]
fn a_contact_without_friction_is_refused_on_both_engines() {
    let s = device("frictionless_exact_zeno.json");
    let mut no_mu = Scenario::table1();
    no_mu.model = ModelKind::Compliant;
    no_mu.friction.mu_static = 0.0;
    no_mu.friction.mu_kinetic = 0.0;
    for s in [s, no_mu] {
        for engine in ENGINES {
            match run_within(&s, engine, Duration::from_secs(10)) {
                Err(e @ SimError::Frictionless { .. }) => {
                    let text = e.to_string();
                    assert!(text.contains("static limit is 0 N"), "{text}");
                    assert!(text.contains("mu_static > 0"), "{text}");
                }
                other => panic!("{engine:?}: {other:?}"),
            }
        }
    }
}

/// Friction in one direction only still runs: the slider can stick.
#[test]
fn friction_in_one_direction_is_enough() {
    let mut s = Scenario::table1();
    s.friction.mu_static_backward = Some(0.0);
    s.friction.mu_kinetic_backward = Some(0.0);
    s.drive.cycles = 2;
    for engine in ENGINES {
        let r = run_within(&s, engine, Duration::from_secs(20));
        assert!(r.is_ok(), "{engine:?}: {r:?}");
    }
}

/// A compliant device under a forward sawtooth, its amplitude set so that
/// the held slider's force bound is `fraction` of the static limit.
#[allow(clippy::too_many_arguments)]
fn held_device(
    masses: (f64, f64),
    stiffness: f64,
    damping: (f64, DampingForm),
    tau: f64,
    periods_per_tau: f64,
    rise: f64,
    (mu, k1): (f64, f64),
    cycles: u64,
    fraction: f64,
) -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    (s.masses.m1, s.masses.m2) = masses;
    s.piezo.stiffness = stiffness;
    (s.piezo.damping, s.piezo.damping_form) = damping;
    s.piezo.capacitance = tau / s.piezo.resistance;
    s.drive.frequency = periods_per_tau / tau;
    s.drive.rise_fraction = rise;
    s.drive.cycles = cycles;
    (s.friction.mu_static, s.friction.mu_kinetic) = (mu, mu);
    s.supports.k1 = k1;
    s.drive.amplitude = 1.0;
    s.drive.amplitude = fraction * static_limit(&s) / held_force_bound(&s);
    s
}

proptest! {
    #![proptest_config(common::cases(24))]

    /// Steep and gentle ramps against tau, stiff and soft stacks, with
    /// `mu_static = mu_kinetic` and supports: a slider whose force stays
    /// below the static limit by the bound is never reported moving.
    #[test]
    fn a_slider_held_by_the_bound_never_moves(
        m1 in 1e-4f64..1e-2,
        m2 in 1e-3f64..0.2,
        stiffness_exp in 8.0f64..12.0,
        damping in 0.0f64..0.01,
        elastic in any::<bool>(),
        tau_exp in -6.0f64..-2.0,
        periods_exp in 1.0f64..6.0,
        rise_exp in -9.0f64..-0.3,
        mu in 0.1f64..1.0,
        k1 in prop_oneof![Just(0.0), 1e2f64..1e5],
        cycles in 1u64..4,
        fraction in 0.05f64..0.9,
    ) {
        let form = if elastic { DampingForm::Elastic } else { DampingForm::Relative };
        let s = held_device(
            (m1, m2),
            10f64.powf(stiffness_exp),
            (damping, form),
            10f64.powf(tau_exp),
            10f64.powf(periods_exp),
            10f64.powf(rise_exp),
            (mu, k1),
            cycles,
            fraction,
        );
        assert_still_or_refused(&s)?;
    }
}
