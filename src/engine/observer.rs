//! What the engines hand out as they run: the trajectory, the events and
//! the cycle boundaries, to an [`Observer`], so that nothing of a run's
//! length need be held in memory.

use crate::drive::Piece;
use crate::vocabulary::Event;
use crate::vocabulary::{Mode, PhysState};

use super::Stats;

/// Receives a run as the engine produces it: trajectory points, events and
/// cycle boundaries. Every method but [`Observer::record`] has a default
/// that ignores its input.
pub trait Observer {
    /// One instant: a step's end, or either side of a jump or mode switch.
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState);

    /// Whether the observer wants step ends and dense output now; the
    /// engines skip computing them when not. It may change during a run:
    /// observing changes no figure of the run.
    fn is_recording(&self) -> bool {
        true
    }

    /// An accepted step over `[t0, t1]` in one mode on one piece, with its
    /// dense output (the step's end is then passed to [`Observer::record`]).
    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        let _ = (piece, mode, t0, t1, dense);
    }

    /// An event, as it is logged (in time order).
    fn event(&mut self, event: &Event) {
        let _ = event;
    }

    /// A cycle boundary `t_i = i*T`, for `i = 0..=cycles` (the last one
    /// is the run's end), before anything recorded at `t_i`'s breakpoint.
    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        let _ = boundary;
    }
}

/// A cycle boundary `t_i = i*T` as the engine reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleBoundary {
    /// `t_i`, s.
    pub t: f64,
    /// `x2` just before `t_i`, m.
    pub x2: f64,
    /// The step of the cycle that ends at `t_i` (meaningless at `i = 0`),
    /// m: measured from the slider's place at the cycle's start where the
    /// model is shift invariant, so it keeps its resolution however far the
    /// slider has gone; otherwise the difference of the two `x2`.
    pub step: f64,
}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        (**self).record(t, piece, mode, x);
    }

    fn is_recording(&self) -> bool {
        (**self).is_recording()
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        (**self).step(piece, mode, t0, t1, dense);
    }

    fn event(&mut self, event: &Event) {
        (**self).event(event);
    }

    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        (**self).cycle_boundary(boundary);
    }
}

/// An observer that records nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoTrajectory;

impl Observer for NoTrajectory {
    #[inline]
    fn record(&mut self, _: f64, _: &Piece, _: Mode, _: &PhysState) {}

    fn is_recording(&self) -> bool {
        false
    }
}

/// Two observers fed the same run: each gets the dense output of steps
/// while it records, and everything else.
#[derive(Debug, Default, Clone, Copy)]
pub struct Tee<A, B>(pub A, pub B);

impl<A: Observer, B: Observer> Observer for Tee<A, B> {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        self.0.record(t, piece, mode, x);
        self.1.record(t, piece, mode, x);
    }

    fn is_recording(&self) -> bool {
        self.0.is_recording() || self.1.is_recording()
    }

    fn step(
        &mut self,
        piece: &Piece,
        mode: Mode,
        t0: f64,
        t1: f64,
        dense: &dyn Fn(f64) -> PhysState,
    ) {
        if self.0.is_recording() {
            self.0.step(piece, mode, t0, t1, dense);
        }
        if self.1.is_recording() {
            self.1.step(piece, mode, t0, t1, dense);
        }
    }

    fn event(&mut self, event: &Event) {
        self.0.event(event);
        self.1.event(event);
    }

    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        self.0.cycle_boundary(boundary);
        self.1.cycle_boundary(boundary);
    }
}

/// How a run ended; its events and cycles went to the observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunEnd {
    /// Mode at the end.
    pub final_mode: Mode,
    /// State at the end.
    pub final_state: PhysState,
    /// Counters.
    pub stats: Stats,
}

/// A run with its events and cycle boundaries collected in memory
/// ([`super::simulate`]): for short runs and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// Every event in time order.
    pub events: Vec<Event>,
    /// `x2` just before each `t_i = i*T`, for `i = 0..=cycles`.
    pub cycle_x2: Vec<f64>,
    /// Each cycle's step, for `i = 0..cycles` ([`CycleBoundary::step`]).
    pub cycle_step: Vec<f64>,
    /// Cycle start times `t_i`, for `i = 0..=cycles`.
    pub cycle_t: Vec<f64>,
    /// Mode at the end.
    pub final_mode: Mode,
    /// State at the end.
    pub final_state: PhysState,
    /// Counters.
    pub stats: Stats,
}

/// Collects events and cycle boundaries into a [`RunOutput`], passing
/// everything on to the observer it wraps.
#[derive(Debug, Default)]
pub struct Collect<O> {
    /// The observer that also sees the run.
    pub inner: O,
    events: Vec<Event>,
    cycle_x2: Vec<f64>,
    cycle_step: Vec<f64>,
    cycle_t: Vec<f64>,
}

impl<O> Collect<O> {
    /// Collects around `inner`.
    pub fn new(inner: O) -> Self {
        Self {
            inner,
            events: Vec::new(),
            cycle_x2: Vec::new(),
            cycle_step: Vec::new(),
            cycle_t: Vec::new(),
        }
    }

    /// The collected run with how it ended.
    pub fn finish(self, end: RunEnd) -> RunOutput {
        RunOutput {
            events: self.events,
            cycle_x2: self.cycle_x2,
            cycle_step: self.cycle_step,
            cycle_t: self.cycle_t,
            final_mode: end.final_mode,
            final_state: end.final_state,
            stats: end.stats,
        }
    }
}

impl<O: Observer> Observer for Collect<O> {
    fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
        self.inner.record(t, piece, mode, x);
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
        self.inner.step(piece, mode, t0, t1, dense);
    }

    fn event(&mut self, event: &Event) {
        self.events.push(*event);
        self.inner.event(event);
    }

    fn cycle_boundary(&mut self, boundary: &CycleBoundary) {
        if !self.cycle_t.is_empty() {
            self.cycle_step.push(boundary.step);
        }
        self.cycle_x2.push(boundary.x2);
        self.cycle_t.push(boundary.t);
        self.inner.cycle_boundary(boundary);
    }
}
