//! Walking one mode's stretch of a piece, from a mode start (or the
//! piece's start) to the first guard crossing or the piece's end, by one
//! of three paths: a remembered outcome ([`memo`](super::memo)), the
//! closed form of every guard over the rest of the piece, or sub-steps of
//! `1/|B|` whose guard polynomials are isolated with a proof (skipping a
//! quiet rest, [`quiet`](super::quiet)).

use std::rc::Rc;

use nalgebra::SVector;

use super::isolate::{End, Found, GuardLine, Locate, MAX_GUARDS, Span, first_crossing, sub_step};
use super::linear::{Augmented, TAYLOR_TERMS};
use super::{Exact, ModePiece, TRAJECTORY_POINTS, add_pulse, memo, quiet, tolerance};
use crate::drive::Piece;
use crate::engine::locate::Bracket;
use crate::engine::transitions::mode_at_rest;
use crate::engine::{Engine, Observer, PieceEnd};
use crate::error::SimError;
use crate::model::{Guard, LinearModel};
use crate::vocabulary::{Mode, PhysState};

/// What every part of one mode's walk over a piece shares.
pub(super) struct Stretch<'p, const K: usize> {
    /// The mode's propagation and guards on the piece.
    pub cached: Rc<ModePiece<K>>,
    /// The piece.
    pub piece: &'p Piece,
    /// The mode.
    pub mode: Mode,
    /// Local time of the mode's start (a crossing there is exempt).
    pub mode_start: f64,
    /// Positions are measured from here: the slider's place at the mode
    /// start where the forces allow, so that a long run's `x2` (mm) is not
    /// rounded at its own ulp on every sub-step, nor a cycle's step with it.
    pub origin: f64,
    /// The engine's floor, which raises a slip's velocity guard.
    pub velocity_floor: f64,
    /// Whether the mode is a slip that starts with `v2 = 0` exactly, chosen
    /// there by the transition rule (so `s F > Fs >= Fk`, to rounding).
    pub from_rest: bool,
}

impl<'p, const K: usize> Stretch<'p, K> {
    /// The stretch of `mode` (started at local time `mode_start`) on
    /// `piece` from `s`, where the state is `state`; refused where the
    /// mode's time scale lies below the time resolution there.
    pub(super) fn start<M, O, const N: usize>(
        engine: &mut Engine<'_, M, Exact<K>, O, N>,
        piece: &'p Piece,
        (mode, mode_start): (Mode, f64),
        s: f64,
        state: &PhysState,
    ) -> Result<Self, SimError>
    where
        M: LinearModel<N, K>,
        O: Observer,
    {
        let cached = engine.stepper.mode_piece(engine.model, mode, piece)?;
        let t = piece.absolute_time(s);
        let resolution = engine.event_tolerance(piece, s);
        crate::engine::budget::exact_resolvable(&cached.aug.b, N, t, resolution, mode, || *state)?;
        let origin = if engine.model.translation_invariant() {
            state.x2
        } else {
            0.0
        };
        Ok(Self {
            cached,
            piece,
            mode,
            mode_start,
            origin,
            velocity_floor: engine.velocity_floor,
            // Inside a piece the slip from rest was chosen where it starts
            // (a static limit crossed, or the stick test at a touch). At a
            // piece's start the stick test is asked again (as the entry to
            // the piece asked it, bit for bit): a slip entered at the last
            // piece's end is carried over a corner without it, and the
            // force can jump there (`m1 xp''` with `tau > 0`, the elastic
            // `cp xp'` with `tau = 0`), so its slope may truly be negative.
            from_rest: mode.direction().is_some()
                && state.v2 == 0.0
                && (s > 0.0 || mode_at_rest(engine.model, piece, s, state) == mode),
        })
    }

    /// The floor under `line`: a slip's velocity guard is raised by the
    /// engine's, a static limit by nothing.
    fn floor(&self, line: &GuardLine<K>) -> f64 {
        match line.guard {
            Guard::VelocityZero(_) => self.velocity_floor,
            Guard::StaticLimit(_) => 0.0,
        }
    }

    /// The physical state of balanced `zt` at local time `s`.
    fn physical<M: LinearModel<N, K>, const N: usize>(
        &self,
        model: &M,
        s: f64,
        zt: &SVector<f64, K>,
    ) -> PhysState {
        self.cached
            .physical(model, self.mode, self.piece, s, zt, self.origin)
    }
}

/// How a stretch ends.
pub(super) enum Ended {
    /// At the piece's end, still in the mode.
    Piece(PieceEnd),
    /// At the crossing of `guard` at local time `se`, with the state there.
    Event {
        /// The guard that crossed.
        guard: Guard,
        /// Its local time.
        se: f64,
        /// The state at it.
        at_se: PhysState,
    },
}

impl Ended {
    /// The piece's end in `mode` with `state`.
    fn piece(mode: Mode, state: PhysState) -> Self {
        Ended::Piece(PieceEnd {
            mode,
            state,
            pending_from: None,
        })
    }
}

/// Walks `stretch` from local time `s`, where the state is `state`.
pub(super) fn walk<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    s: f64,
    state: &PhysState,
) -> Result<Ended, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let cached = &stretch.cached;
    let from_origin = state.shifted(-stretch.origin);
    // A closed-form mode met before is looked up ([`memo`]); a recording
    // observer needs the way, so it is walked.
    let try_memo = cached.closed && !engine.observer.is_recording();
    let key = (try_memo && engine.stepper.memo.worth_trying()).then(|| {
        let floor = engine.velocity_floor;
        let (mode, piece) = (stretch.mode, stretch.piece);
        memo::Key::new(mode, piece, s, stretch.mode_start, &from_origin, floor)
    });
    if let Some(hit) = key.and_then(|k| engine.stepper.memo.get(&k)) {
        return remembered(engine, stretch, s, state, hit);
    }
    let zt = cached.augment(engine.model, stretch.mode, stretch.piece, s, &from_origin);
    if cached.closed {
        closed(engine, stretch, (s, state), zt, key)
    } else {
        sub_steps(engine, stretch, s, zt)
    }
}

/// A remembered outcome, counted as the walk it stands for.
fn remembered<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    s: f64,
    state: &PhysState,
    hit: memo::Outcome,
) -> Result<Ended, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (mode, piece) = (stretch.mode, stretch.piece);
    engine.stats.guard_evaluations += hit.evaluations;
    engine.stats.isolation_evaluations += hit.evaluations;
    engine
        .check_budget(piece.absolute_time(s), mode, || *state)
        .map_err(|e| stretch.cached.over_budget(e, mode, piece))?;
    engine.stepper.evaluations += 1;
    engine.stats.steps_accepted += 1;
    let at_se = hit.state.shifted(stretch.origin);
    Ok(match hit.guard {
        None => Ended::piece(mode, at_se),
        Some(guard) => Ended::Event {
            guard,
            se: hit.se,
            at_se,
        },
    })
}

/// The first crossing on the closed forms: which guard, its bracket, and
/// the refinement's local time and state.
type ClosedCrossing<const K: usize> = (Guard, Bracket, f64, SVector<f64, K>);

/// Every guard has a closed form on the rest of the piece: the first
/// crossing is located on it directly, and the rest of the piece is one
/// jump. `at` is the local time and state of the mode start.
fn closed<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    (s, state): (f64, &PhysState),
    mut zt: SVector<f64, K>,
    key: Option<memo::Key>,
) -> Result<Ended, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (cached, mode, piece) = (&stretch.cached, stretch.mode, stretch.piece);
    let (aug, dur) = (&cached.aug, piece.duration());
    let evaluations_before = engine.stats.guard_evaluations;
    let found = closed_crossing(engine, stretch, s, &zt);
    engine
        .check_budget(piece.absolute_time(s), mode, || *state)
        .map_err(|e| cached.over_budget(e, mode, piece))?;
    let se = match found {
        Some((_, b, _, _)) if dur - b.hi > engine.event_tolerance(piece, dur) => b.hi,
        _ => dur,
    };
    if engine.observer.is_recording() {
        // A split piece's sub-step can be the whole piece: a trajectory
        // still gets some 64 points of it.
        let grid = match cached.pulse {
            Some(_) => aug.h.min(dur / TRAJECTORY_POINTS),
            None => aug.h,
        };
        record_jump(engine, stretch, (s, &zt), se, grid);
    }
    zt = match found {
        // The event is within a few tolerances of the refinement's state
        // (the piece's end within one more).
        Some((_, _, near, zn)) if (se - near).abs() <= aug.h => aug.advance(&zn, se - near),
        // Only `y` is read at the piece's end (the drive terms are taken
        // afresh at the next mode start).
        None if cached.still => zt,
        _ => aug.advance_far(&zt, se - s),
    };
    engine.stepper.evaluations += 1;
    engine.stats.steps_accepted += 1;
    let local = cached.local(engine.model, mode, piece, se, &zt);
    let at_se = local.shifted(stretch.origin);
    if !at_se.is_finite() {
        return Err(SimError::NonFinite {
            t: piece.absolute_time(se),
            mode,
            state: at_se,
        });
    }
    if let Some(key) = key {
        let outcome = memo::Outcome {
            guard: found.map(|(guard, ..)| guard),
            se,
            state: local,
            evaluations: engine.stats.guard_evaluations - evaluations_before,
        };
        engine.stepper.memo.insert(key, outcome);
    }
    Ok(match found {
        None => Ended::piece(mode, at_se),
        Some((guard, ..)) => Ended::Event { guard, se, at_se },
    })
}

/// The first crossing of the closed forms from `zt` at `s`, refined on
/// coefficients re-taken from the state carried near it in one jump (the
/// mode start's carry the rounding of terms that have long cancelled,
/// ~1e-13 of a late event's time).
fn closed_crossing<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    s: f64,
    zt: &SVector<f64, K>,
) -> Option<ClosedCrossing<K>>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (cached, piece) = (&stretch.cached, stretch.piece);
    let dur = piece.duration();
    let tol = tolerance(engine, cached, piece, dur);
    let mut found: Option<ClosedCrossing<K>> = None;
    for (i, line) in cached.lines.iter().enumerate() {
        let floor = stretch.floor(line);
        let Some(form) = cached.exp_linear(i, zt, piece, s).map(|f| f.raised(floor)) else {
            continue;
        };
        let mut evals = 0;
        let hit = form.crossing_stretch(line.guard, s, dur - s, &mut evals);
        if let Some(segment) = hit {
            let near = form.estimate(s, segment, tol, &mut evals);
            let zn = cached.aug.advance_far(zt, near - s);
            if let Some(local) = cached
                .exp_linear(i, &zn, piece, near)
                .map(|f| f.raised(floor))
            {
                let search = Locate {
                    guard: line.guard,
                    origin: near,
                    segment,
                    start: near,
                    exempt_at: stretch.mode_start,
                    tol: tolerance(engine, cached, piece, near),
                };
                let b = local.locate(&search, &mut evals);
                if found.is_none_or(|(_, earlier, _, _)| b.hi < earlier.hi) {
                    found = Some((line.guard, b, near, zn));
                }
            }
        }
        engine.stats.guard_evaluations += evals;
        engine.stats.isolation_evaluations += evals;
    }
    found
}

/// Walks the stretch in sub-steps of `1/|B|` from `zt` at `s`.
fn sub_steps<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    mut s: f64,
    mut zt: SVector<f64, K>,
) -> Result<Ended, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (cached, mode, piece) = (&stretch.cached, stretch.mode, stretch.piece);
    let (model, dur) = (engine.model, piece.duration());
    let mut taken = 0u64;
    let mut next_try = quiet::FIRST_TRY;
    while s < dur {
        engine
            .check_budget(piece.absolute_time(s), mode, || {
                stretch.physical(model, s, &zt)
            })
            .map_err(|e| cached.over_budget(e, mode, piece))?;
        // Inside a split-off transient that still shows in a guard,
        // sub-steps are at most `tau` long, where its Taylor series joins
        // the guard's polynomial.
        let pulse = cached.pulse_matters(piece, s, &zt);
        taken += 1;
        if cached.quiet && !pulse && taken == next_try {
            next_try *= 2;
            if let Some(until) = quiet_until(engine, stretch, s, &zt) {
                skip_quiet(engine, stretch, (s, &zt), until);
                zt = cached.aug.advance_far(&zt, until - s);
                s = until;
                continue;
            }
        }
        let (s_next, z_next) = match sub_step_once(engine, stretch, s, &zt, pulse)? {
            Next::Event(ended) => return Ok(ended),
            Next::At(s_next, z_next) => (s_next, z_next),
        };
        zt = z_next;
        // A decayed component lingers in the subnormals, each product 100
        // times slower: checked every 64 sub-steps.
        if engine.stepper.evaluations.is_multiple_of(64) {
            Augmented::flush_subnormal(&mut zt);
        }
        s = s_next;
        // The physical state is only needed at the piece's end.
        if !zt.iter().all(|x| x.is_finite()) {
            return Err(SimError::NonFinite {
                t: piece.absolute_time(s),
                mode,
                state: stretch.physical(model, s, &zt),
            });
        }
    }
    Ok(Ended::piece(mode, stretch.physical(model, dur, &zt)))
}

/// Where a sub-step leads.
enum Next<const K: usize> {
    /// To a crossing inside it.
    Event(Ended),
    /// On, to local time and balanced state.
    At(f64, SVector<f64, K>),
}

/// One sub-step (or two at once where the guards allow) from `zt` at `s`.
fn sub_step_once<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    s: f64,
    zt: &SVector<f64, K>,
    pulse: bool,
) -> Result<Next<K>, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let (cached, piece) = (&stretch.cached, stretch.piece);
    let (aug, lines, dur) = (&cached.aug, &cached.lines, piece.duration());
    let h = if pulse { aug.h.min(piece.tau) } else { aug.h };
    // A whole sub-step by exp(B h) only where it fits; the rest of the
    // piece by Taylor (s + (dur - s) can fall an ulp short of dur, so the
    // choice is made on the lengths, never on that sum).
    let whole = h < dur - s;
    let (s1, len) = if whole { (s + h, h) } else { (dur, dur - s) };
    // Two sub-steps at once where the guards allow it ([`sub_step`]), away
    // from a mode start and with `2h` inside the piece.
    let double = !pulse && s != stretch.mode_start && 2.0 * aug.h < dur - s;
    let mut evals = 0;
    let mut polys = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
    let cleared = if pulse {
        for (i, (line, p)) in lines.iter().zip(polys.iter_mut()).enumerate() {
            *p = line.polynomial(zt, len);
            let e = cached.pulse_term(i, piece, s);
            add_pulse(p, e, len, piece.inv_tau);
        }
        false
    } else {
        let mirrored = cached.mirrored;
        sub_step(lines, mirrored, zt, len, double, &mut polys, &mut evals)
    };
    engine.stats.guard_evaluations += evals;
    engine.stats.isolation_evaluations += evals;
    engine.stepper.evaluations += 1;
    engine.stats.steps_accepted += 1;
    if cleared {
        let s2 = s + 2.0 * aug.h;
        if engine.observer.is_recording() {
            record(engine, stretch, (s, zt), s1);
            let zm = aug.step * zt;
            record(engine, stretch, (s1, &zm), s2);
        }
        return Ok(Next::At(s2, aug.double * zt));
    }
    let span = Span {
        a: End { t: s, z: zt },
        t1: s1,
        len,
        exempt: s == stretch.mode_start,
        tol: tolerance(engine, cached, piece, s1),
        from_rest: s == stretch.mode_start && stretch.from_rest,
    };
    if let Some((guard, bracket)) = first_of(engine, stretch, &span, &mut polys)? {
        let at_end = dur - bracket.hi <= engine.event_tolerance(piece, dur);
        let se = if at_end { dur } else { bracket.hi };
        record(engine, stretch, (s, zt), se);
        let ze = aug.advance(zt, se - s);
        let at_se = stretch.physical(engine.model, se, &ze);
        return Ok(Next::Event(Ended::Event { guard, se, at_se }));
    }
    record(engine, stretch, (s, zt), s1);
    let next = if whole && h == aug.h {
        aug.step * zt
    } else {
        aug.advance(zt, len)
    };
    Ok(Next::At(s1, next))
}

/// The first guard to cross on `span`, from the guards' polynomials over
/// it, each raised by its floor first.
fn first_of<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    span: &Span<'_, K>,
    polys: &mut [[f64; TAYLOR_TERMS]; MAX_GUARDS],
) -> Result<Option<(Guard, Bracket)>, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let mut found: Option<(Guard, Bracket)> = None;
    for (line, p) in stretch.cached.lines.iter().zip(polys.iter_mut()) {
        let mut evals = 0;
        p[0] += stretch.floor(line);
        if span.exempt {
            refuse_hidden_slip(engine, stretch, line, p, span)?;
        }
        let hit = first_crossing(line, p, span, &mut evals);
        engine.stats.guard_evaluations += evals;
        engine.stats.isolation_evaluations += evals;
        if let Found::Crossing(b) = hit
            && found.is_none_or(|(_, earlier)| b.hi < earlier.hi)
        {
            found = Some((line.guard, b));
        }
    }
    Ok(found)
}

/// A try at skipping the quiet rest from `zt` at `s`: the local time to
/// jump to, if it is worth it.
fn quiet_until<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    s: f64,
    zt: &SVector<f64, K>,
) -> Option<f64>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let lines = &stretch.cached.lines;
    let floors = std::array::from_fn(|i| lines.get(i).map_or(0.0, |l| stretch.floor(l)));
    let attempt = quiet::Try {
        cached: &stretch.cached,
        piece: stretch.piece,
        floors,
    };
    let mut evals = 0;
    let until = attempt.quiet_until(s, zt, &mut evals);
    engine.stats.guard_evaluations += evals;
    engine.stats.isolation_evaluations += evals;
    until
}

/// Refuses a slip that starts from rest with the static limit above the
/// kinetic one (so it accelerates by at least `(Fs - Fk)/m`, resolvably
/// from zero) where the guard's polynomial from the mode start is all
/// rounding: the coordinates then carry the slider's velocity as the
/// difference of large terms and cannot see it move. Only a stiff
/// support times the drive's cancelling position terms does this.
fn refuse_hidden_slip<M, O, const N: usize, const K: usize>(
    engine: &Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    line: &GuardLine<K>,
    p: &[f64; TAYLOR_TERMS],
    span: &Span<'_, K>,
) -> Result<(), SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    let Guard::VelocityZero(dir) = line.guard else {
        return Ok(());
    };
    let friction = engine.model.friction();
    let (fs, fk) = (friction.static_limit(dir), friction.kinetic(dir));
    if fs <= fk || !line.all_rounding(p, span.a.z, span.len) {
        return Ok(());
    }
    Err(SimError::ExactDomain {
        reason: format!(
            "the slip {} from rest at t = {:e} s accelerates (Fs = {fs:e} N > Fk = {fk:e} N), \
             but the exact engine's coordinates carry the slider's velocity there as a \
             difference of terms whose rounding hides all of its motion over a sub-step of \
             {:e} s (a stiff support against the drive's position terms)",
            stretch.mode,
            stretch.piece.absolute_time(span.a.t),
            span.len
        ),
        remedy: "run it with solver.engine = \"adaptive\", or with softer supports \
                 (supports.k1, supports.k3)"
            .into(),
    })
}

/// Counts the jump over a quiet stretch from `at` (local time, balanced
/// state) to `s1` as a step, and hands an observer the way.
fn skip_quiet<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    at: (f64, &SVector<f64, K>),
    s1: f64,
) where
    M: LinearModel<N, K>,
    O: Observer,
{
    engine.stepper.evaluations += 1;
    engine.stats.steps_accepted += 1;
    if engine.observer.is_recording() {
        record_jump(engine, stretch, at, s1, stretch.cached.aug.h);
    }
}

/// Hands the observer a jump from `at` (local time, balanced state) to
/// `s1` in sub-steps of `grid` (at most `h`), each taken from the jump's
/// start, so that watching does not change the run.
fn record_jump<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    (s0, zt0): (f64, &SVector<f64, K>),
    s1: f64,
    grid: f64,
) where
    M: LinearModel<N, K>,
    O: Observer,
{
    let mut a = s0;
    while a < s1 {
        let b = (a + grid).min(s1);
        let za = stretch.cached.aug.advance_far(zt0, a - s0);
        record(engine, stretch, (a, &za), b);
        a = b;
    }
}

/// Hands the observer the sub-step from `at` (local time `s0`, balanced
/// state `zt0`) to `s1`, in absolute times.
pub(super) fn record<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    stretch: &Stretch<'_, K>,
    (s0, zt0): (f64, &SVector<f64, K>),
    s1: f64,
) where
    M: LinearModel<N, K>,
    O: Observer,
{
    if !engine.observer.is_recording() {
        return;
    }
    let (model, piece, mode) = (engine.model, stretch.piece, stretch.mode);
    let at = |s: f64| stretch.physical(model, s, &stretch.cached.aug.advance(zt0, s - s0));
    let dense = |t: f64| at(t - piece.t0);
    let (t0, t1) = (piece.absolute_time(s0), piece.absolute_time(s1));
    engine.observer.step(piece, mode, t0, t1, &dense);
    engine.observer.record(t1, piece, mode, &at(s1));
}
