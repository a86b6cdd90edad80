//! The hybrid loop: integrate the current mode's ODE piece by piece, watch
//! its guards on the dense output, locate crossings, switch modes, and
//! apply the drive's jumps at breakpoints.

pub(crate) mod budget;
mod dense_guards;
pub mod exact;
pub mod locate;
mod observer;
pub(crate) mod stability;
pub(crate) mod zeno;

use std::time::Instant;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::drive::{Drive, Piece};
use crate::engine::locate::locate;
use crate::error::SimError;
use crate::friction::StickTest;
use crate::integrators::{Integrator, Ladder, OdeSystem, StepOutcome, Tolerance};
use crate::model::HybridModel;
use crate::model::LinearForm;
use crate::model::{Guard, GuardForm};
use crate::vocabulary::{Event, EventKind, EventTime};
use crate::vocabulary::{Mode, PhysState};

use crate::engine::exact::domain::has_transient;
use dense_guards::DenseGuards;
pub use observer::{Collect, CycleBoundary, NoTrajectory, Observer, RunEnd, RunOutput, Tee};
use zeno::ZenoGuard;

/// Guard samples per step, besides the step's end. The samples, not the
/// step size, decide which crossings are seen, so that two crossings
/// inside one step are found unless they lie within one sample spacing.
pub const GUARD_SAMPLES_PER_STEP: usize = 4;

/// A slider velocity within this many ulps of the bodies' speeds is zero
/// to rounding: the mode coordinates carry `v2` as a difference of terms of
/// that size (the rigid momentum `M v2 - m1 xp'`, the compliant `q + m1 w`).
const ROUNDING_ULPS: f64 = 64.0;

/// The force rounding of the drive's closed form allowed, as a fraction of
/// the smallest static limit: the stick test is then right to 1e-6 of it.
const DRIVE_ROUNDING_FRACTION: f64 = 1.0 / (1u64 << 20) as f64;

/// Inside a piece's RC transient (the first `40 tau`), guards move on the
/// time scale `tau`: steps are at most `2 tau` long and sampled every `tau/4`.
pub const TRANSIENT_STEP_TAUS: f64 = 2.0;
/// Steps shorter than this many ulps of the time within the cycle (of
/// `1e-6 T` near its start) cannot tell their ends apart: an underflow.
pub const STEP_FLOOR_ULPS: f64 = 16.0;
const TRANSIENT_SAMPLE_TAUS: f64 = 0.25;
/// The screen leaves to `scan` a guard that falls into the step's end and
/// is within this many of its last falls of the trigger.
const SCREEN_END_RISES: f64 = 16.0;
/// A guard's slope at a step's end, by a difference over this fraction of
/// the last sample interval (far above rounding, far below the interval).
const END_SLOPE_FRACTION: f64 = 1e-3;

/// A guard sample of the cheap interpolant ([`Integrator::dense_screen`])
/// counts as clear of the trigger, and of the samples around it, only by
/// more than this many times its error estimate (the largest over the
/// step's samples; the estimate is good to some 10%).
const SCREEN_MARGIN: f64 = 10.0;
/// The screen trusts an error estimate only while it is this small against
/// the guard's size over the step (so, steps short against the dynamics);
/// otherwise the full dense output decides.
const SCREEN_REGIME: f64 = 1e-3;
/// At most this many samples per step are screened (more go straight to
/// the full dense output).
const SCREEN_MAX_SAMPLES: usize = 16;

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
}

impl EngineConfig {
    /// The settings of a scenario's `solver`.
    pub fn of(solver: &crate::scenario::SolverParams) -> Self {
        Self {
            rtol: solver.rtol,
            atol: solver.atol,
            max_steps: solver.max_steps,
            step_maps: solver.step_maps,
        }
    }
}

/// Counters of a run; part of every result.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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

/// The engine's observer: the engine measures positions from a frame
/// origin that moves with the slider from cycle to cycle, the observer sees
/// them absolute.
pub struct Framed<'a, O> {
    inner: &'a mut O,
    /// Where the frame's origin is: the slider's place at the cycle's
    /// start where the model is shift invariant, else zero.
    origin: f64,
}

/// `x` in absolute positions, its positions measured from `origin`.
#[inline]
fn unframed(x: &PhysState, origin: f64) -> PhysState {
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
fn unframed_error(error: SimError, origin: f64) -> SimError {
    match error {
        SimError::Zeno {
            t,
            count,
            window,
            mode,
            state,
        } => SimError::Zeno {
            t,
            count,
            window,
            mode,
            state: unframed(&state, origin),
        },
        SimError::Ringing {
            t,
            count,
            spacing,
            mode,
            state,
        } => SimError::Ringing {
            t,
            count,
            spacing,
            mode,
            state: unframed(&state, origin),
        },
        SimError::StepSizeUnderflow { t, h, mode, state } => SimError::StepSizeUnderflow {
            t,
            h,
            mode,
            state: unframed(&state, origin),
        },
        SimError::TooManySteps {
            steps,
            t,
            mode,
            state,
        } => SimError::TooManySteps {
            steps,
            t,
            mode,
            state: unframed(&state, origin),
        },
        SimError::NonFinite { t, mode, state } => SimError::NonFinite {
            t,
            mode,
            state: unframed(&state, origin),
        },
        SimError::Unresolvable {
            engine,
            t,
            mode,
            scale,
            step,
            resolution,
            state,
        } => SimError::Unresolvable {
            engine,
            t,
            mode,
            scale,
            step,
            resolution,
            state: unframed(&state, origin),
        },
        other => other,
    }
}

/// The ODE of one (mode, piece), as the integrator sees it: in piece-local
/// time `s = t - piece.t0`.
///
/// Why local: at a late absolute time the stage times `t + c_i h` of a step
/// are rounded to the ulp of `t` (4.4e-16 s at t = 2 s, against steps of
/// some 5e-7 s), and the drive terms evaluated there carry that rounding
/// into the embedded error estimate: long runs took ever more, and more
/// often rejected, steps. On a piece `s` is at most one period, so stage
/// times are as precise late in a run as early. Absolute times are formed
/// once, `piece.absolute_time(s)`, only for events, the trajectory and
/// errors. Event tolerances are 4 ulp of the time within the cycle
/// ([`Engine::event_tolerance`]), so late events are located as finely as
/// early ones.
struct ModeOde<'a, M, const N: usize> {
    model: &'a M,
    mode: Mode,
    piece: &'a Piece,
    /// The model's [`HybridModel::linear_form`] of the mode on the piece.
    linear: Option<&'a LinearForm<N>>,
}

impl<M: HybridModel<N>, const N: usize> OdeSystem<N> for ModeOde<'_, M, N> {
    #[inline]
    fn rhs(&self, s: f64, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.rhs(self.mode, self.piece, s, y)
    }

    fn linear(&self) -> Option<&LinearForm<N>> {
        self.linear
    }
}

/// The value of `guard` in `mode` at `(s, y)`, `s` local time on `piece`.
#[inline]
fn guard_value<M: HybridModel<N>, const N: usize>(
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
fn guard_values<M: HybridModel<N>, const N: usize>(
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
fn mode_at_rest<M: HybridModel<N>, const N: usize>(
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
fn mode_of_state<M: HybridModel<N>, const N: usize>(
    model: &M,
    piece: &Piece,
    s: f64,
    x: &PhysState,
) -> Mode {
    Mode::of_velocity(x.v2).unwrap_or_else(|| mode_at_rest(model, piece, s, x))
}

/// Whether a dip in three guard samples (the middle one lowest) may reach
/// the trigger between them: the parabola through them bottoms out below
/// half the middle value, or the middle value is within one neighbour's
/// rise of zero. Flat guards whose samples differ by rounding alone, and
/// dips far above the trigger, are not searched.
fn dip_may_trigger((ta, ga): (f64, f64), (tb, gb): (f64, f64), (tc, gc): (f64, f64)) -> bool {
    let (h1, h2) = (tb - ta, tc - tb);
    let (d1, d2) = ((gb - ga) / h1, (gc - gb) / h2);
    let curvature = 2.0 * (d2 - d1) / (h1 + h2);
    let slope = (d1 * h2 + d2 * h1) / (h1 + h2);
    let bottom = if curvature > 0.0 {
        gb - slope * slope / (2.0 * curvature)
    } else {
        gb
    };
    // Or the lowest sample is within one neighbour's rise of the trigger:
    // a sharp dip can outrun the parabola.
    bottom <= 0.5 * gb || gb <= (ga - gb).max(gc - gb)
}

/// A golden-section search for the lowest value of a function on an
/// interval: the bracket `[lo, hi]` and its two inner points with their
/// values. The dip search and the peak search both narrow it.
struct GoldenSection {
    lo: f64,
    hi: f64,
    x1: f64,
    f1: f64,
    x2: f64,
    f2: f64,
}

impl GoldenSection {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;

    /// The search on `[a, b]`, with `f` evaluated at its two inner points.
    fn new(a: f64, b: f64, f: impl Fn(f64) -> f64) -> Self {
        let x1 = b - Self::INV_PHI * (b - a);
        let x2 = a + Self::INV_PHI * (b - a);
        Self {
            lo: a,
            hi: b,
            x1,
            f1: f(x1),
            x2,
            f2: f(x2),
        }
    }

    /// Drops the side of the higher inner point, one new evaluation of `f`
    /// (NaN drops the left side).
    fn narrow(&mut self, f: impl Fn(f64) -> f64) {
        if self.f1 < self.f2 {
            (self.hi, self.x2, self.f2) = (self.x2, self.x1, self.f1);
            self.x1 = self.hi - Self::INV_PHI * (self.hi - self.lo);
            self.f1 = f(self.x1);
        } else {
            (self.lo, self.x1, self.f1) = (self.x1, self.x2, self.f2);
            self.x2 = self.lo + Self::INV_PHI * (self.hi - self.lo);
            self.f2 = f(self.x2);
        }
    }

    /// The lower inner point and its value (the right one on a tie).
    fn lowest(&self) -> (f64, f64) {
        if self.f1 < self.f2 {
            (self.x1, self.f1)
        } else {
            (self.x2, self.f2)
        }
    }
}

/// Per segment of a period, its start and end within the cycle: cycle 0's
/// breakpoints, every breakpoint's time in its cycle.
fn cycle_spans(drive: &Drive) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut piece = Some(drive.first_piece());
    while let Some(p) = piece.filter(|p| p.period == 0) {
        spans.push((p.t0, p.t1));
        piece = drive.next_piece(&p);
    }
    spans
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

    /// Time since the start of `piece`'s cycle at local time `s`: exactly
    /// the breakpoint at the piece's end, and bit for bit the absolute time
    /// in cycle 0.
    #[inline]
    pub(crate) fn cycle_time(&self, piece: &Piece, s: f64) -> f64 {
        let (start, end) = self.spans[piece.segment];
        if s == piece.duration() {
            end
        } else {
            start + s
        }
    }

    /// Local time `s` on `piece` as an event time: absolute (for output),
    /// and cycle with time within it (for comparisons and full resolution).
    pub(crate) fn time_at(&self, piece: &Piece, s: f64) -> EventTime {
        EventTime {
            t: piece.absolute_time(s),
            cycle: piece.period,
            t_cycle: self.cycle_time(piece, s),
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

    fn run_framed(&mut self) -> Result<RunEnd, SimError> {
        let started = Instant::now();
        let drive = self.drive;
        let period = drive.period();
        let mut zeno = ZenoGuard::new(period);
        let mut state = self.model.initial_state();
        // Before the drive starts a slider at rest is held; the stick test
        // at t = 0 decides whether it stays.
        let mut mode = Mode::of_velocity(state.v2).unwrap_or(Mode::Stick);
        let mut pending_from = None;
        let mut prev = drive.rest_piece();
        let mut piece = drive.first_piece();
        // The slider's absolute place at the current cycle's start.
        let mut cycle_x2 = 0.0;

        loop {
            let t = piece.t0;
            let run_start = piece.period == 0 && piece.segment == 0;
            if piece.segment == 0 {
                let (step, x2) = self.close_cycle(&state, cycle_x2);
                self.observer.cycle_boundary(&CycleBoundary { t, x2, step });
                cycle_x2 = x2;
                self.reframe(&mut state);
            }
            self.check_drive_rounding(&piece)?;
            // The breakpoint: drive jump, then the mode the state implies.
            let before = pending_from.take().unwrap_or(mode);
            let jumped = self.model.apply_jump(&state, &drive.jump(&prev, &piece));
            let impulse = jumped.is_some();
            if let Some(after) = jumped {
                self.observer.record(t, &prev, mode, &state);
                state = after;
                mode = mode_of_state(self.model, &piece, 0.0, &state);
            } else if mode == Mode::Stick {
                mode = mode_at_rest(self.model, &piece, 0.0, &state);
            }
            let at = self.time_at(&piece, 0.0);
            self.log(&mut zeno, at, before, mode, impulse, &state)?;
            // The previous step's end already shows the state unless it jumped or switched.
            if run_start || impulse || mode != before {
                self.observer.record(t, &piece, mode, &state);
            }

            let end = S::integrate_piece(self, &piece, mode, state, &mut zeno)?;
            mode = end.mode;
            state = end.state;
            pending_from = end.pending_from;

            match drive.next_piece(&piece) {
                Some(next) => {
                    prev = piece;
                    piece = next;
                }
                None => break,
            }
        }
        let t_end = piece.t1;
        if let Some(before) = pending_from {
            let at = self.time_at(&piece, piece.duration());
            self.log(&mut zeno, at, before, mode, false, &state)?;
        }
        let final_state = self.absolute(&state);
        let (step, x2) = self.close_cycle(&state, cycle_x2);
        self.observer
            .cycle_boundary(&CycleBoundary { t: t_end, x2, step });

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

    /// The refusal of an RC transient whose steps (`step`, as the error
    /// control asks) fall below the time resolution `floor` on `piece`:
    /// the before-the-run check ([`crate::engine::exact::domain::transient_resolution`])
    /// takes the step cap `2 tau`, the error control may ask for less.
    fn transient_unresolved(&self, piece: &Piece, step: f64, floor: f64) -> SimError {
        let transient = crate::engine::exact::domain::Transient {
            tau: piece.tau,
            period: self.drive.period(),
        };
        let e = crate::engine::exact::domain::transient_unresolved(
            transient,
            self.cycle_time(piece, 0.0),
            floor,
            step,
        );
        SimError::TransientUnresolved {
            reason: e.reason,
            remedy: e.remedy,
        }
    }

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

    /// Width to which a crossing at local time `s` on `piece` is located:
    /// 4 ulp of the time within the cycle (of `1e-6 T` near the cycle's
    /// start), so that events are as precise in cycle 10^4 as in cycle 0,
    /// where this is 4 ulp of the absolute time.
    pub(crate) fn event_tolerance(&self, piece: &Piece, s: f64) -> f64 {
        4.0 * f64::EPSILON
            * self
                .cycle_time(piece, s)
                .abs()
                .max(1e-6 * self.drive.period())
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
        mut state: PhysState,
    ) -> Result<Crossed, SimError> {
        let model = self.model;
        let at = self.time_at(piece, se);
        let (at_v1, at_v2) = (state.v1, state.v2);
        let before = mode;
        let mode = match guard {
            Guard::StaticLimit(dir) => Mode::slip(dir),
            Guard::VelocityZero(_) => {
                let held = model.hold(piece, se, &state);
                let after = mode_at_rest(model, piece, se, &held);
                // A reversal keeps the located state: `te` is up to an event
                // tolerance past the root, where `v2` already has the new
                // direction's sign, and zeroing it there would take `m2 v2`
                // out of the momentum at every reversal (seen: 2.5e-17 N s
                // at one, against the 320-bit reference). A stick holds.
                if after.direction().is_none() || after == before {
                    state = held;
                }
                after
            }
        };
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

impl<M, I, const N: usize> Stepper<M, N> for I
where
    M: HybridModel<N>,
    I: Integrator<N>,
{
    fn integrate_piece<O: Observer>(
        engine: &mut Engine<'_, M, Self, O, N>,
        piece: &Piece,
        mode: Mode,
        state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError> {
        engine.integrate_adaptive(piece, mode, state, zeno)
    }

    fn evaluations(&self) -> u64 {
        self.rhs_evaluations()
    }
}

impl<M, I, O, const N: usize> Engine<'_, M, I, O, N>
where
    M: HybridModel<N>,
    I: Integrator<N>,
    O: Observer,
{
    /// The longest step that keeps the mode's ODE (its linear form `form`)
    /// stable for the integrator, on the ladder of step maps (a cap between
    /// rungs would make every capped step miss its maps); infinite for a
    /// model with no linear form.
    fn stable_step(&mut self, mode: Mode, form: Option<&LinearForm<N>>) -> f64 {
        let Some(form) = form else {
            return f64::INFINITY;
        };
        let radius = self.stepper.trusted_radius();
        let cached = &mut self.stable_steps[mode as usize];
        match cached {
            Some((a, h)) if *a == form.a => *h,
            _ => {
                let h = stability::stable_step(&form.a, radius);
                let h = Ladder::floor(h).map_or(h, |(_, rung)| rung);
                *cached = Some((form.a, h));
                h
            }
        }
    }

    /// [`guard_values`], a slip's with the velocity floor.
    #[inline]
    fn guard_values(&self, mode: Mode, piece: &Piece, s: f64, y: &SVector<f64, N>) -> [f64; 2] {
        let mut values = guard_values(self.model, mode, piece, s, y);
        if mode != Mode::Stick {
            values[0] += self.velocity_floor;
        }
        values
    }

    fn tolerance(&self, mode: Mode) -> Tolerance<N> {
        Tolerance {
            rtol: self.config.rtol,
            atol: self.model.error_scale(mode) * self.config.atol,
        }
    }

    /// The adaptive [`Stepper::integrate_piece`]: steps with error control,
    /// guards sampled on the dense output. It runs in piece-local time `s`
    /// (see [`ModeOde`] for why); `piece.absolute_time` gives the absolute
    /// time where events, the trajectory and errors need it.
    fn integrate_adaptive(
        &mut self,
        piece: &Piece,
        mut mode: Mode,
        mut state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError> {
        let model = self.model;
        let s_end = piece.duration();
        // A piece whose transient is exactly nil (no drive at all, or `V`
        // already on the ramp's lag) has no `tau` time scale to step on.
        let transient = if has_transient(piece) {
            piece.transient_duration()
        } else {
            0.0
        };
        let mut s = 0.0;
        let mut y = model.coords(mode, piece, s, &state);
        let mut mode_start = s;
        let mut tol = self.tolerance(mode);
        // Each mode's linear form on this piece, formed on its first start
        // (a piece sees some 50 mode starts, three modes). It sets the step
        // cap; the integrator gets it, for step maps, where
        // `solver.step_maps` asks.
        let mut forms: [Option<Option<LinearForm<N>>>; 3] = [None; 3];
        let step_maps = self.config.step_maps;
        let mut linear_form = |mode: Mode| {
            *forms[mode as usize].get_or_insert_with(|| model.linear_form(mode, piece))
        };
        let mut form = linear_form(mode);
        let mut stable = self.stable_step(mode, form.as_ref());
        // And its guards' forms (a slip's one guard twice).
        let mut guard_forms: [Option<[GuardForm<N>; 2]>; 3] = [None; 3];
        let mut guard_form = |mode: Mode| {
            *guard_forms[mode as usize].get_or_insert_with(|| {
                let guards = Guard::of_mode(mode);
                std::array::from_fn(|k| {
                    model.guard_form(mode, piece, guards[k.min(guards.len() - 1)])
                })
            })
        };
        let mut guards = guard_form(mode);
        self.stepper.reset();
        let mut h = f64::NAN;

        while s < s_end {
            let in_transient = piece.tau > 0.0 && s < transient;
            let stop = if in_transient {
                transient.min(s_end)
            } else {
                s_end
            };
            let h_max = if in_transient {
                TRANSIENT_STEP_TAUS * piece.tau
            } else {
                stop - s
            }
            .min(stable);
            if h.is_nan() {
                let ode = ModeOde {
                    model,
                    mode,
                    piece,
                    linear: form.as_ref().filter(|_| step_maps),
                };
                h = self
                    .stepper
                    .initial_step(&ode, s, &y, h_max.min(stop - s), &tol);
            }
            h = h.min(h_max);
            // Land on the stop exactly rather than leave a sliver behind it.
            let s1 = if s + 1.01 * h >= stop { stop } else { s + h };
            // Steps too short for the time within the cycle to tell their
            // ends apart are an underflow.
            let t = piece.absolute_time(s);
            let min_step = crate::engine::exact::domain::step_floor(
                self.cycle_time(piece, s),
                self.drive.period(),
            );
            if s1 - s < min_step && s1 < stop {
                // Within a transient, and not held short by the mode's own
                // stiffness (that is `Unresolvable`), the transient is the cause.
                if in_transient && stable >= min_step {
                    return Err(self.transient_unresolved(piece, s1 - s, min_step));
                }
                let state = model.physical(mode, piece, s, &y);
                let radius = self.stepper.trusted_radius();
                return Err(budget::adaptive_underflow(
                    s1 - s,
                    stable,
                    radius,
                    min_step,
                    t,
                    mode,
                    state,
                ));
            }
            self.check_budget(t, mode, || model.physical(mode, piece, s, &y))?;
            let ode = ModeOde {
                model,
                mode,
                piece,
                linear: form.as_ref().filter(|_| step_maps),
            };
            let (y1, h_next) = match self.stepper.try_step_deferred(&ode, s, &y, s1, &tol) {
                StepOutcome::Rejected { h_next } => {
                    self.stats.steps_rejected += 1;
                    h = h_next;
                    continue;
                }
                StepOutcome::Accepted { y, h_next } => (y, h_next),
            };
            self.stats.steps_accepted += 1;
            if !y1.iter().all(|v| v.is_finite()) {
                return Err(SimError::NonFinite {
                    t: piece.absolute_time(s1),
                    mode,
                    state: model.physical(mode, piece, s1, &y1),
                });
            }

            let samples = if in_transient {
                (((s1 - s) / (TRANSIENT_SAMPLE_TAUS * piece.tau)).ceil() as usize)
                    .max(GUARD_SAMPLES_PER_STEP)
            } else {
                GUARD_SAMPLES_PER_STEP
            };
            // Most steps are far from every guard: a cheap interpolant shows
            // it, and the dense output's extra stages are then never needed.
            let clear = self.screen(piece, mode, mode_start, s, s1, &y1, samples);
            if !clear {
                self.stepper.complete_dense(&ode);
            } else if self.observer.is_recording() {
                // Stages for the observer alone: kept out of the run's
                // count, so that watching changes no figure of the report.
                let before = self.stepper.rhs_evaluations();
                self.stepper.complete_dense(&ode);
                self.observer_evaluations += self.stepper.rhs_evaluations() - before;
            }
            let crossing = if clear {
                None
            } else {
                let along = DenseGuards::new(
                    model,
                    mode,
                    piece,
                    &guards,
                    &*self.stepper,
                    self.velocity_floor,
                );
                self.scan(piece, &along, mode_start, s, s1, &y1, samples)
                    .map(|crossing| (crossing, along))
            };
            let Some(((guard, mut lo, hi), along)) = crossing else {
                self.record_step(piece, mode, s, s1, &y1);
                s = s1;
                y = y1;
                h = h_next;
                continue;
            };

            // A mode that began at its guard's root (a reversal, a slip from
            // rest) has that guard at zero to rounding there, and a search
            // from that end can stop on the rounding: search from the
            // guard's peak, before which it cannot have crossed.
            if lo == mode_start {
                lo = self.guard_peak(&along, guard, lo, hi);
            }
            // A crossing: locate it, switch at the far side of its bracket.
            let bracket = {
                let g = |s: f64| along.value(guard, s);
                let width = self.event_tolerance(piece, hi);
                locate(lo, hi, width, g, |s, v| {
                    guard.is_triggered(v, s == mode_start)
                })
            };
            self.stats.guard_evaluations += bracket.evaluations;
            // Within the event tolerance of the piece's end, the crossing and
            // the breakpoint are one instant.
            let at_end = s_end - bracket.hi <= self.event_tolerance(piece, s_end);
            let se = if at_end { s_end } else { bracket.hi };
            let ye = if se == s1 { y1 } else { self.stepper.dense(se) };
            self.record_step(piece, mode, s, se, &ye);
            let at_te = model.physical(mode, piece, se, &ye);
            (mode, state) = match self.cross(zeno, piece, mode, guard, se, at_te)? {
                Crossed::AtPieceEnd(end) => return Ok(end),
                Crossed::Continue { mode, state } => (mode, state),
            };
            s = se;
            y = model.coords(mode, piece, s, &state);
            mode_start = s;
            tol = self.tolerance(mode);
            form = linear_form(mode);
            guards = guard_form(mode);
            stable = self.stable_step(mode, form.as_ref());
            self.stepper.reset();
            // The step that found the event is a fair guess for the new mode;
            // a rejection costs one step, a fresh estimate two evaluations.
            h = h_next;
        }
        let state = model.physical(mode, piece, s_end, &y);
        Ok(PieceEnd {
            mode,
            state,
            pending_from: None,
        })
    }

    /// Samples the mode's guards on `(t0, t1]` (local times, as all times
    /// of the adaptive engine); returns the first guard
    /// triggered and an interval that brackets it. Where the samples of a
    /// guard dip (a sample below both neighbours), the dip's bottom is
    /// searched on the dense output too, so that two crossings between
    /// samples (a brief excursion past the guard and back) are not missed.
    #[allow(clippy::too_many_arguments)]
    fn scan(
        &mut self,
        piece: &Piece,
        along: &DenseGuards<'_, M, N>,
        mode_start: f64,
        t0: f64,
        t1: f64,
        y1: &SVector<f64, N>,
        samples: usize,
    ) -> Option<(Guard, f64, f64)> {
        let mode = along.mode();
        let guards = Guard::of_mode(mode);
        // Per guard: the last two samples (time, value), oldest first; the
        // previous step's when it ended here in this mode.
        let mut history = self.samples;
        let mut margins = self.sample_margins;
        if history[0][1].0 != t0 || t0 == mode_start {
            margins = [0.0; 2];
            let values = along.values(t0);
            for (k, &g0) in values.iter().enumerate().take(guards.len()) {
                self.stats.guard_evaluations += 1;
                history[k] = [(f64::NAN, f64::NAN), (t0, g0)];
            }
        }
        for i in 1..=samples {
            // The step's end from its solution, as the next step starts.
            let (t, values) = if i == samples {
                (t1, self.guard_values(mode, piece, t1, y1))
            } else {
                let t = t0 + (t1 - t0) * (i as f64 / samples as f64);
                (t, along.values(t))
            };
            for (k, &guard) in guards.iter().enumerate() {
                self.stats.guard_evaluations += 1;
                let g = values[k];
                let [(ta, ga), (tb, gb)] = history[k];
                if guard.is_triggered(g, t == mode_start) {
                    return Some((guard, tb, t));
                }
                // The dense output covers this step only: search from t0 on.
                let from = ta.max(t0);
                // A screened step's sample `ga` is known to within `ma`:
                // the dip is searched if it may be one for any value there.
                let ma = margins[k];
                let may_trigger = |ga: f64| dip_may_trigger((ta, ga), (tb, gb), (t, g));
                if gb < ga + ma
                    && gb < g
                    && (may_trigger(ga)
                        || (ma > 0.0 && (may_trigger(ga - ma) || may_trigger(ga + ma))))
                    && let Some(bottom) = self.dip_bottom(piece, along, guard, from, t, mode_start)
                {
                    return Some((guard, from, bottom));
                }
                history[k] = [(tb, gb), (t, g)];
                margins[k] = 0.0;
            }
        }
        // A dip whose bottom lies in the step's last sample interval shows
        // as a dip only at the next step's first sample, when this step's
        // dense output is gone: where a guard falls into the step's end,
        // its slope there tells whether it has already turned.
        for (k, &guard) in guards.iter().enumerate() {
            let [(ta, ga), (tb, gb)] = history[k];
            // Rising, level or NaN into the end: no dip can end here.
            if gb.partial_cmp(&ga) != Some(std::cmp::Ordering::Less) {
                continue;
            }
            let delta = END_SLOPE_FRACTION * (tb - ta);
            self.stats.guard_evaluations += 1;
            let before = along.value(guard, tb - delta);
            let slope = (gb - before) / delta;
            if slope <= 0.0 {
                continue;
            }
            // The dip's far side, as the slope at the end projects it.
            let beyond = (tb + (tb - ta), gb + slope * (tb - ta));
            if dip_may_trigger((ta, ga), (tb, gb), beyond)
                && let Some(bottom) =
                    self.dip_bottom(piece, along, guard, ta.max(t0), tb, mode_start)
            {
                return Some((guard, ta.max(t0), bottom));
            }
        }
        self.samples = history;
        self.sample_margins = margins;
        None
    }

    /// Screens the mode's guards on `(t0, t1]` (local times) with the integrator's cheap
    /// interpolant ([`Integrator::dense_screen`]), before its full dense
    /// output exists. True, with the guard history updated, when every
    /// sample [`Engine::scan`] would take is certainly clear: beyond
    /// `SCREEN_MARGIN` times its error estimate from the trigger, and no
    /// sample possibly a dip's bottom (below both neighbours to within
    /// their bounds). `scan` would then find nothing. False when it cannot
    /// tell (or has no cheap interpolant): then `scan` decides.
    #[allow(clippy::too_many_arguments)]
    fn screen(
        &mut self,
        piece: &Piece,
        mode: Mode,
        mode_start: f64,
        t0: f64,
        t1: f64,
        y1: &SVector<f64, N>,
        samples: usize,
    ) -> bool {
        let history = self.samples;
        if !self.stepper.can_screen()
            || history[0][1].0 != t0
            || t0 == mode_start
            || samples > SCREEN_MAX_SAMPLES
        {
            return false;
        }
        let guards = Guard::of_mode(mode);
        // Per guard: the history's two samples, then this step's; (value, bound).
        let mut seq = [[(0.0, 0.0); SCREEN_MAX_SAMPLES + 2]; 2];
        // One margin for all the step's cheap samples of a guard, the
        // largest: the estimate at one sample can pass through zero while
        // the error there does not.
        let mut margins = [0.0f64; 2];
        for (k, h) in history.iter().enumerate().take(guards.len()) {
            seq[k][0] = (h[0].1, self.sample_margins[k]);
            seq[k][1] = (h[1].1, 0.0);
        }
        for i in 1..=samples {
            let t = t0 + (t1 - t0) * (i as f64 / samples as f64);
            let cheap = if i == samples {
                None
            } else {
                match self.stepper.dense_screen(t) {
                    Some(c) => Some(c),
                    None => return false,
                }
            };
            let values = match cheap {
                None => [self.guard_values(mode, piece, t, y1), [f64::NAN; 2]],
                Some((y, e)) => [
                    self.guard_values(mode, piece, t, &y),
                    self.guard_values(mode, piece, t, &(y + e)),
                ],
            };
            for k in 0..guards.len() {
                let sample = match cheap {
                    None => (values[0][k], 0.0),
                    Some(_) => {
                        self.stats.guard_evaluations += 1;
                        let (g, g_better) = (values[0][k], values[1][k]);
                        let m = SCREEN_MARGIN * (g - g_better).abs();
                        // NaN is not clear.
                        if m.is_nan() {
                            return false;
                        }
                        margins[k] = margins[k].max(m);
                        (g, m)
                    }
                };
                self.stats.guard_evaluations += 1;
                seq[k][i + 1] = sample;
            }
        }
        for (seq, &margin) in seq.iter_mut().zip(&margins).take(guards.len()) {
            let seq = &mut seq[..samples + 2];
            seq[2..samples + 1]
                .iter_mut()
                .for_each(|(_, m)| *m = margin);
            let size = seq.iter().fold(0.0f64, |a, &(g, _)| a.max(g.abs()));
            // NaN fails every test here, and `scan` takes over.
            let clear = seq[2..]
                .iter()
                .all(|&(g, m)| g - m > 0.0 && m <= SCREEN_REGIME * size);
            let dip = seq
                .windows(3)
                .any(|w| w[1].0 - w[1].1 < w[0].0 + w[0].1 && w[1].0 - w[1].1 < w[2].0 + w[2].1);
            // A guard falling into the step's end may have its dip's bottom
            // inside the last interval, which `scan` checks from the slope
            // at the end; near the trigger, that is left to it.
            let (before, end) = (seq[samples].0, seq[samples + 1].0);
            let falling_near = end < before && end <= SCREEN_END_RISES * (before - end);
            if !clear || dip || falling_near {
                return false;
            }
        }
        for (k, seq) in seq.iter().enumerate().take(guards.len()) {
            let t_before = t0 + (t1 - t0) * ((samples - 1) as f64 / samples as f64);
            self.samples[k] = [(t_before, seq[samples].0), (t1, seq[samples + 1].0)];
            self.sample_margins[k] = seq[samples].1;
        }
        true
    }

    /// Golden-section search for the lowest value of `guard` on `[a, b]`
    /// (local times on the dense output of the last step); the time there
    /// if it is triggered. The search stops at 4 ulp of the time within the
    /// cycle, as fine as an event is located.
    fn dip_bottom(
        &mut self,
        piece: &Piece,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        a: f64,
        b: f64,
        mode_start: f64,
    ) -> Option<f64> {
        let g = |t: f64| along.value(guard, t);
        let mut search = GoldenSection::new(a, b, g);
        let mut evaluations = 2;
        for _ in 0..60 {
            for (x, gx) in [(search.x1, search.f1), (search.x2, search.f2)] {
                if guard.is_triggered(gx, x == mode_start) {
                    self.stats.guard_evaluations += evaluations;
                    return Some(x);
                }
            }
            search.narrow(g);
            evaluations += 1;
            if search.hi - search.lo <= 4.0 * f64::EPSILON * self.cycle_time(piece, search.hi).abs()
            {
                break;
            }
        }
        self.stats.guard_evaluations += evaluations;
        None
    }

    /// The time of the highest value of `guard` on `[a, b]` (local times on
    /// the dense output of the last step, the guard triggered at `b`), by a
    /// golden-section search to a thousandth of the interval; `a` itself
    /// where no later point is higher or the highest is triggered. Between
    /// samples a guard is taken to rise at most once before it falls (the
    /// sampling's own premise), so it is not triggered before its peak.
    fn guard_peak(&mut self, along: &DenseGuards<'_, M, N>, guard: Guard, a: f64, b: f64) -> f64 {
        let g = |t: f64| along.value(guard, t);
        // The highest value of g is the lowest of -g.
        let minus_g = |t: f64| -g(t);
        let mut search = GoldenSection::new(a, b, minus_g);
        let mut evaluations = 2;
        // 15 narrowings reach a thousandth; the cap ends a search on an
        // interval a few ulps wide, which cannot narrow that far.
        while search.hi - search.lo > 1e-3 * (b - a) && evaluations < 64 {
            search.narrow(minus_g);
            evaluations += 1;
        }
        let start = g(a);
        self.stats.guard_evaluations += evaluations + 1;
        let (peak, value) = search.lowest();
        let value = -value;
        if peak > a && !guard.is_triggered(value, false) && value > start {
            peak
        } else {
            a
        }
    }

    /// Hands the observer the interior points and the end of a step over
    /// local times `[s0, s1]`; the observer sees absolute times.
    fn record_step(&mut self, piece: &Piece, mode: Mode, s0: f64, s1: f64, y1: &SVector<f64, N>) {
        if !self.observer.is_recording() {
            return;
        }
        let (model, integrator) = (self.model, &*self.stepper);
        let dense = |t: f64| {
            let s = t - piece.t0;
            model.physical(mode, piece, s, &integrator.dense(s))
        };
        let (t0, t1) = (piece.absolute_time(s0), piece.absolute_time(s1));
        self.observer.step(piece, mode, t0, t1, &dense);
        let x = self.model.physical(mode, piece, s1, y1);
        self.observer.record(t1, piece, mode, &x);
    }
}
