//! The exact engine (`solver.engine = "exact"`): on every (mode, piece)
//! both models are linear ODEs driven by `1`, `s` and `exp(-s/tau)`, so
//! the state is propagated in closed form ([`linear`]) and every guard
//! crossing is isolated with a proof ([`isolate`]), not found by sampling.
//! It shares the hybrid loop (breakpoints, transitions, events) with the
//! adaptive engine through [`Stepper`].

pub mod isolate;
pub mod linear;

use std::rc::Rc;

use nalgebra::{SMatrix, SVector};

use crate::drive::Drive;
use crate::drive::Piece;
use crate::engine::zeno::ZenoGuard;
use crate::engine::{Crossed, Engine, EngineConfig, Observer, PieceEnd, RunOutput, Stepper};
use crate::error::SimError;
use crate::events::{Bracket, DriveTerms, Guard, GuardForm};
use crate::integrators::LinearForm;
use crate::model::{HybridModel, Mode, PhysState};

use isolate::{End, ExpLinear, Found, GuardLine, MAX_GUARDS, first_crossing, sub_step};
use linear::{Augmented, TAYLOR_TERMS};

/// A model whose modes are linear on every drive piece. `K = N + 3`: the
/// augmented state `z = (y, w)`, `w = (1, s, gamma e^{-s/tau})` with
/// `s = t - piece.t0` and `gamma = V(t0) - (a - b tau)`, so that
/// `V = (a - b tau) w1 + b w2 + w3`, `V' = b w1 - w3/tau`, `V'' = w3/tau^2`
/// (with `tau = 0`: `V = a w1 + b w2`, `w3 = 0`).
pub trait LinearModel<const N: usize, const K: usize>: HybridModel<N> {
    /// `M = [[A, F], [0, W]]` of the mode on the piece (depends on the
    /// piece's shape, not on `V(t0)`).
    fn augmented_matrix(&self, mode: Mode, piece: &Piece) -> SMatrix<f64, K, K>;

    /// `v2` as a functional of `z`.
    fn velocity_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, K>;

    /// The non-friction force on the held slider as a functional of `z`.
    fn force_functional(&self, mode: Mode, piece: &Piece) -> SVector<f64, K>;

    /// Whether no force depends on where the bodies are (no support
    /// springs), so that both positions may be measured from any origin.
    fn translation_invariant(&self) -> bool;
}

/// The mode's ODE on `piece` as a [`LinearForm`]: the state and drive
/// blocks of [`LinearModel::augmented_matrix`], and the transient's
/// amplitude (the third drive term at the piece's start).
pub fn linear_form<M, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
) -> LinearForm<N>
where
    M: LinearModel<N, K>,
{
    let m = model.augmented_matrix(mode, piece);
    LinearForm {
        a: m.fixed_view::<N, N>(0, 0).into_owned(),
        f: m.fixed_view::<N, 3>(0, N).into_owned(),
        inv_tau: piece.inv_tau,
        gamma: drive_terms(piece, 0.0)[2],
    }
}

/// The drive terms `w` at local time `s` on `piece`.
pub fn drive_terms(piece: &Piece, s: f64) -> [f64; 3] {
    if piece.tau == 0.0 {
        return [1.0, s, 0.0];
    }
    let gamma = piece.v0 - (piece.a - piece.b * piece.tau);
    [1.0, s, gamma * (-s * piece.inv_tau).exp()]
}

/// The rows of `W` in `M`: `w1' = 0`, `w2' = w1`, `w3' = -w3/tau`.
pub fn drive_block<const K: usize>(m: &mut SMatrix<f64, K, K>, piece: &Piece) {
    let n = K - 3;
    m[(n + 1, n)] = 1.0;
    m[(n + 2, n + 2)] = -piece.inv_tau;
}

/// The exact stepper: closed-form propagation, proven isolation.
#[derive(Debug, Default)]
pub struct Exact<const K: usize> {
    /// Per (mode, segment of the period): the propagator and the guards,
    /// the same in every period.
    /// Indexed by [`cache_slot`]: a lookup per mode start, so no hashing.
    cache: Vec<Option<Rc<ModePiece<K>>>>,
    evaluations: u64,
}

/// The exact propagation of one mode on one segment, with its guards.
#[derive(Debug)]
struct ModePiece<const K: usize> {
    aug: Augmented<K>,
    lines: Vec<GuardLine<K>>,
    /// Whether every guard is an [`ExpLinear`] (a property of the
    /// functionals, not of the state).
    closed: bool,
    /// Whether the state rows of `B` are zero (a held slider): then every
    /// power of `B` has zero state rows, and `exp(B s)` leaves `y` as it is.
    still: bool,
    /// Whether the second guard [mirrors](GuardLine::mirrors) the first
    /// (a stick's two static limits): one polynomial serves both.
    mirrored: bool,
}

/// The cache index of (mode, segment).
fn cache_slot(mode: Mode, segment: usize) -> usize {
    let m = match mode {
        Mode::Stick => 0,
        Mode::SlipForward => 1,
        Mode::SlipBackward => 2,
    };
    3 * segment + m
}

impl<const K: usize> Exact<K> {
    /// A fresh stepper.
    pub fn new() -> Self {
        Self {
            cache: Vec::new(),
            evaluations: 0,
        }
    }
}

/// Runs the hybrid system with the exact engine.
pub fn simulate_exact<M, O, const N: usize, const K: usize>(
    model: &M,
    drive: &Drive,
    config: &EngineConfig,
    observer: &mut O,
) -> Result<RunOutput, SimError>
where
    M: LinearModel<N, K>,
    O: Observer,
{
    assert_eq!(K, N + 3, "the augmented state has three drive terms");
    let mut stepper = Exact::<K>::new();
    Engine::new(model, drive, &mut stepper, config, observer).run()
}

impl<M, const N: usize, const K: usize> Stepper<M, N> for Exact<K>
where
    M: LinearModel<N, K>,
{
    fn integrate_piece<O: Observer>(
        engine: &mut Engine<'_, M, Self, O, N>,
        piece: &Piece,
        mut mode: Mode,
        mut state: PhysState,
        zeno: &mut ZenoGuard,
    ) -> Result<PieceEnd, SimError> {
        let model = engine.model;
        // Piece-local time, as the adaptive engine's: at a late absolute
        // time an event could be located no finer than its ulp.
        let s_end = piece.duration();
        let mut t = 0.0;
        let mut mode_start = t;
        loop {
            let slot = cache_slot(mode, piece.segment);
            if engine.stepper.cache.len() <= slot {
                engine.stepper.cache.resize(slot + 1, None);
            }
            let cached = Rc::clone(engine.stepper.cache[slot].get_or_insert_with(|| {
                let aug = Augmented::new(
                    model.augmented_matrix(mode, piece),
                    piece.duration(),
                    piece.tau,
                );
                let lines = Guard::of_mode(mode)
                    .iter()
                    .map(|&g| {
                        GuardLine::new(
                            g,
                            aug.balance_functional(&guard_functional(model, g, mode, piece)),
                            &aug,
                        )
                    })
                    .collect::<Vec<_>>();
                let zero = SVector::<f64, K>::zeros();
                let closed = lines
                    .iter()
                    .all(|l| ExpLinear::of(l, &zero, piece.tau).is_some());
                let still = (0..N).all(|i| aug.b.row(i).iter().all(|&x| x == 0.0));
                let mirrored = matches!(&lines[..], [a, b] if b.mirrors(a));
                Rc::new(ModePiece {
                    aug,
                    lines,
                    closed,
                    still,
                    mirrored,
                })
            }));
            let (aug, lines) = (&cached.aug, &cached.lines);
            // A slip's velocity guard is raised by the engine's floor.
            let velocity_floor = engine.velocity_floor;
            let floor = |line: &GuardLine<K>| match line.guard {
                Guard::VelocityZero(_) => velocity_floor,
                Guard::StaticLimit(_) => 0.0,
            };
            // Positions from the slider's place at the mode start where the
            // forces allow: a long run's x2 (mm) would otherwise be rounded
            // at its own ulp on every sub-step, and a cycle's step, a
            // difference of two of them, with it (7e-11 after 2,000 cycles).
            let origin = if model.translation_invariant() {
                state.x2
            } else {
                0.0
            };
            let mut zt = aug.balance(&augment(model, mode, piece, t, &state.shifted(-origin)));
            // Either path ends the piece, or reaches the event at `te` with
            // the state there; the crossing itself is shared.
            let (guard, te, at_te) = 'event: {
                if cached.closed {
                    // Every guard has a closed form on the rest of the piece:
                    // locate the first crossing on it directly, then refine it on
                    // coefficients re-taken from the state carried there in one
                    // jump (the mode start's carry the rounding of terms that
                    // have long cancelled, ~1e-13 of a late event's time).
                    let tol = engine.event_tolerance(piece, s_end);
                    let exempt_at = mode_start;
                    let mut found: Option<(Guard, Bracket, f64, SVector<f64, K>)> = None;
                    for line in lines {
                        let Some(form) =
                            ExpLinear::of(line, &zt, piece.tau).map(|f| f.raised(floor(line)))
                        else {
                            continue;
                        };
                        let mut evals = 0;
                        let hit = form.crossing_stretch(line.guard, t, s_end - t, &mut evals);
                        if let Some(segment) = hit {
                            let near = form.estimate(t, segment, tol, &mut evals);
                            let zn = aug.advance_far(&zt, near - t);
                            if let Some(local) =
                                ExpLinear::of(line, &zn, piece.tau).map(|f| f.raised(floor(line)))
                            {
                                let b = local.locate(
                                    line.guard,
                                    near,
                                    segment,
                                    near,
                                    exempt_at,
                                    engine.event_tolerance(piece, near),
                                    &mut evals,
                                );
                                if found.is_none_or(|(_, earlier, _, _)| b.hi < earlier.hi) {
                                    found = Some((line.guard, b, near, zn));
                                }
                            }
                        }
                        engine.stats.guard_evaluations += evals;
                        engine.stats.isolation_evaluations += evals;
                    }
                    engine.check_budget(piece.absolute_time(t), mode, || state)?;
                    let te = match found {
                        Some((_, b, _, _))
                            if s_end - b.hi > engine.event_tolerance(piece, s_end) =>
                        {
                            b.hi
                        }
                        _ => s_end,
                    };
                    if engine.observer.is_recording() {
                        // An observer sees the way in sub-steps, each taken from
                        // the jump's start, so watching does not change the run.
                        let mut a = t;
                        while a < te {
                            let b = (a + aug.h).min(te);
                            let za = aug.advance_far(&zt, a - t);
                            record(engine, model, aug, mode, piece, origin, a, &za, b);
                            a = b;
                        }
                    }
                    zt = match found {
                        // The event is within a few tolerances of the refinement's
                        // state (the piece's end within one more).
                        Some((_, _, near, zn)) if (te - near).abs() <= aug.h => {
                            aug.advance(&zn, te - near)
                        }
                        // Only `y` is read at the piece's end (the drive terms are
                        // taken afresh at the next mode start).
                        None if cached.still => zt,
                        _ => aug.advance_far(&zt, te - t),
                    };
                    engine.stepper.evaluations += 1;
                    engine.stats.steps_accepted += 1;
                    let at_te = physical(model, aug, mode, piece, te, &zt, origin);
                    if !at_te.is_finite() {
                        return Err(SimError::NonFinite {
                            t: piece.absolute_time(te),
                            mode,
                            state: at_te,
                        });
                    }
                    let Some((guard, ..)) = found else {
                        return Ok(PieceEnd {
                            mode,
                            state: at_te,
                            pending_from: None,
                        });
                    };
                    break 'event (guard, te, at_te);
                }
                while t < s_end {
                    engine.check_budget(piece.absolute_time(t), mode, || {
                        physical(model, aug, mode, piece, t, &zt, origin)
                    })?;
                    // A whole sub-step by exp(B h) only where it fits; the rest of
                    // the piece by Taylor (t + (t1 - t) can fall an ulp short of t1,
                    // so the choice is made on the lengths, never on that sum).
                    let whole = aug.h < s_end - t;
                    let (t1, len) = if whole {
                        (t + aug.h, aug.h)
                    } else {
                        (s_end, s_end - t)
                    };
                    // Two sub-steps at once where the guards allow it ([`sub_step`]),
                    // away from a mode start and with `2h` inside the piece.
                    let double = t != mode_start && 2.0 * aug.h < s_end - t;
                    let mut evals = 0;
                    let mut polys = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
                    let cleared = sub_step(
                        lines,
                        cached.mirrored,
                        &zt,
                        len,
                        double,
                        &mut polys,
                        &mut evals,
                    );
                    engine.stats.guard_evaluations += evals;
                    engine.stats.isolation_evaluations += evals;
                    engine.stepper.evaluations += 1;
                    engine.stats.steps_accepted += 1;
                    let (t_next, z_next) = if cleared {
                        let t2 = t + 2.0 * aug.h;
                        if engine.observer.is_recording() {
                            record(engine, model, aug, mode, piece, origin, t, &zt, t1);
                            let zm = aug.step * zt;
                            record(engine, model, aug, mode, piece, origin, t1, &zm, t2);
                        }
                        (t2, aug.double * zt)
                    } else {
                        let tol = engine.event_tolerance(piece, t1);
                        let mut found: Option<(Guard, Bracket)> = None;
                        for (line, p) in lines.iter().zip(polys.iter_mut()) {
                            let mut evals = 0;
                            p[0] += floor(line);
                            let a = End { t, z: &zt };
                            let exempt = t == mode_start;
                            let hit = first_crossing(line, p, a, t1, len, exempt, tol, &mut evals);
                            engine.stats.guard_evaluations += evals;
                            engine.stats.isolation_evaluations += evals;
                            if let Found::Crossing(b) = hit
                                && found.is_none_or(|(_, earlier)| b.hi < earlier.hi)
                            {
                                found = Some((line.guard, b));
                            }
                        }
                        if let Some((guard, bracket)) = found {
                            let at_end = s_end - bracket.hi <= engine.event_tolerance(piece, s_end);
                            let te = if at_end { s_end } else { bracket.hi };
                            record(engine, model, aug, mode, piece, origin, t, &zt, te);
                            let ze = aug.advance(&zt, te - t);
                            let at_te = physical(model, aug, mode, piece, te, &ze, origin);
                            break 'event (guard, te, at_te);
                        }
                        record(engine, model, aug, mode, piece, origin, t, &zt, t1);
                        let next = if whole {
                            aug.step * zt
                        } else {
                            aug.advance(&zt, s_end - t)
                        };
                        (t1, next)
                    };
                    zt = z_next;
                    t = t_next;
                    // The physical state is only needed at the piece's end.
                    if !zt.iter().all(|x| x.is_finite()) {
                        let state = physical(model, aug, mode, piece, t, &zt, origin);
                        return Err(SimError::NonFinite {
                            t: piece.absolute_time(t),
                            mode,
                            state,
                        });
                    }
                }
                state = physical(model, aug, mode, piece, t, &zt, origin);
                return Ok(PieceEnd {
                    mode,
                    state,
                    pending_from: None,
                });
            };
            match engine.cross(zeno, piece, mode, guard, te, at_te)? {
                Crossed::AtPieceEnd(end) => return Ok(end),
                Crossed::Continue { mode: m, state: s } => {
                    mode = m;
                    state = s;
                    t = te;
                    mode_start = te;
                }
            }
        }
    }

    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

/// [`guard_functional`] as a [`GuardForm`] ([`HybridModel::guard_form`]).
pub fn guard_form<M, const N: usize, const K: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &Piece,
) -> GuardForm<N>
where
    M: LinearModel<N, K>,
{
    let c = guard_functional(model, guard, mode, piece);
    let gamma = drive_terms(piece, 0.0)[2];
    GuardForm {
        state: c.fixed_rows::<N>(0).into_owned(),
        drive: Some(DriveTerms {
            d: [c[N], c[N + 1], c[N + 2] * gamma],
            inv_tau: piece.inv_tau,
        }),
    }
}

/// The guard's value as a functional of `z`: `s v2` for slip, `Fs - s F` for stick.
fn guard_functional<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    guard: Guard,
    mode: Mode,
    piece: &Piece,
) -> SVector<f64, K> {
    match guard {
        Guard::VelocityZero(dir) => model.velocity_functional(mode, piece) * dir.sign(),
        Guard::StaticLimit(dir) => {
            let mut c = -model.force_functional(mode, piece) * dir.sign();
            c[N] += model.friction().static_limit(dir);
            c
        }
    }
}

fn augment<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    mode: Mode,
    piece: &Piece,
    s: f64,
    state: &PhysState,
) -> SVector<f64, K> {
    let y = model.coords(mode, piece, s, state);
    let w = drive_terms(piece, s);
    SVector::<f64, K>::from_fn(|i, _| if i < N { y[i] } else { w[i - N] })
}

/// The physical state of balanced `zt` at local time `s`, its positions
/// measured from `origin`.
#[allow(clippy::too_many_arguments)]
fn physical<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    aug: &Augmented<K>,
    mode: Mode,
    piece: &Piece,
    s: f64,
    zt: &SVector<f64, K>,
    origin: f64,
) -> PhysState {
    let z = aug.unbalance(zt);
    let y = SVector::<f64, N>::from_fn(|i, _| z[i]);
    model.physical(mode, piece, s, &y).shifted(origin)
}

#[allow(clippy::too_many_arguments)]
fn record<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    model: &M,
    aug: &Augmented<K>,
    mode: Mode,
    piece: &Piece,
    origin: f64,
    t0: f64,
    zt0: &SVector<f64, K>,
    t1: f64,
) where
    M: LinearModel<N, K>,
    O: Observer,
{
    if !engine.observer.is_recording() {
        return;
    }
    // `t0`, `t1` are local; the observer sees absolute times.
    let dense = |t: f64| {
        let s = t - piece.t0;
        physical(
            model,
            aug,
            mode,
            piece,
            s,
            &aug.advance(zt0, s - t0),
            origin,
        )
    };
    let (a, b) = (piece.absolute_time(t0), piece.absolute_time(t1));
    engine.observer.step(piece, mode, a, b, &dense);
    let end = physical(
        model,
        aug,
        mode,
        piece,
        t1,
        &aug.advance(zt0, t1 - t0),
        origin,
    );
    engine.observer.record(b, piece, mode, &end);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Observer;
    use crate::model::Compliant;
    use crate::scenario::{ModelKind, Scenario};
    use proptest::prelude::*;

    /// The compliant Table 1 device on an incline with a load (so that the
    /// force on the slider has a constant part); it sticks between slips.
    fn device() -> Scenario {
        let mut s = Scenario::table1();
        s.model = ModelKind::Compliant;
        s.environment.incline = 0.05;
        s.environment.load = 0.001;
        s
    }

    /// A stick's two static limits on `piece`, with the piece's propagator.
    fn stick_lines_on(model: &Compliant, piece: &Piece) -> ([GuardLine<7>; 2], Augmented<7>) {
        let aug = Augmented::new(
            model.augmented_matrix(Mode::Stick, piece),
            piece.duration(),
            piece.tau,
        );
        let line = |g: Guard| {
            let c = guard_functional(model, g, Mode::Stick, piece);
            GuardLine::new(g, aug.balance_functional(&c), &aug)
        };
        let [forward, backward] = Guard::of_mode(Mode::Stick) else {
            panic!("a stick has two guards");
        };
        ([line(*forward), line(*backward)], aug)
    }

    fn stick_lines() -> (GuardLine<7>, GuardLine<7>, Augmented<7>) {
        let s = device();
        let ([forward, backward], aug) =
            stick_lines_on(&Compliant::new(&s), &Drive::new(&s).first_piece());
        (forward, backward, aug)
    }

    /// Stick states of a run, as the engine meets them.
    #[derive(Default)]
    struct Sticks(Vec<(f64, Piece, PhysState)>);

    impl Observer for Sticks {
        fn record(&mut self, t: f64, piece: &Piece, mode: Mode, x: &PhysState) {
            if mode == Mode::Stick && t < piece.t1 {
                self.0.push((t, *piece, *x));
            }
        }
    }

    #[test]
    fn a_double_sub_step_is_cleared_only_where_the_guards_stay_clear() {
        // At every stick state of three cycles (the ringing after each edge
        // and its decay), wherever the test clears a double sub-step, both
        // guards are positive at 400 points of [0, 2h], sampled on the
        // state propagated in closed form, each half from its own start.
        let s = device();
        let model = Compliant::new(&s);
        let mut s3 = s.clone();
        s3.drive.cycles = 3;
        let mut sticks = Sticks::default();
        crate::run_observed(&s3, &mut sticks).unwrap();
        let (mut tried, mut cleared) = (0, 0);
        for (t, piece, x) in sticks.0.iter().step_by(3) {
            let (lines, aug) = stick_lines_on(&model, piece);
            let z = aug.balance(&augment(&model, Mode::Stick, piece, *t - piece.t0, x));
            let mut evaluations = 0;
            tried += 1;
            let mut polys = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
            if !sub_step(&lines, true, &z, aug.h, true, &mut polys, &mut evaluations) {
                continue;
            }
            cleared += 1;
            let mid = aug.step * z;
            for i in 0..=400 {
                let s = 2.0 * aug.h * f64::from(i) / 400.0;
                let zs = if s <= aug.h {
                    aug.advance(&z, s)
                } else {
                    aug.advance(&mid, s - aug.h)
                };
                for line in &lines {
                    let g = line.value(&zs);
                    assert!(g > 0.0, "{:?} from t = {t:e}, at +{s:e}: {g:e}", line.guard);
                }
            }
        }
        // Not vacuous: most of a stick is far from its limits.
        assert!(cleared * 2 > tried, "{cleared} of {tried} cleared");
    }

    #[test]
    fn a_sticks_static_limits_mirror_each_other_and_no_guard_mirrors_itself() {
        let (forward, backward, _) = stick_lines();
        assert!(backward.mirrors(&forward));
        // A guard is its own mirror only if its rows past the first are zero.
        assert!(!forward.mirrors(&forward));
    }

    proptest! {
        /// The mirrored polynomial is the one the second guard's own rows give,
        /// to the last bit.
        #[test]
        fn the_mirrored_polynomial_is_the_guards_own(
            z in prop::array::uniform7(-1e3..1e3f64),
            fraction in 0.01..1.0f64,
        ) {
            let (forward, backward, aug) = stick_lines();
            let h = aug.h;
            let z = SVector::<f64, 7>::from(z);
            for len in [h, fraction * h] {
                let p = forward.polynomial(&z, len);
                let own = backward.polynomial(&z, len);
                let mirrored = backward.mirrored(&p, &z);
                prop_assert_eq!(own.map(f64::to_bits), mirrored.map(f64::to_bits));
            }
            // A double sub-step that is not clear hands on its polynomials
            // halved: the single sub-step's own, to the last bit.
            let lines = [forward, backward];
            let mut evaluations = 0;
            let mut halved = [[0.0; TAYLOR_TERMS]; MAX_GUARDS];
            if !sub_step(&lines, true, &z, h, true, &mut halved, &mut evaluations) {
                for (line, p) in lines.iter().zip(halved) {
                    let own = line.polynomial(&z, h);
                    prop_assert_eq!(own.map(f64::to_bits), p.map(f64::to_bits));
                }
            }
        }
    }
}
