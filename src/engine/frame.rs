//! The frame of positions: the engine measures positions from an origin
//! that moves with the slider from cycle to cycle; the observer and the
//! errors see them absolute.

use crate::drive::Piece;
use crate::error::SimError;
use crate::vocabulary::{Event, Mode, PhysState};

use super::{CycleBoundary, Observer};

/// The engine's observer: the engine measures positions from a frame
/// origin that moves with the slider from cycle to cycle, the observer sees
/// them absolute.
pub struct Framed<'a, O> {
    pub(super) inner: &'a mut O,
    /// Where the frame's origin is: the slider's place at the cycle's
    /// start where the model is shift invariant, else zero.
    pub(super) origin: f64,
}

/// `x` in absolute positions, its positions measured from `origin`.
#[inline]
pub(super) fn unframed(x: &PhysState, origin: f64) -> PhysState {
    if origin == 0.0 { *x } else { x.shifted(origin) }
}

impl<O: Observer> Observer for Framed<'_, O> {
    #[inline]
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        self.inner.record(t, piece, mode, &unframed(x, self.origin));
    }

    fn is_recording(&self) -> bool {
        self.inner.is_recording()
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        let origin = self.origin;
        self.inner
            .step(piece, mode, t0, t1, &|t| unframed(&dense(t), origin));
    }

    // Events and cycle boundaries are handed over in absolute positions.
    fn event(&mut self, event: &Event) {
        self.inner.event(event);
    }

    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        self.inner.cycle_boundary(boundary);
    }
}

/// An error's state in absolute positions.
pub(super) fn unframed_error(mut error: SimError, origin: f64) -> SimError {
    if let Some(state) = state_of(&mut error) {
        *state = unframed(state, origin);
    }
    error
}

/// The state an error reports, if it reports one.
fn state_of(error: &mut SimError) -> Option<&mut PhysState> {
    match error {
        SimError::Zeno { state, .. }
        | SimError::Ringing { state, .. }
        | SimError::StepSizeUnderflow { state, .. }
        | SimError::TooManySteps { state, .. }
        | SimError::NonFinite { state, .. }
        | SimError::Unresolvable { state, .. } => Some(state),
        _ => None,
    }
}
