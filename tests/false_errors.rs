//! False errors of the extremes soak (issue 11): devices that one engine
//! ran and the other stopped on with "chattering (Zeno)" or a bare "step
//! size underflow". Each now runs to the closed form's answer, or is
//! refused before it runs by an error that names the range left.

mod common;

use proptest::prelude::*;

use stickslip::internals::engine::STEP_FLOOR_ULPS;
use stickslip::internals::engine::exact::domain::transient_resolution;
use stickslip::scenario::EngineKind;
use stickslip::vocabulary::EventKind;
use stickslip::{Report, Scenario, SimError};

fn fixture(name: &str) -> Scenario {
    let path = format!("{}/tests/extremes/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Scenario::from_json_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn on(mut s: Scenario, engine: EngineKind) -> Scenario {
    s.solver.engine = engine;
    s
}

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("{:?} engine: {e}", s.solver.engine))
}

/// The rigid step-drive device of `transient_past_38_tau_false_zeno`: an
/// inertial mass 1e-7 of the slider, a support spring `k1`, and friction
/// with `mu_static > mu_kinetic`. The edge's impulse sets the slider going
/// with `m1 xp' / M`; it sticks once friction has taken that momentum
/// (some 36.5 tau), at `x2 = m1 X / M` (`X = n d33 U`; the momentum friction
/// took moves it by `Fk t^2 / (2M)`, 4e-13 of that). At rest the force on
/// it is `F = k1 (xp - x2) + m1 xp''` with `xp = X (1 - e)`,
/// `xp'' = -X e / tau^2`, `e = exp(-t/tau)`: it rises to `Fs` where
/// `e* = (k1 X - k1 x2 - Fs) / (X (k1 + m1 / tau^2))`. Past 38 tau, where
/// `V` no longer feels `e` but `m1 xp''` is still tens of newtons.
struct Breakaway {
    tau: f64,
    /// The stick->slip time, s.
    t: f64,
    /// Its tolerance, s: the force's rounding (`eps k1 X`) over its rate
    /// `(k1 X - k1 x2 - Fs) / tau`, plus the location (4 ulp of `t`), twice.
    tol: f64,
}

fn breakaway(s: &Scenario) -> Breakaway {
    let (m1, m2) = (s.masses.m1, s.masses.m2);
    let k1 = s.supports.k1;
    let tau = s.tau();
    let x = s.gain() * s.drive.amplitude;
    let x2 = m1 * x / (m1 + m2);
    let normal =
        (m1 + m2) * s.environment.g + s.friction.spring_stiffness * s.friction.spring_compression;
    let fs = s.friction.mu_static * normal;
    let margin = k1 * x - k1 * x2 - fs;
    let e = margin / (x * (k1 + m1 / (tau * tau)));
    let t = -tau * e.ln();
    let rate = margin / tau;
    let tol = 2.0 * (f64::EPSILON * k1 * x / rate + 4.0 * f64::EPSILON * t);
    Breakaway { tau, t, tol }
}

/// The events of a run of the breakaway device: the edge's impulse, the
/// stick once the impulse is spent, the breakaway.
fn assert_breaks_away(s: &Scenario) {
    let expected = breakaway(s);
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        let r = run(&on(s.clone(), engine));
        let kinds: Vec<_> = r.events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [
                EventKind::Impulse,
                EventKind::SlipToStick,
                EventKind::StickToSlip
            ],
            "{engine:?}"
        );
        let t = r.events[2].t;
        assert!(
            (t - expected.t).abs() <= expected.tol,
            "{engine:?}: breakaway at {t:e} s = {:.6} tau, closed form {:e} s, tol {:e}",
            t / expected.tau,
            expected.t,
            expected.tol
        );
    }
}

/// `adaptive_false_zeno_musk_gt` of the soak: the adaptive engine's guards
/// dropped `e` from 38 tau on, the force on the slider jumped by the 40 N
/// of `m1 xp''`, and a false stick->slip and the stick test (which keeps
/// it) alternated until "chattering (Zeno)" at exactly 38 tau.
#[test]
fn a_breakaway_past_38_tau_is_where_the_closed_form_puts_it() {
    assert_breaks_away(&fixture("transient_past_38_tau_false_zeno"));
}

proptest! {
    #![proptest_config(common::cases(48))]

    /// The family: the breakaway anywhere from 40 to 46 tau (where the
    /// transient's part of the force falls from 5 N to 0.01 N), `Fk/Fs` from
    /// 0.995 to 0.9999, the support spring from 0.9 to 1.5 times the
    /// fixture's. (Friction must take the impulse's momentum before 38 tau
    /// against the spring's push `k1 X - Fk`, about `(1 - Fk/(k1 X)) 36 < 1`
    /// with a margin: at `Fk/Fs = 0.99`, `k1` 0.7 times, both engines slide on.)
    #[test]
    fn a_breakaway_in_a_decayed_transient_is_where_the_closed_form_puts_it(
        at in 40.0f64..46.0,
        ratio in 0.995f64..0.9999,
        k1_scale in 0.9f64..1.5,
    ) {
        let mut s = fixture("transient_past_38_tau_false_zeno");
        s.supports.k1 *= k1_scale;
        let (m1, m2) = (s.masses.m1, s.masses.m2);
        let (k1, tau, x) = (s.supports.k1, s.tau(), s.gain() * s.drive.amplitude);
        let x2 = m1 * x / (m1 + m2);
        let fs = k1 * x - k1 * x2 - x * (k1 + m1 / (tau * tau)) * (-at).exp();
        let normal = (m1 + m2) * s.environment.g
            + s.friction.spring_stiffness * s.friction.spring_compression;
        s.friction.mu_static = fs / normal;
        s.friction.mu_kinetic = ratio * s.friction.mu_static;
        prop_assert!(s.validate().is_ok());
        assert_breaks_away(&s);
    }
}

/// `adaptive_false_underflow_amp0`: no drive (amplitude 0), so no force
/// but the load (4.1 N, within `Fs` = 27.7 N): the slider stays, every step
/// is 0 and nothing happens. The adaptive engine stepped on `tau` = 4e-16
/// s, below the time resolution of 16 ulp of the 1.7 s corner, for a
/// transient of amplitude 0, and stopped with "step size underflow".
#[test]
fn an_undriven_device_runs_at_any_tau() {
    let s = fixture("transient_amplitude_zero_underflow");
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        let r = run(&on(s.clone(), engine));
        assert!(r.events.is_empty(), "{engine:?}: {:?}", r.events);
        assert_eq!(r.cycles.len(), 3);
        assert!(r.cycles.iter().all(|c| c.step == 0.0), "{engine:?}");
        assert_eq!(r.final_state.x2, 0.0);
    }
}

/// The time resolution at a breakpoint `t_c` into the cycle: the adaptive
/// engine's step floor, 16 ulp of `t_c` (of `1e-6 T` near the cycle's start).
fn resolution(t_c: f64, period: f64) -> f64 {
    STEP_FLOOR_ULPS * f64::EPSILON * t_c.max(1e-6 * period)
}

proptest! {
    #![proptest_config(common::cases(64))]

    /// The same device driven: a forward sawtooth of rise `r T`, whose
    /// corner at `r T` starts a transient that needs steps of at most
    /// `2 tau`. Where `2 tau` is below the resolution there, the adaptive
    /// engine refuses before it runs, naming the fields; elsewhere it runs
    /// or refuses the same way (the error control may ask for less than
    /// `2 tau`); never a bare step-size underflow.
    #[test]
    fn an_rc_transient_below_the_time_resolution_is_refused_by_name(
        amplitude in prop_oneof![-1e3f64..-1e-3, 1e-3f64..1e3],
        resistance in 1e-4f64..1.0,
        frequency in 1e-6f64..1e-3,
        rise in 1e-5f64..0.5,
    ) {
        let mut s = fixture("transient_amplitude_zero_underflow");
        s.drive.amplitude = amplitude;
        s.piezo.resistance = resistance;
        s.drive.frequency = frequency;
        s.drive.rise_fraction = rise;
        prop_assume!(s.validate().is_ok());
        let period = 1.0 / frequency;
        let t_c = rise * period;
        // The transient reaches 40 tau past the corner.
        let below = 2.0 * s.tau() < resolution(t_c + 40.0 * s.tau(), period);
        prop_assert_eq!(transient_resolution(&s).is_some(), below);
        match stickslip::run(&s) {
            Ok(_) => prop_assert!(!below, "ran though 2 tau is below the resolution"),
            Err(SimError::TransientUnresolved { reason, remedy }) => {
                for field in ["piezo.resistance", "piezo.capacitance", "drive.frequency"] {
                    prop_assert!(reason.contains(field), "{field} not in: {reason}");
                }
                prop_assert!(remedy.contains("raise tau to"), "{remedy}");
            }
            Err(e) => prop_assert!(false, "{e}"),
        }
    }
}

/// A slider released on a support of 1e23 N/m (Den Hartog's free Coulomb
/// oscillator, undriven) reverses every half period `pi sqrt(M / k3)`,
/// whatever the friction, some 6e3 times before it sticks: evenly spaced
/// switches, no accumulation point. Both engines stop, as 200 of them fall
/// within the chattering window, but say it rings at `w = sqrt(k3 / M)`
/// rather than chatters. Before: "chattering (Zeno)".
#[test]
fn a_slider_ringing_on_a_stiff_support_is_not_called_chattering() {
    let mut s = Scenario::table1();
    s.supports.k3 = 1e23;
    s.drive.amplitude = 0.0;
    s.drive.cycles = 1;
    s.initial = Some(stickslip::scenario::Initial {
        x1: 0.0,
        v1: 0.0,
        x2: 1e-15,
        v2: 0.0,
    });
    let half_period = std::f64::consts::PI * ((s.masses.m1 + s.masses.m2) / s.supports.k3).sqrt();
    for engine in [EngineKind::Adaptive, EngineKind::Exact] {
        match stickslip::run(&on(s.clone(), engine)) {
            // The mean spacing of 199 half periods. Exact: closed forms,
            // events to 4 ulp of ~1e-10 s (measured: equal to the bit).
            // Adaptive: the phase error of its steps, which rtol (1e-10)
            // bounds; measured 5.8e-12, so 2e-11.
            Err(SimError::Ringing { spacing, .. }) => {
                let tol = match engine {
                    EngineKind::Adaptive => 2e-11,
                    EngineKind::Exact => 1e-14,
                };
                assert!(
                    (spacing / half_period - 1.0).abs() < tol,
                    "{engine:?}: {spacing:e} against {half_period:e}"
                )
            }
            other => panic!("{engine:?}: {other:?}"),
        }
    }
}
