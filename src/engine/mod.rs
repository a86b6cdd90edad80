//! The hybrid loop: integrate the current mode's ODE piece by piece, watch
//! its guards on the dense output, locate crossings, switch modes, and
//! apply the drive's jumps at breakpoints.
//!
//! Here: the public types, the engine's state and its main loop. The
//! transition rules are in `transitions`, time mapping and the bracketing
//! searches in `search`, the adaptive stepper in `adaptive`, the frame of
//! positions in `frame`.

mod adaptive;
pub(crate) mod budget;
mod dense_guards;
pub mod exact;
mod frame;
pub mod locate;
mod observer;
mod search;
pub(crate) mod stability;
pub(crate) mod transitions;
pub(crate) mod zeno;

use std::time::Instant;

use nalgebra::SMatrix;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::drive::{Drive, Piece};
use crate::error::SimError;
use crate::integrators::Integrator;
use crate::model::HybridModel;
pub use crate::scenario::EventLocation;
use crate::vocabulary::{Mode, PhysState};

pub use adaptive::{GUARD_SAMPLES_PER_STEP, TRANSIENT_STEP_TAUS};
pub use frame::Framed;
use frame::{unframed, unframed_error};
pub use observer::{Collect, CycleBoundary, NoTrajectory, Observer, RunEnd, RunOutput, Tee};
use search::cycle_spans;
pub(crate) use transitions::Crossed;
use transitions::{mode_at_rest, mode_of_state};
use zeno::ZenoGuard;

/// The force rounding of the drive's closed form allowed, as a fraction of
/// the smallest static limit: the stick test is then right to 1e-6 of it.
const DRIVE_ROUNDING_FRACTION: f64 = 1.0 / (1u64 << 20) as f64;

/// A crossing is located to this many ulps of the time within the cycle
/// (of `1e-6 T` near its start); the invariant checks allow for that width.
pub(crate) const LOCATE_ULPS: f64 = 4.0;

/// Steps shorter than this many ulps of the time within the cycle (of
/// `1e-6 T` near its start) cannot tell their ends apart: an underflow.
pub const STEP_FLOOR_ULPS: f64 = 16.0;

/// Settings of the adaptive engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineConfig {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on positions (m) and velocities (m/s).
    pub atol: f64,
    /// Cap on attempted steps.
    pub max_steps: u64,
    /// Whether the integrator is offered each mode's linear form
    /// (`solver.step_maps`).
    pub step_maps: bool,
    /// How the adaptive engine looks for guard crossings in a step
    /// (`solver.events`); the exact engine proves them and ignores this.
    pub events: EventLocation,
}

impl EngineConfig {
    /// The settings of a scenario's `solver`.
    pub fn of(solver: &crate::scenario::SolverParams) -> Self {
        Self {
            rtol: solver.rtol,
            atol: solver.atol,
            max_steps: solver.max_steps,
            step_maps: solver.step_maps,
            events: solver.events,
        }
    }
}

/// Counters of a run; part of every result.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Stats {
    /// Accepted integrator steps.
    pub steps_accepted: u64,
    /// Rejected integrator steps.
    pub steps_rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Guard evaluations (sampling and location).
    pub guard_evaluations: u64,
    /// Of those, the exact engine's root-isolation evaluations (bounds and
    /// refinement on the closed form); 0 for the adaptive engine.
    #[serde(default)]
    pub isolation_evaluations: u64,
    /// Events logged.
    pub events: u64,
    /// Wall-clock time of the run, s (the one field that varies between runs).
    pub wall_time_s: f64,
}

/// Runs the hybrid system over the whole drive, its events and cycles
/// collected in memory.
pub fn simulate<M, I, O, const N: usize>(
    model: &M,
    drive: &Drive,
    integrator: &mut I,
    config: &EngineConfig,
    observer: &mut O,
) -> Result<RunOutput, SimError>
where
    M: HybridModel<N>,
    I: Integrator<N>,
    O: Observer,
{
    let mut collect = Collect::new(observer);
    let end = simulate_streamed(model, drive, integrator, config, &mut collect)?;
    Ok(collect.finish(end))
}

/// Runs the hybrid system over the whole drive, handing its events and
/// cycle boundaries to `observer` as they happen (memory does not grow
/// with the run).
pub fn simulate_streamed<M, I, O, const N: usize>(
    model: &M,
    drive: &Drive,
    integrator: &mut I,
    config: &EngineConfig,
    observer: &mut O,
) -> Result<RunEnd, SimError>
where
    M: HybridModel<N>,
    I: Integrator<N>,
    O: Observer,
{
    Engine::new(model, drive, integrator, config, observer).run()
}

/// The hybrid loop's state, shared by the ways of carrying a mode across a
/// piece ([`Stepper`]): the adaptive integrators here, the exact
/// propagation in `crate::engine::exact`.
pub struct Engine<'a, M, S, O, const N: usize> {
    pub(crate) model: &'a M,
    pub(crate) drive: &'a Drive,
    pub(crate) stepper: &'a mut S,
    pub(crate) config: &'a EngineConfig,
    pub(crate) observer: Framed<'a, O>,
    pub(crate) stats: Stats,
    /// Right-hand-side evaluations made only for the observer's dense
    /// output: not the run's work, so not in its `rhs_evaluations`.
    observer_evaluations: u64,
    /// The last two guard samples of the previous step of the current mode
    /// (per guard), so that a dip right at a step boundary is seen.
    samples: [[(f64, f64); 2]; 2],
    /// Per guard, the error bound of the older of those samples: 0 unless
    /// it came from the cheap interpolant of a screened step.
    sample_margins: [f64; 2],
    /// Per mode, its matrix `A` and the longest step that keeps `A`'s modes
    /// stable ([`stability::stable_step`]): `A` is the same on every piece.
    stable_steps: [Option<(SMatrix<f64, N, N>, f64)>; 3],
    /// Per segment of a period, where it starts and ends within the cycle
    /// (cycle 0's breakpoints): a piece's local time `s` is at
    /// `spans[segment].0 + s` in its cycle, a time that keeps its
    /// resolution however long the run.
    spans: Vec<(f64, f64)>,
    /// Added to the current slip's velocity guard, `s v2`: zero, except
    /// after a velocity touch within the rounding of `v2` (see
    /// [`Engine::cross`]), where the slip ends only once `s v2` is below
    /// minus this bound of that rounding.
    pub(crate) velocity_floor: f64,
    /// The slider's `x2` at the cycle's start in the frame of positions
    /// ([`Engine::reframe`]).
    frame_start: f64,
}

/// Where the run stands between pieces.
struct Course {
    mode: Mode,
    state: PhysState,
    /// The mode before a transition that fell on the last piece's end,
    /// resolved with the breakpoint.
    pending_from: Option<Mode>,
    /// The slider's absolute place at the current cycle's start.
    cycle_x2: f64,
}

/// How a mode is carried across one drive piece, crossings included.
pub trait Stepper<M: HybridModel<N>, const N: usize>: Sized {
    /// Integrates from the start of `piece` to its end, switching modes at
    /// every guard crossing on the way.
    fn integrate_piece<O: Observer>(
        engine: &mut Engine<'_, M, Self, O, N>,
        piece: &Piece,
        mode: Mode,
        state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError>;

    /// Right-hand-side (or propagator) evaluations so far.
    fn evaluations(&self) -> u64;
}

/// Where the integration of a piece ended.
pub struct PieceEnd {
    pub(crate) mode: Mode,
    pub(crate) state: PhysState,
    /// The mode before a guard transition that fell on the piece's end: it
    /// is resolved together with the breakpoint as one event.
    pub(crate) pending_from: Option<Mode>,
}

impl<M, S, O, const N: usize> Engine<'_, M, S, O, N>
where
    M: HybridModel<N>,
    S: Stepper<M, N>,
    O: Observer,
{
    /// A fresh engine over the whole drive.
    pub(crate) fn new<'a>(
        model: &'a M,
        drive: &'a Drive,
        stepper: &'a mut S,
        config: &'a EngineConfig,
        observer: &'a mut O,
    ) -> Engine<'a, M, S, O, N> {
        Engine {
            model,
            drive,
            stepper,
            config,
            observer: Framed {
                inner: observer,
                origin: 0.0,
            },
            stats: Stats::default(),
            observer_evaluations: 0,
            samples: [[(f64::NAN, f64::NAN); 2]; 2],
            sample_margins: [0.0; 2],
            stable_steps: [None; 3],
            spans: cycle_spans(drive),
            velocity_floor: 0.0,
            frame_start: 0.0,
        }
    }

    pub(crate) fn run(mut self) -> Result<RunEnd, SimError> {
        let out = self.run_framed();
        let origin = self.observer.origin;
        out.map_err(|e| unframed_error(e, origin))
    }

    /// `x` in absolute positions.
    fn absolute(&self, x: &PhysState) -> PhysState {
        unframed(x, self.observer.origin)
    }

    /// At a cycle's boundary, from the `x2` of the cycle's start (`last`,
    /// absolute): the step of the cycle that ends here (in the frame's
    /// positions where the model is shift invariant, whose cycle began at
    /// `x2 = 0`), and `x2` absolute.
    fn close_cycle(&self, state: &PhysState, last: f64) -> (f64, f64) {
        let x2 = self.absolute(state).x2;
        let step = if self.model.shift_invariant() {
            state.x2 - self.frame_start
        } else {
            x2 - last
        };
        (step, x2)
    }

    /// At a cycle's start, for a shift invariant model: the frame's origin
    /// moved to the slider's absolute place `a` (an f64), the slider left at
    /// the residual `(origin + x2) - a`, below half an ulp of `a`, so that
    /// its absolute place reads the same to the bit (a held slider stays
    /// put) and the origin loses nothing.
    fn reframe(&mut self, state: &mut PhysState) {
        let x = state.x2;
        if !self.model.shift_invariant() {
            return;
        }
        if x == 0.0 {
            self.frame_start = 0.0;
            return;
        }
        let origin = self.observer.origin;
        // TwoSum: the residual is exact.
        let a = origin + x;
        let back = a - origin;
        let residual = (origin - (a - back)) + (x - back);
        // A tie at a power of two would read a different place: keep the frame.
        if a + residual != origin + x {
            self.frame_start = x;
            return;
        }
        *state = PhysState {
            x1: state.x1 - (x - residual),
            x2: residual,
            ..*state
        };
        self.observer.origin = a;
        self.frame_start = residual;
    }

    /// The run over every piece of the drive, positions in the frame.
    fn run_framed(&mut self) -> Result<RunEnd, SimError> {
        let started = Instant::now();
        let drive = self.drive;
        let mut zeno = ZenoGuard::new(drive.period());
        let state = self.model.initial_state();
        let mut course = Course {
            // Before the drive starts a slider at rest is held; the stick
            // test at t = 0 decides whether it stays.
            mode: Mode::of_velocity(state.v2).unwrap_or(Mode::Stick),
            state,
            pending_from: None,
            cycle_x2: 0.0,
        };
        let mut prev = drive.rest_piece();
        let mut piece = drive.first_piece();
        loop {
            self.enter_piece(&mut course, &mut zeno, &prev, &piece)?;
            let end = S::integrate_piece(self, &piece, course.mode, course.state, &mut zeno)?;
            course.mode = end.mode;
            course.state = end.state;
            course.pending_from = end.pending_from;
            match drive.next_piece(&piece) {
                Some(next) => {
                    prev = piece;
                    piece = next;
                }
                None => break,
            }
        }
        self.finish(course, &mut zeno, &piece, started)
    }

    /// At `piece`'s start (a cycle's start closes the cycle before): the
    /// drive's jump from `prev`, then the mode the state implies, logged as
    /// one event with a transition left pending on `prev`'s end.
    fn enter_piece(
        &mut self,
        course: &mut Course,
        zeno: &mut ZenoGuard,
        prev: &Piece,
        piece: &Piece,
    ) -> Result<(), SimError> {
        let t = piece.t0;
        let run_start = piece.period == 0 && piece.segment == 0;
        if piece.segment == 0 {
            let (step, x2) = self.close_cycle(&course.state, course.cycle_x2);
            self.observer.cycle_boundary(&CycleBoundary { t, x2, step });
            course.cycle_x2 = x2;
            self.reframe(&mut course.state);
        }
        self.check_drive_rounding(piece)?;
        let before = course.pending_from.take().unwrap_or(course.mode);
        let jump = self.drive.jump(prev, piece);
        let jumped = self.model.apply_jump(&course.state, &jump);
        let impulse = jumped.is_some();
        if let Some(after) = jumped {
            self.observer.record(t, prev, course.mode, &course.state);
            course.state = after;
            course.mode = mode_of_state(self.model, piece, 0.0, &course.state);
        } else if course.mode == Mode::Stick {
            course.mode = mode_at_rest(self.model, piece, 0.0, &course.state);
        }
        let at = self.time_at(piece, 0.0);
        self.log(zeno, at, before, course.mode, impulse, &course.state)?;
        // The previous step's end already shows the state unless it jumped or switched.
        if run_start || impulse || course.mode != before {
            self.observer.record(t, piece, course.mode, &course.state);
        }
        Ok(())
    }

    /// After the last piece (`piece`): a transition pending on its end
    /// logged, the last cycle closed, and the run's end with its counters.
    fn finish(
        &mut self,
        course: Course,
        zeno: &mut ZenoGuard,
        piece: &Piece,
        started: Instant,
    ) -> Result<RunEnd, SimError> {
        let Course {
            mode,
            state,
            pending_from,
            cycle_x2,
        } = course;
        if let Some(before) = pending_from {
            let at = self.time_at(piece, piece.duration());
            self.log(zeno, at, before, mode, false, &state)?;
        }
        let final_state = self.absolute(&state);
        let (step, x2) = self.close_cycle(&state, cycle_x2);
        let t = piece.t1;
        self.observer.cycle_boundary(&CycleBoundary { t, x2, step });
        self.stats.rhs_evaluations = self.stepper.evaluations() - self.observer_evaluations;
        self.stats.wall_time_s = started.elapsed().as_secs_f64();
        Ok(RunEnd {
            final_mode: mode,
            final_state,
            stats: self.stats,
        })
    }

    /// Refuses a piece whose drive terms cancel beyond the stick test: the
    /// linear forms carry `V = (a - b tau) + b s + gamma e^{-s/tau}`, with
    /// `gamma ~ b tau`, so a ramp steep against `tau` leaves `eps |b| tau`
    /// of rounding in `V` (and `eps |b|` in `V'`), however small `V` is.
    fn check_drive_rounding(&self, piece: &Piece) -> Result<(), SimError> {
        let static_limit = self.model.friction().least_static_limit();
        let [per_volt, per_volt_rate] = self.model.drive_force_gains(piece);
        let offset = piece.b.abs() * piece.tau;
        // V stays between V(t0) and the piece's u: terms within that reach
        // round no worse than V itself (a stiff spring's own rounding is
        // not this; its dynamics are refused elsewhere).
        let reach = piece.v0.abs().max(piece.a.abs()).max(piece.u_end.abs());
        if offset <= reach {
            return Ok(());
        }
        // `V' = b` exactly without the RC filter.
        let rate = if piece.tau > 0.0 { piece.b.abs() } else { 0.0 };
        // Both cancelling terms of `V` (and of `V'`) round.
        let rounding = 2.0 * f64::EPSILON * (per_volt * offset + per_volt_rate * rate);
        if rounding <= DRIVE_ROUNDING_FRACTION * static_limit {
            return Ok(());
        }
        Err(SimError::DriveRounding {
            t: piece.t0,
            slope: piece.b,
            tau: piece.tau,
            offset,
            rounding,
            fraction: DRIVE_ROUNDING_FRACTION,
            static_limit,
        })
    }

    /// Fails when the run has used up `solver.max_steps`.
    pub(crate) fn check_budget(
        &self,
        t: f64,
        mode: Mode,
        state: impl FnOnce() -> PhysState,
    ) -> Result<(), SimError> {
        if self.stats.steps_accepted + self.stats.steps_rejected >= self.config.max_steps {
            return Err(SimError::TooManySteps {
                steps: self.config.max_steps,
                t,
                mode,
                state: state(),
            });
        }
        Ok(())
    }
}
