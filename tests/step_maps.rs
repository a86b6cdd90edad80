//! DOP853's step maps (`model::LinearForm`): a linear system's step
//! taken as one product must be the step its stages give, to rounding, and
//! must keep what the stages keep exactly (a held slider, a state at rest).
//!
//! Expected values: the evaluated stages of the same DOP853 (the system with
//! its linear form hidden), and closed forms (a ramp's and an exponential's
//! integrals, the oscillator's rotation).

use nalgebra::{SMatrix, SVector, Vector2};

use stickslip::Scenario;
use stickslip::internals::drive::{Drive, Piece};
use stickslip::internals::integrators::{
    Dop853, Integrator, LADDER_PER_OCTAVE, Ladder, OdeSystem, StepOutcome, Tolerance,
};
use stickslip::internals::model::LinearForm;
use stickslip::internals::model::{Compliant, HybridModel, Rigid};
use stickslip::scenario::ModelKind;
use stickslip::vocabulary::{Mode, PhysState};

/// A model's mode on a piece, with its linear form.
struct ModeSystem<'a, M, const N: usize> {
    model: &'a M,
    mode: Mode,
    piece: &'a Piece,
    form: LinearForm<N>,
}

impl<M: HybridModel<N>, const N: usize> OdeSystem<N> for ModeSystem<'_, M, N> {
    fn rhs(&self, s: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.rhs(self.mode, self.piece, s, y)
    }
    fn linear(&self) -> Option<&LinearForm<N>> {
        Some(&self.form)
    }
}

/// The same system with its linear form hidden: DOP853 evaluates its stages.
struct Evaluated<'a, S>(&'a S);

impl<const N: usize, S: OdeSystem<N>> OdeSystem<N> for Evaluated<'_, S> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.0.rhs(t, y)
    }
}

/// A closure system with a given linear form.
struct Formed<F, const N: usize>(F, LinearForm<N>);

impl<F: Fn(f64, &SVector<f64, N>) -> SVector<f64, N>, const N: usize> OdeSystem<N>
    for Formed<F, N>
{
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        (self.0)(t, y)
    }
    fn linear(&self) -> Option<&LinearForm<N>> {
        Some(&self.1)
    }
}

/// Both outcomes of one step from `(s0, y0)` over rung `k`: by the maps and
/// by the stages. Returns them with each integrator, for the dense output.
fn both<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    s0: f64,
    y0: &SVector<f64, N>,
    k: i32,
    tol: &Tolerance<N>,
) -> [(StepOutcome<N>, Dop853<N>); 2] {
    let s1 = s0 + Ladder::length(k);
    let mut mapped = Dop853::<N>::new();
    let a = mapped.try_step(sys, s0, y0, s1, tol);
    let mut evaluated = Dop853::<N>::new();
    let b = evaluated.try_step(&Evaluated(sys), s0, y0, s1, tol);
    [(a, mapped), (b, evaluated)]
}

/// Rounding of a step's result: the two evaluations sum the same terms in
/// other orders, and DOP853's weights reach ~40 over 12 stages, so each
/// component may differ by some hundreds of ulps of the larger of its start
/// and the step's largest increment. `1e3 eps` of that.
fn rounding_close<const N: usize>(
    a: &SVector<f64, N>,
    b: &SVector<f64, N>,
    y0: &SVector<f64, N>,
) -> bool {
    let increment = (a - y0).amax().max((b - y0).amax());
    (0..N).all(|i| (a[i] - b[i]).abs() <= 1e3 * f64::EPSILON * (y0[i].abs() + increment))
}

/// Checks one (system, start, rung): same verdict, same state to rounding,
/// same dense output to rounding, and the next step on the rung below (or
/// beside, where rounding moves the proposal across a rung) the evaluated
/// proposal. The proposals are compared only where the error estimate is
/// above rounding: a step grown by at most 2 had `err = (0.9/fac)^8 >=
/// 1.6e-3` of a 1e-10 tolerance, over 1e-13 of the state, some 700 ulps;
/// below that both estimates are rounding, and so are their proposals.
fn check_step<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    s0: f64,
    y0: &SVector<f64, N>,
    k: i32,
    tol: &Tolerance<N>,
    what: &str,
) -> bool {
    let [(a, mapped), (b, evaluated)] = both(sys, s0, y0, k, tol);
    let h = Ladder::length(k);
    let close_rung = |hm: f64, he: f64| {
        let (km, _) = Ladder::floor(hm).unwrap();
        let (ke, _) = Ladder::floor(he).unwrap();
        hm == Ladder::length(km) && (he > 2.0 * h || (km - ke).abs() <= 1)
    };
    match (a, b) {
        (
            StepOutcome::Accepted { y: ya, h_next: ha },
            StepOutcome::Accepted { y: yb, h_next: hb },
        ) => {
            assert!(rounding_close(&ya, &yb, y0), "{what}: {ya} vs {yb}");
            assert!(close_rung(ha, hb), "{what}: next step {ha} vs {hb}");
            for i in 1..8 {
                let s = s0 + h * f64::from(i) / 8.0;
                let (da, db) = (mapped.dense(s), evaluated.dense(s));
                assert!(
                    rounding_close(&da, &db, y0),
                    "{what}: dense at {s}: {da} vs {db}"
                );
            }
            true
        }
        (StepOutcome::Rejected { h_next: ha }, StepOutcome::Rejected { h_next: hb }) => {
            assert!(close_rung(ha, hb), "{what}: retry {ha} vs {hb}");
            false
        }
        _ => panic!("{what}: verdicts differ: {a:?} vs {b:?}"),
    }
}

/// Compliant Table 1 (or its rigid model) and a spread of physical states.
fn states(model: ModelKind) -> Vec<PhysState> {
    let base = match model {
        ModelKind::Compliant => PhysState {
            x1: -1.2e-6,
            v1: 0.31,
            x2: 3.3e-6,
            v2: 0.07,
        },
        ModelKind::Rigid => PhysState {
            x1: -2.0e-6,
            v1: 0.12,
            x2: 4.1e-5,
            v2: 0.05,
        },
    };
    vec![
        base,
        PhysState {
            v2: -base.v2,
            ..base
        },
        PhysState {
            x2: 0.02,
            x1: 0.02 - 5e-6,
            ..base
        },
        PhysState {
            v1: 1e-9,
            v2: 1e-12,
            ..base
        },
    ]
}

/// Every mode, on the first pieces of a few drives, from starts inside and
/// past the RC transient, over rungs from 0.1 us to 72 us, at a tolerance
/// that accepts some and rejects others: the maps agree with the stages.
fn check_model<M: HybridModel<N>, const N: usize>(kind: ModelKind, new: impl Fn(&Scenario) -> M) {
    let mut accepted = 0;
    let mut rejected = 0;
    // (rise fraction, tau = 0, supports): the rigid slip ODE feels the
    // drive only through supports.
    for (shape_rise, tau_zero, supports) in [
        (0.0, false, false),
        (0.3, false, false),
        (0.0, true, false),
        (0.0, false, true),
    ] {
        let mut s = Scenario::table1();
        s.model = kind;
        s.drive.rise_fraction = shape_rise;
        if tau_zero {
            s.piezo.resistance = 0.0;
        }
        if supports {
            (s.supports.k1, s.supports.c1) = (2e4, 1.0);
            (s.supports.k3, s.supports.c3) = (50.0, 0.1);
        }
        let model = new(&s);
        let drive = Drive::new(&s.drive, &s.piezo);
        let first = drive.first_piece();
        let second = drive.next_piece(&first).unwrap();
        for piece in [first, second] {
            for mode in [Mode::Stick, Mode::SlipForward, Mode::SlipBackward] {
                let form = model.linear_form(mode, &piece).unwrap();
                let sys = ModeSystem {
                    model: &model,
                    mode,
                    piece: &piece,
                    form,
                };
                let tol = Tolerance {
                    rtol: 1e-10,
                    atol: model.error_scale(mode) * 1e-16,
                };
                for x in states(kind) {
                    for s0 in [0.0, 3.0 * s.tau(), 45.0 * s.tau().max(1e-6)] {
                        let y0 = model.coords(mode, &piece, s0, &x);
                        for k in [-372, -360, -340, -300, -250, -220] {
                            // Rungs 2^(k/16) s: 0.1 us to 72 us.
                            let what = format!(
                                "{kind:?} {mode:?} rise {shape_rise} tau0 {tau_zero} supports {supports} seg {} s0 {s0:e} k {k}",
                                piece.segment
                            );
                            if check_step(&sys, s0, &y0, k, &tol, &what) {
                                accepted += 1;
                            } else {
                                rejected += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    // Both verdicts were compared.
    assert!(
        accepted > 50 && rejected > 20,
        "{accepted} accepted, {rejected} rejected"
    );
}

#[test]
fn compliant_steps_by_maps_match_evaluated_stages() {
    check_model::<Compliant, 4>(ModelKind::Compliant, Compliant::of);
}

#[test]
fn rigid_steps_by_maps_match_evaluated_stages() {
    check_model::<Rigid, 2>(ModelKind::Rigid, Rigid::of);
}

#[test]
fn rungs_span_octaves_in_sixteen_steps() {
    // The rungs used above: 2^(k/16) s.
    assert_eq!(LADDER_PER_OCTAVE, 16);
    let h = Ladder::length(-320);
    assert_eq!(h, 2f64.powi(-20));
    assert!((Ladder::length(-372) - 2f64.powf(-372.0 / 16.0)).abs() < 1e-15 * h);
}

#[test]
fn drive_columns_integrate_a_ramp_and_a_transient() {
    // y0' = s (the ramp), y1' = gamma exp(-s/tau) (the transient), no state
    // coupling: y0 = s^2/2 and y1 = gamma tau (1 - exp(-s/tau)) from zero.
    // DOP853 integrates the ramp exactly (a polynomial far below its
    // order); the transient to its tolerance. Only the maps are used after
    // the first step (every step is the same rung), so this checks the
    // drive's shift `Phi(u)` and the residual form against closed forms.
    let tau = 1.08e-5;
    let gamma = -150.0;
    let mut f = SMatrix::<f64, 2, 3>::zeros();
    f[(0, 1)] = 1.0;
    f[(1, 2)] = 1.0;
    let form = LinearForm {
        a: SMatrix::zeros(),
        f,
        inv_tau: 1.0 / tau,
        gamma,
    };
    let sys = Formed(
        |s: f64, _: &Vector2<f64>| Vector2::new(s, gamma * (-s / tau).exp()),
        form,
    );
    let tol = Tolerance {
        rtol: 1e-11,
        atol: Vector2::repeat(1e-20),
    };
    let (k, h) = Ladder::floor(0.1 * tau).unwrap();
    let mut dop = Dop853::<2>::new();
    let mut y = Vector2::zeros();
    let mut s = 0.0;
    for _ in 0..200 {
        let s1 = s + Ladder::length(k);
        match dop.try_step(&sys, s, &y, s1, &tol) {
            StepOutcome::Accepted { y: y1, .. } => y = y1,
            StepOutcome::Rejected { .. } => panic!("a 0.1 tau step is rejected at {s}"),
        }
        s = s1;
    }
    let ramp = s * s / 2.0;
    let transient = gamma * tau * -(-s / tau).exp_m1();
    assert!((y[0] - ramp).abs() <= 1e-13 * ramp, "{} vs {ramp}", y[0]);
    // 200 steps each within the tolerance (1e-11) of the transient's scale.
    assert!(
        (y[1] - transient).abs() <= 200.0 * 1e-11 * transient.abs(),
        "{} vs {transient}",
        y[1]
    );
    // After the first, every step came from one map: 200 evaluations of f0
    // and one build of (2 + 2) columns of 16 stages.
    assert_eq!(dop.rhs_evaluations(), 200 + 4 * 16, "h = {h}");
}

#[test]
fn oscillator_by_maps_keeps_its_rotation() {
    // y' = (y1, -w^2 y0) from (1, 0): y = (cos ws, -w sin ws). Steps of a
    // twelfth of a period at rtol 1e-10, by maps, for 20 periods: within
    // the tolerance times the steps (240) of the closed form.
    let w = 2.0 * std::f64::consts::PI * 54e3;
    let mut a = SMatrix::<f64, 2, 2>::zeros();
    a[(0, 1)] = 1.0;
    a[(1, 0)] = -w * w;
    let form = LinearForm {
        a,
        f: SMatrix::zeros(),
        inv_tau: 0.0,
        gamma: 0.0,
    };
    let sys = Formed(
        |_: f64, y: &Vector2<f64>| Vector2::new(y[1], -w * w * y[0]),
        form,
    );
    let tol = Tolerance {
        rtol: 1e-10,
        atol: Vector2::new(1e-16, 1e-16 * w),
    };
    let mut dop = Dop853::<2>::new();
    let (mut s, mut y) = (0.0, Vector2::new(1.0, 0.0));
    let mut h = Ladder::round_down(1.0 / 54e3 / 12.0);
    let mut steps = 0;
    while s < 20.0 / 54e3 {
        match dop.try_step(&sys, s, &y, s + h, &tol) {
            StepOutcome::Accepted { y: y1, h_next } => {
                (s, y) = (s + h, y1);
                steps += 1;
                assert_eq!(Ladder::round_down(h_next), h_next, "off the ladder");
                h = h_next;
            }
            StepOutcome::Rejected { h_next } => h = h_next,
        }
    }
    let exact = Vector2::new((w * s).cos(), -w * (w * s).sin());
    assert!(
        (y[0] - exact[0]).abs() <= 1e-10 * steps as f64,
        "{} vs {}",
        y[0],
        exact[0]
    );
    assert!((y[1] - exact[1]).abs() <= 1e-10 * steps as f64 * w);
}

#[test]
fn a_held_slider_stays_put_bit_for_bit() {
    // In stick the slider's row of the compliant ODE is zero: x2 must come
    // out of every mapped step exactly as it went in, v2 (the 4th
    // coordinate) exactly zero.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    let model = Compliant::of(&s);
    let drive = Drive::new(&s.drive, &s.piezo);
    let piece = drive.first_piece();
    let form = model.linear_form(Mode::Stick, &piece).unwrap();
    let sys = ModeSystem {
        model: &model,
        mode: Mode::Stick,
        piece: &piece,
        form,
    };
    let tol = Tolerance {
        rtol: 1e-10,
        atol: model.error_scale(Mode::Stick) * 1e-16,
    };
    let x = PhysState {
        x1: 1.234e-3 - 2e-6,
        v1: 0.2,
        x2: 1.234e-3,
        v2: 0.0,
    };
    let mut y = model.coords(Mode::Stick, &piece, 0.0, &x);
    let mut dop = Dop853::<4>::new();
    let (mut t, mut h) = (0.0, Ladder::round_down(1e-7));
    let mut taken = 0;
    while taken < 300 {
        match dop.try_step(&sys, t, &y, t + h, &tol) {
            StepOutcome::Accepted { y: y1, h_next } => {
                assert_eq!(y1[2], x.x2, "x2 moved at step {taken}");
                assert_eq!(y1[3], 0.0);
                (t, y, h) = (t + h, y1, h_next);
                taken += 1;
            }
            StepOutcome::Rejected { h_next } => h = h_next,
        }
    }
    // The maps were used: fewer evaluations than the stages' 12 a step
    // (one a step, and 6 x 16 for each rung met).
    assert!(
        dop.rhs_evaluations() < 12 * 300,
        "{}",
        dop.rhs_evaluations()
    );
}

#[test]
fn a_step_covers_its_interval_not_its_rung() {
    // y' = c from any start: y1 - y0 = c (t1 - t0) exactly, whatever the
    // method. The engine steps from s0 to s1 = s0 + h for a rung h, and
    // s1 - s0 differs from h by the rounding of the sum; a map of the rung
    // alone would integrate h instead, a shift against the clock of up to
    // an ulp of s a step (it drifted compliant runs 5.8e-15 m off the exact
    // engine over a 0.7 ms slip). The step's end derivative makes it up.
    let c = 3.0e3;
    let mut f = SMatrix::<f64, 2, 3>::zeros();
    f[(0, 0)] = c;
    let form = LinearForm {
        a: SMatrix::zeros(),
        f,
        inv_tau: 0.0,
        gamma: 0.0,
    };
    let sys = Formed(|_: f64, _: &Vector2<f64>| Vector2::new(c, 0.0), form);
    let tol = Tolerance {
        rtol: 1e-10,
        atol: Vector2::repeat(1e-16),
    };
    let mut off_rung = 0;
    for (i, s0) in [1.1e-4, 3.3e-4, 6.1e-4, 8.9e-4].into_iter().enumerate() {
        for k in [-380, -372, -360] {
            let s1 = s0 + Ladder::length(k);
            let h = s1 - s0;
            if h != Ladder::length(k) {
                off_rung += 1;
            }
            let y0 = Vector2::new(1e-6 * i as f64, 0.0);
            let mut dop = Dop853::<2>::new();
            let StepOutcome::Accepted { y, .. } = dop.try_step(&sys, s0, &y0, s1, &tol) else {
                panic!("a constant derivative is integrated exactly");
            };
            let expected = c * h;
            assert!(
                ((y[0] - y0[0]) - expected).abs() <= 4.0 * f64::EPSILON * (y0[0] + expected),
                "s0 {s0}, k {k}: {} vs {expected}",
                y[0] - y0[0]
            );
        }
    }
    // The case the correction is for did occur.
    assert!(off_rung >= 4, "{off_rung} steps off their rung");
}
