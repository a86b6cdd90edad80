//! The exact engine (`solver.engine = "exact"`): on every (mode, piece)
//! both models are linear ODEs driven by `1`, `s` and `exp(-s/tau)`, so
//! the state is propagated in closed form ([`linear`]) and every guard
//! crossing is isolated with a proof ([`isolate`]), not found by sampling.
//! It shares the hybrid loop (breakpoints, transitions, events) with the
//! adaptive engine through [`Stepper`].

pub mod isolate;
pub mod linear;

use std::collections::HashMap;
use std::rc::Rc;

use nalgebra::{SMatrix, SVector};

use crate::drive::Drive;
use crate::drive::Piece;
use crate::engine::zeno::ZenoGuard;
use crate::engine::{Crossed, Engine, EngineConfig, Observer, PieceEnd, RunOutput, Stepper};
use crate::error::SimError;
use crate::events::{Bracket, Guard};
use crate::model::{HybridModel, Mode, PhysState};

use isolate::{End, ExpLinear, Found, GuardLine, first_crossing};
use linear::Augmented;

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
}

/// The drive terms `w` at `t` on `piece`.
pub fn drive_terms(piece: &Piece, t: f64) -> [f64; 3] {
    let s = t - piece.t0;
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
    cache: HashMap<(Mode, usize), Rc<ModePiece<K>>>,
    evaluations: u64,
}

/// The exact propagation of one mode on one segment, with its guards.
#[derive(Debug)]
struct ModePiece<const K: usize> {
    aug: Augmented<K>,
    lines: Vec<GuardLine<K>>,
}

impl<const K: usize> Exact<K> {
    /// A fresh stepper.
    pub fn new() -> Self {
        Self {
            cache: HashMap::new(),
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
        let mut t = piece.t0;
        let mut mode_start = t;
        'modes: loop {
            let cached = Rc::clone(
                engine
                    .stepper
                    .cache
                    .entry((mode, piece.segment))
                    .or_insert_with(|| {
                        let aug = Augmented::new(
                            model.augmented_matrix(mode, piece),
                            piece.t1 - piece.t0,
                            piece.tau,
                        );
                        let lines = Guard::of_mode(mode)
                            .iter()
                            .map(|&g| {
                                GuardLine::new(
                                    g,
                                    aug.balance_functional(&guard_functional(
                                        model, g, mode, piece,
                                    )),
                                    &aug,
                                )
                            })
                            .collect();
                        Rc::new(ModePiece { aug, lines })
                    }),
            );
            let (aug, lines) = (&cached.aug, &cached.lines);
            let mut zt = aug.balance(&augment(model, mode, piece, t, &state));
            let closed: Option<Vec<ExpLinear>> = lines
                .iter()
                .map(|l| ExpLinear::of(l, &zt, piece.tau))
                .collect();
            if let Some(forms) = closed {
                // Every guard has a closed form: prove the piece clear up to
                // just before the first crossing at once, carry the state
                // there, and leave the crossing itself to the sub-step
                // isolation below, on the propagated state (the closed form's
                // coefficients carry their own rounding).
                let tol = engine.event_tolerance(piece.t1);
                let mut first: Option<f64> = None;
                for (line, form) in lines.iter().zip(&forms) {
                    let mut evals = 0;
                    let hit = form.first_crossing(
                        line.guard,
                        t,
                        piece.t1 - t,
                        t == mode_start,
                        tol,
                        &mut evals,
                    );
                    engine.stats.guard_evaluations += evals;
                    engine.stats.isolation_evaluations += evals;
                    if let Some(b) = hit {
                        first = Some(first.map_or(b.lo, |f: f64| f.min(b.lo)));
                    }
                }
                // A margin far beyond the closed form's rounding.
                let margin = 1e-6 * (piece.t1 - piece.t0);
                let stop = first.map_or(piece.t1, |lo| (lo - margin).max(t));
                if stop > t {
                    // One jump to just before the crossing; an observer sees
                    // the way there in sub-steps, each taken from the jump's
                    // start, so watching does not change the run.
                    engine.check_budget(t, mode, || state)?;
                    if engine.observer.is_recording() {
                        let (start, z0) = (t, zt);
                        let mut a = t;
                        while a < stop {
                            let b = (a + aug.h).min(stop);
                            let za = aug.advance_far(&z0, a - start);
                            record(engine, model, aug, mode, piece, a, &za, b);
                            a = b;
                        }
                    }
                    zt = aug.advance_far(&zt, stop - t);
                    engine.stepper.evaluations += 1;
                    engine.stats.steps_accepted += 1;
                    t = stop;
                }
                state = physical(model, aug, mode, piece, t, &zt);
                if !state.is_finite() {
                    return Err(SimError::NonFinite { t, mode, state });
                }
                if first.is_none() {
                    return Ok(PieceEnd {
                        mode,
                        state,
                        pending_from: None,
                    });
                }
            }
            while t < piece.t1 {
                engine.check_budget(t, mode, || physical(model, aug, mode, piece, t, &zt))?;
                // A whole sub-step by exp(B h) only where it fits; the rest of
                // the piece by Taylor (t + (t1 - t) can fall an ulp short of t1,
                // so the choice is made on the lengths, never on that sum).
                let whole = aug.h < piece.t1 - t;
                let (t1, len) = if whole {
                    (t + aug.h, aug.h)
                } else {
                    (piece.t1, piece.t1 - t)
                };
                let next = if whole {
                    aug.step * zt
                } else {
                    aug.advance(&zt, piece.t1 - t)
                };
                let tol = engine.event_tolerance(t1);
                let mut found: Option<(Guard, Bracket)> = None;
                for line in lines {
                    let mut evals = 0;
                    let a = End { t, z: &zt };
                    let hit =
                        first_crossing(aug, line, a, t1, len, t == mode_start, tol, &mut evals);
                    engine.stats.guard_evaluations += evals;
                    engine.stats.isolation_evaluations += evals;
                    if let Found::Crossing(b) = hit
                        && found.is_none_or(|(_, earlier)| b.hi < earlier.hi)
                    {
                        found = Some((line.guard, b));
                    }
                }
                engine.stepper.evaluations += 1;
                engine.stats.steps_accepted += 1;
                let Some((guard, bracket)) = found else {
                    record(engine, model, aug, mode, piece, t, &zt, t1);
                    zt = next;
                    t = t1;
                    // The physical state is only needed at the piece's end.
                    if !zt.iter().all(|x| x.is_finite()) {
                        let state = physical(model, aug, mode, piece, t, &zt);
                        return Err(SimError::NonFinite { t, mode, state });
                    }
                    continue;
                };
                let at_end = piece.t1 - bracket.hi <= engine.event_tolerance(piece.t1);
                let te = if at_end { piece.t1 } else { bracket.hi };
                record(engine, model, aug, mode, piece, t, &zt, te);
                let ze = aug.advance(&zt, te - t);
                let at_te = physical(model, aug, mode, piece, te, &ze);
                match engine.cross(zeno, piece, mode, guard, te, at_te)? {
                    Crossed::AtPieceEnd(end) => return Ok(end),
                    Crossed::Continue { mode: m, state: s } => {
                        mode = m;
                        state = s;
                        t = te;
                        mode_start = te;
                        continue 'modes;
                    }
                }
            }
            state = physical(model, aug, mode, piece, t, &zt);
            return Ok(PieceEnd {
                mode,
                state,
                pending_from: None,
            });
        }
    }

    fn evaluations(&self) -> u64 {
        self.evaluations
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
    t: f64,
    state: &PhysState,
) -> SVector<f64, K> {
    let y = model.coords(mode, piece, t, state);
    let w = drive_terms(piece, t);
    SVector::<f64, K>::from_fn(|i, _| if i < N { y[i] } else { w[i - N] })
}

fn physical<M: LinearModel<N, K>, const N: usize, const K: usize>(
    model: &M,
    aug: &Augmented<K>,
    mode: Mode,
    piece: &Piece,
    t: f64,
    zt: &SVector<f64, K>,
) -> PhysState {
    let z = aug.unbalance(zt);
    let y = SVector::<f64, N>::from_fn(|i, _| z[i]);
    model.physical(mode, piece, t, &y)
}

#[allow(clippy::too_many_arguments)]
fn record<M, O, const N: usize, const K: usize>(
    engine: &mut Engine<'_, M, Exact<K>, O, N>,
    model: &M,
    aug: &Augmented<K>,
    mode: Mode,
    piece: &Piece,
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
    let dense = |t: f64| physical(model, aug, mode, piece, t, &aug.advance(zt0, t - t0));
    engine.observer.step(piece, mode, t0, t1, &dense);
    engine.observer.record(t1, piece, mode, &dense(t1));
}
