//! The transition rules (MODEL.md §6): the guards' values, the mode at
//! rest, and what a located crossing switches to.

use nalgebra::SVector;

use crate::drive::Piece;
use crate::error::SimError;
use crate::friction::StickTest;
use crate::model::{Guard, HybridModel};
use crate::vocabulary::{Event, EventKind, EventTime, Mode, PhysState};

use super::zeno::ZenoGuard;
use super::{Engine, Observer, PieceEnd, Stepper};

/// A slider velocity within this many ulps of the bodies' speeds is zero
/// to rounding: the mode coordinates carry `v2` as a difference of terms of
/// that size (the rigid momentum `M v2 - m1 xp'`, the compliant `q + m1 w`).
pub const ROUNDING_ULPS: f64 = 64.0;

/// The value of `guard` in `mode` at `(s, y)`, `s` local time on `piece`.
#[inline]
pub fn guard_value<M: HybridModel<N>, const N: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &Piece,
    s: f64,
    y: &SVector<f64, N>,
) -> f64 {
    match guard {
        Guard::VelocityZero(dir) => dir.sign() * model.slider_velocity(mode, piece, s, y),
        Guard::StaticLimit(dir) => {
            model.friction().static_limit(dir)
                - dir.sign() * model.nonfriction_force(mode, piece, s, y)
        }
    }
}

/// The values of every guard of `mode` at `(s, y)`, in [`Guard::of_mode`]'s
/// order (a slip's one guard first): bit for bit [`guard_value`]'s, but a
/// stick's two static limits share one evaluation of the force.
#[inline]
pub(super) fn guard_values<M: HybridModel<N>, const N: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    y: &SVector<f64, N>,
) -> [f64; 2] {
    let guards = Guard::of_mode(mode);
    if mode != Mode::Stick {
        return [guard_value(model, guards[0], mode, piece, s, y), f64::NAN];
    }
    let force = model.nonfriction_force(mode, piece, s, y);
    let value = |guard: Guard| match guard {
        Guard::StaticLimit(dir) => model.friction().static_limit(dir) - dir.sign() * force,
        other => guard_value(model, other, mode, piece, s, y),
    };
    [value(guards[0]), value(guards[1])]
}

/// Where a mode goes with the slider at rest at local time `s`: Eq. 13 decides.
pub fn mode_at_rest<M: HybridModel<N>, const N: usize>(
    model: &M,
    piece: &Piece,
    s: f64,
    x: &PhysState,
) -> Mode {
    let y = model.coords(Mode::Stick, piece, s, x);
    match model
        .friction()
        .stick_test(model.nonfriction_force(Mode::Stick, piece, s, &y))
    {
        StickTest::Holds => Mode::Stick,
        StickTest::Slips(dir) => Mode::slip(dir),
    }
}

/// The mode a velocity implies; at rest, the stick test decides.
pub fn mode_of_state<M: HybridModel<N>, const N: usize>(
    model: &M,
    piece: &Piece,
    s: f64,
    x: &PhysState,
) -> Mode {
    Mode::of_velocity(x.v2).unwrap_or_else(|| mode_at_rest(model, piece, s, x))
}

/// The mode a crossing of `guard` in `mode` at local time `se` leads to,
/// and the state it goes on from (`state`, or held where the slider stops).
pub fn mode_after<M: HybridModel<N>, const N: usize>(
    model: &M,
    piece: &Piece,
    (mode, guard): (Mode, Guard),
    se: f64,
    state: PhysState,
) -> (Mode, PhysState) {
    match guard {
        Guard::StaticLimit(dir) => (Mode::slip(dir), state),
        Guard::VelocityZero(_) => {
            let held = model.hold(piece, se, &state);
            let after = mode_at_rest(model, piece, se, &held);
            // A reversal keeps the located state: `te` is up to an event
            // tolerance past the root, where `v2` already has the new
            // direction's sign, and zeroing it there would take `m2 v2`
            // out of the momentum at every reversal (seen: 2.5e-17 N s
            // at one, against the 320-bit reference). A stick holds.
            if after.direction().is_none() || after == mode {
                (after, held)
            } else {
                (after, state)
            }
        }
    }
}

/// What a located crossing leads to.
pub(crate) enum Crossed {
    /// The crossing fell on the piece's end: resolve it with the breakpoint.
    AtPieceEnd(PieceEnd),
    /// The run goes on in `mode` from `state` at the crossing.
    Continue {
        /// Mode after the crossing.
        mode: Mode,
        /// State after the crossing.
        state: PhysState,
    },
}

impl<M, S, O, const N: usize> Engine<'_, M, S, O, N>
where
    M: HybridModel<N>,
    S: Stepper<M, N>,
    O: Observer,
{
    /// Logs what happened at one instant (if anything) and watches for chattering.
    pub(crate) fn log(
        &mut self,
        zeno: &mut ZenoGuard,
        at: EventTime,
        before: Mode,
        after: Mode,
        impulse: bool,
        state: &PhysState,
    ) -> Result<(), SimError> {
        if before != after {
            self.velocity_floor = 0.0;
        }
        if before != after || impulse {
            zeno.switch(at, after, state)?;
        }
        if let Some(kind) = EventKind::of_transition(before, after, impulse) {
            self.stats.events += 1;
            let state = self.absolute(state);
            self.observer.event(&Event::new(at, kind, after, &state));
        }
        Ok(())
    }

    /// Switches modes at a located crossing of `guard` at local time `se`
    /// on `piece` (the far side of its bracket), with `state` the old
    /// mode's state there.
    pub(crate) fn cross(
        &mut self,
        zeno: &mut ZenoGuard,
        piece: &Piece,
        mode: Mode,
        guard: Guard,
        se: f64,
        state: PhysState,
    ) -> Result<Crossed, SimError> {
        let at = self.time_at(piece, se);
        let (at_v1, at_v2) = (state.v1, state.v2);
        let before = mode;
        let (mode, state) = mode_after(self.model, piece, (mode, guard), se, state);
        // A velocity touch with the force still pushing on (beyond the
        // static limit, so the slider cannot be decelerating) within the
        // rounding of `v2`: a slip from rest too slow to resolve (near the
        // stick threshold, with `mu_static = mu_kinetic`, 1e-23 m/s against
        // the momentum coordinate's 1e-21 rounding). It goes on from rest,
        // and ends only where `v2` is resolvably past zero; not chattering.
        let floor = ROUNDING_ULPS * f64::EPSILON * (at_v1.abs() + at_v2.abs());
        let touch = before == mode && self.velocity_floor == 0.0 && at_v2.abs() <= floor;
        if touch {
            self.velocity_floor = floor;
        }
        if !state.is_finite() {
            return Err(SimError::NonFinite {
                t: at.t,
                mode,
                state,
            });
        }
        if se == piece.duration() {
            if before != mode {
                zeno.switch(at, mode, &state)?;
            }
            return Ok(Crossed::AtPieceEnd(PieceEnd {
                mode,
                state,
                pending_from: Some(before),
            }));
        }
        self.log(zeno, at, before, mode, false, &state)?;
        // A transition that changes nothing (a velocity touch with the
        // force still pushing the same way) still counts for chattering,
        // unless it was one within rounding.
        if before == mode && !touch {
            zeno.switch(at, mode, &state)?;
        }
        self.observer.record(at.t, piece, mode, &state);
        Ok(Crossed::Continue { mode, state })
    }
}
