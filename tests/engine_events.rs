//! The hybrid loop's event handling, on small models with known guards:
//! crossings inside one long step, a crossing that coincides with a drive
//! breakpoint, and a chattering model that must stop, not hang.

mod common;

use common::{Tol, assert_close};
use nalgebra::{SVector, Vector2};

use stickslip::SimError;
use stickslip::internals::drive::{Drive, Jump, Piece};
use stickslip::internals::engine::{EngineConfig, NoTrajectory, RunOutput, simulate};
use stickslip::internals::friction::Friction;
use stickslip::internals::integrators::Dopri5;
use stickslip::internals::model::HybridModel;
use stickslip::internals::model::{Guard, GuardForm};
use stickslip::scenario::Scenario;
use stickslip::vocabulary::EventKind;
use stickslip::vocabulary::{Mode, PhysState};

/// A slider of unit mass whose non-friction force is a given function of
/// time; in slip, `v' = (F(t) - s Fk) + extra`. Coordinates `(x2, v2)`.
struct Toy {
    friction: Friction,
    force: fn(f64, f64) -> f64,
    /// Added to the slip acceleration (a non-physical push for the Zeno test).
    extra: f64,
    period: f64,
}

impl HybridModel<2> for Toy {
    fn friction(&self) -> &Friction {
        &self.friction
    }
    fn initial_state(&self) -> PhysState {
        PhysState::default()
    }
    fn coords(&self, _: Mode, _: &Piece, _: f64, x: &PhysState) -> SVector<f64, 2> {
        Vector2::new(x.x2, x.v2)
    }
    fn physical(&self, _: Mode, _: &Piece, _: f64, y: &SVector<f64, 2>) -> PhysState {
        PhysState {
            x1: y[0],
            v1: y[1],
            x2: y[0],
            v2: y[1],
        }
    }
    // The engine passes piece-local time; the toy's force is a function of
    // absolute time.
    fn rhs(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        match mode.direction() {
            None => Vector2::zeros(),
            Some(d) => Vector2::new(
                y[1],
                (self.force)(piece.t0 + s, self.period) - d.sign() * self.friction.kinetic(d)
                    + self.extra,
            ),
        }
    }
    fn slider_velocity(&self, _: Mode, _: &Piece, _: f64, y: &SVector<f64, 2>) -> f64 {
        y[1]
    }
    fn nonfriction_force(&self, _: Mode, piece: &Piece, s: f64, _: &SVector<f64, 2>) -> f64 {
        (self.force)(piece.t0 + s, self.period)
    }
    // The toy's force is no drive term: no closed form to cancel.
    fn drive_force_gains(&self, _: &Piece) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn apply_jump(&self, x: &PhysState, jump: &Jump) -> Option<PhysState> {
        jump.is_impulse().then_some(PhysState {
            v2: x.v2 + jump.xp_dot,
            ..*x
        })
    }
    fn hold(&self, _: &Piece, _: f64, x: &PhysState) -> PhysState {
        PhysState {
            v2: 0.0,
            v1: 0.0,
            ..*x
        }
    }
    fn error_scale(&self, _: Mode) -> SVector<f64, 2> {
        Vector2::new(1.0, 1.0)
    }
    // A slip's guard is `s v2`; a stick's force does not depend on the
    // state, and is no sum of drive terms: the engine asks for it.
    fn guard_form(&self, mode: Mode, _: &Piece, _: Guard) -> GuardForm<2> {
        GuardForm {
            state: mode
                .direction()
                .map_or(Vector2::zeros(), |d| Vector2::new(0.0, d.sign())),
            drive: None,
        }
    }
}

/// A 1 kHz drive with tau = 0 (no RC transient, so stick steps grow
/// freely), zero amplitude unless asked, and the static limit Fs = 1 N.
fn setup(amplitude: f64, cycles: u64) -> (Drive, Friction) {
    let mut s = Scenario::table1();
    s.piezo.resistance = 0.0;
    s.drive.amplitude = amplitude;
    s.drive.cycles = cycles;
    // N = M g with M = 7.32 g: mu = 1/N makes Fs = Fk = 1 N.
    let n = (s.masses.m1 + s.masses.m2) * s.environment.g;
    s.friction.mu_static = 1.0 / n;
    s.friction.mu_kinetic = 1.0 / n;
    let drive = Drive::new(&s.drive, &s.piezo);
    let friction = Friction::of(&s);
    (drive, friction)
}

fn simulate_toy(toy: &Toy, drive: &Drive) -> Result<RunOutput, SimError> {
    let config = EngineConfig {
        rtol: 1e-10,
        atol: 1e-16,
        max_steps: 1_000_000,
        step_maps: true,
        events: stickslip::scenario::EventLocation::Sampled,
    };
    simulate(toy, drive, &mut Dopri5::new(), &config, &mut NoTrajectory)
}

#[test]
fn two_crossings_inside_one_stick_step_are_found() {
    // F = Fs (0.5 + sin(pi t/T)) exceeds Fs = 1 N on (T/6, 5T/6) only. In
    // stick the ODE is zero, so steps grow tenfold from 1e-6 s, and the step
    // [1.11e-4, 1e-3] s holds both crossings with F < Fs at both its ends.
    // Sampling inside the step must see the excursion and locate its start,
    // T/6, to the event tolerance.
    let (drive, friction) = setup(0.0, 1);
    assert_eq!(
        friction.static_limit(stickslip::vocabulary::Direction::Forward),
        1.0
    );
    let toy = Toy {
        friction,
        force: |t, period| 0.5 + (std::f64::consts::PI * t / period).sin(),
        extra: 0.0,
        period: 1e-3,
    };
    let out = simulate_toy(&toy, &drive).unwrap();
    let first = out
        .events
        .first()
        .expect("the excursion above Fs must be found");
    assert_eq!(first.kind, EventKind::StickToSlip);
    assert_eq!(first.mode, Mode::SlipForward);
    let expected = 1e-3 / 6.0;
    assert_close(
        first.t,
        expected,
        Tol::Abs(8.0 * f64::EPSILON * 1e-3),
        format_args!("{} vs {expected}", first.t),
    );
}

#[test]
fn a_crossing_at_a_breakpoint_and_its_jump_are_one_event() {
    // F = Fs (1 + (t - tc)/T) crosses Fs at tc = T (1 - 2 eps), within the
    // event tolerance (4 ulp of T) of the drive edge at T, where an ideal
    // sawtooth edge also kicks the slider. Both belong to the instant T:
    // one event, an impulse, at exactly T, not a stick_to_slip just before it.
    let (drive, friction) = setup(0.0, 2);
    let toy = Toy {
        friction,
        force: |t, period| 1.0 + (t - period * (1.0 - 2.0 * f64::EPSILON)) / period,
        extra: 0.0,
        period: 1e-3,
    };
    let out = simulate_toy(&toy, &drive).unwrap();
    let first = out.events.first().expect("the crossing must be found");
    assert_eq!(first.t, drive.cycle_start(1), "snapped to the breakpoint");
    assert_eq!(first.kind, EventKind::StickToSlip);
    assert_eq!(out.events.iter().filter(|e| e.t == first.t).count(), 1);

    // The same with the drive's edge at T (tau = 0: xp jumps there).
    let (drive, _) = setup(150.0, 2);
    let out = simulate_toy(&toy, &drive).unwrap();
    let at_t: Vec<_> = out
        .events
        .iter()
        .filter(|e| e.t == drive.cycle_start(1))
        .collect();
    assert_eq!(at_t.len(), 1, "{:?}", out.events);
    assert_eq!(at_t[0].kind, EventKind::Impulse);
    assert!(
        out.events
            .iter()
            .all(|e| e.t <= 0.0 || e.t >= drive.cycle_start(1)),
        "{:?}",
        out.events
    );
}

#[test]
fn chattering_stops_with_an_error_naming_time_and_state() {
    // F = 2 Fs always breaks stick forwards, but the (non-physical) push
    // makes v2 negative at once, so slip ends where it starts, again and
    // again at t = 0. The run must stop with a Zeno error, not hang.
    let (drive, friction) = setup(0.0, 1);
    let toy = Toy {
        friction,
        force: |_, _| 2.0,
        extra: -10.0,
        period: 1e-3,
    };
    match simulate_toy(&toy, &drive) {
        Err(e @ SimError::Zeno { t, .. }) => {
            assert!(t < 1e-9, "chatter is at t = 0, reported {t}");
            let msg = e.to_string();
            assert!(
                msg.contains("t = ") && msg.contains("x2 = ") && msg.contains("slip_forward"),
                "{msg}"
            );
        }
        other => panic!("expected a Zeno error, got {other:?}"),
    }
}

#[test]
fn a_long_period_does_not_make_real_reversals_look_like_chattering() {
    // An undriven stiff Den Hartog oscillator (k3 = 1e9 N/m, half period
    // pi sqrt(M/k3) = 8.5 us) over one 10^4 s "period": its reversals are
    // physical, 8.5 us apart, and must not trip the chattering guard.
    let mut s = Scenario::table1();
    s.drive.amplitude = 0.0;
    s.drive.frequency = 1e-4;
    s.drive.cycles = 1;
    s.supports.k3 = 1e9;
    s.initial = Some(stickslip::scenario::Initial {
        x2: 1e-7,
        ..Default::default()
    });
    let r = stickslip::run(&s).expect("no chattering error");
    assert!(r.events.len() > 200, "{} events", r.events.len());
    assert_eq!(r.final_mode, Mode::Stick);
}

/// A slider that stops (slip backward to stick) with its force 6.7e-5 N
/// inside the forward limit, crosses it 0.15 us later and slips forward
/// for 0.53 us, all before the stick step's first of four guard samples
/// (0.87 us in): the samples rise from the start, so no three of them
/// show the dip. The start's slope shows it. Found by `stickslip check`'s
/// engines line on a random device (a fresh soak seed, shrunk); the exact
/// engine's Bernstein isolation is the reference: its event list (131
/// events), and these two times to 5e-11 s, twice the largest difference
/// of the other events at the default rtol (2.35e-11 s, `stickslip
/// compare`; these two differ by 4.4e-12 s and 1.0e-11 s).
#[test]
fn a_dip_before_a_modes_first_sample_is_found() {
    let set = [
        "model=compliant",
        "supports.k1=579.0642491643089",
        "supports.c3=0.1501616517464765",
        "piezo.damping_form=elastic",
        "environment.incline=0.053111463994113504",
        "environment.load=-0.0008619319852844529",
        "drive.cycles=3",
    ];
    let set = set.map(String::from);
    let adaptive = stickslip::scenario::load(None, &set).unwrap();
    let mut exact = adaptive.clone();
    exact.solver.engine = stickslip::scenario::EngineKind::Exact;
    let [a, e] = [adaptive, exact].map(|s| stickslip::run(&s).unwrap());
    assert_eq!(a.events.len(), e.events.len());
    let slip = |r: &stickslip::Report| {
        let i = r
            .events
            .iter()
            .position(|ev| ev.kind == EventKind::StickToSlip && (ev.t - 2.4845e-3).abs() < 1e-7)
            .expect("the brief forward slip");
        (r.events[i].t, r.events[i + 1].t, r.events[i + 1].kind)
    };
    let ((a0, a1, ka), (e0, e1, ke)) = (slip(&a), slip(&e));
    assert_eq!((ka, ke), (EventKind::SlipToStick, EventKind::SlipToStick));
    assert!(
        (a0 - e0).abs() < 5e-11 && (a1 - e1).abs() < 5e-11,
        "{a0} {a1} vs {e0} {e1}"
    );
}

/// Slips from rest with `mu_static = mu_kinetic` on supports (so positions
/// are absolute): the switch's rounding of the stack force (`kp` times the
/// ulp of `x2`, thousands of ulps of the slip's slope scale) made the exact
/// engine's slips end 4e-16 s after they began and start again, two or
/// three times, before the real slip (12 and 26 events that the adaptive
/// engine has not; found by a new user's `stickslip check`). Each slip from
/// rest is one event, as in the adaptive runs at `rtol = 1e-13`.
#[test]
fn a_slip_from_rest_on_supports_does_not_end_as_it_begins() {
    let cases: [&[&str]; 2] = [
        &[
            "supports.k3=1",
            "environment.load=0.01",
            "piezo.damping_form=elastic",
            "drive.amplitude=60",
        ],
        &[
            "supports.c1=1",
            "supports.c3=0.05",
            "environment.load=-0.004",
            "solver.method=tsit5",
            "masses.m1=0.01",
            "drive.amplitude=30",
        ],
    ];
    let common = [
        "model=compliant",
        "supports.k1=500",
        "environment.incline=0.6",
        "solver.rtol=1e-13",
        "drive.rise_fraction=0.5",
        "drive.frequency=100",
        "drive.direction=backward",
        "drive.cycles=10",
    ];
    for case in cases {
        let set: Vec<String> = common.iter().chain(case).map(|s| s.to_string()).collect();
        let adaptive = stickslip::scenario::load(None, &set).unwrap();
        let mut exact = adaptive.clone();
        exact.solver.engine = stickslip::scenario::EngineKind::Exact;
        let [a, e] = [adaptive, exact].map(|s| stickslip::run(&s).unwrap());
        for w in e.events.windows(2) {
            assert!(
                w[1].t - w[0].t > 1e-12,
                "{case:?}: {:?} at {} then {:?} at {}",
                w[0].kind,
                w[0].t,
                w[1].kind,
                w[1].t
            );
        }
        let kinds = |r: &stickslip::Report| r.events.iter().map(|ev| ev.kind).collect::<Vec<_>>();
        assert_eq!(kinds(&a), kinds(&e), "{case:?}");
        for (x, y) in a.events.iter().zip(&e.events) {
            assert!((x.t - y.t).abs() < 1e-12, "{case:?}: {} vs {}", x.t, y.t);
        }
    }
}
