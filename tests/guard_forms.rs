//! Every guard as an affine form (`HybridModel::guard_form`, which the
//! adaptive engine samples along its dense output) must be the guard the
//! model defines, to rounding: on both models, every mode and guard, over
//! random devices, drive pieces, times and states.
//!
//! Expected values: the model's own guard inputs (`slider_velocity`,
//! `nonfriction_force` and the friction limits), which compute the forces
//! directly; the forms come from the exact engine's functionals of the
//! augmented state, an independent derivation of the same forces.

mod common;

use common::{Tol, assert_close, prop_close};

use proptest::prelude::*;

use stickslip::Scenario;
use stickslip::internals::drive::Drive;
use stickslip::internals::model::Guard;
use stickslip::internals::model::{Compliant, HybridModel, Rigid};
use stickslip::scenario::{DampingForm, DriveDirection, ModelKind};
use stickslip::vocabulary::Direction;
use stickslip::vocabulary::{Mode, PhysState};

/// A random device: the drive's shape, the stack's damping form and
/// everything that enters a guard (supports, incline, load, asymmetric
/// friction, `tau = 0`).
fn device() -> impl Strategy<Value = Scenario> {
    (
        (
            any::<bool>(),
            any::<bool>(),
            prop_oneof![Just(0.0), 0.001..0.3f64],
            any::<bool>(),
            prop_oneof![Just(0.0), 10.0..200.0f64],
            30.0..200.0f64,
        ),
        (
            1e-3..1e-2f64,
            1e-3..1e-2f64,
            -0.2..0.2f64,
            -5e-3..5e-3f64,
            (0.0..200.0f64, 0.0..0.05f64, 0.0..500.0f64, 0.0..0.05f64),
            (0.1..0.5f64, 1.0..1.5f64, 0.8..1.2f64),
        ),
    )
        .prop_map(
            |(
                (compliant, elastic, rise, backward, resistance, amplitude),
                (m1, m2, incline, load, (k1, c1, k3, c3), (mu_k, ratio, asymmetry)),
            )| {
                let mut s = Scenario::table1();
                if compliant {
                    s.model = ModelKind::Compliant;
                }
                if elastic {
                    s.piezo.damping_form = DampingForm::Elastic;
                }
                s.drive.rise_fraction = rise;
                if backward {
                    s.drive.direction = DriveDirection::Backward;
                }
                s.piezo.resistance = resistance;
                s.drive.amplitude = amplitude;
                (s.masses.m1, s.masses.m2) = (m1, m2);
                (s.environment.incline, s.environment.load) = (incline, load);
                (s.supports.k1, s.supports.c1, s.supports.k3, s.supports.c3) = (k1, c1, k3, c3);
                s.friction.mu_kinetic = mu_k;
                s.friction.mu_static = mu_k * ratio;
                s.friction.mu_kinetic_backward = Some(mu_k * asymmetry);
                s.friction.mu_static_backward = Some(mu_k * ratio * asymmetry);
                s
            },
        )
}

/// A state around the device's scale: micrometres, tenths of m/s.
fn state() -> impl Strategy<Value = PhysState> {
    (-2e-5..2e-5f64, -0.5..0.5f64, -2e-5..2e-5f64, -0.5..0.5f64)
        .prop_map(|(x1, v1, x2, v2)| PhysState { x1, v1, x2, v2 })
}

/// The guard's value as the model defines it (the engine's `guard_value`).
fn model_guard<M: HybridModel<N>, const N: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &stickslip::internals::drive::Piece,
    s: f64,
    y: &nalgebra::SVector<f64, N>,
) -> f64 {
    match guard {
        Guard::VelocityZero(dir) => dir.sign() * model.slider_velocity(mode, piece, s, y),
        Guard::StaticLimit(dir) => {
            model.friction().static_limit(dir)
                - dir.sign() * model.nonfriction_force(mode, piece, s, y)
        }
    }
}

/// Every guard of every mode on the first four pieces of `s`'s drive, at
/// local time `fraction` of each piece (and at its start), from `x`.
fn check<M: HybridModel<N>, const N: usize>(
    model: &M,
    s: &Scenario,
    x: &PhysState,
    fraction: f64,
) -> Result<(), TestCaseError> {
    let drive = Drive::new(&s.drive, &s.piezo);
    let mut piece = drive.first_piece();
    for _ in 0..4 {
        for mode in [Mode::Stick, Mode::SlipForward, Mode::SlipBackward] {
            for &guard in Guard::of_mode(mode) {
                let form = model.guard_form(mode, &piece, guard);
                for t in [0.0, fraction * piece.duration()] {
                    let y = model.coords(mode, &piece, t, x);
                    let want = model_guard(model, guard, mode, &piece, t, &y);
                    let terms = form.drive.expect("both models give drive terms");
                    let got = form.state.dot(&y) + terms.value(t);
                    // Each side rounds a handful of terms once each: the
                    // bound is 64 ulps of the largest term of the form.
                    let terms = form
                        .state
                        .iter()
                        .zip(y.iter())
                        .map(|(c, y)| (c * y).abs())
                        .fold(0.0f64, f64::max)
                        .max(terms.d[0].abs())
                        .max((terms.d[1] * t).abs())
                        .max(terms.d[2].abs());
                    let bound = 64.0 * f64::EPSILON * terms;
                    prop_close(
                        got,
                        want,
                        Tol::Abs(bound),
                        format_args!(
                            "{mode:?} {guard:?} piece {} t {t:e}: form {got:e}, model {want:e}, bound {bound:e}",
                            piece.segment
                        ),
                    )?;
                }
            }
        }
        piece = drive.next_piece(&piece).expect("a drive of many cycles");
    }
    Ok(())
}

proptest! {
    #![proptest_config(common::fixed_seed())]

    #[test]
    fn guard_forms_are_the_models_guards(s in device(), x in state(), fraction in 0.0..1.0f64) {
        match s.model {
            ModelKind::Rigid => check(&Rigid::of(&s), &s, &x, fraction)?,
            ModelKind::Compliant => check(&Compliant::of(&s), &s, &x, fraction)?,
        }
    }
}

#[test]
fn stick_forms_mirror_across_the_two_limits() {
    // Fs_fwd - F and Fs_bwd + F: the gradients are opposite, and the drive
    // parts sum to Fs_fwd + Fs_bwd (the constant terms) with no s or
    // transient left over.
    let mut s = Scenario::table1();
    s.model = ModelKind::Compliant;
    let model = Compliant::of(&s);
    let piece = Drive::new(&s.drive, &s.piezo).first_piece();
    let fwd = model.guard_form(Mode::Stick, &piece, Guard::StaticLimit(Direction::Forward));
    let bwd = model.guard_form(Mode::Stick, &piece, Guard::StaticLimit(Direction::Backward));
    assert_eq!(fwd.state, -bwd.state);
    let limits = model.friction().static_limit(Direction::Forward)
        + model.friction().static_limit(Direction::Backward);
    let (f, b) = (fwd.drive.unwrap().d, bwd.drive.unwrap().d);
    let sum = f[0] + b[0];
    assert_close(
        sum,
        limits,
        Tol::Abs(4.0 * f64::EPSILON * f[0].abs().max(limits)),
        "sum",
    );
    assert_eq!(f[1], -b[1]);
    assert_eq!(f[2], -b[2]);
    // The force follows the drive: the first piece has a transient.
    assert!(f[2] != 0.0);
}
