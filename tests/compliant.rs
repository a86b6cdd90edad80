//! The compliant model (MODEL.md §5, Eq. 8) against closed forms and
//! balance laws. Expected values are derived here, not read off the engine.

mod common;

use common::{Tol, assert_close, prop_close};
use proptest::prelude::*;

use stickslip::internals::drive::Piece;
use stickslip::internals::engine::Observer;
use stickslip::scenario::{DampingForm, DriveDirection, EngineKind, Initial, Method, ModelKind};
use stickslip::vocabulary::EventKind;
use stickslip::vocabulary::{Mode, PhysState};
use stickslip::{Report, Scenario};

fn compliant() -> Scenario {
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    s
}

fn run(s: &Scenario) -> Report {
    stickslip::run(s).unwrap_or_else(|e| panic!("run failed: {e}"))
}

/// Collects rows of the dense output: every step's end plus 7 points
/// inside, and at those, m1's acceleration by a central difference of the
/// dense output.
#[derive(Default)]
struct Dense {
    rows: Vec<(f64, Mode, PhysState, Piece)>,
    accelerations: Vec<(f64, PhysState, Piece, f64)>,
}

impl Observer for Dense {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        self.rows.push((t, mode, *x, *piece));
    }
    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        for i in 1..8 {
            let t = t0 + (t1 - t0) * f64::from(i) / 8.0;
            // At least 1e-12 t: a step cut short by an event can be 1e-13 s
            // long, and t +- delta must stay far above the ulp of t.
            let delta = (1e-4 * (t1 - t0)).max(1e-12 * t.abs());
            let x = dense(t);
            self.rows.push((t, mode, x, *piece));
            let a1 = (dense(t + delta).v1 - dense(t - delta).v1) / (2.0 * delta);
            self.accelerations.push((t, x, *piece, a1));
        }
    }
}

/// The held slider of the ringing tests: no drive, a static limit far
/// above the stack force (mu = 10, Fs = 0.72 N against kp A = 0.021 N),
/// m1 released from x1 = `a` at rest.
fn held_slider(a: f64) -> Scenario {
    let mut s = compliant();
    s.drive.amplitude = 0.0;
    s.drive.cycles = 1;
    s.drive.frequency = 5000.0;
    s.friction.mu_static = 10.0;
    s.friction.mu_kinetic = 10.0;
    s.initial = Some(Initial {
        x1: a,
        ..Default::default()
    });
    s
}

/// Runs `s`, which must stay in stick with the slider at 0, and returns
/// the largest `|x1 - closed(t)|` over its dense output (at least `rows` rows).
fn worst_ringing_error(s: &Scenario, closed: impl Fn(f64) -> f64, rows: usize) -> f64 {
    let mut dense = Dense::default();
    let r = stickslip::run_observed(s, &mut dense).unwrap();
    assert!(r.events.is_empty(), "{:?}", r.events);
    assert!(dense.rows.len() > rows, "{} rows", dense.rows.len());
    assert!(
        dense
            .rows
            .iter()
            .all(|(_, m, x, _)| *m == Mode::Stick && x.x2 == 0.0 && x.v2 == 0.0)
    );
    dense
        .rows
        .iter()
        .map(|(t, _, x, _)| (x.x1 - closed(*t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn held_slider_inertial_mass_rings_at_the_stack_frequency() {
    // Slider held by a large static limit (mu = 10, Fs = 0.72 N, while the
    // stack force stays below kp*A = 0.021 N), no drive: m1 x1'' = -P with
    // P = kp x1 + cp v1 in both damping forms (xp = 0, x2 = 0). A damped
    // oscillator: w0 = sqrt(kp/m1), zeta = cp/(2 sqrt(kp m1)), and from
    // x1(0) = A, v1(0) = 0:
    // x1 = A e^{-zeta w0 t} (cos wd t + zeta w0/wd sin wd t), wd = w0 sqrt(1 - zeta^2).
    // The adaptive engines at rtol 1e-11 are off by their global error after
    // ~40 periods (measured, of the amplitude: dopri5 1.7e-10, tsit5
    // 1.4e-10, dop853 1.1e-10, vern7 7.4e-12); the exact engine, whose
    // sub-steps this far from the static limit are double ones, by a few
    // ulps per radian over ~250 radians of phase (measured 3.7e-15). Bounds
    // 5-7x those.
    for (form, engine, method, bound) in [DampingForm::Relative, DampingForm::Elastic]
        .into_iter()
        .flat_map(|f| {
            [
                (f, EngineKind::Adaptive, Method::Dopri5, 1e-9),
                (f, EngineKind::Adaptive, Method::Tsit5, 1e-9),
                (f, EngineKind::Adaptive, Method::Vern7, 5e-11),
                (f, EngineKind::Adaptive, Method::Dop853, 5e-10),
                (f, EngineKind::Exact, Method::Dop853, 2e-14),
            ]
        })
    {
        let a = 1e-10;
        let mut s = held_slider(a);
        s.solver.engine = engine;
        s.solver.method = method;
        s.piezo.damping_form = form;
        s.solver.rtol = 1e-11;
        let (kp, cp, m1) = (s.piezo.stiffness, s.piezo.damping, s.masses.m1);
        let w0 = (kp / m1).sqrt();
        let zeta = cp / (2.0 * (kp * m1).sqrt());
        let wd = w0 * (1.0 - zeta * zeta).sqrt();
        let exact = |t: f64| {
            a * (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin())
        };
        let worst = worst_ringing_error(&s, exact, 100);
        assert_close(
            worst / a,
            0.0,
            Tol::Abs(bound),
            format_args!("{form:?} {engine:?} {method:?}: worst error over the amplitude"),
        );
    }
}

#[test]
fn exact_engine_is_exact_through_critical_and_over_damping() {
    // The held slider of the ringing test, damped at zeta = 1 (a repeated
    // eigenvalue, where a modal decomposition breaks down) and zeta = 2.
    // From x1(0) = A, v1(0) = 0, with r = -w0 (zeta -+ sqrt(zeta^2 - 1)):
    // zeta = 1: x1 = A (1 + w0 t) e^{-w0 t};
    // zeta > 1: x1 = A (r2 e^{r1 t} - r1 e^{r2 t}) / (r2 - r1).
    // The matrix exponential needs no special case: within 1e-14 of A
    // (measured 1.6e-15 at zeta = 2: 6x).
    let a = 1e-10;
    for zeta in [1.0, 2.0] {
        let mut s = held_slider(a);
        s.solver.engine = EngineKind::Exact;
        let (kp, m1) = (s.piezo.stiffness, s.masses.m1);
        s.piezo.damping = 2.0 * zeta * (kp * m1).sqrt();
        let w0 = (kp / m1).sqrt();
        let closed = |t: f64| {
            if zeta == 1.0 {
                a * (1.0 + w0 * t) * (-w0 * t).exp()
            } else {
                let root = (zeta * zeta - 1.0f64).sqrt();
                let (r1, r2) = (-w0 * (zeta - root), -w0 * (zeta + root));
                a * (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r2 - r1)
            }
        };
        let worst = worst_ringing_error(&s, closed, 20);
        assert_close(
            worst / a,
            0.0,
            Tol::Abs(1e-14),
            format_args!("zeta {zeta}: worst error over the amplitude"),
        );
    }
}

/// Mechanical energy of the compliant model: kinetic, stack strain
/// `kp e^2/2` with `e = xp - (x2 - x1)`, support springs, gravity along the
/// incline and the load's potential `load * x2`.
struct EnergyAudit {
    s: Scenario,
    /// Integral of drive power minus dissipation (dampers and friction).
    net_input: f64,
    /// Integral of |drive power| + dissipation, the scale of the balance.
    gross: f64,
    first: Option<f64>,
    last: f64,
}

impl EnergyAudit {
    fn new(s: &Scenario) -> Self {
        Self {
            s: s.clone(),
            net_input: 0.0,
            gross: 0.0,
            first: None,
            last: 0.0,
        }
    }

    fn energy(&self, piece: &Piece, t: f64, x: &PhysState) -> f64 {
        let s = &self.s;
        let (m1, m2) = (s.masses.m1, s.masses.m2);
        let e = piece.kinematics(t).xp - (x.x2 - x.x1);
        let g = s.environment.g * s.environment.incline.sin();
        0.5 * m1 * x.v1 * x.v1
            + 0.5 * m2 * x.v2 * x.v2
            + 0.5 * s.piezo.stiffness * e * e
            + 0.5 * s.supports.k1 * x.x1 * x.x1
            + 0.5 * s.supports.k3 * x.x2 * x.x2
            + g * (m1 * x.x1 + m2 * x.x2)
            + s.environment.load * x.x2
    }

    /// (drive power, dissipated power) at one instant. With e' = xp' - d':
    /// relative damper P = kp e - cp d': input kp e xp', loss cp d'^2;
    /// elastic damper P = kp e + cp e': input P xp', loss cp e'^2.
    /// Supports lose c1 v1^2 + c3 v2^2, friction Fk |v2| in slip.
    fn powers(&self, piece: &Piece, mode: Mode, t: f64, x: &PhysState) -> (f64, f64) {
        let s = &self.s;
        let k = piece.kinematics(t);
        let (kp, cp) = (s.piezo.stiffness, s.piezo.damping);
        let e = k.xp - (x.x2 - x.x1);
        let d_dot = x.v2 - x.v1;
        let e_dot = k.xp_dot - d_dot;
        let (input, damper) = match s.piezo.damping_form {
            DampingForm::Relative => (kp * e * k.xp_dot, cp * d_dot * d_dot),
            DampingForm::Elastic => ((kp * e + cp * e_dot) * k.xp_dot, cp * e_dot * e_dot),
        };
        let n = (s.masses.m1 + s.masses.m2) * s.environment.g * s.environment.incline.cos();
        let friction = match mode {
            Mode::Stick => 0.0,
            Mode::SlipForward => s.friction.mu_kinetic * n * x.v2.abs(),
            Mode::SlipBackward => {
                s.friction
                    .mu_kinetic_backward
                    .unwrap_or(s.friction.mu_kinetic)
                    * n
                    * x.v2.abs()
            }
        };
        let supports = s.supports.c1 * x.v1 * x.v1 + s.supports.c3 * x.v2 * x.v2;
        (input, damper + friction + supports)
    }
}

impl Observer for EnergyAudit {
    fn record(&mut self, t: f64, piece: &Piece, _: Mode, x: &PhysState) {
        let e = self.energy(piece, t, x);
        self.first.get_or_insert(e);
        self.last = e;
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        // 5-point Gauss-Legendre on the step: exact for degree 9, far past
        // the dense output's own order.
        const NODES: [f64; 5] = [
            -0.906_179_845_938_664,
            -0.538_469_310_105_683,
            0.0,
            0.538_469_310_105_683,
            0.906_179_845_938_664,
        ];
        const WEIGHTS: [f64; 5] = [
            0.236_926_885_056_189,
            0.478_628_670_499_366,
            0.568_888_888_888_889,
            0.478_628_670_499_366,
            0.236_926_885_056_189,
        ];
        let (mid, half) = (0.5 * (t0 + t1), 0.5 * (t1 - t0));
        for (z, w) in NODES.iter().zip(WEIGHTS) {
            let t = mid + half * z;
            let (input, loss) = self.powers(piece, mode, t, &dense(t));
            self.net_input += w * half * (input - loss);
            self.gross += w * half * (input.abs() + loss);
        }
    }
}

#[test]
fn energy_balance_in_every_mode_and_both_damping_forms() {
    // Work in = change of mechanical energy + losses, over whole runs that
    // stick, slip both ways and reverse, with supports, incline and load.
    for form in [DampingForm::Relative, DampingForm::Elastic] {
        for direction in [DriveDirection::Forward, DriveDirection::Backward] {
            let mut s = compliant();
            s.piezo.damping_form = form;
            s.drive.direction = direction;
            s.drive.cycles = 3;
            s.drive.rise_fraction = 0.05;
            s.environment.incline = 0.05;
            s.environment.load = 1e-3;
            s.supports = stickslip::scenario::Supports {
                k1: 50.0,
                c1: 0.01,
                k3: 20.0,
                c3: 0.02,
            };
            s.friction.mu_kinetic_backward = Some(0.25);
            s.solver.rtol = 1e-11;
            let mut audit = EnergyAudit::new(&s);
            let r = stickslip::run_observed(&s, &mut audit).unwrap();
            let kinds: std::collections::HashSet<_> = r.events.iter().map(|e| e.kind).collect();
            assert!(
                kinds.contains(&EventKind::StickToSlip)
                    && kinds.contains(&EventKind::SlipToStick)
                    && kinds.contains(&EventKind::Reversal),
                "{form:?} {direction:?}: {kinds:?}"
            );
            let de = audit.last - audit.first.unwrap();
            let residual = de - audit.net_input;
            // The balance holds for the exact solution; the numerical one
            // drifts by its global error, below rtol of the gross energy
            // flow (measured: 1.1e-12 at rtol 1e-11; 9x).
            assert_close(
                residual / audit.gross,
                0.0,
                Tol::Abs(s.solver.rtol),
                format_args!("{form:?} {direction:?}: residual over the gross flow"),
            );
        }
    }
}

#[test]
fn rigid_limit_as_the_stack_stiffens() {
    // As kp grows with the damping ratio held (cp = 2 zeta sqrt(kp mu),
    // mu = m1 m2/M), the stack's ringing (period ~ 1/sqrt(kp)) dies faster
    // and the compliant steady step approaches the rigid one (2.3001 um,
    // derived in tests/closed_forms.rs). Below kp ~ 1e10 the number of
    // reversals per cycle changes with kp, so the gap is not monotone there
    // (measured: 8.9e-4 at 2e8, 4.2e-3 at 2e9); from 2e10 on each cycle reads
    // impulse-like, reversal, stick, and the gap falls like 1/sqrt(kp).
    let rigid = run(&Scenario::table1()).steady_step;
    let base = compliant();
    let mu = base.masses.m1 * base.masses.m2 / (base.masses.m1 + base.masses.m2);
    let zeta = base.piezo.damping / (2.0 * (base.piezo.stiffness * mu).sqrt());
    let mut gaps = Vec::new();
    for kp in [2.083e10, 2.083e11, 2.083e12] {
        let mut s = base.clone();
        s.piezo.stiffness = kp;
        s.piezo.damping = 2.0 * zeta * (kp * mu).sqrt();
        s.drive.cycles = 4;
        let r = run(&s);
        assert!(r.settled, "kp = {kp:e} not settled");
        gaps.push((r.steady_step - rigid).abs() / rigid);
    }
    for w in gaps.windows(2) {
        // A decade of kp is sqrt(10) = 3.2 in the ringing time scale.
        let ratio = w[0] / w[1];
        assert!(
            (2.0..6.0).contains(&ratio),
            "gap ratio per decade {ratio}: {gaps:?}"
        );
    }
    assert_close(
        gaps[2],
        0.0,
        Tol::Abs(1e-6),
        format_args!("gap at 2.083e12: {gaps:?}"),
    );
}

#[test]
fn static_equilibrium_start_on_an_incline() {
    // Without `initial`, the stack carries m1's weight: x1 = -m1 g sin(th)/(kp + k1).
    // Undriven, nothing then moves: no events, every step zero.
    let mut s = compliant();
    s.drive.amplitude = 0.0;
    s.environment.incline = 0.1;
    s.supports.k1 = 100.0;
    s.drive.cycles = 2;
    let mut dense = Dense::default();
    let r = stickslip::run_observed(&s, &mut dense).unwrap();
    assert!(r.events.is_empty());
    let x1 = -s.masses.m1 * 9.81 * 0.1f64.sin() / (s.piezo.stiffness + 100.0);
    for (_, _, x, _) in &dense.rows {
        // Measured: exact to the bit; 4 ulps for a different rounding order.
        assert_close(x.x1, x1, Tol::Rel(4.0 * f64::EPSILON), "x1 at rest");
        assert_eq!(x.x2, 0.0);
    }
}

#[test]
fn a_reversal_at_rounding_level_is_not_undone_at_once() {
    // Soak seed 99 (compliant_invariants): a backward drive whose slider
    // reverses at 1.1723 ms with v2 = -8.8e-20 m/s, zero to the rounding of
    // v2 = (q + m1 w)/M, then slips back for 37 ns before it sticks. The
    // first step's first guard sample was already past the return to rest,
    // and the search from the mode's start stopped one ulp after it, on
    // the rounding: a slip that "ended" at once, with v2 = 0 in slip. The
    // exact engine (an independent method) gives the reference: 29 events,
    // reversal, slip_to_stick 37 ns later, stick_to_slip.
    let mut s = compliant();
    let (m1, m2, kp, zeta) = (
        0.0037681992557464464,
        0.005852538388209644,
        273773926.07415307,
        0.10457749352531247,
    );
    s.masses.m1 = m1;
    s.masses.m2 = m2;
    s.drive.amplitude = 57.294821657228155;
    s.drive.cycles = 2;
    s.drive.direction = DriveDirection::Backward;
    s.piezo.stiffness = kp;
    s.piezo.damping = 2.0 * zeta * (kp * m1 * m2 / (m1 + m2)).sqrt();
    s.friction.mu_static = 0.395850195113815;
    s.friction.mu_kinetic = 0.395850195113815;
    s.environment.incline = -0.08479011213492799;
    s.solver.rtol = 1e-12;
    let mut dense = Dense::default();
    let adaptive = stickslip::run_observed(&s, &mut dense).unwrap();
    s.solver.engine = EngineKind::Exact;
    let exact = run(&s);
    assert_eq!(adaptive.events.len(), exact.events.len());
    for (a, x) in adaptive.events.iter().zip(&exact.events) {
        assert_eq!(a.kind, x.kind, "at {}", x.t);
        // Measured 9.3e-16 s: 5x.
        assert_close(a.t, x.t, Tol::Abs(5e-15), "event time");
    }
    // Every slip row off an event instant moves in its direction.
    let event_times: Vec<f64> = adaptive.events.iter().map(|e| e.t).collect();
    for (t, mode, x, _) in &dense.rows {
        let at_event = event_times.binary_search_by(|e| e.total_cmp(t)).is_ok();
        match mode {
            Mode::SlipForward => assert!(at_event || x.v2 > 0.0, "v2 = {} at {t}", x.v2),
            Mode::SlipBackward => assert!(at_event || x.v2 < 0.0, "v2 = {} at {t}", x.v2),
            Mode::Stick => {}
        }
    }
}

proptest! {
    #![proptest_config(common::cases(24))]

    /// Stick holds the slider still with |F2| <= Fs; slip keeps the sign of
    /// v2; events strictly increase; and the solution obeys m1's equation:
    /// the stack's elastic force kp (xp - d) equals -m1 a1 - k1 x1 - c1 v1
    /// - m1 g sin(th) minus the damper force, with a1 from the dense output.
    #[test]
    fn compliant_invariants(
        m1 in 2e-3..8e-3f64, m2 in 2e-3..8e-3f64, amplitude in 40.0..150.0f64,
        kp in 5e7..3e8f64, zeta in 0.03..0.2f64, elastic in any::<bool>(),
        backward in any::<bool>(), mu in 0.15..0.4f64, incline in -0.1..0.1f64,
    ) {
        let mut s = compliant();
        s.masses.m1 = m1;
        s.masses.m2 = m2;
        s.drive.amplitude = amplitude;
        s.drive.cycles = 2;
        s.drive.direction = if backward { DriveDirection::Backward } else { DriveDirection::Forward };
        s.piezo.stiffness = kp;
        s.piezo.damping = 2.0 * zeta * (kp * m1 * m2 / (m1 + m2)).sqrt();
        s.piezo.damping_form = if elastic { DampingForm::Elastic } else { DampingForm::Relative };
        s.friction.mu_static = mu;
        s.friction.mu_kinetic = mu;
        s.environment.incline = incline;
        // Tight, so that the dense output's derivative (for a1) is good to 1e-5.
        s.solver.rtol = 1e-12;
        let mut dense = Dense::default();
        let r = stickslip::run_observed(&s, &mut dense).unwrap();
        for w in r.events.windows(2) {
            prop_assert!(w[1].t > w[0].t);
        }
        let fs = mu * (m1 + m2) * 9.81 * incline.cos();
        let g = 9.81 * incline.sin();
        let cp = s.piezo.damping;
        let event_times: Vec<f64> = r.events.iter().map(|e| e.t).collect();
        let mut held: Option<f64> = None;
        for (t, mode, x, piece) in &dense.rows {
            let k = piece.kinematics(*t);
            let d_dot = x.v2 - x.v1;
            let damper = if elastic { cp * (k.xp_dot - d_dot) } else { -cp * d_dot };
            let elastic_force = kp * (k.xp - (x.x2 - x.x1));
            let at_event = event_times.binary_search_by(|e| e.total_cmp(t)).is_ok();
            match mode {
                Mode::Stick => {
                    prop_assert_eq!(x.v2, 0.0);
                    prop_assert_eq!(x.x2, *held.get_or_insert(x.x2));
                    // F2 with v2 = 0 (no supports, no load).
                    let f2 = elastic_force + if elastic { cp * (k.xp_dot + x.v1) } else { cp * x.v1 } - m2 * g;
                    // At an event instant the row is the bracket's far side, just past Fs.
                    prop_assert!(at_event || f2.abs() <= fs * (1.0 + 1e-9), "t = {}: |F2| = {} > Fs = {}", t, f2.abs(), fs);
                }
                Mode::SlipForward => { held = None; prop_assert!(at_event || x.v2 > 0.0, "v2 = {} at {}", x.v2, t); }
                Mode::SlipBackward => { held = None; prop_assert!(at_event || x.v2 < 0.0, "v2 = {} at {}", x.v2, t); }
            }
            prop_assert!(elastic_force.is_finite() && damper.is_finite());
        }
        // m1 a1 = -P - m1 g sin(th) (no supports), so the stack's elastic
        // force kp e, e = xp - (x2 - x1), is P minus the damper with
        // P = -m1 (a1 + g). a1 comes from differentiating the dense output,
        // whose error is relative to the whole solution: compare against the
        // run's peak stack force (measured at rtol 1e-12: typically 1e-7 of
        // it, up to 1.2e-5 in the first steps after a drive jump; bound 4x
        // that). A wrong sign, term or damping form would miss by far more.
        let stack = |t: f64, x: &PhysState, piece: &Piece, a1: f64| {
            let k = piece.kinematics(t);
            let d_dot = x.v2 - x.v1;
            let damper = if elastic { cp * (k.xp_dot - d_dot) } else { -cp * d_dot };
            (kp * (k.xp - (x.x2 - x.x1)), -m1 * (a1 + g) - damper)
        };
        let peak = dense.accelerations.iter().map(|(t, x, p, a)| stack(*t, x, p, *a).1.abs()).fold(0.0, f64::max);
        for (t, x, piece, a1) in &dense.accelerations {
            let (from_strain, from_motion) = stack(*t, x, piece, *a1);
            prop_close(from_strain / peak, from_motion / peak, Tol::Abs(5e-5), format_args!("t = {t}: kp e against P - damper, over the peak"))?;
        }
    }
}

/// Records, on a run that never leaves stick, the largest stack force on
/// the held slider and the first time it exceeds `threshold`, from the
/// dense output (bisection inside the step where it first does).
struct HeldForce {
    kp: f64,
    cp: f64,
    threshold: f64,
    peak: f64,
    first_above: Option<f64>,
}

impl HeldForce {
    fn force(&self, piece: &Piece, t: f64, x: &PhysState) -> f64 {
        // F2 = P with v2 = 0, relative damper, no supports or load.
        let k = piece.kinematics(t);
        self.kp * (k.xp - (x.x2 - x.x1)) - self.cp * (x.v2 - x.v1)
    }
}

impl Observer for HeldForce {
    fn record(&mut self, _: f64, _: &Piece, _: Mode, _: &PhysState) {}
    fn step(&mut self, piece: &Piece, _: Mode, t0: f64, t1: f64, dense: &dyn Fn(f64) -> PhysState) {
        let (kp, cp) = (self.kp, self.cp);
        let f = |t: f64| {
            HeldForce {
                kp,
                cp,
                threshold: 0.0,
                peak: 0.0,
                first_above: None,
            }
            .force(piece, t, &dense(t))
        };
        let n = 64;
        let mut prev = t0;
        for i in 1..=n {
            let t = t0 + (t1 - t0) * f64::from(i) / f64::from(n);
            let v = f(t);
            self.peak = self.peak.max(v.abs());
            if self.first_above.is_none() && v.abs() > self.threshold {
                let (mut lo, mut hi) = (prev, t);
                for _ in 0..100 {
                    let mid = 0.5 * (lo + hi);
                    if f(mid).abs() > self.threshold {
                        hi = mid
                    } else {
                        lo = mid
                    }
                }
                self.first_above = Some(hi);
            }
            prev = t;
        }
    }
}

#[test]
fn grazing_touch_near_the_threshold_is_found_at_every_tolerance() {
    // Held (mu = 10), the slider's stack force is linear in the drive
    // amplitude, so from one held run at 1 mV the threshold amplitude is
    // U* = 1 mV * Fs / max|F2(1 mV)|. Just above it |F2| passes Fs for about a
    // microsecond and moves the slider by ~1e-14 m: a real stick-slip-stick
    // graze that must be found at every tolerance, and whose start must be
    // where the held force first reaches Fs.
    let fs = 0.3 * (3.14e-3 + 4.18e-3) * 9.81;
    let mut held = compliant();
    held.drive.cycles = 1;
    held.drive.amplitude = 1e-3;
    held.friction.mu_static = 10.0;
    held.friction.mu_kinetic = 10.0;
    held.solver.rtol = 1e-12;
    let mut probe = HeldForce {
        kp: held.piezo.stiffness,
        cp: held.piezo.damping,
        threshold: f64::INFINITY,
        peak: 0.0,
        first_above: None,
    };
    let r = stickslip::run_observed(&held, &mut probe).unwrap();
    assert!(r.events.is_empty());
    let u_star = 1e-3 * fs / probe.peak;
    assert!((0.005..0.02).contains(&u_star), "threshold {u_star} V");

    let below = {
        let mut s = compliant();
        s.drive.cycles = 1;
        s.drive.amplitude = 0.99 * u_star;
        s
    };
    assert!(
        run(&below).events.is_empty(),
        "below the threshold nothing moves"
    );

    let u = 1.01 * u_star;
    // Where the held force at amplitude u first reaches Fs (linearity again).
    let mut start = HeldForce {
        threshold: fs * 1e-3 / u,
        peak: 0.0,
        first_above: None,
        ..probe
    };
    stickslip::run_observed(&held, &mut start).unwrap();
    let t_touch = start
        .first_above
        .expect("the held force passes Fs just above U*");
    // The touch's time against the held force's, by rtol (measured 7.3e-16,
    // 5.0e-16, 5.2e-15 and 1.9e-11 s): 5-10x.
    for (rtol, dt) in [(1e-12, 5e-15), (1e-10, 5e-15), (1e-8, 3e-14), (1e-6, 1e-10)] {
        let mut s = compliant();
        s.drive.cycles = 1;
        s.drive.amplitude = u;
        s.solver.rtol = rtol;
        let r = run(&s);
        let kinds: Vec<_> = r.events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [EventKind::StickToSlip, EventKind::SlipToStick],
            "rtol {rtol}"
        );
        let (t0, t1) = (r.events[0].t, r.events[1].t);
        assert!(
            t1 - t0 > 1e-7 && t1 - t0 < 5e-6,
            "rtol {rtol}: slip lasts {:e} s",
            t1 - t0
        );
        assert_close(
            t0,
            t_touch,
            Tol::Abs(dt),
            format_args!("rtol {rtol}: touch against where the held force reaches Fs"),
        );
        let moved = r.cycles[0].step.abs();
        assert!(
            moved > 1e-16 && moved < 1e-12,
            "rtol {rtol}: moved {moved:e} m"
        );
    }
}

#[test]
fn dopri5_and_dop853_agree_event_for_event() {
    // Two integrators of different orders and step sequences, both at tight
    // tolerance, must see the same events and the same periodic step on the
    // compliant Table 1 case (kp 2.083e8, cp 61.1, 150 V, 1 kHz).
    let with = |method, rtol| {
        let mut s = compliant();
        s.solver.method = method;
        s.solver.rtol = rtol;
        run(&s)
    };
    let high = with(Method::Dop853, 1e-12);
    let low = with(Method::Dopri5, 1e-11);
    assert_close(
        low.steady_step,
        high.steady_step,
        Tol::Rel(2e-10),
        "dopri5 against dop853: steady step",
    );
    assert_eq!(high.events.len(), low.events.len());
    // Measured: steady steps agree to 3.6e-11 relative (dopri5's rtol
    // 1e-11 sets it), event times to 1.7e-13 s, positions to 6.3e-16 m.
    // Bounds 5-6x those.
    for (a, b) in high.events.iter().zip(&low.events) {
        assert_eq!((a.kind, a.mode), (b.kind, b.mode), "at t = {}", a.t);
        assert_close(b.t, a.t, Tol::Abs(1e-12), "event time");
        assert_close(b.x2, a.x2, Tol::Abs(3e-15), "event position");
    }
}

#[test]
fn elastic_damper_impulse_makes_tau_zero_the_limit_of_small_tau() {
    // With the Kelvin-Voigt damper cp (xp' - d'), a jump of xp (tau = 0)
    // is an impulse cp * delta(xp) on the masses. With it, the ideal edge
    // is the limit of ever faster RC charging: R = 1e-3 ohm (tau = 0.18 ns)
    // and R = 0 give the same steady step (measured: 1.1e-7 relative apart,
    // bound 5x that; without the impulse they were 1.7e-4 apart).
    let with_r = |r: f64| {
        let mut s = compliant();
        s.piezo.damping_form = DampingForm::Elastic;
        s.piezo.resistance = r;
        run(&s)
    };
    let (fast, ideal) = (with_r(1e-3), with_r(0.0));
    assert_eq!(ideal.events[0].kind, EventKind::Impulse);
    assert_close(
        fast.steady_step,
        ideal.steady_step,
        Tol::Rel(5e-7),
        "steady step, R = 1e-3 against R = 0",
    );
}

#[test]
fn far_from_the_origin_nothing_changes() {
    // Without supports the model is invariant under a uniform shift of both
    // masses. Started 1 m from the origin (with the same stack length), the
    // steps may differ only by rounding (measured 1.3e-14 relative, bound
    // 7x: steps are measured from each cycle's start, not as differences
    // of positions near 1 m, whose ulp, 2.2e-16 m, is 1e-10 of a step),
    // and the run must cost the same steps (the stack force is computed
    // from the stack's length change, never from x2 - x1 near 1 m).
    let at = |offset: f64| {
        let mut s = compliant();
        s.initial = Some(Initial {
            x1: offset,
            x2: offset,
            ..Default::default()
        });
        run(&s)
    };
    let (near, far) = (at(0.0), at(1.0));
    assert_close(
        far.steady_step,
        near.steady_step,
        Tol::Rel(1e-13),
        "steady step 1 m out",
    );
    assert_eq!(near.events.len(), far.events.len());
    let ratio = far.stats.steps_accepted as f64 / near.stats.steps_accepted as f64;
    assert!(
        (0.99..1.01).contains(&ratio),
        "steps {} vs {}",
        far.stats.steps_accepted,
        near.stats.steps_accepted
    );
}
