//! A mode's guards along one step's dense output. Every guard is affine in
//! the mode's coordinates ([`GuardForm`]), so along a step it is one
//! scalar polynomial, `c · y(s)`, plus its state-free part: sampling and
//! locating it needs no vector dense output, and where the state-free part
//! is given as drive terms (both models), no model call either.

use nalgebra::SVector;

use super::transitions::guard_value;
use crate::drive::Piece;
use crate::integrators::{DenseProjection, Integrator};
use crate::model::HybridModel;
use crate::model::{Guard, GuardForm};
use crate::vocabulary::Mode;

/// The guards of `mode` (in [`Guard::of_mode`]'s order) along the last
/// accepted step of an integrator.
pub(super) struct DenseGuards<'a, M, const N: usize> {
    model: &'a M,
    mode: Mode,
    piece: &'a Piece,
    forms: [GuardForm<N>; 2],
    along: [DenseProjection; 2],
    /// Added to a slip's velocity guard ([`super::Engine::velocity_floor`]).
    floor: f64,
}

impl<'a, M: HybridModel<N>, const N: usize> DenseGuards<'a, M, N> {
    /// The guards with `forms` (a slip's one guard first, its second
    /// unused) along `stepper`'s last step, its dense output complete.
    pub(super) fn new<I: Integrator<N>>(
        model: &'a M,
        mode: Mode,
        piece: &'a Piece,
        forms: &[GuardForm<N>; 2],
        stepper: &I,
        floor: f64,
    ) -> Self {
        let count = Guard::of_mode(mode).len();
        let mut along = [DenseProjection::new(0.0, 1.0, [0.0; 8]); 2];
        for (along, form) in along.iter_mut().zip(forms).take(count) {
            *along = stepper.dense_along(&form.state);
        }
        Self {
            model,
            mode,
            piece,
            forms: *forms,
            along,
            floor: if mode == Mode::Stick { 0.0 } else { floor },
        }
    }

    /// The mode whose guards these are.
    pub(super) fn mode(&self) -> Mode {
        self.mode
    }

    /// Every guard at local time `s` (a slip's second NaN).
    #[inline]
    pub(super) fn values(&self, s: f64) -> [f64; 2] {
        let first = self.at(0, s);
        if self.mode == Mode::Stick {
            [first, self.at(1, s)]
        } else {
            [first, f64::NAN]
        }
    }

    /// The value of `guard`, one of the mode's, at local time `s`.
    #[inline]
    pub(super) fn value(&self, guard: Guard, s: f64) -> f64 {
        let k = Guard::of_mode(self.mode)
            .iter()
            .position(|&g| g == guard)
            .expect("a guard of the mode");
        self.at(k, s)
    }

    #[inline]
    fn at(&self, k: usize, s: f64) -> f64 {
        let free = match &self.forms[k].drive {
            Some(terms) => terms.value(s),
            None => {
                let guard = Guard::of_mode(self.mode)[k];
                guard_value(
                    self.model,
                    guard,
                    self.mode,
                    self.piece,
                    s,
                    &SVector::zeros(),
                )
            }
        };
        self.along[k].eval(s) + free + self.floor
    }
}
