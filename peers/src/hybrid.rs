//! The hybrid loop, written once for every peer: the drive's pieces and
//! jumps, the mode transitions and the events, as stickslip's engines do
//! them (`src/engine/mod.rs`, `transitions.rs`), with the integration of
//! each mode's stretch handed to a [`PeerSolver`].

use std::cell::Cell;
use std::time::Instant;

use nalgebra::SVector;
use stickslip::internals::drive::{Drive, Piece};
use stickslip::internals::engine::transitions::{
    ROUNDING_ULPS, guard_value, mode_after, mode_at_rest, mode_of_state,
};
use stickslip::internals::engine::{Observer, RunEnd, Stats};
use stickslip::internals::model::{Compliant, Guard, GuardForm, HybridModel, Rigid};
use stickslip::report::{Keep, ReportBuilder};
use stickslip::scenario::ModelKind;
use stickslip::vocabulary::{Event, EventKind, EventTime, Mode, PhysState};
use stickslip::{CycleBoundary, Report, Scenario};

/// Mode switches in one drive piece beyond which the run is refused as
/// chattering (the engines' Zeno guard is theirs; a peer has none).
const MAX_SWITCHES_PER_PIECE: u32 = 10_000;

/// What a run costs, counted in the loop (the same for every peer): the
/// peer reports its steps, the loop counts the right-hand side and guard
/// evaluations it makes through [`Leg::rhs`] and [`Leg::guard`].
#[derive(Debug, Default)]
pub struct Counters {
    rhs: Cell<u64>,
    guards: Cell<u64>,
    /// Accepted steps.
    pub steps: Cell<u64>,
    /// Rejected steps.
    pub rejected: Cell<u64>,
}

impl Counters {
    fn add(cell: &Cell<u64>, n: u64) {
        cell.set(cell.get() + n);
    }

    /// Adds a leg's accepted and rejected steps.
    pub fn add_steps(&self, accepted: u64, rejected: u64) {
        Self::add(&self.steps, accepted);
        Self::add(&self.rejected, rejected);
    }
}

/// One mode's stretch of a drive piece, as a peer integrates it: the
/// mode's ODE `y' = rhs(s, y)` in piece-local time `s` (as stickslip's
/// adaptive engine integrates it) from `(s0, y0)` until `s_end`, or the
/// first root of its guards (each of which ends the mode where it falls to
/// zero).
pub struct Leg<'a, M, const N: usize> {
    model: &'a M,
    /// The mode.
    pub mode: Mode,
    /// The drive piece.
    pub piece: &'a Piece,
    /// Local start time.
    pub s0: f64,
    /// Mode coordinates at `s0`.
    pub y0: SVector<f64, N>,
    /// The piece's end, local time.
    pub s_end: f64,
    /// The step to try first: the last one of the mode before, where a
    /// mode switch inside a piece restarts the peer (as stickslip's engine
    /// does); `None` at a piece's start, where the peer estimates its own.
    pub h0: Option<f64>,
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per mode coordinate (stickslip's `atol` in SI
    /// units through the model's error scale).
    pub atol: SVector<f64, N>,
    /// Cap on the leg's steps.
    pub max_steps: u64,
    forms: [GuardForm<N>; 2],
    /// Added to a slip's velocity guard (the engine's `velocity_floor`).
    velocity_floor: f64,
    counters: &'a Counters,
}

impl<M: HybridModel<N>, const N: usize> Leg<'_, M, N> {
    /// The mode's right-hand side at `(s, y)` (counted).
    #[inline]
    pub fn rhs(&self, s: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        Counters::add(&self.counters.rhs, 1);
        self.model.rhs(self.mode, self.piece, s, y)
    }

    /// The mode's guards, in [`Guard::of_mode`]'s order.
    pub fn guards(&self) -> &'static [Guard] {
        Guard::of_mode(self.mode)
    }

    /// Guard `k` at `(s, y)` (counted): `c . y + g(s, 0)` from
    /// [`HybridModel::guard_form`], the model's own guard where the form
    /// has no drive terms. The mode ends where it falls to zero; at the
    /// leg's start it is positive.
    #[inline]
    pub fn guard(&self, k: usize, s: f64, y: &SVector<f64, N>) -> f64 {
        Counters::add(&self.counters.guards, 1);
        let form = &self.forms[k];
        let g = match form.drive {
            Some(drive) => form.state.dot(y) + drive.value(s),
            None => guard_value(self.model, self.guards()[k], self.mode, self.piece, s, y),
        };
        let g = if self.mode == Mode::Stick {
            g
        } else {
            g + self.velocity_floor
        };
        // The mode's first instant is exempt (`Guard::is_triggered`): a
        // reversal or a slip from rest starts at its guard's root, which
        // both crates' root finders would take as no side of zero, and
        // then miss the guard's first crossing (seen: a whole slip inside
        // diffsol's first step).
        if s == self.s0 {
            g.max(f64::MIN_POSITIVE)
        } else {
            g
        }
    }

    /// The counters, for the peer's steps.
    pub fn counters(&self) -> &Counters {
        self.counters
    }
}

/// How a leg ended.
#[derive(Debug, Clone, Copy)]
pub enum LegEnd<const N: usize> {
    /// The piece's end reached, with the state there.
    End {
        /// Mode coordinates at `s_end`.
        y: SVector<f64, N>,
    },
    /// A guard's root, as the peer located it.
    Root {
        /// Local time of the root.
        s: f64,
        /// Which guard (index into [`Leg::guards`]).
        guard: usize,
        /// Mode coordinates there.
        y: SVector<f64, N>,
        /// The peer's last step size.
        h: f64,
    },
}

/// A Rust ODE crate driven through the hybrid loop.
pub trait PeerSolver {
    /// Integrates `leg` until its end or the first root of its guards
    /// (located by the crate's own event location); an error is the
    /// crate's failure, in words.
    fn integrate<M: HybridModel<N>, const N: usize>(
        &mut self,
        leg: &Leg<'_, M, N>,
    ) -> Result<LegEnd<N>, String>;
}

/// A finished peer run: its report (events, cycles, steady step, stats).
pub type PeerRun = Report;

/// Runs `scenario` with `solver` in the hybrid loop and returns the report
/// the engines would give: events, cycles, the steady step and the counters.
pub fn run_peer<S: PeerSolver>(scenario: &Scenario, solver: &mut S) -> Result<PeerRun, String> {
    let header = stickslip::header(scenario).map_err(|e| e.to_string())?;
    match scenario.model {
        ModelKind::Rigid => Loop::new(&Rigid::of(scenario), scenario).run(solver, header),
        ModelKind::Compliant => Loop::new(&Compliant::of(scenario), scenario).run(solver, header),
    }
}

/// Where the run stands between pieces (as the engine's `Course`).
struct Course {
    mode: Mode,
    state: PhysState,
    /// The mode before a crossing that fell on the last piece's end,
    /// logged with the breakpoint as one event.
    pending_from: Option<Mode>,
    /// The slider's absolute place at the current cycle's start.
    cycle_x2: f64,
}

/// The loop's state over one run.
struct Loop<'a, M, const N: usize> {
    model: &'a M,
    _dim: std::marker::PhantomData<[(); N]>,
    drive: Drive,
    /// Per segment of a period, its start and end within the cycle.
    spans: Vec<(f64, f64)>,
    rtol: f64,
    atol: f64,
    max_steps: u64,
    counters: Counters,
    events: u64,
    /// As the engine's (`Engine::cross`): zero, but after a velocity touch
    /// within the rounding of `v2` with the force still pushing on (a slip
    /// from rest at the stick threshold), where the slip ends only once
    /// `s v2` is below minus this bound of that rounding.
    velocity_floor: f64,
    /// Positions are kept relative to the slider's place at each cycle's
    /// start where the model is shift invariant (as the engines do), so
    /// that a cycle's step keeps its resolution: `origin` is that place,
    /// `frame_start` the slider's frame position at the cycle's start.
    origin: f64,
    frame_start: f64,
}

impl<'a, M: HybridModel<N>, const N: usize> Loop<'a, M, N> {
    fn new(model: &'a M, scenario: &Scenario) -> Self {
        let drive = Drive::new(&scenario.drive, &scenario.piezo);
        let mut spans = Vec::new();
        let mut piece = Some(drive.first_piece());
        while let Some(p) = piece.filter(|p| p.period == 0) {
            spans.push((p.t0, p.t1));
            piece = drive.next_piece(&p);
        }
        Self {
            model,
            _dim: std::marker::PhantomData,
            drive,
            spans,
            rtol: scenario.solver.rtol,
            atol: scenario.solver.atol,
            max_steps: scenario.solver.max_steps,
            counters: Counters::default(),
            events: 0,
            velocity_floor: 0.0,
            origin: 0.0,
            frame_start: 0.0,
        }
    }

    /// Local time `s` on `piece` as an event time.
    fn time_at(&self, piece: &Piece, s: f64) -> EventTime {
        let (start, end) = self.spans[piece.segment];
        EventTime {
            t: piece.absolute_time(s),
            cycle: piece.period,
            t_cycle: if s == piece.duration() {
                end
            } else {
                start + s
            },
        }
    }

    /// The engines' event tolerance at local time `s` (4 ulp of the time
    /// within the cycle): a root this close to a piece's end is on it.
    fn event_tolerance(&self, piece: &Piece, s: f64) -> f64 {
        let t_cycle = self.time_at(piece, s).t_cycle;
        4.0 * f64::EPSILON * t_cycle.abs().max(1e-6 * self.drive.period())
    }

    fn absolute(&self, x: &PhysState) -> PhysState {
        if self.origin == 0.0 {
            *x
        } else {
            x.shifted(self.origin)
        }
    }
}

impl<'a, M: HybridModel<N>, const N: usize> Loop<'a, M, N> {
    fn run<S: PeerSolver>(
        mut self,
        solver: &mut S,
        header: stickslip::report::Header,
    ) -> Result<Report, String> {
        let started = Instant::now();
        let mut builder = ReportBuilder::in_memory(header, Keep::default());
        let state = self.model.initial_state();
        let mut course = Course {
            mode: Mode::of_velocity(state.v2).unwrap_or(Mode::Stick),
            state,
            pending_from: None,
            cycle_x2: 0.0,
        };
        let mut prev = self.drive.rest_piece();
        let mut piece = self.drive.first_piece();
        loop {
            self.enter_piece(&mut builder, &mut course, &prev, &piece);
            self.integrate_piece(&mut builder, solver, &piece, &mut course)?;
            match self.drive.next_piece(&piece) {
                Some(next) => {
                    prev = piece;
                    piece = next;
                }
                None => break,
            }
        }
        let end = self.finish(&mut builder, course, &piece, started);
        Ok(builder.finish(end))
    }

    /// Logs the event of one instant, if it is one.
    fn log(
        &mut self,
        observer: &mut impl Observer,
        at: EventTime,
        (before, after): (Mode, Mode),
        impulse: bool,
        state: &PhysState,
    ) {
        if before != after {
            self.velocity_floor = 0.0;
        }
        if let Some(kind) = EventKind::of_transition(before, after, impulse) {
            self.events += 1;
            let state = self.absolute(state);
            observer.event(&Event::new(at, kind, after, &state));
        }
    }

    /// At a cycle's boundary: the step of the cycle that ends, and `x2`
    /// absolute.
    fn close_cycle(&self, state: &PhysState, last: f64) -> (f64, f64) {
        let x2 = self.absolute(state).x2;
        let step = if self.model.shift_invariant() {
            state.x2 - self.frame_start
        } else {
            x2 - last
        };
        (step, x2)
    }

    /// At a cycle's start, a shift invariant model's positions moved to
    /// the slider's place.
    fn reframe(&mut self, state: &mut PhysState) {
        if !self.model.shift_invariant() {
            return;
        }
        let moved_to = self.origin + state.x2;
        let moved = moved_to - self.origin;
        *state = state.shifted(-moved);
        self.origin = moved_to;
        self.frame_start = state.x2;
    }

    /// At `piece`'s start: the cycle closed where one ends, the drive's
    /// jump from `prev`, the mode the state implies, one event.
    fn enter_piece(
        &mut self,
        observer: &mut impl Observer,
        course: &mut Course,
        prev: &Piece,
        piece: &Piece,
    ) {
        if piece.segment == 0 {
            let (step, x2) = self.close_cycle(&course.state, course.cycle_x2);
            observer.cycle_boundary(&CycleBoundary {
                t: piece.t0,
                x2,
                step,
            });
            course.cycle_x2 = x2;
            self.reframe(&mut course.state);
        }
        let before = course.pending_from.take().unwrap_or(course.mode);
        let jump = self.drive.jump(prev, piece);
        let jumped = self.model.apply_jump(&course.state, &jump);
        let impulse = jumped.is_some();
        if let Some(after) = jumped {
            course.state = after;
            course.mode = mode_of_state(self.model, piece, 0.0, &course.state);
        } else if course.mode == Mode::Stick {
            course.mode = mode_at_rest(self.model, piece, 0.0, &course.state);
        }
        let at = self.time_at(piece, 0.0);
        self.log(observer, at, (before, course.mode), impulse, &course.state);
    }

    /// Carries the run across `piece`: one leg per mode, restarting the
    /// peer at every switch.
    fn integrate_piece<S: PeerSolver>(
        &mut self,
        observer: &mut impl Observer,
        solver: &mut S,
        piece: &Piece,
        course: &mut Course,
    ) -> Result<(), String> {
        let s_end = piece.duration();
        let (mut s, mut h0) = (0.0, None);
        for _ in 0..=MAX_SWITCHES_PER_PIECE {
            let leg = self.leg(piece, course, s, h0);
            let (se, guard, y, h) = match solver.integrate(&leg)? {
                LegEnd::End { y } => {
                    course.state = self.model.physical(course.mode, piece, s_end, &y);
                    return Ok(());
                }
                LegEnd::Root { s, guard, y, h } => (s, guard, y, h),
            };
            let before = course.mode;
            let guard = Guard::of_mode(before)[guard];
            let at_end = s_end - se <= self.event_tolerance(piece, s_end);
            let se = if at_end { s_end } else { se };
            let at_root = self.model.physical(before, piece, se, &y);
            let (mode, state) = mode_after(self.model, piece, (before, guard), se, at_root);
            let floor = ROUNDING_ULPS * f64::EPSILON * (at_root.v1.abs() + at_root.v2.abs());
            if before == mode && self.velocity_floor == 0.0 && at_root.v2.abs() <= floor {
                self.velocity_floor = floor;
            }
            if !state.is_finite() {
                return Err(format!(
                    "non-finite state at t = {}",
                    piece.absolute_time(se)
                ));
            }
            (course.mode, course.state) = (mode, state);
            if at_end {
                course.pending_from = Some(before);
                return Ok(());
            }
            self.log(
                observer,
                self.time_at(piece, se),
                (before, mode),
                false,
                &state,
            );
            (s, h0) = (se, Some(h));
        }
        Err(format!(
            "more than {MAX_SWITCHES_PER_PIECE} mode switches in the drive piece at t = {} \
             (chattering)",
            piece.t0
        ))
    }

    /// The leg of the course's mode on `piece` from local time `s`.
    fn leg<'l>(
        &'l self,
        piece: &'l Piece,
        course: &Course,
        s: f64,
        h0: Option<f64>,
    ) -> Leg<'l, M, N> {
        let (model, mode) = (self.model, course.mode);
        let guards = Guard::of_mode(mode);
        Leg {
            model,
            mode,
            piece,
            s0: s,
            y0: model.coords(mode, piece, s, &course.state),
            s_end: piece.duration(),
            h0,
            rtol: self.rtol,
            atol: model.error_scale(mode) * self.atol,
            max_steps: self.max_steps,
            forms: std::array::from_fn(|k| {
                model.guard_form(mode, piece, guards[k.min(guards.len() - 1)])
            }),
            velocity_floor: self.velocity_floor,
            counters: &self.counters,
        }
    }

    /// After the last piece: a pending transition logged, the last cycle
    /// closed, the counters.
    fn finish(
        &mut self,
        observer: &mut impl Observer,
        course: Course,
        piece: &Piece,
        started: Instant,
    ) -> RunEnd {
        if let Some(before) = course.pending_from {
            let at = self.time_at(piece, piece.duration());
            self.log(observer, at, (before, course.mode), false, &course.state);
        }
        let (step, x2) = self.close_cycle(&course.state, course.cycle_x2);
        observer.cycle_boundary(&CycleBoundary {
            t: piece.t1,
            x2,
            step,
        });
        let stats = Stats {
            steps_accepted: self.counters.steps.get(),
            steps_rejected: self.counters.rejected.get(),
            rhs_evaluations: self.counters.rhs.get(),
            guard_evaluations: self.counters.guards.get(),
            isolation_evaluations: 0,
            events: self.events,
            wall_time_s: started.elapsed().as_secs_f64(),
        };
        RunEnd {
            final_mode: course.mode,
            final_state: self.absolute(&course.state),
            stats,
        }
    }
}
