//! The adaptive stepper: steps with error control on each mode's ODE, its
//! guards screened on a cheap interpolant and scanned on the dense output.

use nalgebra::SVector;

use crate::drive::Piece;
use crate::engine::exact::domain::has_transient;
use crate::engine::locate::locate;
use crate::error::SimError;
use crate::integrators::{Integrator, Ladder, OdeSystem, StepOutcome, Tolerance};
use crate::model::{Guard, GuardForm, HybridModel, LinearForm};
use crate::scenario::EventLocation;
use crate::vocabulary::{Mode, PhysState};

use super::dense_guards::DenseGuards;
use super::search::dip_may_trigger;
use super::transitions::{Crossed, guard_values};
use super::zeno::ZenoGuard;
use super::{Engine, Observer, PieceEnd, Stepper, budget, stability};

/// Guard samples per step, besides the step's end. The samples, not the
/// step size, decide which crossings are seen, so that two crossings
/// inside one step are found unless they lie within one sample spacing.
pub const GUARD_SAMPLES_PER_STEP: usize = 4;

/// Inside a piece's RC transient (the first `40 tau`), guards move on the
/// time scale `tau`: steps are at most `2 tau` long and sampled every `tau/4`.
/// The cap is step control: it holds for both `solver.events` strategies.
pub const TRANSIENT_STEP_TAUS: f64 = 2.0;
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

/// Guard samples on a step of length `h`: inside an RC transient, one per
/// `TRANSIENT_SAMPLE_TAUS` of `tau` at the least.
fn guard_samples(piece: &Piece, in_transient: bool, h: f64) -> usize {
    if in_transient {
        ((h / (TRANSIENT_SAMPLE_TAUS * piece.tau)).ceil() as usize).max(GUARD_SAMPLES_PER_STEP)
    } else {
        GUARD_SAMPLES_PER_STEP
    }
}

/// One accepted step whose guards are checked: local times `(t0, t1]` on
/// `piece` in `samples` equal parts ([`Engine::screen`], [`Engine::scan`];
/// unused where only the end is checked), the step's end state `y1`, in a
/// mode begun at `mode_start`.
#[derive(Clone, Copy)]
struct SampledStep<'a, const N: usize> {
    piece: &'a Piece,
    mode_start: f64,
    t0: f64,
    t1: f64,
    y1: &'a SVector<f64, N>,
    samples: usize,
}

/// What every step of one piece shares: the piece, where its RC transient
/// ends, and each mode's linear and guard forms, formed on the mode's
/// first start (a piece sees some 50 mode starts, three modes).
struct PieceRun<'p, const N: usize> {
    piece: &'p Piece,
    /// The piece's end, local time.
    s_end: f64,
    /// The end of the piece's RC transient, local time.
    transient: f64,
    /// Per mode, its [`HybridModel::linear_form`] once formed.
    forms: [Option<Option<LinearForm<N>>>; 3],
    /// Per mode, its guards' forms once formed (a slip's one guard twice).
    guard_forms: [Option<[GuardForm<N>; 2]>; 3],
}

impl<'p, const N: usize> PieceRun<'p, N> {
    /// A piece before its first step.
    fn new(piece: &'p Piece) -> Self {
        // A piece whose transient is exactly nil (no drive at all, or `V`
        // already on the ramp's lag) has no `tau` time scale to step on.
        let transient = if has_transient(piece) {
            piece.transient_duration()
        } else {
            0.0
        };
        Self {
            piece,
            s_end: piece.duration(),
            transient,
            forms: [None; 3],
            guard_forms: [None; 3],
        }
    }

    /// The linear form of `mode` on the piece: it sets the step cap, and
    /// the integrator gets it, for step maps, where `solver.step_maps` asks.
    fn linear_form<M: HybridModel<N>>(&mut self, model: &M, mode: Mode) -> Option<LinearForm<N>> {
        let piece = self.piece;
        *self.forms[mode as usize].get_or_insert_with(|| model.linear_form(mode, piece))
    }

    /// The forms of `mode`'s guards on the piece.
    fn guard_forms<M: HybridModel<N>>(&mut self, model: &M, mode: Mode) -> [GuardForm<N>; 2] {
        let piece = self.piece;
        *self.guard_forms[mode as usize].get_or_insert_with(|| {
            let guards = Guard::of_mode(mode);
            std::array::from_fn(|k| model.guard_form(mode, piece, guards[k.min(guards.len() - 1)]))
        })
    }
}

/// One mode's stretch of a piece: where its integration stands, and the
/// mode's settings there.
struct Leg<const N: usize> {
    mode: Mode,
    /// Local time of the mode's start (a crossing there is exempt).
    mode_start: f64,
    /// Local time reached, and the mode's coordinates there.
    s: f64,
    y: SVector<f64, N>,
    /// The step to try next (NaN: the integrator estimates one).
    h: f64,
    tol: Tolerance<N>,
    form: Option<LinearForm<N>>,
    guards: [GuardForm<N>; 2],
    /// The longest stable step ([`Engine::stable_step`]).
    stable: f64,
}

impl<const N: usize> Leg<N> {
    /// The mode's ODE on `piece`, its linear form offered where `step_maps`.
    fn ode<'a, M>(&'a self, model: &'a M, piece: &'a Piece, step_maps: bool) -> ModeOde<'a, M, N> {
        ModeOde {
            model,
            mode: self.mode,
            piece,
            linear: self.form.as_ref().filter(|_| step_maps),
        }
    }
}

/// Where the next step goes: its end `s1`, the stop it must not pass (the
/// piece's end or the transient's), and whether it is in the transient.
struct Span {
    s1: f64,
    stop: f64,
    in_transient: bool,
}

/// An accepted step: its end `s1`, the state there, its guard samples.
struct Accepted<const N: usize> {
    s1: f64,
    y1: SVector<f64, N>,
    samples: usize,
}

/// A guard crossing found in a step: the guard, a bracket of it, and the
/// guards along the step's dense output to locate it on.
struct Crossing<'a, M, const N: usize> {
    guard: Guard,
    bracket: (f64, f64),
    along: DenseGuards<'a, M, N>,
}

/// How one attempted step ends.
enum Next {
    /// The leg goes on (in the same mode or, after a crossing, the next).
    Leg,
    /// The piece ended at a crossing on its end.
    Piece(PieceEnd),
}

/// Per guard, screened samples as (value, bound): the history's two, then
/// up to `SCREEN_MAX_SAMPLES` of the step's.
type ScreenSeq = [[(f64, f64); SCREEN_MAX_SAMPLES + 2]; 2];

/// Whether one guard's screened samples `seq` (the history's two, then the
/// step's) are certainly clear: every one of the step's beyond its bound
/// from the trigger, bounds small against the guard's size (steps short
/// against the dynamics), no sample possibly a dip's bottom, and no fall
/// into the step's end near the trigger (`scan` checks those from the
/// slope at the end). NaN fails every test, and `scan` takes over.
fn screen_clear(seq: &[(f64, f64)]) -> bool {
    let samples = seq.len() - 2;
    let size = seq.iter().fold(0.0f64, |a, &(g, _)| a.max(g.abs()));
    let clear = seq[2..]
        .iter()
        .all(|&(g, m)| g - m > 0.0 && m <= SCREEN_REGIME * size);
    let dip = seq
        .windows(3)
        .any(|w| w[1].0 - w[1].1 < w[0].0 + w[0].1 && w[1].0 - w[1].1 < w[2].0 + w[2].1);
    let (before, end) = (seq[samples].0, seq[samples + 1].0);
    let falling_near = end < before && end <= SCREEN_END_RISES * (before - end);
    clear && !dip && !falling_near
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

impl<'e, M, I, O, const N: usize> Engine<'e, M, I, O, N>
where
    M: HybridModel<N>,
    I: Integrator<N>,
    O: Observer,
{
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
        mode: Mode,
        state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError> {
        let mut run = PieceRun::new(piece);
        let mut leg = self.enter(&mut run, mode, 0.0, &state, f64::NAN);
        while leg.s < run.s_end {
            if let Next::Piece(end) = self.advance(&mut run, &mut leg, zeno)? {
                return Ok(end);
            }
        }
        let state = self.model.physical(leg.mode, piece, run.s_end, &leg.y);
        Ok(PieceEnd {
            mode: leg.mode,
            state,
            pending_from: None,
        })
    }

    /// The leg of `mode` from local time `s`, where the state is `state`;
    /// the integrator restarts there, to try the step `h` first (NaN: its
    /// own estimate).
    fn enter(
        &mut self,
        run: &mut PieceRun<'_, N>,
        mode: Mode,
        s: f64,
        state: &PhysState,
        h: f64,
    ) -> Leg<N> {
        let model = self.model;
        let form = run.linear_form(model, mode);
        let leg = Leg {
            mode,
            mode_start: s,
            s,
            y: model.coords(mode, run.piece, s, state),
            h,
            tol: self.tolerance(mode),
            form,
            guards: run.guard_forms(model, mode),
            stable: self.stable_step(mode, form.as_ref()),
        };
        self.stepper.reset();
        leg
    }

    /// One attempted step of `leg`: rejected, it leaves the shorter step
    /// to try; accepted, the leg moves to the step's end or, where a guard
    /// crosses within it, into the next mode.
    fn advance(
        &mut self,
        run: &mut PieceRun<'_, N>,
        leg: &mut Leg<N>,
        zeno: &mut ZenoGuard,
    ) -> Result<Next, SimError> {
        let piece = run.piece;
        let Some(Accepted { s1, y1, samples }) = self.try_step(run, leg)? else {
            return Ok(Next::Leg);
        };
        let step = SampledStep {
            piece,
            mode_start: leg.mode_start,
            t0: leg.s,
            t1: s1,
            y1: &y1,
            samples,
        };
        let found = self.find_crossing(&step, leg);
        let Some(found) = found else {
            self.record_step(piece, leg.mode, leg.s, s1, &y1);
            leg.s = s1;
            leg.y = y1;
            return Ok(Next::Leg);
        };
        self.switch(run, leg, &step, found, zeno)
    }

    /// The span of `leg`'s next step: to the piece's end or, inside the RC
    /// transient, to the transient's end in steps of at most
    /// `TRANSIENT_STEP_TAUS` of `tau`; always within the stable step.
    fn span(&mut self, run: &PieceRun<'_, N>, leg: &mut Leg<N>) -> Span {
        let (piece, s) = (run.piece, leg.s);
        let in_transient = piece.tau > 0.0 && s < run.transient;
        let stop = if in_transient {
            run.transient.min(run.s_end)
        } else {
            run.s_end
        };
        let h_max = if in_transient {
            TRANSIENT_STEP_TAUS * piece.tau
        } else {
            stop - s
        }
        .min(leg.stable);
        if leg.h.is_nan() {
            let ode = leg.ode(self.model, piece, self.config.step_maps);
            let h0 = h_max.min(stop - s);
            leg.h = self.stepper.initial_step(&ode, s, &leg.y, h0, &leg.tol);
        }
        leg.h = leg.h.min(h_max);
        // Land on the stop exactly rather than leave a sliver behind it.
        let s1 = if s + 1.01 * leg.h >= stop {
            stop
        } else {
            s + leg.h
        };
        Span {
            s1,
            stop,
            in_transient,
        }
    }

    /// Tries `leg`'s next step, refused below the step floor or past the
    /// step budget: its end when accepted (the step to try next left in
    /// the leg either way), None when rejected.
    fn try_step(
        &mut self,
        run: &PieceRun<'_, N>,
        leg: &mut Leg<N>,
    ) -> Result<Option<Accepted<N>>, SimError> {
        let (model, piece, mode, s) = (self.model, run.piece, leg.mode, leg.s);
        let Span {
            s1,
            stop,
            in_transient,
        } = self.span(run, leg);
        let y = &leg.y;
        self.check_step_floor(piece, mode, y, (s, s1, stop), in_transient, leg.stable)?;
        let t = piece.absolute_time(s);
        self.check_budget(t, mode, || model.physical(mode, piece, s, y))?;
        let ode = leg.ode(model, piece, self.config.step_maps);
        let (y1, h_next) = match self.stepper.try_step_deferred(&ode, s, y, s1, &leg.tol) {
            StepOutcome::Rejected { h_next } => {
                self.stats.steps_rejected += 1;
                leg.h = h_next;
                return Ok(None);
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
        // Also after a crossing: the step that found the event is a fair
        // guess for the new mode; a rejection costs one step, a fresh
        // estimate two evaluations.
        leg.h = h_next;
        let samples = guard_samples(piece, in_transient, s1 - s);
        Ok(Some(Accepted { s1, y1, samples }))
    }

    /// The first guard crossing in the accepted `step` of `leg`, bracketed
    /// on the step's dense output, as `solver.events` looks for it; None
    /// when there is none.
    fn find_crossing<'s>(
        &mut self,
        step: &SampledStep<'s, N>,
        leg: &Leg<N>,
    ) -> Option<Crossing<'s, M, N>>
    where
        'e: 's,
    {
        match self.config.events {
            EventLocation::Sampled => self.sampled_crossing(step, leg),
            EventLocation::Endpoints => self.end_crossing(step, leg),
        }
    }

    /// `solver.events = "endpoints"`: a guard triggered at the step's end
    /// (it was not at the start, or the previous step would have stopped
    /// there), bracketed by the whole step. No samples inside the step: a
    /// guard that crosses and comes back within it is missed, as in CVODE.
    fn end_crossing<'s>(
        &mut self,
        step: &SampledStep<'s, N>,
        leg: &Leg<N>,
    ) -> Option<Crossing<'s, M, N>>
    where
        'e: 's,
    {
        let (model, piece, mode) = (self.model, step.piece, leg.mode);
        let guards = Guard::of_mode(mode);
        let values = self.guard_values(mode, piece, step.t1, step.y1);
        self.stats.guard_evaluations += guards.len() as u64;
        // The step's end is never a mode's start: no exemption.
        let hit = (0..guards.len()).find(|&k| guards[k].is_triggered(values[k], false));
        let ode = leg.ode(model, piece, self.config.step_maps);
        let Some(k) = hit else {
            self.dense_for_observer(&ode);
            return None;
        };
        self.stepper.complete_dense(&ode);
        let floor = self.velocity_floor;
        let along = DenseGuards::new(model, mode, piece, &leg.guards, &*self.stepper, floor);
        Some(Crossing {
            guard: guards[k],
            bracket: (step.t0, step.t1),
            along,
        })
    }

    /// A step that needs no dense output for its guards: its extra stages
    /// only where the observer records, kept out of the run's count, so
    /// that watching changes no figure of the report.
    fn dense_for_observer<S: OdeSystem<N>>(&mut self, ode: &S) {
        if self.observer.is_recording() {
            let before = self.stepper.rhs_evaluations();
            self.stepper.complete_dense(ode);
            self.observer_evaluations += self.stepper.rhs_evaluations() - before;
        }
    }

    /// `solver.events = "sampled"`: the step's guards screened on the cheap
    /// interpolant or else scanned on the dense output, dips searched.
    fn sampled_crossing<'s>(
        &mut self,
        step: &SampledStep<'s, N>,
        leg: &Leg<N>,
    ) -> Option<Crossing<'s, M, N>>
    where
        'e: 's,
    {
        let (model, piece, mode) = (self.model, step.piece, leg.mode);
        let ode = leg.ode(model, piece, self.config.step_maps);
        // Most steps are far from every guard: a cheap interpolant shows
        // it, and the dense output's extra stages are then never needed.
        if self.screen(step, mode) {
            self.dense_for_observer(&ode);
            return None;
        }
        self.stepper.complete_dense(&ode);
        let floor = self.velocity_floor;
        let along = DenseGuards::new(model, mode, piece, &leg.guards, &*self.stepper, floor);
        let (guard, lo, hi) = self.scan(step, &along)?;
        Some(Crossing {
            guard,
            bracket: (lo, hi),
            along,
        })
    }

    /// Locates `found` in `step` and switches modes there: the piece ends
    /// when it falls on the piece's end, else `leg` becomes the new mode's.
    fn switch(
        &mut self,
        run: &mut PieceRun<'_, N>,
        leg: &mut Leg<N>,
        step: &SampledStep<'_, N>,
        found: Crossing<'_, M, N>,
        zeno: &mut ZenoGuard,
    ) -> Result<Next, SimError> {
        let (model, piece, mode) = (self.model, step.piece, leg.mode);
        let Crossing {
            guard,
            bracket,
            along,
        } = found;
        let se = self.locate_crossing(step, &along, guard, bracket);
        let ye = if se == step.t1 {
            *step.y1
        } else {
            self.stepper.dense(se)
        };
        self.record_step(piece, mode, step.t0, se, &ye);
        let at_te = model.physical(mode, piece, se, &ye);
        match self.cross(zeno, piece, mode, guard, se, at_te)? {
            Crossed::AtPieceEnd(end) => Ok(Next::Piece(end)),
            Crossed::Continue { mode, state } => {
                *leg = self.enter(run, mode, se, &state, leg.h);
                Ok(Next::Leg)
            }
        }
    }

    /// Steps too short for the time within the cycle to tell their ends
    /// apart are an underflow: the step `[s, s1]` towards `stop`, from `y`.
    fn check_step_floor(
        &self,
        piece: &Piece,
        mode: Mode,
        y: &SVector<f64, N>,
        (s, s1, stop): (f64, f64, f64),
        in_transient: bool,
        stable: f64,
    ) -> Result<(), SimError> {
        let model = self.model;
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
            let state = model.physical(mode, piece, s, y);
            let radius = self.stepper.trusted_radius();
            let short = budget::ShortStep {
                h: s1 - s,
                stable,
                radius,
                min_step,
            };
            return Err(budget::adaptive_underflow(short, t, mode, state));
        }
        Ok(())
    }

    /// Where the crossing of `guard` that `[lo, hi]` brackets on the step's
    /// dense output switches modes: the far side of its located bracket.
    fn locate_crossing(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        (mut lo, hi): (f64, f64),
    ) -> f64 {
        let (piece, mode_start) = (step.piece, step.mode_start);
        let s_end = piece.duration();
        // A mode that began at its guard's root (a reversal, a slip from
        // rest) has that guard at zero to rounding there, and a search
        // from that end can stop on the rounding: search from the
        // guard's peak, before which it cannot have crossed.
        if lo == mode_start {
            lo = self.guard_peak(along, guard, lo, hi);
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
        if at_end { s_end } else { bracket.hi }
    }

    /// Samples the mode's guards on `(t0, t1]` (local times, as all times
    /// of the adaptive engine); returns the first guard
    /// triggered and an interval that brackets it. Where the samples of a
    /// guard dip (a sample below both neighbours), the dip's bottom is
    /// searched on the dense output too, so that two crossings between
    /// samples (a brief excursion past the guard and back) are not missed.
    fn scan(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
    ) -> Option<(Guard, f64, f64)> {
        let SampledStep {
            piece,
            t0,
            t1,
            y1,
            samples,
            ..
        } = *step;
        let mode = along.mode();
        let guards = Guard::of_mode(mode);
        let (mut history, mut margins) = self.scan_history(step, along);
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
                let sample = (t, values[k]);
                let past = (history[k], margins[k]);
                if let Some(found) = self.sample_hit(step, along, guard, past, sample) {
                    return Some(found);
                }
                if history[k][0].0.is_nan()
                    && let Some(found) = self.start_dip(step, along, guard, history[k][1], sample)
                {
                    return Some(found);
                }
                history[k] = [history[k][1], sample];
                margins[k] = 0.0;
            }
        }
        if let Some(found) = self.end_dip(step, along, &history) {
            return Some(found);
        }
        self.samples = history;
        self.sample_margins = margins;
        None
    }

    /// Per guard, the last two samples (time, value), oldest first, that
    /// `step` continues, and the error bound of the older: the previous
    /// step's when it ended here in this mode, else the step's start alone.
    fn scan_history(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
    ) -> ([[(f64, f64); 2]; 2], [f64; 2]) {
        let (t0, mode_start) = (step.t0, step.mode_start);
        let mut history = self.samples;
        let mut margins = self.sample_margins;
        if history[0][1].0 != t0 || t0 == mode_start {
            margins = [0.0; 2];
            let values = along.values(t0);
            let count = Guard::of_mode(along.mode()).len();
            for (k, &g0) in values.iter().enumerate().take(count) {
                self.stats.guard_evaluations += 1;
                history[k] = [(f64::NAN, f64::NAN), (t0, g0)];
            }
        }
        (history, margins)
    }

    /// Whether `guard`'s `sample` (time, value) triggers it, or ends a dip
    /// after its `past` two samples (the older known to within the margin)
    /// whose bottom on the dense output triggers it: the bracket then.
    fn sample_hit(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        ([(ta, ga), (tb, gb)], ma): ([(f64, f64); 2], f64),
        (t, g): (f64, f64),
    ) -> Option<(Guard, f64, f64)> {
        let mode_start = step.mode_start;
        if guard.is_triggered(g, t == mode_start) {
            return Some((guard, tb, t));
        }
        // The dense output covers this step only: search from t0 on.
        let from = ta.max(step.t0);
        // A screened step's sample `ga` is known to within `ma`: the dip is
        // searched if it may be one for any value there.
        let may_trigger = |ga: f64| dip_may_trigger((ta, ga), (tb, gb), (t, g));
        if gb < ga + ma
            && gb < g
            && (may_trigger(ga) || (ma > 0.0 && (may_trigger(ga - ma) || may_trigger(ga + ma))))
            && let Some(bottom) = self.dip_bottom(step.piece, along, guard, from, t, mode_start)
        {
            return Some((guard, from, bottom));
        }
        None
    }

    /// A dip inside a guard's first sample interval (no earlier sample: a
    /// mode's start) shows in no three samples. Where the guard rises from
    /// there to its first sample, its slope at the start tells whether it
    /// fell first, and the dip is searched if so (a slider that stops with
    /// its force just inside the limit and crosses it 0.15 us later for
    /// 0.5 us, all before the first of four samples).
    fn start_dip(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
        guard: Guard,
        (ta, ga): (f64, f64),
        (tb, gb): (f64, f64),
    ) -> Option<(Guard, f64, f64)> {
        // Falling or level into the first sample, or NaN: the next
        // samples' dip test sees a dip.
        if gb.partial_cmp(&ga) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let delta = END_SLOPE_FRACTION * (tb - ta);
        self.stats.guard_evaluations += 1;
        let slope = (along.value(guard, ta + delta) - ga) / delta;
        if slope >= 0.0 {
            return None;
        }
        // The dip's near side, as the slope at the start projects it back.
        let before = (ta - (tb - ta), ga - slope * (tb - ta));
        if dip_may_trigger(before, (ta, ga), (tb, gb))
            && let Some(bottom) = self.dip_bottom(step.piece, along, guard, ta, tb, step.mode_start)
        {
            return Some((guard, ta, bottom));
        }
        None
    }

    /// A dip whose bottom lies in the step's last sample interval shows as
    /// a dip only at the next step's first sample, when this step's dense
    /// output is gone: where a guard falls into the step's end (its last
    /// two samples in `history`), its slope there tells whether it has
    /// already turned, and the dip is searched if so.
    fn end_dip(
        &mut self,
        step: &SampledStep<'_, N>,
        along: &DenseGuards<'_, M, N>,
        history: &[[(f64, f64); 2]; 2],
    ) -> Option<(Guard, f64, f64)> {
        let (piece, t0, mode_start) = (step.piece, step.t0, step.mode_start);
        for (k, &guard) in Guard::of_mode(along.mode()).iter().enumerate() {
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
    fn screen(&mut self, step: &SampledStep<'_, N>, mode: Mode) -> bool {
        let Some(seq) = self.screen_samples(step, mode) else {
            return false;
        };
        let SampledStep {
            t0, t1, samples, ..
        } = *step;
        let count = Guard::of_mode(mode).len();
        if !seq[..count]
            .iter()
            .all(|seq| screen_clear(&seq[..samples + 2]))
        {
            return false;
        }
        for (k, seq) in seq.iter().enumerate().take(count) {
            let t_before = t0 + (t1 - t0) * ((samples - 1) as f64 / samples as f64);
            self.samples[k] = [(t_before, seq[samples].0), (t1, seq[samples + 1].0)];
            self.sample_margins[k] = seq[samples].1;
        }
        true
    }

    /// Per guard, the history's two samples then the step's, each as
    /// (value, bound), every cheap sample with the largest bound of the
    /// step's; None where the screen cannot tell (a history that is not
    /// this step's start, too many samples, no cheap interpolant, a NaN).
    fn screen_samples(&mut self, step: &SampledStep<'_, N>, mode: Mode) -> Option<ScreenSeq> {
        let history = self.samples;
        if !self.stepper.can_screen()
            || history[0][1].0 != step.t0
            || step.t0 == step.mode_start
            || step.samples > SCREEN_MAX_SAMPLES
        {
            return None;
        }
        let count = Guard::of_mode(mode).len();
        let mut seq = [[(0.0, 0.0); SCREEN_MAX_SAMPLES + 2]; 2];
        for (k, h) in history.iter().enumerate().take(count) {
            seq[k][0] = (h[0].1, self.sample_margins[k]);
            seq[k][1] = (h[1].1, 0.0);
        }
        // One margin for all the step's cheap samples of a guard, the
        // largest: the estimate at one sample can pass through zero while
        // the error there does not.
        let mut margins = [0.0f64; 2];
        for i in 1..=step.samples {
            let sample = self.screen_sample(step, mode, i)?;
            for k in 0..count {
                margins[k] = margins[k].max(sample[k].1);
                seq[k][i + 1] = sample[k];
            }
        }
        for (seq, &margin) in seq.iter_mut().zip(&margins).take(count) {
            seq[2..step.samples + 1]
                .iter_mut()
                .for_each(|(_, m)| *m = margin);
        }
        Some(seq)
    }

    /// The guards at sample `i` of `step` as (value, bound): from the
    /// cheap interpolant, bounded by `SCREEN_MARGIN` times its error
    /// estimate; the step's end from its solution, exact. None where the
    /// interpolant gives nothing or a bound is NaN (not clear).
    fn screen_sample(
        &mut self,
        step: &SampledStep<'_, N>,
        mode: Mode,
        i: usize,
    ) -> Option<[(f64, f64); 2]> {
        let SampledStep {
            piece,
            t0,
            t1,
            y1,
            samples,
            ..
        } = *step;
        let count = Guard::of_mode(mode).len();
        let t = t0 + (t1 - t0) * (i as f64 / samples as f64);
        let mut sample = [(0.0, 0.0); 2];
        if i == samples {
            let values = self.guard_values(mode, piece, t, y1);
            for k in 0..count {
                self.stats.guard_evaluations += 1;
                sample[k] = (values[k], 0.0);
            }
            return Some(sample);
        }
        let (y, e) = self.stepper.dense_screen(t)?;
        let g = self.guard_values(mode, piece, t, &y);
        let g_better = self.guard_values(mode, piece, t, &(y + e));
        for k in 0..count {
            self.stats.guard_evaluations += 1;
            let m = SCREEN_MARGIN * (g[k] - g_better[k]).abs();
            if m.is_nan() {
                return None;
            }
            self.stats.guard_evaluations += 1;
            sample[k] = (g[k], m);
        }
        Some(sample)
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
